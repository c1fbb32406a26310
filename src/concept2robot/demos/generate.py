"""Demonstration videos in the Something-Something v2 layout, performed by the non-robot hand.

Each attempt (task, index) builds a randomised scene from the seed: table colour, object colours,
sizes and shapes, light direction, a small camera jitter, the hand's skin, sleeve and size, and
the speed of the motion. The hand executes the task's motion script; the video is kept only if
the task's success predicate holds. Attempts are numbered, so a run is deterministic, can be run
with any number of workers, and resumes where it stopped (video ids are task * 100000 + attempt).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..sim.record import MAIN_VIEW

ID_STRIDE = 100000
YIELD_FILE = "yield.json"  # a data set's yield table: attempts and kept clips per task and clip kind
VALIDATION_EVERY = 5  # every 5th kept demonstration of a task goes to the validation split

COLOURS = {
    "red": (0.85, 0.15, 0.12), "orange": (0.95, 0.5, 0.1), "yellow": (0.95, 0.85, 0.15),
    "green": (0.2, 0.7, 0.25), "blue": (0.15, 0.3, 0.85), "purple": (0.55, 0.25, 0.7),
    "pink": (0.95, 0.5, 0.7), "white": (0.92, 0.92, 0.9), "black": (0.12, 0.12, 0.12),
    "brown": (0.45, 0.28, 0.15), "grey": (0.5, 0.5, 0.52), "teal": (0.1, 0.6, 0.6),
}
TABLE_COLOURS = [(0.62, 0.5, 0.38), (0.75, 0.7, 0.6), (0.45, 0.33, 0.25), (0.55, 0.55, 0.58),
                 (0.8, 0.78, 0.72), (0.35, 0.4, 0.35), (0.6, 0.45, 0.4)]


NEAR_MISS_TURN = (40.0, 80.0)  # degrees: how far a near miss turns the task's motion about the vertical (default)
NEAR_MISS_RAISE = (0.12, 0.3)  # m: how far a raised near miss lifts the task's motion (``near_miss_raise``)
NEAR_MISS_SCALE = (0.3, 0.75)  # a scaled near miss's reach, as a fraction of the script's (``near_miss_scale``)


@dataclass(frozen=True)
class DemoConfig:
    per_task: int = 20
    seed: int = 0
    workers: int = 1
    max_attempts_factor: int = 4  # give up on a task after per_task * factor attempts
    fps: float = 12.0
    background_per_task: int = 0  # unlabelled "nothing happens" clips per task scene (background_tasks)
    near_miss_per_task: int = 0  # unlabelled near misses per task: its motion turned off its direction
    near_miss_turn: tuple[float, float] = NEAR_MISS_TURN  # degrees (low, high) a near miss turns the motion;
    # a turn that still meets the predicate is not kept, so a low end inside the task's cone costs attempts only
    near_miss_raise: tuple[float, float] | None = None  # m (low, high): near misses are instead the motion
    # raised by this much with the gripper never changing (raised_motion); None: turned
    near_miss_scale: tuple[float, float] | None = None  # (low, high): near misses are instead the motion with
    # its reach scaled by this fraction (scaled_motion: a carry or push that stops short); None: turned
    motion_variety: bool = False  # vary each demonstration's key poses (varied_motion): which via-points it
    # passes, detours, where and when each key pose is reached. False: every demonstration follows its
    # task's script, varied only in speed (the data of the shipped classifier)
    camera: str = MAIN_VIEW  # the camera pose the clips are filmed from, jittered: a sim.world.CAMERAS name
    # or a pose of one's own, EYE:TARGET (sim.world.camera_named);
    # a classifier trained on them scores the robot's episodes from the same camera
    hide_actor: bool = False  # the hand acts but is not drawn: clips show the objects alone, and a classifier
    # trained on them scores robot episodes filmed without the robot (``SimConfig.robot_look="objects"``)

    def __post_init__(self) -> None:
        lo, hi = self.near_miss_turn
        if not 0.0 < lo <= hi <= 180.0:
            raise ValueError(f"near_miss_turn must be degrees with 0 < low <= high <= 180, got {self.near_miss_turn}")
        if self.near_miss_raise is not None and not 0.0 <= self.near_miss_raise[0] <= self.near_miss_raise[1] <= 1.0:
            raise ValueError(f"near_miss_raise must be metres with 0 <= low <= high <= 1, got {self.near_miss_raise}")
        if self.near_miss_scale is not None and not 0.0 <= self.near_miss_scale[0] <= self.near_miss_scale[1] <= 3.0:
            raise ValueError(f"near_miss_scale must be fractions with 0 <= low <= high <= 3, got {self.near_miss_scale}")
        if self.near_miss_raise is not None and self.near_miss_scale is not None:
            raise ValueError("near misses are raised or scaled, not both: give --near-miss-raise or --near-miss-scale")
        from ..sim.world import camera_name

        object.__setattr__(self, "camera", camera_name(self.camera))  # one spelling per camera

    @property
    def style(self) -> dict:
        """How this data set's demonstrations move (recorded in ``motion.json``)."""
        return {"motion_variety": bool(self.motion_variety)}

    @property
    def near_miss_style(self) -> dict:
        """How this data set's near misses spoil the motion (recorded in ``near_miss.json``)."""
        if self.near_miss_raise is not None:
            return {"raise_m": [float(v) for v in self.near_miss_raise]}
        if self.near_miss_scale is not None:
            return {"scale": [float(v) for v in self.near_miss_scale]}
        return {"turn_degrees": [float(v) for v in self.near_miss_turn]}


