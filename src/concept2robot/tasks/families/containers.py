"""Containers and covers: dropping / putting a block into a bin (10, 106), failing to fit it into a
narrow cup (13), taking it out of a bin (148), pulling a bar out of a cup (89), showing that a cup
is empty or has something inside (129, 130), covering and uncovering a cube with an upturned
cup (6, 171).
"""
from __future__ import annotations

import numpy as np

from ...sim.assets import open_box
from ...sim.world import TABLE_TOP_Z, ObjectSpec
from .. import predicates as P
from ..spec import KeyPose, Placement, Scene, Start, TaskSpec
from .common import bottom_at_release, on_table, release_step, still
from .tabletop import BLOCK

WALL = 0.006
BIN = open_box("bin", (0.12, 0.12), 0.05, wall=WALL, floor=WALL, rgba=(0.3, 0.55, 0.85, 1.0), mass=0.3)
NARROW = open_box("cup", (0.034, 0.034), 0.08, wall=WALL, floor=WALL, rgba=(0.25, 0.65, 0.45, 1.0), mass=0.25)
INTO_LAYOUT = {
    "bin": Placement(x=(0.48, 0.56), y=(-0.1, -0.03)),
    "block": Placement(x=(-0.02, 0.02), y=(0.2, 0.23), relative_to="bin", lift=0.1),
}
NARROW_LAYOUT = {
    "cup": Placement(x=(0.48, 0.56), y=(-0.1, -0.03)),
    "block": Placement(x=(-0.02, 0.02), y=(0.17, 0.2), relative_to="cup", lift=0.12),
}
HOLD = Start("block", (0, 0, 0), 0.0, hold=True)


def rim_z(r, s: Scene, name: str, k: int = -1) -> float:
    return float(r.positions(name)[k, 2] + s.half(name)[2])


def inside(r, s: Scene, obj: str, box: str, k: int = -1, margin: float = 0.0) -> bool:
    """The object's centre is within the container's inner walls and its bottom below the rim."""
    a, b = r.positions(obj)[k], r.positions(box)[k]
    inner = s.half(box)[:2] - WALL
    bottom = a[2] - s.half(obj)[2]
    return bool(np.all(np.abs(a[:2] - b[:2]) < inner - margin) and bottom < rim_z(r, s, box, k) - 0.005)


def into(task_id: int, template: str, drop: bool, partner: int | None = None) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        a, b = s.pos("block"), s.pos("bin")
        floor = b[2] - s.half("bin")[2] + WALL
        rim = b[2] + s.half("bin")[2]
        z = (floor + s.half("block")[2] + 0.1) if drop else (rim + s.half("block")[2] - 0.018)
        hi = max(a[2], z, b[2] + s.half("bin")[2] + s.half("block")[2] + 0.02)
        return [KeyPose(0.3, [b[0], b[1], hi], 0.0), KeyPose(0.42, [b[0], b[1], z], 0.0),
                KeyPose(0.72, [b[0], b[1], z], 1.0), KeyPose(0.88, [b[0], b[1], max(z, hi) + 0.04], 1.0)]

    def success(r, s: Scene) -> bool:
        k = release_step(r, "block")
        if k is None:
            return False
        bottom = bottom_at_release(r, s, "block")
        rim = rim_z(r, s, "bin", k - 1)
        released_ok = bottom > rim + 0.02 if drop else bottom < rim - 0.01
        return bool(released_ok and inside(r, s, "block", "bin") and still(r, "block")
                    and np.linalg.norm(P.displacement(r, "bin")) < 0.03)

    how = "released more than 2 cm above the bin's rim" if drop else "lowered into the bin (its bottom below the rim) and released"
    return TaskSpec(task_id, template, "containers", (BIN, BLOCK), INTO_LAYOUT, HOLD, script, success,
                    f"the block, {how}, ends at rest inside the bin (centre within its walls, below the rim); "
                    "the bin stays put (< 3 cm)", partner=partner)


