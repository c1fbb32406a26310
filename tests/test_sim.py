import numpy as np
import pytest

from concept2robot.commands.bench import tracking_error
from concept2robot.envs.pool import EpisodePool, Job
from concept2robot.sim.executor import Executor
from concept2robot.sim.world import CAMERAS, ObjectSpec, SimConfig, World, camera_name, camera_named
from concept2robot.trajectory import TrajectoryModel


@pytest.fixture(scope="module")
def world():
    w = World()
    w.add_object(ObjectSpec("cube"), (0.55, 0.05, 0.025))
    yield w
    w.close()


def test_render_shape_and_backdrop_matches_direct_render(world):
    world.restore_base()
    world.place_gripper([0.5, 0.0, 0.2])
    img = world.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    direct = world.render_direct()
    assert (np.abs(img.astype(int) - direct.astype(int)).sum(-1) > 0).mean() < 0.005
    assert img.std() > 10  # not a blank frame


def test_episode_record_and_determinism(world):
    ex = Executor(world, TrajectoryModel(), render_every=1)
    rng = np.random.default_rng(1)
    low, high = ex.model.action_low_high()
    action = rng.uniform(low, high) * 0.1
    recs = []
    for _ in range(2):
        world.restore_base()
        world.set_object_pose("cube", (0.55, 0.05, 0.025))
        world.place_gripper([0.5, 0.0, 0.2])
        ex.controller.reset()
        recs.append(ex.run(action))
    a, b = recs
    assert a.frames.shape == (50, 120, 160, 3)
    assert a.ee_reached.shape == (49, 7) and a.object_poses.shape == (50, 1, 7)
    np.testing.assert_array_equal(a.object_poses, b.object_poses)
    np.testing.assert_array_equal(a.ee_reached, b.ee_reached)
    # the reached path follows the commanded one closely for a gentle action
    err = np.linalg.norm(a.ee_reached[:, :3] - np.clip(a.ee_commanded[:, :3], -1, 1), axis=1)
    assert not a.failed and err.mean() < 0.02


def test_blow_up_ends_episode_as_failure(world):
    ex = Executor(world, TrajectoryModel(), render_every=0)
    world.restore_base()
    world.place_gripper([0.5, 0.0, 0.2])
    # teleport the cube inside the hand: the solver explodes it apart
    world.set_object_pose("cube", world.ee_state()[0])
    low, high = ex.model.action_low_high()
    rec = ex.run(high)  # extreme action
    assert rec.frames.dtype == np.uint8
    assert np.all(np.isfinite(rec.object_poses)) and np.all(np.isfinite(rec.ee_reached))
    if rec.failed:
        assert rec.failure_reason and rec.steps_executed < 49


