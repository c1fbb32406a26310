"""The rest of the task suite (issue 4): every task's oracle succeeds and a random action fails on a
few seeds, mirror partners' oracles fail each other's predicates, and the subtle predicates flip
on either side of their thresholds (checked by moving one recorded quantity across the threshold
in a real oracle episode).

One shared World for the module; 2 seeds per task.
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from concept2robot.tasks.families import articulated, containers, dynamic, handling, pushing, relations
from concept2robot.tasks.families.common import release_step
from concept2robot.tasks.registry import get_task, task_ids
from concept2robot.tasks.runtime import TaskInstance

FAMILIES = (relations, pushing, containers, articulated, dynamic, handling)
SUITE_IDS = sorted(spec.id for fam in FAMILIES for spec in fam.TASKS)
SEEDS = (0, 1)


_instances: dict[int, TaskInstance] = {}
_records: dict[tuple[int, int], tuple] = {}


def instance(world, task_id: int) -> TaskInstance:
    if task_id not in _instances or _instances[task_id].world is not world:
        _instances[task_id] = TaskInstance(get_task(task_id), world, render_every=0)
    return _instances[task_id]


def oracle_episode(world, task_id: int, seed: int):
    """(record, scene) of the oracle on one seed, cached for the threshold tests."""
    key = (task_id, seed)
    if key not in _records or _instances[task_id].world is not world:
        inst = instance(world, task_id)
        scene = inst.reset(seed)
        _records[key] = (inst.run(inst.oracle(scene)), scene)
    return _records[key]


def test_suite_registered():
    ids = set(task_ids())
    assert set(SUITE_IDS) <= ids
    assert len(SUITE_IDS) == len(set(SUITE_IDS))


def test_every_template_names_its_objects():
    """A demonstration's label fills each "something" with one of the scene's objects: a task whose
    placeholders do not match its template cannot be written to a data set."""
    from concept2robot.demos.sthsth import bracket_template, fill_template
    from concept2robot.tasks.registry import all_tasks

    for spec in all_tasks():
        names = spec.placeholder_objects()
        assert len(names) == spec.template.count("something"), (spec.id, spec.template, names)
        assert set(names) <= set(spec.object_names), (spec.id, names)
        label, _ = fill_template(bracket_template(spec.template), list(names))
        assert "[" not in label and "something" not in label.replace("Something", ""), label


@pytest.mark.parametrize("task_id", SUITE_IDS)
def test_oracle_succeeds_random_fails(world, task_id):
    inst = instance(world, task_id)
    for seed in SEEDS:
        rec, _ = oracle_episode(world, task_id, seed)
        assert not rec.failed, rec.failure_reason
        assert rec.extras["success"], f"task {task_id} oracle failed on seed {seed}"
    low, high = inst.model.action_low_high()
    rng = np.random.default_rng(1000 + task_id)
    inst.reset(SEEDS[0])
    rec = inst.run(rng.uniform(low, high))
    assert not rec.extras["success"], f"task {task_id}: a random action succeeded"


PARTNERS = sorted({(s.id, s.partner) for fam in FAMILIES for s in fam.TASKS if s.partner is not None})


@pytest.mark.parametrize("task_id,partner", PARTNERS)
def test_partner_oracle_fails_predicate(world, task_id, partner):
    spec = get_task(task_id)
    rec, scene = oracle_episode(world, partner, SEEDS[0])
    assert rec.extras["success"]  # the partner's own task succeeded
    assert not spec.success(rec, scene), f"partner {partner}'s oracle satisfies task {task_id}'s predicate"


def test_probes_record_extras(world):
    rec, _ = oracle_episode(world, 46, 0)
    assert rec.extras["joints:cabinet"].shape == (rec.object_poses.shape[0], 1)
    rec, _ = oracle_episode(world, 101, 0)
    assert rec.extras["touch:stick:target"].shape == (rec.object_poses.shape[0],)


# --- both sides of the thresholds -------------------------------------------------------------------
def _shift(rec, name: str, rows, delta) -> object:
    """A copy of the record with the object's positions in ``rows`` moved by ``delta``."""
    out = copy.deepcopy(rec)
    out.object_poses[rows, out.index(name), :3] += np.asarray(delta, float)
    return out


