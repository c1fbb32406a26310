"""A short real stage-1 run: trains, checkpoints, resumes where it stopped, evaluates."""
import json
import re

import numpy as np
import pytest
import torch

from concept2robot.cli import main
from concept2robot.learn.ddpg import STAGE1_ACTION_COST, STAGE1_GRIPPER_COST
from concept2robot.envs.pool import EpisodePool
from concept2robot.learn.single_task import (EVAL_SEED_BASE, InitialScenes, SingleTaskConfig, evaluate_policy,
                                             load_policy, stage1_ddpg_config)


def test_train_resume_eval(tmp_path, capsys):
    run = tmp_path / "run"
    args = ["train", "single", "--task", "45", "--reward", "success", "--warmup", "8", "--eval-every", "16",
            "--eval-episodes", "4", "--workers", "1", "--out", str(run), "--json"]
    assert main(args + ["--episodes", "16"]) == 0
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert first["episodes"] == 16
    for name in ("config.json", "last.pt", "best.pt", "selected.pt", "replay.npz", "metrics.jsonl"):
        assert (run / name).exists(), name
    saved = json.loads((run / "config.json").read_text())
    # c2r train single's defaults are stage 1's measured configuration, the noise decaying over the run
    assert saved["ddpg"] == stage1_ddpg_config(16, "success", warmup_episodes=8).to_dict()
    assert saved["updates_per_episode"] == SingleTaskConfig().updates_per_episode
    assert main(args + ["--episodes", "32"]) == 0  # resumes, does not restart
    assert json.loads((run / "config.json").read_text())["ddpg"]["noise_decay_episodes"] == 32
    second = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert second["episodes"] == 32 and len(second["curve"]) == 2
    assert [c["episode"] for c in second["curve"]] == [16, 32]
    # the wall clock adds up over both legs of the resumed run
    assert 0 < first["curve"][0]["wall_s"] == second["curve"][0]["wall_s"] < second["curve"][1]["wall_s"]
    assert second["wall_hours"] * 3600 >= second["curve"][1]["wall_s"]
    assert 0 < first["cpu_hours"] < second["cpu_hours"]  # processor time adds up over the legs too
    # which code trained it: this checkout's commit (the tests run from a git checkout)
    assert re.fullmatch(r"[0-9a-f]{7,}(-dirty)?", second["code_version"]), second["code_version"]
    learner, ckpt = load_policy(run, "last")
    assert ckpt["state"]["stage"] == "forces" and learner.episodes == 32
    # the selected checkpoint is the evaluation with the highest validation reward (first of ties),
    # and the summary reports that evaluation's test figures
    curve = second["curve"]
    chosen = max(range(len(curve)), key=lambda i: (curve[i]["validation_reward"], -i))
    assert second["selected"]["episode"] == curve[chosen]["episode"]
    assert second["selected_success"] == curve[chosen]["success_rate"]
    selected, sel_ckpt = load_policy(run, "selected")
    assert sel_ckpt["loaded_from"] == "selected.pt" and selected.episodes == curve[chosen]["episode"]
    assert load_policy(run)[1]["loaded_from"] == "last.pt"  # the default: the final policy, as the benchmarks report
    assert main(["eval", "--policy", str(run), "--episodes", "4", "--workers", "1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["task"] == 45 and res["episodes"] == 4 and 0.0 <= res["success_rate"] <= 1.0
    assert res["checkpoint"] == "last"
    assert res["reference_success_rate"] is None  # 45 is not a Table I task
    assert main(["eval", "--policy", str(run), "--episodes", "2", "--workers", "1", "--checkpoint", "selected",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["checkpoint"] == "selected"
    # on a Table I task the reference implementation's predicate is reported too, and it is looser
    assert main(["eval", "--policy", str(run), "--task", "87", "--episodes", "4", "--workers", "1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["task"] == 87 and 0.0 <= res["success_rate"] <= res["reference_success_rate"] <= 1.0
    # --per-episode: one row per scene that adds up to the summary and says what happened to the cube
    assert main(["eval", "--policy", str(run), "--task", "87", "--episodes", "3", "--workers", "1", "--json",
                 "--per-episode"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    rows = res["per_episode"]
    assert [r["seed"] for r in rows] == [EVAL_SEED_BASE + i for i in range(3)]
    assert np.mean([r["success"] for r in rows]) == res["success_rate"]
    assert np.mean([r["reference_success"] for r in rows]) == res["reference_success_rate"]
    for r in rows:
        cube = r["objects"]["cube"]
        assert len(r["goal"]) == 7 and len(cube["displacement"]) == 3 and isinstance(cube["held_at_end"], bool)
        assert cube["max_rise"] >= max(cube["displacement"][2], 0.0) - 1e-4  # the end is one of the heights
        # 87's predicate needs the cube held, moved more than 10 cm left (-y) and never lifted 3 cm
        assert not r["success"] or (cube["held_at_end"] and cube["displacement"][1] < -0.1
                                    and cube["max_rise"] < 0.03)
    # scene by scene (benchmarks/cem_probe.py): the per-episode record agrees with the summary, and the
    # actor-only actions are the actor's deterministic ones on those scenes
    scenes = InitialScenes(45)
    with EpisodePool(workers=1, render_every=0, goal_only=learner.config.goal_only) as pool:
        res = evaluate_policy(learner, 45, 3, pool, scenes, use_cem=False, per_episode=True)
    per = res["per_episode"]
    assert len(per["success"]) == len(per["reward"]) == 3
    assert res["success_rate"] == np.mean(per["success"]) and per["reward"] == [float(x) for x in per["success"]]
    seeds = [EVAL_SEED_BASE + i for i in range(3)]
    assert per["seeds"] == seeds
    expected = learner.act(scenes.images(seeds), [ckpt["instruction"]] * 3, explore=False, use_cem=False)
    scenes.close()
    np.testing.assert_allclose(per["actions"], expected, atol=1e-6)


def test_changed_config_is_refused(tmp_path, capsys):
    run = tmp_path / "run"
    base = ["train", "single", "--task", "45", "--reward", "success", "--warmup", "4", "--eval-every", "8",
            "--eval-episodes", "2", "--workers", "1", "--episodes", "8", "--out", str(run), "--json"]
    assert main(base) == 0
    assert main(base[:-3] + ["--seed", "3", "--out", str(run)]) == 2
    assert "different config" in capsys.readouterr().err


def test_missing_checkpoint_and_classifier_errors(tmp_path, capsys):
    assert main(["eval", "--policy", str(tmp_path / "nothing"), "--episodes", "2"]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    assert main(["train", "single", "--task", "93", "--reward", "image", "--out", str(tmp_path / "r")]) == 2
    assert "needs --classifier" in capsys.readouterr().err


def test_set_overrides_reach_the_learner_and_bad_ones_are_named(tmp_path, capsys):
    run = tmp_path / "run"
    base = ["train", "single", "--task", "45", "--reward", "success", "--warmup", "4", "--eval-every", "4",
            "--eval-episodes", "2", "--workers", "1", "--episodes", "4", "--json", "--out"]
    assert main(base + [str(run), "--set", "critic_heads=3", "force_knots=0", "gripper_cost=0",
                        "--updates-per-episode", "3"]) == 0
    learner, ckpt = load_policy(run, "last")
    assert ckpt["config"]["updates_per_episode"] == 3.0
    assert learner.config.critic_heads == 3 and learner.config.force_knots == 0 and len(learner.critic.heads) == 3
    assert learner.config.gripper_cost == 0.0  # stage 1 prices the gripper by default; --set turns it off
    assert SingleTaskConfig().ddpg.gripper_cost == STAGE1_GRIPPER_COST > 0
    assert SingleTaskConfig().ddpg.action_cost == STAGE1_ACTION_COST > 0  # and the motion's size, for a
    assert SingleTaskConfig(reward="image").ddpg.action_cost == STAGE1_ACTION_COST  # classifier reward only:
    assert learner.config.action_cost == 0.0  # a 0/1 success reward has no slope to set against it
    old = SingleTaskConfig().to_dict()
    del old["ddpg"]["gripper_cost"]  # a config saved before the field existed ran without the price
    assert SingleTaskConfig.from_dict(old).ddpg.gripper_cost == 0.0
    newer = {**SingleTaskConfig().to_dict(), "retreat": 0.0}  # saved by a version with a setting this one lacks
    with pytest.raises(ValueError, match=r"unknown SingleTaskConfig field\(s\) \['retreat'\].*that version"):
        SingleTaskConfig.from_dict(newer)
    assert main(["eval", "--policy", str(run), "--episodes", "2", "--workers", "1", "--device", "cpu", "--json"]) == 0
    capsys.readouterr()
    assert main(base + [str(tmp_path / "bad"), "--set", "critic_head=3"]) == 2
    assert "unknown DDPGConfig field" in capsys.readouterr().err
    assert main(base + [str(tmp_path / "bad2"), "--set", "critic_heads"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err
    assert main(base + [str(tmp_path / "bad3"), "--updates-per-episode", "0"]) == 2
    assert "updates_per_episode" in capsys.readouterr().err


def test_cli_defaults_are_the_configs():
    """`c2r train single` with no options must run the configuration the README's figures measured."""
    from concept2robot.cli import build_parser
    from concept2robot.commands.train import single_config

    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused"])
    cfg = single_config(args)
    assert cfg.to_dict() == SingleTaskConfig(task=93, classifier=["builtin", "builtin-corner"]).to_dict()
    # the video reward's defaults since session 37: front + corner cameras, a quarter of the force noise;
    # since session 49 the workspace cost and a quarter of the action cost
    assert (cfg.ddpg.force_noise_scale, cfg.ddpg.action_cost, cfg.ddpg.workspace_cost) == (0.05, 0.05, 1.0)
    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused", "--reward", "success"])
    assert single_config(args).to_dict() == SingleTaskConfig(task=93, reward="success").to_dict()
    assert single_config(args).ddpg.action_cost == single_config(args).ddpg.workspace_cost == 0.0
    assert single_config(args).ddpg.force_noise_scale == 0.2  # the success reward keeps what it was measured with
    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused", "--classifier", "builtin",
                                      "--set", "force_noise_scale=0.2"])
    cfg = single_config(args)  # the defaults of sessions 26-36 (row video_front), spelt out
    assert (cfg.classifier, cfg.ddpg.force_noise_scale) == ("builtin", 0.2)
    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused", "--episodes", "400",
                                      "--eval-every", "100"])
    cfg = single_config(args)
    assert (cfg.episodes, cfg.eval_every, cfg.checkpoint_every, cfg.ddpg.noise_decay_episodes) == (400, 100, 100, 400)
    assert cfg.goal_stage == SingleTaskConfig().goal_stage == 0.5
    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused", "--goal-stage", "0"])
    assert single_config(args).goal_stage == 0.0
    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused", "--goal-stage", "1.5"])
    with pytest.raises(ValueError, match="goal-stage"):
        single_config(args)
    assert SingleTaskConfig().oracle_explore == 0.0  # the ablation is off unless asked for
    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused", "--oracle-explore", "0.2"])
    assert single_config(args).oracle_explore == 0.2
    assert single_config(args).oracle_noise == SingleTaskConfig().oracle_noise == 0.05
    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused", "--oracle-explore", "0.2",
                                      "--oracle-noise", "0"])
    assert single_config(args).oracle_noise == 0.0
    args = build_parser().parse_args(["train", "single", "--task", "93", "--out", "unused", "--oracle-noise", "-1"])
    with pytest.raises(ValueError, match="oracle_noise"):
        single_config(args)


def test_goal_anchor_is_the_goal_stages_actor_and_survives_resume(tmp_path, capsys):
    """--set goal_anchor=W: at the switch (episode 8 of 16) the forces stage freezes the goal stage's
    actor as its anchor; the checkpoint and a resumed run keep it, and a run without it has none."""
    run = tmp_path / "run"
    base = ["train", "single", "--task", "45", "--reward", "success", "--warmup", "4", "--eval-every", "8",
            "--eval-episodes", "2", "--workers", "1", "--json", "--out", str(run), "--set", "goal_anchor=1"]
    assert main(base + ["--episodes", "8"]) == 0
    goal_stage, ckpt = load_policy(run, "last")
    assert ckpt["state"]["stage"] == "goal" and goal_stage.goal_anchor_actor is None
    assert main(base + ["--episodes", "16"]) == 0  # resumes into the forces stage
    capsys.readouterr()
    learner, ckpt = load_policy(run, "last")
    assert ckpt["state"]["stage"] == "forces" and learner.config.goal_anchor == 1.0
    assert learner.goal_anchor_actor is not None
    anchor = learner.goal_anchor_actor.state_dict()
    for key, value in goal_stage.actor.state_dict().items():
        assert torch.equal(anchor[key], value), key
    assert SingleTaskConfig().ddpg.goal_anchor == 0.0


def test_workspace_cost_prices_the_tasks_own_workspace_in_both_stages_and_in_the_checkpoint(tmp_path, capsys):
    """--set workspace_cost=W: the learner gets the executor's workspace box relative to the task's start
    (its floor is the table under the held block), keeps it across the switch to the forces stage and in
    its checkpoints, and a plan that dives under the table costs more than one that stays above it."""
    from concept2robot.learn.single_task import train_seed
    from concept2robot.sim.executor import WORKSPACE

    run = tmp_path / "run"
    base = ["train", "single", "--task", "104", "--reward", "success", "--warmup", "4", "--eval-every", "8",
            "--eval-episodes", "2", "--workers", "1", "--json", "--out", str(run),
            "--set", "workspace_cost=1.0", "workspace_reach=0.3"]
    assert main(base + ["--episodes", "16"]) == 0  # goal stage, then forces from episode 8
    capsys.readouterr()
    learner, ckpt = load_policy(run, "last")
    assert ckpt["state"]["stage"] == "forces" and learner.config.workspace_reach == 0.3
    scenes = InitialScenes(104)
    box = scenes.workspace_box([train_seed(0, i) for i in range(32)])
    start_z = scenes.world.ee_state()[0][2]
    scenes.close()
    assert np.allclose(learner.workspace, box)
    assert box[0, 2] == pytest.approx(WORKSPACE[2, 0] - start_z, abs=0.01) and -0.15 < box[0, 2] < -0.05
    dive, stay = np.zeros((2, learner.trajectory.action_dim), np.float32)
    dive[2], stay[2] = -0.4, -0.05
    cost = learner.penalty(torch.as_tensor(np.stack([dive, stay])))
    assert float(cost[0]) > 0.2 and float(cost[1]) == pytest.approx(0.0, abs=1e-6)
    # a default of the classifier rewards since session 49; the success reward was not measured with it
    assert SingleTaskConfig().ddpg.workspace_cost == SingleTaskConfig(reward="image").ddpg.workspace_cost == 1.0
    assert SingleTaskConfig(reward="success").ddpg.workspace_cost == 0.0


def test_oracle_exploration_acts_the_perturbed_oracle_and_is_repeatable():
    """--oracle-explore swaps a fraction of a batch for the task's oracle (goal perturbed, forces kept),
    the same picks and noise for the same run seed and episode (resume acts as an uninterrupted run)."""
    from concept2robot.learn.single_task import oracle_exploration
    from concept2robot.trajectory import DOF

    cfg = SingleTaskConfig(task=104, reward="success", oracle_explore=0.5, seed=3)
    scenes = InitialScenes(104)
    try:
        seeds = list(range(16))
        own = np.zeros((16, 7 + 7 * 49), np.float32)
        acted, picked = oracle_exploration(cfg, scenes, seeds, own, episode=40)
        again, picked_again = oracle_exploration(cfg, scenes, seeds, own, episode=40)
        other, picked_other = oracle_exploration(cfg, scenes, seeds, own, episode=48)
        oracle = scenes.oracle_actions([s for s, p in zip(seeds, picked) if p])
        low, high = scenes.instance.model.action_low_high()
    finally:
        scenes.close()
    assert 3 <= picked.sum() <= 13 and np.array_equal(picked, picked_again) and np.array_equal(acted, again)
    assert not np.array_equal(picked, picked_other) or not np.array_equal(acted, other)
    assert np.all(acted[~picked] == 0)  # the learner's own actions are left as they were
    # forces are the oracle's; the goal moved by about oracle_noise of its half range, within bounds
    assert np.allclose(acted[picked][:, DOF:], oracle[:, DOF:])
    shift = (acted[picked][:, :3] - oracle[:, :3]) / (high[:3] - low[:3]) * 2
    assert 0.01 < np.abs(shift).mean() < 0.1
    assert np.all(acted >= low) and np.all(acted <= high)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="oracle-explore"):
            SingleTaskConfig(oracle_explore=bad)


def test_oracle_exploration_reaches_the_replay_buffer(tmp_path, capsys):
    """A short real run acting the oracle every episode: the buffer holds its successes, the summary counts them."""
    from concept2robot.learn.replay import ReplayBuffer

    run = tmp_path / "run"
    assert main(["train", "single", "--task", "93", "--reward", "success", "--oracle-explore", "1", "--episodes", "8",
                 "--warmup", "8", "--eval-every", "8", "--eval-episodes", "2", "--workers", "1", "--out", str(run),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["oracle_episodes"] == 8
    assert json.loads((run / "config.json").read_text())["oracle_explore"] == 1.0
    replay = ReplayBuffer.load(run / "replay.npz")
    stored = replay.all()
    assert len(replay) == 8 and stored.successes.mean() >= 0.75  # the oracle succeeds; random warm-up would not


def test_forces_stage_scores_on_log_p_by_default_and_older_configs_keep_one_transform():
    """The default is p in the goal stage and log p in the forces stage (session 26); any given
    transform, a run without two stages, a refined or a success reward keep one transform, and a
    config saved before the forces transform existed resumes with the one it ran."""
    from concept2robot.rewards.robot_negatives import RefineConfig

    def pair(**kw):
        cfg = SingleTaskConfig(task=93, **kw)
        return cfg.reward_transform, cfg.forces_reward_transform

    assert pair() == ("prob", "log")
    assert pair(reward="image") == ("prob", "log")
    assert pair(forces_reward_transform="prob") == ("prob", "prob")  # the earlier default
    assert pair(reward_transform="prob") == ("prob", "prob")
    assert pair(reward_transform="log") == ("log", "log")
    assert pair(reward_transform="sigmoid") == ("sigmoid", "sigmoid")
    assert pair(goal_only=True) == ("prob", "prob")
    assert pair(goal_stage=0.0) == ("prob", "prob") and pair(goal_stage=1.0) == ("prob", "prob")
    assert pair(reward="success") == ("prob", "prob")
    assert pair(refine=RefineConfig()) == ("log", "log")
    saved = SingleTaskConfig(task=93, forces_reward_transform="prob").to_dict()
    del saved["forces_reward_transform"]  # as written before session 25
    assert SingleTaskConfig.from_dict(saved).forces_reward_transform == "prob"
    assert SingleTaskConfig.from_dict(SingleTaskConfig(task=93).to_dict()).forces_reward_transform == "log"


def test_benchmark_rows_record_the_forces_transform_they_ran():
    """single_task_bench's plain `video` row means today's defaults (log p with forces), and a row
    whose stages share one transform keeps the settings it had before the key existed."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from single_task_bench import default_settings, forces_setting

    assert default_settings("video")["forces_reward_transform"] == "log"
    assert default_settings("no_cem")["forces_reward_transform"] == "log"
    assert "forces_reward_transform" not in default_settings("goal_only")
    assert "forces_reward_transform" not in default_settings("success")
    assert forces_setting(SingleTaskConfig(task=93, forces_reward_transform="prob")) == {}
    assert forces_setting(SingleTaskConfig(task=93, reward_transform="log")) == {}


def test_benchmark_rows_record_the_force_noise_they_ran():
    """A row's ``set`` names the force noise whenever it is not DDPGConfig's 0.2, whether it came from
    --set or from the defaults: rows run at 0.2 before session 37 (``set`` {}) and seeds run at the
    classifier rewards' 0.05 since then can never share an entry. The same for the action and workspace
    costs of session 49: the rows of sessions 14-48 (0.2 and 0, recorded as nothing) never take in seeds
    of today's defaults, and the candidate's row, run with them spelt out, is today's `video`."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from single_task_bench import default_settings, recorded_set

    today = {"action_cost": 0.05, "workspace_cost": 1.0, "force_noise_scale": 0.05}
    assert default_settings("video")["classifier"] == ["builtin", "builtin-corner"]
    assert default_settings("video")["set"] == default_settings("goal_only")["set"] == today
    assert default_settings("success")["set"] == {} and default_settings("success")["classifier"] is None
    assert recorded_set({}, "video") == today
    assert recorded_set({"force_noise_scale": 0.05}, "video") == today
    assert recorded_set({"action_cost": 0.05, "workspace_cost": 1.0}, "video") == today  # the candidate's row
    # what the rows of sessions 37-48 recorded (action cost 0.2, no workspace cost), and of 14-36
    assert recorded_set({"action_cost": 0.2, "workspace_cost": 0}, "video") == {"force_noise_scale": 0.05}
    assert recorded_set({"action_cost": 0.2, "workspace_cost": 0, "force_noise_scale": 0.2}, "video") == {}
    assert recorded_set({"action_cost": 0, "workspace_cost": 1.0, "workspace_reach": 0.3}, "video") == {
        "action_cost": 0, "workspace_cost": 1.0, "workspace_reach": 0.3, "force_noise_scale": 0.05}  # session 48's
    assert recorded_set({"action_cost": 0.2}, "success") == {"action_cost": 0.2}
    assert recorded_set({"force_noise_scale": 0.05}, "success") == {"force_noise_scale": 0.05}
    assert recorded_set({"actor_input": "critic", "refine.every": 50}, "success") == {"actor_input": "critic",
                                                                                      "refine.every": 50}


def test_move_rows_renames_on_every_task_and_guards_the_plain_names():
    """benchmarks/move_rows.py: a row moves on every task that has it, keeps its seeds and says where it
    came from; it never overwrites a row, a plain name only takes a row that ran today's defaults, and a
    refused move leaves the results as they were."""
    import json
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from move_rows import move_rows
    from single_task_bench import default_settings

    old_defaults = {**default_settings("video"), "classifier": ["builtin"], "set": {}}
    result = {"42": {"video": {"per_seed": {"0": 0.1}, "settings": old_defaults},
                     "video_corner_fn05": {"per_seed": {"0": 0.5, "1": 0.6}, "settings": default_settings("video")}},
              "93": {"video": {"per_seed": {"0": 1.0}, "settings": old_defaults}}}
    before = json.dumps(result, sort_keys=True)
    with pytest.raises(ValueError, match="already has a row 'video'"):
        move_rows(result, [("video_corner_fn05", "video")])
    with pytest.raises(ValueError, match="did not run today's defaults"):
        move_rows(result, [("video", "video_front"), ("video_front", "video")])
    with pytest.raises(ValueError, match="no task has a row 'nope'"):
        move_rows(result, [("nope", "video_x")])
    assert json.dumps(result, sort_keys=True) == before
    done = move_rows(result, [("video", "video_front"), ("video_corner_fn05", "video")])
    assert len(done) == 3
    assert set(result["42"]) == {"video", "video_front"} and set(result["93"]) == {"video_front"}
    assert result["42"]["video"]["per_seed"] == {"0": 0.5, "1": 0.6}
    assert result["42"]["video"]["moved_from"] == ["video_corner_fn05"]
    assert result["93"]["video_front"]["settings"]["classifier"] == ["builtin"]


def test_benchmark_results_lock_makes_two_writers_take_turns(tmp_path):
    """Two benches finishing at once each read-merge-write the results file under results_lock: the
    second waits for the first to let go, so neither drops the other's seed."""
    import sys
    import threading
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from single_task_bench import results_lock

    out = tmp_path / "results" / "single_task.json"
    entered = threading.Event()

    def second_writer():
        with results_lock(out):
            entered.set()

    with results_lock(out):
        waiting = threading.Thread(target=second_writer)
        waiting.start()
        assert not entered.wait(0.3)  # blocked while the first holds the lock
    assert entered.wait(5.0)  # and in as soon as it is released
    waiting.join()