MESH_PROBABILITY = 0.25  # a movable box becomes one of pybullet_data's random_urdfs meshes this often
_MESH_AABB: dict[int, tuple[np.ndarray, np.ndarray] | None] = {}


def _mesh_urdf(index: int) -> str:
    import pybullet_data

    return os.path.join(pybullet_data.getDataPath(), "random_urdfs", f"{index:03d}", f"{index:03d}.urdf")


def _mesh_extent(index: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(extents, centre offset) of random_urdfs/index at scale 1, measured once in a scratch client."""
    if index not in _MESH_AABB:
        import pybullet as pb

        c = pb.connect(pb.DIRECT)
        try:
            body = pb.loadURDF(_mesh_urdf(index), physicsClientId=c)
            lo, hi = (np.array(v) for v in pb.getAABB(body, -1, physicsClientId=c))
            _MESH_AABB[index] = (hi - lo, (hi + lo) / 2)
        except pb.error:
            _MESH_AABB[index] = None
        finally:
            pb.disconnect(c)
    return _MESH_AABB[index]


def _random_mesh(obj, rng: np.random.Generator, rgba):
    """A random_urdfs mesh scaled to the box's footprint, or None when the draw is unsuitable
    (its origin far from its bounding-box centre, which the placement assumes)."""
    index = int(rng.integers(1000))
    measured = _mesh_extent(index)
    if measured is None:
        return None
    ext, centre = measured
    if np.any(np.abs(centre) > 0.15 * ext) or ext.min() < 0.25 * ext.max():
        return None
    scale = float(max(obj.size[0], obj.size[1]) / max(ext[0], ext[1]))
    return replace(obj, shape="urdf", urdf=_mesh_urdf(index), scale=scale, extents=tuple(float(v) for v in ext * scale),
                   rgba=rgba)


def _randomise_objects(spec, rng: np.random.Generator):
    """New colours / sizes / shapes for a task's objects; names stay, so predicates still apply."""
    objects, words = [], {}
    for obj in spec.objects:
        colour = list(COLOURS)[rng.integers(len(COLOURS))]
        rgba = (*COLOURS[colour], 1.0)
        mesh = _random_mesh(obj, rng, rgba) if obj.shape == "box" and not obj.fixed and rng.random() < MESH_PROBABILITY else None
        if mesh is not None:
            new, kind = mesh, "object"
        elif obj.shape == "box":
            size = tuple(float(v * rng.uniform(0.85, 1.12)) for v in obj.size)
            if rng.random() < 0.35 and not obj.fixed:  # a cylinder of the same footprint instead
                new = replace(obj, shape="cylinder", size=(min(size[0], size[1]) / 2, size[2]), rgba=rgba)
                kind = "cylinder"
            else:
                new = replace(obj, size=size, rgba=rgba)
                kind = "box" if max(size) / min(size) > 1.2 else "cube"
        elif obj.shape == "cylinder":
            new = replace(obj, size=(float(obj.size[0] * rng.uniform(0.85, 1.12)), float(obj.size[1] * rng.uniform(0.85, 1.12))), rgba=rgba)
            kind = "cylinder"
        elif obj.shape == "sphere":
            new = replace(obj, size=(float(obj.size[0] * rng.uniform(0.85, 1.12)),), rgba=rgba)
            kind = "ball"
        else:
            new, kind = replace(obj, rgba=rgba), obj.name.replace("_", " ")
        if obj.name in spec.demo.keep_shape:  # the layout depends on its shape: only the colour changes
            new, kind = replace(obj, rgba=rgba), _shape_word(obj)
        objects.append(new)
        words[obj.name] = f"{colour} {kind}"
    return replace(spec, objects=tuple(objects)), words


def _shape_word(obj) -> str:
    """What the placeholder calls an object of this (unrandomised) shape."""
    if obj.shape == "box":
        return "box" if max(obj.size) / min(obj.size) > 1.2 else "cube"
    return {"cylinder": "cylinder", "sphere": "ball"}.get(obj.shape, obj.name.replace("_", " "))


TIME_WARP = (0.8, 1.15)  # range of the timing factor drawn per demonstration
MAX_SHIFT_STEPS = 5  # "shift" timing: the latest start, in control steps


def _time_warp(keys, factor: float, mode: str = "stretch", steps: int = 49):
    """Randomise the motion's timing: "stretch" scales its speed by 1 / factor; "shift" keeps the speed
    and starts it 0-5 control steps (of ``steps``) later, mapping the factor's range onto those delays
    (for motions that work at one speed, keyed per step)."""
    if mode == "shift":
        lo, hi = TIME_WARP
        delay = round((factor - lo) / (hi - lo) * MAX_SHIFT_STEPS) / steps
        return [replace(k, t=min(0.9, k.t + delay)) for k in keys]
    return [replace(k, t=min(0.9, k.t * factor)) for k in keys]


_STATE: dict = {}


def _worker_init() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from ..sim.world import World

    _STATE["world"] = World()
    _STATE["world"].hide_robot()


BACKGROUND_BASE = 1000  # background clip ids: (BACKGROUND_BASE + task) * ID_STRIDE + attempt
BACKGROUND_SHIFT = (0.12, 0.22)  # m: how far sideways a background clip moves the hand's whole motion
BACKGROUND_STILL = 0.01  # m: no object may move more than this in a background clip


def background_motion(keys, start: np.ndarray, rng: np.random.Generator):
    """Where the hand goes in a background clip: the task's key poses shifted sideways (same motion,
    missing the objects), or half the time a sweep through two random points near the scene."""
    angle = rng.uniform(0, 2 * np.pi)
    shift = rng.uniform(*BACKGROUND_SHIFT) * np.array([np.cos(angle), np.sin(angle), 0.0])
    if rng.random() < 0.5:
        return start + shift, [replace(k, pos=np.asarray(k.pos, float) + shift) for k in keys]
    from ..tasks.spec import KeyPose

    points = start + shift + rng.uniform([-0.15, -0.2, -0.08], [0.15, 0.2, 0.1], (2, 3))
    points[:, 2] = np.maximum(points[:, 2], start[2] - 0.05)
    t1, t2 = sorted(rng.uniform(0.25, 0.85, 2))
    return start + shift, [KeyPose(float(t1), points[0], 0.0), KeyPose(float(max(t2, t1 + 0.1)), points[1], 0.0)]


NEAR_MISS_BASE = 2000  # near-miss clip ids: (NEAR_MISS_BASE + task) * ID_STRIDE + attempt
NEAR_MISS_MOVED = 0.03  # m: some object must move at least this much in a near miss
CLIP_STREAMS = {"demo": 31, "background": 37, "near_miss": 41}  # the clip kinds; each draws its own random stream
VARIETY_STREAM = 43  # the random stream of a demonstration's motion variety


def clip_kind(key: int) -> tuple[str, int]:
    """(kind, task id) of a clip-id prefix (video id // ID_STRIDE)."""
    if key >= NEAR_MISS_BASE:
        return "near_miss", key - NEAR_MISS_BASE
    if key >= BACKGROUND_BASE:
        return "background", key - BACKGROUND_BASE
    return "demo", key


def near_miss_motion(keys, start: np.ndarray, pivot: np.ndarray, rng: np.random.Generator,
                     turn_range: tuple[float, float] = NEAR_MISS_TURN):
    """The hand's start and the task's key poses turned about the vertical through ``pivot`` (the
    object the task starts at) by ``turn_range`` degrees (default 40-80) either way: the same motion, the same grasp and
    release, in a direction the task does not allow. Returns (start, keys).

    Why: policies that learnt from the video reward carried and pulled objects diagonally, 40-50
    degrees off the line the label names (40, 86), and the classifier paid that as much as the
    demonstrations' own motion; it had never seen a motion in a wrong direction.
    """
    angle = np.radians(rng.uniform(*turn_range)) * rng.choice([-1.0, 1.0])
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pivot = np.asarray(pivot, float) * [1.0, 1.0, 0.0]
    return pivot + turn @ (start - pivot), [replace(k, pos=pivot + turn @ (np.asarray(k.pos, float) - pivot)) for k in keys]


VARIETY_DROP = 0.35  # chance that a demonstration skips one via-point (a key that keeps the gripper as it was)
VARIETY_DETOUR = 0.4  # chance of a detour: a via-point inserted midway between two key poses
DETOUR_UP = (0.02, 0.07)  # m: how far a detour rises (or, half the time, swerves sideways by the same)
VARIETY_JITTER = 0.01  # m: std of each key pose's position offset (clipped at 2 std)
VARIETY_TIME = 0.05  # each key pose is reached up to this fraction of the episode earlier or later
MIN_KEY_GAP = 0.03  # key poses stay in order, at least this far apart in time


def varied_motion(keys, start: np.ndarray, start_opening: float, rng: np.random.Generator):
    """The task's key poses varied the way different people vary one action: sometimes a via-point is
    skipped (straight down instead of over and down; letting go without lifting away), sometimes the hand
    takes a detour, and every key pose is reached a little elsewhere and a little earlier or later.
    Kept only if the task's predicate still holds, like every demonstration. Returns keys.

    Why: with every demonstration following one script, the classifier learns that script's motion, not
    the outcome the label names. Measured on the shipped classifier (session 21): the demonstrators' put
    of 105 is paid 0.998 (hand look), the same put without the lift away 0.10, lowered straight down 0.69;
    on 104, 0.95 against 0.005 and 0.01. Every one of those meets the predicate. Fine-tuned on 12 varied
    demonstrations per task, the classifier did not pay those motions more (``cls80var``,
    benchmarks/put_probe.py), so it is an option, not the shipped data's setting.
    """
    keys = list(keys)
    if not keys:  # a script that stays put (e.g. "pretending"): nothing to vary
        return keys
    if len(keys) >= 2 and rng.random() < VARIETY_DROP:
        openings = [start_opening] + [k.opening for k in keys]
        via = [i for i in range(len(keys)) if keys[i].opening == openings[i]]
        if via:
            del keys[int(rng.choice(via))]
    if rng.random() < VARIETY_DETOUR:
        j = int(rng.integers(len(keys)))
        prev_pos, prev_t = (np.asarray(start, float), 0.0) if j == 0 else (np.asarray(keys[j - 1].pos, float), keys[j - 1].t)
        prev_open = start_opening if j == 0 else keys[j - 1].opening
        prev_rot = None if j == 0 else keys[j - 1].rot
        size = rng.uniform(*DETOUR_UP)
        angle = rng.uniform(0, 2 * np.pi)
        offset = [0.0, 0.0, size] if rng.random() < 0.5 else [size * np.cos(angle), size * np.sin(angle), 0.0]
        mid = (prev_pos + np.asarray(keys[j].pos, float)) / 2 + offset
        keys.insert(j, replace(keys[j], t=(prev_t + keys[j].t) / 2, pos=mid, opening=prev_open, rot=prev_rot))
    out, last_t = [], 0.0
    for i, k in enumerate(keys):
        room = 0.97 - MIN_KEY_GAP * (len(keys) - 1 - i)
        t = float(np.clip(k.t + rng.uniform(-VARIETY_TIME, VARIETY_TIME), last_t + MIN_KEY_GAP, room))
        pos = np.asarray(k.pos, float) + np.clip(rng.normal(0.0, VARIETY_JITTER, 3), -2 * VARIETY_JITTER, 2 * VARIETY_JITTER)
        out.append(replace(k, t=t, pos=pos))
        last_t = t
    return out


def raised_motion(keys, rng: np.random.Generator, raise_range: tuple[float, float] = NEAR_MISS_RAISE):
    """The task's key poses all lifted by one height drawn from ``raise_range`` (m), the gripper kept
    at its first command throughout: the motion done in the air, never letting go. Returns keys.

    Why: policies of the put tasks that learnt from the video reward carried the block up and held
    it 10-40 cm above the table, and the classifier paid that more than the demonstrators' own
    put (104: p 0.20-0.34 against 0.27; the successes the learner found, 0.08-0.11).
    """
    dz = float(rng.uniform(*raise_range))
    return [replace(k, pos=np.asarray(k.pos, float) + [0.0, 0.0, dz], opening=keys[0].opening) for k in keys]


def scaled_motion(keys, pivot: np.ndarray, rng: np.random.Generator,
                  scale_range: tuple[float, float] = NEAR_MISS_SCALE):
    """The task's key poses with their horizontal offset from ``pivot`` (the object the task starts at)
    scaled by one factor drawn from ``scale_range``, heights and gripper kept: the same motion reaching
    short (or, above 1, too far). Returns keys.

    Why: on 42 ("Moving something closer to something") the video reward paid a carry 0.75 times the
    learnt one's length more than the carry itself (0.334 against 0.267; depth probe, session 36), and
    that shorter carry fails the predicate; the classifier had never seen a motion that stops short.
    """
    f = float(rng.uniform(*scale_range))
    pivot = np.asarray(pivot, float)
    out = []
    for k in keys:
        pos = np.asarray(k.pos, float)
        scaled = pivot + f * (pos - pivot)
        scaled[2] = pos[2]  # heights kept: only the reach along the table changes
        out.append(replace(k, pos=scaled))
    return out


def perform(task_id: int, index: int, seed: int, render_every: int = 1, base=None, kind: str = "demo",
            turn_range: tuple[float, float] = NEAR_MISS_TURN, raise_range: tuple[float, float] | None = None,
            variety: bool = False, camera: str = MAIN_VIEW, scale_range: tuple[float, float] | None = None,
            hide_actor: bool = False):
    """Perform one randomised attempt: (record, scene, randomised spec, placeholder words).

    ``render_every=0`` films only the first and last frame (yield measurements, diagnosis); the
    physics does not depend on it. ``base`` replaces the registered spec (to try a changed script).
    ``kind``: "demo" the task's motion script; "background" the hand holds nothing and moves beside
    the objects (:func:`background_motion`); "near_miss" the script turned off its direction
    (:func:`near_miss_motion`, by ``turn_range`` degrees), or with ``raise_range`` lifted and never
    letting go (:func:`raised_motion`), or with ``scale_range`` reaching short (:func:`scaled_motion`).
    ``variety``: a demonstration's key poses are varied (:func:`varied_motion`; drawn from a stream of its
    own, so the scene is the same as without).
    ``camera``: the pose (``sim.world.CAMERAS``) the camera is jittered about; the jitter, light and
    scene draws are the same whichever it is. ``hide_actor``: the hand is not drawn (the same physics).
    """
    if kind not in CLIP_STREAMS:
        raise ValueError(f"unknown clip kind {kind!r}; use one of {tuple(CLIP_STREAMS)}")
    from ..sim.executor import Executor
    from ..sim.world import camera_named
    from ..tasks.registry import get_task
    from ..tasks.runtime import TaskInstance
    from ..tasks.spec import Scene, script_path
    from ..trajectory import TrajectoryModel
    from .hand import HandActor, HandStyle

    if "world" not in _STATE:
        _worker_init()
    world = _STATE["world"]
    rng = np.random.default_rng([seed, task_id, index, CLIP_STREAMS[kind]])
    base = base if base is not None else get_task(task_id)
    spec, words = _randomise_objects(base, rng)
    cam = camera_named(camera)
    eye = np.array(cam.eye) + rng.uniform(-0.04, 0.04, 3)
    target = np.array(cam.target) + rng.uniform(-0.025, 0.025, 3)
    light = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.6, 1.5)])
    world.set_camera(eye, target, light)
    table = TABLE_COLOURS[rng.integers(len(TABLE_COLOURS))]
    world.set_table_color((*[float(np.clip(c + rng.uniform(-0.05, 0.05), 0, 1)) for c in table], 1.0))
    hand = HandActor(world, HandStyle.sample(rng), visible=not hide_actor)
    hand.pinch = spec.demo.pinch
    try:
        inst = TaskInstance(spec, world)
        poses, start, held, joints = inst.reset_objects(int(rng.integers(2**31)))
        scene = Scene(spec.id, index, poses, dict(world.object_specs), start, spec.start.opening, held, joints)
        model = TrajectoryModel()
        keys = _time_warp(spec.demo_script(scene), float(rng.uniform(*TIME_WARP)), spec.demo.timing, model.steps)
        if kind == "demo" and variety:
            keys = varied_motion(keys, start, spec.start.opening,
                                 np.random.default_rng([seed, task_id, index, VARIETY_STREAM]))
        if kind == "background":
            start, keys = background_motion(keys, start, rng)
            held = None
        elif kind == "near_miss" and raise_range is not None:
            keys = raised_motion(keys, rng, raise_range)
        elif kind == "near_miss" and scale_range is not None:
            keys = scaled_motion(keys, scene.pos(spec.start.anchor), rng, scale_range)
        elif kind == "near_miss":
            start, keys = near_miss_motion(keys, start, scene.pos(spec.start.anchor), rng, turn_range)
        hand.place(start, hold=held)
        hand.set_opening(spec.start.opening)
        path = script_path(keys, start, spec.start.opening, model.steps)
        executor = Executor(world, model, render_every=render_every, actor=hand)
        record = executor.run_path(path, None, spec.id, index, spec.object_names, spec.graspable,
                                   spec.start.opening, spec.probe)
        return record, scene, spec, words
    finally:
        hand.remove()


