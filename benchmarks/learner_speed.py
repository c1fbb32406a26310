"""Learner throughput: milliseconds per DDPG+CEM update and per acting call, on this machine's CPU.

Why: with 2 updates per episode the learner's gradient steps are most of a stage-1 run's wall time
(the rollouts, rendering and reward take ~0.14 s per episode; see the README), so this is the figure to
watch when the networks or the update change. Random uint8 images and rewards are enough: the cost
does not depend on their values.

    python benchmarks/learner_speed.py [--vision compact resnet18] [--threads 2] [--steps 20] [--tag NAME]

Writes benchmarks/results/learner_speed.json (keyed by vision, goal-only, threads and tag).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from concept2robot.learn.ddpg import DDPGCEM, DDPGConfig
from concept2robot.provenance import code_version

RESULTS = Path(__file__).resolve().parent / "results" / "learner_speed.json"
INSTRUCTION = "Moving something closer to something"


def measure(vision: str, goal_only: bool, threads: int, steps: int, batch_size: int, rollout_batch: int) -> dict:
    torch.set_num_threads(threads)
    learner = DDPGCEM(DDPGConfig(vision=vision, goal_only=goal_only, gripper_cost=0.1, warmup_episodes=0,
                                 batch_size=batch_size))
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (batch_size, 120, 160, 3), dtype=np.uint8)
    tokens = learner.language.encode([INSTRUCTION] * batch_size)
    batch = {"images": images, "instructions": tokens, "actions": learner.random_actions(batch_size),
             "rewards": rng.random(batch_size).astype(np.float32)}
    for _ in range(4):  # warm-up: allocator, oneDNN primitive cache
        learner.update(batch)
    t0 = time.perf_counter()
    for _ in range(steps):
        learner.update(batch)
    update_ms = (time.perf_counter() - t0) / steps * 1000
    act_images = images[:rollout_batch]
    act_tokens = learner.language.encode([INSTRUCTION] * rollout_batch)
    learner.act(act_images, act_tokens, explore=True)
    act_calls = max(3, steps // 4)
    t0 = time.perf_counter()
    for _ in range(act_calls):
        learner.act(act_images, act_tokens, explore=True)
    act_ms = (time.perf_counter() - t0) / act_calls * 1000
    return {"vision": vision, "goal_only": goal_only, "threads": threads, "batch_size": batch_size,
            "update_ms": round(update_ms, 1), "updates_per_s": round(1000 / update_ms, 2),
            "rollout_batch": rollout_batch, "act_with_cem_ms": round(act_ms, 1),
            "actor_update_every": learner.config.actor_update_every}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vision", nargs="+", default=["compact"], choices=["compact", "resnet18"])
    p.add_argument("--forces", action="store_true", help="the full 350-d action (default: goal-only, the headline setting)")
    p.add_argument("--threads", nargs="+", type=int, default=[2])
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--rollout-batch", type=int, default=8)
    p.add_argument("--tag", default="", help="suffix for the result keys (e.g. 'before')")
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args()
    result = json.loads(args.out.read_text()) if args.out.exists() else {}
    command = "python benchmarks/learner_speed.py " + " ".join(sys.argv[1:])
    for vision in args.vision:
        for threads in args.threads:
            row = measure(vision, not args.forces, threads, args.steps, args.batch_size, args.rollout_batch)
            row.update(command=command, code=code_version(), cpu=platform.processor() or platform.machine(), torch=torch.__version__)
            key = f"{vision}_{'goal_only' if not args.forces else 'forces'}_t{threads}{('_' + args.tag) if args.tag else ''}"
            result[key] = row
            print(f"{key}: {row['update_ms']} ms per update ({row['updates_per_s']}/s), "
                  f"act with CEM (batch {row['rollout_batch']}) {row['act_with_cem_ms']} ms", flush=True)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
