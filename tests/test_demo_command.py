"""`c2r demo` (what `make demo` runs) end to end on a tiny preset: every stage runs and writes its outputs."""
import json

import torch

from concept2robot.cli import main
from concept2robot.demos.video_io import read_video


def test_demo_pipeline_on_a_tiny_preset(tmp_path, capsys):
    out = tmp_path / "demo"
    args = ["demo", "--out", str(out), "--demos-per-task", "5", "--background-per-task", "2",
            "--classifier-epochs", "1", "--episodes", "8", "--workers", "1"]
    assert main(args) == 0
    assert "policy success" in capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    assert report["throughput"]["episodes_per_s"] > 0
    demos = report["demos"]
    for task in (93, 94, 100, 55, 86):  # the task, its mirror and three nearby motions
        assert demos[str(task)]["kept"] == 5
    assert "background 93" in demos and "background 86" not in demos  # 86 starts holding the cube
    assert 0.0 <= report["classifier"]["heldout_top1"] <= 1.0 and report["classifier"]["clips"] == 5
    assert report["stage1"]["episodes"] == 8
    cfg = json.loads((out / "policy_93" / "config.json").read_text())
    assert cfg["goal_only"] and cfg["robot_look"] == "hand" and cfg["reward"] == "video"
    ckpt = torch.load(out / "classifier.pt", map_location="cpu", weights_only=False)
    assert ckpt["config"]["background_weight"] == 0.5
    for name in ("oracle.mp4", "policy.mp4"):
        assert read_video(out / name).shape[0] == 50  # every step filmed, plus the first frame