def _result(task_id: int, index: int, ok: bool, record, placeholders: list[str]) -> dict:
    return {"task": task_id, "index": index, "success": ok, "placeholders": placeholders,
            "frames": record.frames if ok else None, "reason": record.failure_reason}


def attempt(task_id: int, index: int, seed: int, variety: bool = False, camera: str = MAIN_VIEW,
            hide_actor: bool = False) -> dict:
    """One randomised demonstration attempt; returns its frames when the task's predicate holds."""
    record, scene, spec, words = perform(task_id, index, seed, variety=variety, camera=camera, hide_actor=hide_actor)
    ok = (not record.failed) and bool(spec.success(record, scene))
    return _result(task_id, index, ok, record, [words[n] for n in spec.placeholder_objects()])


def attempt_background(task_id: int, index: int, seed: int, camera: str = MAIN_VIEW, hide_actor: bool = False) -> dict:
    """One background attempt in a task's scene: kept when the hand moved but touched nothing and no
    object moved (outlier exposure for the classifier: clips that show none of its classes)."""
    record, scene, spec, _ = perform(task_id, index, seed, kind="background", camera=camera, hide_actor=hide_actor)
    still = _largest_travel(record, spec.object_names) < BACKGROUND_STILL
    untouched = not record.contact[1:].any()
    hand_moved = np.linalg.norm(record.ee_positions - record.ee_positions[0], axis=1).max() > 0.08
    return _result(task_id, index, (not record.failed) and still and untouched and hand_moved, record, [])