def _check(task_id: int, rec, scene, ok: bool) -> None:
    assert bool(get_task(task_id).success(rec, scene)) is ok


def test_drop_vs_put_release_height(world):
    """11 / 107: a drop releases the block's bottom > 5 cm above the table, a put < 2.5 cm."""
    rec, scene = oracle_episode(world, 107, 0)
    k = release_step(rec, "block")
    bottom = rec.positions("block")[k - 1, 2] - scene.half("block")[2]
    # raise only the release-time row: the ending is unchanged, the release height crosses the limits
    _check(107, _shift(rec, "block", [k - 1], [0, 0, relations.PUT_MAX - 0.002 - bottom]), scene, True)
    _check(107, _shift(rec, "block", [k - 1], [0, 0, relations.PUT_MAX + 0.002 - bottom]), scene, False)
    _check(11, _shift(rec, "block", [k - 1], [0, 0, relations.DROP_MIN + 0.002 - bottom]), scene, True)
    _check(11, _shift(rec, "block", [k - 1], [0, 0, relations.DROP_MIN - 0.002 - bottom]), scene, False)


def test_next_to_gap(world):
    """11 / 19 / 107: "next to" is a side-by-side gap of less than 5 cm."""
    rec, scene = oracle_episode(world, 19, 0)
    a, b = rec.positions("block")[-1], rec.positions("reference")[-1]
    gap = abs(a[1] - b[1]) - scene.half("block")[1] - scene.half("reference")[1]
    side = np.sign(a[1] - b[1])
    _check(19, _shift(rec, "block", [-1], [0, side * (relations.NEXT_MAX - 0.003 - gap), 0]), scene, True)
    _check(19, _shift(rec, "block", [-1], [0, side * (relations.NEXT_MAX + 0.003 - gap), 0]), scene, False)


def test_almost_falls_off_edge_distance(world):
    """98: the cube's centre ends within 3.5 cm of the table's edge (and on the table)."""
    rec, scene = oracle_episode(world, 98, 0)
    y = rec.positions("cube")[-1, 1]
    edge = pushing.TABLE_RIGHT_EDGE
    rows = [-2, -1]  # the last two rows: the cube stays still
    _check(98, _shift(rec, "cube", rows, [0, edge - pushing.ALMOST_MAX + 0.003 - y, 0]), scene, True)
    _check(98, _shift(rec, "cube", rows, [0, edge - pushing.ALMOST_MAX - 0.003 - y, 0]), scene, False)


def test_drawer_thresholds(world):
    """46 / 5: open means more than 8 cm out, closed less than 1 cm."""
    rec, scene = oracle_episode(world, 46, 0)
    for value, ok in ((articulated.OPEN_MIN + 0.002, True), (articulated.OPEN_MIN - 0.002, False)):
        r = copy.deepcopy(rec)
        r.extras["joints:cabinet"][-1, 0] = value
        _check(46, r, scene, ok)
    rec, scene = oracle_episode(world, 5, 0)
    for value, ok in ((articulated.CLOSED_MAX - 0.002, True), (articulated.CLOSED_MAX + 0.002, False)):
        r = copy.deepcopy(rec)
        r.extras["joints:cabinet"][-1, 0] = value
        _check(5, r, scene, ok)


