"""Video I/O and the Something-Something v2 layout: writer, reader, skipping bad videos, no flips."""
from __future__ import annotations

import importlib.resources
import json
import os
import shutil

import numpy as np
import pytest
import torch

from concept2robot.demos.sthsth import (
    ClipConfig,
    SthSthDataset,
    SthSthWriter,
    clip_from_frames,
    collate_clips,
    load_labels,
    normalize_template,
    sample_indices,
    write_synthetic_sthsth,
)
from concept2robot.demos.video_io import VideoDecodeError, read_video, video_info, write_video

CLASSES = {93: "Pushing something from left to right", 94: "Pushing something from right to left", 45: "Moving something up"}




@pytest.fixture(scope="module")
def root(tmp_path_factory):
    path = tmp_path_factory.mktemp("sthsth")
    write_synthetic_sthsth(path, class_ids=tuple(CLASSES), train_per_class=8, val_per_class=3, frames=16)
    return path


def _moving_square(k=12, h=120, w=160, direction=1):
    frames = np.full((k, h, w, 3), 60, np.uint8)
    for i in range(k):
        x = 20 + i * 8 if direction > 0 else w - 40 - i * 8
        frames[i, 50:70, x : x + 20] = (250, 40, 40)
    return frames


# -- labels --------------------------------------------------------------------------------------
def test_shipped_label_file_is_the_real_one():
    res = importlib.resources.files("concept2robot").joinpath("data/something-something-v2-labels.json")
    raw = json.loads(res.read_text(encoding="utf-8"))
    labels = load_labels()
    assert len(labels) == len(raw) == 174
    for cid, template in CLASSES.items():
        assert raw[template] == str(cid)
        assert labels.template(cid) == template
    # split files bracket placeholders, the label file does not: both spellings resolve
    assert labels.id_of("Pushing [something] from left to right") == 93
    assert labels.id_of("pushing something  from LEFT to right.") == 93
    assert labels.resolve("45") == 45 and labels.resolve(105) == 105
    assert normalize_template("Moving [part] of [something]") == "moving part of something"
    with pytest.raises(KeyError, match="closest"):
        labels.id_of("Pushing something from left to rigth")


# -- video I/O -----------------------------------------------------------------------------------
@pytest.mark.parametrize("ext,codec", [(".webm", "vp9"), (".mp4", "h264")])
def test_video_roundtrip(tmp_path, ext, codec):
    frames = _moving_square()
    path = write_video(tmp_path / f"clip{ext}", frames, fps=12)
    back = read_video(path)
    assert back.shape == frames.shape and back.dtype == np.uint8
    assert np.abs(back.astype(int) - frames).mean() < 4
    info = video_info(path)
    assert info["codec"] == codec and (info["width"], info["height"]) == (160, 120)
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".part")]  # written atomically


def test_bad_videos_raise_one_clear_error(tmp_path):
    garbage = tmp_path / "garbage.webm"
    garbage.write_bytes(os.urandom(4096))
    good = write_video(tmp_path / "good.webm", _moving_square(k=40), fps=12)
    truncated = tmp_path / "truncated.webm"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 3])
    for path in (garbage, truncated, tmp_path / "missing.webm"):
        with pytest.raises(VideoDecodeError) as info:
            read_video(path)
        assert info.value.path == str(path) and info.value.reason
        assert str(path) in str(info.value)
    with pytest.raises(ValueError, match="even"):
        write_video(tmp_path / "odd.webm", np.zeros((2, 11, 16, 3), np.uint8))
    with pytest.raises(ValueError, match="extension"):
        write_video(tmp_path / "clip.gif", _moving_square())


# -- writer --------------------------------------------------------------------------------------
def test_writer_layout(root):
    labels_json = json.loads((root / "labels.json").read_text())
    assert labels_json["Pushing something from left to right"] == "93" and len(labels_json) == 174
    train = json.loads((root / "train.json").read_text())
    val = json.loads((root / "validation.json").read_text())
    assert len(train) == 24 and len(val) == 9
    entry = train[0]
    assert set(entry) == {"id", "label", "template", "placeholders"}
    assert entry["template"] == "Pushing [something] from left to right"
    assert entry["label"] == "Pushing red square from left to right" and entry["placeholders"] == ["red square"]
    for e in train + val:
        assert (root / "videos" / f"{e['id']}.webm").is_file()
    assert len({e["id"] for e in train + val}) == 33


