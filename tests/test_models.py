"""Language, vision, actor and critic networks (stage-1 building blocks)."""
from __future__ import annotations


import numpy as np
import pytest
import torch

from concept2robot.models.language import (
    InstructionEmbedding,
    LanguageEncoder,
    TokenFeatures,
    mean_pool,
)
from concept2robot.models.policy import Actor, Critic, TaskEncoder
from concept2robot.models.vision import CompactCNN, ResNet18Encoder, make_vision_encoder
from concept2robot.trajectory import DOF, TrajectoryModel

TABLE_I = [
    "Moving something away from something",
    "Moving something closer to something",
    "Pulling something from left to right",
    "Pulling something from right to left",
    "Pushing something from left to right",
    "Pushing something from right to left",
    "Putting something behind something",
    "Putting something in front of something",
]
L2R, R2L = TABLE_I[4], TABLE_I[5]


@pytest.fixture(scope="module")
def enc() -> LanguageEncoder:
    return LanguageEncoder()


def cos(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(torch.nn.functional.cosine_similarity(a.flatten(), b.flatten(), dim=0))


# --- language ---------------------------------------------------------------------------------------
def test_token_features_shape_mask_and_memory_cache(enc):
    tf = enc.encode([L2R, R2L, L2R])
    assert tf.features.shape == (3, enc.max_length, enc.dim) and enc.dim == 384
    assert tf.mask.dtype == torch.bool
    assert tf.mask[0].sum() == 8  # [CLS] pushing something from left to right [SEP]
    assert torch.all(tf.features[0][~tf.mask[0]] == 0)  # padding zeroed
    assert torch.equal(tf.features[0], tf.features[2])
    calls = enc.model_calls
    again = enc.encode(["  Pushing   something from left to right "])  # whitespace-normalised key
    assert enc.model_calls == calls
    assert torch.equal(again.features[0], tf.features[0])


def test_disk_cache_serves_a_fresh_encoder_without_the_model(enc, tmp_path):
    a = LanguageEncoder(cache_dir=tmp_path)
    first = a.encode([L2R, TABLE_I[0]])
    assert len(list(tmp_path.glob("lang_*.npz"))) == 2
    b = LanguageEncoder(cache_dir=tmp_path)
    second = b.encode([TABLE_I[0], L2R])
    assert b.model_calls == 0 and b._model is None
    assert torch.equal(second.features[1], first.features[0])
    assert torch.equal(second.mask[0], first.mask[1])
    # another max length is another key
    c = LanguageEncoder(cache_dir=tmp_path, max_length=16)
    assert c.encode([L2R]).features.shape == (1, 16, 384) and c.model_calls == 1


def test_model_dir_argument(enc, tmp_path):
    same = LanguageEncoder(model_dir=enc.model_dir)
    assert torch.equal(same.encode([L2R]).features, enc.encode([L2R]).features)
    with pytest.raises(FileNotFoundError, match="config.json"):
        LanguageEncoder(model_dir=tmp_path)


@pytest.mark.parametrize("bad", ["", "   ", "\t\n"])
def test_empty_instruction_raises(enc, bad):
    with pytest.raises(ValueError, match="empty"):
        enc.encode([L2R, bad])


def test_non_string_instruction_raises(enc):
    with pytest.raises(TypeError):
        enc.encode([3])
    with pytest.raises(TypeError):
        enc.encode(L2R)  # a bare string, not a list


def test_mirror_pair_direction_tokens_differ_while_mean_pool_does_not(enc):
    tf = enc.encode([L2R, R2L])
    mp = mean_pool(tf)
    assert cos(mp[0], mp[1]) > 0.99  # the problem
    # token 4 = first direction word, token 6 = second one
    assert cos(tf.features[0, 4], tf.features[1, 4]) < 0.95
    assert cos(tf.features[0, 6], tf.features[1, 6]) < 0.97


def test_instruction_embedding_learns_to_separate_table_i(enc):
    tf = enc.encode(TABLE_I)
    torch.manual_seed(0)
    emb = InstructionEmbedding(enc.dim, max_length=enc.max_length)
    head = torch.nn.Linear(128, len(TABLE_I))
    opt = torch.optim.Adam([*emb.parameters(), *head.parameters()], lr=1e-3)
    y = torch.arange(len(TABLE_I))
    for _ in range(80):
        loss = torch.nn.functional.cross_entropy(head(emb(tf)), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        e = emb(tf)
        acc = (head(e).argmax(1) == y).float().mean().item()
        att = emb.attention(tf)
    assert e.shape == (8, 128)
    assert acc == 1.0 and loss.item() < 0.05
    assert torch.allclose(att.sum(1), torch.ones(8, emb.heads), atol=1e-5)
    assert torch.all(att[~tf.mask] == 0)
    mp = mean_pool(tf)
    for i, j in [(2, 3), (4, 5)]:  # the mirror pairs
        mean_gap = 1 - cos(mp[i], mp[j])
        learned_gap = 1 - cos(e[i], e[j])
        assert learned_gap > 20 * mean_gap, (learned_gap, mean_gap)


# --- vision -----------------------------------------------------------------------------------------
def test_vision_encoders_accept_uint8_and_float_identically():
    torch.manual_seed(0)
    img = torch.randint(0, 256, (2, 120, 160, 3), dtype=torch.uint8)
    as_float = img.permute(0, 3, 1, 2).float() / 255.0
    for net in (CompactCNN(), ResNet18Encoder()):
        net.eval()
        with torch.no_grad():
            a, b = net(img), net(as_float)
        assert a.shape == (2, 256)
        assert torch.allclose(a, b, atol=1e-5)
    with pytest.raises(ValueError):
        CompactCNN()(img.permute(0, 3, 1, 2).contiguous())  # uint8 must be channel-last
    with pytest.raises(ValueError):
        CompactCNN()(img[0])  # unbatched


def test_make_vision_encoder():
    assert isinstance(make_vision_encoder("compact"), CompactCNN)
    assert isinstance(make_vision_encoder("ResNet18"), ResNet18Encoder)
    with pytest.raises(ValueError, match="resnet18"):
        make_vision_encoder("vgg")


# --- actor ------------------------------------------------------------------------------------------
def _images(n: int, seed: int = 0, hw=(120, 160)) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (n, *hw, 3), dtype=torch.uint8, generator=g)


def _saturating(actor: Actor) -> None:
    """Blow up the output layers so tanh saturates: the bounds then are tight, not trivially met."""
    with torch.no_grad():
        actor.goal_head[-1].weight.mul_(3e3)
        actor.force_head[-1].weight.mul_(3e3)


def test_actor_output_shape_layout_and_bounds(enc):
    tm = TrajectoryModel()
    torch.manual_seed(0)
    actor = Actor(tm, enc, vision="compact")
    _saturating(actor)
    with torch.no_grad():
        a = actor(_images(4), [L2R, R2L, TABLE_I[0], TABLE_I[6]]).numpy()
    assert a.shape == (4, 350) and a.dtype == np.float32
    low, high = tm.action_low_high()
    assert np.all(a >= low) and np.all(a <= high)
    env = tm.force_envelope()
    for row in a:
        goal, forces = tm.split(row)
        assert np.all(np.abs(goal) <= tm.goal_bounds + 1e-6)
        assert forces.shape == (49, DOF)
        assert np.all(np.abs(forces) <= env[:, None] + 1e-4)
        assert np.abs(forces).max() > 40  # saturated: reaches near +-49 early ...
        assert np.abs(forces[-1]).max() <= 1.0 + 1e-4  # ... and <= 1 at the last step
        np.testing.assert_allclose(tm.validate_action(row), row, atol=1e-4)  # nothing to clip


def test_actor_goal_only_outputs_zero_forces(enc):
    torch.manual_seed(0)
    actor = Actor(TrajectoryModel(goal_only=True), enc)
    _saturating(actor)
    with torch.no_grad():
        a = actor(_images(3), [L2R] * 3)
    assert a.shape == (3, 350)
    assert torch.all(a[:, DOF:] == 0)
    assert torch.all(a[:, :DOF].abs() > 0)


def test_actor_accepts_strings_or_token_features_and_numpy_images(enc):
    torch.manual_seed(0)
    actor = Actor(TrajectoryModel(), enc).eval()
    img = _images(2)
    with torch.no_grad():
        a = actor(img, [L2R, R2L])
        b = actor(img.numpy(), enc.encode([L2R, R2L]))
    assert torch.equal(a, b)
    bare = Actor(TrajectoryModel(), token_dim=enc.dim)
    with pytest.raises(ValueError, match="LanguageEncoder"):
        bare(img, [L2R, R2L])
    with pytest.raises(ValueError, match="one instruction per image"):
        actor(img, [L2R])


def test_resnet18_actor_and_critic_forward(enc):
    torch.manual_seed(0)
    actor, critic = Actor(TrajectoryModel(), enc, vision="resnet18"), Critic(TrajectoryModel(), enc, vision="resnet18")
    img = _images(2)
    a = actor(img, [L2R, R2L])
    q = critic(img, [L2R, R2L], a)
    assert a.shape == (2, 350) and q.shape == (2,)
    q.sum().backward()
    assert actor.encoder.vision.trunk[0].weight.grad is not None  # trained end-to-end


# --- critic -----------------------------------------------------------------------------------------
def test_critic_shapes_for_actions_and_candidate_sets(enc):
    torch.manual_seed(0)
    critic = Critic(TrajectoryModel(), enc).eval()
    img = _images(2)
    with torch.no_grad():
        emb = critic.embed(img, [L2R, R2L])
        a = torch.zeros(2, 350)
        q = critic.q_from_embedding(emb, a)
        cands = torch.zeros(2, 5, 350)
        qm = critic.q_from_embedding(emb, cands)
    assert emb.shape == (2, 384) and q.shape == (2,) and qm.shape == (2, 5)
    assert torch.allclose(qm[:, 0], q, atol=1e-6)
    assert torch.allclose(critic(img, [L2R, R2L], a), q, atol=1e-6)
    with pytest.raises(ValueError, match="last dim"):
        critic.q_from_embedding(emb, torch.zeros(2, 349))


def test_critic_fits_a_known_reward_of_the_action(enc):
    """Regress r(a) on fresh random actions; held-out MSE must beat the constant predictor by far."""
    tm = TrajectoryModel()
    low, high = tm.action_low_high()
    rng = np.random.default_rng(0)
    target = np.array([0.6, -0.4])

    def reward(a: np.ndarray) -> np.ndarray:
        g = a[:, :2] / tm.goal_bounds[:2]
        f = a[:, DOF : DOF + 3 * DOF].mean(1) / tm.steps  # early forces, normalised
        return (1.0 - 0.5 * ((g - target) ** 2).sum(1) + 0.3 * np.tanh(3 * f)).astype(np.float32)

    def actions(n: int) -> np.ndarray:
        return (rng.uniform(-1, 1, (n, 350)) * high).astype(np.float32)

    torch.manual_seed(0)
    critic = Critic(tm, enc)
    tf = enc.encode([L2R]).index([0] * 64)
    img = _images(1, hw=(24, 32)).expand(64, -1, -1, -1)  # small image: the test is about the action
    opt = torch.optim.Adam(critic.parameters(), lr=3e-3)
    for _ in range(150):
        a = actions(64)
        q = critic(img, tf, torch.from_numpy(a))
        loss = torch.nn.functional.mse_loss(q, torch.from_numpy(reward(a)))
        opt.zero_grad()
        loss.backward()
        opt.step()
    a = actions(64 * 4)
    r = reward(a)
    with torch.no_grad():
        q = torch.cat([critic(img, tf, torch.from_numpy(a[i : i + 64])) for i in range(0, len(a), 64)]).numpy()
    mse, const_mse = float(((q - r) ** 2).mean()), float(r.var())
    print(f"critic fit: held-out mse {mse:.4f}, constant predictor {const_mse:.4f}")
    assert mse < 0.5 * const_mse, (mse, const_mse)  # a constant predictor scores const_mse


def test_task_encoder_requires_language_or_token_dim():
    with pytest.raises(ValueError):
        TaskEncoder()
    te = TaskEncoder(token_dim=8)
    tf = TokenFeatures(torch.randn(2, 5, 8), torch.ones(2, 5, dtype=torch.bool))
    assert te(_images(2, hw=(30, 40)), tf).shape == (2, 384)
