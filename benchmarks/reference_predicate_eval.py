"""Re-evaluate the final policies of benchmarks/results/single_task.json by both predicates.

    .venv/bin/python benchmarks/reference_predicate_eval.py [--tasks 40 42 86 87 93 94 104 105]

For every (task, kind, seed) entry whose run directory (runs/bench_single/<task>_<kind>_s<seed>) holds
a last checkpoint, the last policy is run on the same held-out scenes as the run's final evaluation.
It checks that the success rate by this project's predicate matches the recorded one (the evaluation
is deterministic), and adds the rate by the reference implementation's looser predicate
(``TaskSpec.reference_success``) as ``reference_per_seed`` / ``reference_success``. Entries written
by the bench after this predicate existed already carry it and are skipped.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", type=int, nargs="+", default=[40, 42, 86, 87, 93, 94, 104, 105])
    ap.add_argument("--runs", default="runs/bench_single")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "single_task.json"))
    args = ap.parse_args()

    from concept2robot.envs.pool import EpisodePool
    from concept2robot.learn.single_task import InitialScenes, evaluate_policy, load_policy

    out = Path(args.out)
    result = json.loads(out.read_text())
    for task in args.tasks:
        for key, entry in result.get(str(task), {}).items():
            if "reference_per_seed" in entry:
                continue
            refs, mismatches = {}, []
            for seed, final in entry["per_seed"].items():
                run = Path(args.runs) / f"{task}_{key}_s{seed}"
                if not (run / "last.pt").exists():
                    print(f"{task} {key} seed {seed}: no {run}/last.pt, skipped")
                    continue
                learner, ckpt = load_policy(run, "last")
                cfg = ckpt["config"]
                look = cfg.get("robot_look", "robot")
                scenes = InitialScenes(task, look)
                with EpisodePool(workers=args.workers, render_every=0, goal_only=learner.config.goal_only,
                                 robot_look=look) as pool:
                    ev = evaluate_policy(learner, task, cfg["eval_episodes"], pool, scenes, use_cem=cfg["use_cem"])
                scenes.close()
                refs[seed] = ev["reference_success_rate"]
                if abs(ev["success_rate"] - final) > 1e-9:
                    mismatches.append((seed, final, ev["success_rate"]))
                print(f"{task} {key} seed {seed}: success {ev['success_rate']:.2f} (recorded {final:.2f}), "
                      f"reference predicate {refs[seed]:.2f}", flush=True)
            if refs and len(refs) == len(entry["per_seed"]):
                result = json.loads(out.read_text())  # another command may have written since
                e = result[str(task)][key]
                e["reference_per_seed"] = refs
                e["reference_success"] = float(np.mean(list(refs.values())))
                if mismatches:
                    e["reeval_mismatch"] = mismatches
                out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
