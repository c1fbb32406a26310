"""Demonstration yield per task (kept / attempted) for the whole suite; writes benchmarks/results/demo_yield.json.

    .venv/bin/python benchmarks/demo_yield.py --attempts 10
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time
from pathlib import Path

from concept2robot.demos.generate import AttemptJob, _attempt_job, _worker_init
from concept2robot.tasks.registry import task_ids


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--attempts", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "demo_yield.json"))
    args = ap.parse_args()
    jobs = [AttemptJob(t, i, 0) for t in task_ids() for i in range(args.attempts)]
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers, initializer=_worker_init) as pool:
        results = pool.map(_attempt_job, jobs, chunksize=2)
    elapsed = time.perf_counter() - t0
    table = {}
    for r in results:
        row = table.setdefault(str(r["task"]), {"attempts": 0, "kept": 0})
        row["attempts"] += 1
        row["kept"] += int(r["success"])
    for row in table.values():
        row["yield"] = row["kept"] / row["attempts"]
    low = sorted((int(t) for t, r in table.items() if r["yield"] < 0.5))
    below = sorted((int(t) for t, r in table.items() if r["yield"] < 0.7))
    out = {"command": f"python benchmarks/demo_yield.py --attempts {args.attempts} --workers {args.workers}",
           "seconds": elapsed, "attempts_per_s": len(jobs) / elapsed, "workers": args.workers,
           "attempts": args.attempts, "tasks": table, "yield_below_0.5": low, "yield_below_0.7": below}
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"{len(jobs)} attempts in {elapsed:.0f} s; yield < 0.5 on {low}")


if __name__ == "__main__":
    main()
