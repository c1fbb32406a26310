"""Does a trained stage-1 policy read its scene? The spread across held-out scenes of what its actor and
its critic see, and of the goal it acts.

    .venv/bin/python benchmarks/scene_probe.py runs/bench_single/42_video_corner_fn05_s7 [RUN ...] [--scenes 12] [--checkpoint last]

Why: on 42 the policies act the same carry on every scene (`c2r eval --per-episode` prints one goal to the
millimetre), although the block-to-box distance varies by 4 cm and a fixed carry shoves the box where it
is nearest. Per run and network (actor, critic): the vision branch's output (before its LayerNorm) on the
first ``--scenes`` test scenes, as ``spread`` (the mean over features of their std across scenes) relative to
``size`` (the mean |feature|); and the actor's goal's std across the scenes (x, y, z in m). A relative spread
near 0 means the branch outputs a constant: the policy is blind to the scene. ``actor_reads`` says which
embedding the actor's heads read (``DDPGConfig.actor_input``; with "critic" the actor's row is null: its own
encoder is neither trained nor read). Results go to benchmarks/results/scene_probe.json,
keyed by run name and checkpoint.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def spread(features: np.ndarray) -> dict[str, float]:
    """Across-scene std of each feature, averaged, against the features' mean size."""
    s, size = float(features.std(0).mean()), float(np.abs(features).mean())
    return {"spread": round(s, 5), "size": round(size, 5), "relative": round(s / max(size, 1e-12), 4)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", help="stage-1 run directories (c2r train single --out, or runs/bench_single/*)")
    ap.add_argument("--scenes", type=int, default=12, help="held-out test scenes")
    ap.add_argument("--checkpoint", choices=["selected", "best", "last"], default="last")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "scene_probe.json"))
    args = ap.parse_args()

    import torch

    from concept2robot.learn.single_task import EVAL_SEED_BASE, InitialScenes, load_policy
    from concept2robot.tasks.registry import get_task

    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    seeds = [EVAL_SEED_BASE + i for i in range(args.scenes)]
    scenes: dict[tuple[int, str], InitialScenes] = {}
    for run in args.runs:
        learner, ckpt = load_policy(run, args.checkpoint)
        task = int(ckpt["config"]["task"])
        look = ckpt["config"].get("robot_look", "robot")
        if (task, look) not in scenes:
            scenes[(task, look)] = InitialScenes(task, look)
        images = scenes[(task, look)].images(seeds)
        instructions = [get_task(task).template] * len(seeds)
        row: dict = {"task": task, "scenes": len(seeds), "actor_reads": learner.config.actor_input,
                     "command": f"python benchmarks/scene_probe.py {run} --scenes {args.scenes} --checkpoint {args.checkpoint}"}
        with torch.no_grad():
            for name, encoder in (("actor", learner.actor.encoder), ("critic", learner.critic.encoder)):
                if name == "actor" and learner.config.actor_input == "critic":
                    row[name] = None  # its own encoder is never trained nor read: the heads read the critic's
                    continue
                row[name] = spread(encoder.vision(learner._images(images)).float().cpu().numpy())
        goals = learner.act(images, instructions, explore=False, use_cem=False)[:, :3]
        row["goal_std_m"] = [round(float(v), 5) for v in goals.std(0)]
        result.setdefault(Path(run).name, {})[args.checkpoint] = row
        actor = f"{row['actor']['relative']:.4f}" if row["actor"] else "(reads the critic's)"
        print(f"{Path(run).name:32s} actor vision {actor} of its size, critic "
              f"{row['critic']['relative']:.4f}; goal std (m) {row['goal_std_m']} (actor reads: {row['actor_reads']})",
              flush=True)
    for s in scenes.values():
        s.close()
    out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