def attempt_near_miss(task_id: int, index: int, seed: int, turn_range: tuple[float, float] = NEAR_MISS_TURN,
                      raise_range: tuple[float, float] | None = None, camera: str = MAIN_VIEW,
                      scale_range: tuple[float, float] | None = None, hide_actor: bool = False) -> dict:
    """One near-miss attempt (:func:`near_miss_motion`, :func:`raised_motion` with ``raise_range``, or
    :func:`scaled_motion` with ``scale_range``):
    kept when the spoilt motion moved some object but the task's success predicate fails, so the
    clip shows the task's motion done wrong."""
    record, scene, spec, _ = perform(task_id, index, seed, kind="near_miss", turn_range=turn_range,
                                     raise_range=raise_range, camera=camera, scale_range=scale_range,
                                     hide_actor=hide_actor)
    moved = _largest_travel(record, spec.object_names) >= NEAR_MISS_MOVED
    ok = (not record.failed) and moved and not spec.success(record, scene)
    return _result(task_id, index, ok, record, [])


def _largest_travel(record, names) -> float:
    """How far (m) the object that strayed furthest from its start ever got."""
    return max(float(np.linalg.norm(record.positions(n) - record.positions(n)[0], axis=1).max()) for n in names)





def background_tasks(tasks: list[int]) -> list[int]:
    """The tasks whose scenes can host a background clip: those that do not start holding an object
    (a held object would fall when the hand holds nothing)."""
    from ..tasks.registry import get_task

    return [t for t in tasks if not get_task(t).start.hold]


