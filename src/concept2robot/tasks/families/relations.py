"""A held block and a reference object: dropping, putting and holding it behind, in front of, next
to, onto or over the reference (8, 9, 11, 12, 17, 18, 19, 20, 107, 109, 110, 112), pulling it out
from behind (85), and moving an occluder away to reveal what is behind it (121).

"Dropping" releases the block with its bottom more than 5 cm above where it lands; "putting"
releases it within 2.5 cm; "holding" never lets go. Behind = farther from the camera (-x).
"""
from __future__ import annotations

import numpy as np

from ...sim.world import TABLE_TOP_Z, CameraConfig, ObjectSpec
from .. import predicates as P
from ..spec import KeyPose, Placement, Scene, Start, TaskSpec
from .common import bottom_at_release, gaps, on_table, on_top_of, release_step, segment_hits_box, still, top_z
from .tabletop import AWAY, BLOCK, PUT_LAYOUT, REFERENCE, rest_z

BASE = ObjectSpec("base", "box", (0.1, 0.1, 0.04), (0.2, 0.55, 0.35, 1.0), mass=0.8, friction=0.8)
BOARD = ObjectSpec("board", "box", (0.2, 0.16, 0.012), (0.85, 0.8, 0.7, 1.0), mass=0.5, friction=0.8)
ONTO_LAYOUT = {
    "base": Placement(x=(0.48, 0.56), y=(-0.1, -0.03)),
    "block": Placement(x=(-0.02, 0.02), y=(0.17, 0.21), relative_to="base", lift=0.1),
}
BOARD_LAYOUT = {
    "board": Placement(x=(0.48, 0.56), y=(-0.12, -0.05)),
    "block": Placement(x=(-0.02, 0.02), y=(0.2, 0.24), relative_to="board", lift=0.1),
}
HOLD = Start("block", (0, 0, 0), 0.0, hold=True)
DROP_MIN = 0.05  # a drop releases the block's bottom more than this above where it lands
PUT_MAX = 0.025  # a put releases it within this
NEXT_MAX = 0.05  # "next to": at most this gap between the two boxes, side by side
NEAR_MAX = 0.1  # behind / in front of: at most this far beyond the reference's face


def _side_of(s: Scene, ref: str, where: str, gap: float) -> np.ndarray:
    """Table-level point where the block's centre goes for ``where`` relative to ``ref``."""
    b, ha, hb = s.pos(ref), s.half("block"), s.half(ref)
    a = s.pos("block")
    if where == "behind":
        off = AWAY * (hb[0] + ha[0] + gap)
    elif where == "front":
        off = -AWAY * (hb[0] + ha[0] + gap)
    elif where == "next":
        off = np.array([0.0, np.sign(a[1] - b[1]) * (hb[1] + ha[1] + gap), 0.0])
    else:
        off = np.zeros(3)
    return np.array([b[0], b[1], 0.0]) + off


def _where_ok(a, ha, b, hb, where: str) -> bool:
    g = gaps(a, ha, b, hb)
    if where == "behind":
        return bool(0 < (b[0] - hb[0]) - (a[0] + ha[0]) < NEAR_MAX and g[1] < 0)
    if where == "front":
        return bool(0 < (a[0] - ha[0]) - (b[0] + hb[0]) < NEAR_MAX and g[1] < 0)
    if where == "next":
        return bool(g[0] < 0 and -0.005 < g[1] < NEXT_MAX)
    if where == "over":
        return bool(np.all(np.abs(a[:2] - b[:2]) < hb[:2]))
    raise ValueError(where)


WORDS = {"behind": f"entirely beyond (by less than {NEAR_MAX * 100:.0f} cm) the far face (from the camera) of",
         "front": f"entirely beyond (by less than {NEAR_MAX * 100:.0f} cm) the near face of",
         "next": f"beside (left or right, less than {NEXT_MAX * 100:.0f} cm from)", "over": "above the top of"}


