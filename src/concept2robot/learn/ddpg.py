"""DDPG + CEM for the stage-1 contextual bandit (one whole-trajectory action per episode).

Why no bootstrapping and no target networks: each episode is a single step, so the critic's target is
just the observed reward (MSE regression of Q(s, a) on r); the actor ascends Q(s, actor(s)), updated
every ``actor_update_every``-th critic step (the reference: every 2nd). Actions are chosen by the actor,
optionally refined by CEM on the critic (paper: at train and test time), then perturbed by Gaussian
exploration noise whose sigma (a fraction of each dimension's half range) decays linearly from
``noise_sigma_start`` to ``noise_sigma_end``. The first ``warmup_episodes`` exploring episodes use random
actions (zero-mean Gaussian, ``warmup_sigma`` of the half range, clipped) so the critic sees a broad
spread before the actor trusts it.

Only the learner lives here; the loop (env interaction, replay filling, eval, checkpoint files,
progress bar) is the caller's. Counting: every ``act(..., explore=True)`` call counts its B rows as B
episodes (one action per episode in the bandit), which drives warm-up and the noise schedule.

``state_dict()`` holds networks, optimisers, counters and RNG states, so ``load_state_dict`` resumes
exactly (the replay buffer is saved separately, see ``replay.py``); it loads with
``torch.load(..., weights_only=True)``. ``load_networks`` moves weights across a goal-only -> forces
stage switch (the reference's two-stage schedule).

Three departures from the plain reference learner, each for a measured failure:
- Exploration, warm-up and CEM move the forces through a few smooth knots per dimension
  (``force_knots``): per-step white noise cancels inside the spring-damper and never finds a detour.
- The critic is an ensemble (``critic_heads``) and the actor and CEM climb mean - k std
  (``critic_pessimism``), not the mean, so they do not chase what the heads disagree on.
- Self-imitation (``actor_imitation``): replayed actions whose reward beat the critic's value of the
  actor's own action pull the actor towards them. Without it, task 45 reached 1.00 success and then
  collapsed to 0.05 in the forces stage, the actor drifting to where the critic over-estimated.

Measured on a synthetic 2-context bandit (tests/test_learn.py): goal-only learning reaches 0.9-0.99 of
the optimum within ~600 episodes; with the full 350-d action the critic needs far more data, hence the
goal-only first stage in the loop.
"""
from __future__ import annotations

import contextlib
import json
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from concept2robot.learn.cem import cem_search
from concept2robot.learn.replay import Batch
from concept2robot.models.language import LanguageEncoder, TokenFeatures
from concept2robot.models.policy import Actor, Critic, ImagesLike, Instructions
from concept2robot.trajectory import DOF, TrajectoryModel


STAGE1_GRIPPER_COST = 0.1  # measured with the 80-task classifier, goal-only: see DDPGConfig.gripper_cost
STAGE1_ACTION_COST = 0.05  # a quarter of the reference's reward shaping (0.2, the default of sessions
# 14-48), next to STAGE1_WORKSPACE_COST: at 0.2 it priced 42's carry below the task's 10 cm, at 0 the goal
# runs to the box's corners (40: diagonal past the task's cone) and the end of a slide (86: 46 cm). See
# DDPGConfig.action_cost and docs/stage1-findings.md, session 49. A default of the classifier rewards only
# (single_task.stage1_ddpg_config): it broke the success-predicate reward (42, 104, 105 at 0.00)
STAGE1_WORKSPACE_COST = 1.0  # the classifier rewards' default since session 49: see DDPGConfig.workspace_cost

MOTION_STEP = np.array([0.2, 0.2, 0.12])  # m per axis: the largest step between a random motion's via-points
MOTION_START, MOTION_END, MOTION_GAP = 0.15, 0.9, 0.15  # when its via-points are reached (episode fractions)
SWITCH_START, SWITCH_END = 0.3, 0.9  # gripper_switches: when the gripper crosses the grasp threshold
SWITCH_THRESHOLD, SWITCH_MARGIN = 0.5, 1.005  # the executor's threshold (a change of 0.5), and 0.5 % beyond it
SWITCH_LIFT, SWITCH_LIFT_STEPS = 0.12, 8  # up to 12 cm of lift over 8 steps after the switch


ACTOR_INPUTS = ("own", "critic")


