"""Reward or learner: which one limits a stage-1 policy on each Table I task?

    .venv/bin/python benchmarks/limits_probe.py --runs runs/bench_single/{task}_goal_only_cls80_grip_s0 \
        --classifier runs/cls80/compact.pt [--looks robot hand] [--scenes 12]
    .venv/bin/python benchmarks/limits_probe.py --runs 'runs/bench_single/{task}_video_s1' \
        --classifier builtin --reference oracle --looks robot

For each task, two goal-only actions act on the same held-out scenes: the trained policy's (its
``selected`` checkpoint, actor + CEM) and a *reference goal*, one constant goal-only action that
meets the task's predicate (the table below; found by a sweep, and its success is measured here
too). The classifier scores both sets of videos. If it pays the reference goal more than the
policy's own action in at least two thirds of the scenes, a better learner could have found a
success within this action space: the learner limits the task. If it does so in at most a third,
the reward does: even a perfect optimiser of this reward would not pick the success. Between the
two: unclear. Results go to
benchmarks/results/limits_probe.json, keyed by task and look (``<look>_oracle`` for the oracle).

``--reference oracle`` sets a policy with forces (the `video` rows) against the task's oracle instead:
the motion script the demonstrations follow (carry, lower, let go, lift away), fitted to goal +
forces by inverting the trajectory model, so it is an action of the policy's own action space. If
the reward pays the oracle more than the policy, a better learner of the full action would have
found it; if not, even the motion the demonstrations show is not what this reward asks of the robot.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

# One constant goal delta per task (xyz m, axis-angle rad, gripper change), relative to the start
# pose: the straight-line motion that does the task. Put tasks open the gripper to 0.7, so the
# opening crosses the release threshold (0.5) near the end of the motion.
REFERENCE_GOALS = {
    40: (0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0),     # carry the block 20 cm further from the box
    42: (0.0, -0.13, 0.0, 0.0, 0.0, 0.0, 0.0),   # carry it 13 cm closer (not into the box)
    86: (0.0, 0.15, 0.0, 0.0, 0.0, 0.0, 0.0),    # slide the held cube 15 cm right
    87: (0.0, -0.15, 0.0, 0.0, 0.0, 0.0, 0.0),   # ... and left
    93: (0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0),     # push from the cube's left side 20 cm right
    94: (0.0, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0),    # ... and left
    104: (-0.12, -0.19, -0.09, 0.0, 0.0, 0.0, 0.7),  # over beside the box, down behind it, let go
    105: (0.12, -0.19, -0.09, 0.0, 0.0, 0.0, 0.7),   # ... in front of it
}


def classifier_key(classifiers: list[str]) -> str:
    """The probes' result key for a reward's classifiers: shipped names as they are, a checkpoint by its
    run folder (runs/cls80x/compact.pt -> cls80x), several joined by '+' (their ensemble)."""
    from concept2robot.rewards.training import SHIPPED

    return "+".join(c if c in SHIPPED else Path(c).parent.name for c in classifiers)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", required=True,
                    help="run directory pattern with {task}, e.g. runs/bench_single/{task}_goal_only_cls80_grip_s0")
    ap.add_argument("--tasks", type=int, nargs="+", default=sorted(REFERENCE_GOALS))
    ap.add_argument("--classifier", nargs="+", required=True,
                    help="one checkpoint, or several: an ensemble, each member scoring its own camera's view")
    ap.add_argument("--looks", nargs="+", choices=["robot", "hand"], default=["robot", "hand"],
                    help="how the videos are filmed (the policy always sees the look it was trained with)")
    ap.add_argument("--scenes", type=int, default=12, help="held-out scenes per task")
    ap.add_argument("--checkpoint", choices=["selected", "last", "best"], default="selected",
                    help="which of the run's checkpoints acts (the stage-1 table's success column is last's)")
    ap.add_argument("--reference", choices=["goal", "oracle"], default="goal",
                    help="goal: a constant goal-only action (goal-only policies); oracle: the task's scripted "
                         "motion as goal + forces (policies with forces)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tag", default="", help="suffix of the result keys, so that a probe of other runs keeps "
                                              "its own rows (e.g. _acost: runs with the action cost)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "limits_probe.json"))
    args = ap.parse_args()

    from concept2robot.envs.pool import EpisodePool, Job
    from concept2robot.learn.single_task import EVAL_SEED_BASE, InitialScenes, load_policy
    from concept2robot.rewards.reward import make_reward, reward_views
    from concept2robot.trajectory import TrajectoryModel

    reward = make_reward("video", ckpt=args.classifier)  # "builtin": the shipped classifier
    action_dim = TrajectoryModel(goal_only=True).action_dim
    seeds = [EVAL_SEED_BASE + i for i in range(args.scenes)]  # the evaluation's held-out test scenes
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    command = (f"python benchmarks/limits_probe.py --runs {args.runs} --classifier {' '.join(args.classifier)} "
               f"--looks {' '.join(args.looks)} --scenes {args.scenes}"
               + ("" if args.reference == "goal" else f" --reference {args.reference}")
               + ("" if args.checkpoint == "selected" else f" --checkpoint {args.checkpoint}")
               + (f" --tag {args.tag}" if args.tag else ""))
    oracle = args.reference == "oracle"
    for task in args.tasks:
        run = args.runs.format(task=task)
        learner, ckpt = load_policy(run, args.checkpoint)
        if learner.config.goal_only == oracle:
            raise SystemExit(f"{run} is {'a goal-only' if oracle else 'not a goal-only'} policy: use --reference "
                             f"{'goal' if oracle else 'oracle'} (the reference must be an action of the policy's space)")
        trained_look = ckpt["config"].get("robot_look", "robot")
        scenes = InitialScenes(task, trained_look)
        policy_actions = learner.act(scenes.images(seeds), [ckpt["instruction"]] * len(seeds), explore=False, use_cem=True)
        scenes.close()
        if oracle:
            references = ["oracle"] * len(seeds)
        else:
            references = np.zeros((len(seeds), action_dim), np.float32)
            references[:, :7] = REFERENCE_GOALS[task]
        for look in args.looks:
            t0 = time.perf_counter()
            with EpisodePool(workers=args.workers, render_every=3, robot_look=look, goal_only=not oracle,
                             views=reward_views(reward)) as pool:
                policy = pool.run([Job(task, s, a, keep_frames=True) for s, a in zip(seeds, policy_actions)])
                reference = pool.run([Job(task, s, a, keep_frames=True) for s, a in zip(seeds, references)])
            p = reward.score([r.record for r in policy])
            g = reward.score([r.record for r in reference])
            row = {
                "task": task, "look": look, "run": run, "checkpoint": ckpt["loaded_from"], "trained_look": trained_look,
                "scenes": len(seeds), "reference": args.reference,
                "reference_goal": "oracle" if oracle else list(REFERENCE_GOALS[task]),
                "policy_success": float(np.mean([r.success for r in policy])),
                "reference_goal_success": float(np.mean([r.success for r in reference])),
                "policy_reward": round(float(p.mean()), 4), "reference_goal_reward": round(float(g.mean()), 4),
                # fraction of scenes where the reward pays the reference goal more than the policy's action
                "reference_preferred": round(float(np.mean(g > p)), 3),
                "seconds": round(time.perf_counter() - t0, 1), "command": command,
            }
            # the verdict needs a clear preference, scene by scene: two thirds either way
            pref = row["reference_preferred"]
            row["limit"] = ("none" if row["policy_success"] >= 0.8 else
                            "learner" if pref >= 2 / 3 else "reward" if pref <= 1 / 3 else "unclear")
            result.setdefault(str(task), {})[(f"{look}_oracle" if oracle else look) + args.tag] = row
            out.write_text(json.dumps(result, indent=1))
            print(f"task {task} ({look}): policy success {row['policy_success']:.2f} reward {row['policy_reward']:.3f}; "
                  f"{'oracle' if oracle else 'reference goal'} success {row['reference_goal_success']:.2f} reward {row['reference_goal_reward']:.3f} "
                  f"-> {row['limit']}", flush=True)


if __name__ == "__main__":
    main()
