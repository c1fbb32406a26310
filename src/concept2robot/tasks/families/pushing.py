"""Pushing, hitting, tipping and laying: a cube pushed off / onto a platform (95, 96), pulled onto a
mat (88), pushed to the table's edge or over it (98, 99), pushed or hit with a held stick
(101, 15), a tall bottle tipped or poked over (158, 57), a cube tumbled upside down (164) and a
held bottle laid down on its side (21).

The table's right edge (in the camera's view) is at y = +0.6 m.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ...sim.assets import bevelled_platform
from ...sim.world import TABLE_TOP_Z, ObjectSpec, SimConfig
from .. import predicates as P
from ..spec import HandDemo, KeyPose, Placement, Scene, Start, TaskSpec
from .common import contact_probe, on_table, on_top_of, release_step, still, top_z, touch_steps, up_cos
from .tabletop import CUBE, FINGER_BELOW, FINGER_HALF_Y, rest_z

_cfg = SimConfig()
TABLE_RIGHT_EDGE = _cfg.table_center_xy[1] + _cfg.table_half_extents[1]  # y of the table's right edge (0.6 m)

PLATFORM = ObjectSpec("platform", "box", (0.14, 0.14, 0.03), (0.3, 0.45, 0.75, 1.0), mass=1.0, friction=0.7)
# a low stage with bevelled edges (12 mm high, 10 x 10 cm top, 4 cm slopes): a pushed cube slides up onto it
MAT = dataclasses.replace(bevelled_platform("platform", top=(0.1, 0.1), height=0.012, bevel=0.05, mass=2.0, friction=0.6),
                          fixed=True)
SLIDER = dataclasses.replace(CUBE, friction=0.45)  # a smooth cube that slides up the bevel
ON_PLATFORM = {
    "platform": Placement(x=(0.47, 0.55), y=(-0.06, 0.02)),
    "cube": Placement(x=(-0.01, 0.01), y=(-0.02, 0.02), yaw=(-0.2, 0.2), relative_to="platform", lift=0.03),
}
BESIDE_MAT = {
    "platform": Placement(x=(0.47, 0.55), y=(0.0, 0.06)),
    "cube": Placement(x=(-0.01, 0.01), y=(-0.18, -0.16), yaw=(-0.2, 0.2), relative_to="platform"),
}


def _push_keys(c: np.ndarray, d: np.ndarray, half: float, distance: float, z: float | None = None,
               t=(0.2, 0.35, 0.68, 0.8)) -> list[KeyPose]:
    """Closed fingers behind the cube (opposite ``d``), then push ``distance`` along ``d``."""
    side = c - d * (half + FINGER_HALF_Y + 0.03)
    if z is not None:
        side[2] = z
    end = side + d * (distance + 0.03)
    return [KeyPose(t[0], side + [0, 0, 0.08], 0.0), KeyPose(t[1], side, 0.0),
            KeyPose(t[2], end, 0.0), KeyPose(t[3], end + [0, 0, 0.08], 0.0)]


def push_off_onto(task_id: int, template: str, off: bool, partner: int) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        c, b = s.pos("cube"), s.pos("platform")
        if off:  # along +y or -y, whichever edge is nearer
            d = np.array([0.0, 1.0 if c[1] >= b[1] else -1.0, 0.0])
            dist = s.half("platform")[1] + s.half("cube")[1] + 0.04 - abs(c[1] - b[1])
            return _push_keys(c, d, s.half("cube")[1], dist)
        d = np.array([0.0, np.sign(b[1] - c[1]), 0.0])
        dist = abs(b[1] - c[1])
        return _push_keys(c, d, s.half("cube")[1], dist, z=c[2] + 0.008)

    def success(r, s: Scene) -> bool:
        base = (P.touched(r, "cube") and not P.ever_held(r, "cube")
                and np.linalg.norm(P.displacement(r, "platform")) < 0.03)
        if off:
            c, b = r.positions("cube")[-1], r.positions("platform")[-1]
            clear = np.any(np.abs(c[:2] - b[:2]) > s.half("platform")[:2] + 0.005)
            return bool(base and c[2] < top_z(s, "platform", r) and clear and still(r, "cube"))
        return bool(base and on_top_of(r, s, "cube", "platform") and P.upright(r, "cube"))

    if off:
        text = ("the robot pushed the cube (never grasping it) from on top of the platform until it dropped off: it "
                "ends lower than the platform's top, its centre outside the platform; the platform stays put (< 3 cm)")
        objs, layout = (PLATFORM, CUBE), ON_PLATFORM
    else:
        text = ("the robot pushed the cube (never grasping it) from the table onto the flat mat: it ends upright, resting "
                "on the mat with its centre over it; the mat stays put (< 3 cm)")
        objs, layout = (MAT, SLIDER), BESIDE_MAT
    return TaskSpec(task_id, template, "push", objs, layout, Start("cube", (0, 0, 0.12), 0.0), script, success, text,
                    partner=partner)


def pull_onto(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        c, b = s.pos("cube"), s.pos("platform")
        lift = s.half("platform")[2] * 2 + 0.008
        mid = np.array([c[0], b[1] - np.sign(b[1] - c[1]) * (s.half("platform")[1] + s.half("cube")[1] + 0.01), c[2] + lift])
        end = np.array([b[0], b[1], c[2] + lift - 0.004])
        return [KeyPose(0.15, c + [0, 0, lift], 0.0), KeyPose(0.4, mid, 0.0), KeyPose(0.6, end, 0.0)]

    def success(r, s: Scene) -> bool:
        c, b = r.positions("cube")[-1], r.positions("platform")[-1]
        over = np.all(np.abs(c[:2] - b[:2]) < s.half("platform")[:2])
        bottom = c[2] - s.half("cube")[2]
        on = abs(bottom - top_z(s, "platform", r)) < 0.01
        return bool(P.held_at_end(r, "cube") and over and on and P.max_height_gain(r, "cube") < 0.03
                    and np.linalg.norm(P.displacement(r, "platform")) < 0.03)

    return TaskSpec(
        task_id, template, "pull", (MAT, CUBE), BESIDE_MAT, Start("cube", (0, 0, 0), 0.0, hold=True), script, success,
        "the held cube, dragged (never more than 3 cm above where it started), ends on the mat: its centre over the mat, "
        "its bottom within 1 cm of the mat's top, still held; the mat stays put",
    )


# --- to the table's edge, or over it (98, 99) -------------------------------------------------
EDGE_LAYOUT = {"cube": Placement(x=(0.4, 0.5), y=(0.4, 0.44), yaw=(-0.15, 0.15))}
ALMOST_MAX = 0.035  # "almost falls off": the cube's centre ends within this of the edge


def push_edge(task_id: int, template: str, falls: bool, partner: int) -> TaskSpec:
    d = np.array([0.0, 1.0, 0.0])

    def script(s: Scene) -> list[KeyPose]:
        c, h = s.pos("cube"), s.half("cube")[1]
        if falls:  # a quick shove: the cube slides on past the edge after the hand stops
            side = c - d * (h + FINGER_HALF_Y + 0.02)
            end = side.copy()
            end[1] = 0.55
            return [KeyPose(0.2, side + [0, 0, 0.08], 0.0), KeyPose(0.32, side, 0.0), KeyPose(0.48, end, 0.0),
                    KeyPose(0.62, end + [0, 0, 0.08], 0.0)]
        goal = TABLE_RIGHT_EDGE - 0.001  # the cube stops about 2 cm short of where the push aims
        return _push_keys(c, d, h, goal - c[1])

    def success(r, s: Scene) -> bool:
        base = P.touched(r, "cube") and not P.ever_held(r, "cube")
        c = r.positions("cube")[-1]
        if falls:
            return bool(base and c[2] < TABLE_TOP_Z - 0.05)
        return bool(base and on_table(r, s, "cube") and P.upright(r, "cube")
                    and 0.0 < TABLE_RIGHT_EDGE - c[1] < ALMOST_MAX)

    text = ("the robot pushed the cube (never grasping it) off the table: it ends more than 5 cm below the table top"
            if falls else
            f"the robot pushed the cube (never grasping it) to the table's right edge: it ends upright on the table with "
            f"its centre less than {ALMOST_MAX * 100:.1f} cm from the edge")
    return TaskSpec(task_id, template, "push", (CUBE,), EDGE_LAYOUT, Start("cube", (0, -0.05, 0.12), 0.0), script,
                    success, text, partner=partner)


# --- pushing or hitting with a held stick (101, 15) --------------------------------------------
STICK = ObjectSpec("stick", "box", (0.22, 0.022, 0.022), (0.45, 0.3, 0.15, 1.0), mass=0.15, friction=0.6)
TARGET = ObjectSpec("target", "box", (0.05, 0.05, 0.05), (0.85, 0.2, 0.15, 1.0), mass=0.2, friction=0.6)
STICK_LAYOUT = {
    "stick": Placement(x=(0.44, 0.48), y=(-0.08, 0.08), lift=0.015),
    "target": Placement(x=(0.21, 0.23), y=(-0.005, 0.005), yaw=(-0.15, 0.15), relative_to="stick"),
}
STICK_START = Start("stick", (-0.07, 0.0, 0.0), 0.0, hold=True)


def tool(task_id: int, template: str, hit: bool) -> TaskSpec:
    d = np.array([1.0, 0.0, 0.0])

    def script(s: Scene) -> list[KeyPose]:
        h = s.hand_start
        gap = s.pos("target")[0] - s.half("target")[0] - (s.pos("stick")[0] + s.half("stick")[0])
        if hit:  # swing in fast, strike, pull straight back
            return [KeyPose(0.25, h - d * 0.04, 0.0), KeyPose(0.42, h + d * (gap + 0.025), 0.0),
                    KeyPose(0.6, h - d * 0.03, 0.0)]
        return [KeyPose(0.2, h + d * (gap - 0.005), 0.0), KeyPose(0.7, h + d * (gap + 0.12), 0.0)]

    def success(r, s: Scene) -> bool:
        steps = touch_steps(r, "stick", "target")
        base = P.held_throughout(r, "stick") and not P.touched(r, "target")
        if hit:
            gap = np.linalg.norm(r.positions("stick") - r.positions("target"), axis=1)
            back = gap[-1] - gap.min() > 0.03
            return bool(base and 1 <= steps <= 4 and P.displacement(r, "target")[0] > 0.01 and back)
        return bool(base and steps >= 6 and P.displacement(r, "target")[0] > 0.08 and P.upright(r, "target"))

    text = ("the held stick strikes the cube briefly (1-4 steps of contact), it moves more than 1 cm away, and the stick "
            "pulls back 3+ cm; the hand itself never touches the cube" if hit else
            "the held stick stays in contact with the cube for 6+ steps and pushes it more than 8 cm towards the camera; "
            "the hand itself never touches the cube, which ends upright")
    return TaskSpec(task_id, template, "tool", (STICK, TARGET), STICK_LAYOUT, STICK_START, script, success, text,
                    probe=contact_probe((("stick", "target"),)))


# --- tipping / poking a bottle over (158, 57) ---------------------------------------------------
BOTTLE = ObjectSpec("bottle", "box", (0.04, 0.04, 0.14), (0.2, 0.6, 0.55, 1.0), mass=0.15, friction=0.7)
BOTTLE_SPOT = {"bottle": Placement(x=(0.45, 0.55), y=(-0.1, 0.05), yaw=(-0.2, 0.2))}


def fell_over(r, s: Scene, name: str) -> bool:
    """Lying on its side at the end: its long axis within 30 deg of horizontal, low, and at rest."""
    return bool(abs(up_cos(r, name)) < 0.5 and r.positions(name)[-1, 2] < s.half(name)[0] + 0.02 and still(r, name))


def topple(task_id: int, template: str, poke: bool) -> TaskSpec:
    d = np.array([0.0, 1.0, 0.0])

    def script(s: Scene) -> list[KeyPose]:
        b, h = s.pos("bottle"), s.half("bottle")
        z = b[2] + h[2] - 0.025
        side = np.array([b[0], b[1] - h[1] - FINGER_HALF_Y - 0.03, z])
        if poke:
            return [KeyPose(0.2, side + [0, 0, 0.06], 0.0), KeyPose(0.34, side, 0.0),
                    KeyPose(0.43, side + d * 0.065, 0.0), KeyPose(0.55, side - d * 0.01, 0.0),
                    KeyPose(0.7, side + [0, -0.02, 0.06], 0.0)]
        return [KeyPose(0.2, side + [0, 0, 0.06], 0.0), KeyPose(0.32, side, 0.0),
                KeyPose(0.7, side + d * 0.12, 0.0), KeyPose(0.82, side + d * 0.12 + [0, 0, 0.08], 0.0)]

    def demo_script(s: Scene) -> list[KeyPose]:
        # the stiff hand's quick push knocks the bottle away after 3-4 steps of contact (measured), so it
        # carries the pushed point slowly along its arc instead (``tip_keys``), 20 deg (past the balance
        # point, about 16 deg): the bottle falls the rest of the way by itself
        b, h = s.pos("bottle"), s.half("bottle")
        tip = tip_keys(b, h[1:], 2 * h[2] - 0.025, 0.3, 0.7, 20.0)
        first, last = np.asarray(tip[0].pos), np.asarray(tip[-1].pos)
        return [KeyPose(0.2, first + [0, -0.03, 0.06], 0.0), KeyPose(0.28, first + [0, -0.02, 0], 0.0), *tip,
                KeyPose(0.75, last + [0, -0.02, 0.08], 0.0)]

    def success(r, s: Scene) -> bool:
        steps = P.contact_steps(r, "bottle")
        base = not P.ever_held(r, "bottle") and fell_over(r, s, "bottle")
        if poke:
            return bool(base and 1 <= steps <= 4 and P.hand_retreated(r, "bottle"))
        return bool(base and steps >= 5)

    text = ("a brief poke (1-4 steps of contact) and the hand pulls back; the bottle ends lying on its side" if poke else
            "the hand pushes the standing bottle for 5+ steps of contact until it falls: it ends lying on its side")
    return TaskSpec(task_id, template, "topple", (BOTTLE,), BOTTLE_SPOT, Start("bottle", (0, 0, 0.13), 0.0), script,
                    success, text, demo=HandDemo() if poke else HandDemo(script=demo_script))


# --- turning a cube upside down by tumbling it (164) --------------------------------------------
DIE = ObjectSpec("die", "box", (0.05, 0.05, 0.05), (0.9, 0.9, 0.85, 1.0), mass=0.15, friction=1.5)


def upside_down(task_id: int, template: str) -> TaskSpec:
    d = np.array([0.0, 1.0, 0.0])

    def script(s: Scene) -> list[KeyPose]:
        # two tumbles: push the cube's upper half along +y until it rolls onto its side, lift the hand back
        # over, push again until it rolls onto its top; the second push starts where one roll (plus the
        # slide measured for this cube: 7 cm in all) has carried it
        c, h = s.pos("die"), s.half("die")
        side = np.array([c[0], c[1] - h[1] - FINGER_HALF_Y - 0.02, c[2] + 0.015])
        side2 = np.array([c[0], c[1] + 0.07 - h[1] - FINGER_HALF_Y - 0.025, c[2] + 0.025])
        up = [0, 0, 0.035]
        return [KeyPose(0.06, side + [0, 0, 0.04], 0.0), KeyPose(0.1, side, 0.0), KeyPose(0.3, side + d * 0.15, 0.0),
                KeyPose(0.36, side + d * 0.15 + up, 0.0), KeyPose(0.46, side2 + up, 0.0), KeyPose(0.56, side2, 0.0),
                KeyPose(0.84, side2 + d * 0.15, 0.0), KeyPose(0.96, side2 + d * 0.15 + [0, 0, 0.05], 0.0)]

    def demo_script(s: Scene) -> list[KeyPose]:
        # The stiff hand pushing straight along +y only slides the cube: friction on the pushed face holds
        # that face down (the arm's compliance lets it ride up). So the hand rolls the cube as a finger
        # would: it carries the cube's upper -y edge along that edge's arc about the far bottom edge, 70 deg
        # (past the balance point), twice; one roll moves the cube about 5.7 cm (5 cm + slide, measured).
        c, b = s.pos("die"), s.half("die")[2]
        keys: list[KeyPose] = []
        for i, (t0, t1) in enumerate(((0.12, 0.33), (0.53, 0.74))):
            roll = tumble_keys(c + [0, 0.057 * i, 0], b, t0, t1, 70.0)
            first, last = np.asarray(roll[0].pos), np.asarray(roll[-1].pos)
            keys += [KeyPose(t0 - 0.1 if i else 0.06, first + [0, -0.03, 0.04], 0.0), KeyPose(t0 - 0.04, first + [0, -0.02, 0], 0.0)]
            keys += roll + [KeyPose(t1 + 0.05, last + [0, -0.03, 0.04 if i == 0 else 0.05], 0.0)]
        return keys

    def success(r, s: Scene) -> bool:
        return bool(not P.ever_held(r, "die") and up_cos(r, "die") < -0.9 and on_table(r, s, "die"))

    return TaskSpec(task_id, template, "topple", (DIE,), {"die": Placement(x=(0.45, 0.55), y=(-0.15, 0.0))},
                    Start("die", (0, 0, 0.12), 0.0), script, success,
                    "the cube (never grasped) ends resting on the table upside down: its top face points down (within 25 deg)",
                    demo=HandDemo(script=demo_script, keep_shape=("die",)))


def tumble_keys(c: np.ndarray, b: float, t0: float, t1: float, degrees: float, n: int = 6) -> list[KeyPose]:
    """Key poses rolling a cube (centre ``c``, half size ``b``) over its +y bottom edge (see ``tip_keys``)."""
    return tip_keys(c, np.array([b, b]), 2 * b, t0, t1, degrees, n)


def tip_keys(c: np.ndarray, half: np.ndarray, height: float, t0: float, t1: float, degrees: float,
             n: int = 6) -> list[KeyPose]:
    """Key poses tipping a box (centre ``c``, half extents ``half`` = (y, z)) over its +y bottom edge.

    The fingers' face stays 2 mm behind the point of the box's -y face ``height`` above its bottom (5 mm
    of the fingers below that point) while the point turns ``degrees`` about the far bottom edge, between
    fractions ``t0`` and ``t1`` of the episode. Carried along its arc, the pushed face is not held down
    by the fingers' friction, which keeps a stiff straight push from tipping it (the hand's way).
    """
    pivot = np.array([c[1] + half[0], c[2] - half[1]])
    arm = np.array([-2 * half[0], height])
    keys = []
    for i in range(n + 1):
        a = np.radians(degrees * i / n)
        point = pivot + np.array([np.cos(a) * arm[0] + np.sin(a) * arm[1], -np.sin(a) * arm[0] + np.cos(a) * arm[1]])
        keys.append(KeyPose(t0 + (t1 - t0) * i / n, np.array([c[0], point[0] - FINGER_HALF_Y - 0.002,
                                                             point[1] + FINGER_BELOW - 0.005]), 0.0))
    return keys


# --- laying a held bottle down on its side (21) ------------------------------------------------
def lay_on_side(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        h = s.hand_start
        tilt = np.array([0.8, 0.0, 0.0])  # about the camera axis: the bottle leans sideways in the picture
        return [KeyPose(0.25, h + [0, 0, 0.03], 0.0, tilt * 0.7), KeyPose(0.42, h + [0, 0, 0.03], 0.6, tilt),
                KeyPose(0.6, h + [0, 0, 0.04], 1.0, tilt * 0.6), KeyPose(0.85, h + [0, 0, 0.12], 1.0, tilt * 0.12)]

    def success(r, s: Scene) -> bool:
        k = release_step(r, "bottle")
        if k is None:
            return False
        centre = r.positions("bottle")[k - 1, 2]
        return bool(fell_over(r, s, "bottle") and centre < rest_z(s, "bottle") + 0.04)

    return TaskSpec(
        task_id, template, "lay", (BOTTLE,), {"bottle": Placement(x=(0.45, 0.55), y=(-0.1, 0.1), lift=0.01)},
        Start("bottle", (0, 0, 0), 0.0, hold=True), script, success,
        "the held bottle is released low (its centre less than 4 cm above its upright resting height) and ends lying on "
        "its side on the table",
    )


TASKS = [
    push_off_onto(95, "Pushing something off of something", True, 96),
    push_off_onto(96, "Pushing something onto something", False, 95),
    pull_onto(88, "Pulling something onto something"),
    push_edge(98, "Pushing something so that it almost falls off but doesn't", False, 99),
    push_edge(99, "Pushing something so that it falls off the table", True, 98),
    tool(101, "Pushing something with something", False),
    tool(15, "Hitting something with something", True),
    topple(158, "Tipping something over", False),
    topple(57, "Poking something so that it falls over", True),
    lay_on_side(21, "Laying something on the table on its side, not upright"),
    upside_down(164, "Turning something upside down"),
]
