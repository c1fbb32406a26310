"""`c2r demo` (what `make demo` runs) end to end on a tiny preset: every stage runs and writes its outputs."""
import json

import torch

from concept2robot.cli import main
from concept2robot.demos.video_io import read_video


def _run(out, extra, capsys) -> dict:
    args = ["demo", "--out", str(out), "--demos-per-task", "5", "--episodes", "8", "--workers", "1", *extra]
    assert main(args) == 0
    assert "policy success" in capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    assert report["throughput"]["episodes_per_s"] > 0
    for task in (93, 94, 100, 55, 86):  # the task, its mirror and three nearby motions
        assert report["demos"][str(task)]["kept"] == 5
    assert report["stage1"]["episodes"] == 8
    cfg = json.loads((out / "policy_93" / "config.json").read_text())
    assert cfg["goal_only"] and cfg["robot_look"] == "hand" and cfg["reward"] == "video"
    for name in ("oracle.mp4", "policy.mp4"):
        assert read_video(out / name).shape[0] == 50  # every step filmed, plus the first frame
    return report


def test_demo_with_the_shipped_classifier(tmp_path, capsys):
    out = tmp_path / "demo"
    report = _run(out, [], capsys)
    assert report["classifier"]["ckpt"] == "builtin" and not report["classifier"]["trained_here"]
    assert report["classifier"]["clips"] == 25  # every fresh demonstration is unseen by it
    assert report["classifier"]["heldout_top1"] >= 0.6  # 20 classes, so chance is 0.05
    assert "background 93" not in report["demos"]  # background clips only serve training
    assert json.loads((out / "policy_93" / "config.json").read_text())["classifier"] == "builtin"


def test_demo_training_its_own_classifier(tmp_path, capsys):
    out = tmp_path / "demo"
    report = _run(out, ["--train-classifier", "--background-per-task", "2", "--classifier-epochs", "1"], capsys)
    assert "background 93" in report["demos"] and "background 86" not in report["demos"]  # 86 starts holding
    assert report["classifier"]["trained_here"] and report["classifier"]["clips"] == 5
    ckpt = torch.load(out / "classifier.pt", map_location="cpu", weights_only=False)
    assert ckpt["config"]["background_weight"] == 0.5
