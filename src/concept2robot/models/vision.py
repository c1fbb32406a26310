"""Image encoders for the initial scene (120 x 160 RGB), both ending in an MLP to 256 (paper).

- :class:`CompactCNN`: four strided convolutions, the CPU default (a few ms per image on one core).
- :class:`ResNet18Encoder`: torchvision ResNet18 with random init, trained end-to-end as in the paper.

Both accept ``uint8 (B, H, W, 3)`` (what the env and the replay buffer hold, channel-last) or
``float (B, 3, H, W)`` in [0, 1], and normalise inside with the ImageNet statistics, so callers never
preprocess and the replay buffer can keep images as uint8.
"""
from __future__ import annotations

import torch
from torch import nn

IMAGE_SHAPE = (120, 160, 3)  # H, W, C of the env's camera
_MEAN = (0.485, 0.456, 0.406)
_STD = (0.229, 0.224, 0.225)


def to_float_image(images: torch.Tensor) -> torch.Tensor:
    """uint8 (B, H, W, 3) or float (B, 3, H, W) in [0, 1] -> float (B, 3, H, W) in [0, 1]."""
    if not isinstance(images, torch.Tensor):
        raise TypeError(f"images must be a torch.Tensor, got {type(images).__name__}")
    if images.dim() != 4:
        raise ValueError(f"images must be batched (4-D); got shape {tuple(images.shape)}")
    if images.dtype == torch.uint8:
        if images.shape[-1] != 3:
            raise ValueError(f"uint8 images must be channel-last (B, H, W, 3); got {tuple(images.shape)}")
        return images.permute(0, 3, 1, 2).contiguous().float().div_(255.0)  # NCHW: faster convs on CPU
    if not images.is_floating_point():
        raise TypeError(f"images must be uint8 or floating point, got {images.dtype}")
    if images.shape[1] != 3:
        raise ValueError(f"float images must be channel-first (B, 3, H, W) in [0, 1]; got {tuple(images.shape)}")
    return images.float()


class _Normalise(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("mean", torch.tensor(_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return (to_float_image(images) - self.mean) / self.std


class CompactCNN(nn.Module):
    """Small CNN: 4 stride-2 convs (16-32-64-128) with GroupNorm, two coordinate channels, MLP to 256.

    Why GroupNorm rather than BatchNorm: the same network acts on one image and trains on batches, and
    its output must not depend on the batch. Why coordinate channels: where the object sits matters for
    the trajectory, and plain convolutions are translation-equivariant. The spatial map is pooled to a
    fixed 4 x 5 grid (not globally), so position survives and any input size works.
    """

    def __init__(self, out_dim: int = 256, channels: tuple[int, ...] = (16, 32, 64, 128), grid: tuple[int, int] = (4, 5)) -> None:
        super().__init__()
        self.out_dim = out_dim
        self.normalise = _Normalise()
        layers: list[nn.Module] = []
        c_in = 3 + 2
        for i, c in enumerate(channels):
            k = 5 if i == 0 else 3
            layers += [nn.Conv2d(c_in, c, k, stride=2, padding=k // 2), nn.GroupNorm(8, c), nn.ReLU(inplace=True)]
            c_in = c
        self.convs = nn.Sequential(*layers)
        self.pool = nn.AdaptiveAvgPool2d(grid)
        self.mlp = nn.Sequential(nn.Flatten(), nn.Linear(c_in * grid[0] * grid[1], 256), nn.ReLU(inplace=True), nn.Linear(256, out_dim))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = self.normalise(images)
        B, _, H, W = x.shape
        ys = torch.linspace(-1.0, 1.0, H, device=x.device, dtype=x.dtype).view(1, 1, H, 1).expand(B, 1, H, W)
        xs = torch.linspace(-1.0, 1.0, W, device=x.device, dtype=x.dtype).view(1, 1, 1, W).expand(B, 1, H, W)
        # channels-last convolutions: 1.3-1.5x faster forward + backward on the CPU (oneDNN), same values
        x = torch.cat([x, ys, xs], dim=1).contiguous(memory_format=torch.channels_last)
        return self.mlp(self.pool(self.convs(x)).contiguous())


class ResNet18Encoder(nn.Module):
    """ResNet18 trunk (random init, trained end-to-end) -> conv 512->256 stride 2 -> 1536 -> MLP to 256.

    Matches the reference: for 120 x 160 input the trunk gives 512 x 4 x 5, the strided conv 256 x 2 x 3.
    An adaptive pool to 2 x 3 (the identity at 120 x 160) lets smaller test images through.
    """

    def __init__(self, out_dim: int = 256) -> None:
        super().__init__()
        from torchvision.models import resnet18

        self.out_dim = out_dim
        self.normalise = _Normalise()
        r = resnet18(weights=None)
        self.trunk = nn.Sequential(r.conv1, r.bn1, r.relu, r.maxpool, r.layer1, r.layer2, r.layer3, r.layer4)
        self.reduce = nn.Sequential(nn.Conv2d(512, 256, 3, stride=2, padding=1), nn.ReLU(inplace=True), nn.AdaptiveAvgPool2d((2, 3)))
        self.mlp = nn.Sequential(nn.Flatten(), nn.Linear(256 * 2 * 3, 256), nn.ReLU(inplace=True), nn.Linear(256, out_dim))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.reduce(self.trunk(self.normalise(images))))


VISION_ENCODERS = {"compact": CompactCNN, "resnet18": ResNet18Encoder}


def make_vision_encoder(name: str = "compact", out_dim: int = 256) -> nn.Module:
    """Build a vision encoder by name: ``"compact"`` (CPU default) or ``"resnet18"`` (paper)."""
    try:
        cls = VISION_ENCODERS[name.lower()]
    except (KeyError, AttributeError):
        raise ValueError(f"unknown vision encoder {name!r}; choose one of {sorted(VISION_ENCODERS)}") from None
    return cls(out_dim=out_dim)
