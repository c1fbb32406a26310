"""Stage-1 learning blocks: CEM, replay buffer, DDPG+CEM learner."""
from __future__ import annotations

import copy
import io
import json

import numpy as np
import pytest
import torch

from concept2robot.learn.cem import cem_search
from concept2robot.learn.ddpg import DDPGCEM, DDPGConfig
from concept2robot.learn.replay import ReplayBuffer
from concept2robot.models.language import LanguageEncoder
from concept2robot.trajectory import DOF, TrajectoryModel

TM = TrajectoryModel()
LOW, HIGH = TM.action_low_high()
A = TM.action_dim
I0 = "Pushing something from left to right"
I1 = "Moving something closer to something"


@pytest.fixture(scope="module")
def enc() -> LanguageEncoder:
    return LanguageEncoder(max_length=16)


# --- CEM --------------------------------------------------------------------------------------------
def _quadratic(opt: np.ndarray, half: np.ndarray):
    def score(a: np.ndarray) -> np.ndarray:
        return -(((a - opt) / half) ** 2).sum(-1)

    return score


def test_cem_improves_on_the_actor_action_and_gets_near_the_optimum():
    lo, hi = LOW[:DOF].astype(np.float64), HIGH[:DOF].astype(np.float64)
    half = (hi - lo) / 2
    rng = np.random.default_rng(0)
    opt = rng.uniform(-0.3, 0.3, DOF) * half
    init = np.zeros(DOF)
    score = _quadratic(opt, half)
    best, s = cem_search(score, init, lo, hi, samples=64, elites=6, iterations=10, init_sigma=0.2, rng=np.random.default_rng(1))
    assert s > score(init[None])[0]
    assert s == pytest.approx(score(best[None])[0])
    assert np.abs((best - opt) / half).max() < 0.05  # init was up to 0.3 away per dimension
    assert s > -0.01


def test_cem_defaults_strictly_improve_in_the_full_350d_action():
    half = ((HIGH - LOW) / 2).astype(np.float64)
    rng = np.random.default_rng(0)
    opt = rng.uniform(-0.5, 0.5, A) * half
    init = np.zeros(A)
    score = _quadratic(opt, half)
    best, s = cem_search(score, init, LOW, HIGH, rng=np.random.default_rng(2))
    s0 = float(score(init[None])[0])
    assert best.shape == (A,) and s > s0
    assert np.all(best >= LOW) and np.all(best <= HIGH)


def test_cem_batched_contexts_clip_and_keep_the_init():
    lo, hi = -np.ones(3), np.ones(3)
    opt = np.array([[0.5, -0.5, 0.2], [2.0, 2.0, -2.0]])  # the second optimum lies outside the bounds
    seen = []

    def score(c: np.ndarray) -> np.ndarray:
        assert c.shape == (2, 32, 3)
        seen.append(c.copy())
        return -((c - opt[:, None]) ** 2).sum(-1)

    best, s = cem_search(score, np.zeros((2, 3)), lo, hi, samples=32, elites=4, iterations=8, init_sigma=1.0, rng=np.random.default_rng(0))
    assert best.shape == (2, 3) and s.shape == (2,)
    assert all(np.all(c >= lo) and np.all(c <= hi) for c in seen)
    np.testing.assert_allclose(best[0], opt[0], atol=0.05)
    np.testing.assert_allclose(best[1], [1, 1, -1], atol=0.05)  # pinned at the bounds
    # the init competes: if it is already optimal, it is returned exactly
    b2, s2 = cem_search(lambda c: -(c**2).sum(-1), np.zeros(3), lo, hi, samples=16, elites=2, rng=np.random.default_rng(0))
    assert s2 == 0.0 and np.all(b2 == 0)
    # deterministic given the rng
    b3, _ = cem_search(lambda c: -((c - 0.3) ** 2).sum(-1), np.zeros(3), lo, hi, rng=np.random.default_rng(5))
    b4, _ = cem_search(lambda c: -((c - 0.3) ** 2).sum(-1), np.zeros(3), lo, hi, rng=np.random.default_rng(5))
    assert np.array_equal(b3, b4)


def test_cem_elite_mean_resists_a_rough_critic_where_the_best_sample_overfits_it():
    """The winner's curse: with the actor already at the true optimum and a critic that adds a rough,
    deterministic error, the best-scoring candidate is the one the error flatters most; the elite mean
    averages it out and stays nearer the optimum. On a clean score both picks find the optimum."""
    dim = 7
    lo, hi = -np.ones(dim), np.ones(dim)
    rng = np.random.default_rng(0)
    freq, phase = rng.standard_normal((64, dim)) * 40, rng.uniform(0, 2 * np.pi, 64)

    def true(a: np.ndarray) -> np.ndarray:
        return -(a**2).sum(-1)

    def critic(a: np.ndarray) -> np.ndarray:
        return true(a) + 0.4 * np.sin(a @ freq.T + phase).mean(-1)

    picked = {pick: np.mean([true(cem_search(critic, np.zeros(dim), lo, hi, rng=np.random.default_rng(seed),
                                             pick=pick)[0])
                             for seed in range(20)]) for pick in ("best", "mean")}
    assert picked["mean"] > picked["best"] + 0.002  # measured: -0.0056 vs -0.0114
    opt = np.full(dim, 0.2)
    for pick in ("best", "mean"):
        a, s = cem_search(lambda c: -((c - opt) ** 2).sum(-1), np.zeros(dim), lo, hi, iterations=10, init_sigma=0.2,
                          rng=np.random.default_rng(1), pick=pick)
        assert np.abs(a - opt).max() < 0.08 and s == pytest.approx(-((a - opt) ** 2).sum())  # started 0.2 away
    with pytest.raises(ValueError, match="pick"):
        cem_search(critic, np.zeros(dim), lo, hi, pick="median")