@dataclass
class DDPGConfig:
    """Everything that defines a learner; saved next to checkpoints as JSON."""

    vision: str = "compact"  # "compact" (CPU default) or "resnet18" (paper)
    language_model_dir: str | None = None  # None: bundled all-MiniLM-L6-v2
    language_max_length: int = 32
    language_cache_dir: str | None = None  # on-disk token-feature cache (optional)
    steps: int = 49  # trajectory steps T (action = 7 + 7 T)
    goal_only: bool = False  # H1 ablation: forces fixed at zero
    actor_lr: float = 1e-4  # reference: 1e-5 for both, with ~500k episodes per task
    critic_lr: float = 1e-4
    weight_decay: float = 0.0
    batch_size: int = 64
    actor_update_every: int = 2
    grad_clip_norm: float | None = 10.0
    # Penalty on the actor's pre-tanh outputs: keeps it out of tanh saturation, where the critic's
    # extrapolation would otherwise park it at the bounds with zero gradient for good.
    actor_preact_penalty: float = 1e-3
    actor_force_penalty: float = 0.0  # L2 on the forces (relative to their envelope) in the actor loss:
    # the forces stage then only departs from the goal stage's straight path where the critic insists
    action_cost: float = 0.0  # the actor and CEM maximise Q(s, a) - action_cost * mean|a| / half range
    # (goal dims, plus force dims when they are on): the reference's reward shaping r - 0.1..0.2 mean|goal|,
    # applied exactly rather than learnt, so the critic still regresses the reward model's own score.
    # Why: the classifier extrapolates at the bounds, and a policy that drifts to the goal box's corners
    # (or opens the gripper for nothing) pays for it. 0 here (the plain learner, and what configs saved
    # before it was a stage-1 default ran with); stage 1 uses STAGE1_ACTION_COST with a classifier reward.
    gripper_cost: float = 0.0  # the actor and CEM also pay gripper_cost x |gripper change| (0 .. 1): the
    # demonstrator's fingers never visibly open, so the video reward cannot see a release, and without a
    # price the gripper of a held-object task drifts open and drops what it carries (40, 86). Unlike
    # action_cost it leaves the motion's length free. 0 here (the plain learner, and what configs saved
    # before the field existed ran with); stage 1 (SingleTaskConfig, `c2r train single`) uses
    # STAGE1_GRIPPER_COST. It costs the tasks that must let go (105: 0.40 -> 0.00 on seed 0).
    workspace_cost: float = 0.0  # the actor and CEM also pay workspace_cost x the mean over the steps of
    # how far the planned path of the grasp point lies outside the executor's workspace box (summed over x,
    # y, z, relative to their half range; set_workspace gives the box relative to the start). Why: the
    # executor clips such a plan, so it acts like one on the box's face, and without the action cost the
    # goal runs to the bounds (104: 35 cm under the table, where a lift after a release cannot be seen).
    # Unlike action_cost it prices nothing the robot can execute (the put). 0 here (the plain learner);
    # stage 1 uses STAGE1_WORKSPACE_COST with a classifier reward, since session 49.
    workspace_reach: float = 0.0  # m: with workspace_cost, the box is also cut to +-workspace_reach
    # about the start on each axis (0: the workspace alone). Why: inside the workspace the classifier
    # still pays a slide run to the bounds (86: 46 cm, lifting the cube 3.4 cm off the table), where
    # the action cost, which prices every motion by its size, shortened 42's carry below the task's
    # 10 cm; the Table I tasks' motions are at most ~25 cm per axis.
    goal_anchor: float = 0.0  # forces stage: the actor and CEM also pay goal_anchor x the mean squared
    # distance (relative to the half range) of the goal from the goal stage's final actor's goal for the
    # same scene (set_goal_anchor). The reference pulls the goal towards the stage-1 goal the same way
    # (an MSE at 0.01 in its units). Off by default: at 5 it keeps a goal stage that already succeeds
    # (94 seed 2: 0.10 -> 0.95) but also holds one that has not yet (40 seed 1: 0.85 -> 0.00); over 16
    # seed pairs picked without looking at the outcome it is behind, 0.68 against 0.77 (docs/stage1-findings.md).
    warmup_episodes: int = 1000
    warmup_sigma: float = 0.5
    noise_sigma_start: float = 0.5
    noise_sigma_end: float = 0.1
    noise_decay_episodes: int = 20_000
    force_noise_scale: float = 0.2  # force dims explore at this fraction of the goal dims' relative noise:
    # noise of the full envelope (+-49) sends the hand flailing and drowns the goal's signal
    force_knots: int = 4  # exploration, warm-up and CEM move the forces through this many knots per
    # dimension (smooth profiles, TrajectoryModel.smooth_basis); 0: independent per-step noise
    explore_motions: float = 0.0  # with forces, after warm-up: this fraction of exploring episodes acts a
    # random key-pose motion (random_motions: 2-4 via-points, maybe a gripper change) instead of actor +
    # noise. Why: a put's motion (carry, lower, let go, lift away) lies 20-30 noise sigmas from a goal-stage
    # policy, where local noise and CEM never reach (benchmarks/limits_probe.py --reference oracle)
    explore_gripper: float = 0.0  # after warm-up: this fraction of the other exploring episodes keep the
    # actor's (noisy) arm and replace the gripper channel by a random switch (gripper_switches): a goal
    # whose spring-damper path crosses the grasp threshold (|change| 0.5) at a random step, and with
    # forces a lift of the hand after it. Why: a put's release must come late, after the place, which
    # only a gripper goal in a narrow band (0.511-0.567 for a crossing after 60 % of it) gives;
    # Gaussian noise on the whole action almost never lands in it with the arm at the place (task 104)
    actor_input: str = "own"  # what the actor's heads read: "own", its own encoder (the paper's), or
    # "critic", the critic's task embedding, detached (the actor's loss does not train it). Why: on 7 of the
    # 8 Table I tasks the own encoder's image features end the same on every scene (across-scene spread
    # under 1 % of their size), so the policy acts one motion whatever the scene, while the critic's,
    # which must regress a reward that depends on the scene, keep a spread of ~25 % (session 36). With
    # "critic" the actor has no encoder of its own (``Actor.drop_encoder``; older checkpoints still load).
    critic_heads: int = 2  # critic ensemble size (shared encoder)
    critic_pessimism: float = 1.0  # actor and CEM maximise mean - k std over the heads
    actor_imitation: float = 5.0  # self-imitation: the actor also regresses onto replayed actions whose
    # observed reward beats the critic's value of the actor's own action (weight: that margin). It pulls
    # the actor towards what really worked rather than towards the critic's extrapolation, which is what
    # made the forces stage collapse late (measured on task 45 with both the video and success rewards).
    use_cem: bool = True  # default for act(); paper: CEM for training and test actions
    cem_samples: int = 64
    cem_elites: int = 6
    cem_iterations: int = 4
    cem_init_sigma: float = 0.1
    cem_pick: str = "best"  # "best": the top-scoring candidate; "mean": the final elite mean (cem.py);
    # at test time on the Table I runs the two differ by at most a few scenes (benchmarks/cem_probe.py)
    replay_capacity: int = 50_000  # for the loop that builds the ReplayBuffer
    seed: int = 0
    device: str = "cpu"  # "cpu" or "cuda" (or "cuda:N")

    def __post_init__(self) -> None:
        if self.actor_update_every < 1 or self.batch_size < 1:
            raise ValueError("actor_update_every and batch_size must be >= 1")
        if self.actor_input not in ACTOR_INPUTS:
            raise ValueError(f"actor_input {self.actor_input!r}: use one of {ACTOR_INPUTS}")
        if self.actor_input == "critic" and self.goal_anchor:
            raise ValueError("goal_anchor needs actor_input='own': the anchor is a frozen actor with its own encoder")
        for name in ("explore_motions", "explore_gripper"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} is a fraction of episodes in [0, 1], got {getattr(self, name)}")
        if not 0 <= self.noise_sigma_end <= self.noise_sigma_start:
            raise ValueError("need 0 <= noise_sigma_end <= noise_sigma_start")
        if self.cem_pick not in ("best", "mean"):
            raise ValueError(f"cem_pick must be 'best' or 'mean', got {self.cem_pick!r}")
        for name in ("action_cost", "gripper_cost", "workspace_cost", "workspace_reach", "goal_anchor"):
            value = getattr(self, name)
            if not (value >= 0 and np.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")

    @property
    def has_action_cost(self) -> bool:
        return bool(self.action_cost or self.gripper_cost)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "DDPGConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown DDPGConfig field(s) {unknown}")
        return cls(**dict(d))

    def save_json(self, path: str | os.PathLike) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n")

    @classmethod
    def load_json(cls, path: str | os.PathLike) -> "DDPGConfig":
        return cls.from_dict(json.loads(Path(path).read_text()))


