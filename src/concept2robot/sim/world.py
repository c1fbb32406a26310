"""The PyBullet world: table, Franka Panda with its two-finger hand, static camera, task objects.

Timing is one for every task (the reference mixed 1/30, 1/100 and 1/500 s):
physics at ``PHYSICS_HZ`` = 240 Hz, one trajectory step every ``SUBSTEPS`` = 10 physics steps
(24 Hz control), so an episode of T = 49 steps lasts 49 / 24 = 2.04 s of simulated time.

The robot is pybullet_data's Panda with its (light) collision meshes used as visual meshes:
rendering is the bottleneck and the original visual meshes (100k triangles) cost ~20 ms a frame.
The paper used a Robotiq 2F-85 gripper, which pybullet_data does not ship; the Panda hand stands in.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb
import pybullet_data

from .cache import write_cached
from .geometry import down_quat
from .record import MAIN_VIEW

PHYSICS_HZ = 240
SUBSTEPS = 10
CONTROL_HZ = PHYSICS_HZ / SUBSTEPS

ARM_JOINTS = list(range(7))
FINGER_JOINTS = [9, 10]
EE_LINK = 11  # panda_grasptarget: between the finger pads
HAND_LINK = 8
FINGER_LINKS = (9, 10)
MOVABLE = ARM_JOINTS + FINGER_JOINTS
REST_POSE = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785])
FINGER_MAX = 0.04  # each finger travels 0..4 cm: opening 1.0 = 8 cm between the pads

TABLE_TOP_Z = 0.0


# The reference's camera sat behind and above the robot base (eye (-0.09, -0.04, 0.89) looking at
# (0.62, 0.01, 0)). With a Panda at the origin its upper arm then fills most of the 160x120 frame
# and hides the objects (measured: the hand above an object covers every pixel of it), so the
# default camera stands across the table facing the robot, as a Something-Something camera faces
# the person. ``REFERENCE_CAMERA`` keeps the reference pose for comparison.
@dataclass(frozen=True)
class CameraConfig:
    """Static camera across the table, above it, looking back at the robot and the objects.

    It looks along -x, so "left to right" in the camera's view is +y and "away from the camera"
    is -x (towards the robot); "behind something" is smaller x, "in front of" larger x.
    """

    eye: tuple[float, float, float] = (1.25, 0.0, 0.75)
    target: tuple[float, float, float] = (0.45, 0.0, 0.05)
    fov_deg: float = 40.0
    width: int = 160
    height: int = 120
    near: float = 0.05
    far: float = 3.0


REFERENCE_CAMERA = CameraConfig(eye=(-0.09, -0.04, 0.89), target=(0.62, 0.01, 0.0))

# Named camera poses. "front" is the camera every task's words refer to ("towards the camera",
# "behind"); the others film the same episode from elsewhere. "side" stands at the robot's left
# (+y) and looks across the workspace, so motion along the front camera's axis (world x), which the
# front view sees only as a change of size and height, crosses its image sideways.
CAMERAS: dict[str, CameraConfig] = {
    MAIN_VIEW: CameraConfig(),
    "side": CameraConfig(eye=(0.5, 1.05, 0.8), target=(0.5, 0.05, 0.05)),
    "reference": REFERENCE_CAMERA,
}


CAMERA_POSE_FORMAT = "EYE:TARGET in metres, e.g. 0.9,0.8,0.8:0.5,0,0.05"


def camera_named(name: str) -> CameraConfig:
    """The camera pose ``name`` names: a key of ``CAMERAS``, or a pose of one's own written
    ``EYE:TARGET`` (metres in the world frame), or a clear error. Every camera has the main one's lens
    (field of view, image size), so that a classifier reads each view alike.

    Why a pose is a string: a camera travels by name through data sets (``camera.json``), classifier
    checkpoints (``config.camera``) and ``SimConfig.views``, so a pose of one's own is its own name.
    """
    if name in CAMERAS:
        return CAMERAS[name]
    if ":" not in str(name):
        raise ValueError(f"unknown camera {name!r}; choose one of {sorted(CAMERAS)} or write a pose as "
                         f"{CAMERA_POSE_FORMAT}")
    parts = str(name).split(":")
    try:
        if len(parts) != 2:
            raise ValueError("it needs an eye and a target, one colon between them")
        eye, target = (tuple(float(v) for v in part.split(",")) for part in parts)
        if len(eye) != 3 or len(target) != 3:
            raise ValueError("the eye and the target need three coordinates each")
        if not np.all(np.isfinite([*eye, *target])):
            raise ValueError("every number must be finite")
        if np.linalg.norm(np.subtract(eye, target)) < 1e-3:
            raise ValueError("the eye and the target are the same point")
        if np.linalg.norm(np.subtract(eye, target)[:2]) < 1e-3:
            raise ValueError("the camera looks straight down; the image's up (world z) is then undefined")
    except ValueError as exc:
        raise ValueError(f"bad camera pose {name!r}: {exc}; write it as {CAMERA_POSE_FORMAT}") from None
    return CameraConfig(eye=eye, target=target)


def camera_name(name: str) -> str:
    """The one spelling of a camera: a ``CAMERAS`` key as it is, a pose of one's own rewritten with
    plain numbers (``0.90,0.8,0.8:...`` and ``0.9,0.8,0.8:...`` are one camera), so that a data set,
    its classifier and the views a reward asks for agree on it."""
    if name in CAMERAS:
        return name
    cam = camera_named(name)
    return ":".join(",".join(f"{v:g}" for v in xyz) for xyz in (cam.eye, cam.target))

# Directions in the camera's view, as world-frame unit vectors (used by task specs).
CAMERA_LEFT_TO_RIGHT = np.array([0.0, 1.0, 0.0])
CAMERA_AWAY = np.array([-1.0, 0.0, 0.0])


def draw_invisible(client: int, body: int) -> None:
    """Give every link of ``body`` a transparent colour: it keeps its physics and is not drawn."""
    for link in range(-1, pb.getNumJoints(body, physicsClientId=client)):
        pb.changeVisualShape(body, link, rgbaColor=[1, 1, 1, 0], physicsClientId=client)


ROBOT_LOOKS = ("robot", "hand", "objects")  # how the robot is drawn: itself, as the demonstrator's hand,
# or not at all (frames show the objects alone; for a reward learnt from demonstrations whose hand is hidden too)


@dataclass(frozen=True)
class SimConfig:
    camera: CameraConfig = field(default_factory=CameraConfig)
    controller: str = "osc"  # "osc" (operational-space impedance) or "ik"
    substeps: int = SUBSTEPS
    table_half_extents: tuple[float, float, float] = (0.6, 0.6, 0.02)
    table_center_xy: tuple[float, float] = (0.3, 0.0)
    table_rgba: tuple[float, float, float, float] = (0.62, 0.5, 0.38, 1.0)
    gui: bool = False
    robot_look: str = "robot"  # "robot"; "hand": frames show the demonstrator's hand in its place; "objects":
    # the robot is not drawn (it keeps its physics), so frames show what the objects do and nothing of who does it
    views: tuple[str, ...] = ()  # other cameras (``CAMERAS`` names) that film each frame too (``World.render_views``)

    def __post_init__(self) -> None:
        for name in self.views:
            if camera_name(name) != name:
                raise ValueError(f"views: write the camera {name!r} as {camera_name(name)!r} (sim.world.camera_name)")
            if name == MAIN_VIEW:
                raise ValueError(f"views lists the other cameras; the main one ({MAIN_VIEW!r}, SimConfig.camera) "
                                 "always films the episode's frames")


@dataclass(frozen=True)
class ObjectSpec:
    """One rigid object: a primitive ("box", "cylinder", "sphere") or a URDF file."""

    name: str
    shape: str = "box"
    size: tuple[float, ...] = (0.05, 0.05, 0.05)  # box: full extents; cylinder: (radius, height); sphere: (radius,)
    rgba: tuple[float, float, float, float] = (0.8, 0.2, 0.2, 1.0)
    mass: float = 0.2
    friction: float = 0.8
    rolling_friction: float = 0.0
    spinning_friction: float = 0.001
    urdf: str | None = None
    scale: float = 1.0
    fixed: bool = False
    extents: tuple[float, float, float] | None = None  # URDF: full x, y, z of its bounding box (base frame at its centre)
    joint_friction: float = 0.0  # URDF: force/torque of the velocity motor standing in for joint friction

    def half_height(self) -> float:
        if self.extents is not None:
            return self.extents[2] / 2
        if self.shape == "box":
            return self.size[2] / 2
        if self.shape == "cylinder":
            return self.size[1] / 2
        if self.shape == "sphere":
            return self.size[0]
        return 0.03 * self.scale

    def footprint_half(self) -> tuple[float, float]:
        """Half extents in x and y of the object's unrotated footprint."""
        if self.extents is not None:
            return self.extents[0] / 2, self.extents[1] / 2
        if self.shape == "box":
            return self.size[0] / 2, self.size[1] / 2
        r = self.size[0] if self.shape in ("cylinder", "sphere") else 0.03 * self.scale
        return r, r


