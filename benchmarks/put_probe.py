"""What does the video reward pay in a put: the outcome, or the demonstrators' one motion?

    .venv/bin/python benchmarks/put_probe.py [--classifier builtin|CKPT [CKPT ...]] [--tasks 104 105] [--looks robot hand] [--scenes 8] [--tag T]

The put tasks' motion script (carry the block above its spot, lower it, let go, lift away) is varied
into other motions that also put the block there, each run as an explicit path of the robot's hand
(not an action of the policy's space, so every variant is exactly what it says) on the same held-out
scenes: without the lift away, lowered straight down from the start instead of over and down, let go
from above the spot, lowered slowly. Each is judged by the task's predicate and scored by the video
reward (several --classifier: their geometric-mean ensemble, which may mix video and image
classifiers). A reward that knows the concept pays every success alike; one that knows a single motion pays
the script alone. ``goal_only``: the limits probe's constant goal-only put (no forces: the block
lowered straight down behind / in front of the box, the gripper opening on the way), what stage 1's
goal-only first half can reach; ``goal_only_hold``: the same with the gripper kept shut (the block set down and
held, a failure), so the two say whether the reward pays a goal-only release. Results go to benchmarks/results/put_probe.json, keyed by classifier tag, task and
``<look>_<variant>``.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np


BESIDE = 0.15  # m: how far sideways (towards the block's start) ``put_beside`` moves the whole put


def variants(keys: list) -> dict[str, list]:
    """The put script's four key poses (above the spot, at the spot, let go, lifted) recombined; the
    first six meet the task's predicate, ``hold_on``, ``hold_at_spot`` and ``put_beside`` fail it."""
    from concept2robot.tasks.spec import KeyPose

    above, spot, opened, lift = keys
    return {
        "script": keys,
        "no_lift": [above, spot, opened],
        "straight_down": [spot, opened, lift],
        "straight_down_no_lift": [spot, opened],
        "release_above": [above, KeyPose(0.5, above.pos, 1.0), KeyPose(0.7, np.asarray(above.pos) + [0, 0, 0.1], 1.0)],
        "slow_lower": [above, KeyPose(0.75, spot.pos, 0.0), KeyPose(0.83, spot.pos, 1.0), KeyPose(0.98, lift.pos, 1.0)],
        # failures: the same motion holding on (the block goes back up), lowered onto its spot and held
        # there, and the put 15 cm beside its spot
        "hold_on": [above, spot, replace(opened, opening=0.0), replace(lift, opening=0.0)],
        "hold_at_spot": [above, spot, replace(opened, opening=0.0)],  # lowered onto the spot, never let go
        "put_beside": [replace(k, pos=np.asarray(k.pos) + [0.0, BESIDE, 0.0]) for k in keys],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--classifier", nargs="+", default=["builtin"],
                    help="one checkpoint, or several: their geometric-mean ensemble (video and image members)")
    ap.add_argument("--tasks", type=int, nargs="+", default=[104, 105])
    ap.add_argument("--looks", nargs="+", choices=["robot", "hand", "objects"], default=["robot", "hand"])
    ap.add_argument("--scenes", type=int, default=8, help="held-out test scenes per task")
    ap.add_argument("--tag", default=None, help="key of this classifier's rows (default: the classifiers' names, "
                    "a checkpoint by its run folder, joined by '+')")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "put_probe.json"))
    args = ap.parse_args()

    from concept2robot.learn.single_task import EVAL_SEED_BASE
    from concept2robot.rewards.reward import make_reward, reward_views
    from concept2robot.sim.world import SimConfig, World
    from concept2robot.tasks.registry import get_task
    from concept2robot.tasks.runtime import TaskInstance
    from concept2robot.rewards.training import checkpoint_kind
    from concept2robot.tasks.spec import script_path
    from limits_probe import REFERENCE_GOALS, classifier_key

    if len(args.classifier) > 1:
        reward = make_reward("video", ckpt=args.classifier)
    else:  # one checkpoint: a video or an image (first + last frame) classifier
        reward = make_reward(checkpoint_kind(args.classifier[0]), ckpt=args.classifier[0])
    classifier = " ".join(args.classifier)
    seeds = [EVAL_SEED_BASE + i for i in range(args.scenes)]
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    tag = args.tag or classifier_key(args.classifier)
    command = (f"python benchmarks/put_probe.py --classifier {classifier} --tasks {' '.join(map(str, args.tasks))} "
               f"--looks {' '.join(args.looks)} --scenes {args.scenes}" + (f" --tag {args.tag}" if args.tag else ""))
    for task in args.tasks:
        spec = get_task(task)
        for look in args.looks:
            t0 = time.perf_counter()
            world = World(SimConfig(robot_look=look, views=reward_views(reward)))  # the cameras its members read
            inst = TaskInstance(spec, world, render_every=3)
            records: dict[str, list] = {}
            success: dict[str, list] = {}
            for s in seeds:
                for name, keys in variants(spec.script(inst.reset(s))).items():
                    scene = inst.reset(s)
                    path = script_path(keys, scene.hand_start, scene.opening, inst.model.steps)
                    rec = inst.executor.run_path(path, None, task, s, spec.object_names, spec.graspable,
                                                 scene.opening, spec.probe)
                    records.setdefault(name, []).append(rec)
                    success.setdefault(name, []).append(inst.success(rec, scene))
                if task in REFERENCE_GOALS:  # what a goal-only action can do: lower the block straight, opening on
                    # the way (goal_only), or the same goal with the gripper kept shut (goal_only_hold, a failure)
                    for name, opening in (("goal_only", REFERENCE_GOALS[task][6]), ("goal_only_hold", 0.0)):
                        scene = inst.reset(s)
                        action = np.zeros(inst.model.action_dim, np.float32)
                        action[:7] = REFERENCE_GOALS[task]
                        action[6] = opening
                        rec = inst.run(action)
                        records.setdefault(name, []).append(rec)
                        success.setdefault(name, []).append(inst.success(rec, scene))
            world.close()
            for name, recs in records.items():
                if hasattr(reward, "score_with_members"):  # an ensemble: also what each member paid
                    r, members = reward.score_with_members(recs)
                else:
                    r, members = reward.score(recs), None
                row = {"task": task, "look": look, "variant": name, "classifier": classifier, "scenes": len(seeds),
                       "success": float(np.mean(success[name])), "reward": round(float(r.mean()), 4),
                       "seconds": round(time.perf_counter() - t0, 1), "command": command}
                if members is not None:
                    row["members"] = [round(float(np.nanmean(m)), 4) for m in members]
                result.setdefault(tag, {}).setdefault(str(task), {})[f"{look}_{name}"] = row
                print(f"task {task} {look:5s} {name:22s} success {row['success']:.2f} reward {row['reward']:.3f}"
                      + (f" members {row['members']}" if "members" in row else ""), flush=True)
            out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
