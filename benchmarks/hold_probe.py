"""Can a classifier tell a put from the same put never let go, on clips of the demonstrator's own hand?

    .venv/bin/python benchmarks/hold_probe.py --data data/holdprobe_front --classifier builtin runs/X/compact.pt [--tag T]

The data set holds fresh demonstrations of the letting-go tasks and hold-on near misses of the same
tasks (``c2r demos generate --tasks 104 105 --per-task 8 --near-miss-per-task 8 --near-miss-raise 0 0
--seed 99``: the script's path with the gripper never opening, so the block goes back up with the
hand), drawn from a seed no classifier trained on. Each classifier scores every clip with the
probability of its task's class. ``put_probe.py`` asks the same of the robot's episodes; this asks it
in the classifier's own domain, so the two together say whether a failure is the classifier's (it
cannot see the release) or the robot's look (it sees it on the hand, not on the arm).
Results: benchmarks/results/hold_probe.json, keyed by classifier tag, data set and task.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from concept2robot.demos.generate import ID_STRIDE, clip_kind
from concept2robot.demos.sthsth import SthSthDataset
from concept2robot.rewards.training import load_classifier


def class_probability(ckpt: str, data: Path, split: str, tasks: tuple[int, ...] = ()) -> dict[int, list[float]]:
    """task id -> the probability of that task's class for each clip of ``split`` (demos, or the near misses of
    the background split), of ``tasks`` only if given."""
    model, clip = load_classifier(ckpt)
    ds = SthSthDataset(data, split, clip_len=clip.clip_len, size=clip.size, short_side=clip.short_side,
                       sampling=clip.sampling, normalize=clip.normalize)
    out: dict[int, list[float]] = {}
    with torch.no_grad():
        for i in range(len(ds)):
            item = ds[i]
            if item is None:
                continue
            kind, task = clip_kind(int(ds.samples[i][0]) // ID_STRIDE)
            if split == "background" and kind != "near_miss":
                continue
            if tasks and task not in tasks:
                continue
            p = torch.softmax(model(item[0][None].float()), 1)[0, task]
            out.setdefault(task, []).append(float(p))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True, help="a data set with demos (train/validation) and hold-on near misses")
    ap.add_argument("--classifier", nargs="+", required=True, help="checkpoints (or builtin names), each scored alone")
    ap.add_argument("--tasks", type=int, nargs="*", default=[104, 105])
    ap.add_argument("--tag", nargs="*", default=None, help="one key per classifier (default: its run folder)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "hold_probe.json"))
    args = ap.parse_args()
    data = Path(args.data)
    tags = args.tag or [Path(c).parent.name if c.endswith(".pt") else c for c in args.classifier]
    if len(tags) != len(args.classifier):
        raise SystemExit("give one --tag per --classifier")
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    for ckpt, tag in zip(args.classifier, tags):
        demos: dict[int, list[float]] = {}
        for split in ("train", "validation"):
            for task, ps in class_probability(ckpt, data, split, tuple(args.tasks)).items():
                demos.setdefault(task, []).extend(ps)
        holds = class_probability(ckpt, data, "background", tuple(args.tasks))
        rows = {}
        for task in sorted(demos):
            d, h = np.array(demos[task]), np.array(holds.get(task, []))
            # AUC: the chance that a random put is paid more than a random hold-on (0.5: cannot tell)
            auc = float(np.mean([(x > y) + 0.5 * (x == y) for x in d for y in h])) if len(h) else None
            rows[str(task)] = {"put": float(d.mean()), "hold_on": float(h.mean()) if len(h) else None,
                               "put_clips": len(d), "hold_clips": len(h), "auc": auc}
            print(f"{tag:24s} task {task}: put {d.mean():.3f} ({len(d)})  hold on {h.mean():.3f} ({len(h)})  AUC {auc:.2f}")
        result.setdefault(tag, {})[data.name] = {
            **rows, "command": f"python benchmarks/hold_probe.py --data {args.data} --classifier {ckpt} --tag {tag}"}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
