"""Families of single-object and two-object table-top tasks: push, pull, move, put, pick, hold, poke.

Directions are in the camera's view (the camera stands across the table looking at the robot):
left-to-right is +y, away from the camera is -x, "behind" an object is its -x side.
Each factory returns a TaskSpec; the concrete tasks are listed at the bottom as data.
"""
from __future__ import annotations

import numpy as np

from ...sim.world import TABLE_TOP_Z, ObjectSpec
from .. import predicates as P
from ..spec import HandDemo, KeyPose, Placement, Scene, Start, TaskSpec

RIGHT = np.array([0.0, 1.0, 0.0])  # left-to-right in the camera's view
AWAY = np.array([-1.0, 0.0, 0.0])  # away from the camera / "behind"
UP = np.array([0.0, 0.0, 1.0])
FINGER_HALF_X = 0.014  # closed fingers' half thickness along the hand's x axis
FINGER_HALF_Y = 0.03  # closed fingers' half width along the hand's y axis
FINGER_BELOW = 0.011  # finger tips below the grasp point

CUBE = ObjectSpec("cube", "box", (0.05, 0.05, 0.05), (0.85, 0.2, 0.15, 1.0), mass=0.2, friction=0.6)
BLOCK = ObjectSpec("block", "box", (0.045, 0.045, 0.045), (0.95, 0.75, 0.1, 1.0), mass=0.15, friction=0.7)
REFERENCE = ObjectSpec("reference", "box", (0.06, 0.06, 0.055), (0.15, 0.3, 0.85, 1.0), mass=0.6, friction=0.8)
PUCK = ObjectSpec("puck", "cylinder", (0.03, 0.05), (0.2, 0.7, 0.3, 1.0), mass=0.3, friction=0.7)

TABLE_SPOT = Placement(x=(0.45, 0.58), y=(-0.1, 0.1), yaw=(-0.2, 0.2))


def rest_z(scene: Scene, name: str) -> float:
    return TABLE_TOP_Z + scene.specs[name].half_height()


def _name(direction: np.ndarray) -> str:
    return {(0, 1, 0): "left to right", (0, -1, 0): "right to left"}.get(tuple(np.round(direction).astype(int)), "")


# --- pushing along the table (93, 94) -----------------------------------------------------------
def _push_start(d: np.ndarray) -> tuple[float, float, float]:
    """The hand starts low beside the cube, 3 cm off the face the push comes from, as the pulls start
    with the cube held: from 12 cm above the cube a push needs a detour (down beside it, then across)
    that neither a straight goal-only path nor smooth force noise found in 1000 episodes, with any
    reward (0 and 1 successes with the predicate itself as the reward)."""
    gap = CUBE.size[1] / 2 + FINGER_HALF_Y + 0.03
    return tuple(float(v) for v in -d * gap)


def push(task_id: int, template: str, direction: np.ndarray, partner: int) -> TaskSpec:
    d = np.asarray(direction, float)

    def script(s: Scene) -> list[KeyPose]:
        end = s.pos("cube") + d * 0.13
        return [KeyPose(0.55, end, 0.0), KeyPose(0.75, end + [0, 0, 0.08], 0.0)]

    def success(r, s: Scene) -> bool:
        disp = P.displacement(r, "cube")
        return (P.along(r, "cube", d) > 0.1 and P.in_cone(disp[:2], d[:2], 0.85) and P.touched(r, "cube")
                and not P.ever_held(r, "cube") and P.upright(r, "cube") and P.resting(r, "cube", rest_z(s, "cube")))

    return TaskSpec(
        task_id, template, "push", (CUBE,), {"cube": TABLE_SPOT}, Start("cube", _push_start(d), 0.0),
        script, success,
        f"the robot pushed the cube (never grasping it) more than 10 cm {_name(d)} (within 32 deg); it ends upright on the table",
        partner=partner,
        reference_success=lambda r, s: P.along(r, "cube", d) > 0.1,
        reference_text=f"the cube's y changed by more than 10 cm {_name(d)}",
    )


