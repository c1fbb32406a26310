"""Something-Something v2 data: the label set, the on-disk layout, a writer and a PyTorch reader.

Layout (the real set's, so a real download and our demonstration videos read the same way)::

    ROOT/labels.json        {"Pushing something from left to right": "93", ...}  (template -> id)
    ROOT/train.json         [{"id": "17", "label": "Pushing red box from left to right",
    ROOT/validation.json      "template": "Pushing [something] from left to right",
                              "placeholders": ["red box"]}, ...]
    ROOT/videos/{id}.webm   (the real set: 20bn-something-something-v2/{id}.webm)

The real set's file names (``something-something-v2-labels.json``, ``something-something-v2-train.json``,
...) are found too, in ROOT or ROOT/labels. Templates in the split files carry brackets
("Pushing [something] ..."), the label file's keys do not: every lookup goes through
:func:`normalize_template`, which drops brackets, case and repeated spaces.

The label set is the 174-class list shipped with the package; class index == label-file id, so
a task's Sth-Sth id (e.g. 93) is directly the classifier's output index.

Preprocessing (:class:`ClipConfig`, :func:`clip_from_frames`) lives here because the dataset and the
reward must transform frames identically: sample ``clip_len`` frames uniformly in time, resize the
short side, crop ``size`` x ``size`` (random when training, centre otherwise), colour jitter when
training, ImageNet normalisation. Never a horizontal flip: it would swap "left to right" and
"right to left" and teach the classifier that they are the same class.
"""
from __future__ import annotations

import difflib
import hashlib
import importlib.resources
import json
import multiprocessing
import os
import re
import tempfile
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from concept2robot.demos.video_io import VideoDecodeError, read_video, write_video

__all__ = [
    "LABELS_RESOURCE",
    "NUM_CLASSES",
    "LabelSet",
    "load_labels",
    "normalize_template",
    "bracket_template",
    "fill_template",
    "ClipConfig",
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "sample_indices",
    "resize_short_side",
    "crop_clip",
    "color_jitter",
    "normalize_clip",
    "clip_from_frames",
    "SthSthWriter",
    "SthSthDataset",
    "collate_clips",
    "find_labels_file",
    "find_split_file",
    "find_video_dir",
    "write_synthetic_sthsth",
]

LABELS_RESOURCE = "data/something-something-v2-labels.json"
NUM_CLASSES = 174
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
SPLITS = {"train": "train", "validation": "validation", "val": "validation", "test": "test", "background": "background"}
# "background": unlabelled clips that show none of the classes (entries hold only an id, as in the
# Sth-Sth test split); the classifier's outlier-exposure term trains on them (rewards.training)


# --------------------------------------------------------------------------------------------
# label set
# --------------------------------------------------------------------------------------------
def normalize_template(text: str) -> str:
    """Canonical key of a template: no brackets, lower case, single spaces, no trailing full stop."""
    text = text.replace("[", "").replace("]", "")
    text = re.sub(r"\s+", " ", text).strip().rstrip(".").strip()
    return text.lower()


def bracket_template(text: str) -> str:
    """The split-file form of a template: placeholders in brackets.

    A template that already has brackets is kept (the real set also brackets "[part]", "[number of]");
    a plain one gets every word "something" bracketed.
    """
    text = re.sub(r"\s+", " ", text).strip()
    if "[" in text:
        return text
    return re.sub(r"\bsomething\b", "[something]", text)


def fill_template(template: str, placeholders: Sequence[str] | None) -> tuple[str, list[str]]:
    """Fill a bracketed template's placeholders in order; returns (label, placeholders).

    ``None`` keeps the bracket words ("something"), so a sample without object names still reads well.
    """
    slots = re.findall(r"\[([^\]]*)\]", template)
    if placeholders is None:
        placeholders = list(slots)
    placeholders = [str(p) for p in placeholders]
    if len(placeholders) != len(slots):
        raise ValueError(
            f"template {template!r} has {len(slots)} placeholder(s) but {len(placeholders)} were given: {placeholders}"
        )
    it = iter(placeholders)
    label = re.sub(r"\[[^\]]*\]", lambda _m: next(it), template)
    return label, placeholders


