"""Actor and critic of the stage-1 contextual bandit (one whole-trajectory action per episode).

Interface shared by both networks (the *task input*):

- ``images``: ``uint8 (B, 120, 160, 3)`` tensor (channel-last, as rendered and as stored in the replay
  buffer) or ``float (B, 3, H, W)`` in [0, 1]; numpy arrays are accepted and converted. Any device:
  they are moved to the network's device.
- ``instructions``: either a sequence of B strings (encoded through the frozen, cached
  :class:`~concept2robot.models.language.LanguageEncoder` attached to the network) or a
  :class:`~concept2robot.models.language.TokenFeatures` batch (already encoded, e.g. a pre-encoded
  vocabulary indexed by replay ids).

A :class:`TaskEncoder` turns that pair into the 384-d task embedding (language 128 + vision 256). Actor and
critic each own one (own weights, as in the paper); the frozen text model is shared and is never part of
their ``state_dict``.

The actor outputs the flat action of :class:`~concept2robot.trajectory.TrajectoryModel`:
``[goal delta (7), forces (T, 7) row-major]``, inside the bounds by construction (tanh * bound).
"""
from __future__ import annotations

from typing import Sequence, Union

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from concept2robot.models.language import DEFAULT_MAX_LENGTH, InstructionEmbedding, LanguageEncoder, TokenFeatures
from concept2robot.models.vision import make_vision_encoder
from concept2robot.trajectory import DOF, TrajectoryModel

Instructions = Union[Sequence[str], TokenFeatures]
ImagesLike = Union[torch.Tensor, np.ndarray]

LANG_DIM = 128
VISION_DIM = 256
TASK_DIM = LANG_DIM + VISION_DIM  # 384


def _mlp(sizes: Sequence[int], final_act: bool = False) -> nn.Sequential:
    """ReLU MLP with He-initialised weights and zero biases.

    Why not PyTorch's default init: it shrinks activations layer by layer and its random biases add a
    shared component, so at init the heads map different contexts to nearly the same output
    (cosine 0.99 after four layers), and the actor needs hundreds of steps to become context-dependent.
    """
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        lin = nn.Linear(sizes[i], sizes[i + 1])
        nn.init.kaiming_normal_(lin.weight, nonlinearity="relu")
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if i < len(sizes) - 2 or final_act:
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


def _small_init(layer: nn.Module, scale: float = 3e-3) -> None:
    """DDPG-style near-zero init of an output layer: the untrained actor acts near the start pose."""
    nn.init.uniform_(layer.weight, -scale, scale)
    nn.init.zeros_(layer.bias)


class TaskEncoder(nn.Module):
    """(images, instructions) -> task embedding (B, 384) = [instruction 128, vision 256]."""

    def __init__(
        self,
        language: LanguageEncoder | None = None,
        token_dim: int | None = None,
        vision: str | nn.Module = "compact",
        lang_dim: int = LANG_DIM,
        vision_dim: int = VISION_DIM,
    ) -> None:
        super().__init__()
        if token_dim is None:
            if language is None:
                raise ValueError("TaskEncoder needs a LanguageEncoder or an explicit token_dim")
            token_dim = language.dim
        self.language = language  # plain attribute: frozen, shared, not in state_dict
        max_length = language.max_length if language is not None else DEFAULT_MAX_LENGTH
        self.instruction = InstructionEmbedding(token_dim, out_dim=lang_dim, max_length=max_length)
        self.vision = make_vision_encoder(vision, out_dim=vision_dim) if isinstance(vision, str) else vision
        # Per-branch LayerNorm: unit-scale features for the heads, neither branch drowning the other.
        # Why: with default init the branch outputs are ~0.1 per dimension, so the heads' outputs move
        # slowly per Adam step and context differences stay invisible to the actor for hundreds of steps.
        self.lang_norm = nn.LayerNorm(lang_dim)
        self.vision_norm = nn.LayerNorm(vision_dim)
        self.out_dim = lang_dim + vision_dim

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    def tokens(self, instructions: Instructions) -> TokenFeatures:
        """Token features on this module's device, from strings (via the cache) or as given."""
        if isinstance(instructions, TokenFeatures):
            tf = instructions
        else:
            if self.language is None:
                raise ValueError("instructions given as strings but this network has no LanguageEncoder; pass TokenFeatures")
            tf = self.language.encode(instructions)
        return tf.to(self.device)

    def images(self, images: ImagesLike) -> torch.Tensor:
        if isinstance(images, np.ndarray):
            images = torch.from_numpy(np.ascontiguousarray(images))
        return images.to(self.device, non_blocking=True)

    def forward(self, images: ImagesLike, instructions: Instructions) -> torch.Tensor:
        img = self.images(images)
        tf = self.tokens(instructions)
        if len(tf) != img.shape[0]:
            raise ValueError(f"{img.shape[0]} images but {len(tf)} instructions; one instruction per image")
        return torch.cat([self.lang_norm(self.instruction(tf)), self.vision_norm(self.vision(img))], dim=1)


