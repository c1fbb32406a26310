"""The gymnasium environment of one task: a contextual bandit with one step per episode.

reset(seed) -> observation {image: uint8 (120, 160, 3) initial scene, instruction: str};
step(action) executes the whole trajectory and ends the episode (terminated=True).
The reward comes from a pluggable reward model (anything with ``score(records) -> array`` or a
callable on one record); the default is the task's success predicate (0/1).
"""
from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..sim.record import EpisodeRecord
from ..sim.world import SimConfig, World
from ..tasks.registry import get_task
from ..tasks.runtime import TaskInstance
from ..trajectory import TrajectoryModel

RewardLike = Any  # an object with score(list[EpisodeRecord]) -> np.ndarray, or a callable(record) -> float


def score_records(reward: RewardLike | None, records: list[EpisodeRecord]) -> np.ndarray:
    """Rewards for a batch of records; ``None`` means the success predicate stored in the record."""
    if reward is None:
        return np.array([float(r.extras.get("success", False)) for r in records])
    if hasattr(reward, "score"):
        return np.asarray(reward.score(records), dtype=np.float64)
    return np.array([float(reward(r)) for r in records])


class TaskEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 24}

    def __init__(self, task: int | str = 93, reward: RewardLike | str | None = None, render_every: int = 1,
                 goal_only: bool = False, controller: str = "osc", world: World | None = None,
                 render_mode: str | None = None, classifier: str | None = None, reward_transform: str = "prob"):
        """``reward``: None or "success" (the predicate, 0/1), "video" / "image" (a classifier
        checkpoint given as ``classifier``), or any RewardModel / callable on a record."""
        super().__init__()
        if reward == "success":
            reward = None
        elif reward in ("video", "image"):
            if classifier is None:
                raise ValueError(f"reward={reward!r} needs classifier=<checkpoint path>")
            from ..rewards.reward import make_reward

            reward = make_reward(reward, ckpt=classifier, transform=reward_transform)
        self.spec_task = get_task(task)
        self.model = TrajectoryModel(goal_only=goal_only)
        self.world = world or World(SimConfig(controller=controller))
        self.task = TaskInstance(self.spec_task, self.world, self.model, render_every=render_every)
        self.reward_model = reward
        self.render_mode = render_mode
        cam = self.world.config.camera
        low, high = self.model.action_low_high()
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_space = spaces.Dict({
            "image": spaces.Box(0, 255, (cam.height, cam.width, 3), dtype=np.uint8),
            "instruction": spaces.Text(max_length=256, charset=_CHARSET),
        })
        self._obs: dict | None = None
        self._last_frame: np.ndarray | None = None
        self._auto_seed = 0

    @property
    def instruction(self) -> str:
        return self.spec_task.template

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        scene = self.task.reset(int(seed))
        image = self.world.render()
        self._last_frame = image
        self._obs = {"image": image, "instruction": self.instruction}
        return self._obs, {"seed": int(seed), "task": self.spec_task.id, "held": scene.held}

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step(): each episode is one step")
        record = self.task.run(np.asarray(action))
        reward = float(score_records(self.reward_model, [record])[0])
        if len(record.frames):
            self._last_frame = record.frames[-1]
        obs = {"image": self._obs["image"].copy(), "instruction": self._obs["instruction"]}
        self._obs = None
        info = {"success": bool(record.extras["success"]), "record": record, "failure_reason": record.failure_reason}
        return obs, reward, True, False, info

    def oracle_action(self) -> np.ndarray:
        return self.task.oracle().astype(np.float32)

    def render(self):
        return self._last_frame

    def close(self):
        self.world.close()


_CHARSET = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 ,.'()-_/&!?")


def register_all() -> list[str]:
    """Register ``concept2robot/Task{id}-v0`` for every task in the registry (idempotent)."""
    from ..tasks.registry import all_tasks

    ids = []
    for spec in all_tasks():
        if spec.env_id not in gym.registry:
            gym.register(id=spec.env_id, entry_point="concept2robot.envs.bandit:TaskEnv", kwargs={"task": spec.id})
        ids.append(spec.env_id)
    return ids


RewardFn = Callable[[EpisodeRecord], float]