def test_cem_rejects_bad_arguments():
    with pytest.raises(ValueError):
        cem_search(lambda c: -c.sum(-1), np.array([np.nan, 0.0]), -np.ones(2), np.ones(2))
    with pytest.raises(ValueError):
        cem_search(lambda c: -c.sum(-1), np.zeros(2), -np.ones(2), np.ones(2), samples=4, elites=8)


# --- replay -----------------------------------------------------------------------------------------
SHAPE = (12, 16, 3)


def _episode(k: int, rng: np.random.Generator, action_dim: int = 5):
    return rng.integers(0, 256, SHAPE, dtype=np.uint8), rng.standard_normal(action_dim).astype(np.float32), float(k)


def test_replay_stores_uint8_and_small_ints():
    buf = ReplayBuffer(capacity=10, image_shape=SHAPE, action_dim=5)
    rng = np.random.default_rng(0)
    img, act, r = _episode(0, rng)
    buf.add(img, I0, act, r, success=True)
    buf.add(img, I1, act, 0.5)
    buf.add(img, I0, act, 0.25)
    assert buf._images.dtype == np.uint8 and buf._instr.dtype == np.int32 and buf._actions.dtype == np.float32
    assert buf.vocab == [I0, I1] and buf._instr[:3].tolist() == [0, 1, 0]
    assert buf.bytes_per_episode == 12 * 16 * 3 + 4 + 4 * 5 + 4 + 1
    full = ReplayBuffer(capacity=50_000)
    assert full.bytes_per_episode < 60_000  # ~2.9 GB for the reference's 50k episodes (not 12 GB)
    b = buf.sample(6, np.random.default_rng(0))
    assert b.images.shape == (6, *SHAPE) and b.images.dtype == np.uint8
    assert b.actions.shape == (6, 5) and b.rewards.dtype == np.float32
    assert b.instructions == [buf.vocab[i] for i in b.instruction_ids]
    with pytest.raises(ValueError, match="uint8"):
        buf.add(img.astype(np.float32) / 255, I0, act, r)
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(capacity=2, image_shape=SHAPE, action_dim=5).sample(1, rng)


def test_replay_fifo_bound_in_episodes_and_bytes():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(capacity=5, image_shape=SHAPE, action_dim=5)
    for k in range(8):
        buf.add(*_episode(k, rng)[:1], I0, *_episode(k, rng)[1:])
    assert len(buf) == 5 and buf.total_added == 8
    assert buf.all().rewards.tolist() == [3, 4, 5, 6, 7]  # the oldest three were dropped
    per = ReplayBuffer(capacity=1, image_shape=SHAPE, action_dim=5).bytes_per_episode
    byb = ReplayBuffer(capacity=None, max_bytes=int(3.5 * per), image_shape=SHAPE, action_dim=5)
    assert byb.capacity == 3
    for k in range(7):
        img, act, r = _episode(k, rng)
        byb.add(img, I1, act, r)
    assert len(byb) == 3 and byb.nbytes <= 3.5 * per
    assert byb.all().rewards.tolist() == [4, 5, 6]
    with pytest.raises(ValueError, match="bound"):
        ReplayBuffer(capacity=None, max_bytes=per - 1, image_shape=SHAPE, action_dim=5)


def test_replay_save_load_round_trip_resumes_exactly(tmp_path):
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(capacity=5, image_shape=SHAPE, action_dim=5)
    for k in range(7):  # wrapped around
        img, act, r = _episode(k, rng)
        buf.add(img, [I0, I1][k % 2], act, r, success=k % 3 == 0)
    path = tmp_path / "replay.npz"
    buf.save(path)
    back = ReplayBuffer.load(path)
    assert back.capacity == 5 and back.vocab == buf.vocab and back.total_added == 7 and len(back) == 5
    for x, y in zip(vars(buf.all()).values(), vars(back.all()).values()):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    s1, s2 = buf.sample(8, np.random.default_rng(3)), back.sample(8, np.random.default_rng(3))
    assert np.array_equal(s1.images, s2.images) and s1.instructions == s2.instructions
    img, act, r = _episode(99, rng)
    buf.add(img, I1, act, r)
    back.add(img, I1, act, r)
    assert np.array_equal(buf.all().rewards, back.all().rewards)
    assert not list(tmp_path.glob("*.tmp"))


def test_replay_rejects_non_finite_without_changing_anything():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(capacity=5, image_shape=SHAPE, action_dim=5)
    img, act, _ = _episode(0, rng)
    buf.add(img, I0, act, 0.1)
    before = buf.all()
    for bad_r in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="non-finite reward"):
            buf.add(img, I1, act, bad_r)
    bad_a = act.copy()
    bad_a[2] = np.nan
    with pytest.raises(ValueError, match="non-finite action"):
        buf.add_batch(np.stack([img, img]), ["Putting something behind something", I0], np.stack([act, bad_a]), [0.2, 0.3])
    with pytest.raises(ValueError, match="empty"):
        buf.add(img, "  ", act, 0.2)
    assert len(buf) == 1 and buf.total_added == 1 and buf.vocab == [I0]  # no new instruction either
    assert np.array_equal(buf.all().actions, before.actions)
    assert np.isfinite(buf._actions[: len(buf)]).all()


# --- DDPG + CEM -------------------------------------------------------------------------------------
def _config(**kw) -> DDPGConfig:
    base = dict(warmup_episodes=8, batch_size=16, cem_samples=16, cem_iterations=2, seed=0)
    base.update(kw)
    return DDPGConfig(**base)


