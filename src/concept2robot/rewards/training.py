"""Training, evaluating and loading the video / image classifiers that define the reward.

Optimiser: Adam (lr 1e-3) by default, because it trains every arch here without tuning on the
small demonstration sets a CPU run produces; ``optimizer="sgd"`` gives the reference's recipe
(lr 0.01, momentum 0.9, weight decay 1e-5) for long runs on the real set. Either way the learning
rate is halved when the validation loss (train loss without a validation split) stops improving
for two epochs, as in the reference.

Determinism: every epoch reseeds torch from (seed, epoch) and shuffles with its own generator,
so a run resumed from its checkpoint after epoch k continues exactly as the uninterrupted run
(on the same device and worker count).

Checkpoint (torch.save dict, loadable with ``weights_only=True``): format, arch, arch_kwargs,
num_classes, labels (templates in id order) and their fingerprint, clip (:class:`ClipConfig`),
config (the training arguments), epoch, model, optimizer, scheduler, history. It is rewritten
atomically after every epoch.
"""
from __future__ import annotations

import math
import os
import random
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from concept2robot.demos.sthsth import ClipConfig, LabelSet, SthSthDataset, collate_clips, find_split_file
from concept2robot.demos.generate import ACTOR_HIDDEN, ACTOR_SHOWN, ID_STRIDE, clip_kind, dataset_actor, dataset_camera
from concept2robot.rewards.classifiers import ARCHS, default_clip, is_image_arch, make_classifier
from concept2robot.rewards.robot_negatives import negative_class_loss
from concept2robot.sim.record import MAIN_VIEW

__all__ = [
    "CHECKPOINT_FORMAT",
    "CheckpointMismatchError",
    "train_classifier",
    "evaluate_classifier",
    "load_classifier",
    "checkpoint_info",
]

CHECKPOINT_FORMAT = "concept2robot.classifier/1"


class CheckpointMismatchError(ValueError):
    """A classifier checkpoint that does not fit what the caller needs; ``field`` names the mismatch."""

    def __init__(self, path: str | os.PathLike, field: str, found: Any, expected: Any, hint: str = ""):
        self.path, self.field, self.found, self.expected = str(path), field, found, expected
        msg = f"classifier checkpoint {self.path}: {field} mismatch: checkpoint has {found!r}, expected {expected!r}"
        super().__init__(msg + (f" ({hint})" if hint else ""))


