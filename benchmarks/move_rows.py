"""Rename stage-1 rows of benchmarks/results/single_task.json, on every task, in the order given.

    python benchmarks/move_rows.py video:video_front video_corner_fn05:video

Why: when a setting becomes c2r train single's default, its row takes the plain name (the README's
headline reads the plain rows) and the earlier defaults' row keeps a suffix naming how it differs, so
every comparison stays one between named settings. The run directories keep their names; each seed's
command stays in the entry (``command_per_seed``). A move never overwrites a row, and a row moved to a
plain name (a kind of ``single_task_bench.ROW_KINDS``: ``video``, ``goal_only``, ``success``, ...) must
have run exactly what the defaults run today (``single_task_bench.default_settings``), so that later
seeds of the defaults add to it.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from single_task_bench import ROW_KINDS, default_settings, results_lock

RESULTS = Path(__file__).resolve().parent / "results" / "single_task.json"


def move_rows(result: dict, moves: list[tuple[str, str]]) -> list[str]:
    """Applies ``moves`` (old, new) to ``result`` in place; returns what it did, one line per row moved.
    Raises ValueError, leaving ``result`` as it was, if a target exists or a plain target's settings
    are not today's defaults."""
    staged = json.loads(json.dumps(result))
    done = []
    for old, new in moves:
        tasks = [t for t, rows in staged.items() if old in rows]
        if not tasks:
            raise ValueError(f"no task has a row {old!r}")
        for task in tasks:
            rows = staged[task]
            if new in rows:
                raise ValueError(f"task {task} already has a row {new!r}: move it away first")
            entry = rows.pop(old)
            if new in ROW_KINDS and entry.get("settings") != default_settings(new):
                raise ValueError(f"task {task}: row {old!r} did not run today's defaults of {new!r} "
                                 f"({entry.get('settings')} against {default_settings(new)})")
            entry.setdefault("moved_from", []).append(old)
            rows[new] = entry
            done.append(f"task {task}: {old} -> {new} (seeds {sorted(entry.get('per_seed', {}), key=int)})")
    result.clear()
    result.update(staged)
    return done


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("moves", nargs="+", metavar="OLD:NEW")
    ap.add_argument("--results", default=str(RESULTS))
    args = ap.parse_args()
    moves = []
    for m in args.moves:
        old, sep, new = m.partition(":")
        if not (sep and old and new):
            raise SystemExit(f"expected OLD:NEW, got {m!r}")
        moves.append((old, new))
    out = Path(args.results)
    with results_lock(out):  # a bench may be writing other seeds meanwhile
        result = json.loads(out.read_text())
        try:
            done = move_rows(result, moves)
        except ValueError as e:
            raise SystemExit(str(e)) from None
        partial = out.with_name(out.name + ".partial")
        partial.write_text(json.dumps(result, indent=1))
        partial.replace(out)
    print("\n".join(done))


if __name__ == "__main__":
    main()
