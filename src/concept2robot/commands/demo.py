"""`c2r demo`: the most complete end-to-end job the project can run on its embedded default.

Today: the environment throughput benchmark, then every task's oracle executed once, checked
by its success predicate and written as a video (the robot doing each of the suite's tasks).
"""
from __future__ import annotations

import json
import os


def register(sub) -> None:
    p = sub.add_parser("demo", help="end-to-end demo on the embedded default (make demo)")
    p.add_argument("--out", default="runs/demo")
    p.add_argument("--episodes", type=int, default=10, help="episodes for the throughput benchmark")
    p.add_argument("--tasks", nargs="*", default=None, help="task ids to film (default: all)")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    from tqdm import tqdm

    from ..demos.video_io import write_video
    from ..envs.pool import EpisodePool, Job
    from ..tasks.registry import all_tasks, get_task
    from .bench import run_episodes, reference_style_episode

    os.makedirs(args.out, exist_ok=True)
    print("1/2 throughput benchmark")
    ours = run_episodes(93, args.episodes, 1, 1)
    ref = reference_style_episode(2)
    print(f"    {ours['episodes_per_s']:.2f} episodes/s ({ours['frames_per_episode']} frames each) vs "
          f"reference-style {ref['episodes_per_s']:.2f}: {ours['episodes_per_s'] / ref['episodes_per_s']:.1f}x")
    specs = [get_task(t) for t in args.tasks] if args.tasks else all_tasks()
    print(f"2/2 filming the oracle of {len(specs)} tasks into {args.out}/")
    summary = []
    with EpisodePool(workers=1, render_every=1) as pool:
        for res in tqdm(pool.map([Job(s.id, 0, "oracle") for s in specs]), total=len(specs), unit="task"):
            path = os.path.join(args.out, f"task{res.job.task:03d}_oracle.mp4")
            write_video(path, res.record.frames, fps=24)
            summary.append({"task": res.job.task, "template": get_task(res.job.task).template,
                            "success": res.success, "video": path})
    with open(os.path.join(args.out, "summary.json"), "w") as fh:
        json.dump({"throughput": ours, "reference": ref, "tasks": summary}, fh, indent=1)
    ok = sum(s["success"] for s in summary)
    print(f"oracle succeeded on {ok}/{len(summary)} tasks; videos and summary.json in {args.out}/")
    return 0
