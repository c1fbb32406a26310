"""Handling things with other things: lifting or tilting a held board with a block on it (29, 156,
157), plugging a peg into a socket (49), wiping crumbs off a plate (173), pouring balls out of a
dish (62) or into a small cup until it overflows (60), scooping a marble up with a scoop whose lip
slides under it where it rests against a rail (123), throwing a block (151) or throwing it against
a wall (152), tossing a ball up out of a cup held by its handle and catching it (153) or letting it
fall (154), and sliding a brick in under a low bridge (118).
"""
from __future__ import annotations

import numpy as np
import pybullet as pb

from ...sim.assets import Box, compound, handled_cup, open_box, rail, socket
from ...sim.assets import scoop as scoop_asset
from ...sim.geometry import quat_to_matrix
from ...sim.world import TABLE_TOP_Z, ObjectSpec
from .. import predicates as P
from ..spec import HandDemo, KeyPose, Placement, Scene, Start, TaskSpec
from .common import contact_probe, on_table, release_step, touch_steps, up_cos_all

DT = 1.0 / 24.0  # seconds per control step

# --- a held board with a block on it (29, 156, 157) ---------------------------------------------
BOARD = ObjectSpec("board", "box", (0.22, 0.06, 0.012), (0.75, 0.6, 0.4, 1.0), mass=0.15, friction=0.6)
LOAD = ObjectSpec("load", "box", (0.04, 0.04, 0.04), (0.2, 0.5, 0.85, 1.0), mass=0.08, friction=0.6)
GRIP_X = 0.08  # the hand holds the board this far from its centre, towards the camera (+x)


def _board_layout(lift: float) -> dict:
    return {"board": Placement(x=(0.44, 0.5), y=(-0.08, 0.08), lift=lift),
            "load": Placement(x=(-0.05, -0.05), y=(0.0, 0.0), relative_to="board", lift=lift + 0.012)}


def load_on_board(r, s: Scene, k: int) -> bool:
    """The block sits on the board at step k: within its footprint (board frame, tilt ignored) and
    within 1.5 cm above its top face."""
    rel = load_in_board_frame(r, k)
    hb, ha = s.half("board"), s.half("load")
    return bool(abs(rel[0]) < hb[0] and abs(rel[1]) < hb[1] and abs(rel[2] - hb[2] - ha[2]) < 0.015)


def load_in_board_frame(r, k: int) -> np.ndarray:
    a, b = r.positions("load")[k], r.positions("board")[k]
    q = r.object_poses[k, r.index("board"), 3:]
    x, y, z, w = q
    m = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return m.T @ (a - b)


def tilt_deg(r, name: str) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(up_cos_all(r, name), -1, 1)))


def board_task(task_id: int, template: str, kind: str, partner: int | None = None) -> TaskSpec:
    """kind: 'lift' (29), 'tilt-stay' (156), 'tilt-off' (157)."""

    def script(s: Scene) -> list[KeyPose]:
        h = s.hand_start
        if kind == "lift":
            return [KeyPose(0.6, h + [0, 0, 0.14], 0.0)]
        tilt = np.array([0.0, -0.3 if kind == "tilt-stay" else -0.75, 0.0])  # the far end (block side) dips
        return [KeyPose(0.3, h + [0, 0, 0.03], 0.0, tilt), KeyPose(0.45, h + [0, 0, 0.03], 0.0, tilt),
                KeyPose(0.8, h + [0, 0, 0.03], 0.0, tilt * 0.1)]

    def success(r, s: Scene) -> bool:
        if not P.held_throughout(r, "board"):
            return False
        tilt = tilt_deg(r, "board")
        n = len(tilt)
        if kind == "lift":
            return bool(P.displacement(r, "board")[2] > 0.08 and P.displacement(r, "load")[2] > 0.07
                        and all(load_on_board(r, s, k) for k in range(n)))
        if kind == "tilt-stay":
            return bool(8.0 < tilt.max() < 30.0 and all(load_on_board(r, s, k) for k in range(n)))
        end = r.positions("load")[-1]
        off = [k for k in range(n) if not load_on_board(r, s, k)]
        if not off or end[2] > r.positions("board")[-1, 2] - 0.02:
            return False
        k = off[0]  # it left the board while the board was tilted, sliding off over the lowered (far) end
        return bool(tilt[k] > 8.0 and load_in_board_frame(r, k)[0] < -s.half("board")[0] + 0.02)

    text = {
        "lift": "the held board is raised more than 8 cm and the block on it more than 7 cm, the block staying on the "
                "board (within its footprint, within 1.5 cm of its top) the whole time",
        "tilt-stay": "the held board is tilted by 8-30 deg at its steepest and the block stays on it the whole episode",
        "tilt-off": "the held board is tilted and the block slides off its lowered far end: when the block first leaves "
                    "the board, the board is tilted more than 8 deg and the block is past (within 2 cm of) the far end; "
                    "at the end it is more than 2 cm below the board",
    }[kind]
    # the board stays a board in demonstrations (a random mesh or a disc of its width cannot carry the block)
    return TaskSpec(task_id, template, "board", (BOARD, LOAD), _board_layout(0.0 if kind == "lift" else 0.06),
                    Start("board", (GRIP_X, 0.0, 0.0), 0.0, hold=True), script, success, text, partner=partner,
                    demo=HandDemo(keep_shape=("board",)))


