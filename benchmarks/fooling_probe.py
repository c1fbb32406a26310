"""Does a classifier still reward the motions that fooled another one?

    .venv/bin/python benchmarks/fooling_probe.py --runs runs/bench_single/40_goal_only_s0 ... \
        --classifier runs/cls20/compact.pt runs/cls80/compact.pt [--look robot] [--scenes 12]

Each run's final policy (actor + CEM, no exploration) acts on held-out scenes; the oracle acts on
the same scenes. Every classifier scores both sets of videos for the run's task. A classifier that
the policy fooled scores its failures near the oracle; one that sees through them scores them low.
Results (per run and classifier: policy success, mean score of the policy's failures and of the
oracle) go to benchmarks/results/fooling_probe.json, keyed by run directory.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", nargs="+", required=True, help="stage-1 run directories (their last checkpoint)")
    ap.add_argument("--classifier", nargs="+", required=True, help="classifier checkpoints to compare")
    ap.add_argument("--look", choices=["robot", "hand"], default="robot", help="how the robot is filmed")
    ap.add_argument("--scenes", type=int, default=12, help="held-out scenes per run")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "fooling_probe.json"))
    args = ap.parse_args()

    from concept2robot.envs.pool import EpisodePool, Job
    from concept2robot.learn.single_task import InitialScenes, load_policy
    from concept2robot.rewards.reward import make_reward

    rewards = {c: make_reward("video", ckpt=c) for c in args.classifier}
    seeds = [1000000 + i for i in range(args.scenes)]  # the evaluation's held-out seed range
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    for run in args.runs:
        t0 = time.perf_counter()
        learner, ckpt = load_policy(run, "last")
        task = int(ckpt["config"]["task"])
        scenes = InitialScenes(task, args.look)
        images = scenes.images(seeds)
        scenes.close()
        actions = learner.act(images, [ckpt["instruction"]] * len(seeds), explore=False, use_cem=True)
        with EpisodePool(workers=args.workers, render_every=3, robot_look=args.look,
                         goal_only=learner.config.goal_only) as pool:
            policy = pool.run([Job(task, s, a, keep_frames=True) for s, a in zip(seeds, actions)])
        with EpisodePool(workers=args.workers, render_every=3, robot_look=args.look) as pool:  # the oracle needs its forces
            oracle = pool.run([Job(task, s, "oracle", keep_frames=True) for s in seeds])
        success = np.array([r.success for r in policy])
        row = {"task": task, "look": args.look, "scenes": len(seeds), "policy_success": float(success.mean()),
               "command": "python benchmarks/fooling_probe.py --runs RUN --classifier " + " ".join(args.classifier)
               + f" --look {args.look} --scenes {args.scenes}", "classifiers": {}}
        for name, reward in rewards.items():
            p = reward.score([r.record for r in policy])
            o = reward.score([r.record for r in oracle])
            row["classifiers"][name] = {
                "policy": round(float(p.mean()), 3), "oracle": round(float(o.mean()), 3),
                "policy_failures": round(float(p[~success].mean()), 3) if (~success).any() else None,
            }
        row["seconds"] = round(time.perf_counter() - t0, 1)
        result[str(run)] = row
        print(json.dumps({run: row["classifiers"], "policy_success": row["policy_success"]}), flush=True)
        out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
