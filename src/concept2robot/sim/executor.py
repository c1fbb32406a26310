"""Execute one action (goal delta + forces) in a reset world and return an EpisodeRecord.

The trajectory model turns the action into T pose targets relative to the start pose; each target
is tracked for ``SUBSTEPS`` physics steps (linearly interpolated, with velocity feed-forward).
Targets are clipped into the robot's workspace box (documented in ``WORKSPACE``). A physics
blow-up (NaN, exploding velocities, the hand leaving the workspace) ends the episode as failed:
no exception escapes, and the record is truncated to the steps that were valid.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from ..trajectory import TrajectoryModel
from .control import make_controller
from .geometry import axis_angle_to_matrix, matrix_to_axis_angle, quat_to_matrix
from .record import EpisodeRecord
from .world import TABLE_TOP_Z, World

# Commanded grasp-point positions are clipped into this box (m: in front of the robot, above the
# table) and into the arm's reach: the wrist (21 cm above a downward-pointing grasp point) stays
# within REACH of the shoulder, so the arm never straightens into its elbow singularity.
WORKSPACE = np.array([[0.2, 0.8], [-0.5, 0.5], [TABLE_TOP_Z + 0.012, 0.65]])
SHOULDER = np.array([0.0, 0.0, 0.333])
WRIST_ABOVE_GRASP = 0.21
REACH = 0.74


def clip_to_workspace(points: np.ndarray) -> np.ndarray:
    """Clip (N, 3) target positions into the workspace box and the arm's reach."""
    p = np.clip(points, WORKSPACE[:, 0], WORKSPACE[:, 1])
    wrist = p + [0.0, 0.0, WRIST_ABOVE_GRASP] - SHOULDER
    dist = np.linalg.norm(wrist, axis=-1, keepdims=True)
    scale = np.minimum(1.0, REACH / np.maximum(dist, 1e-9))
    return SHOULDER + wrist * scale - [0.0, 0.0, WRIST_ABOVE_GRASP]
# Box the reached hand position must stay in, else the episode fails ("left the workspace").
SAFETY = np.array([[-0.1, 1.0], [-0.8, 0.8], [TABLE_TOP_Z - 0.03, 1.1]])
MAX_OBJECT_SPEED = 6.0  # m/s: faster means the solver blew up
MAX_JOINT_SPEED = 20.0  # rad/s: a solver explosion, not a fast motion (the Panda's limit is 2.6)
# The hand's commanded motion is rate-limited, as a real arm controller would: a trajectory that
# asks for more (e.g. white-noise forces) is followed at these speeds instead of whipping the arm.
MAX_HAND_SPEED = 1.0  # m/s (the Panda's Cartesian limit is 1.7 m/s)
MAX_HAND_TURN = 2.5  # rad/s


def frame_schedule(steps: int, every: int) -> np.ndarray:
    """Control steps after which a frame is rendered: 0 (initial), every ``every``-th, and the last."""
    if every <= 0:
        return np.array([0, steps])
    return np.array(sorted({0, steps, *range(every, steps + 1, every)}))


@dataclass
class Timing:
    """Wall-clock seconds spent per part of an episode (for the throughput benchmark)."""

    physics: float = 0.0
    control: float = 0.0
    render: float = 0.0
    other: float = 0.0

    def add(self, other: "Timing") -> None:
        self.physics += other.physics
        self.control += other.control
        self.render += other.render
        self.other += other.other


class RobotActor:
    """The Panda as the executor's embodiment: pose of the grasp point, controller, gripper, grasp.

    The demonstrations' non-robot hand (``concept2robot.demos.hand.HandActor``) offers the same
    methods, so one executor records both embodiments identically.
    """

    def __init__(self, world: World):
        self.world = world
        self.controller = make_controller(world, world.config.controller)

    def reset(self) -> None:
        self.controller.reset()

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        pos, quat, _, _ = self.world.ee_state()
        return pos, quat

    def drive(self, pos: np.ndarray, rot: np.ndarray, vel: np.ndarray) -> None:
        self.controller.apply(pos, rot, vel)

    def set_opening(self, opening: float) -> None:
        self.world.command_gripper(opening)

    def update_grasp(self, opening: float) -> None:
        self.world.update_grasp(opening)

    @property
    def holding(self) -> str | None:
        return self.world.grasped

    def touches(self, body: int) -> bool:
        return bool(pb.getContactPoints(self.world.robot, body, physicsClientId=self.world.client))

    def pads_touch(self, name: str) -> bool:
        return self.world.fingers_touch(name)

    def health(self) -> str:
        states = pb.getJointStates(self.world.robot, list(range(7)), physicsClientId=self.world.client)
        if any(not np.isfinite(s[1]) or abs(s[1]) > MAX_JOINT_SPEED for s in states):
            return "physics blow-up: joint velocity exceeded"
        return ""


