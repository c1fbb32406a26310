"""The demonstrator: a floating, non-robot "hand" (palm, four fingers, thumb and a forearm).

It plays the human in the demonstration videos, so it must not look like the Panda: skin tones,
a sleeve, no links or gripper. It is a dynamic body dragged by a fixed constraint to each target
(so pushes are physical), grasps by attaching the object (a fixed constraint, with hand-object
collisions switched off while held), and its fingertips share the footprint of the Panda's closed
fingers, so every task's motion script means the same thing for both embodiments.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from ..sim.geometry import matrix_to_quat, quat_to_matrix
from ..sim.world import World, draw_invisible

DRIVE_FORCE = 60.0  # N: a compliant arm, so a quick poke does not fling objects across the table

TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # the Panda's tool frame when its hand points down (palm frame = I)

SKIN_TONES = [
    (0.98, 0.84, 0.72), (0.93, 0.76, 0.62), (0.85, 0.65, 0.5), (0.72, 0.52, 0.38),
    (0.58, 0.4, 0.28), (0.45, 0.3, 0.2), (0.36, 0.24, 0.16),
]
SLEEVE_COLOURS = [(0.2, 0.25, 0.5), (0.6, 0.1, 0.1), (0.15, 0.15, 0.15), (0.3, 0.5, 0.3), (0.85, 0.85, 0.8)]


@dataclass(frozen=True)
class HandStyle:
    skin: tuple[float, float, float] = SKIN_TONES[1]
    sleeve: tuple[float, float, float] = SLEEVE_COLOURS[0]
    scale: float = 1.0  # 0.92 .. 1.08 keeps the fingertip footprint close to the Panda's

    @staticmethod
    def sample(rng: np.random.Generator) -> "HandStyle":
        skin = SKIN_TONES[rng.integers(len(SKIN_TONES))]
        sleeve = SLEEVE_COLOURS[rng.integers(len(SLEEVE_COLOURS))]
        return HandStyle(tuple(float(c) for c in skin), tuple(float(c) for c in sleeve), float(rng.uniform(0.92, 1.08)))


class HandActor:
    """Same interface as ``sim.executor.RobotActor``; builds its body into ``world`` (robot hidden)."""

    FINGER_LEN = 0.06
    PALM_HALF = (0.035, 0.045, 0.012)

    def __init__(self, world: World, style: HandStyle = HandStyle(), visible: bool = True):
        """``visible=False``: the hand acts but is not drawn (``c2r demos generate --hide-actor``), so a
        clip shows only what the objects do."""
        self.world = world
        self.style = style
        c = world.client
        self.body, self.grasp_offset, n = build_hand_body(c, style, dynamic=True)
        for link in range(-1, n):
            pb.changeDynamics(self.body, link, lateralFriction=0.9, physicsClientId=c)
        if not visible:
            draw_invisible(c, self.body)
        self._n_links = n
        self._n_fingers = HAND_FINGERS
        self._open = False
        self._drive = pb.createConstraint(self.body, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                          [0.5, 0.0, 0.4], physicsClientId=c)
        pb.changeConstraint(self._drive, maxForce=DRIVE_FORCE, physicsClientId=c)
        self._grasp: int | None = None
        self.holding: str | None = None
        self.pinch = False  # closing on a link of an articulated object pinches it (``HandDemo.pinch``)
        self._pinch: tuple[int, int] | None = None  # (constraint, body) of the pinch being held

    # --- placement ------------------------------------------------------------------------------
    def place(self, grasp_point: np.ndarray, hold: str | None = None) -> None:
        """Put the hand at a grasp point (after the scene's objects are built), closed, optionally holding.

        Collision filters between body ids outlive the bodies in PyBullet, and ids are reused, so
        every hand-object pair is set explicitly here (measured: a stale filter from an earlier
        episode let a poke pass through the object).
        """
        self.release()
        if self._pinch is not None:
            self._release_pinch()
        self._open = False
        self._set_collisions(True)
        c = self.world.client
        palm = np.asarray(grasp_point, float) - self.grasp_offset
        pb.resetBasePositionAndOrientation(self.body, palm.tolist(), [0, 0, 0, 1], physicsClientId=c)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        pb.changeConstraint(self._drive, jointChildPivot=palm.tolist(), jointChildFrameOrientation=[0, 0, 0, 1],
                            maxForce=DRIVE_FORCE, physicsClientId=c)
        if hold is not None:
            self.attach(hold)

    def reset(self) -> None:
        pass

    # --- the actor interface ----------------------------------------------------------------------
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Grasp point and orientation expressed as the Panda's tool frame would be, for parity."""
        pos, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.world.client)
        r = quat_to_matrix(orn)
        return np.asarray(pos) + r @ self.grasp_offset, matrix_to_quat(r @ TOOL_DOWN)

    def drive(self, pos: np.ndarray, rot: np.ndarray, vel: np.ndarray) -> None:
        """Drag the palm so the grasp point reaches ``pos`` with the tool orientation ``rot``."""
        r = np.asarray(rot) @ TOOL_DOWN.T
        palm = np.asarray(pos) - r @ self.grasp_offset
        pb.changeConstraint(self._drive, jointChildPivot=palm.tolist(), jointChildFrameOrientation=matrix_to_quat(r).tolist(),
                            maxForce=DRIVE_FORCE, physicsClientId=self.world.client)

    def set_opening(self, opening: float) -> None:
        """An open hand is spread around what it reaches for: its fingers pass objects by.

        The fingers do not articulate, so an open hand switches the fingers' collisions off (as
        the Panda's open pads, 8 cm apart, straddle the object); closed, they collide again.
        """
        is_open = opening >= 0.5
        if not is_open and self._open:
            self._close_on_nearby()  # take hold before the fingers become solid again
            if self.pinch and self.holding is None:
                self._pinch_nearby()
        if is_open and self._pinch is not None:
            self._release_pinch()
        if is_open != self._open:
            self._open = is_open
            # pairwise filters: PyBullet's group masks did not reliably reach every link (measured)
            self._set_collisions(self.holding is None and self._pinch is None)

    def update_grasp(self, opening: float) -> None:
        """Release when opened; take hold only at the moment of closing (see ``set_opening``), so
        a closed hand resting on an object does not pick it up."""
        if opening >= 0.5:
            self.release()

    def _close_on_nearby(self) -> None:
        """Take hold of the object whose centre is nearest the grasp point, within the fingers' reach.

        The nearest, not the first listed: a block inside a bin has both centres within reach
        (measured: the hand lifted the bin instead of the block in every attempt of task 148).
        """
        if self.holding is None:
            here, _ = self.pose()
            best, best_d = None, np.inf
            for name, spec in self.world.object_specs.items():
                if spec.fixed:
                    continue
                rel = self.world.object_pose(name)[:3] - here
                # within reach of the fingers: under the palm, between the fingertips' height and 4 cm below
                if np.linalg.norm(rel[:2]) < 0.03 and -0.04 < rel[2] < 0.02 and np.linalg.norm(rel) < best_d:
                    best, best_d = name, float(np.linalg.norm(rel))
            if best is not None:
                self.attach(best)

    def _pinch_nearby(self, reach: float = 0.012) -> None:
        """Pinch the movable link of an articulated object nearest the grasp point (within ``reach``).

        The fingers do not close, so the pinch is a point-to-point constraint at the grasp point: the
        pinched knob swivels between the fingertips, as a book's leaf turns about its hinge while a
        hand carries its knob along an arc (the robot's pads squeeze it physically).
        """
        c = self.world.client
        here, _ = self.pose()
        best = None
        for body in self.world.objects.values():
            for link in range(pb.getNumJoints(body, physicsClientId=c)):
                for pt in pb.getClosestPoints(body, self.body, reach, linkIndexA=link, physicsClientId=c):
                    d = float(np.linalg.norm(np.asarray(pt[5]) - here))
                    if d <= reach and (best is None or d < best[0]):
                        best = (d, body, link)
        if best is None:
            return
        _, body, link = best
        com_pos, com_orn = pb.getLinkState(body, link, physicsClientId=c)[:2]
        inv_pos, inv_orn = pb.invertTransform(com_pos, com_orn)
        pivot, _ = pb.multiplyTransforms(inv_pos, inv_orn, here.tolist(), [0, 0, 0, 1])
        cid = pb.createConstraint(self.body, -1, body, link, pb.JOINT_POINT2POINT, [0, 0, 0],
                                  self.grasp_offset.tolist(), pivot, physicsClientId=c)
        pb.changeConstraint(cid, maxForce=60.0, physicsClientId=c)
        self._pinch = (cid, body)
        self._set_collisions(False)

    def _release_pinch(self) -> None:
        pb.removeConstraint(self._pinch[0], physicsClientId=self.world.client)
        self._pinch = None
        self._set_collisions(self.holding is None)

    def attach(self, name: str) -> None:
        c = self.world.client
        body = self.world.objects[name]
        hpos, horn = pb.getBasePositionAndOrientation(self.body, physicsClientId=c)
        opos, oorn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_pos, inv_orn = pb.invertTransform(hpos, horn)
        rel_pos, rel_orn = pb.multiplyTransforms(inv_pos, inv_orn, opos, oorn)
        self._grasp = pb.createConstraint(self.body, -1, body, -1, pb.JOINT_FIXED, [0, 0, 0], rel_pos, [0, 0, 0],
                                          parentFrameOrientation=rel_orn, physicsClientId=c)
        pb.changeConstraint(self._grasp, maxForce=60.0, physicsClientId=c)
        self.holding = name
        self._set_collisions(False)

    def release(self) -> None:
        if self._grasp is not None:
            pb.removeConstraint(self._grasp, physicsClientId=self.world.client)
            self._grasp = None
            self.holding = None
            self._set_collisions(True)
        self.holding = None

    def _set_collisions(self, enable: bool) -> None:
        """While holding, the hand touches nothing (the held object does the work, and fingers that
        pass through a held cup must not stir its contents); otherwise palm always, fingers if closed.

        Every link of an articulated object is covered, not only its base (measured: the open hand's
        fingers pushed a book's leaf down while reaching for its knob).
        """
        c = self.world.client
        for body in self.world.objects.values():
            for obj_link in range(-1, pb.getNumJoints(body, physicsClientId=c)):
                for link in range(-1, self._n_links):
                    on = enable and (link == -1 or not self._open)
                    pb.setCollisionFilterPair(self.body, body, link, obj_link, int(on), physicsClientId=c)

    def touches(self, body: int) -> bool:
        if self._pinch is not None and self._pinch[1] == body:
            return True
        return bool(pb.getContactPoints(self.body, body, physicsClientId=self.world.client))

    def pads_touch(self, name: str) -> bool:
        return self.holding == name

    def health(self) -> str:
        _, ang = pb.getBaseVelocity(self.body, physicsClientId=self.world.client)
        return "physics blow-up: hand spinning" if np.linalg.norm(ang) > 50 else ""

    def remove(self) -> None:
        self.release()
        if self._pinch is not None:
            self._release_pinch()
        self._open = False
        self._set_collisions(True)  # leave no filter behind for the next body with these ids
        pb.removeConstraint(self._drive, physicsClientId=self.world.client)
        pb.removeBody(self.body, physicsClientId=self.world.client)