def test_config_json_round_trip(tmp_path):
    cfg = _config(vision="resnet18", goal_only=True, actor_lr=3e-4)
    cfg.save_json(tmp_path / "cfg.json")
    assert DDPGConfig.load_json(tmp_path / "cfg.json") == cfg
    assert json.loads((tmp_path / "cfg.json").read_text())["vision"] == "resnet18"
    with pytest.raises(ValueError, match="unknown"):
        DDPGConfig.from_dict({"learning_rate": 1.0})


def test_device_is_honoured(enc):
    if torch.cuda.is_available():
        pytest.skip("CUDA present: the refusal path cannot be exercised")
    with pytest.raises(ValueError, match="CUDA"):
        DDPGCEM(_config(device="cuda"), enc)


def test_act_warmup_noise_cem_and_bounds(enc):
    learner = DDPGCEM(_config(noise_decay_episodes=100), enc)
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (4, 24, 32, 3), dtype=np.uint8)
    ins = [I0, I1, I0, I1]
    a = learner.act(img, ins, explore=True)  # warm-up: random
    assert a.shape == (4, A) and a.dtype == np.float32 and learner.episodes == 4
    assert np.all(a >= LOW) and np.all(a <= HIGH) and np.abs(a[:, :DOF]).max() > 0.05
    learner.act(img, ins, explore=True)
    assert not learner.in_warmup and learner.noise_sigma() == pytest.approx(0.5)
    assert learner.noise_sigma(8 + 100) == pytest.approx(0.1) and learner.noise_sigma(10**6) == pytest.approx(0.1)
    greedy = learner.act(img, ins, explore=False, use_cem=False)
    assert np.array_equal(greedy, learner.act(img, ins, explore=False, use_cem=False))  # deterministic
    assert learner.episodes == 8  # evaluation does not count
    noisy = learner.act(img, ins, explore=True, use_cem=False)
    assert np.abs(noisy - greedy).mean() > 1.0 and np.all(noisy >= LOW) and np.all(noisy <= HIGH)
    cem = learner.act(img, ins, explore=False, use_cem=True)
    q_cem = learner.q_values(img, ins, cem)
    q_actor = learner.q_values(img, ins, greedy)
    assert np.all(q_cem >= q_actor - 1e-5)  # CEM never returns worse than the actor (by the critic)
    assert np.all(cem >= LOW) and np.all(cem <= HIGH)


def test_cem_climbs_the_learners_objective_pessimism_and_costs_included(enc):
    """CEM's returned score is DDPGCEM.objective of the action it returns (mean - k std of the heads,
    minus the action and gripper costs), and it never scores below the actor's own action."""
    learner = DDPGCEM(_config(critic_heads=3, critic_pessimism=1.0, action_cost=0.2, gripper_cost=0.1,
                              warmup_episodes=0), enc)
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (3, 24, 32, 3), dtype=np.uint8)
    ins = [I0, I1, I0]
    greedy = learner.act(img, ins, explore=False, use_cem=False)
    best, score = learner.cem(img, ins, greedy.astype(np.float64))
    assert np.allclose(score, learner.objective_values(img, ins, best), atol=1e-5)
    actor_obj = learner.objective_values(img, ins, greedy)
    assert np.all(score >= actor_obj - 1e-5)
    # the objective is not the plain mean Q: with 3 heads and costs on they must differ
    assert not np.allclose(actor_obj, learner.q_values(img, ins, greedy), atol=1e-4)
    # pessimism 0: the heads' mean minus the costs (what cem_probe reports as critic_gain)
    cost = learner.action_cost(torch.as_tensor(greedy)).numpy()
    np.testing.assert_allclose(learner.objective_values(img, ins, greedy, pessimism=0.0),
                               learner.q_values(img, ins, greedy) - cost, atol=1e-5)


def test_goal_only_learner_never_moves_the_forces(enc):
    learner = DDPGCEM(_config(goal_only=True, warmup_episodes=2), enc)
    img = np.zeros((2, 24, 32, 3), np.uint8)
    for explore, cem in [(True, False), (True, True), (False, True)]:
        a = learner.act(img, [I0, I1], explore=explore, use_cem=cem)
        assert np.all(a[:, DOF:] == 0) and np.abs(a[:, :DOF]).max() > 0


