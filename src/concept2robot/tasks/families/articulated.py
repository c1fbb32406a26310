"""Articulated objects: a drawer opened by hooking its handle or closed by pushing it (46, 5), a book
folded or unfolded by pinching the knob on its free half and turning it over the spine (14, 172).

Joint positions are recorded each step into ``record.extras["joints:<name>"]`` (shape (T + 1, n)).
The hand never grasps these objects with the grasp assist (``graspable=False``): it hooks, pushes
or pinches them physically.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...sim.assets import book, book_knob, drawer_cabinet
from ..spec import HandDemo, KeyPose, Placement, Scene, Start, TaskSpec
from .common import joint_probe

CABINET = drawer_cabinet("cabinet", outer=(0.16, 0.2, 0.1), travel=0.12, handle_gap=0.035, handle_width=0.1,
                         joint_friction=0.6)
HANDLE_GAP, WALL_T, BAR = 0.035, 0.006, 0.012
OPEN_MIN, CLOSED_MAX = 0.08, 0.01


def _joint(r, name: str) -> np.ndarray:
    return np.asarray(r.extras[f"joints:{name}"])[:, 0]


def drawer(task_id: int, template: str, opening: bool, partner: int) -> TaskSpec:
    def script(s: Scene) -> list[KeyPose]:
        c = s.pos("cabinet")
        q0 = s.joints["cabinet"][0]
        front = c[0] + s.half("cabinet")[0] + q0 + WALL_T  # outer face of the drawer front
        z = c[2]
        if opening:  # closed fingers down into the gap behind the bar, then pull towards the camera
            x = front + HANDLE_GAP / 2
            return [KeyPose(0.2, [x, c[1], z + 0.1], 0.0), KeyPose(0.35, [x, c[1], z + 0.005], 0.0),
                    KeyPose(0.75, [x + 0.125, c[1], z + 0.005], 0.0), KeyPose(0.88, [x + 0.125, c[1], z + 0.08], 0.0)]
        x = front + HANDLE_GAP + BAR + 0.014 + 0.01  # in front of the bar, fingers' face 1 cm off it
        return [KeyPose(0.2, [x, c[1], z + 0.1], 0.0), KeyPose(0.35, [x, c[1], z + 0.005], 0.0),
                KeyPose(0.72, [x - q0 - 0.012, c[1], z + 0.005], 0.0), KeyPose(0.86, [x - q0 + 0.03, c[1], z + 0.08], 0.0)]

    def success(r, s: Scene) -> bool:
        q = _joint(r, "cabinet")
        if opening:
            return bool(q[0] < CLOSED_MAX and q[-1] > OPEN_MIN)
        return bool(q[0] > OPEN_MIN and q[-1] < CLOSED_MAX)

    text = (f"the drawer, closed at the start, ends open by more than {OPEN_MIN * 100:.0f} cm" if opening else
            f"the drawer, open by more than {OPEN_MIN * 100:.0f} cm at the start, ends closed (less than "
            f"{CLOSED_MAX * 100:.0f} cm out)")
    joints = ((0.0, 0.002),) if opening else ((0.1, 0.118),)
    layout = {"cabinet": Placement(x=(0.4, 0.46), y=(-0.08, 0.08), joints=joints)}
    off = (0.16 / 2 + WALL_T + HANDLE_GAP / 2 + (0.0 if opening else 0.11), 0.0, 0.12)
    return TaskSpec(task_id, template, "articulated", (CABINET,), layout, Start("cabinet", off, 0.0), script, success,
                    text, partner=partner, graspable=False, probe=joint_probe("cabinet"))


# the back half is a heavy block of pages that does not slide (a fixed base); the leaf is a light cover
BOOK = dataclasses.replace(book("book", cover=(0.1, 0.14), thickness=0.012, back_mass=0.6, leaf_mass=0.08,
                                joint_friction=0.02), fixed=True)
FOLDED_MIN, FLAT_MAX = 2.5, 0.6
OPEN = 0.45  # the hand starts half open (3.6 cm between the pads, for a 1.8 cm knob)
# the same book with its knob on the leaf's outer face, for unfolding (on top while it is closed)
BOOK_CLOSED = dataclasses.replace(book("book", cover=(0.1, 0.14), thickness=0.012, back_mass=0.6, leaf_mass=0.08,
                                       joint_friction=0.02, knob_under=True), fixed=True)


def fold(task_id: int, template: str, unfold: bool, partner: int) -> TaskSpec:
    knob_book = BOOK_CLOSED if unfold else BOOK
    under = unfold

    def script(s: Scene) -> list[KeyPose]:
        b = s.pos("book")
        q0 = s.joints["book"][0]
        q1 = 0.5 if unfold else 2.6  # turn the leaf this far, slowly (a fast turn slips out of the pinch)
        pinch = np.array([0.0, 0.0, -0.006])  # the pads' middle, a little below the grasp point's nominal height
        k0 = b + book_knob(knob_book, q0, knob_under=under) + pinch
        keys = [KeyPose(0.14, k0, OPEN), KeyPose(0.3, k0, 0.0), KeyPose(0.36, k0, 0.0)]
        n = 8
        for i in range(1, n + 1):
            q = q0 + (q1 - q0) * i / n
            keys.append(KeyPose(0.36 + 0.46 * i / n, b + book_knob(knob_book, q, knob_under=under) + pinch, 0.0))
        # then on along the turn while the fingers ease open (0.3: the knob slips free near the end)
        keys.append(KeyPose(0.95, b + book_knob(knob_book, q1 + 0.15 * np.sign(q1 - q0), knob_under=under) + pinch, 0.3))
        return keys

    def demo_script(s: Scene) -> list[KeyPose]:
        # the hand comes down open onto the knob, pinches it (``HandDemo.pinch``), carries it along the whole
        # turn, lets go and lifts straight up (the leaf's mass sits on the hinge: it stays where it is left)
        b = s.pos("book")
        q0 = s.joints["book"][0]
        q1 = 0.4 if unfold else 2.8

        def knob(q: float) -> np.ndarray:
            return b + book_knob(knob_book, q, knob_under=under)

        keys = [KeyPose(0.1, knob(q0) + [0, 0, 0.03], 1.0), KeyPose(0.18, knob(q0), 1.0), KeyPose(0.24, knob(q0), 1.0),
                KeyPose(0.3, knob(q0), 0.0)]
        n = 8
        for i in range(1, n + 1):
            keys.append(KeyPose(0.3 + 0.34 * i / n, knob(q0 + (q1 - q0) * i / n), 0.0))
        return keys + [KeyPose(0.68, knob(q1), 1.0), KeyPose(0.76, knob(q1) + [0, 0, 0.08], 1.0)]

    def success(r, s: Scene) -> bool:
        q = _joint(r, "book")
        if unfold:
            return bool(q[0] > FOLDED_MIN and q[-1] < FLAT_MAX)
        return bool(q[0] < FLAT_MAX and q[-1] > FOLDED_MIN)

    text = (f"the book, closed at the start (hinge > {FOLDED_MIN} rad), ends open flat (hinge < {FLAT_MAX} rad)" if unfold
            else f"the open book (hinge < {FLAT_MAX} rad) ends folded shut: hinge angle > {FOLDED_MIN} rad")
    joints = ((math.pi - 0.07, math.pi - 0.05),) if unfold else ((0.0, 0.02),)
    layout = {"book": Placement(x=(0.42, 0.5), y=(-0.08, 0.06), joints=joints)}
    hand = (0.09, 0.0, 0.08) if not unfold else (-0.09, 0.0, 0.09)  # above the knob
    return TaskSpec(task_id, template, "articulated", (knob_book,), layout,
                    Start("book", hand, OPEN), script, success, text, partner=partner, graspable=False,
                    probe=joint_probe("book"), demo=HandDemo(script=demo_script, pinch=True))


TASKS = [
    drawer(46, "Opening something", True, 5),
    drawer(5, "Closing something", False, 46),
    fold(14, "Folding something", False, 172),
    fold(172, "Unfolding something", True, 14),
]
