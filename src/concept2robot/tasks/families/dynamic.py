"""Rolling, sliding and collapsing: a ball rolled or let roll on the table (122, 22), let roll down a
ramp (23) or pushed up it so it rolls back (24), put on a ramp without gliding (111) or on the table
without rolling (108); a stack poked over or poked while it stands (53, 54); a bar poked into a
spin (58).

The ramp is a fixed wedge rising along +y (camera left to right), 15 degrees.
"""
from __future__ import annotations

import math

import numpy as np

from ...sim.assets import ramp, ramp_surface_z
from ...sim.world import TABLE_TOP_Z, ObjectSpec, quat_yaw
from .. import predicates as P
from ..spec import HandDemo, KeyPose, Placement, Scene, Start, TaskSpec
from .common import release_step, still
from .tabletop import FINGER_HALF_X, FINGER_HALF_Y

BALL = ObjectSpec("ball", "sphere", (0.025,), (0.9, 0.3, 0.2, 1.0), mass=0.08, friction=0.5, rolling_friction=0.0003,
                  spinning_friction=0.0003)
RAMP_DEG = 15.0
RAMP = ramp("ramp", run=0.26, width=0.14, angle_deg=RAMP_DEG, friction=0.7)
DT = 1.0 / 24.0  # seconds per control step


def travel(r, name: str, k0: int = 0) -> float:
    p = r.positions(name)
    return float(np.linalg.norm((p[-1] - p[k0])[:2]))


def last_contact(r, name: str) -> int:
    c = np.flatnonzero(r.contact[:, r.index(name)])
    return int(c[-1]) if len(c) else -1


def rolled_angle(r, name: str) -> float:
    """Rotation accumulated over the episode (rad): the sum of the per-step rotation angles."""
    q = r.object_poses[:, r.index(name), 3:]
    d = np.abs(np.sum(q[1:] * q[:-1], axis=1))
    return float(np.sum(2 * np.arccos(np.clip(d, 0.0, 1.0))))


# --- rolling on the table (122, 22) -------------------------------------------------------------
BALL_SPOT = {"ball": Placement(x=(0.45, 0.53), y=(-0.16, -0.08))}


def roll_flat(task_id: int, template: str, let_go: bool) -> TaskSpec:
    d = np.array([0.0, 1.0, 0.0])

    def script(s: Scene) -> list[KeyPose]:
        c, rad = s.pos("ball"), s.half("ball")[0]
        if let_go:  # a flick from behind, then the hand pulls back and up
            side = c - d * (rad + FINGER_HALF_Y + 0.03)
            return [KeyPose(0.2, side + [0, 0, 0.06], 0.0), KeyPose(0.3, side, 0.0),
                    KeyPose(0.4, side + d * 0.05, 0.0), KeyPose(0.5, side + [0, -0.01, 0.06], 0.0)]
        # the fingers stay behind the ball, rolling it along in a long push
        side = c - d * (rad + FINGER_HALF_Y + 0.01) + [0, 0, 0.6 * rad]  # above the centre: it rolls, not slides
        return [KeyPose(0.2, side + [0, 0, 0.06], 0.0), KeyPose(0.3, side, 0.0),
                KeyPose(0.82, side + d * 0.2, 0.0), KeyPose(0.92, side + d * 0.2 + [0, 0, 0.06], 0.0)]

    def success(r, s: Scene) -> bool:
        steps = P.contact_steps(r, "ball")
        on_table = abs(r.positions("ball")[-1, 2] - s.half("ball")[2]) < 0.01
        base = not P.ever_held(r, "ball") and on_table and rolled_angle(r, "ball") > 1.0
        if let_go:
            k = last_contact(r, "ball")
            return bool(base and 1 <= steps <= 5 and k >= 0 and travel(r, "ball", k) > 0.1)
        return bool(base and steps >= 8 and travel(r, "ball") > 0.1)

    text = ("a brief push (1-5 steps of contact), after which the ball rolls on by itself more than 10 cm (turning more "
            "than 1 rad overall) and stays on the table" if let_go else
            "the hand stays in contact with the ball for 8+ steps while it rolls more than 10 cm along the table "
            "(turning more than 1 rad), never grasped")
    return TaskSpec(task_id, template, "roll", (BALL,), BALL_SPOT, Start("ball", (0, 0, 0.1), 0.0), script, success, text)


# --- ramps (23, 24, 111) -----------------------------------------------------------------------------
def _ramp_layout(extra: dict) -> dict:
    return {"ramp": Placement(x=(0.46, 0.52), y=(-0.04, 0.02)), **extra}


def _on_ramp_z(s: Scene, p: np.ndarray, radius_or_half: float) -> float:
    """Centre height of an object of the given half height resting on the ramp at p (slope normal ignored)."""
    rp = s.pos("ramp")
    a = math.radians(RAMP_DEG)
    return TABLE_TOP_Z + ramp_surface_z(RAMP, p[1] - rp[1]) + radius_or_half / math.cos(a)