def _light_panda_urdf() -> str:
    """Write (once) a copy of pybullet_data's Panda whose visuals are its collision meshes."""
    root = os.path.join(pybullet_data.getDataPath(), "franka_panda")
    src = open(os.path.join(root, "panda.urdf")).read()
    light = src.replace("meshes/visual/", "meshes/collision/").replace("package://", root + "/")
    light = light.replace('<color rgba="1. 1. 1. 1."/>', '<color rgba="0.92 0.92 0.92 1."/>')
    return write_cached("panda_light", light, "urdf", subdir="robots")


class World:
    """One physics client with the table and the robot; task objects are added and removed."""

    def __init__(self, config: SimConfig | None = None):
        self.config = config or SimConfig()
        self.client = pb.connect(pb.GUI if self.config.gui else pb.DIRECT)
        c = self.client
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(1.0 / PHYSICS_HZ, physicsClientId=c)
        pb.setPhysicsEngineParameter(numSolverIterations=50, deterministicOverlappingPairs=1, physicsClientId=c)
        he = self.config.table_half_extents
        cx, cy = self.config.table_center_xy
        # The table collides here but is drawn in a separate backdrop client (see ``render``).
        self.table = pb.createMultiBody(
            0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=he, physicsClientId=c), self._hidden_visual(),
            basePosition=[cx, cy, TABLE_TOP_Z - he[2]], physicsClientId=c,
        )
        pb.changeDynamics(self.table, -1, lateralFriction=0.6, physicsClientId=c)
        # An invisible floor below the table catches objects pushed off it.
        # TinyRenderer draws a body without a visual shape using its collision shape, so the floor
        # gets a tiny visual hidden under the table (a rendered infinite plane costs ~5 ms a frame).
        self.floor = pb.createMultiBody(
            0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c), self._hidden_visual(),
            basePosition=[0.3, 0, -0.75], physicsClientId=c,
        )
        self.robot = pb.loadURDF(
            _light_panda_urdf(), [0, 0, 0], useFixedBase=True, physicsClientId=c
        )
        for link in FINGER_LINKS:
            pb.changeDynamics(self.robot, link, lateralFriction=1.2, spinningFriction=0.01, physicsClientId=c)
        info = [pb.getJointInfo(self.robot, j, physicsClientId=c) for j in ARM_JOINTS]
        self.joint_low = np.array([i[8] for i in info])
        self.joint_high = np.array([i[9] for i in info])
        self.torque_limit = np.array([i[10] for i in info])
        self.objects: dict[str, int] = {}
        self.object_specs: dict[str, ObjectSpec] = {}
        self.grasp_constraint: int | None = None
        self.grasped: str | None = None
        self.light_direction: tuple[float, float, float] | None = None  # None: PyBullet's default light
        self._backdrop_client: int | None = None
        self._backdrops: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # per view: the table alone, colour + depth
        self._backdrop_table: int | None = None
        self.table_rgba = self.config.table_rgba
        cam = self.config.camera
        self._view = pb.computeViewMatrix(cam.eye, cam.target, [0, 0, 1], physicsClientId=c)
        self._proj = pb.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, cam.near, cam.far, physicsClientId=c)
        # the other views share the main camera's lens (fov, size), so a classifier reads them alike
        self._other_views = {name: pb.computeViewMatrix(camera_named(name).eye, camera_named(name).target, [0, 0, 1],
                                                        physicsClientId=c) for name in self.config.views}
        self.set_arm(REST_POSE, opening=1.0)
        if self.config.robot_look not in ROBOT_LOOKS:
            raise ValueError(f"robot_look must be one of {ROBOT_LOOKS}, got {self.config.robot_look!r}")
        self.painter = None
        if self.config.robot_look == "objects":
            self.draw_robot_invisible()
        if self.config.robot_look == "hand":
            from ..demos.hand import HandPainter  # demos builds on sim; imported only when asked for

            self.painter = HandPainter(self)

    def draw_robot_invisible(self) -> None:
        """Make every visual of the Panda transparent; its physics is unchanged (``hide_robot`` instead moves it
        away, for demonstrations by the hand). TinyRenderer skips alpha-0 shapes, so a frame also costs less
        (1.7 ms against 2.9 ms at 160x120)."""
        draw_invisible(self.client, self.robot)

    # --- lifecycle ------------------------------------------------------------------------------
    def close(self) -> None:
        for attr in ("client", "_backdrop_client"):
            cid = getattr(self, attr, None)
            if cid is not None:
                try:
                    pb.disconnect(cid)
                except pb.error:
                    pass
                setattr(self, attr, None)

    def _hidden_visual(self) -> int:
        """A speck of a visual under the table: TinyRenderer draws a body that has no visual shape
        with its collision shape, and a rendered table or infinite floor costs 2-5 ms a frame."""
        return pb.createVisualShape(pb.GEOM_SPHERE, radius=0.001, rgbaColor=[0, 0, 0, 1],
                                    visualFramePosition=[0, 0, -0.05], physicsClientId=self.client)

    def __del__(self):  # a worker that drops its world frees the physics client
        try:
            self.close()
        except Exception:
            pass

    # --- objects --------------------------------------------------------------------------------
    def add_object(self, spec: ObjectSpec, position=(0.5, 0.0, 0.1), orientation=(0, 0, 0, 1)) -> int:
        if spec.name in self.objects:
            raise ValueError(f"object {spec.name!r} already in the scene")
        body = self._create_body(spec, position, orientation)
        self.objects[spec.name] = body
        self.object_specs[spec.name] = spec
        return body

    def _create_body(self, spec: ObjectSpec, position, orientation) -> int:
        c = self.client
        if spec.shape == "urdf":
            body = pb.loadURDF(spec.urdf, position, orientation, globalScaling=spec.scale,
                               useFixedBase=spec.fixed, physicsClientId=c)
            if spec.rgba is not None:
                pb.changeVisualShape(body, -1, rgbaColor=spec.rgba, physicsClientId=c)
            for j in range(pb.getNumJoints(body, physicsClientId=c)):  # URDF joints: friction, not motors
                if pb.getJointInfo(body, j, physicsClientId=c)[2] in (pb.JOINT_REVOLUTE, pb.JOINT_PRISMATIC):
                    pb.setJointMotorControl2(body, j, pb.VELOCITY_CONTROL, targetVelocity=0.0,
                                             force=spec.joint_friction, physicsClientId=c)
        else:
            col, vis = self._shapes(spec)
            body = pb.createMultiBody(0.0 if spec.fixed else spec.mass, col, vis, position, orientation, physicsClientId=c)
        pb.changeDynamics(body, -1, lateralFriction=spec.friction, rollingFriction=spec.rolling_friction,
                          spinningFriction=spec.spinning_friction, physicsClientId=c)
        return body

    def _shapes(self, spec: ObjectSpec) -> tuple[int, int]:
        """Collision and visual shape ids of a primitive, created once and reused by every reset."""
        key = (spec.shape, tuple(spec.size), tuple(spec.rgba))
        cache = self.__dict__.setdefault("_shape_cache", {})
        if key not in cache:
            c = self.client
            if spec.shape == "box":
                kw = dict(halfExtents=[s / 2 for s in spec.size])
                col = pb.createCollisionShape(pb.GEOM_BOX, physicsClientId=c, **kw)
                vis = pb.createVisualShape(pb.GEOM_BOX, rgbaColor=spec.rgba, physicsClientId=c, **kw)
            elif spec.shape == "cylinder":
                col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=spec.size[0], height=spec.size[1], physicsClientId=c)
                vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=spec.size[0], length=spec.size[1],
                                           rgbaColor=spec.rgba, physicsClientId=c)
            elif spec.shape == "sphere":
                col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=spec.size[0], physicsClientId=c)
                vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=spec.size[0], rgbaColor=spec.rgba, physicsClientId=c)
            else:
                raise ValueError(f"unknown object shape {spec.shape!r}; use box, cylinder, sphere or urdf")
            cache[key] = (col, vis)
        return cache[key]

    def clear_objects(self) -> None:
        self.release()
        for body in self.objects.values():
            pb.removeBody(body, physicsClientId=self.client)
        self.objects.clear()
        self.object_specs.clear()

    def set_object_pose(self, name: str, position, orientation=(0, 0, 0, 1)) -> None:
        body = self.objects[name]
        pb.resetBasePositionAndOrientation(body, position, orientation, physicsClientId=self.client)
        pb.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)

    def joint_positions(self, name: str) -> np.ndarray:
        """Positions of an articulated object's joints (rad or m), in joint order."""
        body = self.objects[name]
        n = pb.getNumJoints(body, physicsClientId=self.client)
        return np.array([s[0] for s in pb.getJointStates(body, list(range(n)), physicsClientId=self.client)]) if n else np.zeros(0)

    def set_joint_positions(self, name: str, values) -> None:
        body = self.objects[name]
        for j, v in enumerate(values):
            pb.resetJointState(body, j, float(v), 0.0, physicsClientId=self.client)

    def object_pose(self, name: str) -> np.ndarray:
        pos, orn = pb.getBasePositionAndOrientation(self.objects[name], physicsClientId=self.client)
        return np.array(pos + orn)

    # --- resets: fast and deterministic ------------------------------------------------------
    def restore_base(self) -> None:
        """Make the next episode independent of every earlier one.

        The task objects are removed and re-created from cached shapes (about 0.1 ms each): this
        drops their contact manifolds and solver warm-starts, which PyBullet's saveState /
        restoreState keep (measured: an episode after another one drifted by 7e-5 m).
        """
        self.release()
        c = self.client
        for name, body in list(self.objects.items()):
            pb.removeBody(body, physicsClientId=c)
            self.objects[name] = self._create_body(self.object_specs[name], (0.3, 0.6, 0.2), (0, 0, 0, 1))

    # --- robot ----------------------------------------------------------------------------------
    def set_arm(self, q, opening: float) -> None:
        c = self.client
        for j, qj in zip(ARM_JOINTS, q):
            pb.resetJointState(self.robot, j, float(qj), 0.0, physicsClientId=c)
        for j in FINGER_JOINTS:
            pb.resetJointState(self.robot, j, FINGER_MAX * float(opening), 0.0, physicsClientId=c)
        # torque control needs the default velocity motors switched off
        pb.setJointMotorControlArray(self.robot, ARM_JOINTS, pb.VELOCITY_CONTROL, forces=[0.0] * 7, physicsClientId=c)
        self.command_gripper(opening)

    def command_gripper(self, opening: float) -> None:
        target = FINGER_MAX * float(np.clip(opening, 0.0, 1.0))
        pb.setJointMotorControlArray(self.robot, FINGER_JOINTS, pb.POSITION_CONTROL, targetPositions=[target] * 2,
                                     forces=[40.0, 40.0], positionGains=[0.3, 0.3], physicsClientId=self.client)

    def solve_ik(self, position, orientation, iterations: int = 4) -> np.ndarray:
        """Joint angles reaching the pose, seeded from the rest pose so the answer is deterministic."""
        c = self.client
        for j, qj in zip(ARM_JOINTS, REST_POSE):
            pb.resetJointState(self.robot, j, float(qj), 0.0, physicsClientId=c)
        ranges = list(self.joint_high - self.joint_low) + [0.04, 0.04]
        q = REST_POSE
        for _ in range(iterations):
            sol = pb.calculateInverseKinematics(
                self.robot, EE_LINK, list(position), list(orientation),
                lowerLimits=list(self.joint_low) + [0, 0], upperLimits=list(self.joint_high) + [0.04, 0.04],
                jointRanges=ranges, restPoses=list(REST_POSE) + [0.02, 0.02],
                maxNumIterations=200, residualThreshold=1e-6, physicsClientId=c,
            )
            q = np.clip(np.array(sol[:7]), self.joint_low, self.joint_high)
            for j, qj in zip(ARM_JOINTS, q):
                pb.resetJointState(self.robot, j, float(qj), 0.0, physicsClientId=c)
        return q

    def place_gripper(self, position, yaw: float = 0.0, opening: float = 1.0) -> None:
        """Teleport the arm so the gripper points down at ``position``: resets never replay motions."""
        q = self.solve_ik(position, down_quat(yaw))
        self.set_arm(q, opening)

    def ee_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position, quaternion, linear and angular velocity of the grasp point."""
        ls = pb.getLinkState(self.robot, EE_LINK, computeLinkVelocity=1, computeForwardKinematics=1,
                             physicsClientId=self.client)
        return np.array(ls[4]), np.array(ls[5]), np.array(ls[6]), np.array(ls[7])

    def gripper_opening(self) -> float:
        s = pb.getJointStates(self.robot, FINGER_JOINTS, physicsClientId=self.client)
        return float((s[0][0] + s[1][0]) / (2 * FINGER_MAX))

    # --- grasping ---------------------------------------------------------------------------------
    def fingers_touch(self, name: str) -> bool:
        body = self.objects[name]
        return all(
            pb.getContactPoints(self.robot, body, linkIndexA=link, physicsClientId=self.client)
            for link in FINGER_LINKS
        )

    def robot_touches(self, name: str) -> bool:
        return bool(pb.getContactPoints(self.robot, self.objects[name], physicsClientId=self.client))

    def attach(self, name: str) -> None:
        """Grasp assist: once both pads touch the object while closing, hold it with a fixed constraint.

        Friction grasps in PyBullet slip at the masses and speeds of these tasks; a constraint of
        bounded force keeps the grasp reliable and still breaks contact physically when opened.
        """
        if self.grasped == name:
            return
        self.release()
        c = self.client
        body = self.objects[name]
        # constraint frames are relative to the link's centre of mass, not its URDF frame
        hpos, horn = pb.getLinkState(self.robot, HAND_LINK, physicsClientId=c)[0:2]
        opos, oorn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_pos, inv_orn = pb.invertTransform(hpos, horn)
        rel_pos, rel_orn = pb.multiplyTransforms(inv_pos, inv_orn, opos, oorn)
        self.grasp_constraint = pb.createConstraint(
            self.robot, HAND_LINK, body, -1, pb.JOINT_FIXED, [0, 0, 0], rel_pos, [0, 0, 0],
            parentFrameOrientation=rel_orn, physicsClientId=c,
        )
        pb.changeConstraint(self.grasp_constraint, maxForce=60.0, physicsClientId=c)
        self.grasped = name

    def release(self) -> None:
        if self.grasp_constraint is not None:
            pb.removeConstraint(self.grasp_constraint, physicsClientId=self.client)
        self.grasp_constraint = None
        self.grasped = None

    def update_grasp(self, opening_command: float) -> None:
        if opening_command >= 0.5:
            if self.grasped is not None:
                self.release()
            return
        # Something must keep the pads apart: closed fingers touching an object from one side
        # (a poke with a closed hand) are not a grasp.
        if self.grasped is None and self.gripper_opening() > 0.08:
            for name, spec in self.object_specs.items():
                if not spec.fixed and self.fingers_touch(name):
                    self.attach(name)
                    break

    # --- rendering --------------------------------------------------------------------------------
    def set_table_color(self, rgba) -> None:
        self.table_rgba = tuple(rgba)
        if self._backdrop_table is not None:
            pb.changeVisualShape(self._backdrop_table, -1, rgbaColor=self.table_rgba,
                                 physicsClientId=self._backdrop_client)
        self._backdrops.clear()

    def set_camera(self, eye, target, light_direction=None) -> None:
        """Move the camera (demonstrations jitter it) and optionally the light; redraws the backdrop."""
        self._view = pb.computeViewMatrix(list(eye), list(target), [0, 0, 1], physicsClientId=self.client)
        self.light_direction = None if light_direction is None else tuple(float(v) for v in light_direction)
        self._backdrops.clear()

    def hide_robot(self) -> None:
        """Move the Panda far below the table: demonstrations are performed by a non-robot hand."""
        pb.resetBasePositionAndOrientation(self.robot, [0, 0, -5], [0, 0, 0, 1], physicsClientId=self.client)

    def _camera_image(self, client: int, view=None) -> tuple[np.ndarray, np.ndarray]:
        cam = self.config.camera
        light = {} if self.light_direction is None else {"lightDirection": list(self.light_direction)}
        _, _, rgba, depth, _ = pb.getCameraImage(
            cam.width, cam.height, self._view if view is None else view, self._proj, renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK, shadow=0, physicsClientId=client, **light,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[:, :, :3]
        return rgb, np.asarray(depth, dtype=np.float32).reshape(cam.height, cam.width)

    def _backdrop_image(self, name: str = MAIN_VIEW) -> tuple[np.ndarray, np.ndarray]:
        if name not in self._backdrops:
            if self._backdrop_client is None:
                self._backdrop_client = pb.connect(pb.DIRECT)
                he = self.config.table_half_extents
                cx, cy = self.config.table_center_xy
                self._backdrop_table = pb.createMultiBody(
                    0, -1, pb.createVisualShape(pb.GEOM_BOX, halfExtents=he, rgbaColor=self.table_rgba,
                                                physicsClientId=self._backdrop_client),
                    basePosition=[cx, cy, TABLE_TOP_Z - he[2]], physicsClientId=self._backdrop_client,
                )
            self._backdrops[name] = self._camera_image(self._backdrop_client, self._other_views.get(name))
        return self._backdrops[name]

    def _composite(self, name: str = MAIN_VIEW) -> np.ndarray:
        back_rgb, back_depth = self._backdrop_image(name)
        rgb, depth = self._camera_image(self.client, self._other_views.get(name))
        front = depth < back_depth
        return np.where(front[:, :, None], rgb, back_rgb)

    def render(self) -> np.ndarray:
        """RGB uint8 (H, W, 3) from the static camera.

        Rendering cost is per covered pixel, and the table covers most of the frame, so the static
        table is rendered once into a backdrop (colour + depth) and each frame draws only the
        robot and objects, composited over the backdrop by depth: the same picture at half the cost.
        """
        if self.painter is not None:
            self.painter.update()
        return self._composite()

    def render_views(self) -> dict[str, np.ndarray]:
        """The current scene from each of ``config.views``, after :meth:`render` drew the main one.

        Why: a reward may score the episode from a second camera as well (a classifier trained on
        demonstrations filmed from it); the demonstrator's painted hand is already in place.
        """
        return {name: self._composite(name) for name in self.config.views}

    def render_direct(self) -> np.ndarray:
        """The same frame drawn in one pass with a visible table (used to check ``render``)."""
        c = self.client
        he = self.config.table_half_extents
        cx, cy = self.config.table_center_xy
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=he, rgbaColor=self.table_rgba, physicsClientId=c)
        body = pb.createMultiBody(0, -1, vis, basePosition=[cx, cy, TABLE_TOP_Z - he[2]], physicsClientId=c)
        try:
            return self._camera_image(c)[0]
        finally:
            pb.removeBody(body, physicsClientId=c)

    def step(self) -> None:
        pb.stepSimulation(physicsClientId=self.client)


def quat_yaw(q) -> float:
    x, y, z, w = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
