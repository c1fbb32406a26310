"""`c2r demos merge`: several data sets in the Sth-Sth v2 layout as one, for one classifier.

Why: a data set holds one way of making each kind of clip (``near_miss.json``, ``camera.json``, ...), so that
a resumed ``c2r demos generate`` never mixes two; a classifier that must deny a task two different spoilt
motions (a put that is never let go, and a put turned off its direction) needs both in its background split.
Make each in its own data set, then merge them. The sources must agree on what a classifier records of its
data (label set, camera, actor); the near-miss and motion styles of each source are kept in ``merged.json``.
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from ..sim.record import MAIN_VIEW
from .generate import ID_STRIDE, dataset_actor, dataset_camera
from .sthsth import SPLITS, find_labels_file, find_split_file, find_video_dir, load_labels

MERGED_FILE = "merged.json"
SPLIT_NAMES = ("train", "validation", "background")
KEPT_STYLES = ("near_miss.json", "motion.json")  # how each source made its clips (kept per source)


def _read_json(path: Path):
    return json.loads(path.read_text()) if path.exists() else None


def _entries(root: Path, split: str) -> list[dict]:
    try:
        return list(json.loads(find_split_file(root, split).read_text()))
    except FileNotFoundError:
        return []


def _new_id(vid: str, taken: set[str], next_attempt: dict[int, int]) -> str:
    """``vid`` when free, else the next free attempt in its clip-id block (``task`` * ID_STRIDE + attempt, the
    block saying what kind of clip it is and which task: ``generate.clip_kind``); other ids get a suffix."""
    if vid not in taken:
        return vid
    if vid.isdigit():
        block = int(vid) // ID_STRIDE
        attempt = next_attempt.get(block, 0)
        while str(block * ID_STRIDE + attempt) in taken:
            attempt += 1
        if attempt >= ID_STRIDE:
            raise ValueError(f"clip-id block {block} is full ({ID_STRIDE} clips)")
        next_attempt[block] = attempt + 1
        return str(block * ID_STRIDE + attempt)
    k = 1
    while f"{vid}_{k}" in taken:
        k += 1
    return f"{vid}_{k}"


def _place(src: Path, dst: Path, link: bool) -> None:
    """A hard link to ``src`` at ``dst`` where ``link`` and the file system allow it, else a copy."""
    if link:
        try:
            os.link(src, dst)
            return
        except OSError:  # another file system, or links not supported
            pass
    shutil.copy2(src, dst)


def merge_datasets(sources: list[str | os.PathLike], out: str | os.PathLike, link: bool = True) -> dict:
    """Copy (hard-link where the file system allows, with ``link``) every clip of ``sources`` into the new data
    set ``out``, each in its split; a clip whose id is taken gets the next free id of its kind and task.
    Returns a summary: clips per split and per source, and the ids that moved."""
    srcs = [Path(s) for s in sources]
    out = Path(out)
    if len(srcs) < 2:
        raise ValueError("merge needs at least two source data sets")
    for s in srcs:
        if not s.is_dir() or find_labels_file(s) is None:
            raise ValueError(f"{s} is not a data set in the Sth-Sth v2 layout (no labels file)")
        if s.resolve() == out.resolve():
            raise ValueError(f"--out {out} is one of the sources; merge into a new directory")
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"{out} exists and is not empty; merge into a new directory")
    labels = [load_labels(find_labels_file(s)) for s in srcs]
    for s, lab in zip(srcs[1:], labels[1:]):
        if lab.fingerprint != labels[0].fingerprint:
            raise ValueError(f"{s} has another label set than {srcs[0]}; a classifier needs one")
    filmed = {str(s): {"camera": dataset_camera(s) or MAIN_VIEW, "actor": dataset_actor(s)} for s in srcs}
    if len({json.dumps(v, sort_keys=True) for v in filmed.values()}) > 1:
        raise ValueError(f"the sources are filmed differently ({filmed}): a classifier's clips must all come "
                         "from one camera and show the actor alike; regenerate one of them with the other's "
                         "--camera / --hide-actor")

    (out / "videos").mkdir(parents=True)
    shutil.copy2(find_labels_file(srcs[0]), out / "labels.json")
    if any((s / "camera.json").exists() for s in srcs):
        (out / "camera.json").write_text(json.dumps({"camera": filmed[str(srcs[0])]["camera"]}) + "\n")
    if any((s / "actor.json").exists() for s in srcs):
        (out / "actor.json").write_text(json.dumps({"actor": filmed[str(srcs[0])]["actor"]}) + "\n")
    taken: set[str] = set()
    next_attempt: dict[int, int] = {}
    merged = {split: [] for split in SPLIT_NAMES}
    record = {"sources": [], "moved": {}}
    for s in srcs:
        video_dir = find_video_dir(s)
        videos = {Path(f.name).stem: Path(f.path) for f in os.scandir(video_dir) if f.is_file()}
        per_split = {}
        for split in SPLIT_NAMES:
            entries = _entries(s, split)
            per_split[split] = len(entries)
            for e in entries:
                vid = str(e["id"])
                src = videos.get(vid)
                if src is None:
                    raise FileNotFoundError(f"{s}: the {split} clip {vid} has no video in {video_dir}")
                new = _new_id(vid, taken, next_attempt)
                taken.add(new)
                if new != vid:
                    record["moved"].setdefault(str(s), {})[vid] = new
                dst = out / "videos" / f"{new}{src.suffix}"
                _place(src, dst, link)
                merged[split].append({**e, "id": new})
        record["sources"].append({"path": str(s), "clips": per_split,
                                  **{name.removesuffix(".json"): _read_json(s / name) for name in KEPT_STYLES}})
    for split, entries in merged.items():
        if entries or split == "train":
            (out / f"{SPLITS[split]}.json").write_text(json.dumps(entries))
    (out / MERGED_FILE).write_text(json.dumps(record, indent=1) + "\n")
    return {"out": str(out), "clips": {split: len(v) for split, v in merged.items()},
            "sources": record["sources"], "moved": sum(len(v) for v in record["moved"].values())}


def refuse_merged(out: str | os.PathLike) -> None:
    """``c2r demos generate`` cannot resume a merged data set: its clips were made several ways, and its
    yield table is its sources'. Raise a clear error instead."""
    out = Path(out)
    if (out / MERGED_FILE).exists():
        raise ValueError(f"{out} is a merged data set (`c2r demos merge`); generate into one of its sources "
                         f"({', '.join(s['path'] for s in json.loads((out / MERGED_FILE).read_text())['sources'])}) "
                         "or a new --out, then merge again")


__all__ = ["merge_datasets", "refuse_merged", "MERGED_FILE"]