def test_writer_resumes_and_validates(tmp_path):
    root = tmp_path / "ds"
    with SthSthWriter(root) as w:
        a = w.add(_moving_square(), "Pushing something from left to right", ["cup"])
        b = w.add(_moving_square(direction=-1), 94, ["cup"], split="validation")
    w2 = SthSthWriter(root)  # a restarted generator sees what is there
    assert len(w2) == 2 and w2.count("train", template=93) == 1 and w2.counts_by_class("validation") == {94: 1}
    c = w2.add(_moving_square(), "Pushing [something] from left to right", ["box"])
    assert len({a, b, c}) == 3 and int(c) > max(int(a), int(b))
    with pytest.raises(ValueError, match="placeholder"):
        w2.add(_moving_square(), "Putting something behind something", ["only one"])
    with pytest.raises(KeyError):
        w2.add(_moving_square(), "Juggling something")
    with pytest.raises(ValueError, match="already exists"):
        w2.add(_moving_square(), 93, ["x"], video_id=a)
    entry = json.loads((root / "train.json").read_text())[-1]
    assert entry["label"] == "Pushing box from left to right"


# -- reader --------------------------------------------------------------------------------------
def test_dataset_shapes_and_labels(root):
    ds = SthSthDataset(root, "train", clip_len=16, size=64, train_augment=True)
    assert len(ds) == 24 and ds.skipped == 0
    clip, label = ds[0]
    assert clip.shape == (3, 16, 64, 64) and clip.dtype == torch.float32
    assert -3 < float(clip.mean()) < 3  # normalised, not 0..255
    assert sorted(set(ds.targets())) == [45, 93, 94]
    raw = SthSthDataset(root, "validation", clip_len=8, size=48, train_augment=False, normalize=False)
    clip, label = raw[0]
    assert clip.shape == (3, 8, 48, 48) and clip.dtype == torch.uint8 and 0 <= label < 174
    pair = SthSthDataset(root, "val", clip_len=2, size=48, train_augment=True, sampling="endpoints")
    assert pair[0][0].shape == (3, 2, 48, 48)
    sub = SthSthDataset(root, "train", 8, 48, False, classes=[93, "Moving [something] up"])
    assert sub.class_counts() == {93: 8, 45: 8}
    x, y = collate_clips([raw[0], None, raw[1]])
    assert x.shape == (2, 3, 8, 48, 48) and y.tolist() == [raw[0][1], raw[1][1]]
    assert collate_clips([None, None]) is None


def test_reads_the_real_sets_file_names(root, tmp_path):
    """something-something-v2-*.json under labels/ and videos in 20bn-something-something-v2/."""
    real = tmp_path / "real"
    (real / "labels").mkdir(parents=True)
    for src, dst in (("labels.json", "labels"), ("train.json", "train"), ("validation.json", "validation")):
        shutil.copy(root / src, real / "labels" / f"something-something-v2-{dst}.json")
    shutil.copytree(root / "videos", real / "20bn-something-something-v2")
    ds = SthSthDataset(real, "validation", 8, 48, False)
    assert len(ds) == 9 and ds.video_dir.name == "20bn-something-something-v2"
    elsewhere = SthSthDataset(real, "validation", 8, 48, False, video_dir=root / "videos")
    assert len(elsewhere) == 9 and elsewhere.video_dir == root / "videos"


