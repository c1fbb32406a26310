"""Does refining the classifier on robot clips separate a policy's exploit from the task done right?

Offline, on one task: 96 clips of a trained (reward-exploiting) policy with exploration noise plus
32 random-action clips become negatives of the task's class (``rewards.robot_negatives``); the
classifier is refined for --rounds rounds of --steps steps, and after each round the reward is
measured on 32 held-out oracle, 32 deterministic-policy and 32 random episodes: mean reward per
group, ROC AUC of successful vs failed episodes, and how many oracle clips the task's class still
wins (top-1). The oracle only labels the evaluation here; it never reaches a learner.

    .venv/bin/python benchmarks/reward_refine_probe.py --policy runs/bench_single/87_video_s0 --task 87

Variants (--variants): "negatives" (weight 1), "dann" (domain alignment only), "both", and
"random_only" (negatives from 128 random-action clips, no policy clips).
Writes benchmarks/results/reward_refine_probe.json.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

VARIANTS = {"negatives": (1.0, 0.0, False), "dann": (0.0, 1.0, False), "both": (1.0, 1.0, False),
            "random_only": (1.0, 0.0, True)}


def main() -> None:
    from concept2robot.envs.pool import EpisodePool, Job
    from concept2robot.learn.single_task import InitialScenes, load_policy
    from concept2robot.rewards.reward import make_reward, roc_auc
    from concept2robot.rewards.robot_negatives import ClassifierRefiner, RefineConfig

    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", default="runs/bench_single/87_video_s0")
    ap.add_argument("--task", type=int, default=87)
    ap.add_argument("--classifier", default="runs/cls20/compact.pt")
    ap.add_argument("--cache", default="data/cache20")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "reward_refine_probe.json"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    t = args.task
    learner, ck = load_policy(args.policy, "last")
    instr = ck["instruction"]
    tr_seeds = [5000 + i for i in range(96)]
    ev_seeds = [2_000_000 + i for i in range(32)]
    with EpisodePool(workers=2, render_every=3) as pool:
        scenes = InitialScenes(t)
        acts = learner.act(scenes.images(tr_seeds), [instr] * 96, explore=True, use_cem=False)
        ev_acts = learner.act(scenes.images(ev_seeds), [instr] * 32, explore=False, use_cem=True)
        scenes.close()
        policy_clips = pool.run([Job(t, s, a, keep_frames=True) for s, a in zip(tr_seeds, acts)])
        random_clips = pool.run([Job(t, 9000 + i, "random", keep_frames=True) for i in range(128)])
        evals = {k: pool.run(j) for k, j in [
            ("oracle", [Job(t, s, "oracle", keep_frames=True) for s in ev_seeds]),
            ("policy", [Job(t, s, a, keep_frames=True) for s, a in zip(ev_seeds, ev_acts)]),
            ("random", [Job(t, s, "random", keep_frames=True) for s in ev_seeds])]}
    success = np.array([r.success for v in evals.values() for r in v])

    def measure(reward) -> dict:
        scores = {k: reward.score([r.record for r in v]) for k, v in evals.items()}
        allr = np.concatenate(list(scores.values()))
        p = reward.probabilities([r.record.frames for r in evals["oracle"]])
        return {**{f"reward_{k}": round(float(v.mean()), 4) for k, v in scores.items()},
                "auc_success_vs_failure": round(roc_auc(allr[success], allr[~success]), 3),
                "oracle_top1": round(float((p.argmax(1) == t).mean()), 3)}

    result = {"task": t, "policy": args.policy, "classifier": args.classifier, "steps_per_round": args.steps,
              "eval_success": {k: float(np.mean([r.success for r in v])) for k, v in evals.items()}, "variants": {}}
    for name in args.variants:
        weight, domain, random_only = VARIANTS[name]
        reward = make_reward("video", ckpt=args.classifier)
        refiner = ClassifierRefiner(reward, RefineConfig(weight=weight, domain_weight=domain, steps=args.steps,
                                                         cache_dir=args.cache), capacity=256)
        negatives = random_clips if random_only else policy_clips + random_clips[:32]
        for r in negatives:
            refiner.store.add(None if r.record.failed else r.record.frames, t)
        rows = [{"round": 0, **measure(reward)}]
        for k in range(args.rounds):
            refiner.refine()
            rows.append({"round": k + 1, **measure(reward)})
        result["variants"][name] = rows
        print(name, json.dumps(rows[-1]), flush=True)
        Path(args.out).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