def resolve_device(name: str) -> torch.device:
    """Honour ``--device``: refuse cuda when there is none rather than silently training on CPU."""
    dev = torch.device(name)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} requested but CUDA is not available on this machine")
    return dev


@contextlib.contextmanager
def _frozen(module: nn.Module) -> Iterator[None]:
    """Module in eval mode with no parameter gradients (the actor step must not touch the critic)."""
    was_training = module.training
    flags = [p.requires_grad for p in module.parameters()]
    module.eval()
    for p in module.parameters():
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p, f in zip(module.parameters(), flags):
            p.requires_grad_(f)
        module.train(was_training)


def _adam(module: nn.Module, lr: float, weight_decay: float) -> torch.optim.Adam:
    """Adam, fused where the build supports it (6x faster steps on CPU for these ~2M-parameter nets)."""
    try:
        return torch.optim.Adam(module.parameters(), lr=lr, weight_decay=weight_decay, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(module.parameters(), lr=lr, weight_decay=weight_decay)


class DDPGCEM:
    """Stage-1 learner: actor + critic + their Adam optimisers, exploration schedule and CEM."""

    def __init__(self, config: DDPGConfig | None = None, language: LanguageEncoder | None = None) -> None:
        self.config = cfg = config if config is not None else DDPGConfig()
        self.device = resolve_device(cfg.device)
        self.trajectory = TrajectoryModel(steps=cfg.steps, goal_only=cfg.goal_only)
        if language is None:
            language = LanguageEncoder(cfg.language_model_dir, cfg.language_max_length, cfg.language_cache_dir)
        self.language = language
        low, high = self.trajectory.action_low_high()
        if cfg.goal_only:  # the effective action space: CEM and noise must not move the forces
            low[DOF:] = 0.0
            high[DOF:] = 0.0
        self.low, self.high = low.astype(np.float32), high.astype(np.float32)
        self.half_range = (self.high - self.low) / 2.0
        # for the actor's action-distance terms (clamped: goal-only force bounds are 0)
        self._half_range_t = torch.as_tensor(np.maximum(self.half_range, 1e-6), device=self.device)
        self.noise_scale = self.half_range.copy()  # per-dimension std of unit exploration noise
        self.noise_scale[DOF:] *= cfg.force_noise_scale
        # Smooth exploration: unit noise z in the basis' coefficients, action offset = basis z.
        self.basis: np.ndarray | None = None
        if cfg.force_knots > 0:
            self.basis = self.trajectory.smooth_basis(0 if cfg.goal_only else cfg.force_knots)
            self.noise_basis = self.basis.copy()
            self.noise_basis[:, DOF:] *= cfg.force_noise_scale
        # Deterministic init from cfg.seed without clobbering the caller's global torch RNG.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            self.actor = Actor(self.trajectory, language, vision=cfg.vision).to(self.device)
            self.critic = Critic(self.trajectory, language, vision=cfg.vision, heads=cfg.critic_heads).to(self.device)
        if cfg.actor_input != "own":
            self.actor.drop_encoder()  # it reads the critic's embedding (actor_embedding)
        self.actor_opt = _adam(self.actor, cfg.actor_lr, cfg.weight_decay)
        self.critic_opt = _adam(self.critic, cfg.critic_lr, cfg.weight_decay)
        self.goal_anchor_actor: Actor | None = None  # the goal stage's final actor (set_goal_anchor)
        self.set_workspace(None)  # self.workspace: (2, 3) box of the grasp point relative to the start
        from_goal, from_forces = self.trajectory.path_response()
        self._path_from_goal = torch.as_tensor(from_goal, dtype=torch.float32, device=self.device)
        self._path_from_forces = torch.as_tensor(from_forces, dtype=torch.float32, device=self.device)
        self.rng = np.random.default_rng(cfg.seed)
        self.episodes = 0  # exploring episodes acted so far (drives warm-up and noise)
        self.critic_steps = 0
        self.actor_steps = 0

    # --- schedule ---------------------------------------------------------------------------------
    @property
    def in_warmup(self) -> bool:
        return self.episodes < self.config.warmup_episodes

    def noise_sigma(self, episode: int | None = None) -> float:
        """Exploration sigma (fraction of half range) at ``episode`` (default: now)."""
        c = self.config
        e = self.episodes if episode is None else episode
        frac = min(1.0, max(0.0, (e - c.warmup_episodes) / max(1, c.noise_decay_episodes)))
        return c.noise_sigma_start + (c.noise_sigma_end - c.noise_sigma_start) * frac

    # --- acting -----------------------------------------------------------------------------------
    def _tokens(self, instructions: Instructions) -> TokenFeatures:
        tf = instructions if isinstance(instructions, TokenFeatures) else self.language.encode(list(instructions))
        return tf.to(self.device)

    def _images(self, images: ImagesLike) -> torch.Tensor:
        if isinstance(images, np.ndarray):
            images = torch.from_numpy(np.ascontiguousarray(images))
        return images.to(self.device)

    def set_goal_anchor(self, actor_state: Mapping[str, Any]) -> None:
        """Freeze a copy of an actor (its ``state_dict``: the goal stage's at the switch) whose goal
        this learner's goals are pulled towards (``config.goal_anchor``); kept in checkpoints."""
        anchor = Actor(self.trajectory, self.language, vision=self.config.vision).to(self.device)
        anchor.load_state_dict(actor_state)
        anchor.eval()
        for p in anchor.parameters():
            p.requires_grad_(False)
        self.goal_anchor_actor = anchor

    def set_workspace(self, box: np.ndarray | None) -> None:
        """The executor's workspace box (2, 3: low, high, m) relative to the start grasp point, for
        ``config.workspace_cost``; kept in checkpoints. The cost's box is it cut to +-``workspace_reach``
        (when set). None: no workspace box (the cost then prices only the reach, if set)."""
        self.workspace: np.ndarray | None = None if box is None else np.asarray(box, np.float64).reshape(2, 3)
        reach = self.config.workspace_reach
        priced = np.array([[-np.inf] * 3, [np.inf] * 3]) if self.workspace is None else self.workspace.copy()
        if reach:
            priced = np.stack([np.maximum(priced[0], -reach), np.minimum(priced[1], reach)])
        self._workspace_t = (torch.as_tensor(priced, dtype=torch.float32, device=self.device)
                             if np.isfinite(priced).any() else None)

    def planned_positions(self, actions: torch.Tensor) -> torch.Tensor:
        """The trajectory model's planned grasp-point path (..., T, 3) relative to the start, for actions (..., A)."""
        T = self.trajectory.steps
        path = actions[..., None, :3] * self._path_from_goal[:, None]
        if not self.config.goal_only:
            forces = actions[..., DOF:].reshape(*actions.shape[:-1], T, DOF)[..., :3]
            path = path + torch.einsum("ts,...sd->...td", self._path_from_forces, forces)
        return path

    def workspace_violation(self, actions: torch.Tensor) -> torch.Tensor:
        """Mean over the steps of how far the planned path lies outside the priced box (set_workspace),
        summed over x, y, z relative to their half range (0 inside it). Actions (..., A) -> (...)."""
        if self._workspace_t is None:
            return torch.zeros(actions.shape[:-1], device=actions.device)
        path = self.planned_positions(actions)
        low, high = self._workspace_t[0], self._workspace_t[1]
        out = torch.relu(low - path) + torch.relu(path - high)
        return (out / self._half_range_t[:3]).sum(-1).mean(-1)

    def anchor_goals(self, images: torch.Tensor, tokens: TokenFeatures) -> torch.Tensor | None:
        """The anchor actor's goals (B, 7) for these contexts, or None when there is no anchor."""
        if self.goal_anchor_actor is None or not self.config.goal_anchor:
            return None
        with torch.no_grad():
            return self.goal_anchor_actor(images, tokens)[:, :DOF].float()

    def penalty(self, actions: torch.Tensor, anchor: torch.Tensor | None = None) -> torch.Tensor | float:
        """What the actor and CEM subtract from Q: the action cost, the workspace cost, plus ``goal_anchor`` x the mean
        squared relative distance of the goal from ``anchor`` (B, 7). Actions (B, A) or (B, M, A)."""
        out: torch.Tensor | float = self.action_cost(actions) if self.config.has_action_cost else 0.0
        if self.config.workspace_cost and self._workspace_t is not None:
            out = out + self.config.workspace_cost * self.workspace_violation(actions)
        if anchor is not None:
            target = anchor if actions.dim() == 2 else anchor[:, None, :]
            rel = (actions[..., :DOF] - target) / self._half_range_t[:DOF]
            out = out + self.config.goal_anchor * rel.pow(2).mean(-1)
        return out

    def action_cost(self, actions: torch.Tensor) -> torch.Tensor:
        """``config.action_cost`` x mean |a| relative to the half range, per action: goal dims, and
        force dims unless goal-only (then they are 0 anyway); plus ``config.gripper_cost`` x the goal's
        |gripper change|. Any leading shape (..., A) -> (...)."""
        c = self.config
        rel = (actions / self._half_range_t).abs()
        cost = rel[..., :DOF].mean(-1)
        if not c.goal_only:
            cost = cost + rel[..., DOF:].mean(-1)
        return c.action_cost * cost + c.gripper_cost * rel[..., DOF - 1]

    def _clip(self, a: np.ndarray) -> np.ndarray:
        return np.clip(a, self.low, self.high).astype(np.float32)

    def noise(self, n: int, sigma: float) -> np.ndarray:
        """Exploration offsets (n, A) at ``sigma`` of each dimension's noise scale: smooth force
        profiles through the knot basis, or independent per-step values when ``force_knots`` is 0."""
        if self.basis is not None:
            return sigma * self.rng.standard_normal((n, self.noise_basis.shape[1])) @ self.noise_basis.T
        return self.rng.standard_normal((n, len(self.low))) * (sigma * self.noise_scale)

    def random_actions(self, n: int) -> np.ndarray:
        """Warm-up actions: zero-mean noise at ``warmup_sigma``, clipped."""
        return self._clip(self.noise(n, self.config.warmup_sigma))

    def random_motions(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` random key-pose motions as actions (n, A) and the paths they were fitted to (n, T, 7).

        Each motion visits 2-4 via-points at sorted random times (MOTION_START .. MOTION_END, at least
        MOTION_GAP apart), each a random step (up to
        MOTION_STEP per axis) from the last, with minimum-jerk segments; with probability 1/2 the
        gripper changes by +-1 (opens or closes) on arrival at one of them after the first. The path
        is inverted to goal + forces (TrajectoryModel.forces_for_path) and clipped into the bounds, so
        late sharp moves are softened where the force envelope is small.
        """
        from concept2robot.tasks.spec import KeyPose, script_path

        T = self.trajectory.steps
        actions = np.zeros((n, len(self.low)), np.float32)
        paths = np.zeros((n, T, DOF))
        for i in range(n):
            k = int(self.rng.integers(2, 5))
            # sorted times in [MOTION_START, MOTION_END], at least MOTION_GAP apart (shorter segments
            # need more force than the envelope allows)
            span = MOTION_END - MOTION_START - (k - 1) * MOTION_GAP
            times = MOTION_START + np.sort(self.rng.uniform(0.0, span, k)) + MOTION_GAP * np.arange(k)
            pos = np.cumsum(self.rng.uniform(-1.0, 1.0, (k, 3)) * MOTION_STEP, axis=0)
            grip = np.zeros(k)
            if self.rng.random() < 0.5:
                grip[int(self.rng.integers(1, k)):] = self.rng.choice([-1.0, 1.0])
            keys = [KeyPose(float(t), p, float(g)) for t, p, g in zip(times, pos, grip)]
            paths[i] = script_path(keys, np.zeros(3), 0.0, T)
            goal, forces = self.trajectory.forces_for_path(paths[i])
            actions[i] = self._clip(self.trajectory.join(goal, forces))
        return actions, paths

    def gripper_switches(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Copies of ``actions`` (n, A) whose gripper channel switches once, and the step of each switch.

        The gripper's goal is set so that its path (no gripper forces) crosses a change of +-0.5, the
        executor's grasp threshold (a closed hand lets go at 0.5, an open one grasps below it), at a step
        drawn uniformly from SWITCH_START .. SWITCH_END of the episode (or a step before it, where the
        path is flat); the sign is random. With
        forces, the hand also rises by 0 .. SWITCH_LIFT m in the SWITCH_LIFT_STEPS after the switch (a put
        lets go, then lifts away; a pick grasps, then lifts), fitted by TrajectoryModel.forces_for_path and
        added to the arm's forces (the model is linear), then clipped. Arm goal and rotation are kept.
        """
        from concept2robot.tasks.spec import min_jerk

        T = self.trajectory.steps
        unit = self.trajectory.rollout(np.eye(DOF)[DOF - 1])[:, DOF - 1]  # gripper path for a goal of 1
        out = np.array(actions, dtype=np.float64, copy=True)
        n = len(out)
        steps = self.rng.integers(int(SWITCH_START * T), int(SWITCH_END * T) + 1, n)
        signs = self.rng.choice([-1.0, 1.0], n)
        # the smallest goal whose path reaches 0.5 at that step (unit rises monotonically)
        goals = signs * np.minimum(SWITCH_THRESHOLD * SWITCH_MARGIN / unit[steps], self.high[DOF - 1])
        out[:, DOF - 1] = goals
        if not self.config.goal_only:
            forces = out[:, DOF:].reshape(n, T, DOF)
            forces[:, :, DOF - 1] = 0.0
            for i in range(n):
                k0 = min(int(steps[i]) + 1, T - 1)
                k1 = min(k0 + SWITCH_LIFT_STEPS, T)
                u = np.clip((np.arange(T) - k0 + 1) / max(1, k1 - k0), 0.0, 1.0)
                lift = np.zeros((T, DOF))
                lift[:, 2] = self.rng.uniform(0.0, SWITCH_LIFT) * min_jerk(u)
                goal, extra = self.trajectory.forces_for_path(lift)
                out[i, 2] += goal[2]
                forces[i] += extra
            out[:, DOF:] = forces.reshape(n, -1)
        return self._clip(out), steps

    @torch.no_grad()
    def act(
        self,
        images: ImagesLike,
        instructions: Instructions,
        explore: bool = True,
        use_cem: bool | None = None,
    ) -> np.ndarray:
        """Actions (B, 7 + 7T) float32 within bounds for B contexts (images uint8 (B, H, W, 3)).

        ``explore``: warm-up random actions while in warm-up, else actor (+CEM) + scheduled Gaussian noise,
        or for a fraction ``explore_motions`` of them (with forces) a random key-pose motion, and for a
        fraction ``explore_gripper`` of the rest a random gripper switch (gripper_switches); counts B episodes. ``explore=False``: deterministic actor (+CEM) action for evaluation.
        ``use_cem`` defaults to ``config.use_cem``.
        """
        img = self._images(images)
        B = img.shape[0]
        if explore and self.in_warmup:
            self.episodes += B
            return self.random_actions(B)
        tf = self._tokens(instructions)
        use_cem = self.config.use_cem if use_cem is None else use_cem
        # the critic's embedding, when the actor reads it, serves CEM too (one encoder pass, not two)
        critic_emb = self._critic_embedding(img, tf) if self.config.actor_input == "critic" else None
        self.actor.eval()
        a = self.actor.from_embedding(self.actor_embedding(img, tf, critic_emb)).float().cpu().numpy().astype(np.float64)
        self.actor.train()
        if use_cem:
            a, _ = self.cem(img, tf, a, critic_embedding=critic_emb)
        if explore:
            a = a + self.noise(B, self.noise_sigma())
            self.episodes += B
            moved = np.zeros(B, bool)
            if self.config.explore_motions and not self.config.goal_only:
                moved = self.rng.random(B) < self.config.explore_motions
                if moved.any():
                    a[moved] = self.random_motions(int(moved.sum()))[0]
            if self.config.explore_gripper:
                pick = ~moved & (self.rng.random(B) < self.config.explore_gripper)
                if pick.any():
                    a[pick] = self.gripper_switches(self._clip(a[pick]))[0]
        return self._clip(a)

    def actor_embedding(self, img: torch.Tensor, tf: TokenFeatures, critic_embedding: torch.Tensor | None = None) -> torch.Tensor:
        """The task embedding the actor's heads read (``config.actor_input``): its own encoder's, or the
        critic's (``critic_embedding`` if already computed), detached so that the actor's loss leaves it."""
        if self.config.actor_input == "own":
            return self.actor.encoder(img, tf)
        if critic_embedding is None:
            critic_embedding = self._critic_embedding(img, tf)
        return critic_embedding.detach()

    def _critic_embedding(self, img: torch.Tensor, tf: TokenFeatures) -> torch.Tensor:
        with _frozen(self.critic):
            return self.critic.embed(img, tf)

    @torch.no_grad()
    def cem(self, images: ImagesLike, instructions: Instructions, init_actions: np.ndarray,
            critic_embedding: torch.Tensor | None = None) -> tuple[np.ndarray, np.ndarray]:
        """CEM on the critic around ``init_actions`` (B, A): (best actions, their objective: Q minus the
        action cost) per context. ``critic_embedding``: ``critic.embed`` of these contexts, if already computed."""
        c = self.config
        with _frozen(self.critic):
            img, tf = self._images(images), self._tokens(instructions)
            emb = self.critic.embed(img, tf) if critic_embedding is None else critic_embedding
            anchor = self.anchor_goals(img, tf)

            def score(cands: np.ndarray) -> np.ndarray:
                a = torch.from_numpy(cands.astype(np.float32)).to(self.device)
                return self.objective(emb, a, anchor=anchor).float().cpu().numpy()

            return cem_search(score, init_actions, self.low, self.high, samples=c.cem_samples, elites=c.cem_elites,
                              iterations=c.cem_iterations, init_sigma=c.cem_init_sigma, rng=self.rng,
                              basis=self.basis, pick=c.cem_pick)

    def objective(self, embedding: torch.Tensor, actions: torch.Tensor, pessimism: float | None = None,
                  anchor: torch.Tensor | None = None) -> torch.Tensor:
        """What the actor and CEM maximise: the critic heads' mean - ``pessimism`` (default
        ``critic_pessimism``) x their std, minus :meth:`penalty` (the action cost, and the goal anchor's
        pull when ``anchor`` goals are given). ``embedding`` (B, 384) from ``critic.embed``; actions
        (B, A) -> (B,) or candidates (B, M, A) -> (B, M)."""
        k = self.config.critic_pessimism if pessimism is None else pessimism
        return self.critic.q_from_embedding(embedding, actions, k) - self.penalty(actions, anchor)

    @torch.no_grad()
    def objective_values(self, images: ImagesLike, instructions: Instructions, actions: np.ndarray,
                         pessimism: float | None = None) -> np.ndarray:
        """:meth:`objective` (B,) of given actions in their contexts (for probes and evaluation)."""
        with _frozen(self.critic):
            a = torch.as_tensor(np.asarray(actions, np.float32), device=self.device)
            img, tf = self._images(images), self._tokens(instructions)
            emb = self.critic.embed(img, tf)
            return self.objective(emb, a, pessimism, anchor=self.anchor_goals(img, tf)).float().cpu().numpy()

    @torch.no_grad()
    def q_values(self, images: ImagesLike, instructions: Instructions, actions: np.ndarray) -> np.ndarray:
        """Critic estimates (B,) for given actions (for logging and evaluation)."""
        with _frozen(self.critic):
            a = torch.as_tensor(np.asarray(actions, np.float32), device=self.device)
            return self.critic(self._images(images), self._tokens(instructions), a).float().cpu().numpy()

    # --- learning ---------------------------------------------------------------------------------
    def update(self, batch: Batch | Mapping[str, Any]) -> dict[str, float]:
        """One critic step (MSE to reward) and, every ``actor_update_every``-th call, one actor step
        (taken first, on the critic before this call's critic step).

        ``batch``: a replay :class:`Batch` or a mapping with ``images`` (uint8 (B, H, W, 3)),
        ``instructions`` (B strings or TokenFeatures), ``actions`` (B, A), ``rewards`` (B,).
        Returns ``critic_loss``, ``q_mean``, ``reward_mean``, and ``actor_loss`` / ``actor_q`` on actor steps.
        """
        if isinstance(batch, Mapping):
            images, instructions, actions, rewards = (batch[k] for k in ("images", "instructions", "actions", "rewards"))
        else:
            images, instructions, actions, rewards = batch.images, batch.instructions, batch.actions, batch.rewards
        c = self.config
        img = self._images(images)
        tf = self._tokens(instructions)
        a = torch.as_tensor(np.asarray(actions, np.float32), device=self.device)
        r = torch.as_tensor(np.asarray(rewards, np.float32), device=self.device).reshape(-1)
        if not (torch.isfinite(a).all() and torch.isfinite(r).all()):
            raise ValueError("update() got non-finite actions or rewards")

        self.critic.train()
        # One pass of the critic's image and text branches serves both steps: the actor climbs the
        # critic as it is before this step's critic update (its branch output, detached), and the
        # critic then regresses the reward. Why: recomputing the branch for the actor cost a sixth of
        # an update (benchmarks/learner_speed.py).
        emb = self.critic.embed(img, tf)
        out: dict[str, float] = {}
        if (self.critic_steps + 1) % c.actor_update_every == 0:
            self.actor.train()
            with _frozen(self.critic):
                a_pi, pre = self.actor.from_embedding(self.actor_embedding(img, tf, emb), return_preact=True)
                anchor = self.anchor_goals(img, tf)
                objective = self.objective(emb.detach(), a_pi, anchor=anchor)
                actor_loss = -objective.mean()
                if c.actor_imitation:
                    # how much better the replayed action did, by the same objective
                    replayed = r - self.penalty(a, anchor)
                    weight = torch.relu(replayed - objective.detach())
                    rel = ((a_pi - a) / self._half_range_t).pow(2)
                    dist = rel[:, :DOF].mean(1) + (rel[:, DOF:].mean(1) if not c.goal_only else 0.0)
                    actor_loss = actor_loss + c.actor_imitation * (weight * dist).mean()
                if c.actor_preact_penalty:
                    actor_loss = actor_loss + c.actor_preact_penalty * pre.pow(2).sum(1).mean()
                if c.actor_force_penalty and not c.goal_only:
                    forces = a_pi[:, DOF:] / self._half_range_t[DOF:]
                    actor_loss = actor_loss + c.actor_force_penalty * forces.pow(2).mean()
                self._step(self.actor_opt, self.actor, actor_loss)
            self.actor_steps += 1
            out["actor_loss"] = float(actor_loss.detach())
            out["actor_q"] = float(objective.detach().mean())  # the objective the actor climbs

        q_all = self.critic.q_heads(emb, a)  # (B, K)
        critic_loss = F.mse_loss(q_all, r[:, None].expand_as(q_all))
        self._step(self.critic_opt, self.critic, critic_loss)
        self.critic_steps += 1
        out.update(critic_loss=float(critic_loss.detach()), q_mean=float(q_all.detach().mean()), reward_mean=float(r.mean()))
        return out

    def _step(self, optimiser: torch.optim.Optimizer, module: nn.Module, loss: torch.Tensor) -> None:
        """One gradient step of ``module`` on ``loss``, its gradient norm clipped to ``grad_clip_norm``."""
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        if self.config.grad_clip_norm:
            nn.utils.clip_grad_norm_(module.parameters(), self.config.grad_clip_norm)
        optimiser.step()

    # --- checkpoints ------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Nets, optimisers, counters and RNG states: enough to resume bit-for-bit (with the replay file)."""
        return {
            "config": self.config.to_dict(),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "counters": {"episodes": self.episodes, "critic_steps": self.critic_steps, "actor_steps": self.actor_steps},
            "numpy_rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            **({"goal_anchor_actor": self.goal_anchor_actor.state_dict()} if self.goal_anchor_actor is not None else {}),
            **({"workspace": self.workspace.tolist()} if self.workspace is not None else {}),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a checkpoint made by :meth:`state_dict`; refuses one from an incompatible config."""
        saved = state["config"]
        for key in ("vision", "steps", "goal_only", "critic_heads"):
            if saved.get(key, 1 if key == "critic_heads" else None) != getattr(self.config, key):
                raise ValueError(f"checkpoint has {key}={saved.get(key)!r}, this learner {getattr(self.config, key)!r}")
        self._load_nets(state)
        self.actor_opt.load_state_dict(self._actor_opt_state(state))
        self.critic_opt.load_state_dict(state["critic_opt"])
        cnt = state["counters"]
        self.episodes, self.critic_steps, self.actor_steps = int(cnt["episodes"]), int(cnt["critic_steps"]), int(cnt["actor_steps"])
        self.rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        if "goal_anchor_actor" in state:
            self.set_goal_anchor(state["goal_anchor_actor"])
        self.set_workspace(state.get("workspace"))

    def load_networks(self, state: Mapping[str, Any]) -> None:
        """Load only actor and critic weights (fresh optimisers, counters, RNG): for a stage switch.

        Why: the reference trains goal-only first, then forces starting from that actor; the networks
        are the same either way (goal_only just zeroes the force head's output), so the weights of a
        ``goal_only=True`` checkpoint load into a ``goal_only=False`` learner and vice versa.
        """
        saved = state["config"]
        if saved.get("vision") != self.config.vision or saved.get("steps") != self.config.steps:
            raise ValueError(f"checkpoint vision/steps {saved.get('vision')!r}/{saved.get('steps')} differ from this learner's")
        self._load_nets(state)

    def _saved_actor_encoder_keys(self, state: Mapping[str, Any]) -> list[str]:
        """The own-encoder entries of a saved actor that this learner's actor lacks: checkpoints made with
        ``actor_input='critic'`` before session 39 still carried the unused encoder."""
        if self.actor.encoder is not None:
            return []
        return [k for k in state["actor"] if k.startswith("encoder.")]

    def _actor_opt_state(self, state: Mapping[str, Any]) -> Mapping[str, Any]:
        """The saved actor optimiser's state, re-indexed onto this actor's parameters when the saved actor
        still had its unused own encoder (its parameters come first and never had a gradient, so no state)."""
        opt = state["actor_opt"]
        if not self._saved_actor_encoder_keys(state):
            return opt
        n_now = sum(len(g["params"]) for g in self.actor_opt.param_groups)
        n_saved = sum(len(g["params"]) for g in opt["param_groups"])
        dropped = n_saved - n_now
        if len(opt["param_groups"]) != 1 or dropped < 0 or any(int(i) < dropped for i in opt["state"]):
            raise ValueError("checkpoint's actor optimiser does not match this learner's; resume with the "
                             "concept2robot version that made it, or start the run afresh")
        group = dict(opt["param_groups"][0], params=list(range(n_now)))
        return {"state": {int(i) - dropped: v for i, v in opt["state"].items()}, "param_groups": [group]}

    def _load_nets(self, state: Mapping[str, Any]) -> None:
        drop = set(self._saved_actor_encoder_keys(state))
        actor_state = {k: v for k, v in state["actor"].items() if k not in drop}
        try:
            self.actor.load_state_dict(actor_state)
            self.critic.load_state_dict(state["critic"])
        except RuntimeError as err:
            raise ValueError("checkpoint networks do not match this learner's (made by an older version of "
                             f"concept2robot or another architecture); retrain it. Detail: {str(err)[:300]}") from err