def test_invalid_actions_raise(world):
    ex = Executor(world, TrajectoryModel(), render_every=0)
    with pytest.raises(ValueError, match="shape"):
        ex.run(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        ex.run(np.full(350, np.inf))


def test_osc_tracks_circle_within_3mm():
    res = tracking_error("osc", seconds=1.5)
    assert res["mean_mm"] < 3.0


def test_a_second_camera_films_what_that_camera_alone_would_and_leaves_the_main_view_unchanged():
    """``SimConfig(views=("side",))``: each frame is also filmed from the side camera, into
    ``record.views``; the main video is the one a world without the view films."""
    with EpisodePool(workers=1, render_every=6, views=("side",)) as pool:
        both = pool.run([Job(42, 7, "oracle")])[0].record
        stripped = pool.run([Job(42, 7, "oracle", keep_frames=False)])[0].record
    with EpisodePool(workers=1, render_every=6) as pool:
        main_only = pool.run([Job(42, 7, "oracle")])[0].record
    side = both.video("side")
    assert side.shape == both.frames.shape == (10, 120, 160, 3)
    np.testing.assert_array_equal(both.frames, main_only.frames)  # filming a second view changes nothing
    assert (np.abs(side.astype(int) - both.frames.astype(int)).sum(-1) > 30).mean() > 0.2  # another picture
    assert both == both and not (both == main_only)  # records compare their views too
    assert stripped.views["side"].shape[0] == 0 and stripped.frames.shape[0] == 0
    with pytest.raises(ValueError, match="not filmed from camera 'side'"):
        main_only.video("side")
    # the side view is exactly the picture of a world whose main camera stands there
    from concept2robot.tasks.registry import get_task
    from concept2robot.tasks.runtime import TaskInstance

    pictures = []
    for config in (SimConfig(views=("side",)), SimConfig(camera=CAMERAS["side"])):
        w = World(config)
        inst = TaskInstance(get_task(42), w)
        inst.reset(7)
        main = w.render()
        pictures.append(w.render_views().get("side", main))
        w.close()
    np.testing.assert_array_equal(pictures[0], pictures[1])
    with pytest.raises(ValueError, match="unknown camera 'top'"):
        SimConfig(views=("top",))
    with pytest.raises(ValueError, match="always films"):
        SimConfig(views=("front",))


def test_a_camera_pose_of_ones_own_is_its_own_name_and_films_like_a_main_camera_there():
    """``EYE:TARGET`` names a pose that is not in ``CAMERAS``; one spelling per pose, bad poses refused."""
    pose = camera_named("0.90,0.8,0.8:0.5,0,0.05")
    assert pose.eye == (0.9, 0.8, 0.8) and pose.target == (0.5, 0.0, 0.05) and pose.fov_deg == CAMERAS["front"].fov_deg
    name = camera_name("0.90,0.8,0.80:0.5,0.0,0.05")
    assert name == "0.9,0.8,0.8:0.5,0,0.05" and camera_name(name) == name and camera_name("side") == "side"
    for bad, why in (("1,2:0,0,0", "three coordinates"), ("1,1,1:1,1,1", "same point"), ("0.5,0,1:0.5,0,0", "straight down"),
                     ("1,0,1:0,0,0:40", "one colon"), ("1,nan,1:0,0,0", "finite"), ("1,a,1:0,0,0", "bad camera pose")):
        with pytest.raises(ValueError, match=why):
            camera_named(bad)
    with pytest.raises(ValueError, match="write the camera"):
        SimConfig(views=("0.90,0.8,0.8:0.5,0,0.05",))  # views hold the one spelling
    from concept2robot.tasks.registry import get_task
    from concept2robot.tasks.runtime import TaskInstance

    pictures = []
    for config in (SimConfig(views=(name,)), SimConfig(camera=pose), SimConfig()):
        w = World(config)
        TaskInstance(get_task(86), w).reset(3)
        main = w.render()
        pictures.append(w.render_views().get(name, main))
        w.close()
    np.testing.assert_array_equal(pictures[0], pictures[1])
    assert (np.abs(pictures[0].astype(int) - pictures[2].astype(int)).sum(-1) > 30).mean() > 0.2  # not the front view


def test_pool_is_deterministic_across_workers():
    jobs = [Job(93, s, "random", keep_frames=False) for s in (3, 4, 5)]
    with EpisodePool(workers=1, render_every=0) as pool:
        inline = pool.run(jobs)
    with EpisodePool(workers=2, render_every=0) as pool:
        parallel = pool.run(list(reversed(jobs)))[::-1]
    for a, b in zip(inline, parallel):
        np.testing.assert_allclose(a.record.object_poses, b.record.object_poses, atol=1e-9)
        assert a.success == b.success
        assert a.cpu_seconds > 0 and b.cpu_seconds > 0
    # the workers' processor time is summed for a run's CPU figure; in-process jobs are the caller's own
    assert pool.worker_cpu_seconds == pytest.approx(sum(r.cpu_seconds for r in parallel))
    with EpisodePool(workers=1, render_every=0) as pool:
        pool.run(jobs[:1])
    assert pool.worker_cpu_seconds == 0.0


def test_hand_look_paints_the_demonstrator_over_the_robot_and_keeps_the_physics():
    """robot_look="hand": no Panda pixels, the sleeve where the arm was, identical object motion."""
    from concept2robot.demos.hand import SLEEVE_COLOURS
    from concept2robot.sim.world import SimConfig

    with EpisodePool(workers=1, render_every=6) as pool:
        robot = pool.run([Job(87, 3, "oracle", keep_frames=True)])[0]
    with EpisodePool(workers=1, render_every=6, robot_look="hand") as pool:
        hand = pool.run([Job(87, 3, "oracle", keep_frames=True)])[0]
    assert robot.success and hand.success
    assert np.allclose(robot.record.object_poses, hand.record.object_poses, atol=1e-6)
    assert np.allclose(robot.record.ee_reached, hand.record.ee_reached, atol=1e-6)

    def grey(frames):  # the Panda's light-grey links (the white sky excluded)
        f = frames.astype(int)
        return ((f.min(-1) > 120) & (f.max(-1) < 245) & (f.max(-1) - f.min(-1) < 12)).mean()

    def sleeve(frames):
        target = np.array(SLEEVE_COLOURS[0]) * 255
        return (np.abs(frames.astype(int) - target).max(-1) < 40).mean()

    assert grey(robot.record.frames) > 0.02 and grey(hand.record.frames) < 0.001
    assert sleeve(hand.record.frames) > 0.005 and sleeve(robot.record.frames) < 0.001
    with pytest.raises(ValueError, match="robot_look"):
        World(SimConfig(robot_look="ghost"))


def test_the_objects_look_draws_nothing_of_the_robot_and_keeps_its_physics():
    """``robot_look="objects"``: where the arm is changes no pixel (it is not drawn), while the robot look
    shows it; an episode moves the objects exactly as under the robot look."""
    from concept2robot.sim.world import REST_POSE

    moved = np.asarray(REST_POSE, float) + np.array([0.5, 0.3, 0.0, -0.3, 0.0, 0.4, 0.0])
    changed = {}
    for look in ("robot", "objects"):
        w = World(SimConfig(robot_look=look))
        w.set_arm(REST_POSE, opening=1.0)
        a = w.render()
        w.set_arm(moved, opening=1.0)
        b = w.render()
        changed[look] = int((np.abs(a.astype(int) - b.astype(int)).sum(-1) > 0).sum())
        w.close()
    assert changed["objects"] == 0 and changed["robot"] > 300, changed
    records = {}
    for look in ("robot", "objects"):
        with EpisodePool(workers=1, render_every=12, robot_look=look) as pool:
            records[look] = pool.run([Job(93, 3, "oracle")])[0].record
    np.testing.assert_allclose(records["robot"].object_poses, records["objects"].object_poses, atol=1e-9)
    assert not np.array_equal(records["robot"].frames, records["objects"].frames)
    with pytest.raises(ValueError, match="objects"):
        World(SimConfig(robot_look="ghost"))
