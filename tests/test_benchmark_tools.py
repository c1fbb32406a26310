"""The benchmark scripts' own logic: the paired comparison the README's stage-1 claims rest on."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from compare_rows import paired_comparison, sign_test_p  # noqa: E402


def test_sign_test_matches_the_binomial():
    assert sign_test_p(3, 3) == 1.0
    assert sign_test_p(0, 0) == 1.0
    assert sign_test_p(10, 0) == pytest.approx(2 / 1024)
    assert sign_test_p(1, 3) == pytest.approx(2 * 5 / 16)


def test_paired_comparison_uses_only_common_seeds():
    results = {
        "40": {"video": {"per_seed": {"0": 1.0, "1": 0.5, "2": 0.0}, "reference_per_seed": {"0": 1.0}},
               "no_cem": {"per_seed": {"0": 1.0, "1": 0.0, "3": 1.0}, "reference_per_seed": {"0": 0.5}}},
        "42": {"video": {"per_seed": {"0": 0.0}}, "no_cem": {"per_seed": {"0": 0.6}}},
        "86": {"video": {"per_seed": {"0": 1.0}}},  # no partner row: no pair
    }
    c = paired_comparison(results, "video", "no_cem")
    s = c["summary"]
    assert [(p["task"], p["seed"]) for p in c["pairs"]] == [("40", 0), ("40", 1), ("42", 0)]
    assert (s["other_ahead"], s["other_behind"], s["level"]) == (1, 1, 1)
    assert s["mean_video"] == pytest.approx(0.5) and s["mean_no_cem"] == pytest.approx(1.6 / 3, abs=1e-4)
    lo, hi = s["mean_diff_95ci"]
    assert lo <= s["mean_diff"] <= hi
    ref = paired_comparison(results, "video", "no_cem", metric="reference")["summary"]
    assert ref["pairs"] == 1 and ref["mean_diff"] == pytest.approx(-0.5)
    assert paired_comparison(results, "video", "no_cem", tasks=["42"])["summary"]["pairs"] == 1
    with pytest.raises(ValueError, match="unknown metric"):
        paired_comparison(results, "video", "no_cem", metric="bogus")
    with pytest.raises(ValueError, match="task 93"):
        paired_comparison(results, "video", "no_cem", tasks=["93"])


def test_curve_metrics_read_the_learning_curves():
    """`curve` is the mean over a run's evaluations, `at:EP` one evaluation; seeds without it drop out."""
    results = {
        "40": {"video": {"curves": {"0": [[256, 1.0, 0.7], [504, 0.5, 0.8], [1000, 1.0, 0.9]],
                                    "1": [[256, 0.0, 0.2], [1000, 0.0, 0.3]]}},
               "no_cem": {"curves": {"0": [[256, 0.0, 0.6], [504, 0.5, 0.7], [1000, 1.0, 0.9]],
                                     "1": [[504, 0.5, 0.2], [1000, 0.5, 0.3]]}}},
    }
    auc = paired_comparison(results, "video", "no_cem", metric="curve")
    assert [p["video"] for p in auc["pairs"]] == pytest.approx([2.5 / 3, 0.0])
    assert [p["no_cem"] for p in auc["pairs"]] == pytest.approx([0.5, 0.5])
    early = paired_comparison(results, "video", "no_cem", metric="at:256")
    assert [(p["seed"], p["diff"]) for p in early["pairs"]] == [(0, -1.0)]  # seed 1 of no_cem has no 256
    assert paired_comparison(results, "video", "no_cem", metric="at:1000")["summary"]["mean_diff"] == pytest.approx(0.25)
    with pytest.raises(ValueError, match="unknown metric"):
        paired_comparison(results, "video", "no_cem", metric="at:soon")


def test_headline_table_shows_the_earlier_video_defaults_beside_todays():
    """The README's stage-1 table: one column per default reward plus the video reward under the two
    earlier defaults, each with its own mean over the tasks it ran; a task without that row leaves its
    cell empty, and a default kind with no seed yet shows the newest earlier defaults' row, marked."""
    from update_readme import EARLIER_VIDEO_ROWS, headline_section

    def row(per_seed, ref):
        return {"per_seed": per_seed, "success": sum(per_seed.values()) / len(per_seed), "reference_success": ref,
                "cpu_hours": 0.4 * len(per_seed), "cpu_measure_per_seed": {s: "process" for s in per_seed}}

    latest, oldest = EARLIER_VIDEO_ROWS
    results = {"40": {"video": row({"0": 1.0, "1": 0.5}, 1.0), latest: row({"0": 1.0}, 1.0),
                      "goal_only_acost20": row({"0": 0.5}, 1.0), "goal_only_acost0": row({"0": 0.0}, 0.0)},
               "42": {"video": row({"0": 0.0}, 0.5), latest: row({"0": 0.5, "1": 0.0}, 1.0),
                      oldest: row({"0": 1.0}, 1.0)},
               "104": {"video": row({"0": 0.0}, 0.0)}}
    lines = headline_section(results)
    header = next(line for line in lines if line.startswith("| task |"))
    assert header.split(" | ")[5:7] == [latest, oldest]
    cells = {line.split(" | ")[0][2:]: line.split(" | ") for line in lines if line.startswith("| ") and "---" not in line}
    assert cells["42"][5] == "0.25 (0.50, 0.00) [1.00]"
    assert cells["104"][5] == ""  # no run of the earlier row on 104
    assert cells["mean"][2] == "0.25 over 3 [0.50 over 3]"  # video: (0.75 + 0 + 0) / 3
    assert cells["mean"][5] == "0.62 over 2 [1.00 over 2]"  # the earlier row: (1.0 + 0.25) / 2
    assert cells["42"][6] == "1.00 (1.00) [1.00]" and cells["40"][6] == ""
    assert cells["mean"][6] == "1.00 over 1 [1.00 over 1]"
    assert cells["40"][3] == "0.50‡ (0.50) [1.00]"  # goal_only: the newest earlier defaults' row, marked
    assert cells["40"][7].split(" / ")[3:] == ["0.40", "- |"]  # CPU hours per run of the two earlier rows
