"""Does the video reward see motion along the camera's axis? The straight motion that does each Table I
task, shifted towards (+x) or away from (-x) the camera, scored by a classifier.

    .venv/bin/python benchmarks/depth_probe.py --classifier builtin [--tasks 40 42 ...] [--scenes 10]

Why: stage-1 policies with forces fail by adding a large component along the camera's axis to the
right motion (42 carries the block 16-28 cm towards the camera, 86 seed 3 pulls 38 deg towards it).
A single fixed camera sees that axis only as a change of size and height in the image, so a classifier
may be blind to it, or even pay it (a closer object moves more pixels). Each task's reference goal
(``limits_probe.REFERENCE_GOALS``: one constant goal-only action that meets the predicate) acts on the
same held-out scenes with its goal's x moved by each offset. Per offset: the mean reward, our success
predicate and the reference implementation's. *Bias towards the camera*: the reward at +10 cm minus the
reward at 0 (> 0: the reward pays a drift towards the camera, which then fails our predicate).
Results go to benchmarks/results/depth_probe.json, keyed by classifier name and task.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from limits_probe import REFERENCE_GOALS

OFFSETS = (-0.2, -0.1, 0.0, 0.1, 0.2)  # m along world x: + is towards the camera


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--classifier", default="builtin")
    ap.add_argument("--name", default=None, help="result key (default: the classifier's run directory or 'builtin')")
    ap.add_argument("--tasks", type=int, nargs="+", default=sorted(REFERENCE_GOALS))
    ap.add_argument("--scenes", type=int, default=10, help="held-out test scenes per task and offset")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "depth_probe.json"))
    args = ap.parse_args()

    from tqdm import tqdm

    from concept2robot.envs.pool import EpisodePool, Job
    from concept2robot.learn.single_task import EVAL_SEED_BASE
    from concept2robot.rewards.reward import make_reward
    from concept2robot.trajectory import TrajectoryModel

    name = args.name or ("builtin" if args.classifier == "builtin" else Path(args.classifier).parent.name)
    reward = make_reward("video", ckpt=args.classifier)
    action_dim = TrajectoryModel(goal_only=True).action_dim
    seeds = [EVAL_SEED_BASE + i for i in range(args.scenes)]
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    command = (f"python benchmarks/depth_probe.py --classifier {args.classifier} --tasks {' '.join(map(str, args.tasks))} "
               f"--scenes {args.scenes}")
    bar = tqdm(total=len(args.tasks) * len(OFFSETS), unit="offset", desc=f"depth probe ({name})")
    with EpisodePool(workers=args.workers, render_every=3, robot_look="robot", goal_only=True) as pool:
        for task in args.tasks:
            t0 = time.perf_counter()
            rows = {}
            for dx in OFFSETS:
                actions = np.zeros((len(seeds), action_dim), np.float32)
                actions[:, :7] = REFERENCE_GOALS[task]
                actions[:, 0] += dx
                res = pool.run([Job(task, s, a, keep_frames=True) for s, a in zip(seeds, actions)])
                r = reward.score([q.record for q in res])
                rows[f"{dx:+.1f}"] = {"reward": round(float(r.mean()), 4),
                                      "success": float(np.mean([q.success for q in res])),
                                      "reference_success": float(np.mean([bool(q.record.extras.get("reference_success"))
                                                                          for q in res]))}
                bar.update(1)
            best = max(rows, key=lambda k: rows[k]["reward"])
            entry = {"offsets": rows, "best_offset": float(best),
                     "bias_towards_camera": round(rows["+0.1"]["reward"] - rows["+0.0"]["reward"], 4),
                     "scenes": len(seeds), "seconds": round(time.perf_counter() - t0, 1), "command": command}
            result.setdefault(name, {})[str(task)] = entry
            out.write_text(json.dumps(result, indent=1))
            bar.write(f"{name} task {task}: reward by offset " +
                      ", ".join(f"{k}: {v['reward']:.3f}" for k, v in rows.items()) +
                      f"; best {best}, bias towards the camera {entry['bias_towards_camera']:+.3f}")
    bar.close()


if __name__ == "__main__":
    main()
