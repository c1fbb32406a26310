"""Paired comparison of two stage-1 rows of benchmarks/results/single_task.json, seed by seed.

    .venv/bin/python benchmarks/compare_rows.py video video_anchor1 [--tasks 40 42] [--metric success|reference|selected|curve|at:EP] [--json]

Why paired: the same (task, seed) under two settings shares its goal-only stage exactly (the runs are
reproducible from the seed), so the difference of a pair is the setting's effect plus the seed's
sensitivity, and the spread between seeds (0.00 to 1.00 on one task) cancels. Only pairs where both
rows hold the seed are compared. It reports how many pairs each row is ahead in, the mean of each
over those pairs, a two-sided sign test on the pairs that differ, and a bootstrap interval of the
mean difference (resampling pairs, seeded), so a claim like "CEM on beats CEM off" can be checked
against the number of pairs behind it. With only a few pairs that differ the percentile interval is
too narrow (it cannot resample differences it never saw): read it beside the sign test and the counts.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "single_task.json"
METRICS = {"success": "per_seed", "reference": "reference_per_seed", "selected": "selected_per_seed"}
CURVE_METRICS = ("curve", "at:EPISODE")  # from the learning curves: their mean, or one evaluation's success
LEVEL = 1e-9  # evaluation success rates are multiples of 1/20; anything closer is the same figure


def sign_test_p(ahead: int, behind: int) -> float:
    """Two-sided exact binomial p-value of ``ahead`` against ``behind`` under p = 1/2."""
    n = ahead + behind
    if n == 0:
        return 1.0
    k = min(ahead, behind)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n
    return min(1.0, 2 * tail)


def seed_values(row: dict, metric: str) -> dict[str, float]:
    """Per-seed figure of one row. ``success``/``reference``/``selected``: the final evaluation (or
    the selected checkpoint's); ``curve``: the mean success over the run's evaluations, the area
    under its learning curve, which rewards learning sooner; ``at:EP``: the success of the
    evaluation after EP episodes (seeds without one there are left out)."""
    if metric in METRICS:
        return dict(row.get(METRICS[metric]) or {})
    curves = row.get("curves") or {}
    if metric == "curve":
        return {s: float(np.mean([pt[1] for pt in c])) for s, c in curves.items() if c}
    if metric.startswith("at:") and metric[3:].isdigit():
        ep = int(metric[3:])
        return {s: float(pt[1]) for s, c in curves.items() for pt in c if int(pt[0]) == ep}
    raise ValueError(f"unknown metric {metric!r}: choose one of {sorted(METRICS) + list(CURVE_METRICS)} "
                     "(at:EP with EP an evaluation's episode count, e.g. at:504)")


def paired_comparison(results: dict, base: str, other: str, metric: str = "success",
                      tasks: list[str] | None = None, bootstrap: int = 10000, seed: int = 0) -> dict:
    """Pairs of (task, seed) present in both rows, and their summary (``other`` minus ``base``)."""
    seed_values({}, metric)  # an unknown metric fails here, before any task is read
    pairs = []
    for task in sorted(tasks or results, key=int):
        if task not in results:
            raise ValueError(f"task {task} has no stage-1 results in {RESULTS.name}")
        a, b = results[task].get(base), results[task].get(other)
        if a is None or b is None:
            continue
        pa, pb = seed_values(a, metric), seed_values(b, metric)
        for s in sorted(set(pa) & set(pb), key=int):
            pairs.append({"task": task, "seed": int(s), base: pa[s], other: pb[s], "diff": pb[s] - pa[s]})
    diffs = np.array([p["diff"] for p in pairs], float)
    ahead, behind = int((diffs > LEVEL).sum()), int((diffs < -LEVEL).sum())
    summary = {"base": base, "other": other, "metric": metric, "pairs": len(pairs),
               "tasks": sorted({p["task"] for p in pairs}, key=int), "other_ahead": ahead,
               "other_behind": behind, "level": len(pairs) - ahead - behind}
    if pairs:
        rng = np.random.default_rng(seed)
        means = diffs[rng.integers(0, len(diffs), (bootstrap, len(diffs)))].mean(axis=1)
        summary.update({
            f"mean_{base}": round(float(np.mean([p[base] for p in pairs])), 4),
            f"mean_{other}": round(float(np.mean([p[other] for p in pairs])), 4),
            "mean_diff": round(float(diffs.mean()), 4),
            "mean_diff_95ci": [round(float(np.quantile(means, 0.025)), 4), round(float(np.quantile(means, 0.975)), 4)],
            "sign_test_p": round(sign_test_p(ahead, behind), 4),
        })
    return {"summary": summary, "pairs": pairs}


def summary_text(c: dict) -> str:
    s = c["summary"]
    if not s["pairs"]:
        return f"`{s['other']}` against `{s['base']}`: no common (task, seed) pairs"
    lo, hi = s["mean_diff_95ci"]
    return (f"`{s['other']}` against `{s['base']}` ({s['metric']}), {s['pairs']} pairs on tasks "
            f"{', '.join(s['tasks'])}: ahead in {s['other_ahead']}, behind in {s['other_behind']}, level in "
            f"{s['level']}; mean {s['mean_' + s['other']]:.3f} against {s['mean_' + s['base']]:.3f}, difference "
            f"{s['mean_diff']:+.3f} (95 % bootstrap interval {lo:+.3f} to {hi:+.3f}); sign test p = {s['sign_test_p']:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="row name, e.g. video")
    ap.add_argument("other", help="row name, e.g. no_cem or video_anchor1")
    ap.add_argument("--tasks", nargs="+", help="restrict to these task ids")
    ap.add_argument("--metric", default="success",
                    help="success: the task's predicate; reference: the reference implementation's; "
                         "selected: the checkpoint the validation reward chose; curve: the mean success over "
                         "the evaluations (learning sooner counts); at:EP: the evaluation after EP episodes")
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    results = json.loads(args.results.read_text())
    rows = {k for kinds in results.values() for k in kinds}
    for name in (args.base, args.other):
        if name not in rows:
            raise SystemExit(f"no row named {name!r} in {args.results}; rows: {', '.join(sorted(rows))}")
    c = paired_comparison(results, args.base, args.other, args.metric, args.tasks)
    if args.json:
        print(json.dumps(c, indent=1))
        return
    print("| task | seed | " + args.base + " | " + args.other + " | difference |\n|---|---|---|---|---|")
    for p in c["pairs"]:
        print(f"| {p['task']} | {p['seed']} | {p[args.base]:.2f} | {p[args.other]:.2f} | {p['diff']:+.2f} |")
    print("\n" + summary_text(c))


if __name__ == "__main__":
    main()