def _batches(n: int, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append(dict(
            images=rng.integers(0, 256, (8, 24, 32, 3), dtype=np.uint8), instructions=[I0, I1] * 4,
            actions=(rng.uniform(-1, 1, (8, A)) * HIGH).astype(np.float32), rewards=rng.random(8).astype(np.float32),
        ))
    return out


def test_state_dict_resumes_exactly(enc):
    """Checkpoint mid-run, restore into a learner built with another seed: identical continuation."""
    batches = _batches(6, 0)
    img, ins = batches[0]["images"][:2], [I0, I1]
    a = DDPGCEM(_config(warmup_episodes=0), enc)
    for b in batches[:3]:
        a.update(b)
        a.act(img, ins, explore=True)
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    log_a = [(a.update(b), a.act(img, ins, explore=True, use_cem=True)) for b in batches[3:]]

    b_ = DDPGCEM(_config(warmup_episodes=0, seed=123), enc)
    buf.seek(0)
    b_.load_state_dict(torch.load(buf, weights_only=True))
    assert (b_.episodes, b_.critic_steps, b_.actor_steps) == (6, 3, 1)
    log_b = [(b_.update(b), b_.act(img, ins, explore=True, use_cem=True)) for b in batches[3:]]
    for (la, aa), (lb, ab) in zip(log_a, log_b):
        assert la == lb
        assert np.array_equal(aa, ab)
    with pytest.raises(ValueError, match="goal_only"):
        DDPGCEM(_config(goal_only=True), enc).load_state_dict(a.state_dict())


def test_update_reports_losses_and_steps_the_actor_every_second_call(enc):
    learner = DDPGCEM(_config(warmup_episodes=0), enc)
    b = _batches(1, 1)[0]
    out1, out2 = learner.update(b), learner.update(b)
    assert set(out1) == {"critic_loss", "q_mean", "reward_mean"}
    assert {"actor_loss", "actor_q"} <= set(out2)
    assert learner.critic_steps == 2 and learner.actor_steps == 1
    bad = dict(b, rewards=np.full(8, np.nan, np.float32))
    with pytest.raises(ValueError, match="non-finite"):
        learner.update(bad)


BANDIT_TARGET = np.array([[0.4, -0.8], [0.4, 0.8]])  # per context: the best goal (x, y) in units of the goal bound


def _bandit_images(rng: np.random.Generator) -> np.ndarray:
    """Two scenes: a random image and its negative."""
    base = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    return np.stack([base, 255 - base])


def _bandit_reward(a: np.ndarray, ctx: np.ndarray) -> np.ndarray:
    g = a[:, :2] / TM.goal_bounds[:2]
    return 1.0 - 0.5 * ((g - BANDIT_TARGET[ctx]) ** 2).sum(1)


def _bandit_config(**kw) -> DDPGConfig:
    return _config(goal_only=True, warmup_episodes=96, batch_size=32, actor_lr=1e-3, critic_lr=1e-3,
                   noise_sigma_start=0.3, noise_sigma_end=0.1, noise_decay_episodes=300, cem_samples=32,
                   cem_iterations=4, **kw)


def _train_on_bandit(learner: DDPGCEM, images: np.ndarray, instr: list[str], rng: np.random.Generator,
                     iterations: int = 120) -> None:
    """Act in both contexts (twice each per round), store, and take two updates per round after warm-up."""
    buf = ReplayBuffer(capacity=2000, image_shape=images.shape[1:], action_dim=A)
    ctx = np.array([0, 1, 0, 1])
    done = 0
    while done < iterations:
        a = learner.act(images[ctx], [instr[c] for c in ctx], explore=True)
        buf.add_batch(images[ctx], [instr[c] for c in ctx], a, _bandit_reward(a, ctx))
        if not learner.in_warmup:
            learner.update(buf.sample(learner.config.batch_size, rng))
            learner.update(buf.sample(learner.config.batch_size, rng))
            done += 1


def test_ddpg_cem_improves_reward_on_a_synthetic_contextual_bandit(enc):
    """Two contexts (scene image + instruction) want opposite goal y; a context-blind policy gets <= 0.68.

    Goal-only (7 effective dimensions, the reference's first stage): with the full 350-d action the
    critic needs far more than the ~600 episodes a unit test can afford (it overfits through the forces).
    """
    rng = np.random.default_rng(0)
    images = _bandit_images(rng)
    instr = [I0, I1]
    learner = DDPGCEM(_bandit_config(), enc)
    both = np.array([0, 1])

    def evaluate(use_cem: bool) -> float:
        return float(_bandit_reward(learner.act(images, instr, explore=False, use_cem=use_cem), both).mean())

    before = evaluate(False), evaluate(True)
    _train_on_bandit(learner, images, instr, rng)
    after = evaluate(False), evaluate(True)
    greedy = learner.act(images, instr, explore=False, use_cem=False)
    print(f"bandit mean reward (actor, actor+CEM): before {before}, after {after} (optimum 1.0)")
    assert after[0] > before[0] + 0.2 and after[1] > before[1] + 0.2
    assert min(after) > 0.8  # above what any context-blind action can reach
    assert greedy[0, 1] < 0 < greedy[1, 1]  # the two contexts get opposite directions
    assert np.all(greedy[:, DOF:] == 0)


def test_actor_input_critic_reads_the_critics_embedding_and_leaves_every_encoder_to_the_critic_loss(enc):
    learner = DDPGCEM(_config(warmup_episodes=0, actor_input="critic"), enc)
    b = _batches(1, 3)[0]
    img, tf = learner._images(b["images"]), learner._tokens(b["instructions"])
    with torch.no_grad():
        expected = learner.actor.from_embedding(learner.critic.embed(img, tf)).numpy()
    assert np.allclose(learner.act(b["images"], b["instructions"], explore=False, use_cem=False),
                       np.clip(expected, LOW, HIGH), atol=1e-5)
    assert learner.actor.encoder is None  # nothing unused to train or to save
    assert not any(k.startswith("encoder.") for k in learner.state_dict()["actor"])
    with pytest.raises(ValueError, match="no encoder of its own"):
        learner.actor(b["images"], b["instructions"])
    heads = [p.detach().clone() for p in learner.actor.goal_head.parameters()]
    critic_vision = [p.detach().clone() for p in learner.critic.encoder.vision.parameters()]
    learner.update(b)
    learner.update(b)  # the second call takes the actor step
    assert learner.actor_steps == 1
    assert any(not torch.equal(p, q) for p, q in zip(heads, learner.actor.goal_head.parameters()))
    assert any(not torch.equal(p, q) for p, q in zip(critic_vision, learner.critic.encoder.vision.parameters()))
    with pytest.raises(ValueError, match="actor_input"):
        _config(actor_input="shared")
    with pytest.raises(ValueError, match="goal_anchor"):
        _config(actor_input="critic", goal_anchor=1.0)


def test_an_actor_input_critic_checkpoint_that_still_carries_the_actors_own_encoder_loads_and_resumes(enc):
    """Before session 39 such an actor kept an encoder it never used (first in its parameters, never a
    gradient); those checkpoints must still evaluate and resume, the same as without it."""
    from concept2robot.models.policy import TaskEncoder

    learner = DDPGCEM(_config(warmup_episodes=0, actor_input="critic"), enc)
    b0, b1 = _batches(2, 3)
    for _ in range(2):
        learner.update(b0)
    new_format = copy.deepcopy(learner.state_dict())  # a checkpoint on disk: not the live tensors
    encoder = TaskEncoder(enc, vision=learner.config.vision)
    old_encoder, n_enc = encoder.state_dict(), len(list(encoder.parameters()))
    opt = new_format["actor_opt"]
    old_format = dict(new_format)
    old_format["actor"] = {**{f"encoder.{k}": v for k, v in old_encoder.items()}, **new_format["actor"]}
    old_format["actor_opt"] = {
        "state": {i + n_enc: v for i, v in opt["state"].items()},
        "param_groups": [dict(opt["param_groups"][0], params=list(range(n_enc + len(opt["param_groups"][0]["params"]))))]}
    for _ in range(2):  # the second takes an actor step
        learner.update(b1)
    resumed = DDPGCEM(_config(warmup_episodes=0, actor_input="critic"), enc)
    resumed.load_state_dict(old_format)  # also rewinds the global torch RNG to the checkpoint's
    for _ in range(2):
        resumed.update(b1)
    for a, c in zip(learner.actor.parameters(), resumed.actor.parameters()):
        assert torch.equal(a, c)  # the Adam moments came across onto the right parameters
    assert learner.actor_steps == resumed.actor_steps
    old_format["actor_opt"]["state"][0] = opt["state"][0]  # an encoder parameter with optimiser state
    with pytest.raises(ValueError, match="optimiser does not match"):
        DDPGCEM(_config(warmup_episodes=0, actor_input="critic"), enc).load_state_dict(old_format)


def test_actor_on_the_critics_embedding_learns_a_bandit_whose_contexts_differ_only_in_the_image(enc):
    """One instruction, two scenes that want opposite goal y: only a policy that reads the image beats 0.68."""
    rng = np.random.default_rng(1)
    images = _bandit_images(rng)
    instr = [I1, I1]
    learner = DDPGCEM(_bandit_config(actor_input="critic"), enc)
    _train_on_bandit(learner, images, instr, rng)
    greedy = learner.act(images, instr, explore=False, use_cem=False)
    assert _bandit_reward(greedy, np.array([0, 1])).mean() > 0.8
    assert greedy[0, 1] < 0 < greedy[1, 1]


# --- smooth exploration, critic ensemble, self-imitation --------------------------------------------
def test_random_motions_follow_their_via_points_and_replace_a_fraction_of_exploring_actions(enc):
    learner = DDPGCEM(_config(explore_motions=0.5), enc)
    actions, paths = learner.random_motions(100)
    assert actions.shape == (100, A) and np.all(actions >= LOW) and np.all(actions <= HIGH)
    err = np.array([np.abs(TM.rollout(*TM.split(a))[:, :3] - p[:, :3]).max() for a, p in zip(actions, paths)])
    # the fitted goal + forces reproduce the path (measured: median 1 mm), up to the clipped late forces
    assert np.median(err) < 0.01 and np.mean(err < 0.05) > 0.8
    points = np.concatenate([np.zeros((100, 1, 3)), paths[:, :, :3]], axis=1)
    length = np.linalg.norm(np.diff(points, axis=1), axis=2).sum(axis=1)
    assert np.mean(length > 1.3 * np.linalg.norm(paths[:, -1, :3], axis=1)) > 0.5  # detours (measured 0.75)
    grip = paths[:, -1, 6]
    assert 0.3 < np.mean(grip != 0) < 0.7 and set(np.unique(grip)) <= {-1.0, 0.0, 1.0}
    img = np.zeros((1, 24, 32, 3), np.uint8)
    learner.episodes = learner.config.warmup_episodes  # past warm-up
    explored = np.concatenate([learner.act(img, [I0], explore=True, use_cem=False) for _ in range(60)])
    greedy = learner.act(img, [I0], explore=False, use_cem=False)
    # measured: noise moves some force by 6-12 (10-90 %), a motion by 17-41
    far = np.abs(explored[:, DOF:] - greedy[:, DOF:]).max(axis=1) > 14.0
    assert 0.3 < far.mean() < 0.7
    plain = DDPGCEM(_config(), enc)
    plain.episodes = plain.config.warmup_episodes
    near = np.concatenate([plain.act(img, [I0], explore=True, use_cem=False) for _ in range(20)])
    assert np.mean(np.abs(near[:, DOF:] - plain.act(img, [I0], explore=False, use_cem=False)[:, DOF:]).max(axis=1)
                   > 14.0) < 0.15
    with pytest.raises(ValueError, match="explore_motions"):
        DDPGConfig(explore_motions=1.5)


def test_smooth_basis_spans_goal_and_enveloped_knot_profiles():
    basis = TM.smooth_basis(4)
    assert basis.shape == (A, DOF + DOF * 4)
    assert np.allclose(basis[:DOF, :DOF], np.diag(TM.goal_bounds)) and not basis[DOF:, :DOF].any()
    env = TM.force_envelope()
    forces = basis[DOF:, DOF:].reshape(TM.steps, DOF, DOF * 4)
    assert np.all(np.abs(forces).max(axis=2) <= env[:, None] + 1e-9)  # never outside the bounds at unit z
    assert forces[0, 0, 0] == pytest.approx(env[0]) and forces[0, 1, 0] == 0  # knot 0 of dim 0 moves only dim 0
    assert TM.smooth_basis(0).shape == (A, DOF)


def test_exploration_noise_is_smooth_in_time_and_bends_the_path(enc):
    smooth = DDPGCEM(_config(force_knots=4), enc)
    white = DDPGCEM(_config(force_knots=0), enc)

    def stats(learner: DDPGCEM) -> tuple[float, float]:
        n = learner.noise(200, 0.5)
        f = n[:, DOF:].reshape(200, TM.steps, DOF)[:, :30] / TM.force_envelope()[None, :30, None]
        lag1 = np.corrcoef(f[:, :-1].ravel(), f[:, 1:].ravel())[0, 1]
        dev = np.mean([np.abs(TM.rollout(np.zeros(DOF), n[i, DOF:].reshape(TM.steps, DOF))[:, 1]).max() for i in range(50)])
        return float(lag1), float(dev)

    s_corr, s_dev = stats(smooth)
    w_corr, w_dev = stats(white)
    assert s_corr > 0.9 and abs(w_corr) < 0.2
    assert s_dev > 2 * w_dev  # (measured 2.5x) coherent profiles move the hand; per-step noise cancels in the spring-damper


def test_cem_in_a_basis_reaches_an_optimum_inside_its_span():
    basis = TM.smooth_basis(4)
    rng = np.random.default_rng(3)
    z_opt = rng.uniform(-0.3, 0.3, basis.shape[1])
    opt = basis @ z_opt
    half = ((HIGH - LOW) / 2).astype(np.float64)
    score = _quadratic(opt, half)
    init = np.zeros(A)
    best, s = cem_search(score, init, LOW, HIGH, iterations=8, init_sigma=0.2, rng=np.random.default_rng(0), basis=basis)
    free, s_free = cem_search(score, init, LOW, HIGH, iterations=8, init_sigma=0.2, rng=np.random.default_rng(0))
    s0 = float(score(init[None])[0])
    assert s > s_free + 2.0 and s_free >= s0  # 35 coefficients are searched far better than 350 free numbers
    assert (s - s0) > 0.7 * (0 - s0)  # (measured 0.8 of the way to the optimum)
    with pytest.raises(ValueError, match="basis"):
        cem_search(score, init, LOW, HIGH, basis=basis[:10])


def test_critic_pessimism_is_the_heads_mean_minus_their_spread(enc):
    from concept2robot.models.policy import Critic

    critic = Critic(TM, enc, heads=3).eval()
    img = np.zeros((2, 24, 32, 3), np.uint8)
    a = torch.as_tensor((np.random.default_rng(0).uniform(-1, 1, (2, A)) * HIGH).astype(np.float32))
    with torch.no_grad():
        emb = critic.embed(img, [I0, I1])
        q = critic.q_heads(emb, a)
        assert q.shape == (2, 3) and q.std(-1).min() > 0  # independently initialised heads disagree
        assert torch.allclose(critic.q_from_embedding(emb, a), q.mean(-1))
        assert torch.allclose(critic.q_from_embedding(emb, a, 1.5), q.mean(-1) - 1.5 * q.std(-1, unbiased=False))
        assert critic.q_from_embedding(emb, a[:, None].expand(2, 5, A), 1.0).shape == (2, 5)
    with pytest.raises(ValueError, match="heads"):
        Critic(TM, enc, heads=0)
    one = DDPGCEM(_config(critic_heads=1), enc)
    with pytest.raises(ValueError, match="critic_heads"):
        DDPGCEM(_config(critic_heads=2), enc).load_state_dict(one.state_dict())


def test_self_imitation_pulls_the_actor_onto_a_replayed_success(enc):
    """A replayed action that scored above the critic's view of the actor's own action draws the actor
    to it; with the term off the actor stays where it was (the critic is flat at init)."""
    img = np.zeros((16, 24, 32, 3), np.uint8)
    target = np.zeros(A, np.float32)
    target[:DOF] = 0.6 * TM.goal_bounds
    batch = dict(images=img, instructions=[I0] * 16, actions=np.repeat(target[None], 16, 0), rewards=np.ones(16, np.float32))

    def distance_after(imitation: float) -> float:
        learner = DDPGCEM(_config(warmup_episodes=0, actor_imitation=imitation, actor_lr=1e-3, critic_lr=0.0,
                                  actor_update_every=1), enc)
        for _ in range(60):
            learner.update(batch)
        goal = learner.act(img[:1], [I0], explore=False, use_cem=False)[0, :DOF]
        return float(np.abs((goal - target[:DOF]) / TM.goal_bounds).mean())

    start = 0.6
    assert distance_after(5.0) < 0.25 * start
    assert distance_after(0.0) > 0.7 * start


def test_action_cost_pulls_cem_and_the_actor_towards_small_actions_where_q_is_flat(enc):
    """With a critic that is flat in the action (all weights zero), the objective is -cost alone: CEM
    returns a cheaper action than the actor's, and actor steps shrink the actor's action."""
    learner = DDPGCEM(_config(warmup_episodes=0, action_cost=0.2, actor_preact_penalty=0.0, actor_imitation=0.0,
                              actor_lr=1e-3, actor_update_every=1), enc)
    with pytest.raises(ValueError, match="action_cost"):
        _config(action_cost=-1.0)
    a = torch.as_tensor(np.stack([HIGH, np.zeros_like(HIGH)]).astype(np.float32))
    cost = learner.action_cost(a).numpy()
    assert cost == pytest.approx([0.4, 0.0])  # 0.2 x (goal dims at the bound + force dims at the bound)
    for p in learner.critic.parameters():
        p.data.zero_()
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (2, 24, 32, 3), dtype=np.uint8)
    ins = [I0, I1]
    start = (0.6 * HIGH[None].repeat(2, 0)).astype(np.float64)
    best, obj = learner.cem(img, ins, start)
    start_cost = learner.action_cost(torch.as_tensor(start, dtype=torch.float32)).numpy()
    assert np.all(obj > -start_cost + 1e-4)  # strictly cheaper than where it started
    assert np.all(obj == pytest.approx(-learner.action_cost(torch.as_tensor(best, dtype=torch.float32)).numpy(), abs=1e-5))

    def mean_abs() -> float:
        return float(np.abs(learner.act(img, ins, explore=False, use_cem=False) / np.maximum(HIGH, 1e-6)).mean())

    before = mean_abs()
    _update_on_a_flat_critic(learner, img, ins, 30)  # only the cost drives the actor
    assert mean_abs() < 0.8 * before