class Actor(nn.Module):
    """Policy: task embedding -> goal delta (MLP 384-256-128-64-7) and forces (1-D transposed convs over time).

    Forces: the 384-d embedding is a length-1 sequence; ConvTranspose1d 384->256 (k4, s1) gives length 4,
    then four (k3, s2, p1) layers 256->128->64->64->7 give 7, 13, 25, 49. Neighbouring time steps share
    weights, so force profiles come out smooth rather than as 343 independent numbers. For T != 49 the
    49-step profile is linearly resampled to T. ``goal_only`` (H1 ablation) outputs zero forces.
    """

    def __init__(
        self,
        trajectory: TrajectoryModel | None = None,
        language: LanguageEncoder | None = None,
        token_dim: int | None = None,
        vision: str | nn.Module = "compact",
        goal_only: bool | None = None,
    ) -> None:
        super().__init__()
        self.trajectory = trajectory if trajectory is not None else TrajectoryModel()
        self.goal_only = bool(self.trajectory.goal_only if goal_only is None else goal_only)
        self.steps = self.trajectory.steps
        self.action_dim = self.trajectory.action_dim
        self.encoder = TaskEncoder(language, token_dim, vision)
        d = self.encoder.out_dim
        self.goal_head = _mlp([d, 256, 128, 64, DOF])
        _small_init(self.goal_head[-1])
        self.force_head = nn.Sequential(
            nn.ConvTranspose1d(d, 256, kernel_size=4, stride=1), nn.ReLU(inplace=True),
            nn.ConvTranspose1d(256, 128, 3, stride=2, padding=1), nn.ReLU(inplace=True),
            nn.ConvTranspose1d(128, 64, 3, stride=2, padding=1), nn.ReLU(inplace=True),
            nn.ConvTranspose1d(64, 64, 3, stride=2, padding=1), nn.ReLU(inplace=True),
            nn.ConvTranspose1d(64, DOF, 3, stride=2, padding=1),
        )
        _small_init(self.force_head[-1])
        self.register_buffer("goal_scale", torch.as_tensor(self.trajectory.goal_bounds, dtype=torch.float32))
        self.register_buffer("force_scale", torch.as_tensor(self.trajectory.force_envelope(), dtype=torch.float32))

    def goal_and_forces(self, embedding: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Task embedding (B, 384) -> goal delta (B, 7), forces (B, T, 7) inside the bounds, and the
        pre-tanh values (B, 7 + 7T; zeros for the forces when goal_only) for a saturation penalty."""
        pre_goal = self.goal_head(embedding)
        goal = torch.tanh(pre_goal) * self.goal_scale
        B = embedding.shape[0]
        if self.goal_only:
            zeros = embedding.new_zeros(B, self.steps, DOF)
            return goal, zeros, torch.cat([pre_goal, zeros.reshape(B, -1)], dim=1)
        raw = self.force_head(embedding.unsqueeze(-1))  # (B, 7, 49)
        if raw.shape[-1] != self.steps:
            raw = F.interpolate(raw, size=self.steps, mode="linear", align_corners=True)
        raw = raw.transpose(1, 2)  # (B, T, 7)
        forces = torch.tanh(raw) * self.force_scale[None, :, None]
        return goal, forces, torch.cat([pre_goal, raw.reshape(B, -1)], dim=1)

    def from_embedding(self, embedding: torch.Tensor, return_preact: bool = False):
        """Flat action (B, 7 + 7T); with ``return_preact`` also the pre-tanh values (same layout)."""
        goal, forces, pre = self.goal_and_forces(embedding)
        action = torch.cat([goal, forces.reshape(goal.shape[0], -1)], dim=1)
        return (action, pre) if return_preact else action

    def drop_encoder(self) -> None:
        """Remove the actor's own task encoder, for a learner whose actor reads another network's embedding.

        Why: such an actor never uses it, so it should neither sit in checkpoints nor look trained. It is
        built first and then dropped, so that a seed draws the same initial heads (and critic) either way.
        """
        self.encoder = None

    def forward(self, images: ImagesLike, instructions: Instructions) -> torch.Tensor:
        """Flat action (B, 7 + 7T) in the TrajectoryModel layout."""
        if self.encoder is None:
            raise ValueError("this actor has no encoder of its own (actor_input='critic'): act through its "
                             "learner (DDPGCEM.act), which feeds it the critic's embedding")
        return self.from_embedding(self.encoder(images, instructions))


class Critic(nn.Module):
    """Q(s, a) ~ expected reward of action a in context s (bandit: no bootstrapping).

    Own task encoder (384) + per head an action MLP 350-256-256-128 on the action divided by its
    bounds (so goal metres and forces of +-49 enter on the same scale) and a head 512-128-64-16-1.
    ``heads`` > 1 is an ensemble sharing the encoder: where the heads disagree the critic is
    extrapolating, and ``pessimism`` (k in mean - k std) keeps the actor and CEM from climbing such
    artefacts (with 2 heads, k = 1 is their minimum, as in clipped double Q). ``embed`` and
    ``q_from_embedding`` are split so CEM scores many candidate actions per context while running the
    image and text branches once.
    """

    def __init__(
        self,
        trajectory: TrajectoryModel | None = None,
        language: LanguageEncoder | None = None,
        token_dim: int | None = None,
        vision: str | nn.Module = "compact",
        heads: int = 1,
    ) -> None:
        super().__init__()
        if heads < 1:
            raise ValueError(f"critic heads must be >= 1; got {heads}")
        self.trajectory = trajectory if trajectory is not None else TrajectoryModel()
        self.action_dim = self.trajectory.action_dim
        self.encoder = TaskEncoder(language, token_dim, vision)
        self.action_mlps = nn.ModuleList([_mlp([self.action_dim, 256, 256, 128], final_act=True) for _ in range(heads)])
        self.heads = nn.ModuleList([_mlp([self.encoder.out_dim + 128, 128, 64, 16, 1]) for _ in range(heads)])
        for head in self.heads:
            _small_init(head[-1])  # Q starts near 0 instead of at +-several (rewards live in ~[0, 1])
        _, high = self.trajectory.action_low_high()
        self.register_buffer("action_scale", torch.as_tensor(np.maximum(high, 1e-6), dtype=torch.float32))

    def embed(self, images: ImagesLike, instructions: Instructions) -> torch.Tensor:
        return self.encoder(images, instructions)

    def q_heads(self, embedding: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Every head's estimate: (B, A) -> (B, K), or candidates (B, M, A) -> (B, M, K)."""
        action = action.to(embedding.device, torch.float32)
        if action.shape[-1] != self.action_dim:
            raise ValueError(f"action has last dim {action.shape[-1]}; expected {self.action_dim}")
        scaled = action / self.action_scale
        e = embedding if scaled.dim() == 2 else embedding.unsqueeze(1).expand(-1, scaled.shape[1], -1)
        return torch.cat([head(torch.cat([e, mlp(scaled)], dim=-1)) for mlp, head in zip(self.action_mlps, self.heads)], -1)

    def q_from_embedding(self, embedding: torch.Tensor, action: torch.Tensor, pessimism: float = 0.0) -> torch.Tensor:
        """embedding (B, 384) with action (B, A) -> (B,), or with candidates (B, M, A) -> (B, M):
        the heads' mean minus ``pessimism`` times their (population) std."""
        q = self.q_heads(embedding, action)
        if q.shape[-1] == 1 or not pessimism:
            return q.mean(-1)
        return q.mean(-1) - pessimism * q.std(-1, unbiased=False)

    def forward(self, images: ImagesLike, instructions: Instructions, action: torch.Tensor) -> torch.Tensor:
        return self.q_from_embedding(self.embed(images, instructions), action)
