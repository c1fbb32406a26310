"""Every registered task of the first 20: deterministic resets, oracle succeeds, random fails."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from concept2robot.envs import TaskEnv
from concept2robot.envs.pool import random_action
from concept2robot.tasks.families.tabletop import TASKS as FIRST_20
from concept2robot.tasks.registry import get_task
from concept2robot.tasks.runtime import TaskInstance

SEEDS = (0, 1)


@pytest.mark.parametrize("spec", FIRST_20, ids=lambda s: str(s.id))
def test_task_oracle_random_and_determinism(world, spec):
    inst = TaskInstance(spec, world, render_every=0)
    a = inst.reset(7)
    img_a = world.render()
    inst.reset(8)
    b = inst.reset(7)
    for name in spec.object_names:
        np.testing.assert_array_equal(a.poses[name], b.poses[name])
    np.testing.assert_array_equal(img_a, world.render())
    for seed in SEEDS:
        scene = inst.reset(seed)
        assert inst.run(inst.oracle(scene)).extras["success"], f"oracle of {spec.id} failed on seed {seed}"
        inst.reset(seed)
        rec = inst.run(random_action(spec.id, seed, inst.model))
        assert not rec.extras["success"], f"random action solved {spec.id} on seed {seed}"
        if spec.partner is not None:
            partner = TaskInstance(get_task(spec.partner), world, render_every=0)
            pscene = partner.reset(seed)
            prec = partner.run(partner.oracle(pscene))
            assert not spec.success(prec, pscene), f"partner {spec.partner}'s oracle solved {spec.id}"


def test_registry_errors():
    with pytest.raises(KeyError, match="close matches"):
        get_task("Pushing something from left to rihgt")
    with pytest.raises(KeyError, match="unknown task id 9999"):
        get_task(9999)
    assert get_task("Pushing something from left to right").id == 93
    assert get_task("Task93").id == 93


def test_gym_env_check_and_step():
    env = gym.make("concept2robot/Task93-v0", render_every=3).unwrapped
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert obs["image"].shape == (120, 160, 3) and obs["instruction"] == "Pushing something from left to right"
    _, reward, terminated, truncated, info = env.step(env.oracle_action())
    assert terminated and not truncated and reward == 1.0 and info["success"]
    assert info["record"].frames.shape[0] == 18
    env.close()


def test_env_custom_reward_callable():
    env = TaskEnv(94, reward=lambda rec: 0.25, render_every=0)
    env.reset(seed=0)
    _, reward, *_ = env.step(env.action_space.sample())
    assert reward == 0.25
    env.close()


def test_check_merge_rows(tmp_path):
    """`c2r tasks check --merge` replaces the re-measured rows of a suite table and keeps the others."""
    import json

    from concept2robot.commands.tasks import merge_rows

    out = tmp_path / "check.json"
    out.write_text(json.dumps({"command": "full", "tasks": [{"task": 5, "oracle_success": 1.0},
                                                            {"task": 93, "oracle_success": 0.5}]}))
    table = merge_rows(str(out), [{"task": 93, "oracle_success": 1.0}, {"task": 153, "oracle_success": 1.0}], "sub")
    assert table["command"] == "full" and [r["task"] for r in table["tasks"]] == [5, 93, 153]
    assert table["tasks"][1] == {"task": 93, "oracle_success": 1.0, "command": "sub"} and "command" not in table["tasks"][0]
    assert merge_rows(str(tmp_path / "missing.json"), [{"task": 1}], "sub")["tasks"] == [{"task": 1}]


TABLE_I = (40, 42, 86, 87, 93, 94, 104, 105)


def test_reference_predicates_are_looser_and_only_on_table_i_tasks(world):
    """The reference implementation's predicates: the oracle meets them, the partner's oracle does not,
    and a pull that lifts the cube 8 cm fails our predicate but passes the reference's."""
    from concept2robot.tasks.registry import all_tasks

    assert {t.id for t in all_tasks() if t.reference_success is not None} == set(TABLE_I)
    for tid in TABLE_I:
        spec = get_task(tid)
        inst = TaskInstance(spec, world, render_every=0)
        scene = inst.reset(3)
        rec = inst.run(inst.oracle(scene))
        assert rec.extras["success"] and rec.extras["reference_success"], tid
        partner = TaskInstance(get_task(spec.partner), world, render_every=0)
        pscene = partner.reset(3)
        prec = partner.run(partner.oracle(pscene))
        assert not spec.reference_success(prec, pscene), f"partner {spec.partner}'s oracle meets {tid}'s reference predicate"
    inst = TaskInstance(get_task(87), world, render_every=0)
    action = inst.oracle(inst.reset(4)).copy()
    action[2] += 0.08  # end 8 cm higher: the cube is lifted
    rec = inst.run(action)
    assert rec.extras["reference_success"] and not rec.extras["success"]