def test_gripper_cost_charges_only_the_gripper_and_cem_closes_it_where_q_is_flat(enc):
    """gripper_cost prices the goal's gripper change alone (motion dims cost nothing), and with a flat
    critic CEM shrinks the gripper opening it started from."""
    learner = DDPGCEM(_config(warmup_episodes=0, gripper_cost=0.5, goal_only=True), enc)
    with pytest.raises(ValueError, match="gripper_cost"):
        _config(gripper_cost=float("nan"))
    grip = DOF - 1
    moved, opened = np.zeros((2, A), np.float32), np.zeros((2, A), np.float32)
    moved[:, :grip] = HIGH[:grip]  # the whole motion at its bounds, gripper unchanged
    opened[:, grip] = HIGH[grip]  # only the gripper fully opened
    assert learner.action_cost(torch.as_tensor(moved)).numpy() == pytest.approx([0.0, 0.0])
    assert learner.action_cost(torch.as_tensor(opened)).numpy() == pytest.approx([0.5, 0.5])
    for p in learner.critic.parameters():
        p.data.zero_()
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (2, 24, 32, 3), dtype=np.uint8)
    start = moved.astype(np.float64) * 0.6
    start[:, grip] = 0.8
    best, obj = learner.cem(img, [I0, I1], start)
    assert np.all(best[:, grip] < 0.7)  # CEM closed the gripper from 0.8 ...
    assert np.all(obj == pytest.approx(-0.5 * np.abs(best[:, grip]), abs=1e-5))  # ... the objective is its price


