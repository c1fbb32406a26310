"""What did a stage-1 run's reward pay for? Its training episodes replayed and rescored.

    .venv/bin/python benchmarks/replay_probe.py --run runs/bench_single/104_video_motions_s0 \
        --classifiers builtin runs/cls80nmr/compact.pt [--sample 120] [--top 20] [--tag _nmr]

The replay buffer keeps every training episode's action, reward and success. Episodes are
deterministic given (task, scene seed, action), so the probe re-runs a sample of them (a random
``--sample``, the ``--top`` best-paid by the run's own reward, and every success), films them as
the run did, and scores the videos with each classifier. Per classifier it reports how well the
task's class probability ranks the successes above the failures (AUC), what it pays each group,
and what its best-paid episodes are: successes or not, still holding the object at the end, and
the class the classifier sees in them. Why: the limits probe compares a final policy with the
demonstrators' motion, but a learner climbs towards whatever its own episodes were paid most; if
those are failures, a better optimiser of this reward would not succeed either (task 104: the
best-paid are lifts that never let go). Results go to benchmarks/results/replay_probe.json, keyed
by task and run name (+ ``--tag``).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", required=True, help="a stage-1 run directory (config.json, replay.npz)")
    ap.add_argument("--classifiers", nargs="+", default=["builtin"], help="checkpoints to score with")
    ap.add_argument("--sample", type=int, default=120, help="random training episodes to replay")
    ap.add_argument("--top", type=int, default=20, help="best-paid training episodes (by the run's reward) to add")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tag", default="", help="suffix of the result key")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "replay_probe.json"))
    args = ap.parse_args()

    from concept2robot.demos.sthsth import load_labels
    from concept2robot.envs.pool import EpisodePool, Job
    from concept2robot.learn.replay import ReplayBuffer
    from concept2robot.learn.single_task import train_seed
    from concept2robot.rewards.reward import VideoClassifierReward, roc_auc
    from concept2robot.rewards.training import resolve_checkpoint

    run = Path(args.run)
    if not (run / "config.json").exists() or not (run / "replay.npz").exists():
        raise SystemExit(f"{run} is not a stage-1 run with a replay buffer (config.json, replay.npz)")
    cfg = json.loads((run / "config.json").read_text())
    task, seed = int(cfg["task"]), int(cfg["seed"])
    data = ReplayBuffer.load(run / "replay.npz").all()
    paid, succeeded = np.asarray(data.rewards, float), np.asarray(data.successes, bool)
    rng = np.random.default_rng(0)
    picked = set(rng.choice(len(paid), min(args.sample, len(paid)), replace=False).tolist())
    picked |= set(np.argsort(-paid)[: args.top].tolist()) | set(np.flatnonzero(succeeded).tolist())
    idx = sorted(int(i) for i in picked)
    t0 = time.perf_counter()
    with EpisodePool(workers=args.workers, render_every=cfg.get("render_every", 3),
                     robot_look=cfg.get("robot_look", "robot"), goal_only=False) as pool:
        res = pool.run([Job(task, train_seed(seed, i), np.asarray(data.actions[i]), keep_frames=True) for i in idx])
    frames = [r.record.frames for r in res]
    ok = np.array([r.success for r in res])
    held = np.array([bool(r.record.held[-1].any()) for r in res])
    if (ok != succeeded[idx]).any():
        raise SystemExit(f"{int((ok != succeeded[idx]).sum())} replayed episodes disagree with the buffer's success: "
                         "the code's physics or the task changed since the run")
    labels = load_labels()
    command = "python benchmarks/replay_probe.py " + " ".join(
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
        for k, v in vars(args).items() if k not in ("out", "workers") and v not in ("", None))
    row = {"task": task, "run": run.name, "episodes": len(idx), "successes": int(ok.sum()),
           "run_reward_top": [round(float(v), 3) for v in np.sort(paid)[::-1][:5]], "command": command,
           "classifiers": {}}
    for ckpt in args.classifiers:
        p_all = VideoClassifierReward(resolve_checkpoint(ckpt)).probabilities(frames)
        p = p_all[:, task]
        top = np.argsort(-p)[:8]
        best_class = int(p_all[top[0]].argmax())
        row["classifiers"][ckpt] = {
            "auc": None if ok.all() or not ok.any() else round(float(roc_auc(p[ok], p[~ok])), 3),
            "p_success_mean": round(float(p[ok].mean()), 4) if ok.any() else None,
            "p_failure_mean": round(float(p[~ok].mean()), 4) if (~ok).any() else None,
            "p_q90": round(float(np.quantile(p, 0.9)), 4), "p_max": round(float(p.max()), 4),
            "top8_successes": int(ok[top].sum()), "top8_held_at_end": int(held[top].sum()),
            "top8_p": [round(float(v), 3) for v in p[top]],
            "best_paid_top_class": f"{best_class} {labels.templates[best_class]}",
            "successes_top_class": sorted({f"{c} {labels.templates[c]}" for c in p_all[ok].argmax(1)}),
        }
        c = row["classifiers"][ckpt]
        print(f"{task} {run.name} {ckpt}: AUC {c['auc']}, successes {c['p_success_mean']} failures {c['p_failure_mean']}, "
              f"max {c['p_max']}; top 8: {c['top8_successes']} successes, {c['top8_held_at_end']} held at the end", flush=True)
    row["seconds"] = round(time.perf_counter() - t0, 1)
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    result.setdefault(str(task), {})[run.name + args.tag] = row
    out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
