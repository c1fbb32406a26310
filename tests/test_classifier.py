"""Classifiers, training / evaluation / resume, the CLI, and the rewards built on a trained checkpoint."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest
import torch

from concept2robot import cli
from concept2robot.demos.sthsth import LabelSet, SthSthDataset, load_labels, write_synthetic_sthsth
from concept2robot.demos.video_io import read_video
from concept2robot.rewards.classifiers import ARCHS, DEFAULT_CLIPS, make_classifier, make_video_classifier
from concept2robot.rewards.reward import (
    ClassifierEnsembleReward,
    ImageClassifierReward,
    RewardModel,
    SuccessReward,
    VideoClassifierReward,
    convert_rewards,
    make_reward,
    transform_probability,
)
from concept2robot.rewards.training import (
    CLOSE_CAMERA,
    CORNER_CAMERA,
    CheckpointMismatchError,
    builtin_classifier_path,
    checkpoint_info,
    export_classifier,
    evaluate_classifier,
    load_classifier,
    train_classifier,
)
from concept2robot.sim.record import EpisodeRecord

CLASS_IDS = (93, 94, 45)
EPOCHS = 8
FAST = dict(batch_size=8, seed=0, device="cpu", progress=False, num_threads=1)




@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("sthsth")
    write_synthetic_sthsth(root, class_ids=CLASS_IDS, train_per_class=8, val_per_class=4, frames=16)
    return root


@pytest.fixture(scope="module")
def trained(data, tmp_path_factory):
    """The compact classifier at its default clip (16x64x64): 8 epochs, batch 4 (6 steps an epoch).

    Over 3 data seeds x 4 training seeds this reached 100% validation accuracy by epoch 6 in every run.
    """
    out = tmp_path_factory.mktemp("ckpt")
    t0 = time.perf_counter()
    summary = train_classifier(data, "compact", out / "compact.pt", epochs=EPOCHS, cache_dir=out / "cache", **dict(FAST, batch_size=4))
    summary["wall"] = time.perf_counter() - t0
    print(f"\ncompact classifier: {EPOCHS} epochs on 24 clips in {summary['wall']:.1f} s")
    return out / "compact.pt", summary


def _record(frames: np.ndarray, task_id: int, failed: bool = False) -> EpisodeRecord:
    t = 49
    return EpisodeRecord(
        task_id=task_id, seed=0, action=np.zeros(7 + 7 * t), frames=frames, frame_steps=np.arange(len(frames)),
        ee_start=np.zeros(7), ee_commanded=np.zeros((t, 7)), ee_reached=np.zeros((t, 7)), object_names=("box",),
        object_poses=np.zeros((t + 1, 1, 7)), contact=np.zeros((t + 1, 1), bool), finger_contact=np.zeros((t + 1, 1), bool),
        held=np.zeros((t + 1, 1), bool), ee_positions=np.zeros((t + 1, 3)), failed=failed,
    )


def _validation_videos(data):
    entries = json.loads((data / "validation.json").read_text())
    labels = load_labels()
    return [(read_video(data / "videos" / f"{e['id']}.webm"), labels.id_of(e["template"])) for e in entries]


# -- architectures ---------------------------------------------------------------------------------
def test_every_arch_outputs_174_logits():
    small = {"compact": (8, 32), "model3d": (4, 32), "r3d_18": (4, 32), "r2plus1d_18": (4, 32),
             "image_resnet18": (2, 32), "image_compact": (2, 32)}
    assert set(small) == set(ARCHS) == set(DEFAULT_CLIPS)
    for arch, (t, s) in small.items():
        model = make_classifier(arch).eval()
        with torch.no_grad():
            out = model(torch.randn(2, 3, t, s, s))
        assert out.shape == (2, 174), arch
    m3d = make_video_classifier("model3d")
    convs = [m for m in m3d.modules() if isinstance(m, torch.nn.Conv3d)]
    assert [c.out_channels for c in convs] == [32, 64, 128, 128, 128, 256, 256, 256, 512, 512, 512]
    assert convs[0].kernel_size == (3, 5, 5) and sum(c.stride[1] == 2 for c in convs) == 5
    with pytest.raises(ValueError, match="unknown classifier arch"):
        make_video_classifier("image_compact")


def test_image_classifier_reads_only_first_and_last_frame():
    model = make_classifier("image_compact").eval()
    x = torch.randn(1, 3, 6, 32, 32)
    y = x.clone()
    y[:, :, 1:-1] = torch.randn(1, 3, 4, 32, 32)
    with torch.no_grad():
        assert torch.allclose(model(x), model(y))
        z = x.clone()
        z[:, :, -1] += 1
        assert not torch.allclose(model(x), model(z))


# -- training / evaluation -------------------------------------------------------------------------
def test_compact_classifier_learns_the_tiny_set(trained, data):
    ckpt, summary = trained
    assert summary["epochs"] == EPOCHS and summary["val_top1"] >= 0.9, summary["history"]
    result = evaluate_classifier(data, ckpt, "validation")
    assert result["clips"] == 12 and result["top1"] >= 0.9 and result["top5"] >= result["top1"]
    assert set(result["per_class"]) == {load_labels().template(c) for c in CLASS_IDS}
    assert set(result["per_class_id"]) == {str(c) for c in CLASS_IDS}
    png = result["confusion_png"]
    assert png and open(png, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    assert list(ckpt.parent.glob("compact_tb/events.out.tfevents.*"))  # TensorBoard logs


def test_checkpoint_resumes(trained, data):
    ckpt, _ = trained
    fast = dict(FAST, batch_size=4, cache_dir=ckpt.parent / "cache")
    again = train_classifier(data, "compact", ckpt, epochs=EPOCHS, **fast)  # already done: no work
    assert again["resumed_from"] == EPOCHS and again["epochs"] == EPOCHS
    more = train_classifier(data, "compact", ckpt, epochs=EPOCHS + 1, tensorboard=False, **fast)
    assert more["resumed_from"] == EPOCHS and more["epochs"] == EPOCHS + 1 and more["val_top1"] >= 0.9
    with pytest.raises(CheckpointMismatchError, match="arch"):
        train_classifier(data, "image_compact", ckpt, epochs=EPOCHS + 2, **FAST)


def test_warm_start_begins_where_its_checkpoint_ended(trained, data, tmp_path):
    """``--init``: a new run starts from another checkpoint's weights (lr ~0 keeps them: validation is
    as good after one epoch as the 8-epoch source, where a cold run is near chance); wrong arch refused."""
    ckpt, summary = trained
    fast = dict(FAST, batch_size=4, cache_dir=ckpt.parent / "cache", tensorboard=False, lr=1e-9)
    cold = train_classifier(data, "compact", tmp_path / "cold.pt", epochs=1, **fast)
    rc = cli.main(["classifier", "train", "--data", str(data), "--out", str(tmp_path / "warm.pt"), "--epochs", "1",
                   "--init", str(ckpt), "--batch-size", "4", "--lr", "1e-9", "--threads", "1", "--no-tensorboard",
                   "--cache-dir", str(ckpt.parent / "cache"), "--json"])
    assert rc == 0
    warm = torch.load(tmp_path / "warm.pt", weights_only=True)
    assert warm["epoch"] == 1 and warm["config"]["init_from"] == str(ckpt)
    assert warm["history"][-1]["val_top1"] >= 0.9 > cold["val_top1"] + 0.2
    with pytest.raises(CheckpointMismatchError, match="arch"):
        train_classifier(data, "image_compact", tmp_path / "img.pt", epochs=1, init_from=ckpt, **FAST)
    # another input resolution fits the same weights (adaptive pooling) and keeps what they learnt
    big = train_classifier(data, "compact", tmp_path / "big.pt", epochs=1, init_from=ckpt, size=80, **fast)
    assert torch.load(tmp_path / "big.pt", weights_only=True)["clip"]["size"] == 80
    assert big["val_top1"] > cold["val_top1"] + 0.2
    with pytest.raises(CheckpointMismatchError, match="clip"):  # a clip length it never saw is refused
        train_classifier(data, "compact", tmp_path / "short.pt", epochs=1, init_from=ckpt, clip_len=8, **fast)


def test_an_ordered_head_warm_starts_from_a_max_pooled_model_and_keeps_what_it_learnt(trained, data, tmp_path):
    """``--pool ordered --init``: the head of one pooled vector is spread over the clip's stretches in
    order (its first scores are the old head on their mean), the run keeps the source's accuracy where a
    cold ordered run is near chance, the checkpoint loads as an ordered model; other kwargs still refused."""
    ckpt, _ = trained
    pooled, _ = load_classifier(ckpt)
    ordered = make_video_classifier("compact", pool="ordered").eval()
    assert ordered.load_warm_start(pooled.state_dict()) == "spread over 4 ordered segments"
    assert ordered.head.in_features == 4 * pooled.head.in_features
    x = torch.randn(3, 3, 16, 64, 64)
    with torch.no_grad():
        stretches = ordered.pool(ordered.features(x)).flatten(2)  # (B, C, 4): max over space, time kept
        assert stretches.shape[2] == 4
        expected = pooled.head(stretches.mean(2))
        assert torch.allclose(ordered(x), expected, atol=1e-4)
        assert not torch.allclose(ordered(x), pooled(x), atol=1e-2)  # a different model, not a copy
    fast = dict(FAST, batch_size=4, cache_dir=ckpt.parent / "cache", tensorboard=False, lr=1e-9)
    cold = train_classifier(data, "compact", tmp_path / "cold.pt", epochs=1, arch_kwargs={"pool": "ordered"}, **fast)
    rc = cli.main(["classifier", "train", "--data", str(data), "--out", str(tmp_path / "ordered.pt"), "--epochs", "1",
                   "--pool", "ordered", "--init", str(ckpt), "--batch-size", "4", "--lr", "1e-9", "--threads", "1",
                   "--no-tensorboard", "--cache-dir", str(ckpt.parent / "cache"), "--json"])
    assert rc == 0
    warm = torch.load(tmp_path / "ordered.pt", weights_only=True)
    assert warm["arch_kwargs"] == {"pool": "ordered"} and warm["config"]["init_head"].startswith("spread")
    assert warm["history"][-1]["val_top1"] >= 0.9 > cold["val_top1"] + 0.2
    model, _ = load_classifier(tmp_path / "ordered.pt")
    assert model.segments == 4 and model.head.in_features == 4 * 8 * 24
    with pytest.raises(CheckpointMismatchError, match="arch_kwargs"):  # the pooling may change, the width not
        train_classifier(data, "compact", tmp_path / "wide.pt", epochs=1, init_from=ckpt,
                         arch_kwargs={"pool": "ordered", "width": 16}, **fast)
    with pytest.raises(SystemExit, match="--pool"):
        cli.main(["classifier", "train", "--data", str(data), "--out", str(tmp_path / "x.pt"), "--arch", "model3d",
                  "--pool", "ordered"])


def test_resumed_run_equals_uninterrupted_run(data, tmp_path):
    small = dict(FAST, clip_len=4, size=32, tensorboard=False)
    straight = tmp_path / "straight.pt"
    train_classifier(data, "compact", straight, epochs=2, **small)
    split = tmp_path / "split.pt"
    train_classifier(data, "compact", split, epochs=1, **small)
    # the second half through the CLI: `classifier train` resumes from --out
    rc = cli.main(["classifier", "train", "--data", str(data), "--arch", "compact", "--out", str(split), "--epochs", "2",
                   "--batch-size", "8", "--clip-len", "4", "--size", "32", "--threads", "1", "--no-tensorboard", "--json"])
    assert rc == 0
    a, b = torch.load(straight, weights_only=True), torch.load(split, weights_only=True)
    assert a["epoch"] == b["epoch"] == 2
    for key in a["model"]:
        assert torch.equal(a["model"][key], b["model"][key]), key


def test_cli_eval_json(trained, data, capsys):
    ckpt, _ = trained
    assert cli.main(["classifier", "eval", "--data", str(data), "--ckpt", str(ckpt), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert {"top1", "top5", "clips", "per_class"} <= set(result)
    assert result["clips"] == 12 and result["top1"] >= 0.9


def test_mismatched_checkpoint_gives_a_clear_error(trained, tmp_path):
    ckpt, _ = trained
    with pytest.raises(CheckpointMismatchError, match="arch mismatch.*'compact'.*'model3d'"):
        load_classifier(ckpt, arch="model3d")
    with pytest.raises(CheckpointMismatchError, match="number of classes"):
        load_classifier(ckpt, num_classes=10)
    swapped = list(load_labels().templates)
    swapped[93], swapped[94] = swapped[94], swapped[93]
    with pytest.raises(CheckpointMismatchError, match="label set.*id 93"):
        load_classifier(ckpt, labels=LabelSet(tuple(swapped)))
    with pytest.raises(CheckpointMismatchError, match="classifier kind"):
        ImageClassifierReward(ckpt)
    data = torch.load(ckpt, weights_only=True)
    data["arch"] = "image_compact"
    forged = tmp_path / "forged.pt"
    torch.save(data, forged)
    with pytest.raises(CheckpointMismatchError, match="weights"):
        load_classifier(forged)
    with pytest.raises(FileNotFoundError):
        load_classifier(tmp_path / "nope.pt")
    model, clip = load_classifier(ckpt, arch="compact", num_classes=174, labels=load_labels(), kind="video")
    assert clip.clip_len == 16 and clip.size == 64 and not model.training


# -- rewards ---------------------------------------------------------------------------------------
def test_video_reward_prefers_the_matching_task(trained, data):
    ckpt, _ = trained
    reward = VideoClassifierReward(ckpt, batch_size=4)
    assert isinstance(reward, RewardModel)
    videos = _validation_videos(data)
    matched = reward.score([_record(f, cid) for f, cid in videos])
    wrong = {93: 94, 94: 93, 45: 93}
    mismatched = reward.score([_record(f, wrong[cid]) for f, cid in videos])
    assert matched.shape == (12,) and np.all((matched >= 0) & (matched <= 1))
    assert (matched > mismatched).mean() >= 0.9 and matched.mean() > 0.5 > mismatched.mean()
    # failed episodes are not scored
    mixed = reward.score([_record(videos[0][0], videos[0][1], failed=True), _record(videos[0][0], videos[0][1])])
    assert mixed[0] == pytest.approx(-0.1) and mixed[1] == pytest.approx(matched[0], abs=1e-5)
    sig = VideoClassifierReward(ckpt, transform="sigmoid").score([_record(f, cid) for f, cid in videos[:3]])
    assert np.allclose(sig, 1 / (1 + np.exp(-(174 * matched[:3] - 2))), atol=1e-4)
    log = VideoClassifierReward(ckpt, transform="log").score([_record(f, cid) for f, cid in videos[:3]])
    assert np.allclose(log, 1 + np.log10(np.maximum(matched[:3], 1e-4)) / 4, atol=1e-4) and np.all(log <= 1)
    with pytest.raises(ValueError, match="transform must be one of"):
        VideoClassifierReward(ckpt, transform="exp")
    # robot-like episodes: 50 frames at 160x120 are sampled down to the clip length
    long = np.repeat(videos[0][0], 3, axis=0)[:50]
    assert reward.score([_record(long, videos[0][1])]).shape == (1,)
    with pytest.raises(ValueError, match="task id"):
        reward.score([_record(videos[0][0], 174)])


def test_ensemble_reward_combines_its_members_and_a_doubting_member_vetoes(trained, data, tmp_path):
    ckpt, _ = trained
    weak = tmp_path / "weak.pt"  # one epoch, another seed: a member that often disagrees
    train_classifier(data, "compact", weak, epochs=1, tensorboard=False, **dict(FAST, seed=3))
    videos = _validation_videos(data)
    records = [_record(f, cid) for f, cid in videos] + [_record(videos[0][0], videos[0][1], failed=True)]
    single = [VideoClassifierReward(c).score(records[:-1]) for c in (ckpt, weak)]
    p = np.stack(single)
    geo = make_reward("video", ckpt=[ckpt, weak])
    assert isinstance(geo, ClassifierEnsembleReward) and isinstance(geo, RewardModel)
    g = geo.score(records)
    assert g[-1] == pytest.approx(-0.1)  # failed episodes are not scored
    assert np.allclose(g[:-1], np.sqrt(p[0] * p[1]), atol=1e-5)
    rewards, members = geo.score_with_members(records)  # one pass gives both, for probes
    assert np.array_equal(rewards, g) and np.allclose(members[:, :-1], p, atol=1e-6)
    assert np.isnan(members[:, -1]).all()  # a failed episode is no member's score
    lo = make_reward("video", ckpt=[ckpt, weak], combine="min").score(records)[:-1]
    mean = make_reward("video", ckpt=[ckpt, weak], combine="mean").score(records)[:-1]
    assert np.allclose(lo, p.min(0), atol=1e-6) and np.allclose(mean, p.mean(0), atol=1e-6)
    assert np.all(lo <= g[:-1] + 1e-6) and np.all(g[:-1] <= mean + 1e-6)
    # where the members disagree most, the ensemble sits far below the confident member
    i = int(np.argmax(np.abs(p[0] - p[1])))
    assert abs(p[0, i] - p[1, i]) > 0.2 and g[i] < p[:, i].max() - 0.1
    log = make_reward("video", ckpt=[ckpt, weak], transform="log").score(records[:3])
    assert np.allclose(log, 1 + np.log10(np.maximum(g[:3], 1e-4)) / 4, atol=1e-4)
    # one checkpoint in a list is the plain reward; none, or a bad combine, is refused clearly
    assert type(make_reward("video", ckpt=[ckpt])) is VideoClassifierReward
    with pytest.raises(ValueError, match="checkpoint"):
        make_reward("video", ckpt=[])
    with pytest.raises(ValueError, match="combine must be one of"):
        make_reward("video", ckpt=[ckpt, weak], combine="max")


def test_export_keeps_the_rewards_and_the_shipped_classifier_loads(trained, data, tmp_path):
    ckpt, _ = trained
    small = export_classifier(ckpt, tmp_path / "small.pt")
    assert small.stat().st_size < 0.6 * ckpt.stat().st_size
    assert "optimizer" not in torch.load(small, weights_only=True)
    records = [_record(f, cid) for f, cid in _validation_videos(data)]
    full, half = VideoClassifierReward(ckpt).score(records), VideoClassifierReward(small).score(records)
    assert np.abs(full - half).max() < 2e-3
    assert cli.main(["classifier", "export", "--ckpt", str(ckpt), "--out", str(tmp_path / "cli.pt"), "--json"]) == 0
    assert VideoClassifierReward(tmp_path / "cli.pt").score(records[:1]) == pytest.approx(half[:1], abs=1e-6)
    # "builtin" names the shipped classifier: 174 outputs, trained with outlier exposure
    assert builtin_classifier_path().is_file()
    info = checkpoint_info("builtin")
    assert info["num_classes"] == 174 and info["config"]["background_weight"] == 0.5
    from concept2robot.tasks.registry import task_ids

    assert set(info["config"]["trained_classes"]) == set(task_ids())  # it knows every registered task
    reward = make_reward("video", ckpt="builtin")
    assert reward.score(records[:2]).shape == (2,)
    # "builtin-side" names the shipped classifier of the side camera's view, which knows the same tasks
    side = checkpoint_info("builtin-side")["config"]
    assert side["camera"] == "side" and set(side["trained_classes"]) == set(task_ids())
    assert VideoClassifierReward("builtin-side").views == ("side",) and reward.views == ()
    # "builtin-corner": the same for a camera of one's own, named by its pose
    corner = checkpoint_info("builtin-corner")["config"]
    assert corner["camera"] == CORNER_CAMERA and set(corner["trained_classes"]) == set(task_ids())
    assert VideoClassifierReward("builtin-corner").views == (CORNER_CAMERA,)
    # "builtin-close": the close camera's, whose background split held near misses of the puts
    close = checkpoint_info("builtin-close")["config"]
    assert close["camera"] == CLOSE_CAMERA and set(close["trained_classes"]) == set(task_ids())
    assert close["near_miss_clips"] >= 80 + 2 * 40 and VideoClassifierReward("builtin-close").views == (CLOSE_CAMERA,)


def test_stage1_refuses_a_classifier_that_never_saw_the_task(trained):
    from concept2robot.learn.single_task import SingleTaskConfig, make_reward_model

    ckpt, _ = trained
    assert checkpoint_info(ckpt)["config"]["trained_classes"] == sorted(CLASS_IDS)
    assert make_reward_model(SingleTaskConfig(task=93, reward="video", classifier=str(ckpt))) is not None
    with pytest.raises(ValueError, match="not trained on task 40"):
        make_reward_model(SingleTaskConfig(task=40, reward="video", classifier=str(ckpt)))
    with pytest.raises(ValueError, match="not trained on task 40"):  # every member of an ensemble
        make_reward_model(SingleTaskConfig(task=40, reward="video", classifier=["builtin", str(ckpt)]))


def test_reward_throughput_at_batch_16(trained, data):
    ckpt, _ = trained
    reward = VideoClassifierReward(ckpt, batch_size=16)
    frames = np.repeat(_validation_videos(data)[0][0], 4, axis=0)[:50]  # a 50-frame episode
    records = [_record(frames, 93) for _ in range(16)]
    reward.score(records)
    t0 = time.perf_counter()
    reward.score(records)
    rate = 16 / (time.perf_counter() - t0)
    print(f"\nvideo reward: {rate:.0f} clips/s at batch 16 (50 frames 120x160, 1 thread)")
    assert rate > 5


def test_image_reward_and_success_reward(data, tmp_path):
    ckpt = tmp_path / "image.pt"
    train_classifier(data, "image_compact", ckpt, epochs=2, tensorboard=False, **FAST)
    reward = make_reward("image", ckpt=ckpt)
    assert isinstance(reward, ImageClassifierReward)
    videos = _validation_videos(data)
    scores = reward.score([_record(f, cid) for f, cid in videos[:4]] + [_record(videos[0][0], 93, failed=True)])
    assert scores.shape == (5,) and scores[-1] == pytest.approx(-0.1) and np.all(scores[:4] >= 0)
    with pytest.raises(CheckpointMismatchError, match="classifier kind"):
        VideoClassifierReward(ckpt)
    success = make_reward("success", predicate=lambda r: r.task_id == 93)
    out = success.score([_record(videos[0][0], 93), _record(videos[0][0], 94), _record(videos[0][0], 93, failed=True)])
    assert out.tolist() == pytest.approx([1.0, 0.0, -0.1])
    assert isinstance(success, SuccessReward) and isinstance(success, RewardModel)
    with pytest.raises(ValueError, match="unknown reward kind"):
        make_reward("handcrafted")
    with pytest.raises(ValueError, match="checkpoint"):
        make_reward("video")


def test_a_video_ensemble_takes_an_image_member_that_reads_its_own_clip(trained, data, tmp_path):
    """Video x image (first + last frame): each member scores with its own preprocessing, and the
    geometric mean is of the two single rewards; an image ensemble refuses a video member."""
    video_ckpt, _ = trained
    image_ckpt = tmp_path / "image.pt"
    train_classifier(data, "image_compact", image_ckpt, epochs=2, tensorboard=False, **FAST)
    records = [_record(f, cid) for f, cid in _validation_videos(data)[:6]]
    p_video = VideoClassifierReward(video_ckpt).score(records)
    p_image = ImageClassifierReward(image_ckpt).score(records)
    mixed = make_reward("video", ckpt=[video_ckpt, image_ckpt])
    assert [type(m) for m in mixed.members] == [VideoClassifierReward, ImageClassifierReward]
    assert np.allclose(mixed.score(records), np.sqrt(p_video * p_image), atol=1e-5)
    assert not np.allclose(p_video, p_image, atol=1e-3)  # the members really differ
    with pytest.raises(CheckpointMismatchError, match="classifier kind"):
        make_reward("image", ckpt=[image_ckpt, video_ckpt])
    with pytest.raises(ValueError, match="plateau_patience"):
        train_classifier(data, "image_compact", tmp_path / "bad.pt", epochs=1, plateau_patience=-1, **FAST)


# -- robot-domain negatives (VICE-style refinement) -------------------------------------------------
def test_negative_class_loss_is_minus_log_one_minus_p():
    from concept2robot.rewards.robot_negatives import negative_class_loss

    g = torch.Generator().manual_seed(0)
    logits = torch.randn(5, 174, generator=g) * 4
    logits[0, 7] = 30.0  # p_c close to 1 stays finite
    classes = torch.tensor([7, 3, 100, 0, 173])
    p = torch.softmax(logits.double(), 1)[torch.arange(5), classes]
    expected = (-torch.log1p(-p)).mean()
    assert negative_class_loss(logits.double(), classes).item() == pytest.approx(expected.item(), rel=1e-6)
    assert torch.isfinite(negative_class_loss(logits, classes))
    with pytest.raises(ValueError, match="logits must be"):
        negative_class_loss(logits, classes[:3])


def test_clip_store_is_a_ring_aligned_with_the_replay_and_survives_save(tmp_path):
    from concept2robot.demos.sthsth import ClipConfig
    from concept2robot.rewards.robot_negatives import ClipStore

    store = ClipStore(3, ClipConfig(clip_len=4, size=16))
    rng = np.random.default_rng(0)
    videos = [rng.integers(0, 256, (6, 24, 32, 3), dtype=np.uint8) for _ in range(5)]
    slots = [store.add(v if i != 3 else None, 90 + i) for i, v in enumerate(videos)]
    assert slots == [0, 1, 2, 0, 1] and len(store) == 3
    assert store.classes.tolist() == [93, 94, 92] and store.valid.tolist() == [False, True, True]
    assert store.newest(5).tolist() == [1, 2]  # newest first, the failed episode (slot 0) left out
    store.save(tmp_path / "clips.npz")
    back = ClipStore.load(tmp_path / "clips.npz")
    assert np.array_equal(back.clips, store.clips) and back.next == store.next == 2 and back.clip == store.clip
    assert back.add(videos[0], 1) == 2


def _with_arm(frames: np.ndarray) -> np.ndarray:
    """The same motion with a large grey bar across the frame: what a robot arm adds to a hand video."""
    out = frames.copy()
    out[:, :, 60:100] = 128
    return out


def test_refiner_learns_the_robot_clips_are_not_the_class_but_keeps_the_demos(trained, data):
    """Negatives that look like class 93 plus an 'arm' lose class 93; clean 93 clips keep it."""
    from concept2robot.rewards.robot_negatives import ClassifierRefiner, RefineConfig

    ckpt, _ = trained
    reward = VideoClassifierReward(ckpt)
    videos = _validation_videos(data)
    clean = [f for f, cid in videos if cid == 93]
    armed = [_with_arm(f) for f in clean]
    before_armed = reward.score_videos(armed, [93] * len(armed))
    before_clean = reward.score_videos(clean, [93] * len(clean))
    refiner = ClassifierRefiner(reward, RefineConfig(demos=str(data), steps=25, batch=4, lr=1e-3), capacity=16, seed=0)
    for f in armed:
        refiner.store.add(f, 93)
    refiner.store.add(None, 93)  # a failed episode: never a negative, keeps -0.1
    info = refiner.refine()
    assert set(info) == {"refine/ce", "refine/negative"} and refiner.rounds == 1
    after_armed = reward.score_videos(armed, [93] * len(armed))
    after_clean = reward.score_videos(clean, [93] * len(clean))
    print(f"\np_93 with arm {before_armed.mean():.2f} -> {after_armed.mean():.2f}, clean {before_clean.mean():.2f} -> {after_clean.mean():.2f}")
    assert after_armed.mean() < 0.5 * before_armed.mean()
    assert after_clean.mean() > 0.5 and after_clean.mean() > 3 * after_armed.mean()
    # the stored clips are scored exactly as the reward scores the episodes
    rescored = refiner.rescore()
    assert rescored[-1] == pytest.approx(-0.1)
    assert np.allclose(rescored[:-1], after_armed, atol=2e-3)
    # the refined network exports as an ordinary classifier checkpoint
    path = refiner.export(ckpt.parent / "refined.pt")
    again = VideoClassifierReward(path).score_videos(armed, [93] * len(armed))
    assert np.allclose(again, after_armed, atol=1e-5)


def test_refined_stage1_run_resumes_with_its_classifier(trained, tmp_path, capsys):
    from concept2robot.learn.replay import ReplayBuffer
    from concept2robot.rewards.robot_negatives import ClipStore

    ckpt, _ = trained
    run = tmp_path / "run"
    args = ["train", "single", "--task", "45", "--classifier", str(ckpt), "--refine", "--warmup", "8",
            "--eval-every", "8", "--eval-episodes", "2", "--workers", "1", "--out", str(run), "--json",
            "--set", "batch_size=8", "refine.every=8", "refine.start=8", "refine.steps=2", "refine.batch=4"]
    assert cli.main(args + ["--episodes", "16"]) == 0
    capsys.readouterr()
    first = torch.load(run / "last.pt", weights_only=False)
    assert first["refiner"]["rounds"] == 2 and first["config"]["reward_transform"] == "log"
    assert cli.main(args + ["--episodes", "24"]) == 0  # resumes the classifier too
    capsys.readouterr()
    last = torch.load(run / "last.pt", weights_only=False)
    assert last["refiner"]["rounds"] == 3 and last["state"]["episode"] == 24
    replay, store = ReplayBuffer.load(run / "replay.npz"), ClipStore.load(run / "clips.npz")
    assert len(replay) == len(store) == 24 and (store.classes[:24] == 45).all()
    assert load_classifier(run / "classifier_refined.pt")[0] is not None
    # a refined run needs a classifier reward
    bad = ["train", "single", "--task", "45", "--reward", "success", "--refine", "--episodes", "4",
           "--workers", "1", "--out", str(tmp_path / "bad")]
    assert cli.main(bad) == 2
    assert "needs one video or image classifier reward" in capsys.readouterr().err


def test_stage1_run_with_an_ensemble_reward(trained, tmp_path, capsys):
    from concept2robot.learn.replay import ReplayBuffer

    ckpt, _ = trained
    run = tmp_path / "run"
    args = ["train", "single", "--task", "93", "--classifier", str(ckpt), str(ckpt), "--ensemble", "min",
            "--warmup", "8", "--eval-every", "8", "--eval-episodes", "2", "--workers", "1", "--episodes", "8",
            "--json", "--set", "batch_size=8"]
    assert cli.main(args + ["--out", str(run)]) == 0
    capsys.readouterr()
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["classifier"] == [str(ckpt), str(ckpt)] and cfg["ensemble_combine"] == "min"
    rewards = ReplayBuffer.load(run / "replay.npz").all().rewards
    assert len(rewards) == 8 and np.all((rewards >= 0) & (rewards <= 1) | np.isclose(rewards, -0.1))
    assert cli.main(args + ["--refine", "--out", str(tmp_path / "bad")]) == 2
    assert "needs one video or image classifier reward" in capsys.readouterr().err


def test_rewards_convert_between_transforms_and_a_saturating_source_is_refused():
    p = np.array([1.0, 0.5, 0.033, 1e-3, 1e-4, 1e-6])
    stored = np.append(p, -0.1)  # the last: a failed episode's reward
    log = convert_rewards(stored, "prob", "log", 174)
    assert np.allclose(log[:-1], transform_probability(p, "log", 174)) and log[-1] == -0.1
    back = convert_rewards(log, "log", "prob", 174)
    assert np.allclose(back[:5], p[:5]) and back[5] == pytest.approx(1e-4)  # below log's floor: the floor
    assert back[-1] == -0.1
    sig = convert_rewards(stored, "prob", "sigmoid", 174)
    assert np.allclose(sig[:-1], 1 / (1 + np.exp(-(174 * p - 2))))
    assert np.array_equal(convert_rewards(log, "log", "log", 174), log)
    with pytest.raises(ValueError, match="saturates"):
        convert_rewards(sig, "sigmoid", "prob", 174)
    with pytest.raises(ValueError, match="must be one of"):
        convert_rewards(p, "prob", "exp", 174)


def test_forces_stage_transform_converts_the_stored_rewards_at_the_switch(trained, tmp_path, capsys):
    """--forces-reward-transform log: the goal stage stores p; at the switch every stored reward becomes
    its log p, the forces stage stores log p, and evaluations score under log p in both stages."""
    from concept2robot.envs.pool import EpisodePool
    from concept2robot.learn.replay import ReplayBuffer
    from concept2robot.learn.single_task import InitialScenes, SingleTaskConfig, evaluate_policy, load_policy

    ckpt, _ = trained
    run = tmp_path / "run"
    args = ["train", "single", "--task", "93", "--classifier", str(ckpt), "--forces-reward-transform", "log",
            "--warmup", "8", "--eval-every", "8", "--eval-episodes", "2", "--workers", "1", "--out", str(run),
            "--json", "--set", "batch_size=8"]
    assert cli.main(args + ["--episodes", "8"]) == 0  # switch at 4: the first batch of 8 is all goal stage
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["reward_transform"] == "prob" and cfg["forces_reward_transform"] == "log"
    goal_rewards = ReplayBuffer.load(run / "replay.npz").rewards
    assert len(goal_rewards) == 8 and np.all((goal_rewards >= 0) & (goal_rewards <= 1) | np.isclose(goal_rewards, -0.1))
    learner, saved = load_policy(run, "last")
    assert saved["state"]["stage"] == "goal"
    scenes = InitialScenes(93)  # the goal stage's evaluation was scored under log p
    with EpisodePool(workers=1, render_every=3, goal_only=True) as pool:
        again = evaluate_policy(learner, 93, 2, pool, scenes, reward_model=VideoClassifierReward(ckpt, transform="log"))
    scenes.close()
    assert again["reward_mean"] == pytest.approx(first["curve"][0]["reward_mean"], abs=1e-4)
    assert cli.main(args + ["--episodes", "16"]) == 0  # resumes: switch at 8
    capsys.readouterr()
    rewards = ReplayBuffer.load(run / "replay.npz").rewards
    assert len(rewards) == 16
    assert np.allclose(rewards[:8], convert_rewards(goal_rewards, "prob", "log", 174), atol=1e-6)
    assert not np.allclose(rewards[:8], goal_rewards)  # converted, not kept
    with pytest.raises(ValueError, match="needs both stages"):
        SingleTaskConfig(task=93, forces_reward_transform="log", goal_only=True)
    with pytest.raises(ValueError, match="classifier reward"):
        SingleTaskConfig(task=93, reward="success", forces_reward_transform="log")
    with pytest.raises(ValueError, match="cannot be sigmoid"):
        SingleTaskConfig(task=93, reward_transform="sigmoid", forces_reward_transform="prob")


def test_outlier_exposure_makes_background_clips_no_class(tmp_path):
    """Trained with a 'background' split of still squares, the classifier puts little mass on its classes
    for still squares it never saw; without it, they take nearly all of it. Moving squares stay right."""
    root = tmp_path / "data"
    write_synthetic_sthsth(root, class_ids=CLASS_IDS, train_per_class=8, val_per_class=4, frames=16, background=12)
    unseen = tmp_path / "unseen"
    write_synthetic_sthsth(unseen, class_ids=(93,), train_per_class=1, val_per_class=1, frames=16, seed=5, background=8)
    still = torch.stack([SthSthDataset(unseen, "background", clip_len=16, size=64)[i][0] for i in range(8)])
    mass = {}
    for weight in (0.0, 1.0):
        ckpt = tmp_path / f"w{weight}.pt"
        summary = train_classifier(root, "compact", ckpt, epochs=EPOCHS, tensorboard=False, background_weight=weight,
                                   **dict(FAST, batch_size=4))
        model, _ = load_classifier(ckpt)
        with torch.no_grad():
            p = torch.softmax(model(still.float()), 1)[:, list(CLASS_IDS)].sum(1)
        mass[weight] = float(p.mean())
        assert summary["val_top1"] >= 0.9, (weight, summary["val_top1"])
    assert torch.load(tmp_path / "w1.0.pt", weights_only=False)["config"]["background_clips"] == 12
    assert mass[0.0] > 0.6 and mass[1.0] < 0.15, mass  # measured: 0.74 and 0.035
    with pytest.raises(ValueError, match="background"):
        train_classifier(tmp_path / "unseen", "compact", tmp_path / "x.pt", epochs=1, background_weight=-1.0, **FAST)
    with pytest.raises(CheckpointMismatchError, match="background_weight"):
        train_classifier(root, "compact", tmp_path / "w1.0.pt", epochs=EPOCHS + 1, tensorboard=False, **FAST)


def test_near_misses_are_denied_the_task_they_spoil(trained, data, tmp_path):
    """``near_miss_weight``: a near miss (its clip id names the task it spoils) pays -log(1 - p) of that
    task. Four clips of class 93 filed as near misses of 93: with the weight the fine-tuned classifier
    pays them far less than outlier exposure alone does; a split without near misses is refused."""
    import shutil

    from concept2robot.demos.generate import ID_STRIDE, NEAR_MISS_BASE

    ckpt, _ = trained
    root = tmp_path / "data"
    shutil.copytree(data, root)
    labels = load_labels()
    spoilt = [e["id"] for e in json.loads((root / "validation.json").read_text())
              if labels.id_of(e["template"]) == 93][:4]
    entries = []
    for k, vid in enumerate(spoilt):
        new_id = str((NEAR_MISS_BASE + 93) * ID_STRIDE + k)
        shutil.copy(root / "videos" / f"{vid}.webm", root / "videos" / f"{new_id}.webm")
        entries.append({"id": new_id})
    (root / "background.json").write_text(json.dumps(entries))
    clips = torch.stack([SthSthDataset(root, "background", clip_len=16, size=64)[i][0] for i in range(4)])
    paid = {}
    for weight in (0.0, 2.0):
        out = tmp_path / f"nm{weight}.pt"
        train_classifier(root, "compact", out, epochs=2, tensorboard=False, background_weight=0.5, init_from=ckpt,
                         near_miss_weight=weight, **dict(FAST, batch_size=4))
        model, _ = load_classifier(out)
        with torch.no_grad():
            paid[weight] = float(torch.softmax(model(clips.float()), 1)[:, 93].mean())
    assert torch.load(tmp_path / "nm2.0.pt", weights_only=False)["config"]["near_miss_clips"] == 4
    assert paid[2.0] < 0.5 * paid[0.0], paid
    with pytest.raises(ValueError, match="background_weight"):
        train_classifier(root, "compact", tmp_path / "x.pt", epochs=1, near_miss_weight=1.0, **FAST)
    plain = tmp_path / "plain"
    write_synthetic_sthsth(plain, class_ids=(93,), train_per_class=2, val_per_class=1, frames=16, background=2)
    with pytest.raises(ValueError, match="no near misses"):
        train_classifier(plain, "compact", tmp_path / "y.pt", epochs=1, background_weight=0.5, near_miss_weight=1.0,
                         **FAST)
    with pytest.raises(CheckpointMismatchError, match="near_miss_weight"):
        train_classifier(root, "compact", tmp_path / "nm2.0.pt", epochs=3, tensorboard=False, background_weight=0.5,
                         **FAST)


def _fine_tuned_on_a_marked_copy(data, init, out, style_file: str, style: dict):
    """One epoch from ``init`` on a copy of ``data`` whose ``style_file`` says how its clips were made."""
    import shutil

    shutil.copytree(data, out)
    (out / style_file).write_text(json.dumps(style))
    ckpt = out.with_suffix(".pt")
    train_classifier(out, "compact", ckpt, epochs=1, tensorboard=False, init_from=init, **FAST)
    return ckpt


def test_a_classifier_scores_the_view_of_its_cameras_data_and_an_ensemble_reads_both(trained, data, tmp_path, capsys):
    """A data set filmed from the side camera makes a classifier that scores ``record.views["side"]``;
    with a front one it makes an ensemble that needs both videos of each episode."""
    from concept2robot.learn.replay import ReplayBuffer
    from concept2robot.rewards.reward import reward_views
    from concept2robot.rewards.training import checkpoint_camera

    front, _ = trained
    side = _fine_tuned_on_a_marked_copy(data, front, tmp_path / "side", "camera.json", {"camera": "side"})
    assert checkpoint_camera(front) == "front" and checkpoint_info(side)["config"]["camera"] == "side"
    # resuming it on data filmed from another camera is refused, naming the field
    with pytest.raises(CheckpointMismatchError, match="camera"):
        train_classifier(data, "compact", side, epochs=2, tensorboard=False, **FAST)

    videos = _validation_videos(data)
    a, b = videos[0][0], videos[-1][0]  # two different episodes' videos
    task = videos[0][1]
    side_reward = VideoClassifierReward(side)
    assert side_reward.views == ("side",) and reward_views(VideoClassifierReward(front)) == ()
    rec = _record(b, task)
    rec.views = {"side": a}
    # the side classifier reads the side video, not the main one
    assert side_reward.score([rec])[0] == pytest.approx(side_reward.score_videos([a], [task])[0], abs=1e-6)
    assert side_reward.score([rec])[0] != pytest.approx(side_reward.score_videos([b], [task])[0], abs=1e-4)
    with pytest.raises(ValueError, match="not filmed from camera 'side'"):
        side_reward.score([_record(b, task)])
    both = make_reward("video", ckpt=[front, side])
    assert reward_views(both) == ("side",)
    expected = np.sqrt(VideoClassifierReward(front).score_videos([b], [task])[0] * side_reward.score_videos([a], [task])[0])
    assert both.score([rec])[0] == pytest.approx(expected, abs=1e-5)
    with pytest.raises(ValueError, match="read cameras \\['side'\\]"):
        both.score_videos([b], [task])

    # a short real stage-1 run films every episode from both cameras and scores them with both members
    run = tmp_path / "run"
    args = ["train", "single", "--task", "93", "--classifier", str(front), str(side), "--warmup", "8",
            "--eval-every", "8", "--eval-episodes", "2", "--workers", "1", "--episodes", "8", "--json",
            "--set", "batch_size=8", "--out", str(run)]
    assert cli.main(args) == 0
    capsys.readouterr()
    rewards = ReplayBuffer.load(run / "replay.npz").all().rewards
    assert len(rewards) == 8 and np.all(np.isfinite(rewards)) and np.all((rewards >= 0) & (rewards <= 1) | np.isclose(rewards, -0.1))


def test_a_classifier_of_clips_that_hide_the_actor_scores_only_robot_less_episodes(trained, data, tmp_path, capsys):
    """A data set whose demonstrator is not drawn (``actor.json``: hidden) makes a classifier that records it;
    a stage-1 run must then hide the robot (``--robot-look objects``), and a classifier of clips that show the
    hand refuses that look; resuming on data that shows the actor differently is refused."""
    from concept2robot.rewards.training import check_look_fits

    front, _ = trained
    hidden = _fine_tuned_on_a_marked_copy(data, front, tmp_path / "hidden", "actor.json", {"actor": "hidden"})
    assert checkpoint_info(hidden)["config"]["actor"] == "hidden" and checkpoint_info(front)["config"]["actor"] == "hand"
    check_look_fits(hidden, "objects")
    check_look_fits(front, "robot")
    check_look_fits(front, "hand")
    with pytest.raises(ValueError, match="--robot-look objects"):
        check_look_fits(hidden, "robot")
    with pytest.raises(ValueError, match="--robot-look robot"):
        check_look_fits(front, "objects")
    with pytest.raises(CheckpointMismatchError, match="actor"):
        train_classifier(data, "compact", hidden, epochs=2, tensorboard=False, **FAST)
    # the CLI names the fix before any episode runs
    args = ["train", "single", "--task", "93", "--classifier", str(hidden), "--episodes", "4", "--workers", "1",
            "--out", str(tmp_path / "run")]
    assert cli.main(args) == 2
    assert "--robot-look objects" in capsys.readouterr().err