def test_goal_anchor_pulls_cem_and_the_actor_towards_the_goal_stages_goal_and_is_checkpointed(enc):
    """With a flat critic the objective is the anchor's pull alone: CEM and actor steps move the goal
    towards the anchor actor's goal for each scene; the anchor travels in the state dict; without an
    anchor set (the goal stage) goal_anchor changes nothing."""
    with pytest.raises(ValueError, match="goal_anchor"):
        _config(goal_anchor=-1.0)
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (2, 24, 32, 3), dtype=np.uint8)
    ins = [I0, I1]
    goal_stage = DDPGCEM(_config(goal_only=True, seed=3), enc)
    with torch.no_grad():  # a goal stage whose goal sits well away from the zero start below
        goal_stage.actor.goal_head[-1].bias.copy_(torch.full((DOF,), 1.5))
    anchor_goal = goal_stage.act(img, ins, explore=False, use_cem=False)[:, :DOF]
    assert np.all(np.abs(anchor_goal) > 0.3 * HIGH[:DOF])

    learner = DDPGCEM(_config(warmup_episodes=0, goal_anchor=2.0, actor_preact_penalty=0.0, actor_imitation=0.0,
                              actor_lr=1e-3, actor_update_every=1), enc)
    for p in learner.critic.parameters():
        p.data.zero_()
    start = np.zeros((2, A))
    assert learner.anchor_goals(torch.from_numpy(img), learner._tokens(ins)) is None
    _, obj = learner.cem(img, ins, start)
    assert obj == pytest.approx([0.0, 0.0], abs=1e-6)  # no anchor yet: a flat objective

    learner.set_goal_anchor(goal_stage.actor.state_dict())
    half = (HIGH[:DOF] - LOW[:DOF]) / 2
    pen = learner.penalty(torch.zeros(2, A), torch.as_tensor(anchor_goal)).numpy()
    assert pen == pytest.approx(2.0 * ((anchor_goal / half) ** 2).mean(1), rel=1e-5)
    best, obj = learner.cem(img, ins, start)
    assert np.all(obj > -pen + 1e-3)  # CEM walked towards the anchor: a strictly smaller pull
    assert np.abs(best[:, :DOF] - anchor_goal).mean() < 0.95 * np.abs(anchor_goal).mean()

    def gap() -> float:
        return float(np.abs(learner.act(img, ins, explore=False, use_cem=False)[:, :DOF] - anchor_goal).mean())

    before = gap()
    _update_on_a_flat_critic(learner, img, ins, 40)  # only the anchor drives the actor
    assert gap() < 0.7 * before

    restored = DDPGCEM(_config(warmup_episodes=0, goal_anchor=2.0), enc)
    restored.load_state_dict(torch.load(_saved(learner.state_dict()), weights_only=True))
    np.testing.assert_allclose(restored.anchor_goals(torch.from_numpy(img), restored._tokens(ins)).numpy(),
                               anchor_goal, atol=1e-6)