def _set_yaw(rec, name: str, row: int, yaw: float):
    out = copy.deepcopy(rec)
    out.object_poses[row, out.index(name), 3:] = [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
    return out


def test_spin_angle(world):
    """58: the bar turns by more than SPIN_MIN about the vertical (its yaw, unwrapped over the episode)."""
    from concept2robot.sim.world import quat_yaw

    rec, scene = oracle_episode(world, 58, 0)
    q = rec.object_poses[:, rec.index("bar"), 3:]
    yaws = np.unwrap([quat_yaw(x) for x in q])
    sign = np.sign(yaws[-1] - yaws[0])
    for target, ok in ((dynamic.SPIN_MIN + 0.03, True), (dynamic.SPIN_MIN - 0.03, False)):
        r = copy.deepcopy(rec)
        for i in range(len(q)):  # the same turn spread evenly over the episode, ending at the target
            y = yaws[0] + sign * target * i / (len(q) - 1)
            r.object_poses[i, r.index("bar"), 3:] = [0.0, 0.0, math.sin(y / 2), math.cos(y / 2)]
        _check(58, r, scene, ok)


def test_stack_poke_collapse_threshold(world):
    """53 / 54: collapsed = the top block ends more than 3 cm lower; standing = still stacked."""
    rec, scene = oracle_episode(world, 54, 0)
    _check(54, rec, scene, True)
    _check(54, _shift(rec, "block2", [-1], [0.02, 0, 0]), scene, False)  # top block 2 cm off: not stacked
    rec, scene = oracle_episode(world, 53, 0)
    z0, z1 = rec.positions("block2")[0, 2], rec.positions("block2")[-1, 2]
    _check(53, _shift(rec, "block2", [-1], [0, 0, (z0 - 0.032) - z1]), scene, True)
    _check(53, _shift(rec, "block2", [-1], [0, 0, (z0 - 0.028) - z1]), scene, False)


def test_tilt_thresholds(world):
    """156 / 157: the steepest tilt must exceed 8 deg; 156 also keeps the block on the board."""
    rec, scene = oracle_episode(world, 156, 0)
    _check(156, rec, scene, True)
    flat = copy.deepcopy(rec)
    flat.object_poses[:, flat.index("board"), 3:] = [0, 0, 0, 1]
    _check(156, flat, scene, False)
    assert 8.0 < handling.tilt_deg(rec, "board").max() < 30.0
    rec, scene = oracle_episode(world, 157, 0)
    _check(157, rec, scene, True)
    back_on = copy.deepcopy(rec)
    back_on.object_poses[-1, back_on.index("load"), :] = rec.object_poses[0, rec.index("load"), :]
    back_on.object_poses[-1, back_on.index("board"), :] = rec.object_poses[0, rec.index("board"), :]
    _check(157, back_on, scene, False)


def test_throw_speed_threshold(world):
    """151: released faster than THROW_SPEED (m/s), measured over the step after release."""
    rec, scene = oracle_episode(world, 151, 0)
    k = release_step(rec, "block")
    speed = handling.release_speed(rec, "block")
    assert speed > handling.THROW_SPEED
    p = rec.positions("block")
    step = p[k] - p[k - 1]
    for target, ok in ((handling.THROW_SPEED + 0.02, True), (handling.THROW_SPEED - 0.02, False)):
        r = _shift(rec, "block", [k], -(1 - target / speed) * step)  # only the step after release changes
        _check(151, r, scene, ok)


def test_roll_up_rise_threshold(world):
    """24: the ball rises more than 1.2 cm up the slope before rolling back."""
    rec, scene = oracle_episode(world, 24, 0)
    p = rec.positions("ball")
    peak = int(np.argmax(p[:, 2]))
    rise = p[peak, 2] - p[0, 2]
    _check(24, _shift(rec, "ball", [peak], [0, 0, 0.0135 - rise]), scene, True)
    lowered = copy.deepcopy(rec)
    cap = p[0, 2] + 0.0105
    lowered.object_poses[:, lowered.index("ball"), 2] = np.minimum(p[:, 2], cap)
    _check(24, lowered, scene, False)


def test_plug_depth_threshold(world):
    """49: the peg's bottom ends more than PLUG_DEPTH below the socket's top."""
    rec, scene = oracle_episode(world, 49, 0)
    a, b = rec.positions("plug")[-1], rec.positions("socket")[-1]
    depth = b[2] + scene.half("socket")[2] - (a[2] - scene.half("plug")[2])
    _check(49, _shift(rec, "plug", [-1], [0, 0, depth - handling.PLUG_DEPTH - 0.002]), scene, True)
    _check(49, _shift(rec, "plug", [-1], [0, 0, depth - handling.PLUG_DEPTH + 0.002]), scene, False)


def test_does_not_fit_rim(world):
    """13: the block must come within 1 cm of the narrow cup's rim, centred over it, and never sink in."""
    rec, scene = oracle_episode(world, 13, 0)
    _check(13, rec, scene, True)
    rows = list(range(len(rec.positions("block"))))
    _check(13, _shift(rec, "block", rows, [0.03, 0, 0]), scene, False)  # never over the opening
    sunk = copy.deepcopy(rec)
    sunk.object_poses[len(rows) // 2, sunk.index("block"), 2] -= 0.03
    _check(13, sunk, scene, False)


def test_book_thresholds(world):
    """14 / 172: folded means a hinge angle above 2.5 rad, open flat below 0.6 rad."""
    rec, scene = oracle_episode(world, 14, 0)
    for value, ok in ((articulated.FOLDED_MIN + 0.02, True), (articulated.FOLDED_MIN - 0.02, False)):
        r = copy.deepcopy(rec)
        r.extras["joints:book"][-1, 0] = value
        _check(14, r, scene, ok)
    rec, scene = oracle_episode(world, 172, 0)
    for value, ok in ((articulated.FLAT_MAX - 0.02, True), (articulated.FLAT_MAX + 0.02, False)):
        r = copy.deepcopy(rec)
        r.extras["joints:book"][-1, 0] = value
        _check(172, r, scene, ok)


def test_overflow_needs_a_ball_in_the_cup_and_one_spilled(world):
    """60: one ball ends in the cup and another that reached the cup ends outside it."""
    rec, scene = oracle_episode(world, 60, 0)
    _check(60, rec, scene, True)
    inside = [i for i in range(3) if handling.in_cup(rec, scene, f"pebble{i}")]
    assert inside
    lifted = _shift(rec, f"pebble{inside[0]}", [-1], [0, 0, 0.03])  # above the rim: the cup is not holding it
    assert not handling.in_cup(lifted, scene, f"pebble{inside[0]}")
    if len(inside) == 1:
        _check(60, lifted, scene, False)


def _tilted(rec, name: str, angle: float):
    """A copy whose final two rows have the object turned by ``angle`` about x (from upright)."""
    out = copy.deepcopy(rec)
    out.object_poses[-2:, out.index(name), 3:] = [math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2)]
    return out


def test_upside_down_threshold(world):
    """164: the cube's top face must point down within 25 deg (cos < -0.9)."""
    rec, scene = oracle_episode(world, 164, 0)
    _check(164, _tilted(rec, "die", math.radians(180 - 23)), scene, True)
    _check(164, _tilted(rec, "die", math.radians(180 - 27)), scene, False)


def test_roll_contact_duration(world):
    """122 rolls the ball with 8+ steps of contact; 22 lets it roll after a 1-5 step push."""
    rec, scene = oracle_episode(world, 122, 0)
    assert rec.contact[1:, rec.index("ball")].sum() >= 8
    short = copy.deepcopy(rec)
    c = np.flatnonzero(short.contact[:, short.index("ball")])
    short.contact[c[5:], short.index("ball")] = False  # only 5 steps of contact left
    _check(122, short, scene, False)
    rec, scene = oracle_episode(world, 22, 0)
    _check(22, rec, scene, True)
    longer = copy.deepcopy(rec)
    k = int(np.flatnonzero(longer.contact[:, longer.index("ball")])[0])
    longer.contact[k:k + 6, longer.index("ball")] = True  # 6 steps: no longer a brief push
    _check(22, longer, scene, False)


# --- 153 / 154: the ball tossed up out of the held cup ---------------------------------------------
def _toss(world, task_id: int):
    rec, scene = oracle_episode(world, task_id, 0)
    k0, k1 = handling.flight(rec)
    return rec, scene, k0, k1


def _above_rim(rec, scene, k0: int, k1: int) -> float:
    return max(handling.ball_in_cup_frame(rec, scene, k)[2] for k in range(k0, k1 + 1)) - scene.half("ball")[2] \
        - handling.rim_height(scene)


def test_toss_flight_is_free_fall(world):
    """153: while it touches nothing the ball falls freely (second differences of its height = -g dt^2)."""
    rec, scene, k0, k1 = _toss(world, 153)
    z = rec.positions("ball")[k0:k1 + 1, 2]
    np.testing.assert_allclose(np.diff(z, 2), -9.81 / 24 ** 2, atol=0.001)
    assert handling.ball_in_toss_cup(rec, scene, 0) and handling.ball_in_toss_cup(rec, scene, -1)


def test_toss_flight_steps_threshold(world):
    """153: the ball must touch nothing for FLIGHT_STEPS steps in a row."""
    rec, scene, k0, k1 = _toss(world, 153)
    assert k1 - k0 + 1 > handling.FLIGHT_STEPS
    for length, ok in ((handling.FLIGHT_STEPS, True), (handling.FLIGHT_STEPS - 1, False)):
        r = copy.deepcopy(rec)
        r.extras["free:ball"][k0 + length:k1 + 1] = 0.0  # the flight cut short: it touches something after
        _check(153, r, scene, ok)


def test_toss_rise_above_rim_threshold(world):
    """153: the flying ball's bottom must rise more than TOSS_RISE above the cup's rim."""
    rec, scene, k0, k1 = _toss(world, 153)
    above = _above_rim(rec, scene, k0, k1)
    rows = list(range(k0, k1 + 1))
    for target, ok in ((handling.TOSS_RISE + 0.002, True), (handling.TOSS_RISE - 0.002, False)):
        _check(153, _shift(rec, "ball", rows, [0, 0, target - above]), scene, ok)


def test_toss_rise_above_launch_threshold(world):
    """153 / 154: the ball's centre must rise more than TOSS_UP above where it last touched the cup."""
    for task_id in (153, 154):
        rec, scene, k0, k1 = _toss(world, task_id)
        z = rec.positions("ball")
        rise = z[k0:k1 + 1, 2].max() - z[k0 - 1, 2]
        for target, ok in ((handling.TOSS_UP + 0.002, True), (handling.TOSS_UP - 0.002, False)):
            _check(task_id, _shift(rec, "ball", [k0 - 1], [0, 0, rise - target]), scene, ok)


def test_toss_must_leave_from_the_cup(world):
    """153: a flight that does not start from the cup (no cup contact the step before) is no toss."""
    rec, scene, k0, _ = _toss(world, 153)
    r = copy.deepcopy(rec)
    r.extras["cup:ball"][k0 - 1] = 0.0
    _check(153, r, scene, False)


def test_catch_endings(world):
    """153: caught = it ends in the cup (below the rim) and never touches the table."""
    rec, scene, _, k1 = _toss(world, 153)
    _check(153, rec, scene, True)
    hit = copy.deepcopy(rec)
    hit.extras["table:ball"][-1] = 1.0
    _check(153, hit, scene, False)
    rim = handling.rim_height(scene)
    rel = handling.ball_in_cup_frame(rec, scene, len(rec.positions("ball")) - 1)[2]
    _check(153, _shift(rec, "ball", [-1], [0, 0, rim - 0.002 - rel]), scene, True)  # just below the rim
    _check(153, _shift(rec, "ball", [-1], [0, 0, rim + 0.002 - rel]), scene, False)  # above it: not in the cup


def test_let_fall_endings(world):
    """154: let fall = from the flight on it never touches the cup, and it ends on the table (bottom < 5 mm)."""
    rec, scene, _, k1 = _toss(world, 154)
    _check(154, rec, scene, True)
    touched = copy.deepcopy(rec)
    touched.extras["cup:ball"][k1 + 1] = 1.0
    _check(154, touched, scene, False)
    bottom = rec.positions("ball")[-1, 2] - scene.half("ball")[2]
    for target, ok in ((handling.ON_TABLE - 0.001, True), (handling.ON_TABLE + 0.001, False)):
        _check(154, _shift(rec, "ball", [-1], [0, 0, target - bottom]), scene, ok)


def test_toss_reset_and_episode_deterministic(world):
    """153: the same seed gives the same scene and the same episode, whatever ran before."""
    inst = instance(world, 153)
    a = inst.reset(7)
    rec_a = inst.run(inst.oracle(a))
    inst.reset(8)
    b = inst.reset(7)
    for name in ("cup", "ball"):
        np.testing.assert_array_equal(a.poses[name], b.poses[name])
    assert inst.run(inst.oracle(b)) == rec_a
