"""Hand demonstrations: Sth-Sth layout, kept only on success, deterministic, resumable."""
import json

import numpy as np

from concept2robot.demos.generate import ID_STRIDE, DemoConfig, attempt, generate
from concept2robot.demos.sthsth import SthSthDataset
from concept2robot.demos.video_io import read_video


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
