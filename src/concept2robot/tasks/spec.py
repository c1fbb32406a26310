"""A task is data: a ``TaskSpec`` names its Something-Something id and template, its objects, how a
reset samples them, how the episode starts, its success predicate and one motion script.

The motion script gives key poses relative to the objects of a reset scene. Fitted to goal +
forces through the trajectory model's inverse it is the oracle action (proof that the task is
solvable in the policy's action space); executed by a non-robot hand it renders demonstrations.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..sim.record import EpisodeRecord
from ..sim.world import ObjectSpec
from ..trajectory import DOF, TrajectoryModel


@dataclass(frozen=True)
class Placement:
    """Uniform reset bounds for one object's position on the table (m) and yaw (rad).

    ``relative_to`` makes x/y offsets from another object's sampled position.
    """

    x: tuple[float, float]
    y: tuple[float, float]
    yaw: tuple[float, float] = (0.0, 0.0)
    relative_to: str | None = None
    lift: float = 0.0  # height of the object's bottom above the table (held objects start in the air)
    joints: tuple[tuple[float, float], ...] = ()  # articulated objects: uniform range per joint at reset


@dataclass(frozen=True)
class Start:
    """How the episode starts: the hand above/beside an object, or already holding one.

    ``offset`` is the grasp point relative to the anchor object's centre (m); ``opening`` the
    gripper command (0 closed .. 1 open).
    """

    anchor: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.12)
    opening: float = 0.0
    hold: bool = False


@dataclass
class Scene:
    """A reset scene: the sampled object poses (xyz + quaternion) and the start of the hand."""

    task_id: int
    seed: int
    poses: dict[str, np.ndarray]
    specs: dict[str, ObjectSpec]
    hand_start: np.ndarray  # (3,) absolute grasp-point position at the start
    opening: float
    held: str | None
    joints: dict[str, np.ndarray] = field(default_factory=dict)  # sampled joint positions of articulated objects

    def pos(self, name: str) -> np.ndarray:
        return self.poses[name][:3].copy()

    def half(self, name: str) -> np.ndarray:
        """Half extents (x, y, z) of the object's footprint and height."""
        spec = self.specs[name]
        hx, hy = spec.footprint_half()
        return np.array([hx, hy, spec.half_height()])


@dataclass(frozen=True)
class KeyPose:
    """Reach ``pos`` (absolute, m) with gripper command ``opening`` at fraction ``t`` of the episode.

    ``rot`` is the hand's orientation as an axis-angle vector (rad) relative to the start (world
    frame); None keeps the start orientation. The trajectory model bounds the final orientation
    to +-0.1 rad per axis, so a large rotation is only reachable early and must come back.
    """

    t: float
    pos: tuple[float, float, float] | np.ndarray
    opening: float
    rot: tuple[float, float, float] | np.ndarray | None = None


SuccessFn = Callable[[EpisodeRecord, Scene], bool]
ScriptFn = Callable[[Scene], list[KeyPose]]


@dataclass(frozen=True)
class HandDemo:
    """Where the demonstrating hand (``demos.hand``) departs from the robot's way (demonstrations only;
    the robot's oracle never reads it).

    The hand is dragged stiffly by a constraint where the arm is compliant, and its fingers do not
    articulate, so a few tasks give it its own key poses, keep some objects out of the scene
    randomisation's shape and size changes (a stack's block heights, a bar's length: the reset
    layout assumes them), let it pinch a knob on an articulated object, or vary only when a motion
    starts, not its speed (a toss works at one speed).
    """

    script: ScriptFn | None = None  # the hand's key poses (None: the robot's script)
    keep_shape: tuple[str, ...] = ()  # objects whose shape and size stay as specified (colours still vary)
    pinch: bool = False  # closing on a link of an articulated object holds it there in a pinch (a ball joint)
    timing: str = "stretch"  # how demonstrations vary the motion's timing: "stretch" its speed, "shift" its start


# Called with the World after every control step (and once before the first): returns named
# numbers or arrays (joint angles of an asset, object-object contacts) that the runtime stacks
# into ``EpisodeRecord.extras[name]`` with shape (T + 1, ...).
ProbeFn = Callable[[object], dict]


@dataclass(frozen=True)
class TaskSpec:
    id: int
    template: str
    family: str
    objects: tuple[ObjectSpec, ...]
    placements: dict[str, Placement]
    start: Start
    script: ScriptFn
    success: SuccessFn
    success_text: str
    partner: int | None = None
    random_note: str = ""  # why random success may be intrinsically higher, where it is
    graspable: bool = True  # whether closing the fingers on an object grasps it
    placeholders: tuple[str, ...] = ()  # objects filling the template's "something"s, in order

    def placeholder_objects(self) -> tuple[str, ...]:
        return self.placeholders or self.object_names[: self.template.count("something")]
    probe: ProbeFn | None = None  # extra per-step state recorded into EpisodeRecord.extras
    demo: HandDemo = HandDemo()  # how the demonstrating hand departs from the robot's script
    # The reference implementation's looser predicate, where the reference document gives one (the
    # Table I tasks): reported next to ``success`` so figures compare with the paper's; never a reward.
    reference_success: SuccessFn | None = None
    reference_text: str = ""

    def demo_script(self, scene: Scene) -> list[KeyPose]:
        """The key poses the demonstrating hand follows: its own where the spec gives them."""
        return (self.demo.script or self.script)(scene)

    @property
    def env_id(self) -> str:
        return f"concept2robot/Task{self.id}-v0"

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)


def min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def script_path(keys: list[KeyPose], start_pos: np.ndarray, start_opening: float, steps: int) -> np.ndarray:
    """Key poses -> a (T, 7) path relative to the start (min-jerk between keys, then hold)."""
    times = [0.0] + [k.t for k in keys]
    poses = [np.asarray(start_pos, float)] + [np.asarray(k.pos, float) for k in keys]
    grips = [float(start_opening)] + [float(k.opening) for k in keys]
    rots = [np.zeros(3)] + [np.zeros(3) if k.rot is None else np.asarray(k.rot, float) for k in keys]
    path = np.zeros((steps, DOF))
    for i in range(steps):
        t = (i + 1) / steps
        seg = max(j for j in range(len(times)) if times[j] <= t + 1e-12)
        if seg == len(times) - 1:
            p, g, r = poses[-1], grips[-1], rots[-1]
        else:
            s = min_jerk(np.array((t - times[seg]) / (times[seg + 1] - times[seg])))
            p = poses[seg] + s * (poses[seg + 1] - poses[seg])
            g = grips[seg] + s * (grips[seg + 1] - grips[seg])
            r = rots[seg] + s * (rots[seg + 1] - rots[seg])
        path[i, :3] = p - start_pos
        path[i, 3:6] = r
        path[i, 6] = g - start_opening
    return path


def oracle_action(spec: TaskSpec, scene: Scene, model: TrajectoryModel) -> np.ndarray:
    """The motion script fitted to goal + forces by inverting the trajectory model (then clipped)."""
    path = script_path(spec.script(scene), scene.hand_start, scene.opening, model.steps)
    goal, forces = model.forces_for_path(path)
    low, high = model.action_low_high()
    return np.clip(model.join(goal, forces), low, high)