# --------------------------------------------------------------------------------------------
# checkpoint helpers
# --------------------------------------------------------------------------------------------
def _save_atomic(obj: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


BUILTIN = "builtin"  # the name that stands for the classifier shipped with the package
BUILTIN_SIDE = "builtin-side"  # the shipped classifier of the side camera's view
BUILTIN_CORNER = "builtin-corner"  # the shipped classifier of a camera at the table's front-left corner
CORNER_CAMERA = "1,0.65,0.7:0.5,0.05,0.05"  # its pose (sim.world.camera_named): eye:target in metres
BUILTIN_CLOSE = "builtin-close"  # the shipped classifier of a camera close to the puts, on the robot's right
CLOSE_CAMERA = "0.52,-0.42,0.4:0.52,0.04,0.03"  # its pose: 0.46 m from the put, aimed at the table

# Each shipped name -> its file in the package's data folder; how each was made is in its ``config``.
# builtin-side and builtin-corner are the builtin fine-tuned for 10 epochs on the same kind of
# demonstrations filmed from that camera (``c2r demos generate --camera ...``); with the builtin each makes
# a reward that sees motion along the front camera's axis (``--classifier builtin builtin-side``;
# docs/stage1-findings.md, sessions 27-28). The corner one also sees the pulls' axis at an angle, which
# the side camera looks along. builtin-close (session 52, `cls80zoomt`) is the builtin fine-tuned for 24 epochs
# on clips from the close camera with the letting-go tasks' hold-on near misses and the puts (104, 105)
# turned off their line, so it pays a put behind the box, let go, above a hold or a put beside it
# (benchmarks/results/put_probe.json); an experiment's reward for the puts, not a default.
SHIPPED = {BUILTIN: "classifier_80tasks_bg.pt", BUILTIN_SIDE: "classifier_80tasks_side.pt",
           BUILTIN_CORNER: "classifier_80tasks_corner.pt", BUILTIN_CLOSE: "classifier_80tasks_close.pt"}
SHIPPED_DIR = Path(__file__).resolve().parent.parent / "data"


def builtin_classifier_path() -> Path:
    """The shipped reward model: the compact video classifier of all 80 tasks, trained with outlier
    exposure on hand demonstrations (README, "Measured figures"; how it was made is in its
    ``config``). Why ship one: a classifier trained in a few minutes on a handful of classes is
    fooled at once (measured with `c2r demo --train-classifier`), and nothing can be downloaded.
    Why all 80 classes: the motions that fool a 20-class reward (throwing the held object, dropping
    it) are classes of their own here, so they take the probability away from the task's class."""
    return SHIPPED_DIR / SHIPPED[BUILTIN]


def resolve_checkpoint(path: str | os.PathLike) -> Path:
    """A ``SHIPPED`` name (``"builtin"``, ``"builtin-side"``, ``"builtin-corner"``, ``"builtin-close"``) -> its file;
    anything else is a path."""
    return SHIPPED_DIR / SHIPPED[str(path)] if str(path) in SHIPPED else Path(path)


def _read_checkpoint(path: str | os.PathLike) -> dict:
    path = resolve_checkpoint(path)
    if not path.is_file():
        raise FileNotFoundError(f"classifier checkpoint not found: {path}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ValueError(f"cannot read classifier checkpoint {path}: {exc}") from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        found = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise CheckpointMismatchError(path, "format", found, CHECKPOINT_FORMAT, "not a concept2robot classifier checkpoint")
    return ckpt


def export_classifier(src: str | os.PathLike, dst: str | os.PathLike, half: bool = True) -> Path:
    """A checkpoint for inference only: no optimiser or scheduler state, weights in float16 when
    ``half`` (they load back into float32; rewards change by < 1e-3). About a third of the size."""
    data = _read_checkpoint(src)
    keep = {k: v for k, v in data.items() if k not in ("optimizer", "scheduler")}
    if half:
        keep["model"] = {k: v.half() if v.is_floating_point() else v for k, v in data["model"].items()}
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    torch.save(keep, dst)
    return dst


def _label_difference(found: list[str], expected: LabelSet) -> str:
    if len(found) != len(expected):
        return f"{len(found)} labels vs {len(expected)}"
    other = LabelSet(tuple(found))
    for i, (a, b) in enumerate(zip(other.templates, expected.templates)):
        if LabelSet((a,)).fingerprint != LabelSet((b,)).fingerprint:
            return f"first difference at id {i}: {a!r} vs {b!r}"
    return "same templates"


def _check_labels(path, ckpt_labels: list[str], expected: LabelSet) -> None:
    fp = LabelSet(tuple(ckpt_labels)).fingerprint
    if fp != expected.fingerprint:
        raise CheckpointMismatchError(
            path, "label set", f"labels {fp}", f"labels {expected.fingerprint}", _label_difference(ckpt_labels, expected)
        )


def checkpoint_info(path: str | os.PathLike) -> dict:
    """Everything in a checkpoint except the weights and optimiser state (for reports and checks)."""
    ckpt = _read_checkpoint(path)
    return {k: v for k, v in ckpt.items() if k not in ("model", "optimizer", "scheduler")}


def check_knows_task(ckpt: str | os.PathLike, task_id: int) -> None:
    """Raise ValueError when the checkpoint was trained without a single video of ``task_id``: its
    score for that class would mean nothing, and a learner would climb noise. Checkpoints made before
    ``trained_classes`` was recorded pass unchecked."""
    trained = checkpoint_info(ckpt).get("config", {}).get("trained_classes")
    if trained is not None and int(task_id) not in trained:
        raise ValueError(
            f"classifier {ckpt} was not trained on task {task_id} (its {len(trained)} classes: {trained[:12]}"
            f"{' ...' if len(trained) > 12 else ''}); train one whose data set has that task "
            f"(`c2r demos generate --tasks {task_id} ...`, then `c2r classifier train`), or use `--classifier builtin`")


def check_look_fits(ckpt: str | os.PathLike, robot_look: str) -> None:
    """Raise ValueError when a classifier and the robot's look disagree about drawing who acts: one trained
    on clips that hide the demonstrator (``c2r demos generate --hide-actor``) must score episodes that hide
    the robot (``robot_look="objects"``), and the others episodes that show it."""
    actor = (checkpoint_info(ckpt).get("config") or {}).get("actor", ACTOR_SHOWN)
    if (actor == ACTOR_HIDDEN) != (robot_look == "objects"):
        fix = "--robot-look objects" if actor == ACTOR_HIDDEN else "--robot-look robot (or hand)"
        raise ValueError(f"classifier {ckpt} learnt from clips whose demonstrator is {'not ' if actor == ACTOR_HIDDEN else ''}"
                         f"drawn, but the robot's look is {robot_look!r}; use {fix}, or a classifier trained on "
                         f"{'clips with the actor hidden (--hide-actor)' if robot_look == 'objects' else 'clips that show the hand'}")


def checkpoint_camera(ckpt: str | os.PathLike) -> str:
    """The camera (``sim.world.CAMERAS`` name) whose view a classifier scores: the one its data set was
    filmed from. Classifiers trained before cameras were recorded, and on data that does not say (the
    real Sth-Sth v2), score the main (front) view."""
    return _camera_of(resolve_checkpoint(ckpt), _read_checkpoint(ckpt))


def _camera_of(path: Path, data: dict) -> str:
    from concept2robot.sim.world import camera_named

    camera = (data.get("config") or {}).get("camera") or MAIN_VIEW
    try:
        camera_named(camera)
    except ValueError as exc:
        raise CheckpointMismatchError(path, "camera", camera, "a sim.world.CAMERAS name or an EYE:TARGET pose", str(exc)) from None
    return camera


def _known_arch(path: Path, data: dict) -> str:
    """The checkpoint's architecture, or :class:`CheckpointMismatchError` if it is not one of ours."""
    if data.get("arch") not in ARCHS:
        raise CheckpointMismatchError(path, "arch", data.get("arch"), sorted(ARCHS), "unknown architecture")
    return data["arch"]


def _arch_kind(arch: str) -> str:
    return "image" if is_image_arch(arch) else "video"


def checkpoint_kind(ckpt: str | os.PathLike) -> str:
    """"video" or "image" (first + last frame): what a classifier checkpoint reads."""
    return _arch_kind(_known_arch(resolve_checkpoint(ckpt), _read_checkpoint(ckpt)))


def load_classifier(
    ckpt: str | os.PathLike,
    device: str | torch.device = "cpu",
    *,
    arch: str | None = None,
    num_classes: int | None = None,
    labels: LabelSet | None = None,
    kind: str | None = None,
) -> tuple[nn.Module, ClipConfig]:
    """The trained model (eval mode, on ``device``) and the clip preprocessing it was trained with.

    ``arch`` / ``num_classes`` / ``labels`` / ``kind`` ("video" or "image") are what the caller
    needs; any disagreement raises :class:`CheckpointMismatchError` naming the field. The model also
    carries ``c2r_arch``, ``c2r_labels`` (LabelSet), ``c2r_clip`` and ``c2r_camera`` (the view it scores,
    :func:`checkpoint_camera`) for callers that need them.
    """
    path = resolve_checkpoint(ckpt)
    data = _read_checkpoint(path)
    _known_arch(path, data)
    if arch is not None and data["arch"] != arch:
        raise CheckpointMismatchError(path, "arch", data["arch"], arch)
    if kind is not None:
        found_kind = _arch_kind(data["arch"])
        if found_kind != kind:
            raise CheckpointMismatchError(path, "classifier kind", f"{found_kind} ({data['arch']})", kind)
    if num_classes is not None and int(data["num_classes"]) != int(num_classes):
        raise CheckpointMismatchError(path, "number of classes", int(data["num_classes"]), int(num_classes))
    if len(data["labels"]) != int(data["num_classes"]):
        raise CheckpointMismatchError(path, "number of classes", int(data["num_classes"]), len(data["labels"]), "label list length")
    if labels is not None:
        _check_labels(path, list(data["labels"]), labels)
    model = make_classifier(data["arch"], num_classes=int(data["num_classes"]), **dict(data.get("arch_kwargs") or {}))
    try:
        model.load_state_dict(data["model"])
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        raise CheckpointMismatchError(path, "weights", "state dict", f"arch {data['arch']!r}", " ".join(first[:3])) from None
    model.to(device).eval()
    clip = ClipConfig.from_dict(dict(data["clip"]))
    model.c2r_arch = data["arch"]
    model.c2r_labels = LabelSet(tuple(data["labels"]))
    model.c2r_clip = clip
    model.c2r_camera = _camera_of(path, data)
    return model, clip


# --------------------------------------------------------------------------------------------
# training
# --------------------------------------------------------------------------------------------
def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % (2**32))
    torch.manual_seed(seed)


def _epoch_seed(seed: int, epoch: int) -> int:
    return (int(seed) * 1_000_003 + int(epoch) * 7919 + 17) % (2**63)


def _split_exists(root, split: str) -> bool:
    try:
        find_split_file(root, split)
        return True
    except FileNotFoundError:
        return False


def _make_optimizer(name: str, params, lr: float | None, weight_decay: float | None, momentum: float):
    if name == "adam":
        return torch.optim.Adam(params, lr=1e-3 if lr is None else lr, weight_decay=0.0 if weight_decay is None else weight_decay)
    if name == "sgd":
        return torch.optim.SGD(params, lr=0.01 if lr is None else lr, momentum=momentum, weight_decay=1e-5 if weight_decay is None else weight_decay)
    raise ValueError(f"optimizer must be 'adam' or 'sgd', got {name!r}")


@torch.no_grad()
def _run_eval(model: nn.Module, loader, device) -> dict:
    """Loss, top-1/top-5 and the (true, predicted) pairs over a loader."""
    model.eval()
    losses, n, top1, top5 = 0.0, 0, 0, 0
    trues: list[int] = []
    preds: list[int] = []
    for batch in loader:
        if batch is None:
            continue
        x, y = batch[0].to(device, non_blocking=True), batch[1].to(device)
        logits = model(x.float())
        losses += float(F.cross_entropy(logits, y, reduction="sum"))
        k = min(5, logits.shape[1])
        topk = logits.topk(k, dim=1).indices
        top1 += int((topk[:, 0] == y).sum())
        top5 += int((topk == y[:, None]).any(dim=1).sum())
        n += len(y)
        trues += y.tolist()
        preds += topk[:, 0].tolist()
    if n == 0:
        return {"loss": float("nan"), "top1": float("nan"), "top5": float("nan"), "clips": 0, "true": [], "pred": []}
    return {"loss": losses / n, "top1": top1 / n, "top5": top5 / n, "clips": n, "true": trues, "pred": preds}


class _NearMissTargets(torch.utils.data.Dataset):
    """The background split, each clip's target the task it spoils if it is a near miss (its clip id
    says, ``demos.generate.clip_kind``), else -1; clips of other ids (a real data set's) are -1."""

    def __init__(self, ds: SthSthDataset):
        self.ds = ds
        self.targets = []
        for vid, _, _ in ds.samples:
            kind, task = clip_kind(int(vid) // ID_STRIDE) if str(vid).isdigit() else ("other", -1)
            self.targets.append(task if kind == "near_miss" else -1)
        self.near_misses = sum(t >= 0 for t in self.targets)

    def __len__(self) -> int:
        return len(self.ds)

    def __getitem__(self, i: int):
        item = self.ds[i]
        return None if item is None else (item[0], self.targets[i])


def _cycle(loader):
    """Batches of ``loader`` for ever (reshuffled each pass); skipped (None) batches are dropped."""
    while True:
        empty = True
        for batch in loader:
            if batch is not None:
                empty = False
                yield batch
        if empty:
            raise RuntimeError("every background video failed to decode")


def _loader(ds, batch_size: int, shuffle: bool, num_workers: int, seed: int | None, drop_last: bool = False):
    gen = torch.Generator().manual_seed(seed) if seed is not None else None
    return torch.utils.data.DataLoader(
        ds,
        batch_size=batch_size,
        shuffle=shuffle,
        num_workers=num_workers,
        collate_fn=collate_clips,
        generator=gen,
        drop_last=drop_last,
        pin_memory=False,
    )


def train_classifier(
    data_dir: str | os.PathLike,
    arch: str = "compact",
    out_ckpt: str | os.PathLike = "runs/classifier/classifier.pt",
    epochs: int = 10,
    batch_size: int = 16,
    lr: float | None = None,
    seed: int = 0,
    device: str = "cpu",
    *,
    optimizer: str = "adam",
    weight_decay: float | None = None,
    momentum: float = 0.9,
    clip_len: int | None = None,
    size: int | None = None,
    short_side: int | None = None,
    num_workers: int = 0,
    cache_dir: str | os.PathLike | None = None,
    classes: Iterable[int | str] | None = None,
    video_dir: str | os.PathLike | None = None,
    val_split: str | None = "validation",
    log_dir: str | os.PathLike | None = None,
    tensorboard: bool = True,
    progress: bool = True,
    resume: bool = True,
    arch_kwargs: dict | None = None,
    label_smoothing: float = 0.0,
    num_threads: int | None = None,
    background_weight: float = 0.0,
    init_from: str | os.PathLike | None = None,
    plateau_patience: int = 2,
    near_miss_weight: float = 0.0,
) -> dict:
    """Train a classifier on a Sth-Sth-layout data set; returns a summary (history, final metrics, paths).

    The model always has one output per label-file class (174), whatever subset ``classes``
    selects, so its outputs index the task ids directly. Resumes from ``out_ckpt`` when it exists
    (``resume``): a checkpoint already at ``epochs`` returns at once; one trained with another
    arch, clip or label set raises :class:`CheckpointMismatchError` instead of being overwritten.
    TensorBoard logs go to ``log_dir`` (default: next to the checkpoint, ``<name>_tb/``).
    ``num_threads`` sets torch's intra-op threads for the run (1 is much faster than 2 on a
    2-core machine that something else is also using).
    ``background_weight`` > 0 adds outlier exposure (Hendrycks et al. 2019): every step also sees a
    batch of the data set's unlabelled "background" clips (the hand moving, nothing happening) and
    pays ``background_weight`` x the cross-entropy of its output to the uniform distribution. Why:
    trained on its classes alone, the classifier gives a confident class to any motion, e.g. 0.8
    "pushing left to right" for the robot's hand sweeping past a cube that never moves.
    ``init_from`` warm-starts a new run from another checkpoint's weights (same arch, clip and label
    set; a fresh optimiser, epochs counted from 0), e.g. to add classes to a trained classifier in a
    fraction of the steps; a run resumed from ``out_ckpt`` ignores it (its weights already hold it).
    ``near_miss_weight`` > 0 (with ``background_weight``): each near miss of the background split (a
    task's own motion spoilt, ``c2r demos generate --near-miss-per-task``; its clip id names the task)
    also pays ``near_miss_weight`` x -log(1 - p) of the task it spoils. Why: outlier exposure pulls
    a near miss towards all 174 classes at once, so its own class, the one a reward must deny it,
    hardly moves (a hold-on put was paid as much as a put after 144 hold-on near misses: the
    builtin 0.92 against 0.88 on fresh hand clips, ``benchmarks/hold_probe.py``).
    ``plateau_patience``: epochs without a lower validation loss before the learning rate halves. A
    small data set with a few validation clips a class needs more (its validation loss is noisy,
    and at 2 the rate was gone within 15 epochs while the training accuracy was still 0.15).
    """
    args = dict(locals())
    del args["num_threads"]
    previous_threads = torch.get_num_threads()
    if num_threads:
        torch.set_num_threads(int(num_threads))
    try:
        return _train(**args)
    finally:
        torch.set_num_threads(previous_threads)


# arch_kwargs a warm start may change: the compact model's pooling (its head is adapted, the rest fits)
WARM_START_FREE_KWARGS = {"compact": ("pool", "segments")}


def _check_fits(path, ck: dict, arch: str, clip: ClipConfig, labels: LabelSet, arch_kwargs: dict, hint: str,
                any_resolution: bool = False) -> None:
    """Raise :class:`CheckpointMismatchError` unless ``ck``'s weights fit the model being trained.

    ``any_resolution``: the clips' pixel size (``size``, ``short_side``) may differ, for a warm start:
    every classifier here pools its features adaptively, so its weights fit any input resolution; so
    may the ``WARM_START_FREE_KWARGS`` (the compact model's pooling, e.g. a max-pooled model into
    ``pool="ordered"``).
    """
    if ck["arch"] != arch:
        raise CheckpointMismatchError(path, "arch", ck["arch"], arch, hint)
    theirs = ClipConfig.from_dict(dict(ck["clip"]))
    if any_resolution:
        theirs = replace(theirs, size=clip.size, short_side=clip.short_side)
    if theirs != clip:
        raise CheckpointMismatchError(path, "clip config", dict(ck["clip"]), clip.to_dict(), hint)
    _check_labels(path, list(ck["labels"]), labels)
    theirs_kw, ours_kw = dict(ck.get("arch_kwargs") or {}), dict(arch_kwargs)
    if any_resolution:
        for key in WARM_START_FREE_KWARGS.get(arch, ()):
            theirs_kw.pop(key, None)
            ours_kw.pop(key, None)
    if theirs_kw != ours_kw:
        raise CheckpointMismatchError(path, "arch_kwargs", dict(ck.get("arch_kwargs") or {}), arch_kwargs, hint)


def _train(
    data_dir, arch, out_ckpt, epochs, batch_size, lr, seed, device, optimizer, weight_decay, momentum, clip_len, size,
    short_side, num_workers, cache_dir, classes, video_dir, val_split, log_dir, tensorboard, progress, resume,
    arch_kwargs, label_smoothing, background_weight, init_from, plateau_patience, near_miss_weight,
) -> dict:
    from tqdm.auto import tqdm

    if arch not in ARCHS:
        raise ValueError(f"unknown classifier arch {arch!r}; choose one of {sorted(ARCHS)}")
    if not (isinstance(plateau_patience, int) and plateau_patience >= 0):
        raise ValueError(f"plateau_patience must be an integer >= 0 (epochs), got {plateau_patience!r}")
    t_start = time.perf_counter()
    data_dir = Path(data_dir)
    out_ckpt = Path(out_ckpt)
    dev = torch.device(device)
    clip = default_clip(arch, clip_len=clip_len, size=size, short_side=short_side)
    arch_kwargs = dict(arch_kwargs or {})
    _seed_everything(seed)

    ds_kw = dict(
        clip_len=clip.clip_len, size=clip.size, short_side=clip.short_side, sampling=clip.sampling,
        cache_dir=cache_dir, classes=classes, video_dir=video_dir,
    )
    train_ds = SthSthDataset(data_dir, "train", train_augment=True, **ds_kw)
    labels = train_ds.labels
    if len(train_ds) == 0:
        raise ValueError(f"no training videos in {data_dir}")
    val_ds = None
    if val_split and _split_exists(data_dir, val_split):
        val_ds = SthSthDataset(data_dir, val_split, train_augment=False, labels=labels, **ds_kw)
        if len(val_ds) == 0:
            val_ds = None

    background_ds = None
    if background_weight:
        if not (background_weight > 0 and math.isfinite(background_weight)):
            raise ValueError(f"background_weight must be a finite number >= 0, got {background_weight}")
        if not _split_exists(data_dir, "background"):
            raise ValueError(f"background_weight > 0 needs a 'background' split in {data_dir}: generate one with "
                             "`c2r demos generate --background-per-task N`")
        background_ds = _NearMissTargets(SthSthDataset(data_dir, "background", train_augment=True, labels=labels, **ds_kw))
        if len(background_ds) == 0:
            raise ValueError(f"the 'background' split of {data_dir} has no videos")

    if near_miss_weight:
        if not (near_miss_weight > 0 and math.isfinite(near_miss_weight)):
            raise ValueError(f"near_miss_weight must be a finite number >= 0, got {near_miss_weight}")
        if background_ds is None:
            raise ValueError("near_miss_weight > 0 reads the near misses of the 'background' split: give "
                             "background_weight > 0 too (--background-weight)")
        if background_ds.near_misses == 0:
            raise ValueError(f"near_miss_weight > 0, but the 'background' split of {data_dir} holds no near misses: "
                             "generate them with `c2r demos generate --near-miss-per-task N`")
    config = {
        "background_weight": float(background_weight),
        "near_miss_weight": float(near_miss_weight),
        "near_miss_clips": background_ds.near_misses if background_ds is not None else 0,
        "background_clips": len(background_ds) if background_ds is not None else 0,
        "data_dir": str(data_dir), "epochs": int(epochs), "batch_size": int(batch_size), "lr": lr, "seed": int(seed),
        "optimizer": optimizer, "weight_decay": weight_decay, "momentum": momentum, "classes": train_ds.classes,
        "num_workers": int(num_workers), "label_smoothing": float(label_smoothing), "train_clips": len(train_ds),
        "val_clips": len(val_ds) if val_ds is not None else 0,
        "init_from": str(init_from) if init_from is not None else None, "plateau_patience": plateau_patience,
        "trained_classes": sorted(c for c in train_ds.class_counts() if c >= 0),  # what its scores mean anything for
        "camera": dataset_camera(data_dir),  # the view its reward scores (None: the data does not say; the main one)
        "actor": dataset_actor(data_dir),  # "hidden": its clips never show who acts, so it scores robot-less frames
    }
    model = make_classifier(arch, num_classes=len(labels), **arch_kwargs).to(dev)
    opt = _make_optimizer(optimizer, model.parameters(), lr, weight_decay, momentum)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, mode="min", factor=0.5, patience=plateau_patience)
    history: list[dict] = []
    start_epoch = 0

    if init_from is not None and not (resume and out_ckpt.exists()):
        ck = _read_checkpoint(init_from)
        _check_fits(resolve_checkpoint(init_from), ck, arch, clip, labels, arch_kwargs,
                    "warm-start from a checkpoint trained with the same --arch, clip length and label file",
                    any_resolution=True)
        if hasattr(model, "load_warm_start"):  # copies cast an exported float16 checkpoint back to float32
            config["init_head"] = model.load_warm_start(ck["model"])
        else:
            model.load_state_dict(ck["model"])

    if resume and out_ckpt.exists():
        ck = _read_checkpoint(out_ckpt)
        _check_fits(out_ckpt, ck, arch, clip, labels, arch_kwargs, "choose another --out, or --restart to start over")
        if ck.get("config", {}).get("optimizer") != optimizer:
            raise CheckpointMismatchError(out_ckpt, "optimizer", ck.get("config", {}).get("optimizer"), optimizer)
        if ck.get("config", {}).get("camera", config["camera"]) != config["camera"]:
            raise CheckpointMismatchError(out_ckpt, "camera", ck["config"]["camera"], config["camera"],
                                          "its data set was filmed from another camera; choose another --out")
        if ck.get("config", {}).get("actor", ACTOR_SHOWN) != config["actor"]:
            raise CheckpointMismatchError(out_ckpt, "actor", ck["config"].get("actor", ACTOR_SHOWN), config["actor"],
                                          "its data set shows the demonstrator differently; choose another --out")
        if float(ck.get("config", {}).get("near_miss_weight", 0.0)) != float(near_miss_weight):
            raise CheckpointMismatchError(out_ckpt, "near_miss_weight", ck.get("config", {}).get("near_miss_weight", 0.0),
                                          near_miss_weight, "choose another --out")
        if float(ck.get("config", {}).get("background_weight", 0.0)) != float(background_weight):
            raise CheckpointMismatchError(out_ckpt, "background_weight", ck.get("config", {}).get("background_weight", 0.0),
                                          background_weight, "choose another --out")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        sched.load_state_dict(ck["scheduler"])
        history = list(ck.get("history", []))
        start_epoch = int(ck["epoch"])

    writer = None
    if tensorboard and start_epoch < epochs:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(log_dir or out_ckpt.with_name(out_ckpt.stem + "_tb")))

    drop_last = len(train_ds) > batch_size  # a lone last sample would be a noisy BN batch
    try:
        for epoch in range(start_epoch, epochs):
            es = _epoch_seed(seed, epoch)
            torch.manual_seed(es)
            model.train()
            loader = _loader(train_ds, batch_size, True, num_workers, es, drop_last)
            background = _cycle(_loader(background_ds, batch_size, True, num_workers, es + 1, drop_last=False)) \
                if background_ds is not None else None
            bar = tqdm(loader, desc=f"{arch} epoch {epoch + 1}/{epochs}", unit="batch", disable=not progress, dynamic_ncols=True)
            loss_sum, correct, seen = 0.0, 0, 0
            t_epoch = time.perf_counter()
            for batch in bar:
                if batch is None:
                    continue
                x, y = batch[0].to(dev, non_blocking=True), batch[1].to(dev)
                bg = next(background) if background is not None else None
                if bg is not None:  # one pass over both: the batch-norm statistics see background too
                    both = model(torch.cat([x, bg[0].to(dev, non_blocking=True)]).float())
                    logits, bg_logits = both[: len(y)], both[len(y):]
                else:
                    logits = model(x.float())
                loss = F.cross_entropy(logits, y, label_smoothing=label_smoothing)
                if bg is not None:
                    loss = loss + background_weight * -F.log_softmax(bg_logits, dim=1).mean(1).mean()
                    spoilt = bg[1].to(dev) >= 0  # near misses: the task each one spoils
                    if near_miss_weight and bool(spoilt.any()):
                        loss = loss + near_miss_weight * negative_class_loss(bg_logits[spoilt], bg[1].to(dev)[spoilt])
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                loss_sum += float(loss.detach()) * len(y)
                correct += int((logits.argmax(1) == y).sum())
                seen += len(y)
                bar.set_postfix(loss=f"{loss_sum / seen:.3f}", acc=f"{correct / seen:.2f}")
            bar.close()
            if seen == 0:
                raise RuntimeError(f"epoch {epoch + 1}: every training video failed to decode (skipped {train_ds.skipped})")
            row = {
                "epoch": epoch + 1, "train_loss": loss_sum / seen, "train_acc": correct / seen,
                "lr": opt.param_groups[0]["lr"], "seconds": time.perf_counter() - t_epoch, "skipped": train_ds.skipped,
            }
            if val_ds is not None:
                ev = _run_eval(model, _loader(val_ds, batch_size, False, num_workers, None), dev)
                row.update(val_loss=ev["loss"], val_top1=ev["top1"], val_top5=ev["top5"])
            monitor = row.get("val_loss", row["train_loss"])
            sched.step(monitor if math.isfinite(monitor) else row["train_loss"])
            history.append(row)
            if writer is not None:
                for key in ("train_loss", "train_acc", "val_loss", "val_top1", "val_top5", "lr"):
                    if key in row:
                        group, _, name = key.partition("_")
                        writer.add_scalar(f"{group}/{name}" if name else key, row[key], epoch + 1)
                writer.flush()
            _save_atomic(
                {
                    "format": CHECKPOINT_FORMAT,
                    "arch": arch,
                    "arch_kwargs": arch_kwargs,
                    "num_classes": len(labels),
                    "labels": list(labels.templates),
                    "labels_fingerprint": labels.fingerprint,
                    "clip": clip.to_dict(),
                    "config": config,
                    "epoch": epoch + 1,
                    "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
                    "optimizer": opt.state_dict(),
                    "scheduler": sched.state_dict(),
                    "history": history,
                },
                out_ckpt,
            )
            if progress:
                shown = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}
                tqdm.write(f"epoch {epoch + 1}: {shown}")
    finally:
        if writer is not None:
            writer.close()
    last = history[-1] if history else {}
    return {
        "ckpt": str(out_ckpt),
        "arch": arch,
        "epochs": len(history),
        "resumed_from": start_epoch,
        "history": history,
        "train_loss": last.get("train_loss"),
        "train_acc": last.get("train_acc"),
        "val_top1": last.get("val_top1"),
        "val_top5": last.get("val_top5"),
        "skipped": train_ds.skipped + (val_ds.skipped if val_ds is not None else 0),
        "seconds": time.perf_counter() - t_start,
        "clip": clip.to_dict(),
    }


