"""Would the reward pay a trained put policy for letting go where it stops?

    .venv/bin/python benchmarks/release_probe.py --runs runs/bench_single/104_video_zoomt52_s0 [...] [--scenes 8]

A put policy that carries the block to the right spot and holds it there fails only on the release. This
runs each run's final policy (CEM on, as in its evaluation) on held-out scenes as it acts, and the same
actions with the gripper's goal opening set to OPENING (the rest of the action, forces included, unchanged),
and scores both with the run's own reward (its classifier(s) and robot look; p, the task class's probability). If the
released variant succeeds and is paid more than the hold by more than the gripper cost, the learner missed
it; if not, the reward does not ask for the release. Results: benchmarks/results/release_probe.json, by run.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

OPENING = 0.7  # the gripper's goal opening of the limits probe's goal-only put (REFERENCE_GOALS)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", nargs="+", required=True, help="run directories of `c2r train single`")
    ap.add_argument("--scenes", type=int, default=8, help="held-out test scenes per run")
    ap.add_argument("--opening", type=float, default=OPENING)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "release_probe.json"))
    args = ap.parse_args()

    from concept2robot.envs.bandit import score_records
    from concept2robot.learn.single_task import (EVAL_SEED_BASE, InitialScenes, SingleTaskConfig, load_policy,
                                                 make_reward_model, object_outcomes, scoring_under)
    from concept2robot.rewards.reward import reward_views
    from concept2robot.sim.world import SimConfig, World
    from concept2robot.tasks.registry import get_task
    from concept2robot.tasks.runtime import TaskInstance

    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    seeds = [EVAL_SEED_BASE + i for i in range(args.scenes)]
    for run in args.runs:
        t0 = time.perf_counter()
        learner, ckpt = load_policy(run)
        cfg = SingleTaskConfig.from_dict(ckpt["config"])
        reward = make_reward_model(cfg)
        scenes = InitialScenes(cfg.task, cfg.robot_look)
        actions = learner.act(scenes.images(seeds), [get_task(cfg.task).template] * len(seeds), explore=False)
        scenes.close()
        released = np.array(actions, copy=True)
        released[:, 6] = args.opening
        world = World(SimConfig(robot_look=cfg.robot_look, views=reward_views(reward)))
        inst = TaskInstance(get_task(cfg.task), world, render_every=3)
        row = {"task": cfg.task, "scenes": len(seeds), "gripper_cost": learner.config.gripper_cost,
               "command": "python benchmarks/release_probe.py --runs " + run + f" --scenes {args.scenes}"}
        for name, acts in (("as_trained", actions), ("released", released)):
            records = []
            for s, a in zip(seeds, acts):
                inst.reset(s)
                records.append(inst.run(np.asarray(a, np.float32)))
            with scoring_under(reward, "prob"):  # p, the class probability, whatever the run trained on
                p = score_records(reward, records)
            row[name] = {"success": float(np.mean([r.extras["success"] for r in records])),
                         "reference_success": float(np.mean([bool(r.extras.get("reference_success")) for r in records])),
                         "p": round(float(np.mean(p)), 4),
                         "held_at_end": float(np.mean([object_outcomes(r)["block"]["held_at_end"] for r in records]))
                         if "block" in get_task(cfg.task).object_names else None,
                         "gripper_goal": round(float(np.mean(acts[:, 6])), 3)}
            print(f"{run} {name:10s} success {row[name]['success']:.2f} (reference {row[name]['reference_success']:.2f})"
                  f" p {row[name]['p']:.3f} held {row[name]['held_at_end']} gripper goal {row[name]['gripper_goal']}",
                  flush=True)
        world.close()
        row["seconds"] = round(time.perf_counter() - t0, 1)
        result[run] = row
        out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
