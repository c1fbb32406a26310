"""Hand demonstrations: Sth-Sth layout, kept only on success, deterministic, resumable; the hand's own ways
(HandDemo) for the tasks its stiff drive and fixed fingers could not do with the robot's script."""
import json

import numpy as np
import pytest

from concept2robot.demos.generate import ID_STRIDE, DemoConfig, _randomise_objects, _time_warp, attempt, generate, perform
from concept2robot.demos.sthsth import SthSthDataset
from concept2robot.demos.video_io import read_video
from concept2robot.tasks.registry import get_task
from concept2robot.tasks.spec import KeyPose


def test_generate_resume_and_layout(tmp_path):
    root = tmp_path / "demos"
    stats = generate(root, [93, 45], DemoConfig(per_task=2, workers=1), progress=False)
    assert stats["93"]["kept"] == 2 and stats["45"]["kept"] == 2
    train = json.loads((root / "train.json").read_text())
    assert {e["template"] for e in train} == {"Pushing [something] from left to right", "Moving [something] up"}
    assert all(e["label"] != e["template"] and len(e["placeholders"]) == 1 for e in train)
    first_ids = sorted(e["id"] for e in train)
    frames = read_video(root / "videos" / f"{first_ids[0]}.webm")
    assert frames.shape[1:] == (120, 160, 3) and frames.shape[0] >= 40
    # resume: asking for more keeps what exists and adds the next attempts
    generate(root, [93, 45], DemoConfig(per_task=5, workers=1), progress=False)
    entries = json.loads((root / "train.json").read_text()) + json.loads((root / "validation.json").read_text())
    ids = sorted(e["id"] for e in entries)
    assert set(first_ids) <= set(ids) and len(ids) == 10
    assert sum(1 for e in entries if int(e["id"]) // ID_STRIDE == 93) == 5
    ds = SthSthDataset(root, "validation", clip_len=8, size=64)
    assert len(ds) == 2 and sorted(ds.targets()) == [45, 93]


def test_attempt_is_deterministic_and_robot_free():
    a, b = attempt(94, 3, 0), attempt(94, 3, 0)
    assert a["success"] == b["success"] and a["placeholders"] == b["placeholders"]
    if a["success"]:
        np.testing.assert_array_equal(a["frames"], b["frames"])
    c = attempt(94, 4, 0)
    assert c["placeholders"] != a["placeholders"] or not np.array_equal(c["frames"], a["frames"])


# --- the hand's demonstrations of the harder tasks (HandDemo) -------------------------------------------
FIXED = (14, 53, 54, 55, 58, 60, 148, 156, 158, 164, 172, 173, 153, 154)


@pytest.mark.parametrize("task_id", FIXED)
def test_hand_demonstrates_hard_tasks(task_id):
    """Tasks whose demonstrations used to fail (yield < 0.5): at least 2 of 3 attempts now pass the predicate."""
    kept = 0
    for index in range(3):
        record, scene, spec, _ = perform(task_id, index, 0, render_every=0)
        kept += (not record.failed) and bool(spec.success(record, scene))
    assert kept >= 2


def test_hand_takes_the_nearest_object():
    """148: the block inside the bin is grasped, not the bin (both centres are within the fingers' reach)."""
    record, _, _, _ = perform(148, 0, 0, render_every=0)
    assert record.held[-1, record.index("block")] and not record.held[:, record.index("bin")].any()


def test_hand_pinch_turns_the_book():
    """14: the open hand comes down on the knob, pinches it and carries the leaf over (hinge > 2.5 rad)."""
    record, scene, spec, _ = perform(14, 0, 0, render_every=0)
    hinge = record.extras["joints:book"][:, 0]
    assert hinge[0] < 0.1 and hinge[-1] > 2.5 and spec.success(record, scene)


def test_keep_shape_and_shift_timing():
    """Kept objects change colour only; "shift" timing delays the keys by whole control steps."""
    base = get_task(53)
    spec, words = _randomise_objects(base, np.random.default_rng(5))
    for a, b in zip(base.objects, spec.objects):
        assert (a.shape, a.size) == (b.shape, b.size) and words[a.name] == f"{words[a.name].split()[0]} cube"
    keys = [KeyPose(0.1, (0, 0, 0), 0.0), KeyPose(0.3, (0, 0, 0), 0.0)]
    for factor in (0.8, 1.0, 1.15):
        shifted = _time_warp(keys, factor, "shift")
        delay = shifted[0].t - 0.1
        assert abs(shifted[1].t - shifted[0].t - 0.2) < 1e-12 and abs(delay * 49 - round(delay * 49)) < 1e-9
    assert _time_warp(keys, 1.15, "shift")[0].t == pytest.approx(0.1 + 5 / 49)


def test_background_clips_show_the_hand_moving_and_nothing_else(tmp_path):
    """Background clips: only in empty-handed task scenes, no template, resumable; re-performed, the hand
    moved and no object moved or was touched."""
    from concept2robot.demos.generate import BACKGROUND_BASE, attempt_background, background_tasks

    assert background_tasks([93, 45, 47, 86]) == [93, 47]  # 45 and 86 start holding the object
    root = tmp_path / "demos"
    stats = generate(root, [93, 45], DemoConfig(per_task=1, workers=1, background_per_task=2), progress=False)
    assert stats["background 93"]["kept"] == 2 and "background 45" not in stats
    bg = json.loads((root / "background.json").read_text())
    assert len(bg) == 2 and all(set(e) == {"id"} and int(e["id"]) // ID_STRIDE == BACKGROUND_BASE + 93 for e in bg)
    generate(root, [93, 45], DemoConfig(per_task=1, workers=1, background_per_task=3), progress=False)
    bg2 = json.loads((root / "background.json").read_text())
    assert [e["id"] for e in bg2[:2]] == [e["id"] for e in bg] and len(bg2) == 3
    ds = SthSthDataset(root, "background", clip_len=8, size=64)
    assert len(ds) == 3 and ds.targets() == [-1, -1, -1]
    index = int(bg[0]["id"]) % ID_STRIDE
    record, _, spec, _ = perform(93, index, 0, kind="background")
    cube = record.positions("cube")
    assert np.abs(cube - cube[0]).max() < 0.01 and not record.contact.any()
    assert np.linalg.norm(record.ee_positions - record.ee_positions[0], axis=1).max() > 0.08
    assert attempt_background(93, index, 0)["success"]
    frames = read_video(root / "videos" / f"{bg[0]['id']}.webm")
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.5  # the hand moved on screen


def test_near_miss_clips_turn_the_task_motion_off_its_direction_and_fail_the_predicate(tmp_path):
    """Near misses: the task's own motion turned 40-80 degrees about its anchor object; kept (in the
    background split) only when an object moved and the task's predicate fails. A motion that turning
    cannot spoil (45 lifts the cube straight up) yields none."""
    from concept2robot.demos.generate import NEAR_MISS_BASE, attempt_near_miss, clip_kind
    from concept2robot.tasks import predicates as P

    root = tmp_path / "demos"
    stats = generate(root, [86, 45], DemoConfig(per_task=1, workers=1, near_miss_per_task=2, max_attempts_factor=2),
                     progress=False)
    assert stats["near_miss 86"]["kept"] == 2 and stats["near_miss 45"]["kept"] == 0
    bg = json.loads((root / "background.json").read_text())
    assert len(bg) == 2 and all(clip_kind(int(e["id"]) // ID_STRIDE) == ("near_miss", 86) for e in bg)
    index = int(bg[0]["id"]) % ID_STRIDE
    demo, scene, spec, _ = perform(86, index, 0, render_every=0)
    miss, miss_scene, _, _ = perform(86, index, 0, render_every=0, kind="near_miss")
    assert spec.success(demo, scene) and not spec.success(miss, miss_scene)
    d_demo, d_miss = P.displacement(demo, "cube")[:2], P.displacement(miss, "cube")[:2]
    turn = np.degrees(np.arccos(d_demo @ d_miss / np.linalg.norm(d_demo) / np.linalg.norm(d_miss)))
    assert 30 < turn < 90 and np.linalg.norm(d_miss) > 0.05  # the same pull, turned
    assert attempt_near_miss(86, index, 0)["success"] and NEAR_MISS_BASE + 86 == int(bg[0]["id"]) // ID_STRIDE
    with pytest.raises(ValueError, match="clip kind"):
        perform(86, 0, 0, render_every=0, kind="nearmiss")


def test_near_miss_turn_range_is_honoured_and_one_data_set_keeps_one_range(tmp_path):
    """``near_miss_turn`` sets how far near misses turn the motion; a data set records its range and
    refuses near misses of another one (a resumed run must not mix two); a bad range is refused."""
    from concept2robot.demos.generate import check_near_miss_turn, near_miss_motion
    from concept2robot.tasks.spec import KeyPose

    rng = np.random.default_rng(0)
    pivot, start = np.array([0.5, 0.0, 0.1]), np.array([0.5, 0.0, 0.1])
    keys = [KeyPose(0.6, pivot + [0.0, 0.17, 0.0], 0.0)]
    for _ in range(20):
        _, turned = near_miss_motion(keys, start, pivot, rng, (32.0, 36.0))
        d = (np.asarray(turned[0].pos) - pivot)[:2]
        angle = np.degrees(np.arccos(d @ [0.0, 1.0] / np.linalg.norm(d)))
        assert 32.0 - 1e-6 <= angle <= 36.0 + 1e-6 and abs(np.linalg.norm(d) - 0.17) < 1e-9
    check_near_miss_turn(tmp_path, DemoConfig(near_miss_per_task=2, near_miss_turn=(32.0, 60.0)))
    assert json.loads((tmp_path / "near_miss.json").read_text())["turn_degrees"] == [32.0, 60.0]
    check_near_miss_turn(tmp_path, DemoConfig(near_miss_per_task=4, near_miss_turn=(32.0, 60.0)))  # resuming: fine
    with pytest.raises(ValueError, match="near-miss-turn"):
        check_near_miss_turn(tmp_path, DemoConfig(near_miss_per_task=2))
    with pytest.raises(ValueError, match="near_miss_turn"):
        DemoConfig(near_miss_turn=(60.0, 30.0))


def test_raised_near_misses_do_the_put_in_the_air_and_a_data_set_keeps_one_kind(tmp_path):
    """``near_miss_raise``: the task's motion lifted 12-30 cm with the gripper never opening, so a put
    (104) ends with the block held high beside the box, failing the predicate; kept as a near miss.
    A data set of turned near misses refuses raised ones."""
    from concept2robot.demos.generate import attempt_near_miss, check_near_miss_turn

    raise_range = (0.12, 0.3)
    demo, scene, spec, _ = perform(104, 0, 0, render_every=0)
    miss, miss_scene, _, _ = perform(104, 0, 0, render_every=0, kind="near_miss", raise_range=raise_range)
    assert spec.success(demo, scene) and not spec.success(miss, miss_scene)
    assert not demo.held[-1, spec.object_names.index("block")]  # the put lets go ...
    assert miss.held[-1, spec.object_names.index("block")]  # ... the raised one never does
    lift = miss.positions("block")[-1, 2] - demo.positions("block")[-1, 2]
    assert 0.12 < lift < 0.3 + 0.08 + 0.01  # raised, plus the lift-away that no longer leaves the block behind
    assert attempt_near_miss(104, 0, 0, raise_range=raise_range)["success"]
    check_near_miss_turn(tmp_path, DemoConfig(near_miss_per_task=2))
    with pytest.raises(ValueError, match="near-miss-raise"):
        check_near_miss_turn(tmp_path, DemoConfig(near_miss_per_task=2, near_miss_raise=raise_range))
    with pytest.raises(ValueError, match="near_miss_raise"):
        DemoConfig(near_miss_raise=(0.3, 0.1))
    # raised 0 m: the motion itself, never letting go (the put probe's hold_on)
    held, held_scene, _, _ = perform(104, 0, 0, render_every=0, kind="near_miss", raise_range=(0.0, 0.0))
    assert held.held[-1, spec.object_names.index("block")] and not spec.success(held, held_scene)
    assert abs(held.positions("block")[-1, 2] - miss.positions("block")[-1, 2]) > 0.1


def test_scaled_near_misses_carry_short_along_the_same_line_and_a_data_set_keeps_one_kind(tmp_path):
    """``near_miss_scale``: 42's carry towards the box ("Moving something closer to something") scaled to
    0.3-0.75 of its reach, along the same line and at the same height, so the gap shrinks by less than the
    predicate's 10 cm; kept as a near miss. Raised and scaled together are refused, and a data set of
    turned near misses refuses scaled ones."""
    from concept2robot.demos.generate import attempt_near_miss, check_near_miss_turn, scaled_motion
    from concept2robot.tasks import predicates as P

    pivot = np.array([0.5, 0.2, 0.1])
    keys = [KeyPose(0.3, pivot + [0.0, 0.0, 0.05], 0.0), KeyPose(0.6, pivot + [0.0, -0.12, 0.02], 1.0)]
    rng = np.random.default_rng(0)
    for _ in range(10):
        near, far = scaled_motion(keys, pivot, rng, (0.3, 0.75))
        assert np.allclose(near.pos, keys[0].pos)  # over the object it starts at: unmoved
        reach = np.asarray(far.pos) - pivot
        assert 0.3 * 0.12 - 1e-9 <= -reach[1] <= 0.75 * 0.12 + 1e-9 and abs(reach[0]) < 1e-12
        assert abs(far.pos[2] - keys[1].pos[2]) < 1e-12 and far.opening == 1.0  # height and gripper kept
    scale = (0.3, 0.75)
    demo, scene, spec, _ = perform(42, 0, 0, render_every=0)
    miss, miss_scene, _, _ = perform(42, 0, 0, render_every=0, kind="near_miss", scale_range=scale)
    assert spec.success(demo, scene) and not spec.success(miss, miss_scene)
    d_demo, d_miss = P.displacement(demo, "block")[:2], P.displacement(miss, "block")[:2]
    assert d_demo @ d_miss / np.linalg.norm(d_demo) / np.linalg.norm(d_miss) > 0.98  # the same line ...
    assert 0.2 * np.linalg.norm(d_demo) < np.linalg.norm(d_miss) < 0.85 * np.linalg.norm(d_demo)  # ... short
    assert attempt_near_miss(42, 0, 0, scale_range=scale)["success"]
    with pytest.raises(ValueError, match="not both"):
        DemoConfig(near_miss_raise=(0.0, 0.0), near_miss_scale=scale)
    with pytest.raises(ValueError, match="near_miss_scale"):
        DemoConfig(near_miss_scale=(0.8, 0.3))
    check_near_miss_turn(tmp_path, DemoConfig(near_miss_per_task=2))
    with pytest.raises(ValueError, match="near-miss-scale"):
        check_near_miss_turn(tmp_path, DemoConfig(near_miss_per_task=2, near_miss_scale=scale))


def test_varied_motion_keeps_the_gripper_sequence_and_the_order_and_varies_the_path():
    """``varied_motion`` skips only via-points (keys that keep the gripper as it was), so every grasp and
    release stays; key poses stay in time order, a minimum gap apart; over many draws it skips a
    via-point, takes a detour and moves each pose by about 1 cm, and one draw is reproducible."""
    from concept2robot.demos.generate import (MIN_KEY_GAP, VARIETY_DROP, VARIETY_DETOUR, VARIETY_JITTER,
                                              varied_motion)

    start = np.array([0.5, 0.18, 0.1])
    keys = [KeyPose(0.38, [0.6, 0.0, 0.1], 0.0), KeyPose(0.55, [0.6, 0.0, 0.02], 0.0),
            KeyPose(0.63, [0.6, 0.0, 0.02], 1.0), KeyPose(0.78, [0.6, 0.0, 0.12], 1.0)]

    def changes(ks):  # the gripper commands in order, repeats merged
        seq = [0.0] + [k.opening for k in ks]
        return [o for i, o in enumerate(seq) if i == 0 or o != seq[i - 1]]

    lengths, shifts = [], []
    for i in range(300):
        out = varied_motion(keys, start, 0.0, np.random.default_rng(i))
        times = [k.t for k in out]
        assert times[0] >= MIN_KEY_GAP - 1e-9 and times[-1] <= 0.97 + 1e-9
        assert np.all(np.diff(times) >= MIN_KEY_GAP - 1e-9)
        assert changes(out) == [0.0, 1.0]
        lengths.append(len(out))
        if len(out) == len(keys):  # neither skipped nor added (or both): compare pose by pose
            shifts.extend(np.linalg.norm(np.asarray(a.pos) - np.asarray(b.pos)) for a, b in zip(out, keys))
    lengths = np.array(lengths)
    assert 0.5 * VARIETY_DROP * (1 - VARIETY_DETOUR) < np.mean(lengths == 3) < 1.5 * VARIETY_DROP
    assert 0.5 * VARIETY_DETOUR * (1 - VARIETY_DROP) < np.mean(lengths == 5) < 1.5 * VARIETY_DETOUR
    assert VARIETY_JITTER < np.median(shifts) < 4 * VARIETY_JITTER
    a = varied_motion(keys, start, 0.0, np.random.default_rng(7))
    b = varied_motion(keys, start, 0.0, np.random.default_rng(7))
    assert [k.t for k in a] == [k.t for k in b]


def test_varied_demonstrations_share_the_scene_and_a_data_set_keeps_one_kind(tmp_path):
    """With ``variety`` the same attempt has the same scene (objects, start) and a different motion, still
    judged by the task's predicate; a data set records its kind and refuses the other one."""
    from concept2robot.demos.generate import check_motion_style

    plain, scene, spec, _ = perform(105, 1, 0, render_every=0)
    varied, varied_scene, _, _ = perform(105, 1, 0, render_every=0, variety=True)
    np.testing.assert_allclose(plain.object_poses[0], varied.object_poses[0])
    assert not np.allclose(plain.ee_positions, varied.ee_positions, atol=2e-3)
    assert spec.success(plain, scene)
    check_motion_style(tmp_path, DemoConfig(motion_variety=True))
    assert json.loads((tmp_path / "motion.json").read_text()) == {"motion_variety": True}
    check_motion_style(tmp_path, DemoConfig(motion_variety=True))  # resuming: fine
    with pytest.raises(ValueError, match="motion-variety"):
        check_motion_style(tmp_path, DemoConfig())
    old = tmp_path / "old"
    old.mkdir()
    (old / "yield.json").write_text("{}")  # a data set from before motion.json: scripted
    with pytest.raises(ValueError, match="motion-variety"):
        check_motion_style(old, DemoConfig(motion_variety=True))


def test_demonstrations_filmed_from_the_side_do_the_same_motion_and_a_data_set_keeps_one_camera(tmp_path):
    from concept2robot.demos.generate import dataset_camera

    front, _, _, _ = perform(93, 2, 0)
    side, _, _, _ = perform(93, 2, 0, camera="side")
    np.testing.assert_array_equal(front.object_poses, side.object_poses)  # the same scene and motion
    assert (np.abs(front.frames[0].astype(int) - side.frames[0].astype(int)).sum(-1) > 30).mean() > 0.2
    with pytest.raises(ValueError, match="unknown camera"):
        DemoConfig(camera="top")
    root = tmp_path / "side"
    generate(root, [93], DemoConfig(per_task=1, workers=1, camera="side"), progress=False)
    assert dataset_camera(root) == "side" and dataset_camera(tmp_path) is None  # no data set: does not say
    with pytest.raises(ValueError, match="--camera"):
        generate(root, [93], DemoConfig(per_task=2, workers=1), progress=False)
    # a pose of one's own: one spelling, so the data set and a second spelling of it agree
    assert DemoConfig(camera="0.90,0.8,0.8:0.5,0,0.05").camera == "0.9,0.8,0.8:0.5,0,0.05"
    with pytest.raises(ValueError, match="bad camera pose"):
        DemoConfig(camera="0.9,0.8:0.5,0,0.05")


def test_generate_command_counts_what_this_run_made_when_resumed(tmp_path, capsys):
    """`c2r demos generate --json`: ``made`` and ``made_unlabelled`` count the clips this run added, so a
    resumed data set's rate is not its whole size over one run's time; ``unlabelled`` lists only this run's
    tasks' background and near-miss rows."""
    from concept2robot.cli import main

    out = tmp_path / "d"
    base = ["demos", "generate", "--out", str(out), "--tasks", "42", "--near-miss-scale", "0.3", "0.75",
            "--workers", "1", "--json"]
    assert main([*base, "--per-task", "1", "--near-miss-per-task", "1"]) == 0
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (first["kept"], first["made"], first["made_unlabelled"]) == (1, 1, 1)
    assert main([*base, "--per-task", "2", "--near-miss-per-task", "1"]) == 0
    second = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (second["kept"], second["made"], second["made_unlabelled"]) == (2, 1, 0)
    assert list(second["unlabelled"]) == ["near_miss 42"] and second["unlabelled"]["near_miss 42"]["kept"] == 1


def test_a_hidden_actor_moves_the_objects_alike_unseen_and_a_data_set_keeps_one_way(tmp_path):
    """``hide_actor``: the same scene and physics as a drawn hand, but between the first and the last frame
    only what the objects did changes pixels; a data set records it (``actor.json``) and refuses the other way."""
    from concept2robot.demos.generate import dataset_actor

    shown, _, _, _ = perform(93, 2, 0)
    hidden, _, _, _ = perform(93, 2, 0, hide_actor=True)
    np.testing.assert_allclose(shown.object_poses, hidden.object_poses, atol=1e-9)

    def changed(frames) -> int:  # pixels that differ from the first frame in any later frame
        f = frames.astype(int)
        return int((np.abs(f[1:] - f[:1]).sum(-1) > 30).any(0).sum())

    assert changed(hidden.frames) * 3 < changed(shown.frames), (changed(hidden.frames), changed(shown.frames))
    assert changed(hidden.frames) > 10  # the pushed cube still shows
    root = tmp_path / "hidden"
    generate(root, [93], DemoConfig(per_task=1, workers=1, hide_actor=True), progress=False)
    assert dataset_actor(root) == "hidden" and dataset_actor(tmp_path) == "hand"
    with pytest.raises(ValueError, match="--hide-actor"):
        generate(root, [93], DemoConfig(per_task=2, workers=1), progress=False)


def test_merge_joins_near_misses_made_two_ways_and_keeps_each_clip_kind(tmp_path):
    """Two data sets of task 104 (hold-on near misses, turned ones) merged into one: every clip is there
    once, in its split, with a video; colliding ids move to the next free attempt of their own block, so a
    near miss still names the task it spoils; the classifier's data set reads it; generate refuses to
    resume it, and sources filmed from another camera are refused."""
    from concept2robot.demos.generate import NEAR_MISS_BASE, clip_kind
    from concept2robot.demos.merge import merge_datasets
    from concept2robot.rewards.training import _NearMissTargets

    held, turned = tmp_path / "held", tmp_path / "turned"
    generate(held, [104], DemoConfig(per_task=1, workers=1, near_miss_per_task=2, near_miss_raise=(0.0, 0.0)),
             progress=False)
    generate(turned, [104], DemoConfig(per_task=1, workers=1, near_miss_per_task=2, max_attempts_factor=3),
             progress=False)
    out = tmp_path / "both"
    summary = merge_datasets([held, turned], out)
    splits = {s: json.loads((out / f"{s}.json").read_text()) for s in ("train", "validation", "background")
              if (out / f"{s}.json").exists()}
    ids = [e["id"] for es in splits.values() for e in es]
    assert len(ids) == len(set(ids)) == sum(summary["clips"].values())
    assert len(splits["background"]) == 4 and sum(len(es) for s, es in splits.items() if s != "background") == 2
    assert all((out / "videos" / f"{i}.webm").exists() for i in ids)
    assert summary["moved"] >= 3  # the second source's demo and both near misses collided with the first's
    assert all(clip_kind(int(e["id"]) // ID_STRIDE) == ("near_miss", 104) for e in splits["background"])
    record = json.loads((out / "merged.json").read_text())
    assert [s["near_miss"] for s in record["sources"]] == [{"raise_m": [0.0, 0.0]}, {"turn_degrees": [40.0, 80.0]}]
    bg = _NearMissTargets(SthSthDataset(out, "background", clip_len=4, size=32, short_side=40))
    assert bg.near_misses == 4 and bg[0] is not None and bg[0][1] == 104
    with pytest.raises(ValueError, match="merged data set"):
        generate(out, [104], DemoConfig(per_task=2, workers=1), progress=False)
    with pytest.raises(ValueError, match="not empty"):
        merge_datasets([held, turned], out)
    side = tmp_path / "side"
    generate(side, [93], DemoConfig(per_task=1, workers=1, camera="side"), progress=False)
    with pytest.raises(ValueError, match="filmed differently"):
        merge_datasets([held, side], tmp_path / "mixed")
    assert NEAR_MISS_BASE + 104 == int(splits["background"][0]["id"]) // ID_STRIDE