# --- plugging a peg into a socket (49) -------------------------------------------------------------
SOCKET = socket("socket", outer=(0.08, 0.08, 0.05), hole=0.03, depth=0.04, mass=0.6)
PLUG = ObjectSpec("plug", "box", (0.024, 0.024, 0.07), (0.9, 0.3, 0.2, 1.0), mass=0.05, friction=0.5)
PLUG_LAYOUT = {"socket": Placement(x=(0.48, 0.54), y=(-0.1, -0.02)),
               "plug": Placement(x=(-0.02, 0.02), y=(0.16, 0.19), relative_to="socket", lift=0.07)}
PLUG_GRIP = (0.0, 0.0, 0.02)
PLUG_DEPTH = 0.025


def plug_in(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        so, h = s.pos("socket"), s.hand_start
        top = so[2] + s.half("socket")[2]
        over = np.array([so[0], so[1], top + s.half("plug")[2] + 0.02]) + PLUG_GRIP
        inserted = np.array([so[0], so[1], top + s.half("plug")[2] - 0.033]) + PLUG_GRIP
        return [KeyPose(0.3, [over[0], over[1], max(h[2], over[2])], 0.0), KeyPose(0.4, over, 0.0),
                KeyPose(0.55, inserted, 0.0), KeyPose(0.8, inserted, 1.0), KeyPose(0.92, inserted + [0, 0, 0.06], 1.0)]

    def success(r, s: Scene) -> bool:
        a, b = r.positions("plug")[-1], r.positions("socket")[-1]
        top = b[2] + s.half("socket")[2]
        depth = top - (a[2] - s.half("plug")[2])
        return bool(np.linalg.norm(a[:2] - b[:2]) < 0.008 and depth > PLUG_DEPTH and up_cos_all(r, "plug")[-1] > 0.97
                    and np.linalg.norm(P.displacement(r, "socket")) < 0.02)

    return TaskSpec(task_id, template, "plug", (SOCKET, PLUG), PLUG_LAYOUT, Start("plug", PLUG_GRIP, 0.0, hold=True),
                    script, success,
                    f"the peg ends upright in the socket's hole: centred (< 8 mm) and more than {PLUG_DEPTH * 100:.1f} cm "
                    "below the socket's top; the socket stays put (< 2 cm)")


# --- wiping tokens off a plate (173) --------------------------------------------------------------
PLATE = ObjectSpec("plate", "box", (0.12, 0.16, 0.01), (0.9, 0.9, 0.92, 1.0), mass=0.6, friction=0.9)


def _token(i: int) -> ObjectSpec:
    return ObjectSpec(f"crumb{i}", "box", (0.022, 0.022, 0.014), (0.55, 0.35, 0.2, 1.0), mass=0.01, friction=0.5)


CRUMBS = (_token(0), _token(1))
WIPE_LAYOUT = {"plate": Placement(x=(0.46, 0.52), y=(-0.08, 0.04)),
               "crumb0": Placement(x=(-0.01, 0.01), y=(-0.03, -0.01), yaw=(-0.3, 0.3), relative_to="plate", lift=0.01),
               "crumb1": Placement(x=(-0.01, 0.01), y=(0.02, 0.04), yaw=(-0.3, 0.3), relative_to="plate", lift=0.01)}


def wipe(task_id: int, template: str) -> TaskSpec:
    def sweep(s: Scene, rot: np.ndarray | None) -> list[KeyPose]:
        p = s.pos("plate")
        z = TABLE_TOP_Z + 0.01 + 0.017  # fingertips 6 mm above the plate
        start = np.array([p[0], p[1] - s.half("plate")[1] + 0.02, z])
        end = np.array([p[0], p[1] + s.half("plate")[1] + 0.06, z])
        return [KeyPose(0.2, start + [0, 0, 0.05], 0.0, rot), KeyPose(0.3, start, 0.0, rot), KeyPose(0.7, end, 0.0, rot),
                KeyPose(0.82, end + [0, 0, 0.06], 0.0, rot)]

    def script(s: Scene) -> list[KeyPose]:
        return sweep(s, None)

    def demo_script(s: Scene) -> list[KeyPose]:
        # the hand sweeps with the side of its fingers (turned 90 deg about the vertical), 6 cm wide: led
        # with the fingers' 2.8 cm edge, a crumb slid past it and stayed on the plate (measured)
        return sweep(s, np.array([0.0, 0.0, np.pi / 2]))

    def success(r, s: Scene) -> bool:
        b = r.positions("plate")[-1]
        hb = s.half("plate")
        for c in ("crumb0", "crumb1"):
            a0, a = r.positions(c)[0], r.positions(c)[-1]
            was_on = np.all(np.abs(a0[:2] - r.positions("plate")[0, :2]) < hb[:2])
            off = np.any(np.abs(a[:2] - b[:2]) > hb[:2]) and a[2] < TABLE_TOP_Z + 2 * hb[2] + 0.004
            if not (was_on and off and not P.ever_held(r, c)):
                return False
        touched = P.touched(r, "crumb0") or P.touched(r, "crumb1")
        return bool(touched and np.linalg.norm(P.displacement(r, "plate")) < 0.03)

    return TaskSpec(task_id, template, "wipe", (PLATE,) + CRUMBS, WIPE_LAYOUT, Start("plate", (0, -0.06, 0.12), 0.0),
                    script, success,
                    "the hand sweeps both crumbs, which start on the plate, off it (the hand touches at least one; they "
                    "are never grasped): each ends beside the plate, no higher than its top; the plate stays put (< 3 cm)",
                    demo=HandDemo(script=demo_script, keep_shape=("plate",)))  # the path is laid out for this plate


# --- pouring balls out of a dish, scooping a ball up (62, 123) ------------------------------------
DISH = open_box("dish", (0.06, 0.06), 0.035, wall=0.005, floor=0.005, rgba=(0.3, 0.6, 0.8, 1.0), mass=0.12,
                open_side="+x")


def _pebble(i: int) -> ObjectSpec:
    return ObjectSpec(f"pebble{i}", "sphere", (0.011,), (0.95, 0.8, 0.1, 1.0), mass=0.01, friction=0.5,
                      rolling_friction=0.0005)


PEBBLES = tuple(_pebble(i) for i in range(3))  # 2.2 cm balls in a row in a 6 cm dish: larger ones jam (60's demos keep them)
POUR_LAYOUT = {"dish": Placement(x=(0.44, 0.5), y=(-0.08, 0.06), lift=0.06),
               **{f"pebble{i}": Placement(x=(-0.014, -0.014), y=(-0.018 + 0.018 * i, -0.018 + 0.018 * i),
                                          relative_to="dish", lift=0.065) for i in range(3)}}
DISH_GRIP = (-0.01, 0.0, 0.012)


def in_dish(r, s: Scene, ball: str, k: int = -1) -> bool:
    a, b = r.positions(ball)[k], r.positions("dish")[k]
    return bool(np.all(np.abs(a[:2] - b[:2]) < s.half("dish")[:2] + 0.003) and abs(a[2] - b[2]) < s.half("dish")[2] + 0.01)


def pour_keys(s: Scene, angle: float) -> list[KeyPose]:
    """Tilt the held dish by ``angle`` (rad) about y, its open side (+x, towards the camera) dipping, and back."""
    h = s.hand_start
    tilt = np.array([0.0, angle, 0.0])
    return [KeyPose(0.3, h + [0, 0, 0.04], 0.0, tilt), KeyPose(0.5, h + [0, 0, 0.04], 0.0, tilt),
            KeyPose(0.85, h + [0, 0, 0.04], 0.0, tilt * 0.1)]


def pour_out(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        return pour_keys(s, 0.8)

    def success(r, s: Scene) -> bool:
        d_end = r.positions("dish")[-1]

        def poured(ball: str) -> bool:  # out over the spout (+x side), landing near the dish, not flung
            p = r.positions(ball)[-1]
            return (not in_dish(r, s, ball) and p[2] < d_end[2] and p[0] > d_end[0]
                    and np.linalg.norm((p - d_end)[:2]) < 0.4)

        out = sum(poured(f"pebble{i}") for i in range(3))
        started = all(in_dish(r, s, f"pebble{i}", 0) for i in range(3))
        in_place = float(np.linalg.norm(P.displacement(r, "dish")[:2])) < 0.08  # a pour, not a throw
        return bool(started and out >= 2 and in_place and P.held_throughout(r, "dish")
                    and tilt_deg(r, "dish").max() > 12.0)

    return TaskSpec(task_id, template, "pour", (DISH,) + PEBBLES, POUR_LAYOUT, Start("dish", DISH_GRIP, 0.0, hold=True),
                    script, success,
                    "the held dish is tilted by more than 12 deg and at least 2 of the 3 balls in it leave it over its "
                    "spout (+x), landing lower than it and within 40 cm of it (they roll); the dish stays within 8 cm of where it was and is never let go",
                    demo=HandDemo(keep_shape=tuple(p.name for p in PEBBLES)))


CUPLET = open_box("cup", (0.03, 0.03), 0.03, wall=0.004, floor=0.004, rgba=(0.92, 0.92, 0.9, 1.0), mass=0.3)
OVERFLOW_LAYOUT = {"dish": POUR_LAYOUT["dish"],
                   "cup": Placement(x=(0.07, 0.07), y=(0.0, 0.0), relative_to="dish"),
                   **{k: v for k, v in POUR_LAYOUT.items() if k.startswith("pebble")}}


def in_cup(r, s: Scene, ball: str, k: int = -1) -> bool:
    """The ball's centre is within the cup's inner walls and below its rim."""
    a, c = r.positions(ball)[k], r.positions("cup")[k]
    inner = s.half("cup")[:2] - 0.004
    return bool(np.all(np.abs(a[:2] - c[:2]) < inner) and a[2] < c[2] + s.half("cup")[2])


def pour_over(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        return pour_keys(s, 0.8)

    def demo_script(s: Scene) -> list[KeyPose]:
        # the hand turns the dish as far as asked (46 deg) where the compliant arm reaches about 37: tilted
        # that far the balls shot past the cup (measured), so the hand is asked for 37 deg
        return pour_keys(s, 0.65)

    def success(r, s: Scene) -> bool:
        inside = [in_cup(r, s, f"pebble{i}") for i in range(3)]
        cups = r.positions("cup")

        def came_to_cup(name: str) -> bool:  # it fell at the cup: within 4 cm of its axis at some step
            return bool((np.linalg.norm(r.positions(name)[:, :2] - cups[:, :2], axis=1) < 0.04).any())

        spilled = [not inside[i] and not in_dish(r, s, f"pebble{i}") and r.positions(f"pebble{i}")[-1, 2] < 0.02
                   and came_to_cup(f"pebble{i}") for i in range(3)]
        started = all(in_dish(r, s, f"pebble{i}", 0) for i in range(3))
        return bool(started and any(inside) and any(spilled) and P.held_throughout(r, "dish")
                    and np.linalg.norm(P.displacement(r, "cup")) < 0.02)

    return TaskSpec(task_id, template, "pour", (DISH, CUPLET) + PEBBLES, OVERFLOW_LAYOUT,
                    Start("dish", DISH_GRIP, 0.0, hold=True), script, success,
                    "balls are poured from the held dish into the small cup (room for one ball) until it overflows: at "
                    "the end a ball is in the cup (below its rim) and another ball that came within 4 cm of the cup's "
                    "axis ends on the table outside it; the dish is never let go and the cup stays put (< 2 cm)",
                    demo=HandDemo(script=demo_script, keep_shape=tuple(p.name for p in PEBBLES)))


SCOOP = scoop_asset("scoop", inner=(0.07, 0.06), height=0.03, lip=0.025)
MARBLE = ObjectSpec("marble", "sphere", (0.014,), (0.95, 0.3, 0.2, 1.0), mass=0.02, friction=0.5, rolling_friction=0.0005)
RAIL = rail("rail", length=0.14, bar=(0.02, 0.025), clearance=0.0065)
SCOOP_LAYOUT = {"scoop": Placement(x=(0.52, 0.56), y=(-0.08, 0.06)),
                "marble": Placement(x=(-0.1, -0.09), y=(-0.004, 0.004), relative_to="scoop"),
                "rail": Placement(x=(-0.025, -0.025), y=(0.0, 0.0), relative_to="marble")}
SCOOP_GRIP = (0.02, 0.0, 0.01)


def scoop(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        # slide the lip under the marble, which rests against the rail (the lip passes under the rail), then
        # back off with the open side tipped up so the marble rolls in, and lift
        h, m, sc = s.hand_start, s.pos("marble"), s.pos("scoop")
        edge = sc[0] - s.half("scoop")[0]
        under = h + [m[0] - edge - 0.045, 0, 0.0]
        return [KeyPose(0.3, under, 0.0), KeyPose(0.35, under, 0.0, [0, 0.15, 0]),
                KeyPose(0.45, under + [0.035, 0, 0.004], 0.0, [0, 0.3, 0]),
                KeyPose(0.8, under + [0.04, 0, 0.09], 0.0, [0.0, 0.12, 0.0])]

    def success(r, s: Scene) -> bool:
        a = r.positions("marble")[-1]
        return bool(in_scoop(r, s, -1) and a[2] - s.half("marble")[0] > 0.05 and not P.touched(r, "marble")
                    and P.held_throughout(r, "scoop"))

    return TaskSpec(task_id, template, "scoop", (SCOOP, MARBLE, RAIL), SCOOP_LAYOUT,
                    Start("scoop", SCOOP_GRIP, 0.0, hold=True), script, success,
                    "the held scoop is slid under the marble and lifted: at the end the marble lies in the scoop more "
                    "than 5 cm above the table; the hand itself never touches the marble")


def in_scoop(r, s: Scene, k: int) -> bool:
    a, b = r.positions("marble")[k], r.positions("scoop")[k]
    return bool(np.all(np.abs(a[:2] - b[:2]) < s.half("scoop")[:2] + 0.003) and abs(a[2] - b[2]) < s.half("scoop")[2] + 0.01)


# --- throwing (151, 152) -----------------------------------------------------------------------------
PROJECTILE = ObjectSpec("block", "box", (0.035, 0.035, 0.035), (0.9, 0.45, 0.1, 1.0), mass=0.05, friction=0.6)
WALL = ObjectSpec("wall", "box", (0.04, 0.22, 0.2), (0.6, 0.6, 0.65, 1.0), mass=1.0, friction=0.8)
THROW_LAYOUT = {"block": Placement(x=(0.4, 0.44), y=(-0.12, -0.04), lift=0.1)}
THROW_AT_LAYOUT = {"block": Placement(x=(0.4, 0.44), y=(-0.06, 0.02), lift=0.1),
                   "wall": Placement(x=(0.32, 0.34), y=(-0.02, 0.02), relative_to="block")}
THROW_SPEED = 0.7  # m/s at release
THROW_RANGE = 0.2  # m from the release point to where it lands
THROW_HEIGHT = 0.04  # m: the block's bottom is at least this high when let go


def release_speed(r, name: str) -> float:
    k = release_step(r, name)
    if k is None or k < 2:
        return 0.0
    p = r.positions(name)
    return float(np.linalg.norm(p[k] - p[k - 1]) / DT)


def throw(task_id: int, template: str, at_wall: bool) -> TaskSpec:
    d = np.array([1.0, 0.0, 0.0])  # towards the camera
    swing = 0.24 if at_wall else 0.3  # the hand stops short of the wall

    def script(s: Scene) -> list[KeyPose]:
        h = s.hand_start
        return [KeyPose(0.2, h - d * 0.05, 0.0), KeyPose(0.3, h - d * 0.05, 0.0),
                KeyPose(0.55, h + d * swing + [0, 0, 0.06], 1.0), KeyPose(0.75, h + d * (swing - 0.08) + [0, 0, 0.08], 1.0)]

    def success(r, s: Scene) -> bool:
        k = release_step(r, "block")
        if k is None:
            return False
        p = r.positions("block")
        fast = release_speed(r, "block") > THROW_SPEED and p[k - 1, 2] - s.half("block")[2] > THROW_HEIGHT
        no_touch = not r.contact[k + 1:, r.index("block")].any()
        if at_wall:
            return bool(fast and no_touch and touch_steps(r, "block", "wall") >= 1 and not P.touched(r, "wall"))
        return bool(fast and no_touch and np.linalg.norm((p[-1] - p[k - 1])[:2]) > THROW_RANGE)

    if at_wall:
        text = (f"the held block is let go, more than {THROW_HEIGHT * 100:.0f} cm above the table, while moving faster "
                f"than {THROW_SPEED} m/s, then flies or slides into the "
                "grey wall (they touch) without the hand touching either again")
        objs, layout, probe = (PROJECTILE, WALL), THROW_AT_LAYOUT, contact_probe((("block", "wall"),))
    else:
        text = (f"the held block is let go, more than {THROW_HEIGHT * 100:.0f} cm above the table, while moving faster "
                f"than {THROW_SPEED} m/s and ends more than "
                f"{THROW_RANGE * 100:.0f} cm (horizontally) from where it was released, the hand never touching it again")
        objs, layout, probe = (PROJECTILE,), THROW_LAYOUT, None
    return TaskSpec(task_id, template, "throw", objs, layout, Start("block", (0, 0, 0), 0.0, hold=True), script, success,
                    text, probe=probe)


# --- tossing a ball up out of a held cup: catching it (153) or letting it fall (154) ---------------------
# The gripper cannot let go and close again fast enough to throw and catch (``README``, measured: 8+ control
# steps), so the robot holds a cup by its handle and tosses a ball up out of it: a rise at the arm's speed
# limit, a sharp reversal (the ball flies on up, touching nothing), and the cup comes back under the ball
# (153) or moves aside so it falls onto the table (154). The handle keeps the hand out of the ball's path.
CUP_HANDLE = 0.1  # m: the handle's length; the cup's centre is half of it along +x from the object's base frame
CUP_FLOOR = 0.004
TOSS_CUP = handled_cup("cup", inner=(0.06, 0.06), height=0.03, wall=0.004, floor=CUP_FLOOR,
                       handle=(CUP_HANDLE, 0.02, 0.012), rgba=(0.85, 0.35, 0.3, 1.0), mass=0.12, friction=0.6)
TOSS_BALL = ObjectSpec("ball", "sphere", (0.012,), (0.95, 0.85, 0.2, 1.0), mass=0.02, friction=0.5,
                       rolling_friction=0.002, spinning_friction=0.001)
TOSS_LIFT = 0.15  # m: the held cup starts this high above the table
TOSS_LAYOUT = {"cup": Placement(x=(0.5, 0.54), y=(-0.08, 0.06), lift=TOSS_LIFT),
               "ball": Placement(x=(CUP_HANDLE / 2, CUP_HANDLE / 2), y=(0.0, 0.0), relative_to="cup",
                                 lift=TOSS_LIFT + CUP_FLOOR)}
TOSS_GRIP = (-TOSS_CUP.extents[0] / 2 + 0.02, 0.0, TOSS_CUP.extents[2] / 2 - 0.006)  # the handle, 2 cm from its end
FLIGHT_STEPS = 4  # control steps in a row (10 physics steps each) at which the flying ball touches nothing
TOSS_RISE = 0.02  # m: the flying ball's bottom rises this far above the cup's rim (both at the same step)
TOSS_UP = 0.03  # m: ... and its centre this far above where it was when it last touched the cup
ON_TABLE = 0.005  # m: a ball whose bottom is this close to the table top lies on it
# the cup's vertical speed (m/s) at control steps (knots, linear between them): a short dip, a rise to the
# arm's 1 m/s limit, a reversal within one step (the ball flies on, about 5 cm up), down at 1 m/s and a
# slowing catch about 10 cm below the top, the cup meeting the falling ball while still going down
TOSS_KNOTS = ((0, 0.0), (3, 0.0), (5, -0.4), (7, 0.0), (10.5, 1.0), (12, 1.0), (13, -1.0), (15, -1.0), (18, 0.0))
ASIDE = 0.09  # m: to let the ball fall, the cup moves this far sideways (+y) while the ball flies


def ball_in_cup_frame(r, s: Scene, k: int) -> np.ndarray:
    """The ball's centre at step k in the cup's frame, from the centre of the cup's inner floor."""
    m = quat_to_matrix(r.object_poses[k, r.index("cup"), 3:])
    rel = m.T @ (r.positions("ball")[k] - r.positions("cup")[k])
    return rel - np.array([CUP_HANDLE / 2, 0.0, CUP_FLOOR - s.half("cup")[2]])


def rim_height(s: Scene) -> float:
    """The cup's rim above its inner floor."""
    return float(2 * s.half("cup")[2] - CUP_FLOOR)


def ball_in_toss_cup(r, s: Scene, k: int) -> bool:
    """The ball lies in the cup at step k: its centre within the inner walls, below the rim."""
    rel = ball_in_cup_frame(r, s, k)
    inner = s.half("cup")[1] - 0.004
    return bool(abs(rel[0]) < inner and abs(rel[1]) < inner and rel[2] < rim_height(s))


def flight(r) -> tuple[int, int] | None:
    """(first, last) step of the longest run of steps (after the first) at which the ball touches nothing."""
    free = np.asarray(r.extras["free:ball"]) > 0.5
    best, start = None, None
    for k in range(1, len(free) + 1):
        f = k < len(free) and free[k]
        if f and start is None:
            start = k
        elif not f and start is not None:
            if best is None or k - start > best[1] - best[0] + 1:
                best = (start, k - 1)
            start = None
    return best


def tossed(r, s: Scene) -> bool:
    """The ball flew up out of the cup: it left the cup (touching it at the step before) and then touched
    nothing for FLIGHT_STEPS+ steps, during which its bottom rose more than TOSS_RISE above the rim and its
    centre more than TOSS_UP above where it left."""
    run = flight(r)
    if run is None or run[1] - run[0] + 1 < FLIGHT_STEPS or np.asarray(r.extras["cup:ball"])[run[0] - 1] < 0.5:
        return False
    k0, k1 = run
    radius = s.half("ball")[2]
    above_rim = max(ball_in_cup_frame(r, s, k)[2] for k in range(k0, k1 + 1)) - radius - rim_height(s)
    rise = r.positions("ball")[k0:k1 + 1, 2].max() - r.positions("ball")[k0 - 1, 2]
    return bool(above_rim > TOSS_RISE and rise > TOSS_UP)


def ball_probe(world) -> dict:
    """Per step: the ball touches nothing at all (free), touches the cup, touches the table or the floor."""
    ball = world.objects["ball"]
    hits = pb.getContactPoints(bodyA=ball, physicsClientId=world.client)
    return {"free:ball": 0.0 if hits else 1.0,
            "cup:ball": 1.0 if any(h[2] == world.objects["cup"] for h in hits) else 0.0,
            "table:ball": 1.0 if any(h[2] in (world.table, world.floor) for h in hits) else 0.0}


def toss_keys(s: Scene, aside: float = 0.0, knots=TOSS_KNOTS, aside_steps: tuple[float, float] = (12, 17)) -> list[KeyPose]:
    """One key pose per control step: the cup's vertical speed follows ``knots``; ``aside`` > 0 moves it
    that far along +y between ``aside_steps`` (while the ball flies), out from under it."""
    steps = 49
    t = np.arange(steps + 1)
    v = np.interp(t, [k for k, _ in knots], [u for _, u in knots])
    z = np.cumsum((v[:-1] + v[1:]) / 2 * DT)
    a = np.clip((t[1:] - aside_steps[0]) / (aside_steps[1] - aside_steps[0]), 0.0, 1.0)
    y = aside * (10 * a**3 - 15 * a**4 + 6 * a**5)
    return [KeyPose((i + 1) / steps, s.hand_start + [0.0, y[i], z[i]], 0.0) for i in range(steps)]


def toss(task_id: int, template: str, catch: bool, partner: int) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        return toss_keys(s, 0.0 if catch else ASIDE)

    def success(r, s: Scene) -> bool:
        if not (ball_in_toss_cup(r, s, 0) and P.held_throughout(r, "cup") and not P.touched(r, "ball")
                and tossed(r, s)):
            return False
        if catch:
            return bool(ball_in_toss_cup(r, s, -1) and not (np.asarray(r.extras["table:ball"]) > 0.5).any())
        k0 = flight(r)[0]
        on_table = r.positions("ball")[-1, 2] - s.half("ball")[2] < TABLE_TOP_Z + ON_TABLE
        return bool(on_table and not (np.asarray(r.extras["cup:ball"])[k0:] > 0.5).any())

    flew = (f"the ball in the held cup is tossed up out of it: it then touches nothing for {FLIGHT_STEPS}+ steps in a "
            f"row ({FLIGHT_STEPS * 10} physics steps), its bottom rising more than {TOSS_RISE * 100:.0f} cm above the "
            f"cup's rim and its centre more than {TOSS_UP * 100:.0f} cm above where it left the cup")
    if catch:
        text = (f"{flew}; it is caught: it ends in the cup (within its walls, below the rim) and never touches the "
                "table; the hand never touches it and the cup is held throughout")
    else:
        text = (f"{flew}; it is let fall: from then on it never touches the cup and it ends on the table (its bottom "
                f"within {ON_TABLE * 1000:.0f} mm of it); the hand never touches it and the cup is held throughout")
    # the toss works at one speed (the arm's limit): demonstrations vary when it starts, not how fast it is
    return TaskSpec(task_id, template, "toss", (TOSS_CUP, TOSS_BALL), TOSS_LAYOUT, Start("cup", TOSS_GRIP, 0.0, hold=True),
                    script, success, text, partner=partner, probe=ball_probe, demo=HandDemo(timing="shift"))


# --- putting something underneath a low bridge (118) -------------------------------------------------
def _bridge() -> ObjectSpec:
    """A low bridge: a 10 x 18 cm plate 5 cm above the table on two end walls (open towards +-x)."""
    rgba = (0.55, 0.4, 0.3, 1.0)
    h, t, leg = 0.06, 0.01, 0.02
    return compound("bridge", [Box((0.1, 0.18, t), (0, 0, h / 2 - t / 2), rgba=rgba),
                               Box((0.1, leg, h - t), (0, -(0.18 - leg) / 2, -t / 2), rgba=rgba),
                               Box((0.1, leg, h - t), (0, (0.18 - leg) / 2, -t / 2), rgba=rgba)], 0.5, (0.1, 0.18, h))


BRIDGE = _bridge()
BRICK = ObjectSpec("brick", "box", (0.08, 0.035, 0.03), (0.9, 0.4, 0.2, 1.0), mass=0.08, friction=0.6)
BRICK_GRIP = (0.027, 0.0, 0.0)  # the hand holds the brick by its camera-side end
UNDER_LAYOUT = {"bridge": Placement(x=(0.46, 0.5), y=(-0.08, 0.04)),
                "brick": Placement(x=(0.13, 0.15), y=(-0.01, 0.01), relative_to="bridge", lift=0.03)}


def under(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        b = s.pos("bridge")
        edge = b[0] + s.half("bridge")[0]
        z = TABLE_TOP_Z + s.half("brick")[2] + 0.004
        inside = np.array([edge + 0.014 + 0.004, b[1], z])  # the fingers stop just outside the plate's edge
        outside = np.array([inside[0] + 0.06, b[1], z])
        return [KeyPose(0.25, outside, 0.0), KeyPose(0.45, inside, 0.0), KeyPose(0.75, inside, 1.0),
                KeyPose(0.9, inside + [0.04, 0, 0.06], 1.0)]

    def success(r, s: Scene) -> bool:
        k = release_step(r, "brick")
        if k is None:
            return False
        a, b = r.positions("brick")[-1], r.positions("bridge")[-1]
        low = r.positions("brick")[k - 1, 2] - s.half("brick")[2] < 0.02
        centre_under = np.all(np.abs(a[:2] - b[:2]) < s.half("bridge")[:2] - [0.0, 0.02])
        return bool(low and centre_under and on_table(r, s, "brick") and np.linalg.norm(P.displacement(r, "bridge")) < 0.02)

    return TaskSpec(task_id, template, "under", (BRIDGE, BRICK), UNDER_LAYOUT, Start("brick", BRICK_GRIP, 0.0, hold=True),
                    script, success,
                    "the held brick is slid in low and released (bottom < 2 cm above the table) so it ends resting on the "
                    "table with its centre under the bridge's plate; the bridge stays put (< 2 cm)")


TASKS = [
    under(118, "Putting something underneath something"),
    board_task(29, "Lifting something with something on it", "lift"),
    board_task(156, "Tilting something with something on it slightly so it doesn't fall down", "tilt-stay", partner=157),
    board_task(157, "Tilting something with something on it until it falls off", "tilt-off", partner=156),
    plug_in(49, "Plugging something into something"),
    wipe(173, "Wiping something off of something"),
    pour_out(62, "Pouring something out of something"),
    pour_over(60, "Pouring something into something until it overflows"),
    scoop(123, "Scooping something up with something"),
    throw(151, "Throwing something", False),
    throw(152, "Throwing something against something", True),
    toss(153, "Throwing something in the air and catching it", True, partner=154),
    toss(154, "Throwing something in the air and letting it fall", False, partner=153),
]