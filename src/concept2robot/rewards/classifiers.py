"""Video and image classifiers over the 174 Something-Something v2 classes.

All take a normalised clip (B, 3, T, H, W) and return logits (B, 174); the image classifier reads
only the clip's first and last frame, so the same data pipeline trains and scores every model.

CPU default: :class:`CompactVideoCNN` on 16 frames of 64x64 (``DEFAULT_CLIPS["compact"]``).
Forward cost per clip, no grad, on this 2-core CPU (torch 2.14; best of 3; the machine was shared
with other jobs, load 2.5-5, so treat these as upper bounds; re-measure with
``python -m concept2robot.rewards.classifiers``):

    arch            clip          1 thread    2 threads
    compact         16x64x64      7 ms        2.2-13 ms (batch 16; 16x84x84 costs ~2.8x more)
    image_compact   2x64x64       0.6 ms      0.9 ms    (batch 16)
    image_resnet18  2x84x84       11 ms       8-24 ms   (batch 16)
    model3d         72x84x84      0.58 s      0.47-0.8 s (batch 2; the reference's input size)
    r3d_18          16x112x112    0.59 s      0.5-0.9 s (batch 2)
    r2plus1d_18     16x112x112    1.2 s       1.2-1.5 s (batch 2)

Training the compact model costs 0.13 s per batch of 16 (forward + backward) at 16x64x64 and
0.31 s at 16x84x84. Why 16x64x64: the robot scene is a 160x120 render in which the object spans
15-30 pixels, so a 64-pixel crop still resolves it at a third of the 84-pixel cost, and 16 frames
sample the 50-frame episode at one frame per three control steps. A reward call for a batch of 16
episodes then takes ~0.2 s including preprocessing, well under the simulator's cost of rendering
them; model3D at its reference input would cost ~10 s per such batch and is an option for GPUs.
"""
from __future__ import annotations

from typing import Callable

import torch
from torch import nn

from concept2robot.demos.sthsth import NUM_CLASSES, ClipConfig

__all__ = [
    "CompactVideoCNN",
    "Model3D",
    "FirstLastImageClassifier",
    "VIDEO_ARCHS",
    "IMAGE_ARCHS",
    "ARCHS",
    "DEFAULT_CLIPS",
    "make_video_classifier",
    "make_image_classifier",
    "make_classifier",
    "default_clip",
    "is_image_arch",
]


def _conv_bn_relu3d(cin: int, cout: int, kernel, stride, padding, dropout: float = 0.0) -> nn.Sequential:
    layers: list[nn.Module] = [
        nn.Conv3d(cin, cout, kernel, stride=stride, padding=padding, bias=False),
        nn.BatchNorm3d(cout),
        nn.ReLU(inplace=True),
    ]
    if dropout > 0:
        layers.append(nn.Dropout3d(dropout))
    return nn.Sequential(*layers)


class CompactVideoCNN(nn.Module):
    """Four 3-D conv blocks (BN + ReLU), global pool, linear head: the CPU default.

    Time is downsampled only after the first block, so early layers still see frame-to-frame
    motion, which is the whole signal for mirror-image classes (left-to-right vs right-to-left).
    The global pool is a max by default: the moving object covers a few percent of a mostly
    static table scene, and averaging dilutes its motion response. On the synthetic moving-square
    set, max pooling reached 100% validation accuracy in 5-10 epochs where average pooling needed
    ~30 and often stalled ("avg" is kept for comparison).

    ``pool="ordered"`` keeps time: a max over space only, in ``segments`` stretches of the clip kept in
    order, and the head reads them side by side (the last block then does not halve time, so a 16-frame
    clip gives 4 stretches of 4 frames). Why: a global max fires the same on "the block lowered onto
    the box" whether the hand lets go after it or lifts the block away again, so a put and a put never
    let go score alike (docs/stage1-findings.md, session 44); an ordered head can weigh what happens
    last. Its weights are the max-pooled model's but the head (:meth:`load_warm_start`).
    """

    POOLS = ("max", "avg", "ordered")

    def __init__(self, num_classes: int = NUM_CLASSES, width: int = 24, dropout: float = 0.3, pool: str = "max",
                 segments: int = 4):
        super().__init__()
        if pool not in self.POOLS:
            raise ValueError(f"pool must be one of {self.POOLS}, got {pool!r}")
        if not (isinstance(segments, int) and segments >= 1):
            raise ValueError(f"segments must be an integer >= 1, got {segments!r}")
        w = width
        last_time_stride = 1 if pool == "ordered" else 2
        self.features = nn.Sequential(
            _conv_bn_relu3d(3, w, (3, 5, 5), (1, 2, 2), (1, 2, 2)),
            _conv_bn_relu3d(w, 2 * w, 3, (2, 2, 2), 1),
            _conv_bn_relu3d(2 * w, 4 * w, 3, (2, 2, 2), 1),
            _conv_bn_relu3d(4 * w, 8 * w, 3, (last_time_stride, 2, 2), 1),
        )
        self.segments = segments if pool == "ordered" else 1
        if pool == "ordered":
            self.pool = nn.AdaptiveMaxPool3d((segments, 1, 1))
        else:
            self.pool = nn.AdaptiveMaxPool3d(1) if pool == "max" else nn.AdaptiveAvgPool3d(1)
        self.dropout = nn.Dropout(dropout)
        self.head = nn.Linear(8 * w * self.segments, num_classes)
        self.num_classes = num_classes

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.pool(self.features(x)).flatten(1)  # ordered: channel-major, (c, segment) -> c * segments + segment
        return self.head(self.dropout(x))

    def load_warm_start(self, state: dict[str, torch.Tensor]) -> str:
        """Load another compact model's weights, whatever its pooling; returns what was done to the head.

        The conv weights fit any pooling (only the last block's time stride differs). A head of one
        pooled vector becomes an ordered head that gives each stretch a ``1/segments`` share of it, so
        the warm start first scores the mean over the stretches of what the global head scored.
        """
        state = dict(state)
        weight = state["head.weight"]
        if weight.shape[1] == self.head.in_features:
            self.load_state_dict(state)
            return "copied"
        if weight.shape[1] * self.segments != self.head.in_features:
            raise ValueError(f"head of {weight.shape[1]} features does not fit {self.head.in_features} "
                             f"({self.segments} segments)")
        state["head.weight"] = weight.float().repeat_interleave(self.segments, dim=1) / self.segments
        self.load_state_dict(state)
        return f"spread over {self.segments} ordered segments"


