"""How each reward transform pays a motion cut short: does it still tell the task from a near miss?

    .venv/bin/python benchmarks/transform_probe.py [--classifier builtin] [--tasks 40 42 86 87 93 94] [--scenes 8]

Each task's constant goal-only action that meets its predicate (``limits_probe.REFERENCE_GOALS``) acts
on held-out scenes with its motion scaled by 0.25 ... 1.25, and the video classifier's probability of
the task's class is mapped by each of the stage-1 reward transforms: ``prob`` (p, the default),
``sigmoid`` (the reference implementation's sigmoid(174 p - 2)) and ``log`` (log10 p from [-4, 0] to
[0, 1]). Why: the reference's transform was made for a 174-class classifier with 35 % top-1, whose
probabilities are small; ours is confident, and a transform that saturates below the probability of
a motion that fails leaves the learner nothing to climb from that motion to one that succeeds.
Results go to benchmarks/results/transform_probe.json, keyed by classifier and task.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from limits_probe import REFERENCE_GOALS

SCALES = (0.25, 0.5, 0.75, 1.0, 1.25)  # of the reference goal's translation
TRANSFORMS = ("prob", "sigmoid", "log")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--classifier", default="builtin")
    ap.add_argument("--tasks", type=int, nargs="+", default=[40, 42, 86, 87, 93, 94])
    ap.add_argument("--scenes", type=int, default=8, help="held-out test scenes per task and scale")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "transform_probe.json"))
    args = ap.parse_args()

    from concept2robot.envs.pool import EpisodePool, Job
    from concept2robot.learn.single_task import EVAL_SEED_BASE
    from concept2robot.rewards.reward import make_reward, transform_probability
    from concept2robot.trajectory import TrajectoryModel

    reward = make_reward("video", ckpt=args.classifier)
    dim = TrajectoryModel(goal_only=True).action_dim
    seeds = [EVAL_SEED_BASE + i for i in range(args.scenes)]
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    command = (f"python benchmarks/transform_probe.py --classifier {args.classifier} "
               f"--tasks {' '.join(map(str, args.tasks))} --scenes {args.scenes}")
    with EpisodePool(workers=args.workers, render_every=3, robot_look="robot", goal_only=True) as pool:
        for task in args.tasks:
            t0 = time.perf_counter()
            goal = np.asarray(REFERENCE_GOALS[task], np.float32)
            rows = {}
            for scale in SCALES:
                actions = np.tile(np.pad(goal, (0, dim - 7)), (len(seeds), 1)).astype(np.float32)
                actions[:, :3] *= scale
                runs = pool.run([Job(task, s, a, keep_frames=True) for s, a in zip(seeds, actions)])
                p = reward.score([q.record for q in runs])
                rows[f"{scale:.2f}"] = {"success": float(np.mean([q.success for q in runs])),
                                        **{t: round(float(transform_probability(p, t, reward.num_classes).mean()), 4)
                                           for t in TRANSFORMS}}
            failing = [r for r in rows.values() if r["success"] < 0.5]
            passing = [r for r in rows.values() if r["success"] >= 0.5]
            entry = {"scales": rows, "scenes": len(seeds), "seconds": round(time.perf_counter() - t0, 1), "command": command,
                     # per transform: the best-paid failing scale against the least-paid succeeding one (> 0: a
                     # cut-short motion is paid as much as the task)
                     "failure_minus_success": {t: round(max(r[t] for r in failing) - min(r[t] for r in passing), 4)
                                               for t in TRANSFORMS} if failing and passing else None}
            result.setdefault(args.classifier, {})[str(task)] = entry
            out.write_text(json.dumps(result, indent=1))
            print(f"task {task}: " + " | ".join(f"x{k} ok {v['success']:.2f} p {v['prob']:.3f} sig {v['sigmoid']:.2f} "
                                                f"log {v['log']:.2f}" for k, v in rows.items()), flush=True)


if __name__ == "__main__":
    main()