def place(task_id: int, template: str, where: str, mode: str, partner: int | None = None) -> TaskSpec:
    """mode 'drop' / 'put' (released, ends on the table) or 'hold' (never released)."""
    ref = "reference"

    def script(s: Scene) -> list[KeyPose]:
        a = s.pos("block")
        if mode == "hold":
            if where == "over":
                spot = s.pos(ref) + [0, 0, s.half(ref)[2] + s.half("block")[2] + 0.05]
            else:
                spot = _side_of(s, ref, where, 0.035) + [0, 0, rest_z(s, "block") + 0.012]
            return [KeyPose(0.3, [spot[0], spot[1], max(a[2], spot[2])], 0.0), KeyPose(0.5, spot, 0.0)]
        spot = _side_of(s, ref, where, 0.04 if where != "next" else 0.02)
        z = rest_z(s, "block") + (0.09 if mode == "drop" else 0.004)
        above = [spot[0], spot[1], max(a[2], z)]
        return [KeyPose(0.3, above, 0.0), KeyPose(0.42, [spot[0], spot[1], z], 0.0),
                KeyPose(0.72, [spot[0], spot[1], z], 1.0), KeyPose(0.88, [spot[0], spot[1], z + 0.08], 1.0)]

    def success(r, s: Scene) -> bool:
        a, b = r.positions("block")[-1], r.positions(ref)[-1]
        ha, hb = s.half("block"), s.half(ref)
        ref_still = np.linalg.norm(P.displacement(r, ref)) < 0.03
        if not (ref_still and _where_ok(a, ha, b, hb, where)):
            return False
        if mode == "hold":
            bottom, ref_top = a[2] - ha[2], b[2] + hb[2]
            if where == "over":
                height = bottom > ref_top + 0.01
            else:  # beside the reference, not above it, and off the table
                height = bottom < ref_top and bottom > TABLE_TOP_Z + 0.003
            return bool(P.held_throughout(r, "block") and height)
        drop = bottom_at_release(r, s, "block") - TABLE_TOP_Z
        released_ok = drop > DROP_MIN if mode == "drop" else drop < PUT_MAX
        return bool(released_ok and on_table(r, s, "block"))

    if mode == "hold":
        extra = "held" if where != "over" else "held more than 1 cm"
        text = (f"the block, {extra} the whole episode, ends {WORDS[where]} the blue box"
                + ("" if where == "over" else ", lower than its top and off the table") + "; the box stays put (< 3 cm)")
    else:
        how = f"released more than {DROP_MIN * 100:.0f} cm above the table" if mode == "drop" else \
            f"released within {PUT_MAX * 100:.1f} cm of the table"
        text = f"the block, {how}, ends resting upright on the table {WORDS[where]} the blue box (box moved < 3 cm)"
    return TaskSpec(task_id, template, "relations", (REFERENCE, BLOCK), PUT_LAYOUT, HOLD, script, success, text,
                    partner=partner)


def onto(task_id: int, template: str, support: ObjectSpec, layout: dict, mode: str,
         partner: int | None = None) -> TaskSpec:
    """Dropping / putting the held block onto a support (the green base or a flat board)."""
    sup = support.name

    def script(s: Scene) -> list[KeyPose]:
        a, b = s.pos("block"), s.pos(sup)
        z = top_z(s, sup) + s.half("block")[2] + (0.08 if mode == "drop" else 0.004)
        if mode == "edge":  # the block's centre 1.5 cm past the support's edge, towards where it came from
            off = np.sign(a[1] - b[1]) * (s.half(sup)[1] + 0.015)
            spot = np.array([b[0], b[1] + off, z])
        else:
            spot = np.array([b[0], b[1], z])
        return [KeyPose(0.3, [spot[0], spot[1], max(a[2], z)], 0.0), KeyPose(0.42, spot, 0.0),
                KeyPose(0.72, spot, 1.0), KeyPose(0.88, spot + [0, 0, 0.08], 1.0)]

    def success(r, s: Scene) -> bool:
        k = release_step(r, "block")
        if k is None or np.linalg.norm(P.displacement(r, sup)) > 0.03:
            return False
        drop = bottom_at_release(r, s, "block") - top_z(s, sup, r, k - 1)
        if mode == "edge":
            a, b = r.positions("block")[k - 1], r.positions(sup)[k - 1]
            ha, hb = s.half("block"), s.half(sup)
            over = np.abs(a[:2] - b[:2]) - hb[:2]  # centre beyond the edge, the block still overlapping it
            partly = (max(over) > 0.0) and np.all(over < ha[:2]) and -0.01 < drop < PUT_MAX
            end = r.positions("block")[-1]
            fell = end[2] < top_z(s, sup, r) - 0.005 and still(r, "block")
            return bool(partly and fell)
        released_ok = drop > DROP_MIN if mode == "drop" else -0.01 < drop < PUT_MAX
        return bool(released_ok and on_top_of(r, s, "block", sup))

    name = "green box" if sup == "base" else "board"
    if mode == "edge":
        text = (f"the block is released within {PUT_MAX * 100:.1f} cm of the {name}'s top with its centre past the edge "
                f"(partly over it), and it falls to below the top of the {name}")
    else:
        how = f"released more than {DROP_MIN * 100:.0f} cm above" if mode == "drop" else \
            f"released within {PUT_MAX * 100:.1f} cm of"
        text = f"the block, {how} the {name}'s top, ends resting upright on top of the {name} ({name} moved < 3 cm)"
    return TaskSpec(task_id, template, "relations", (support, BLOCK), layout, HOLD, script, success, text,
                    partner=partner)


# --- pulling something out from behind something (85) -----------------------------------------
BEHIND_LAYOUT = {
    "reference": Placement(x=(0.5, 0.56), y=(-0.06, 0.04)),
    "block": Placement(x=(-0.1, -0.09), y=(-0.005, 0.005), relative_to="reference"),
}


