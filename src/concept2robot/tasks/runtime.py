"""A task spec made live in a world: deterministic resets from a seed, execution, success."""
from __future__ import annotations

import numpy as np

from ..sim.executor import Executor
from ..sim.geometry import yaw_quat
from ..sim.record import EpisodeRecord
from ..sim.world import FINGER_MAX, TABLE_TOP_Z, SimConfig, World
from ..trajectory import TrajectoryModel
from .spec import Scene, TaskSpec, oracle_action


class TaskInstance:
    """Builds a task's objects into a world once; ``reset(seed)`` then only sets poses.

    Several instances may share one world (one physics client per worker): ``activate`` swaps
    the objects in when the task changes, and ``World.restore_base`` makes each reset
    independent of whatever ran before.
    """

    def __init__(self, spec: TaskSpec, world: World | None = None, model: TrajectoryModel | None = None,
                 render_every: int = 1):
        self.spec = spec
        self.world = world or World(SimConfig())
        self.model = model or TrajectoryModel()
        self.executor = Executor(self.world, self.model, render_every=render_every)
        self.scene: Scene | None = None

    def activate(self) -> None:
        w = self.world
        if w.object_specs == {o.name: o for o in self.spec.objects}:
            return
        w.clear_objects()
        for i, obj in enumerate(self.spec.objects):
            w.add_object(obj, position=(0.3 + 0.1 * i, 0.6, obj.half_height() + 0.001))
        w.active_task = self.spec.id

    def sample_poses(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        poses: dict[str, np.ndarray] = {}
        for obj in self.spec.objects:
            pl = self.spec.placements[obj.name]
            x, y = rng.uniform(*pl.x), rng.uniform(*pl.y)
            yaw = rng.uniform(*pl.yaw)
            if pl.relative_to is not None:
                base = poses[pl.relative_to]
                x, y = base[0] + x, base[1] + y
            z = TABLE_TOP_Z + obj.half_height() + pl.lift
            poses[obj.name] = np.array([x, y, z, *yaw_quat(yaw)])
        return poses

    def reset_objects(self, seed: int) -> tuple[dict[str, np.ndarray], np.ndarray, str | None, dict]:
        """Place the objects for ``seed``: their poses, the hand's start, the held object, joint states.

        Shared by the robot's reset and the demonstrator's, so both see the same scenes.
        """
        self.activate()
        w = self.world
        rng = np.random.default_rng([self.spec.id, int(seed)])
        w.restore_base()
        poses = self.sample_poses(rng)
        for name, pose in poses.items():
            w.set_object_pose(name, pose[:3], pose[3:])
        joints = {}
        for obj in self.spec.objects:  # drawn after every pose, so tasks without joints are unchanged
            ranges = self.spec.placements[obj.name].joints
            if ranges:
                joints[obj.name] = np.array([rng.uniform(lo, hi) for lo, hi in ranges])
                w.set_joint_positions(obj.name, joints[obj.name])
        st = self.spec.start
        hand = poses[st.anchor][:3] + np.asarray(st.offset)
        return poses, hand, (st.anchor if st.hold else None), joints

    def reset(self, seed: int) -> Scene:
        w = self.world
        st = self.spec.start
        poses, hand, held, joints = self.reset_objects(seed)
        if held:
            width = 2 * w.object_specs[held].footprint_half()[1]
            w.place_gripper(hand, opening=min(1.0, width / (2 * FINGER_MAX)))
            w.command_gripper(st.opening)
            w.attach(held)
        else:
            w.place_gripper(hand, opening=st.opening)
        self.executor.actor.reset()
        self.scene = Scene(self.spec.id, int(seed), poses, dict(w.object_specs), hand, st.opening, held, joints)
        return self.scene

    def render(self) -> np.ndarray:
        return self.world.render()

    def oracle(self, scene: Scene | None = None) -> np.ndarray:
        return oracle_action(self.spec, scene or self._scene(), self.model)

    def run(self, action: np.ndarray) -> EpisodeRecord:
        scene = self._scene()
        record = self.executor.run(action, task_id=self.spec.id, seed=scene.seed, track=self.spec.object_names,
                                   graspable=self.spec.graspable, start_opening=scene.opening,
                                   probe=self.spec.probe)
        record.extras["success"] = self.success(record, scene)
        if self.spec.reference_success is not None:
            record.extras["reference_success"] = (not record.failed) and bool(self.spec.reference_success(record, scene))
        return record

    def success(self, record: EpisodeRecord, scene: Scene | None = None) -> bool:
        if record.failed:
            return False
        return bool(self.spec.success(record, scene or self._scene()))

    def _scene(self) -> Scene:
        if self.scene is None:
            raise RuntimeError("call reset(seed) before running an episode")
        return self.scene