class Model3D(nn.Module):
    """The 20BN Sth-Sth v2 baseline ("model3D") as described in the reference facts.

    VGG-style: 11 conv layers with channels 32-64-128-128-128-256-256-256-512-512-512, each with
    BatchNorm + ReLU + Dropout3d(0.2); first kernel (3,5,5), the rest 3x3x3; spatial stride 2 in
    five places (the first layer and the first layer of each new width), no temporal stride;
    mean pool over T, H, W; Linear(512, 174). Reference input 3x72x84x84.
    """

    CHANNELS = (32, 64, 128, 128, 128, 256, 256, 256, 512, 512, 512)
    SPATIAL_STRIDE_AT = (0, 1, 2, 5, 8)

    def __init__(self, num_classes: int = NUM_CLASSES, dropout: float = 0.2):
        super().__init__()
        layers = []
        cin = 3
        for i, cout in enumerate(self.CHANNELS):
            kernel, padding = ((3, 5, 5), (1, 2, 2)) if i == 0 else (3, 1)
            stride = (1, 2, 2) if i in self.SPATIAL_STRIDE_AT else 1
            layers.append(_conv_bn_relu3d(cin, cout, kernel, stride, padding, dropout))
            cin = cout
        self.features = nn.Sequential(*layers)
        self.head = nn.Linear(cin, num_classes)
        self.num_classes = num_classes

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x).mean(dim=(2, 3, 4)))