def roll_down(task_id: int, template: str) -> TaskSpec:
    layout = _ramp_layout({"ball": Placement(x=(0.0, 0.0), y=(0.07, 0.07), relative_to="ramp", lift=0.08)})

    def script(s: Scene) -> list[KeyPose]:
        b = s.pos("ball")
        z = _on_ramp_z(s, b, s.half("ball")[0]) + 0.004
        return [KeyPose(0.25, [b[0], b[1], z], 0.0), KeyPose(0.55, [b[0], b[1], z], 1.0),
                KeyPose(0.7, [b[0], b[1], z + 0.06], 1.0)]

    def success(r, s: Scene) -> bool:
        k = release_step(r, "ball")
        if k is None:
            return False
        p = r.positions("ball")
        low_end = r.positions("ramp")[0, 1] - s.half("ramp")[1]
        on_slope = p[k - 1, 2] - _on_ramp_z(s, p[k - 1], s.half("ball")[0]) < 0.015
        return bool(on_slope and p[-1, 1] < low_end and abs(p[-1, 2] - s.half("ball")[0]) < 0.01
                    and p[k - 1, 2] - p[-1, 2] > 0.03)

    return TaskSpec(task_id, template, "ramp", (RAMP, BALL), layout, Start("ball", (0, 0, 0), 0.0, hold=True), script,
                    success,
                    "the held ball is released on the slope (within 1.5 cm of it) and rolls down off its low end onto "
                    "the table, ending more than 3 cm lower than where it was let go")


def roll_up_back(task_id: int, template: str) -> TaskSpec:
    layout = _ramp_layout({"ball": Placement(x=(0.0, 0.0), y=(-0.28, -0.27), relative_to="ramp")})
    d = np.array([0.0, 1.0, 0.0])

    def script(s: Scene) -> list[KeyPose]:
        c, rad = s.pos("ball"), s.half("ball")[0]
        side = c - d * (rad + FINGER_HALF_Y + 0.03)
        return [KeyPose(0.1, side - d * 0.02, 0.0), KeyPose(0.24, side + d * 0.12, 0.0),
                KeyPose(0.4, side + [0, 0.0, 0.08], 0.0)]

    def success(r, s: Scene) -> bool:
        p = r.positions("ball")
        peak = int(np.argmax(p[:, 2]))
        up = p[peak, 2] - p[0, 2] > 0.012
        back = p[peak, 2] - p[-1, 2] > 0.015 and p[-1, 1] < p[peak, 1] - 0.03
        return bool(up and back and P.touched(r, "ball") and not P.ever_held(r, "ball") and 1 <= P.contact_steps(r, "ball") <= 6)

    start = Start("ball", (0, -(BALL.size[0] + FINGER_HALF_Y + 0.03), 0.0), 0.0)  # the hand low, behind the ball
    return TaskSpec(task_id, template, "ramp", (RAMP, BALL), layout, start, script, success,
                    "a push (1-6 steps of contact) sends the ball more than 1.2 cm up the slope, after which it rolls back "
                    "down: it ends more than 1.5 cm lower and 3 cm back (towards the low end) from its highest point")


BRICK = ObjectSpec("brick", "box", (0.05, 0.04, 0.03), (0.3, 0.6, 0.9, 1.0), mass=0.12, friction=0.9)


def put_on_slope(task_id: int, template: str) -> TaskSpec:
    layout = _ramp_layout({"brick": Placement(x=(0.0, 0.0), y=(0.2, 0.23), relative_to="ramp", lift=0.1)})

    def script(s: Scene) -> list[KeyPose]:
        rp = s.pos("ramp")
        spot = np.array([rp[0], rp[1] + 0.03, 0.0])
        spot[2] = _on_ramp_z(s, spot, s.half("brick")[2]) + 0.008
        return [KeyPose(0.3, [spot[0], spot[1], s.pos("brick")[2]], 0.0), KeyPose(0.42, spot, 0.0),
                KeyPose(0.72, spot, 1.0), KeyPose(0.88, spot + [0, 0, 0.07], 1.0)]

    def success(r, s: Scene) -> bool:
        k = release_step(r, "brick")
        if k is None:
            return False
        p = r.positions("brick")
        after = float(np.linalg.norm(p[-1] - p[min(k + 3, len(p) - 1)]))
        rp = r.positions("ramp")[-1]
        ha = s.half("brick")
        on = (abs(p[-1, 0] - rp[0]) < s.half("ramp")[0] and abs(p[-1, 1] - rp[1]) < s.half("ramp")[1] - 0.02
              and p[-1, 2] - _on_ramp_z(s, p[-1], ha[2]) < 0.01 and p[-1, 2] > ha[2] + 0.01)
        return bool(on and after < 0.015 and still(r, "brick"))

    return TaskSpec(task_id, template, "ramp", (RAMP, BRICK), layout, Start("brick", (0, 0, 0), 0.0, hold=True), script,
                    success,
                    "the held brick is released onto the slope and stays there: resting on the slope, it moves less than "
                    "1.5 cm after it settles (from 3 steps after release to the end)")