HAND_FINGERS = 5  # four fingers and a thumb: the hand's first links


def build_hand_body(client: int, style: HandStyle, dynamic: bool = True) -> tuple[int, np.ndarray, int]:
    """The hand's multibody: palm (base), four fingers and a thumb (colliding when ``dynamic``) and
    a sleeved forearm (visual only). Returns (body, grasp point in the palm frame, link count).

    ``dynamic=False`` builds a massless, collision-free copy that only shows up in renders
    (:class:`HandPainter`).
    """
    c = client
    s = style.scale
    skin = [*style.skin, 1.0]
    ph = [v * s for v in HandActor.PALM_HALF]
    L = HandActor.FINGER_LEN * s
    # grasp point: between the fingertips, 11 mm above their ends (as for the Panda's pads)
    grasp_offset = np.array([0.0, 0.0, -(ph[2] + L) + 0.011])
    finger_half = [0.008 * s, 0.0075 * s, L / 2]
    thumb_half = [0.009 * s, 0.009 * s, L * 0.42]
    links = []
    # fingers and thumb span x in [-14, 14] mm and y in [-30, 30] mm, like the closed pads
    for y in (-0.0225, -0.0075, 0.0075, 0.0225):
        links.append((finger_half, [0.005 * s, y * s, -(ph[2] + L / 2)]))
    links.append((thumb_half, [-0.005 * s, 0.0, -(ph[2] + thumb_half[2])]))
    col_ids, vis_ids, positions = [], [], []
    for half, pos in links:
        col_ids.append(pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c) if dynamic else -1)
        vis_ids.append(pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=skin, physicsClientId=c))
        positions.append(pos)
    # forearm in a sleeve, reaching back over the table (visual only)
    arm_len = 0.34 * s
    arm_dir = np.array([-0.75, 0.0, 0.66])
    arm_dir /= np.linalg.norm(arm_dir)
    arm_q = pb.getQuaternionFromEuler([0.0, -np.arccos(arm_dir[2]), 0.0])
    col_ids.append(-1)
    vis_ids.append(pb.createVisualShape(pb.GEOM_CYLINDER, radius=0.032 * s, length=arm_len,
                                        rgbaColor=[*style.sleeve, 1.0], visualFrameOrientation=arm_q,
                                        physicsClientId=c))
    positions.append(list(arm_dir * (arm_len / 2 + 0.02 * s)))
    n = len(col_ids)
    body = pb.createMultiBody(
        baseMass=0.6 if dynamic else 0.0,
        baseCollisionShapeIndex=pb.createCollisionShape(pb.GEOM_BOX, halfExtents=ph, physicsClientId=c) if dynamic else -1,
        baseVisualShapeIndex=pb.createVisualShape(pb.GEOM_BOX, halfExtents=ph, rgbaColor=skin, physicsClientId=c),
        basePosition=[0.5, 0.0, 0.4],
        linkMasses=[0.02 if dynamic else 0.0] * n, linkCollisionShapeIndices=col_ids, linkVisualShapeIndices=vis_ids,
        linkPositions=positions, linkOrientations=[[0, 0, 0, 1]] * n,
        linkInertialFramePositions=[[0, 0, 0]] * n, linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
        linkParentIndices=[0] * n, linkJointTypes=[pb.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n,
        physicsClientId=c,
    )
    return body, grasp_offset, n


class HandPainter:
    """Shows the demonstrator's hand in place of the Panda in every frame (``SimConfig.robot_look="hand"``).

    Why: the reward classifier learns from hand videos only, so a robot video is out of its
    training distribution, and near-miss robot motions can score like the task (see the stage-1
    benchmark). Painting the demonstrator's embodiment over the robot, as cross-painting does
    for real robots (e.g. Mirage, Chen et al. 2024), removes that gap: the robot keeps all its
    physics, its visuals become transparent (TinyRenderer skips alpha-0 shapes, which also makes a
    frame ~3x cheaper), and a collision-free hand is put at the gripper's grasp point before
    each frame. The hand keeps the default style; the demonstrations randomise theirs.
    """

    def __init__(self, world: World, style: HandStyle = HandStyle()):
        self.world = world
        world.draw_robot_invisible()
        self.body, self.grasp_offset, _ = build_hand_body(world.client, style, dynamic=False)

    def update(self) -> None:
        pos, quat, _, _ = self.world.ee_state()
        r = quat_to_matrix(quat) @ TOOL_DOWN.T
        palm = np.asarray(pos) - r @ self.grasp_offset
        pb.resetBasePositionAndOrientation(self.body, palm.tolist(), matrix_to_quat(r).tolist(),
                                           physicsClientId=self.world.client)
