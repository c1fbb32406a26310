"""Learning curves of the stage-1 headline rows: success on the held-out scenes against training episodes.

Reads benchmarks/results/single_task.json (written by single_task_bench.py) and draws, for each of the 8
Table I tasks, one panel with a line per row (mean over its seeds, each seed faint) and the paper's
single-task expert as a dashed level. Rows: the defaults' ``video``, ``goal_only`` and ``success`` (the
earlier defaults' row where today's has no seed yet, as in the README's headline table), ``video_acost20``
(action cost 0.2 and no workspace cost, the defaults of sessions 37-48), ``video_front``
(the front camera's classifier alone at the full force noise, the defaults of sessions 26-36) and
``video_p`` (p in both stages, the defaults before session 26, when the forces stage moved to log p),
so the effect of each default change stays visible.
Writes benchmarks/results/single_task_curves.png.

    python benchmarks/plot_learning_curves.py
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from update_readme import PAPER_SINGLE_TASK, RESULTS, headline_entry

ROWS = {"video": "video (defaults: workspace cost, action cost 0.05)",
        "video_acost20": "video, action cost 0.2 (sessions 37-48)",
        "video_front": "video, front camera alone (sessions 26-36)",
        "video_p": "video, p in both stages (before 26)", "goal_only": "goal-only (H1)",
        "success": "success predicate (H3)"}
COLOURS = dict(zip(ROWS, ("C0", "C4", "C7", "C3", "C2", "C1")))


def mean_curve(curves: dict[str, list]) -> tuple[np.ndarray, np.ndarray]:
    """Episodes and mean success over the seeds, on the episodes every seed evaluated."""
    common = sorted(set.intersection(*(set(ep for ep, _, _ in c) for c in curves.values())))
    by_seed = [{ep: sr for ep, sr, _ in c} for c in curves.values()]
    return np.array(common), np.array([np.mean([s[ep] for s in by_seed]) for ep in common])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--results", default=str(RESULTS / "single_task.json"))
    ap.add_argument("--out", default=str(RESULTS / "single_task_curves.png"))
    args = ap.parse_args()

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = json.loads(Path(args.results).read_text())
    fig, axes = plt.subplots(2, 4, figsize=(16, 7), sharex=True, sharey=True)
    for ax, task in zip(axes.flat, PAPER_SINGLE_TASK):
        kinds = s.get(task, {})
        for row, label in ROWS.items():
            e, mark = headline_entry(kinds, row)
            if not e or not e.get("curves"):
                continue
            for c in e["curves"].values():
                ax.plot([p[0] for p in c], [p[1] for p in c], color=COLOURS[row], alpha=0.2, lw=1)
            eps, mean = mean_curve(e["curves"])
            ax.plot(eps, mean, color=COLOURS[row], lw=2, marker="o", ms=3,
                    label=f"{label}{' ' + mark if mark else ''}, {len(e['curves'])} seeds")
        ax.axhline(PAPER_SINGLE_TASK[task], color="k", ls="--", lw=1, label="paper's expert")
        ax.set_title(task, fontsize=10)
        ax.set_ylim(-0.03, 1.03)
        ax.legend(fontsize=6, loc="best")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("training episodes")
    for ax in axes[:, 0]:
        ax.set_ylabel("success, 20 held-out scenes")
    fig.suptitle("Stage 1 on the Table I tasks (‡: the defaults before the action cost joined them)", fontsize=11)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