def put_no_roll(task_id: int, template: str) -> TaskSpec:
    layout = {"ball": Placement(x=(0.46, 0.54), y=(-0.08, 0.08), lift=0.09)}

    def script(s: Scene) -> list[KeyPose]:
        b = s.pos("ball")
        spot = np.array([b[0], b[1] - 0.06, s.half("ball")[0] + 0.002])
        return [KeyPose(0.4, spot, 0.0), KeyPose(0.48, spot, 0.0), KeyPose(0.76, spot, 1.0),
                KeyPose(0.9, spot + [0, 0, 0.06], 1.0)]

    def success(r, s: Scene) -> bool:
        k = release_step(r, "ball")
        if k is None:
            return False
        p = r.positions("ball")
        low = p[k - 1, 2] - s.half("ball")[0] < 0.015
        on_table = abs(p[-1, 2] - s.half("ball")[0]) < 0.005
        return bool(low and on_table and np.linalg.norm((p[-1] - p[k - 1])[:2]) < 0.015 and still(r, "ball", 0.002))

    return TaskSpec(task_id, template, "roll", (BALL,), layout, Start("ball", (0, 0, 0), 0.0, hold=True), script, success,
                    "the held ball is set down (released within 1.5 cm of the table) and stays put: it moves less than "
                    "1.5 cm after release and ends still on the table")


# --- a stack of three blocks (53, 54) ------------------------------------------------------------
def _stack_block(i: int) -> ObjectSpec:
    colours = [(0.85, 0.25, 0.2, 1.0), (0.2, 0.6, 0.3, 1.0), (0.2, 0.35, 0.85, 1.0)]
    return ObjectSpec(f"block{i}", "box", (0.04, 0.04, 0.04), colours[i], mass=0.08, friction=0.6)


STACK = tuple(_stack_block(i) for i in range(3))
STACK_LAYOUT = {
    "block0": Placement(x=(0.46, 0.54), y=(-0.1, 0.05), yaw=(-0.1, 0.1)),
    "block1": Placement(x=(-0.002, 0.002), y=(-0.002, 0.002), yaw=(-0.1, 0.1), relative_to="block0", lift=0.04),
    "block2": Placement(x=(-0.002, 0.002), y=(-0.002, 0.002), yaw=(-0.1, 0.1), relative_to="block0", lift=0.08),
}


def stacked(r, k: int) -> bool:
    """Each block sits on the one below: centres within 1.5 cm sideways, one block height (+-6 mm) up."""
    p = [r.positions(f"block{i}")[k] for i in range(3)]
    return all(np.linalg.norm(p[i + 1][:2] - p[i][:2]) < 0.015 and abs(p[i + 1][2] - p[i][2] - 0.04) < 0.006
               for i in range(2))


POKE_HAND = 0.007  # m: how far the demonstrating hand's fingers go into the top block's face (54)


def poke_stack(task_id: int, template: str, collapse: bool) -> TaskSpec:
    d = np.array([0.0, 1.0, 0.0])

    def script(s: Scene) -> list[KeyPose]:
        b0 = s.pos("block0")
        z = b0[2] + 0.08 + 0.004  # at the top block
        side = np.array([b0[0], b0[1] - 0.02 - FINGER_HALF_Y - 0.03, z])
        reach = 0.06 if collapse else 0.047
        return [KeyPose(0.2, side + [0, 0, 0.14], 0.0), KeyPose(0.34, side, 0.0),
                KeyPose(0.44, side + d * reach, 0.0), KeyPose(0.54, side, 0.0),
                KeyPose(0.68, side + [0, 0, 0.14], 0.0)]

    def demo_script(s: Scene) -> list[KeyPose]:
        # the hand is stiffer than the arm: its gentle poke goes REACH_HAND into the top block, not 1.7 cm
        b0 = s.pos("block0")
        side = np.array([b0[0], b0[1] - 0.02 - FINGER_HALF_Y - 0.03, b0[2] + 0.084])
        return [KeyPose(0.2, side + [0, 0, 0.14], 0.0), KeyPose(0.34, side, 0.0),
                KeyPose(0.46, side + d * (0.03 + POKE_HAND), 0.0), KeyPose(0.56, side, 0.0),
                KeyPose(0.7, side + [0, 0, 0.14], 0.0)]

    def success(r, s: Scene) -> bool:
        names = [f"block{i}" for i in range(3)]
        steps = sum(P.contact_steps(r, n) for n in names)
        held = any(P.ever_held(r, n) for n in names)
        retreat = P.hand_retreated(r, "block0", 0.03)
        if not (stacked(r, 0) and 1 <= steps <= 8 and not held and retreat):
            return False
        if collapse:
            return bool(r.positions("block2")[-1, 2] < r.positions("block2")[0, 2] - 0.03)
        moved = max(float(np.linalg.norm(P.displacement(r, n)[:2])) for n in names)
        return bool(stacked(r, -1) and moved > 0.002)

    text = ("a poke (1-8 steps of contact in all) and the hand pulls back; the top block ends more than 3 cm lower "
            "(the stack fell)" if collapse else
            "a poke (1-8 steps of contact in all) that moves the stack (> 2 mm) and the hand pulls back; the three blocks "
            "still stand stacked (each within 1.5 cm sideways and 6 mm in height of its place on the one below)")
    # the stack's layout and ``stacked`` assume 4 cm cubes: demonstrations vary only their colours
    return TaskSpec(task_id, template, "stack", STACK, STACK_LAYOUT, Start("block0", (0, 0, 0.2), 0.0), script, success,
                    text, demo=HandDemo(script=None if collapse else demo_script, keep_shape=tuple(b.name for b in STACK)))