@dataclass(frozen=True)
class LabelSet:
    """An ordered set of class templates; the index of a template is its label-file id."""

    templates: tuple[str, ...]

    def __post_init__(self):
        keys = [normalize_template(t) for t in self.templates]
        if len(set(keys)) != len(keys):
            raise ValueError("label set has duplicate templates")
        object.__setattr__(self, "_index", {k: i for i, k in enumerate(keys)})

    def __len__(self) -> int:
        return len(self.templates)

    def __iter__(self):
        return iter(self.templates)

    def template(self, class_id: int) -> str:
        if not 0 <= int(class_id) < len(self.templates):
            raise KeyError(f"class id {class_id} outside the label set (0..{len(self.templates) - 1})")
        return self.templates[int(class_id)]

    def id_of(self, template: str) -> int:
        """Class id of a template in any spelling (brackets, case); a clear KeyError otherwise."""
        key = normalize_template(template)
        try:
            return self._index[key]  # type: ignore[attr-defined]
        except KeyError:
            close = difflib.get_close_matches(key, list(self._index), n=3)  # type: ignore[attr-defined]
            hint = f"; closest: {[self.templates[self._index[c]] for c in close]}" if close else ""  # type: ignore[attr-defined]
            raise KeyError(f"template {template!r} is not in the label set{hint}") from None

    def resolve(self, cls: int | str) -> int:
        """A class given as an id (int or digit string) or a template -> its id."""
        if isinstance(cls, (int, np.integer)) or (isinstance(cls, str) and cls.strip().isdigit()):
            cid = int(cls)
            self.template(cid)  # range check
            return cid
        return self.id_of(str(cls))

    def to_json_dict(self) -> dict[str, str]:
        """The real set's labels.json format: template -> id as a string."""
        return {t: str(i) for i, t in enumerate(self.templates)}

    @classmethod
    def from_json_dict(cls, mapping: dict[str, Any]) -> "LabelSet":
        ids = {}
        for template, value in mapping.items():
            ids[int(value)] = template
        if sorted(ids) != list(range(len(ids))):
            raise ValueError("label ids must be 0..N-1 without gaps")
        return cls(tuple(ids[i] for i in range(len(ids))))

    @property
    def fingerprint(self) -> str:
        """Short hash of the normalised templates in order; two label sets agree iff it matches."""
        text = "\n".join(normalize_template(t) for t in self.templates)
        return hashlib.sha1(text.encode()).hexdigest()[:12]


_DEFAULT_LABELS: LabelSet | None = None


def load_labels(path: str | os.PathLike | None = None) -> LabelSet:
    """The label set from a labels.json file, or (no path) the 174 Sth-Sth v2 classes shipped with the package."""
    global _DEFAULT_LABELS
    if path is None:
        if _DEFAULT_LABELS is None:
            text = importlib.resources.files("concept2robot").joinpath(LABELS_RESOURCE).read_text(encoding="utf-8")
            _DEFAULT_LABELS = LabelSet.from_json_dict(json.loads(text))
        return _DEFAULT_LABELS
    with open(path, encoding="utf-8") as fh:
        return LabelSet.from_json_dict(json.load(fh))


# --------------------------------------------------------------------------------------------
# layout
# --------------------------------------------------------------------------------------------
def _first_existing(candidates: Iterable[Path]) -> Path | None:
    for c in candidates:
        if c.exists():
            return c
    return None


def find_labels_file(root: str | os.PathLike) -> Path | None:
    root = Path(root)
    names = ["labels.json", "something-something-v2-labels.json"]
    return _first_existing(d / n for d in (root, root / "labels") for n in names)


def find_split_file(root: str | os.PathLike, split: str) -> Path:
    root = Path(root)
    split = SPLITS.get(split, split)
    names = [f"{split}.json", f"something-something-v2-{split}.json"]
    found = _first_existing(d / n for d in (root, root / "labels") for n in names)
    if found is None:
        raise FileNotFoundError(f"no {split!r} split in {root} (looked for {', '.join(names)} in it and in labels/)")
    return found


