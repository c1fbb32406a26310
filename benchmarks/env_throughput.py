"""Episode throughput and tracking error; writes benchmarks/results/env.json.

    .venv/bin/python benchmarks/env_throughput.py [--episodes 40]
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from concept2robot.commands.bench import reference_style_episode, run_episodes, tracking_error


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "env.json"))
    args = ap.parse_args()
    ref = reference_style_episode(5)
    runs = {}
    for workers, every, look in ((1, 1, "robot"), (2, 1, "robot"), (1, 3, "robot"), (2, 3, "robot"), (1, 1, "hand")):
        r = run_episodes(93, args.episodes, workers, every, look)
        r["speedup_vs_reference"] = r["episodes_per_s"] / ref["episodes_per_s"]
        r["robot_look"] = look
        runs[f"workers{workers}_every{every}" + ("_hand" if look == "hand" else "")] = r
        print(f"workers={workers} render_every={every} look={look}: {r['episodes_per_s']:.2f} ep/s "
              f"({r['frames_per_episode']} frames), {r['speedup_vs_reference']:.1f}x reference", flush=True)
    result = {
        "command": f"python benchmarks/env_throughput.py --episodes {args.episodes}",
        "date": time.strftime("%Y-%m-%d"), "machine": f"{platform.processor() or platform.machine()}, 2 cores",
        "reference_style": ref, "runs": runs,
        "speedup_one_worker_50_frames": runs["workers1_every1"]["speedup_vs_reference"],
        "speedup_one_worker_50_frames_hand_look": runs["workers1_every1_hand"]["speedup_vs_reference"],
        "two_worker_scaling_50_frames": runs["workers2_every1"]["episodes_per_s"] / runs["workers1_every1"]["episodes_per_s"],
        "tracking": [tracking_error("osc"), tracking_error("ik")],
    }
    Path(args.out).write_text(json.dumps(result, indent=1))
    print(json.dumps({k: result[k] for k in ("speedup_one_worker_50_frames", "two_worker_scaling_50_frames")}))
    for t in result["tracking"]:
        print(f"tracking {t['controller']}: mean {t['mean_mm']:.2f} mm, max {t['max_mm']:.2f} mm")


if __name__ == "__main__":
    main()