class Executor:
    """Runs actions in one world; owns the actor (robot by default) so its state is reused."""

    def __init__(self, world: World, model: TrajectoryModel | None = None, render_every: int = 1, actor=None):
        self.world = world
        self.model = model or TrajectoryModel()
        self.render_every = render_every
        self.actor = actor or RobotActor(world)
        self.timing = Timing()

    @property
    def controller(self):
        return self.actor.controller

    def run(self, action: np.ndarray, task_id: int = -1, seed: int = -1, track: tuple[str, ...] | None = None,
            graspable: bool = True, start_opening: float | None = None, probe=None) -> EpisodeRecord:
        """Execute ``action`` from the world's current state.

        ``start_opening`` is the gripper command at the start (0 closed .. 1 open); the gripper
        channel of the trajectory is relative to it (default: the measured finger opening).
        ``probe(world) -> dict`` (optional) is read at every observation; its values are stacked
        into ``record.extras[key]`` with shape (T + 1, ...).
        """
        a = self.model.validate_action(action)
        goal, forces = self.model.split(a)
        return self.run_path(self.model.rollout(goal, forces), a, task_id, seed, track, graspable,
                             start_opening, probe)

    def run_path(self, plan: np.ndarray, action: np.ndarray | None = None, task_id: int = -1, seed: int = -1,
                 track: tuple[str, ...] | None = None, graspable: bool = True,
                 start_opening: float | None = None, probe=None) -> EpisodeRecord:
        """Execute an explicit (T, 7) path relative to the start pose (the demonstrator's motion,
        which is not bound to the policy's action space); ``run`` feeds it the trajectory model's."""
        t_start = time.perf_counter()
        timing = Timing()
        w = self.world
        c = w.client
        T = plan.shape[0]
        a = np.zeros(self.model.action_dim) if action is None else action
        names = tuple(track if track is not None else w.objects.keys())
        bodies = [w.objects[n] for n in names]
        n_obj = len(names)

        actor = self.actor
        pos0, quat0 = actor.pose()
        rot0 = quat_to_matrix(quat0)
        grip0 = float(start_opening) if start_opening is not None else (
            w.gripper_opening() if isinstance(actor, RobotActor) else 1.0)
        start = np.concatenate([pos0, np.zeros(3), [grip0]])
        targets_pos = clip_to_workspace(pos0 + plan[:, :3])
        targets_grip = np.clip(grip0 + plan[:, 6], 0.0, 1.0)
        targets_rot = [axis_angle_to_matrix(plan[t, 3:6]) @ rot0 for t in range(T)]

        schedule = set(frame_schedule(T, self.render_every).tolist())
        frames, frame_steps = [], []
        views: dict[str, list[np.ndarray]] = {name: [] for name in w.config.views}

        def film(k: int) -> None:
            t0 = time.perf_counter()
            frames.append(w.render())
            for name, frame in w.render_views().items():
                views[name].append(frame)
            frame_steps.append(k)
            timing.render += time.perf_counter() - t0
        object_poses = np.zeros((T + 1, n_obj, 7))
        contact = np.zeros((T + 1, n_obj), bool)
        finger_contact = np.zeros((T + 1, n_obj), bool)
        held = np.zeros((T + 1, n_obj), bool)
        probed: dict[str, list] = {}
        ee_positions = np.zeros((T + 1, 3))
        reached = np.zeros((T, 7))

        def observe(k: int) -> None:
            for i, (name, body) in enumerate(zip(names, bodies)):
                p_, o_ = pb.getBasePositionAndOrientation(body, physicsClientId=c)
                object_poses[k, i, :3] = p_
                object_poses[k, i, 3:] = o_
                held[k, i] = actor.holding == name
                contact[k, i] = held[k, i] or actor.touches(body)
                finger_contact[k, i] = held[k, i] or (contact[k, i] and actor.pads_touch(name))
            if probe is not None:
                for key, value in probe(w).items():
                    probed.setdefault(key, []).append(np.asarray(value, dtype=np.float64))

        observe(0)
        ee_positions[0] = pos0
        if 0 in schedule:
            film(0)

        failed, reason, executed = False, "", 0
        sub = w.config.substeps
        dt_ctrl = sub / 240.0
        prev_pos = pos0
        rot_cmd = rot0
        max_step = MAX_HAND_SPEED * dt_ctrl
        max_turn = MAX_HAND_TURN * dt_ctrl
        for t in range(T):
            actor.set_opening(targets_grip[t])
            step = targets_pos[t] - prev_pos
            dist = float(np.linalg.norm(step))
            goal_pos = prev_pos + (step if dist <= max_step else step * (max_step / dist))
            turn = matrix_to_axis_angle(targets_rot[t] @ rot_cmd.T)
            angle = float(np.linalg.norm(turn))
            rot_cmd = (axis_angle_to_matrix(turn if angle <= max_turn else turn * (max_turn / angle)) @ rot_cmd)
            vel_ff = (goal_pos - prev_pos) / dt_ctrl
            for s in range(sub):
                alpha = (s + 1) / sub
                tp = prev_pos + alpha * (goal_pos - prev_pos)
                t0 = time.perf_counter()
                actor.drive(tp, rot_cmd, vel_ff)
                t1 = time.perf_counter()
                w.step()
                t2 = time.perf_counter()
                timing.control += t1 - t0
                timing.physics += t2 - t1
            prev_pos = goal_pos
            if graspable:
                actor.update_grasp(targets_grip[t])
            pos, quat = actor.pose()
            reason = self._blow_up(pos, bodies)
            if reason:
                failed = True
                break
            reached[t, :3] = pos - pos0
            reached[t, 3:6] = matrix_to_axis_angle(quat_to_matrix(quat) @ rot0.T)
            reached[t, 6] = targets_grip[t] - grip0  # the gripper channel is a command
            ee_positions[t + 1] = pos
            observe(t + 1)
            executed = t + 1
            if (t + 1) in schedule:
                film(t + 1)
        if failed:  # keep only valid rows; hold the last valid state for the rest
            for arr in (object_poses, contact, finger_contact, held, ee_positions):
                arr[executed + 1:] = arr[executed]
            if executed > 0:
                reached[executed:] = reached[executed - 1]
            else:
                reached[:] = 0.0
        extras = {}
        for key, values in probed.items():
            arr = np.stack(values)
            extras[key] = np.concatenate([arr, np.repeat(arr[-1:], T + 1 - len(arr), axis=0)])
        timing.other = time.perf_counter() - t_start - timing.physics - timing.control - timing.render
        self.timing.add(timing)
        timing_ms = {k: 1000 * v for k, v in vars(timing).items()}
        cam = w.config.camera

        def video(shots: list[np.ndarray]) -> np.ndarray:
            return np.stack(shots) if shots else np.zeros((0, cam.height, cam.width, 3), np.uint8)

        return EpisodeRecord(
            task_id=task_id, seed=seed, action=a.astype(np.float32),
            frames=video(frames), views={name: video(shots) for name, shots in views.items()},
            frame_steps=np.array(frame_steps, dtype=np.int64), ee_start=start, ee_commanded=plan,
            ee_reached=reached, object_names=names, object_poses=object_poses, contact=contact,
            finger_contact=finger_contact, held=held, ee_positions=ee_positions, failed=failed,
            failure_reason=reason, steps_executed=executed, extras={**extras, "timing_ms": timing_ms},
        )

    def _blow_up(self, ee_pos: np.ndarray, bodies: list[int]) -> str:
        w = self.world
        c = w.client
        if not np.all(np.isfinite(ee_pos)):
            return "physics blow-up: non-finite hand position"
        if np.any(ee_pos < SAFETY[:, 0]) or np.any(ee_pos > SAFETY[:, 1]):
            return f"robot left the workspace at {np.round(ee_pos, 3).tolist()}"
        health = self.actor.health()
        if health:
            return health
        for body in bodies:
            lin, ang = pb.getBaseVelocity(body, physicsClientId=c)
            if not np.all(np.isfinite(lin)) or np.linalg.norm(lin) > MAX_OBJECT_SPEED:
                return "physics blow-up: object velocity exceeded"
        return ""