class _Compact2D(nn.Module):
    """Four 2-D conv blocks and a global pool: a cheap image trunk (256-d)."""

    def __init__(self, width: int = 32):
        super().__init__()
        w = width
        blocks = []
        cin = 3
        for cout in (w, 2 * w, 4 * w, 8 * w):
            blocks += [nn.Conv2d(cin, cout, 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
            cin = cout
        self.net = nn.Sequential(*blocks, nn.AdaptiveAvgPool2d(1), nn.Flatten())
        self.out_dim = cin

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class FirstLastImageClassifier(nn.Module):
    """Ablation H2: classify from the first and the last frame only.

    Both frames go through one shared 2-D trunk (ResNet18 without weights, or a compact CNN); the
    two feature vectors are concatenated (order matters: start then end) and an MLP gives 174 logits.
    Takes the same (B, 3, T, H, W) clips as the video models and uses frames 0 and T-1.
    """

    def __init__(self, num_classes: int = NUM_CLASSES, trunk: str = "resnet18", hidden: int = 256, dropout: float = 0.3):
        super().__init__()
        if trunk == "resnet18":
            from torchvision.models import resnet18

            net = resnet18(weights=None)
            dim = net.fc.in_features
            net.fc = nn.Identity()
            self.trunk = net
        elif trunk == "compact":
            self.trunk = _Compact2D()
            dim = self.trunk.out_dim
        else:
            raise ValueError(f"unknown image trunk {trunk!r}; use 'resnet18' or 'compact'")
        self.trunk_name = trunk
        self.head = nn.Sequential(nn.Linear(2 * dim, hidden), nn.ReLU(inplace=True), nn.Dropout(dropout), nn.Linear(hidden, num_classes))
        self.num_classes = num_classes

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b = x.shape[0]
        pair = torch.stack([x[:, :, 0], x[:, :, -1]], dim=1).flatten(0, 1)  # (2B, 3, H, W)
        feats = self.trunk(pair).view(b, -1)
        return self.head(feats)


def _r3d_18(num_classes: int = NUM_CLASSES) -> nn.Module:
    from torchvision.models.video import r3d_18

    return r3d_18(weights=None, num_classes=num_classes)


def _r2plus1d_18(num_classes: int = NUM_CLASSES) -> nn.Module:
    from torchvision.models.video import r2plus1d_18

    return r2plus1d_18(weights=None, num_classes=num_classes)


VIDEO_ARCHS: dict[str, Callable[..., nn.Module]] = {
    "compact": CompactVideoCNN,
    "model3d": Model3D,
    "r3d_18": _r3d_18,
    "r2plus1d_18": _r2plus1d_18,
}
IMAGE_ARCHS: dict[str, Callable[..., nn.Module]] = {
    "image_resnet18": lambda num_classes=NUM_CLASSES, **kw: FirstLastImageClassifier(num_classes, trunk="resnet18", **kw),
    "image_compact": lambda num_classes=NUM_CLASSES, **kw: FirstLastImageClassifier(num_classes, trunk="compact", **kw),
}
ARCHS = {**VIDEO_ARCHS, **IMAGE_ARCHS}

# the clip each architecture is trained and scored on unless the user says otherwise
DEFAULT_CLIPS: dict[str, ClipConfig] = {
    "compact": ClipConfig(clip_len=16, size=64),
    "model3d": ClipConfig(clip_len=72, size=84, short_side=117),
    "r3d_18": ClipConfig(clip_len=16, size=112),
    "r2plus1d_18": ClipConfig(clip_len=16, size=112),
    "image_resnet18": ClipConfig(clip_len=2, size=84, short_side=117, sampling="endpoints"),
    "image_compact": ClipConfig(clip_len=2, size=64, sampling="endpoints"),
}


def is_image_arch(arch: str) -> bool:
    return arch in IMAGE_ARCHS


def _unknown(arch: str, table: dict) -> ValueError:
    return ValueError(f"unknown classifier arch {arch!r}; choose one of {sorted(table)}")


def default_clip(arch: str, clip_len: int | None = None, size: int | None = None, short_side: int | None = None) -> ClipConfig:
    """The arch's default clip, with any of clip_len / size / short_side overridden."""
    if arch not in DEFAULT_CLIPS:
        raise _unknown(arch, ARCHS)
    base = DEFAULT_CLIPS[arch]
    new_size = size or base.size
    if short_side is None:
        short_side = base.short_side if size is None else None  # derive from a new crop size
    return ClipConfig(
        clip_len=clip_len or base.clip_len,
        size=new_size,
        short_side=short_side,
        sampling=base.sampling,
        normalize=base.normalize,
        mean=base.mean,
        std=base.std,
    )


def make_video_classifier(arch: str = "compact", num_classes: int = NUM_CLASSES, **kw) -> nn.Module:
    """A video classifier by name: compact | model3d | r3d_18 | r2plus1d_18."""
    if arch not in VIDEO_ARCHS:
        raise _unknown(arch, VIDEO_ARCHS)
    return VIDEO_ARCHS[arch](num_classes=num_classes, **kw)


def make_image_classifier(arch: str = "image_resnet18", num_classes: int = NUM_CLASSES, **kw) -> nn.Module:
    """A first+last-frame image classifier by name: image_resnet18 | image_compact."""
    if arch not in IMAGE_ARCHS:
        raise _unknown(arch, IMAGE_ARCHS)
    return IMAGE_ARCHS[arch](num_classes=num_classes, **kw)


def make_classifier(arch: str, num_classes: int = NUM_CLASSES, **kw) -> nn.Module:
    """Any classifier by name (video or image)."""
    if arch in IMAGE_ARCHS:
        return make_image_classifier(arch, num_classes, **kw)
    return make_video_classifier(arch, num_classes, **kw)


def _time_forward(arch: str, batch: int = 4, repeats: int = 3) -> float:
    """Seconds per clip of a no-grad eval-mode forward pass at the arch's default clip (best of ``repeats``)."""
    import time

    cfg = DEFAULT_CLIPS[arch]
    model = make_classifier(arch).eval()
    x = torch.randn(batch, 3, cfg.clip_len, cfg.size, cfg.size)
    best = float("inf")
    with torch.no_grad():
        model(x)  # warm-up
        for _ in range(repeats):
            t0 = time.perf_counter()
            model(x)
            best = min(best, time.perf_counter() - t0)
    return best / batch


if __name__ == "__main__":  # python -m concept2robot.rewards.classifiers [ARCH ...]: forward cost per clip
    import sys

    for name in sys.argv[1:] or list(ARCHS):
        c = DEFAULT_CLIPS[name]
        batch = 16 if name in ("compact", "image_compact", "image_resnet18") else 2
        ms = 1000 * _time_forward(name, batch=batch)
        print(f"{name:15s} {c.clip_len}x{c.size}x{c.size}  {ms:8.1f} ms/clip  (batch {batch}, {torch.get_num_threads()} threads)")