def find_video_dir(root: str | os.PathLike, video_dir: str | os.PathLike | None = None) -> Path:
    """``video_dir`` if given (relative to ROOT or absolute), else ROOT/videos, ROOT/20bn-something-something-v2, ROOT."""
    root = Path(root)
    if video_dir is not None:
        vd = Path(video_dir)
        return vd if vd.is_absolute() else root / vd
    return _first_existing([root / "videos", root / "20bn-something-something-v2"]) or root


def _write_json_atomic(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(obj, fh, indent=1, ensure_ascii=False)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# --------------------------------------------------------------------------------------------
# preprocessing
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClipConfig:
    """How a video becomes a network input; stored in every checkpoint so the reward matches training.

    ``short_side`` defaults to ``size * 117 / 84`` (the reference resizes to 117 and crops 84).
    ``sampling`` is "uniform" (``clip_len`` segment centres over the whole video) or "endpoints"
    (first and last frame, for the image classifier; needs ``clip_len == 2``).
    """

    clip_len: int = 16
    size: int = 64
    short_side: int | None = None
    sampling: str = "uniform"
    normalize: bool = True
    mean: tuple[float, float, float] = IMAGENET_MEAN
    std: tuple[float, float, float] = IMAGENET_STD

    def __post_init__(self):
        if self.short_side is None:
            object.__setattr__(self, "short_side", int(round(self.size * 117 / 84)))
        if self.short_side < self.size:
            raise ValueError(f"short_side {self.short_side} is smaller than the crop size {self.size}")
        if self.sampling not in ("uniform", "endpoints"):
            raise ValueError(f"sampling must be 'uniform' or 'endpoints', got {self.sampling!r}")
        if self.sampling == "endpoints" and self.clip_len != 2:
            raise ValueError("endpoints sampling takes exactly 2 frames (clip_len=2)")
        if self.clip_len < 1:
            raise ValueError("clip_len must be >= 1")
        object.__setattr__(self, "mean", tuple(float(m) for m in self.mean))
        object.__setattr__(self, "std", tuple(float(s) for s in self.std))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ClipConfig":
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


def _rand(n: int, generator: torch.Generator | None) -> np.ndarray:
    return torch.rand(n, generator=generator, dtype=torch.float64).numpy()


def sample_indices(
    num_frames: int,
    clip_len: int,
    sampling: str = "uniform",
    jitter: bool = False,
    generator: torch.Generator | None = None,
) -> np.ndarray:
    """Frame indices for a clip: one per equal time segment (its centre, or a random point with jitter).

    Uniform sampling over the whole video makes a 2 s human clip and a 50-frame robot episode look
    alike to the classifier; shorter videos repeat frames, in order.
    """
    if num_frames < 1:
        raise ValueError("video has no frames")
    if sampling == "endpoints":
        if jitter and num_frames > 2:
            m = num_frames // 10
            first, last = (_rand(2, generator) * (m + 1)).astype(int).clip(0, m)
            return np.array([first, num_frames - 1 - last])
        return np.array([0, num_frames - 1])
    edges = np.linspace(0.0, num_frames, clip_len + 1)
    u = _rand(clip_len, generator) if jitter else np.full(clip_len, 0.5)
    pos = edges[:-1] + u * (edges[1:] - edges[:-1])
    return np.floor(pos).astype(int).clip(0, num_frames - 1)


def resize_short_side(frames: torch.Tensor, short_side: int) -> torch.Tensor:
    """(T, 3, H, W) uint8 -> uint8 with min(H, W) == short_side (bilinear, antialiased)."""
    h, w = frames.shape[-2:]
    if min(h, w) == short_side:
        return frames
    scale = short_side / min(h, w)
    new = (max(short_side, int(round(h * scale))), max(short_side, int(round(w * scale))))
    if frames.device.type == "cpu":
        try:  # the uint8 kernel is ~20x faster than going through float on CPU
            return F.interpolate(frames, size=new, mode="bilinear", antialias=True, align_corners=False)
        except (RuntimeError, NotImplementedError):
            pass
    out = F.interpolate(frames.float(), size=new, mode="bilinear", antialias=True, align_corners=False)
    return out.round_().clamp_(0, 255).to(torch.uint8)


def crop_clip(frames: torch.Tensor, size: int, random: bool = False, generator: torch.Generator | None = None) -> torch.Tensor:
    """Square crop of the last two dims: random position when training, centre otherwise.

    Random crops move at most half the short side's slack (short side - size) from the centre on
    both axes, so on a wide frame they stay near the centre crop that evaluation and the reward
    use (the robot camera is fixed; a crop at the far left of a 4:3 frame would show a different
    scene and, on a small data set, stop the classifier from learning at all).
    """
    h, w = frames.shape[-2:]
    if h < size or w < size:
        raise ValueError(f"frames {h}x{w} smaller than crop {size}")
    top, left = (h - size) // 2, (w - size) // 2
    if random:
        slack = (min(h, w) - size) // 2
        if slack > 0:
            dy, dx = (torch.randint(-slack, slack + 1, (2,), generator=generator)).tolist()
            top = min(max(0, top + dy), h - size)
            left = min(max(0, left + dx), w - size)
    return frames[..., top : top + size, left : left + size]


def color_jitter(
    clip: torch.Tensor,
    brightness: float = 0.3,
    contrast: float = 0.3,
    saturation: float = 0.3,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Same random brightness / contrast / saturation for every frame of a (T, 3, H, W) float [0, 1] clip.

    One draw per clip, not per frame: per-frame flicker would be a motion cue that real videos lack.
    """
    f = 1 + (torch.rand(3, generator=generator) * 2 - 1) * torch.tensor([brightness, contrast, saturation])
    clip = clip * f[0]
    mean = clip.mean(dim=(1, 2, 3), keepdim=True)
    clip = (clip - mean) * f[1] + mean
    gray = (0.299 * clip[:, 0:1] + 0.587 * clip[:, 1:2] + 0.114 * clip[:, 2:3])
    clip = (clip - gray) * f[2] + gray
    return clip.clamp_(0, 1)


def normalize_clip(clip: torch.Tensor, cfg: ClipConfig) -> torch.Tensor:
    """uint8 or [0, 1] float clip(s) with channels at dim -4 ((3, T, H, W) or (B, 3, T, H, W)) -> normalised float."""
    x = clip.float()
    if clip.dtype == torch.uint8:
        x = x / 255.0
    shape = (3, 1, 1, 1)
    mean = torch.tensor(cfg.mean, device=x.device).view(shape)
    std = torch.tensor(cfg.std, device=x.device).view(shape)
    return (x - mean) / std


def clip_from_frames(
    frames: np.ndarray | torch.Tensor,
    cfg: ClipConfig,
    augment: bool = False,
    generator: torch.Generator | None = None,
    resized: bool = False,
    normalize: bool | None = None,
) -> torch.Tensor:
    """(K, H, W, 3) uint8 frames -> (3, T, size, size) clip: the single preprocessing path.

    ``resized`` says the frames already have the configured short side (the clip cache stores them
    so). Returns a normalised float clip, or uint8 when ``normalize`` (default ``cfg.normalize``) is off.
    """
    normalize = cfg.normalize if normalize is None else normalize
    frames_t = torch.as_tensor(np.asarray(frames)) if not isinstance(frames, torch.Tensor) else frames
    if frames_t.ndim != 4 or frames_t.shape[-1] != 3 or frames_t.dtype != torch.uint8:
        raise ValueError(f"frames must be (K, H, W, 3) uint8, got {tuple(frames_t.shape)} {frames_t.dtype}")
    idx = sample_indices(frames_t.shape[0], cfg.clip_len, cfg.sampling, jitter=augment, generator=generator)
    x = frames_t[torch.as_tensor(idx)].permute(0, 3, 1, 2)  # (T, 3, H, W)
    if not resized:
        x = resize_short_side(x, cfg.short_side)
    x = crop_clip(x, cfg.size, random=augment, generator=generator)
    if augment:
        xf = color_jitter(x.float() / 255.0, generator=generator)
        if not normalize:
            return (xf * 255).round_().to(torch.uint8).permute(1, 0, 2, 3).contiguous()
        x = xf
    x = x.permute(1, 0, 2, 3).contiguous()  # (3, T, H, W)
    return normalize_clip(x, cfg) if normalize else x


# --------------------------------------------------------------------------------------------
# writer
# --------------------------------------------------------------------------------------------
class SthSthWriter:
    """Adds samples to a dataset in the Sth-Sth v2 layout; safe to stop and restart.

    Each video is written under a temporary name and renamed; the split files are rewritten
    atomically every ``flush_every`` samples (and on :meth:`close`). On start the existing split
    files are read, so counts continue and new ids never collide with old entries or with videos
    that a crash left without an entry.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        video_dir: str | os.PathLike = "videos",
        fps: float = 12.0,
        ext: str = ".webm",
        labels: LabelSet | None = None,
        flush_every: int = 1,
    ):
        self.root = Path(root)
        self.video_dir = find_video_dir(self.root, video_dir)
        self.fps = fps
        self.ext = ext if ext.startswith(".") else "." + ext
        self.flush_every = max(1, int(flush_every))
        self.root.mkdir(parents=True, exist_ok=True)
        self.video_dir.mkdir(parents=True, exist_ok=True)
        labels_file = find_labels_file(self.root)
        if labels_file is not None:
            on_disk = load_labels(labels_file)
            if labels is not None and on_disk.fingerprint != labels.fingerprint:
                raise ValueError(f"{labels_file} holds a different label set than the one given")
            self.labels = on_disk
        else:
            self.labels = labels or load_labels()
            _write_json_atomic(self.root / "labels.json", self.labels.to_json_dict())
        self._entries: dict[str, list[dict]] = {}
        self._paths: dict[str, Path] = {}  # where each split is read from and written back to
        self._dirty: set[str] = set()
        self._pending = 0
        ids: list[int] = []
        for split in ("train", "validation", "background"):
            try:
                path = find_split_file(self.root, split)
                with open(path, encoding="utf-8") as fh:
                    self._entries[split] = list(json.load(fh))
            except FileNotFoundError:
                path = self.root / f"{split}.json"
                self._entries[split] = []
            self._paths[split] = path
            ids += [int(e["id"]) for e in self._entries[split] if str(e["id"]).isdigit()]
        self._known = {str(e["id"]) for es in self._entries.values() for e in es}
        ids += [int(p.stem) for p in self.video_dir.glob(f"*{self.ext}") if p.stem.isdigit()]
        self._next_id = max(ids, default=-1) + 1

    # -- queries ------------------------------------------------------------------------------
    def entries(self, split: str = "train") -> list[dict]:
        return list(self._entries.get(SPLITS.get(split, split), []))

    def count(self, split: str | None = None, template: str | int | None = None) -> int:
        """Samples written so far, optionally of one split and / or one class (id or template)."""
        splits = [SPLITS.get(split, split)] if split else list(self._entries)
        cid = None if template is None else self.labels.resolve(template)
        return sum(
            1
            for s in splits
            for e in self._entries.get(s, [])
            if cid is None or ("template" in e and self.labels.id_of(e["template"]) == cid)
        )

    def counts_by_class(self, split: str = "train") -> dict[int, int]:
        out: dict[int, int] = {}
        for e in self._entries.get(SPLITS.get(split, split), []):
            if "template" not in e:  # background
                continue
            cid = self.labels.id_of(e["template"])
            out[cid] = out.get(cid, 0) + 1
        return out

    def video_path(self, video_id: str | int) -> Path:
        return self.video_dir / f"{video_id}{self.ext}"

    def __len__(self) -> int:
        return sum(len(v) for v in self._entries.values())

    # -- writing ------------------------------------------------------------------------------
    def add(
        self,
        frames: np.ndarray,
        template: str | int | None,
        placeholders: Sequence[str] | None = None,
        split: str = "train",
        video_id: str | int | None = None,
    ) -> str:
        """Write one sample (video + split entry); ``template`` is a template in any spelling or a class id,
        or None for an unlabelled clip of the "background" split.

        Returns the sample's id.
        """
        split = SPLITS.get(split, split)
        if split not in ("train", "validation", "background"):
            raise ValueError(f"split must be 'train', 'validation' or 'background', got {split!r}")
        if (template is None) != (split == "background"):
            raise ValueError("background clips have no template, and every train / validation clip has one")
        if template is None:
            return self._write(frames, split, video_id, {})
        cid = self.labels.resolve(template)
        canonical = self.labels.template(cid)
        given = template if isinstance(template, str) and not template.strip().isdigit() else canonical
        bracketed = bracket_template(given)
        if normalize_template(bracketed) != normalize_template(canonical):
            raise ValueError(f"template {template!r} does not match class {cid} {canonical!r}")
        label, placeholders = fill_template(bracketed, placeholders)
        return self._write(frames, split, video_id, {"label": label, "template": bracketed, "placeholders": placeholders})

    def _write(self, frames: np.ndarray, split: str, video_id: str | int | None, fields: dict) -> str:
        if video_id is None:
            vid = str(self._next_id)
        else:
            vid = str(video_id)
            if vid in self._known:
                raise ValueError(f"sample id {vid} already exists in {self.root}")
        write_video(self.video_path(vid), frames, fps=self.fps)
        self._entries[split].append({"id": vid, **fields})
        self._known.add(vid)
        if vid.isdigit():
            self._next_id = max(self._next_id, int(vid) + 1)
        self._dirty.add(split)
        self._pending += 1
        if self._pending >= self.flush_every:
            self.flush()
        return vid

    def flush(self) -> None:
        """Rewrite the changed split files (atomically)."""
        for split in sorted(self._dirty):
            _write_json_atomic(self._paths[split], self._entries[split])
        self._dirty.clear()
        self._pending = 0

    def close(self) -> None:
        self.flush()

    def __enter__(self) -> "SthSthWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --------------------------------------------------------------------------------------------
# reader
# --------------------------------------------------------------------------------------------
class SthSthDataset(torch.utils.data.Dataset):
    """Clips and class indices (0..173) from a dataset in the Sth-Sth v2 layout (-1 for every clip of
    the unlabelled "background" split).

    Samples whose video is missing are dropped when the dataset is built; videos that fail to
    decode are skipped when first read (``__getitem__`` returns ``None``, :func:`collate_clips`
    drops it). Both raise a warning naming the file and are counted once in :attr:`skipped`, also
    when DataLoader worker processes did the decoding (the failure flags live in shared memory).

    ``cache_dir`` stores each video's frames, already resized to the short side, as ``{id}.npz``
    under a folder named after the short side: decoding VP9 dominates the loading cost, and the
    cached frames still allow temporal jitter and random crops. The cache trusts its files; delete
    it when the videos change.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        split: str = "train",
        clip_len: int = 16,
        size: int = 64,
        train_augment: bool = False,
        cache_dir: str | os.PathLike | None = None,
        classes: Iterable[int | str] | None = None,
        *,
        short_side: int | None = None,
        sampling: str = "uniform",
        normalize: bool = True,
        video_dir: str | os.PathLike | None = None,
        video_ext: str = ".webm",
        labels: LabelSet | None = None,
        check_files: bool = True,
        max_samples: int | None = None,
    ):
        self.root = Path(root)
        self.split = SPLITS.get(split, split)
        self.clip = ClipConfig(clip_len=clip_len, size=size, short_side=short_side, sampling=sampling, normalize=normalize)
        self.train_augment = bool(train_augment)
        labels_file = find_labels_file(self.root)
        self.labels = labels or (load_labels(labels_file) if labels_file else load_labels())
        self.video_dir = find_video_dir(self.root, video_dir)
        self.video_ext = video_ext if video_ext.startswith(".") else "." + video_ext
        self.cache_dir = Path(cache_dir) / f"short{self.clip.short_side}" if cache_dir else None
        self.classes = None if classes is None else sorted({self.labels.resolve(c) for c in classes})
        split_file = find_split_file(self.root, self.split)
        with open(split_file, encoding="utf-8") as fh:
            entries = json.load(fh)
        keep = None if self.classes is None else set(self.classes)
        self.samples: list[tuple[str, Path, int]] = []
        missing: list[str] = []
        for e in entries:
            if self.split == "background":  # unlabelled: target -1 (see rewards.training, outlier exposure)
                cid = -1
            elif "template" not in e:
                raise ValueError(f"{split_file}: entry {e.get('id')} has no template (an unlabelled test split?)")
            else:
                cid = self.labels.id_of(e["template"])
            if keep is not None and cid >= 0 and cid not in keep:
                continue
            path = self.video_dir / f"{e['id']}{self.video_ext}"
            if check_files and not path.is_file():
                missing.append(str(path))
                continue
            self.samples.append((str(e["id"]), path, cid))
            if max_samples is not None and len(self.samples) >= max_samples:
                break
        if missing:
            shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
            warnings.warn(f"{self.split}: skipping {len(missing)} sample(s) whose video is missing: {shown}", stacklevel=2)
        self.missing = len(missing)
        self._missing_ids = [Path(m).stem for m in missing]
        # one shared byte per sample, set when its video fails to decode: DataLoader workers (and
        # later epochs' workers) see it too, so each bad video is reported and counted once
        self._bad = multiprocessing.RawArray("b", max(1, len(self.samples)))

    @property
    def skipped(self) -> int:
        """Samples skipped so far: missing videos plus videos that failed to decode."""
        return self.missing + int(self._bad_mask().sum())

    @property
    def skipped_ids(self) -> list[str]:
        """Ids of the skipped samples (missing first, then those that failed to decode)."""
        return self._missing_ids + [self.samples[i][0] for i in np.flatnonzero(self._bad_mask())]

    def _bad_mask(self) -> np.ndarray:
        return np.frombuffer(self._bad, dtype=np.int8)[: len(self.samples)]

    def __len__(self) -> int:
        return len(self.samples)

    def targets(self) -> list[int]:
        return [s[2] for s in self.samples]

    def class_counts(self) -> dict[int, int]:
        out: dict[int, int] = {}
        for _, _, c in self.samples:
            out[c] = out.get(c, 0) + 1
        return out

    def _frames(self, vid: str, path: Path) -> tuple[np.ndarray, bool]:
        """Decoded frames and whether they are already resized (cache hit or fill)."""
        if self.cache_dir is None:
            return read_video(path), False
        cached = self.cache_dir / f"{vid}.npz"
        if cached.is_file():
            try:
                with np.load(cached) as z:
                    return z["frames"], True
            except Exception:  # a damaged cache file: rebuild it
                pass
        frames = read_video(path)
        t = resize_short_side(torch.from_numpy(frames).permute(0, 3, 1, 2), self.clip.short_side)
        frames = t.permute(0, 2, 3, 1).contiguous().numpy()
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{vid}.", suffix=".npz", dir=self.cache_dir)
        os.close(fd)
        try:
            np.savez(tmp, frames=frames)
            os.replace(tmp, cached)
        except OSError:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return frames, True

    def __getitem__(self, i: int) -> tuple[torch.Tensor, int] | None:
        i = range(len(self.samples))[i]  # negative indices, IndexError past the end
        vid, path, cid = self.samples[i]
        if self._bad[i]:
            return None
        try:
            frames, resized = self._frames(vid, path)
            clip = clip_from_frames(frames, self.clip, augment=self.train_augment, resized=resized)
        except VideoDecodeError as exc:
            self._bad[i] = 1
            warnings.warn(f"skipping sample {vid}: {exc}", stacklevel=2)
            return None
        return clip, cid


def collate_clips(batch: list[tuple[torch.Tensor, int] | None]) -> tuple[torch.Tensor, torch.Tensor] | None:
    """Stack (clip, label) pairs, dropping skipped samples; ``None`` when the whole batch was skipped."""
    batch = [b for b in batch if b is not None]
    if not batch:
        return None
    clips = torch.stack([b[0] for b in batch])
    labels = torch.tensor([b[1] for b in batch], dtype=torch.long)
    return clips, labels


# --------------------------------------------------------------------------------------------
# synthetic data (tests, smoke runs)
# --------------------------------------------------------------------------------------------
_MOTIONS = {  # template key phrase -> image-space direction (dx, dy, growth) of the moving square
    "from left to right": (1.0, 0.0, 0.0),
    "from right to left": (-1.0, 0.0, 0.0),
    "moving something up": (0.0, -1.0, 0.0),
    "moving something down": (0.0, 1.0, 0.0),
    "towards the camera": (0.0, 0.0, 1.0),
    "away from the camera": (0.0, 0.0, -1.0),
}


def _motion_for(template: str) -> tuple[float, float, float]:
    key = normalize_template(template)
    for phrase, motion in _MOTIONS.items():
        if phrase in key:
            return motion
    raise ValueError(f"no synthetic motion for {template!r}; known phrases: {list(_MOTIONS)}")


def _synthetic_clip(motion: tuple[float, float, float], frames: int, height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    dx, dy, grow = motion
    bg = rng.integers(20, 120, 3)
    out = np.empty((frames, height, width, 3), np.uint8)
    out[:] = bg
    # a static distractor so "something moved" is not the whole signal
    ds = int(rng.integers(10, 18))
    dyp, dxp = int(rng.integers(0, height - ds)), int(rng.integers(0, width - ds))
    dcol = rng.integers(120, 256, 3)
    s0 = int(rng.integers(14, 24))
    travel = rng.uniform(0.45, 0.6)
    cx0 = width / 2 - dx * travel * width / 2 + rng.uniform(-8, 8)
    cy0 = height / 2 - dy * travel * height / 2 + rng.uniform(-8, 8)
    col = rng.integers(150, 256, 3)
    for k in range(frames):
        t = k / max(1, frames - 1)
        cx = cx0 + dx * travel * width * t
        cy = cy0 + dy * travel * height * t
        s = s0 * (1 + 0.8 * grow * t) if grow >= 0 else s0 * (1 + 0.5 * grow * t)
        y0, y1 = int(max(0, cy - s / 2)), int(min(height, cy + s / 2))
        x0, x1 = int(max(0, cx - s / 2)), int(min(width, cx + s / 2))
        out[k, dyp : dyp + ds, dxp : dxp + ds] = dcol
        out[k, y0:y1, x0:x1] = col
    noise = rng.integers(-6, 7, out.shape)
    return np.clip(out.astype(np.int16) + noise, 0, 255).astype(np.uint8)


def write_synthetic_sthsth(
    root: str | os.PathLike,
    class_ids: Sequence[int] = (93, 94, 45),
    train_per_class: int = 8,
    val_per_class: int = 3,
    frames: int = 16,
    height: int = 120,
    width: int = 160,
    seed: int = 0,
    background: int = 0,
) -> SthSthWriter:
    """A tiny, easy data set of moving squares in the Sth-Sth layout (real label ids and templates).

    Only motions a square can show are supported (left/right, up/down, towards/away from the
    camera); it exists so tests and smoke runs exercise the real file formats end to end.
    ``background``: that many unlabelled clips of squares that stay still ("background" split).
    """
    rng = np.random.default_rng(seed)
    labels = load_labels()
    with SthSthWriter(root, flush_every=10_000) as writer:
        for split, n in (("train", train_per_class), ("validation", val_per_class)):
            for i in range(n):
                for cid in class_ids:
                    template = labels.template(cid)
                    clip = _synthetic_clip(_motion_for(template), frames, height, width, rng)
                    n_slots = len(re.findall(r"\[", bracket_template(template)))
                    names = [f"{c} square" for c in ("red", "blue", "green")[:n_slots]]
                    writer.add(clip, template, names, split=split)
        for _ in range(background):
            writer.add(_synthetic_clip((0.0, 0.0, 0.0), frames, height, width, rng), None, split="background")
    return writer