def test_corrupt_and_missing_videos_are_skipped_and_counted(root, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(root, bad)
    val = json.loads((bad / "validation.json").read_text())
    corrupt_id, missing_id = val[0]["id"], val[1]["id"]
    (bad / "videos" / f"{corrupt_id}.webm").write_bytes(os.urandom(3000))
    (bad / "videos" / f"{missing_id}.webm").unlink()
    with pytest.warns(UserWarning, match=f"{missing_id}.webm"):
        ds = SthSthDataset(bad, "validation", 8, 48, False)
    assert len(ds) == 8 and ds.skipped == 1
    loader = torch.utils.data.DataLoader(ds, batch_size=4, collate_fn=collate_clips)
    with pytest.warns(UserWarning, match=f"{corrupt_id}"):
        seen = sum(len(b[1]) for b in loader if b is not None)
    assert seen == 7 and ds.skipped == 2
    assert set(ds.skipped_ids) == {corrupt_id, missing_id}
    assert ds[[s[0] for s in ds.samples].index(corrupt_id)] is None  # remembered, not re-decoded
    # worker processes share the failure flags: counted once over two epochs of two workers
    with pytest.warns(UserWarning, match="missing"):
        ds = SthSthDataset(bad, "validation", 4, 32, True)
    for _ in range(2):
        loader = torch.utils.data.DataLoader(ds, batch_size=4, num_workers=2, collate_fn=collate_clips, timeout=60)
        assert sum(len(b[1]) for b in loader if b is not None) == 7
    assert ds.skipped == 2 and set(ds.skipped_ids) == {corrupt_id, missing_id}


def test_never_flips_horizontally(tmp_path):
    """Left/right labels: every augmented clip keeps the red half left and the motion rightwards."""
    frames = np.empty((16, 120, 160, 3), np.uint8)
    frames[:, :, :80] = (140, 60, 60)  # reddish left half
    frames[:, :, 80:] = (60, 60, 140)  # bluish right half
    for i in range(16):
        frames[i, 50:66, 55 + 3 * i : 71 + 3 * i] = (40, 250, 40)  # green square, inside any crop
    cfg = ClipConfig(clip_len=8, size=64, normalize=False)
    gen = torch.Generator().manual_seed(0)
    for _ in range(40):
        clip = clip_from_frames(frames, cfg, augment=True, generator=gen).float()  # (3, T, H, W)
        left, right = clip[:, :, :, :6], clip[:, :, :, -6:]
        assert left[0].mean() > left[2].mean() and right[2].mean() > right[0].mean()
        greenness = (clip[1] - 0.5 * (clip[0] + clip[2])).clamp(min=0)
        mass = greenness.sum(1)  # (T, W)
        cx = (mass * torch.arange(mass.shape[-1]).float()).sum(-1) / mass.sum(-1)
        assert torch.all(mass.sum(-1) > 0) and torch.all(cx[1:] >= cx[:-1]) and cx[-1] > cx[0] + 5


def test_temporal_sampling():
    idx = sample_indices(50, 16)
    assert len(idx) == 16 and idx[0] >= 0 and idx[-1] <= 49 and np.all(np.diff(idx) > 0)
    short = sample_indices(5, 16)  # shorter videos repeat frames, in order
    assert len(short) == 16 and np.all(np.diff(short) >= 0) and set(short) == set(range(5))
    gen = torch.Generator().manual_seed(1)
    draws = [sample_indices(50, 16, jitter=True, generator=gen) for _ in range(20)]
    assert all(np.all(np.diff(d) >= 0) and d.min() >= 0 and d.max() <= 49 for d in draws)
    assert len({tuple(d) for d in draws}) > 1
    assert sample_indices(50, 2, "endpoints").tolist() == [0, 49]


def test_clip_cache(root, tmp_path):
    cache = tmp_path / "cache"
    plain = SthSthDataset(root, "validation", 8, 48, False, normalize=False)
    cached = SthSthDataset(root, "validation", 8, 48, False, cache_dir=cache, normalize=False)
    first = [cached[i][0] for i in range(3)]
    files = sorted(p.name for p in cache.glob("short*/*.npz"))
    assert len(files) == 3
    again = [cached[i][0] for i in range(3)]
    for a, b, c in zip(first, again, (plain[i][0] for i in range(3))):
        assert torch.equal(a, b) and torch.equal(a, c)