# --- poking a bar into a spin (58) -------------------------------------------------------------------
BAR = ObjectSpec("bar", "box", (0.03, 0.18, 0.025), (0.9, 0.55, 0.15, 1.0), mass=0.1, friction=0.15,
                 spinning_friction=0.001)
SPIN_MIN = 0.5  # rad (29 deg)


def spin(task_id: int, template: str) -> TaskSpec:
    def strike(s: Scene, along: float, depth: float, t_hit: float) -> list[KeyPose]:
        """Strike the bar ``along`` m from its centre, the fingers going ``depth`` m on from the ready pose."""
        b = s.pos("bar")
        yaw = quat_yaw(s.poses["bar"][3:])
        end = b + np.array([-math.sin(yaw), math.cos(yaw), 0.0]) * along  # near one end of the bar
        d = np.array([-1.0, 0.0, 0.0])  # strike it away from the camera
        ready = end - d * (0.015 + FINGER_HALF_X + 0.03) + [0, 0, 0.002]
        return [KeyPose(0.2, ready + [0, 0, 0.08], 0.0), KeyPose(0.34, ready, 0.0),
                KeyPose(t_hit, ready + d * depth, 0.0), KeyPose(t_hit + 0.11, ready + d * 0.01, 0.0),
                KeyPose(t_hit + 0.25, ready + [0, 0, 0.08], 0.0)]

    def script(s: Scene) -> list[KeyPose]:
        return strike(s, 0.08, 0.11, 0.41)

    def demo_script(s: Scene) -> list[KeyPose]:
        # the stiff hand strikes harder than the compliant arm for the same path (measured: the bar slid
        # 10-17 cm): a slower, shallower strike a little nearer the end
        return strike(s, 0.085, 0.08, 0.46)

    def success(r, s: Scene) -> bool:
        q = r.object_poses[:, r.index("bar"), 3:]
        yaws = np.unwrap([quat_yaw(x) for x in q])
        turned = abs(yaws[-1] - yaws[0])
        return bool(turned > SPIN_MIN and 1 <= P.contact_steps(r, "bar") <= 4 and not P.ever_held(r, "bar")
                    and travel(r, "bar") < 0.08 and P.hand_retreated(r, "bar"))

    return TaskSpec(task_id, template, "spin", (BAR,), {"bar": Placement(x=(0.46, 0.54), y=(-0.1, 0.05), yaw=(-0.2, 0.2))},
                    Start("bar", (0, 0, 0.1), 0.0), script, success,
                    f"a brief poke (1-4 steps of contact) near one end turns the bar by more than {SPIN_MIN} rad about the "
                    "vertical while its centre travels less than 8 cm; the hand pulls back",
                    demo=HandDemo(script=demo_script, keep_shape=("bar",)))


TASKS = [
    roll_flat(122, "Rolling something on a flat surface", False),
    roll_flat(22, "Letting something roll along a flat surface", True),
    roll_down(23, "Letting something roll down a slanted surface"),
    roll_up_back(24, "Letting something roll up a slanted surface, so it rolls back down"),
    put_on_slope(111, "Putting something onto a slanted surface but it doesn't glide down"),
    put_no_roll(108, "Putting something on a flat surface without letting it roll"),
    poke_stack(53, "Poking a stack of something so the stack collapses", True),
    poke_stack(54, "Poking a stack of something without the stack collapsing", False),
    spin(58, "Poking something so that it spins around"),
]