# --------------------------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------------------------
def _confusion_png(path: Path, true: list[int], pred: list[int], labels: LabelSet, title: str) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    present = sorted(set(true) | set(pred))
    pos = {c: i for i, c in enumerate(present)}
    m = np.zeros((len(present), len(present)), dtype=np.int64)
    for t, p in zip(true, pred):
        m[pos[t], pos[p]] += 1
    n = len(present)
    side = min(24.0, 4.0 + 0.3 * n)
    fig = Figure(figsize=(side + 3, side + 2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    rows = m.sum(axis=1, keepdims=True)
    norm = np.divide(m, rows, out=np.zeros_like(m, dtype=float), where=rows > 0)
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="fraction of true class")
    if n <= 40:
        names = [f"{c}: {labels.template(c)[:40]}" for c in present]
        ax.set_xticks(range(n), names, rotation=90, fontsize=7)
        ax.set_yticks(range(n), names, fontsize=7)
        if n <= 15:
            for i in range(n):
                for j in range(n):
                    if m[i, j]:
                        ax.text(j, i, str(m[i, j]), ha="center", va="center", fontsize=8, color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def evaluate_classifier(
    data_dir: str | os.PathLike,
    ckpt: str | os.PathLike,
    split: str = "validation",
    batch_size: int = 16,
    device: str = "cpu",
    *,
    num_workers: int = 0,
    video_dir: str | os.PathLike | None = None,
    cache_dir: str | os.PathLike | None = None,
    classes: Iterable[int | str] | None = None,
    confusion_png: str | os.PathLike | bool = True,
) -> dict:
    """Top-1 / top-5, per-class accuracy and a confusion PNG.

    ``per_class`` maps each template present to its accuracy, ``per_class_id`` the same by class id
    (as a string, so the result is JSON as is); ``per_class_count`` gives the clips per template.

    The PNG goes to ``confusion_png`` (a path), next to the checkpoint by default
    (``<ckpt stem>_<split>_confusion.png``), or nowhere with ``False``.
    """
    model, clip = load_classifier(ckpt, device)
    labels: LabelSet = model.c2r_labels
    ds = SthSthDataset(
        data_dir, split, clip_len=clip.clip_len, size=clip.size, train_augment=False, cache_dir=cache_dir,
        classes=classes, short_side=clip.short_side, sampling=clip.sampling, video_dir=video_dir, labels=labels,
    )
    ev = _run_eval(model, _loader(ds, batch_size, False, num_workers, None), torch.device(device))
    per_class: dict[str, float] = {}
    per_class_id: dict[str, float] = {}
    per_class_count: dict[str, int] = {}
    true, pred = np.array(ev["true"], dtype=int), np.array(ev["pred"], dtype=int)
    for c in sorted(set(ev["true"])):
        sel = true == c
        per_class[labels.template(c)] = float((pred[sel] == c).mean())
        per_class_id[str(c)] = per_class[labels.template(c)]
        per_class_count[labels.template(c)] = int(sel.sum())
    png = None
    if confusion_png and ev["clips"]:
        # next to the checkpoint; the shipped one's goes to the working directory, not into the package
        beside = Path(ckpt)
        target = Path(confusion_png) if not isinstance(confusion_png, bool) else beside.with_name(f"{beside.stem}_{ds.split}_confusion.png")
        png = str(_confusion_png(target, ev["true"], ev["pred"], labels, f"{Path(ckpt).name} on {ds.split}: top-1 {ev['top1']:.3f}"))
    return {
        "split": ds.split,
        "ckpt": str(ckpt),
        "arch": model.c2r_arch,
        "clips": ev["clips"],
        "skipped": ds.skipped,
        "top1": ev["top1"],
        "top5": ev["top5"],
        "loss": ev["loss"],
        "per_class": per_class,
        "per_class_id": per_class_id,
        "per_class_count": per_class_count,
        "confusion_png": png,
    }