# --- pulling a held object along the table (86, 87) ------------------------------------------
def pull(task_id: int, template: str, direction: np.ndarray, partner: int, ref_distance: float) -> TaskSpec:
    """``ref_distance``: the reference predicate's threshold (5 cm for 86, 10 cm for 87)."""
    d = np.asarray(direction, float)

    def script(s: Scene) -> list[KeyPose]:
        return [KeyPose(0.6, s.pos("cube") + d * 0.17, 0.0)]

    def success(r, s: Scene) -> bool:
        disp = P.displacement(r, "cube")
        return (P.held_at_end(r, "cube") and P.along(r, "cube", d) > 0.1 and P.in_cone(disp[:2], d[:2], 0.85)
                and P.max_height_gain(r, "cube") < 0.03)

    return TaskSpec(
        task_id, template, "pull", (CUBE,), {"cube": TABLE_SPOT}, Start("cube", (0, 0, 0), 0.0, hold=True),
        script, success,
        f"the cube, held in the gripper, slid more than 10 cm {_name(d)} without lifting off the table (< 3 cm)",
        partner=partner,
        reference_success=lambda r, s: P.held_at_end(r, "cube") and P.along(r, "cube", d) > ref_distance,
        reference_text=f"the cube, held at the end, moved more than {ref_distance * 100:.0f} cm {_name(d)}",
    )


# --- moving a held object relative to another (40, 42) ---------------------------------------
REL_LAYOUT = {
    "reference": Placement(x=(0.47, 0.57), y=(-0.06, 0.04)),
    "block": Placement(x=(-0.03, 0.03), y=(0.19, 0.23), relative_to="reference", lift=0.01),
}


def _horizontal_gap(r, a: str, b: str) -> np.ndarray:
    pa, pb_ = r.positions(a), r.positions(b)
    return np.linalg.norm((pa - pb_)[:, :2], axis=1)


def move_relative(task_id: int, template: str, sign: int, partner: int) -> TaskSpec:
    """sign +1: away from the reference object; -1: closer to it."""

    def script(s: Scene) -> list[KeyPose]:
        a, b = s.pos("block"), s.pos("reference")
        u = (a - b) * [1, 1, 0]
        dist = np.linalg.norm(u)
        u /= dist
        target = a + u * 0.17 if sign > 0 else b + u * 0.09 + [0, 0, a[2] - b[2]]
        return [KeyPose(0.62, target, 0.0)]

    def success(r, s: Scene) -> bool:
        gap = _horizontal_gap(r, "block", "reference")
        change = (gap[-1] - gap[0]) * sign
        away = (r.positions("block")[0] - r.positions("reference")[0]) * [1, 1, 0]
        disp = P.displacement(r, "block")
        return (P.held_at_end(r, "block") and change > 0.1 and abs(disp[2]) < 0.05
                and P.in_cone(disp * [1, 1, 0], sign * away, 0.85)
                and np.linalg.norm(P.displacement(r, "reference")) < 0.03)

    def reference_success(r, s: Scene) -> bool:
        gap = np.linalg.norm(r.positions("block") - r.positions("reference"), axis=1)
        return (gap[-1] - gap[0]) * sign > 0.05

    word = "grows" if sign > 0 else "shrinks"
    return TaskSpec(
        task_id, template, "move-relative", (REFERENCE, BLOCK), REL_LAYOUT, Start("block", (0, 0, 0), 0.0, hold=True),
        script, success,
        f"the held block's horizontal distance to the blue box {word} by more than 10 cm, moving along the line between them (32 deg) at about the same height (< 5 cm), the box left in place",
        partner=partner, placeholders=("block", "reference"),
        reference_success=reference_success,
        reference_text=f"the block-to-box distance {word} by more than 5 cm",
    )


# --- putting a held object behind / in front of another (104, 105) ----------------------------
PUT_LAYOUT = {
    "reference": Placement(x=(0.48, 0.56), y=(-0.08, 0.0)),
    "block": Placement(x=(-0.02, 0.02), y=(0.16, 0.2), relative_to="reference", lift=0.1),
}