def _saved(state) -> io.BytesIO:
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    return buf


def _update_on_a_flat_critic(learner: DDPGCEM, img: np.ndarray, ins: list[str], steps: int) -> None:
    """``steps`` learner updates with the critic's weights zeroed before each: Q stays flat, so only
    the actor's other terms (costs, anchor) move it."""
    batch = dict(images=img, instructions=ins, actions=np.zeros((2, A), np.float32), rewards=np.zeros(2, np.float32))
    for _ in range(steps):
        for p in learner.critic.parameters():
            p.data.zero_()
        learner.update(batch)


def test_gripper_switches_cross_the_grasp_threshold_late_and_keep_the_arm(enc):
    learner = DDPGCEM(_config(explore_gripper=0.5), enc)
    base = learner._clip(learner.noise(100, 0.3))
    acts, steps = learner.gripper_switches(base)
    assert np.all(acts >= LOW) and np.all(acts <= HIGH)
    T = TM.steps
    assert steps.min() >= int(0.3 * T) and steps.max() <= int(0.9 * T) and np.ptp(steps) > 0.4 * T
    lag, lift = [], []
    for a, b, k in zip(acts, base, steps):
        p, q = TM.rollout(*TM.split(a)), TM.rollout(*TM.split(b))
        crossed = np.flatnonzero(np.abs(p[:, 6]) >= 0.5)
        lag.append(k - crossed[0])
        # the arm's path is the actor's up to the switch (the lift starts after it)
        assert np.abs(p[: k + 1, :6] - q[: k + 1, :6]).max() < 1e-3
        lift.append(p[-1, 2] - q[-1, 2])
    lag = np.array(lag)
    # measured: at the drawn step or one early (the path flattens late), never after it
    assert lag.min() >= 0 and lag.max() <= 2 and np.mean(lag == 0) > 0.6
    assert 0.3 < np.mean(acts[:, 6] > 0) < 0.7  # opens or closes
    assert np.all((np.abs(acts[:, 6]) > 0.5) & (np.abs(acts[:, 6]) < 1.0))
    lift = np.array(lift)
    assert lift.min() > -0.005 and 0.04 < np.median(lift) < 0.09  # 0 .. 12 cm of lift after the switch
    img = np.zeros((1, 24, 32, 3), np.uint8)
    learner.episodes = learner.config.warmup_episodes
    explored = np.concatenate([learner.act(img, [I0], explore=True, use_cem=False) for _ in range(60)])
    switched = np.isclose(np.abs(explored[:, DOF:][:, DOF - 1::DOF]).max(axis=1), 0.0)  # no gripper forces
    assert 0.3 < switched.mean() < 0.7
    goal_only = DDPGCEM(_config(explore_gripper=1.0, goal_only=True), enc)
    g_acts, _ = goal_only.gripper_switches(goal_only._clip(goal_only.noise(10, 0.3)))
    assert np.all(g_acts[:, DOF:] == 0.0) and np.all(np.abs(g_acts[:, 6]) > 0.5)
    with pytest.raises(ValueError, match="explore_gripper"):
        DDPGConfig(explore_gripper=-0.1)