def pull_from_behind(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        a, b = s.pos("block"), s.pos("reference")
        side = np.sign(a[1] - b[1]) or 1.0
        out = a + [0.0, side * 0.14, 0.004]
        return [KeyPose(0.55, out, 0.0)]

    def success(r, s: Scene) -> bool:
        a0, b0 = r.positions("block")[0], r.positions("reference")[0]
        a, b = r.positions("block")[-1], r.positions("reference")[-1]
        ha, hb = s.half("block"), s.half("reference")
        was_behind = _where_ok(a0, ha, b0, hb, "behind")
        clear = gaps(a, ha, b, hb)[1] > 0.02
        disp = (a - a0) * [1, 1, 0]
        sideways = P.in_cone(disp, [0, 1, 0], 0.85) or P.in_cone(disp, [0, -1, 0], 0.85)
        return bool(was_behind and clear and sideways and P.held_at_end(r, "block")
                    and P.max_height_gain(r, "block") < 0.03 and np.linalg.norm(P.displacement(r, "reference")) < 0.03)

    return TaskSpec(
        task_id, template, "relations", (REFERENCE, BLOCK), BEHIND_LAYOUT, Start("block", (0, 0, 0), 0.0, hold=True),
        script, success,
        "the held block, starting behind the blue box, slides out sideways (within 32 deg of the side direction) "
        "until more than 2 cm clear of it (lifted < 3 cm, still held; the box stays put)",
    )


# --- removing an occluder to reveal what is behind it (121) ----------------------------------
SCREEN = ObjectSpec("screen", "box", (0.03, 0.06, 0.13), (0.55, 0.35, 0.7, 1.0), mass=0.25, friction=0.8)
TOKEN = ObjectSpec("token", "box", (0.03, 0.03, 0.03), (0.95, 0.85, 0.15, 1.0), mass=0.1, friction=0.8)
REVEAL_LAYOUT = {
    "token": Placement(x=(0.46, 0.52), y=(-0.08, 0.06)),
    "screen": Placement(x=(0.065, 0.075), y=(-0.004, 0.004), relative_to="token"),
}
EYE = np.array(CameraConfig().eye)


def hidden(r, s: Scene, k: int) -> bool:
    """Whether the screen blocks the camera's sight line to the token's centre and top at step k."""
    sc, q = r.positions("screen")[k], r.object_poses[k, r.index("screen"), 3:]
    t = r.positions("token")[k]
    half = s.half("screen")
    return all(segment_hits_box(EYE, t + [0, 0, dz], sc, q, half) for dz in (0.0, s.half("token")[2]))


def reveal(task_id: int, template: str) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        a, t = s.pos("screen"), s.pos("token")
        side = 1.0 if t[1] < 0 else -1.0
        out = a + [0.03, side * 0.15, 0.03]
        down = out - [0, 0, 0.026]
        return [KeyPose(0.15, a + [0, 0, 0.03], 0.0), KeyPose(0.38, out, 0.0), KeyPose(0.45, down, 0.0),
                KeyPose(0.75, down, 1.0), KeyPose(0.9, down + [0, 0, 0.08], 1.0)]

    def success(r, s: Scene) -> bool:
        return bool(hidden(r, s, 0) and not hidden(r, s, -1) and np.linalg.norm(P.displacement(r, "screen")[:2]) > 0.1
                    and not P.held_at_end(r, "screen") and on_table(r, s, "screen")
                    and np.linalg.norm(P.displacement(r, "token")) < 0.02)

    return TaskSpec(
        task_id, template, "relations", (TOKEN, SCREEN), REVEAL_LAYOUT, Start("screen", (0, 0, 0.02), 0.0, hold=True),
        script, success,
        "the held screen, which hides the yellow cube from the camera at the start, is moved more than 10 cm and set "
        "down upright so the camera's line of sight to the cube's centre or top is clear; the cube stays put (< 2 cm)",
    )


TASKS = [
    place(8, "Dropping something behind something", "behind", "drop", partner=9),
    place(9, "Dropping something in front of something", "front", "drop", partner=8),
    place(11, "Dropping something next to something", "next", "drop", partner=107),
    place(107, "Putting something next to something", "next", "put", partner=11),
    place(17, "Holding something behind something", "behind", "hold", partner=18),
    place(18, "Holding something in front of something", "front", "hold", partner=17),
    place(19, "Holding something next to something", "next", "hold"),
    place(20, "Holding something over something", "over", "hold"),
    onto(12, "Dropping something onto something", BASE, ONTO_LAYOUT, "drop", partner=112),
    onto(112, "Putting something onto something", BASE, ONTO_LAYOUT, "put", partner=12),
    onto(110, "Putting something on the edge of something so it is not supported and falls down", BASE, ONTO_LAYOUT,
         "edge", partner=112),
    onto(109, "Putting something on a surface", BOARD, BOARD_LAYOUT, "put"),
    pull_from_behind(85, "Pulling something from behind of something"),
    reveal(121, "Removing something, revealing something behind"),
]