def does_not_fit(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        b = s.pos("cup")
        rim = b[2] + s.half("cup")[2]
        over = [b[0], b[1], rim + s.half("block")[2] + 0.03]
        press = [b[0], b[1], rim + s.half("block")[2] - 0.004]
        return [KeyPose(0.35, over, 0.0), KeyPose(0.5, press, 0.0), KeyPose(0.62, press, 0.0),
                KeyPose(0.8, [b[0], b[1], rim + s.half("block")[2] + 0.012], 0.0)]

    def success(r, s: Scene) -> bool:
        a, b = r.positions("block"), r.positions("cup")
        bottom = a[:, 2] - s.half("block")[2]
        rim = b[:, 2] + s.half("cup")[2]
        over = np.linalg.norm(a[:, :2] - b[:, :2], axis=1) < 0.015
        at_rim = over & (bottom - rim < 0.01)
        never_in = np.all(bottom > rim - 0.012)
        end_near = over[-1] and bottom[-1] - rim[-1] < 0.03
        return bool(P.held_throughout(r, "block") and at_rim.any() and never_in and end_near
                    and np.linalg.norm(P.displacement(r, "cup")) < 0.03)

    return TaskSpec(
        task_id, template, "containers", (NARROW, BLOCK), NARROW_LAYOUT, HOLD, script, success,
        "the held block (4.5 cm) is brought onto the narrow cup's 3.4 cm opening: centred over it (< 1.5 cm) with its "
        "bottom within 1 cm of the rim at some step, never sinking in (< 1.2 cm below the rim), still held and within "
        "3 cm above the rim at the end; the cup stays put",
        placeholders=("block", "cup", "block"),  # "... because [the block] does not fit"
    )


# --- taking a block out of a bin, pulling a bar out of a cup (148, 89) ---------------------------
IN_BIN = {
    "bin": Placement(x=(0.48, 0.56), y=(-0.08, 0.0)),
    "block": Placement(x=(-0.01, 0.01), y=(-0.01, 0.01), relative_to="bin", lift=WALL),
}


def take_out(task_id: int, template: str, partner: int | None = None) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        a, b = s.pos("block"), s.pos("bin")
        rim = b[2] + s.half("bin")[2]
        up = a + [0, 0, rim - a[2] + s.half("block")[2] + 0.03]
        spot = np.array([b[0], b[1] + s.half("bin")[1] + s.half("block")[1] + 0.05, s.half("block")[2] + 0.004])
        out = [spot[0], spot[1], up[2]]
        return [KeyPose(0.18, a, 0.75), KeyPose(0.42, a, 0.0), KeyPose(0.56, up, 0.0), KeyPose(0.72, out, 0.0)]

    def success(r, s: Scene) -> bool:
        b = r.positions("bin")[-1]
        a = r.positions("block")[-1]
        outside = np.any(np.abs(a[:2] - b[:2]) > s.half("bin")[:2] + s.half("block")[:2] * 0.5)
        above = a[2] - s.half("block")[2] > rim_z(r, s, "bin") + 0.01
        return bool(inside(r, s, "block", "bin", 0) and P.held_at_end(r, "block") and above
                    and outside and np.linalg.norm(P.displacement(r, "bin")) < 0.03)

    return TaskSpec(
        task_id, template, "containers", (BIN, BLOCK), IN_BIN, Start("block", (0, 0, 0.11), 0.75), script, success,
        "the block, inside the bin at the start, is grasped and lifted out: at the end it is held above the rim (> 1 cm) "
        "with its centre beyond the bin's side; the bin stays put (< 3 cm)", partner=partner,
    )


BAR = ObjectSpec("bar", "box", (0.036, 0.036, 0.12), (0.9, 0.5, 0.1, 1.0), mass=0.1, friction=0.5)
CUP = open_box("cup", (0.046, 0.046), 0.08, wall=WALL, floor=WALL, rgba=(0.25, 0.65, 0.45, 1.0), mass=0.3)
BAR_IN_CUP = {
    "cup": Placement(x=(0.48, 0.56), y=(-0.08, 0.06)),
    "bar": Placement(x=(-0.002, 0.002), y=(-0.002, 0.002), relative_to="cup", lift=WALL + 0.001),
}


def pull_out(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        return [KeyPose(0.6, s.hand_start + [0, 0, 0.1], 0.0)]

    def success(r, s: Scene) -> bool:
        a = r.positions("bar")
        start_in = a[0, 2] - s.half("bar")[2] < rim_z(r, s, "cup", 0)
        out = a[-1, 2] - s.half("bar")[2] > rim_z(r, s, "cup") + 0.005
        return bool(start_in and out and P.held_throughout(r, "bar") and np.linalg.norm(P.displacement(r, "cup")) < 0.02)

    return TaskSpec(
        task_id, template, "containers", (CUP, BAR), BAR_IN_CUP,
        Start("bar", (0, 0, 0.04), 0.0, hold=True), script, success,
        "the held bar, standing in the cup at the start, is drawn out until its bottom is above the rim, never let go; "
        "the cup stays on the table (< 2 cm)",
    )


# --- showing a cup empty / with something inside (129, 130) -----------------------------------
SHOW_CUP = open_box("cup", (0.05, 0.05), 0.07, wall=WALL, floor=WALL, rgba=(0.3, 0.55, 0.85, 1.0), mass=0.2)
BALL = ObjectSpec("ball", "sphere", (0.017,), (0.95, 0.8, 0.1, 1.0), mass=0.03, friction=0.8, rolling_friction=0.001)
SHOW_ALONE = {"cup": Placement(x=(0.45, 0.53), y=(-0.1, 0.08))}
SHOW_WITH = {"cup": Placement(x=(0.45, 0.53), y=(-0.1, 0.08)),
             "ball": Placement(x=(0.0, 0.0), y=(0.0, 0.0), relative_to="cup", lift=WALL + 0.001)}
TILT_MIN = 0.3  # sin of 17.5 deg: the opening faces the camera this much at some step


def show(task_id: int, template: str, full: bool, partner: int | None = None) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        h = s.hand_start
        tilt = np.array([0.0, 0.6, 0.0])  # about +y: the cup's opening turns towards the camera (+x)
        up = h + [0.04, 0, 0.12]
        return [KeyPose(0.3, up, 0.0, tilt * 0.8), KeyPose(0.45, up, 0.0, tilt), KeyPose(0.7, up, 0.0, tilt * 0.3),
                KeyPose(0.9, up, 0.0, tilt * 0.1)]

    def success(r, s: Scene) -> bool:
        q = r.object_poses[:, r.index("cup"), 3:]
        x, y, z, w = q.T
        axis_x = 2 * (x * z + w * y)  # world x component of the cup's z axis
        lifted = r.positions("cup")[:, 2] - r.positions("cup")[0, 2] > 0.05
        shown = (lifted & (axis_x > TILT_MIN)).any()
        base = P.held_throughout(r, "cup") and shown
        if full:
            return bool(base and all(inside(r, s, "ball", "cup", k) for k in range(len(q))))
        return bool(base)

    what = ("with the ball inside it the whole time" if full else "(nothing in it)")
    return TaskSpec(
        task_id, template, "containers", (SHOW_CUP, BALL) if full else (SHOW_CUP,), SHOW_WITH if full else SHOW_ALONE,
        Start("cup", (0, 0, 0.02), 0.0, hold=True), script, success,
        f"the held cup {what} is lifted more than 5 cm and, while up, tilted with its opening towards the camera "
        f"(its axis leaning more than {np.degrees(np.arcsin(TILT_MIN)):.1f} deg towards +x); never let go",
        partner=partner,
    )


# --- covering / uncovering a cube with an upturned cup (6, 171) -----------------------------------
COVER = open_box("cover", (0.05, 0.05), 0.06, wall=WALL, floor=WALL, rgba=(0.55, 0.35, 0.7, 1.0), mass=0.2,
                 upside_down=True)
TOKEN = ObjectSpec("token", "box", (0.03, 0.03, 0.03), (0.95, 0.85, 0.15, 1.0), mass=0.1, friction=0.8)
COVER_APART = {
    "token": Placement(x=(0.47, 0.55), y=(-0.12, -0.04)),
    "cover": Placement(x=(-0.02, 0.02), y=(0.17, 0.2), relative_to="token", lift=0.06),
}
COVER_ON = {
    "token": Placement(x=(0.47, 0.55), y=(-0.1, 0.0)),
    "cover": Placement(x=(-0.004, 0.004), y=(-0.004, 0.004), relative_to="token"),
}
COVER_GRIP = (0.0, 0.0, 0.015)


def covered(r, s: Scene, k: int) -> bool:
    a, b = r.positions("token")[k], r.positions("cover")[k]
    inner = s.half("cover")[:2] - WALL
    return bool(np.all(np.abs(a[:2] - b[:2]) < inner - s.half("token")[:2] + 0.004)
                and b[2] - s.half("cover")[2] < TABLE_TOP_Z + 0.01)


def cover(task_id: int, template: str, uncover: bool, partner: int | None = None) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        t = s.pos("token")
        if uncover:
            up = s.hand_start + [0, 0, 0.07]
            spot = np.array([t[0], t[1] + 0.16 * (1 if t[1] < 0 else -1), s.hand_start[2]])
            return [KeyPose(0.2, up, 0.0), KeyPose(0.38, [spot[0], spot[1], up[2]], 0.0),
                    KeyPose(0.48, spot + [0, 0, 0.004], 0.0), KeyPose(0.74, spot + [0, 0, 0.004], 1.0),
                    KeyPose(0.86, spot + [0, 0, 0.06], 1.0)]
        down = np.array([t[0], t[1], s.half("cover")[2] + 0.004]) + COVER_GRIP
        return [KeyPose(0.32, [t[0], t[1], s.hand_start[2]], 0.0), KeyPose(0.45, down, 0.0),
                KeyPose(0.75, down, 1.0), KeyPose(0.9, down + [0, 0, 0.06], 1.0)]

    def success(r, s: Scene) -> bool:
        token_still = np.linalg.norm(P.displacement(r, "token")) < 0.02
        rest = not P.held_at_end(r, "cover") and on_table(r, s, "cover")
        if uncover:
            a, b = r.positions("token")[-1], r.positions("cover")[-1]
            apart = np.linalg.norm(a[:2] - b[:2]) > s.half("cover")[0] + s.half("token")[0] + 0.02
            lifted = P.max_height_gain(r, "cover") > 2 * s.half("token")[2]
            return bool(covered(r, s, 0) and apart and lifted and rest and token_still)
        return bool(not covered(r, s, 0) and covered(r, s, -1) and rest and token_still)

    if uncover:
        text = ("the upturned cup covering the yellow cube is lifted higher than the cube, set down upright apart from it "
                "(more than 2 cm between them) and released; the cube stays put (< 2 cm)")
    else:
        text = ("the held upturned cup is set down over the yellow cube (the cube within its walls) and released, resting "
                "on the table; the cube stays put (< 2 cm)")
    return TaskSpec(task_id, template, "containers", (TOKEN, COVER), COVER_ON if uncover else COVER_APART,
                    Start("cover", COVER_GRIP, 0.0, hold=True), script, success, text, partner=partner)


TASKS = [
    into(10, "Dropping something into something", True, partner=106),
    into(106, "Putting something into something", False, partner=148),
    does_not_fit(13, "Failing to put something into something because something does not fit"),
    take_out(148, "Taking something out of something", partner=106),
    pull_out(89, "Pulling something out of something"),
    show(129, "Showing that something is empty", False),
    show(130, "Showing that something is inside something", True),
    cover(6, "Covering something with something", False, partner=171),
    cover(171, "Uncovering something", True, partner=6),
]