def put_relative(task_id: int, template: str, sign: int, partner: int) -> TaskSpec:
    """sign +1: behind (the far side from the camera, -x); -1: in front of (+x)."""
    d = AWAY * sign

    def script(s: Scene) -> list[KeyPose]:
        a, b = s.pos("block"), s.pos("reference")
        ha, hb = s.half("block"), s.half("reference")
        spot = np.array([b[0], b[1], 0.0]) + d * (hb[0] + ha[0] + 0.045)
        spot[2] = rest_z(s, "block") + 0.004
        above = spot + [0, 0, a[2] - spot[2]]
        return [KeyPose(0.38, above, 0.0), KeyPose(0.55, spot, 0.0), KeyPose(0.63, spot, 1.0),
                KeyPose(0.78, spot + [0, 0, 0.1], 1.0)]

    def beyond(r, s: Scene) -> float:
        """How far the block's final footprint clears the box's far (sign +1) / near face along x."""
        a, b = r.positions("block")[-1], r.positions("reference")[-1]
        ha, hb = s.half("block"), s.half("reference")
        return (b[0] - hb[0]) - (a[0] + ha[0]) if sign > 0 else (a[0] - ha[0]) - (b[0] + hb[0])

    def success(r, s: Scene) -> bool:
        a, b = r.positions("block")[-1], r.positions("reference")[-1]
        lateral = abs(a[1] - b[1]) < s.half("block")[1] + s.half("reference")[1]
        return (not P.held_at_end(r, "block") and beyond(r, s) > 0.0 and lateral
                and P.resting(r, "block", rest_z(s, "block")) and np.linalg.norm(P.displacement(r, "reference")) < 0.03)

    def reference_success(r, s: Scene) -> bool:
        return beyond(r, s) > 0.0 and P.resting(r, "block", rest_z(s, "block"))

    where = "beyond the far face (from the camera)" if sign > 0 else "beyond the near face"
    return TaskSpec(
        task_id, template, "put-relative", (REFERENCE, BLOCK), PUT_LAYOUT, Start("block", (0, 0, 0), 0.0, hold=True),
        script, success,
        f"the block was released and rests on the table entirely {where} of the blue box, overlapping it sideways",
        partner=partner, placeholders=("block", "reference"),
        reference_success=reference_success,
        reference_text=f"the block rests on the table entirely {where} of the blue box",
    )


# --- moving a held object in a direction (41, 44, 43, 45) ------------------------------------
AIR_SPOT = Placement(x=(0.48, 0.58), y=(-0.1, 0.1), lift=0.13)


def move_direction(task_id: int, template: str, direction: np.ndarray, distance: float, threshold: float,
                   partner: int, words: str) -> TaskSpec:
    d = np.asarray(direction, float)

    def script(s: Scene) -> list[KeyPose]:
        return [KeyPose(0.6, s.pos("cube") + d * distance, 0.0)]

    def success(r, s: Scene) -> bool:
        return (P.held_at_end(r, "cube") and P.along(r, "cube", d) > threshold
                and P.in_cone(P.displacement(r, "cube"), d, 0.85))

    return TaskSpec(
        task_id, template, "move-direction", (CUBE,), {"cube": AIR_SPOT}, Start("cube", (0, 0, 0), 0.0, hold=True),
        script, success,
        f"the held cube moved more than {threshold * 100:.0f} cm {words} (within 32 deg) and is still held",
        partner=partner,
    )


