"""Stage-1 learning curves per task and reward; writes benchmarks/results/single_task.json.

    .venv/bin/python benchmarks/single_task_bench.py --tasks 45 93 --rewards video success goal_only \
        --episodes 800 --classifier runs/cls20/compact.pt

Each (task, reward) trains one policy with `train_single` (runs/bench_single/<task>_<reward>),
evaluated every --eval-every episodes on 20 held-out scenes by the task's success predicate.
"goal_only" is the H1 ablation with the video reward; "no_cem" the same with CEM switched off.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", type=int, nargs="+", default=[45, 93])
    ap.add_argument("--rewards", nargs="+", default=["video", "success", "goal_only"])
    ap.add_argument("--episodes", type=int, default=800)
    ap.add_argument("--warmup", type=int, default=150)
    ap.add_argument("--eval-every", type=int, default=200)
    ap.add_argument("--eval-episodes", type=int, default=20)
    ap.add_argument("--classifier", default="runs/cls20/compact.pt")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", default="runs/bench_single")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "single_task.json"))
    args = ap.parse_args()

    from concept2robot.learn.ddpg import DDPGConfig
    from concept2robot.learn.single_task import SingleTaskConfig, train_single

    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    command = "python benchmarks/single_task_bench.py " + " ".join(
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
        for k, v in vars(args).items() if k not in ("out", "runs"))
    result.setdefault("command", command)
    for task in args.tasks:
        for kind in args.rewards:
            reward = "video" if kind in ("goal_only", "no_cem") else kind
            cfg = SingleTaskConfig(
                task=task, reward=reward, classifier=args.classifier if reward != "success" else None,
                episodes=args.episodes, seed=args.seed, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                checkpoint_every=args.eval_every, goal_only=kind == "goal_only", use_cem=kind != "no_cem",
                ddpg=DDPGConfig(warmup_episodes=args.warmup, noise_decay_episodes=args.episodes, batch_size=32,
                                seed=args.seed),
                updates_per_episode=0.5,
            )
            t0 = time.perf_counter()
            summary = train_single(cfg, Path(args.runs) / f"{task}_{kind}", progress=True)
            entry = {
                "success": summary["final_success"], "best_success": summary["best_success"],
                "episodes": summary["episodes"], "cpu_hours": 2 * (time.perf_counter() - t0) / 3600,
                "curve": [(c["episode"], c["success_rate"], round(c["reward_mean"], 4)) for c in summary["curve"]],
                "command": command,
            }
            result.setdefault(str(task), {})[kind] = entry
            out.write_text(json.dumps(result, indent=1))
            print(f"task {task} {kind}: success {entry['success']} (best {entry['best_success']})", flush=True)


if __name__ == "__main__":
    main()
