"""The episode record: everything one executed trajectory produced, in plain numpy arrays.

Data flows one way (task -> env -> episode record -> reward -> learner); every later stage reads
only this record, so it is picklable and carries no simulator handles.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MAIN_VIEW = "front"  # the camera every task's words refer to; EpisodeRecord.frames is filmed from it


@dataclass(eq=False)
class EpisodeRecord:
    task_id: int
    seed: int
    action: np.ndarray  # (7 + 7T,) the clipped action that was executed
    frames: np.ndarray  # (K, H, W, 3) uint8; frame k was rendered after control step frame_steps[k]
    frame_steps: np.ndarray  # (K,) int, 0 = the initial scene
    ee_start: np.ndarray  # (7,) absolute start: xyz, axis-angle, gripper opening (0 closed .. 1 open)
    ee_commanded: np.ndarray  # (T, 7) planned trajectory relative to ee_start (the model's y_1..y_T)
    ee_reached: np.ndarray  # (T, 7) trajectory actually reached, relative to ee_start, same layout
    object_names: tuple[str, ...]
    object_poses: np.ndarray  # (T + 1, n_objects, 7) xyz + quaternion (x, y, z, w), row 0 = initial
    contact: np.ndarray  # (T + 1, n_objects) bool: any robot link touches the object
    finger_contact: np.ndarray  # (T + 1, n_objects) bool: both finger pads touch the object
    held: np.ndarray  # (T + 1, n_objects) bool: the object is grasped (attached to the hand)
    ee_positions: np.ndarray  # (T + 1, 3) absolute end-effector positions, row 0 = initial
    failed: bool = False
    failure_reason: str = ""
    steps_executed: int = 0  # control steps run before the episode ended (T when not failed)
    extras: dict = field(default_factory=dict)  # task-specific state (joint angles of assets, ...)
    views: dict = field(default_factory=dict)  # other cameras' videos, name -> (K, H, W, 3) uint8 (SimConfig.views)

    def __eq__(self, other: object) -> bool:
        """Equal content (wall-clock timings aside): same seed and action give an equal record."""
        if not isinstance(other, EpisodeRecord):
            return NotImplemented
        for key, value in vars(self).items():
            theirs = getattr(other, key)
            if key == "extras":  # probes store arrays: compared element-wise, key by key
                mine = {k: v for k, v in value.items() if k != "timing_ms"}
                other_extras = {k: v for k, v in theirs.items() if k != "timing_ms"}
                if mine.keys() != other_extras.keys() or not all(
                        np.array_equal(np.asarray(v), np.asarray(other_extras[k])) for k, v in mine.items()):
                    return False
            elif key == "views":
                if value.keys() != theirs.keys() or not all(np.array_equal(v, theirs[k]) for k, v in value.items()):
                    return False
            elif isinstance(value, np.ndarray):
                if not np.array_equal(value, theirs):
                    return False
            elif value != theirs:
                return False
        return True

    __hash__ = None

    def index(self, name: str) -> int:
        try:
            return self.object_names.index(name)
        except ValueError:
            raise KeyError(f"episode has no object {name!r}; objects: {list(self.object_names)}") from None

    def video(self, view: str = MAIN_VIEW) -> np.ndarray:
        """The episode's frames from camera ``view``: the main camera's or one of ``views``."""
        if view == MAIN_VIEW:
            return self.frames
        if view not in self.views:
            raise ValueError(f"this episode was not filmed from camera {view!r} (it has: {MAIN_VIEW}"
                             f"{', ' if self.views else ''}{', '.join(self.views)}); run it with "
                             f"SimConfig(views=({view!r},)), which the learner does for a reward that reads it")
        return self.views[view]

    def positions(self, name: str) -> np.ndarray:
        """(T + 1, 3) positions of one object over the episode."""
        return self.object_poses[:, self.index(name), :3]