# --- picking, lifting, holding (47, 27, 16) ---------------------------------------------------
def pick_up(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        c = s.pos("cube")
        return [KeyPose(0.3, c, 1.0), KeyPose(0.42, c, 0.0), KeyPose(0.72, c + [0, 0, 0.15], 0.0)]

    def success(r, s: Scene) -> bool:
        return P.held_at_end(r, "cube") and P.displacement(r, "cube")[2] > 0.05

    return TaskSpec(
        task_id, template, "pick", (CUBE,), {"cube": TABLE_SPOT}, Start("cube", (0, 0, 0.1), 1.0),
        script, success, "the cube, resting on the table at the start, is grasped and more than 5 cm higher at the end",
    )


def lift_completely(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        return [KeyPose(0.6, s.pos("cube") + [0, 0, 0.18], 0.0)]

    def success(r, s: Scene) -> bool:
        disp = P.displacement(r, "cube")
        return (P.held_throughout(r, "cube") and disp[2] > 0.12 and P.in_cone(disp, UP, 0.85)
                and float(np.linalg.norm(disp[:2])) < 0.05)

    return TaskSpec(
        task_id, template, "pick", (CUBE,), {"cube": TABLE_SPOT}, Start("cube", (0, 0, 0), 0.0, hold=True),
        script, success, "the held cube is lifted more than 12 cm, straight up (32 deg, < 5 cm sideways), and never let go",
    )


def hold(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        return []

    def success(r, s: Scene) -> bool:
        p = r.positions("cube")
        return P.held_throughout(r, "cube") and float(np.linalg.norm(p - p[0], axis=1).max()) < 0.03

    return TaskSpec(
        task_id, template, "hold", (CUBE,), {"cube": AIR_SPOT}, Start("cube", (0, 0, 0), 0.0, hold=True),
        script, success, "the cube stays in the gripper the whole episode and never moves more than 3 cm",
    )


# --- poking, touching, pretending (100, 55, 56, 160, 69) -------------------------------------
POKE_START = Start("cube", (0.0, 0.0, 0.12), 0.0)


def _front(s: Scene, gap: float) -> np.ndarray:
    """Point on the camera side of the cube at mid-height, ``gap`` m from its face to the fingers."""
    c = s.pos("cube")
    return c + np.array([s.half("cube")[0] + FINGER_HALF_X + gap, 0.0, 0.0])


def _moved(r) -> float:
    return float(np.linalg.norm(P.displacement(r, "cube")[:2]))


def poke(task_id: int, template: str, kind: str) -> TaskSpec:
    """kind: push-slightly (100), poke-slightly (55), poke-lightly (56), touch (160), pretend (69)."""

    def script(s: Scene) -> list[KeyPose]:
        ready = _front(s, 0.05)
        above = ready + [0, 0, 0.08]
        if kind == "push-slightly":
            return [KeyPose(0.22, above, 0.0), KeyPose(0.36, ready, 0.0), KeyPose(0.66, _front(s, -0.03), 0.0),
                    KeyPose(0.78, _front(s, 0.03), 0.0)]
        if kind == "poke-slightly":
            return [KeyPose(0.22, above, 0.0), KeyPose(0.38, ready, 0.0), KeyPose(0.47, _front(s, -0.03), 0.0),
                    KeyPose(0.56, ready, 0.0), KeyPose(0.7, above, 0.0)]
        if kind == "poke-lightly":
            return [KeyPose(0.22, above, 0.0), KeyPose(0.38, _front(s, 0.02), 0.0),
                    KeyPose(0.46, _front(s, -0.004), 0.0), KeyPose(0.54, _front(s, 0.03), 0.0),
                    KeyPose(0.7, above, 0.0)]
        if kind == "touch":
            top = s.pos("cube") + [0, 0, s.half("cube")[2] + FINGER_BELOW]
            return [KeyPose(0.3, top + [0, 0, 0.05], 0.0), KeyPose(0.42, top - [0, 0, 0.003], 0.0),
                    KeyPose(0.66, top - [0, 0, 0.003], 0.0), KeyPose(0.8, top + [0, 0, 0.06], 0.0)]
        if kind == "pretend":
            return [KeyPose(0.22, above, 0.0), KeyPose(0.4, ready, 0.0), KeyPose(0.5, _front(s, 0.012), 0.0),
                    KeyPose(0.6, ready, 0.0), KeyPose(0.74, above, 0.0)]
        raise ValueError(kind)

    def demo_script(s: Scene) -> list[KeyPose]:
        # poke-slightly: the stiff hand's quick poke flung the cube more than 7 cm or touched it only between
        # two recorded steps (measured); the same 3 cm poke, done more slowly, moves it 2-4 cm
        ready = _front(s, 0.05)
        above = ready + [0, 0, 0.08]
        return [KeyPose(0.22, above, 0.0), KeyPose(0.38, ready, 0.0), KeyPose(0.55, _front(s, -0.03), 0.0),
                KeyPose(0.64, ready, 0.0), KeyPose(0.78, above, 0.0)]

    def success(r, s: Scene) -> bool:
        steps = P.contact_steps(r, "cube")
        moved = _moved(r)
        base = not P.ever_held(r, "cube") and P.upright(r, "cube")
        if kind == "push-slightly":
            return base and steps >= 6 and 0.015 <= moved <= 0.07
        if kind == "poke-slightly":
            return base and 1 <= steps <= 5 and 0.01 <= moved <= 0.07 and P.hand_retreated(r, "cube")
        if kind == "poke-lightly":
            return base and 1 <= steps <= 5 and moved < 0.008 and P.hand_retreated(r, "cube")
        if kind == "touch":
            return base and steps >= 8 and moved < 0.008
        gap = np.linalg.norm(r.ee_positions - r.positions("cube")[0], axis=1)
        k = int(gap.argmin())  # the closest approach: near the face, from the side (not from above)
        near = gap[k] < s.half("cube")[0] + FINGER_HALF_X + 0.04 and r.ee_positions[k, 2] < r.positions("cube")[0, 2] + 0.03
        return base and steps == 0 and near and moved < 0.005 and P.hand_retreated(r, "cube")

    text = {
        "push-slightly": "the hand stays in contact with the cube for 6+ steps and it slides 1.5-7 cm (never grasped)",
        "poke-slightly": "a brief contact (1-5 steps), the cube moves 1-7 cm, and the hand pulls back",
        "poke-lightly": "a brief contact (1-5 steps), the cube moves less than 8 mm, and the hand pulls back",
        "touch": "the hand rests on the cube for 8+ steps and the cube moves less than 8 mm",
        "pretend": "the hand comes from the side to within 4 cm of the cube's face and pulls back without touching it (moved < 5 mm)",
    }[kind]
    demo = HandDemo(script=demo_script) if kind == "poke-slightly" else HandDemo()
    return TaskSpec(task_id, template, "poke", (CUBE,), {"cube": TABLE_SPOT}, POKE_START, script, success, text,
                    demo=demo)


TASKS = [
    push(93, "Pushing something from left to right", RIGHT, 94),
    push(94, "Pushing something from right to left", -RIGHT, 93),
    pull(86, "Pulling something from left to right", RIGHT, 87, 0.05),
    pull(87, "Pulling something from right to left", -RIGHT, 86, 0.1),
    move_relative(40, "Moving something away from something", +1, 42),
    move_relative(42, "Moving something closer to something", -1, 40),
    put_relative(104, "Putting something behind something", +1, 105),
    put_relative(105, "Putting something in front of something", -1, 104),
    move_direction(41, "Moving something away from the camera", AWAY, 0.18, 0.1, 44, "away from the camera"),
    move_direction(44, "Moving something towards the camera", -AWAY, 0.18, 0.1, 41, "towards the camera"),
    move_direction(43, "Moving something down", -UP, 0.1, 0.07, 45, "down"),
    move_direction(45, "Moving something up", UP, 0.15, 0.1, 43, "up"),
    poke(100, "Pushing something so that it slightly moves", "push-slightly"),
    poke(55, "Poking something so it slightly moves", "poke-slightly"),
    poke(56, "Poking something so lightly that it doesn't or almost doesn't move", "poke-lightly"),
    poke(69, "Pretending to poke something", "pretend"),
    poke(160, "Touching (without moving) part of something", "touch"),
    pick_up(47, "Picking something up"),
    lift_completely(27, "Lifting something up completely without letting it drop down"),
    hold(16, "Holding something"),
]