@dataclass(frozen=True)
class AttemptJob:
    """One attempt for the worker pool: a demonstration of ``task``, or an unlabelled clip in its scene
    (``kind`` "background" or "near_miss")."""

    task: int
    index: int
    seed: int
    kind: str = "demo"
    turn_range: tuple[float, float] = NEAR_MISS_TURN  # near misses only
    raise_range: tuple[float, float] | None = None  # near misses only: raised instead of turned
    scale_range: tuple[float, float] | None = None  # near misses only: scaled instead of turned
    variety: bool = False  # demonstrations only: varied_motion
    camera: str = MAIN_VIEW
    hide_actor: bool = False


ATTEMPTS = {  # per clip kind: how one job is attempted
    "demo": lambda job: attempt(job.task, job.index, job.seed, job.variety, job.camera, job.hide_actor),
    "background": lambda job: attempt_background(job.task, job.index, job.seed, job.camera, job.hide_actor),
    "near_miss": lambda job: attempt_near_miss(job.task, job.index, job.seed, job.turn_range, job.raise_range,
                                               job.camera, job.scale_range, job.hide_actor),
}


def _attempt_job(job: AttemptJob) -> dict:
    return ATTEMPTS[job.kind](job)


def _keep_one_style(path: Path, style: dict, what: str, flags: str, legacy: dict | None = None) -> None:
    """Record ``style`` in ``path``; refuse it when the data set holds clips made another way (a resumed
    run must not mix two). ``legacy``: the style of a data set made before ``path`` existed."""
    saved = json.loads(path.read_text()) if path.exists() else legacy
    if saved is not None and saved != style:
        raise ValueError(f"{path.parent} holds {what} made with {saved}, not {style}; use another --out "
                         f"or the same {flags}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(style) + "\n")


def check_motion_style(out: Path, config: DemoConfig) -> None:
    """How the demonstrations move (``out/motion.json``), one way per data set. A data set without the
    file was made before it existed: scripted."""
    legacy = {"motion_variety": False} if (out / YIELD_FILE).exists() else None
    _keep_one_style(out / "motion.json", config.style, "demonstrations", "--motion-variety setting", legacy)


def check_camera(out: Path, config: DemoConfig) -> None:
    """The camera the clips are filmed from (``out/camera.json``), one per data set; a data set without
    the file was made before it existed: the front camera. A classifier trained on it records it."""
    legacy = {"camera": MAIN_VIEW} if (out / YIELD_FILE).exists() else None
    _keep_one_style(out / "camera.json", {"camera": config.camera}, "clips", "--camera", legacy)


ACTOR_SHOWN, ACTOR_HIDDEN = "hand", "hidden"  # what a data set's clips show of who acts (``actor.json``)


def check_actor(out: Path, config: DemoConfig) -> None:
    """Whether the clips show the demonstrator's hand (``out/actor.json``), one way per data set; a data set
    without the file shows it. A classifier trained on it records it (``dataset_actor``)."""
    legacy = {"actor": ACTOR_SHOWN} if (out / YIELD_FILE).exists() else None
    _keep_one_style(out / "actor.json", {"actor": ACTOR_HIDDEN if config.hide_actor else ACTOR_SHOWN}, "clips",
                    "--hide-actor setting", legacy)


def dataset_actor(root: str | os.PathLike) -> str:
    """"hidden" when a generated data set's clips do not draw the demonstrator, else "hand" (the real
    Sth-Sth v2 and data sets made before ``actor.json``: the actor is in view)."""
    path = Path(root) / "actor.json"
    return str(json.loads(path.read_text())["actor"]) if path.exists() else ACTOR_SHOWN


def dataset_camera(root: str | os.PathLike) -> str | None:
    """The camera a generated data set was filmed from, or None for data that does not say (the real
    Sth-Sth v2: many cameras, scored on the robot's front view)."""
    root = Path(root)
    if (root / "camera.json").exists():
        return str(json.loads((root / "camera.json").read_text())["camera"])
    return MAIN_VIEW if (root / YIELD_FILE).exists() else None


def check_near_miss_turn(out: Path, config: DemoConfig) -> None:
    """How the near misses spoil the motion (turn range, or raise range; ``out/near_miss.json``), one way
    per data set."""
    if config.near_miss_per_task:
        _keep_one_style(out / "near_miss.json", config.near_miss_style, "near misses",
                        "--near-miss-turn / --near-miss-raise / --near-miss-scale")


def yield_table(out: str | os.PathLike) -> dict:
    """The yield table a data set has so far (empty for a new one): what :func:`generate` resumes from."""
    path = Path(out) / YIELD_FILE
    return json.loads(path.read_text()) if path.exists() else {}


def generate(out: str | os.PathLike, tasks: list[int], config: DemoConfig, progress: bool = True) -> dict:
    """Write ``config.per_task`` kept demonstrations per task into ``out`` (and
    ``config.background_per_task`` background clips per task that starts empty-handed and
    ``config.near_miss_per_task`` near misses per task, both in the "background" split); returns the
    yield table (those rows keyed "background ID" and "near_miss ID")."""
    import multiprocessing as mp

    from tqdm import tqdm

    from ..tasks.registry import get_task
    from .merge import refuse_merged
    from .sthsth import SthSthWriter

    out = Path(out)
    refuse_merged(out)
    writer = SthSthWriter(out, fps=config.fps)
    yield_path = out / YIELD_FILE
    stats = yield_table(out)
    check_near_miss_turn(out, config)
    check_motion_style(out, config)
    check_camera(out, config)
    check_actor(out, config)
    bg_tasks = background_tasks(tasks) if config.background_per_task else []
    nm_tasks = list(tasks) if config.near_miss_per_task else []
    done: dict[int, list[int]] = {t: [] for t in tasks + [BACKGROUND_BASE + t for t in bg_tasks]
                                  + [NEAR_MISS_BASE + t for t in nm_tasks]}
    for split in ("train", "validation", "background"):
        for e in writer.entries(split):
            vid = int(e["id"])
            if vid // ID_STRIDE in done:
                done[vid // ID_STRIDE].append(vid % ID_STRIDE)
    wanted = ({t: config.per_task for t in tasks} | {BACKGROUND_BASE + t: config.background_per_task for t in bg_tasks}
              | {NEAR_MISS_BASE + t: config.near_miss_per_task for t in nm_tasks})
    total = sum(wanted.values())
    bar = tqdm(total=total, initial=sum(min(len(v), wanted[k]) for k, v in done.items()), unit="demo",
               desc="demos", disable=not progress)
    pool = None
    if config.workers > 1:
        pool = mp.get_context("spawn").Pool(config.workers, initializer=_worker_init)
    try:
        for key, want in wanted.items():
            kind, task_id = clip_kind(key)
            background = kind != "demo"  # unlabelled: the "background" split
            spec = get_task(task_id)
            kept = len(done[key])
            next_index = max(done[key], default=-1) + 1
            st = stats.setdefault(f"{kind} {task_id}" if background else str(task_id), {"attempts": 0, "kept": 0})
            limit = want * config.max_attempts_factor
            while kept < want and next_index < limit:
                wave = list(range(next_index, min(limit, next_index + max(2, 2 * config.workers))))
                jobs = [AttemptJob(task_id, i, config.seed, kind, turn_range=tuple(config.near_miss_turn),
                                   raise_range=tuple(config.near_miss_raise) if config.near_miss_raise else None,
                                   scale_range=tuple(config.near_miss_scale) if config.near_miss_scale else None,
                                   variety=config.motion_variety, camera=config.camera,
                                   hide_actor=config.hide_actor) for i in wave]
                results = pool.map(_attempt_job, jobs) if pool else [_attempt_job(j) for j in jobs]
                for res in results:  # in attempt order: the kept set does not depend on workers
                    next_index = res["index"] + 1
                    st["attempts"] += 1
                    if not res["success"]:
                        continue
                    if background:
                        writer.add(res["frames"], None, split="background", video_id=key * ID_STRIDE + res["index"])
                    else:
                        split = "validation" if kept % VALIDATION_EVERY == VALIDATION_EVERY - 1 else "train"
                        writer.add(res["frames"], spec.template, res["placeholders"], split=split,
                                   video_id=task_id * ID_STRIDE + res["index"])
                    kept += 1
                    st["kept"] += 1
                    bar.update(1)
                    if kept >= want:
                        break
                st["yield"] = st["kept"] / max(1, st["attempts"])
                yield_path.write_text(json.dumps(stats, indent=1))
    finally:
        writer.close()
        bar.close()
        if pool is not None:
            pool.close()
            pool.join()
    return stats