def test_workspace_cost_prices_only_the_plan_outside_the_box_and_cem_and_the_actor_pull_it_back(enc):
    """workspace_violation follows the trajectory model's own rollout: 0 for a plan inside the box, the
    mean depth beyond its faces (over the half range) otherwise; with a flat critic CEM and actor steps
    bring a plan that dives under the floor back above it; the box is checkpointed."""
    learner = DDPGCEM(_config(warmup_episodes=0, workspace_cost=1.0, actor_preact_penalty=0.0,
                              actor_imitation=0.0, actor_lr=1e-3, actor_update_every=1), enc)
    with pytest.raises(ValueError, match="workspace_cost"):
        _config(workspace_cost=-0.5)
    box = np.array([[-0.3, -0.3, -0.1], [0.3, 0.3, 0.4]])
    rng = np.random.default_rng(1)
    acts = learner._clip(learner.noise(6, 0.4)).astype(np.float64)
    acts[0, :3], acts[0, DOF:] = [0.1, -0.1, 0.05], 0.0  # a short straight move: inside the box
    acts[1, :3], acts[1, DOF:] = [0.0, 0.0, -0.4], 0.0  # straight down, 30 cm under the floor at the end
    paths = np.stack([TM.rollout(*TM.split(a))[:, :3] for a in acts])
    expected = ((np.maximum(box[0] - paths, 0) + np.maximum(paths - box[1], 0)) / 0.5).sum(-1).mean(-1)
    t = torch.as_tensor(acts, dtype=torch.float32)
    assert learner.workspace_violation(t).numpy() == pytest.approx(np.zeros(6))  # no box yet: no cost
    learner.set_workspace(box)
    got = learner.workspace_violation(t).numpy()
    assert got == pytest.approx(expected, abs=1e-5)
    assert got[0] == 0.0 and got[1] > 0.3
    assert learner.penalty(t).numpy() == pytest.approx(got, abs=1e-5)  # no other cost configured
    restored = DDPGCEM(_config(workspace_cost=1.0), enc)
    restored.load_state_dict(learner.state_dict())
    assert np.allclose(restored.workspace, box)
    # workspace_reach cuts the box to +-reach about the start, with or without a workspace box
    reach = 0.2
    cut = np.stack([np.maximum(box[0], -reach), np.minimum(box[1], reach)])
    for given, priced in ((None, np.array([[-reach] * 3, [reach] * 3])), (box, cut)):
        near = DDPGCEM(_config(workspace_cost=1.0, workspace_reach=reach), enc)
        near.set_workspace(given)
        want = ((np.maximum(priced[0] - paths, 0) + np.maximum(paths - priced[1], 0)) / 0.5).sum(-1).mean(-1)
        assert near.workspace_violation(t).numpy() == pytest.approx(want, abs=1e-5)
    assert np.all(want >= expected - 1e-6) and want.sum() > expected.sum() + 0.01  # the cut box prices more
    for p in learner.critic.parameters():
        p.data.zero_()
    img = rng.integers(0, 256, (2, 24, 32, 3), dtype=np.uint8)
    best, obj = learner.cem(img, [I0, I1], acts[[1, 1]])
    assert np.all(obj > -got[1] + 0.05) and np.all(best[:, 2] > acts[1, 2] + 0.05)  # CEM rose towards the floor

    def depth() -> float:
        a = learner.act(img, [I0, I1], explore=False, use_cem=False)
        return float(learner.workspace_violation(torch.as_tensor(a)).mean())

    # an actor that dives: bias its goal-z output down, then let the cost alone drive it
    with torch.no_grad():
        learner.actor.goal_head[-1].bias[2] -= 3.0
    before = depth()
    assert before > 0.05
    _update_on_a_flat_critic(learner, img, [I0, I1], 30)
    assert depth() < 0.5 * before
