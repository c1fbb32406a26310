"""Does CEM at test time beat the actor alone? The same trained policies, acting both ways on the same scenes.

    .venv/bin/python benchmarks/cem_probe.py --runs 'runs/bench_single/{task}_goal_only_cls80_grip_s{seed}' \
        --tasks 40 42 86 87 93 94 104 105 --seeds 0 1 [--checkpoint last] [--scenes 20]

The training-time ablation (`--no-cem` rows of single_task.json) changes the data the critic learns
from, so it mixes CEM's search with its effect on exploration. This probe isolates the search: one
checkpoint, the actor's deterministic action versus actor + CEM on the critic (the paper's test-time
rule), on the evaluation's held-out test scenes. For each run it records the success rate both ways,
the reward the run learnt from (its own classifier, or the predicate) both ways, how many scenes CEM's
action earned more / less reward on, and how much CEM raised the critic's estimate (the heads' mean Q
minus the action cost; CEM itself climbs mean - k std of the heads): a large critic gain with no
reward gain means the critic is wrong where CEM looks. It also steps the actor's action at random
(``local_peak``: 16 draws at 0.01 and 0.05 of each half range, goal and forces apart) and records the
share of steps that raise CEM's objective: none means the actor sits on a peak of the critic, and any
CEM started there returns the actor's action. Results go to benchmarks/results/cem_probe.json, keyed by run name.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

TIE = 0.01  # rewards closer than this (of a 0..1 reward) count as level on a scene
PERTURB_SIGMAS = (0.01, 0.05)  # random steps around the actor's action, fractions of each half range
PERTURB_DRAWS = 16


def local_peak(learner, images, instr, actions: np.ndarray, rng: np.random.Generator) -> dict:
    """How the objective CEM climbs changes under random steps from the actor's action, the goal's 7
    numbers and the forces apart: {"goal_0.01": {"mean_gain", "share_up"}, ...}. A share_up of 0 at
    the smallest step means the actor sits on a peak of the critic that no search around it can
    climb (CEM can then only return the actor's action)."""
    from concept2robot.trajectory import DOF

    base = learner.objective_values(images, instr, actions)
    half, out = learner.half_range, {}
    is_goal = np.arange(actions.shape[1]) < DOF
    for part, mask in (("goal", is_goal), ("forces", ~is_goal & (half > 0))):
        if not mask.any():
            continue
        for sigma in PERTURB_SIGMAS:
            gains = np.stack([learner.objective_values(images, instr, np.clip(
                actions + rng.standard_normal(actions.shape) * sigma * half * mask, learner.low, learner.high)) - base
                for _ in range(PERTURB_DRAWS)])
            out[f"{part}_{sigma:g}"] = {"mean_gain": round(float(gains.mean()), 4),
                                        "share_up": round(float((gains > 0).mean()), 3)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", required=True,
                    help="run directory pattern with {task} and {seed}, e.g. runs/bench_single/{task}_goal_only_cls80_grip_s{seed}")
    ap.add_argument("--tasks", type=int, nargs="+", required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--checkpoint", choices=["selected", "best", "last"], default="last",
                    help="last: the final policy (the table's final success); default last")
    ap.add_argument("--scenes", type=int, default=20, help="held-out test scenes per run")
    ap.add_argument("--cem", nargs="*", default=[], metavar="KEY=VALUE",
                    help="test-time CEM settings instead of the run's: samples, elites, iterations, init_sigma, pick (best|mean)")
    ap.add_argument("--pessimism", type=float, default=None,
                    help="the heads' std multiple CEM subtracts (critic_pessimism; default: the run's); 0 climbs the "
                         "heads' mean, to tell a pessimism that pins CEM to the actor from a critic with nothing better")
    ap.add_argument("--tag", default="", help="suffix of the result keys (for --cem / --pessimism variants)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "cem_probe.json"))
    args = ap.parse_args()

    import torch

    from concept2robot.commands.train import parse_overrides
    from concept2robot.envs.pool import EpisodePool
    from concept2robot.learn.single_task import (InitialScenes, SingleTaskConfig, evaluate_policy, load_policy,
                                                 make_reward_model, set_scoring)
    from concept2robot.rewards.reward import reward_views

    torch.set_num_threads(1)
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    cem = {f"cem_{k}": v for k, v in parse_overrides(args.cem).items()}
    unknown = sorted(set(cem) - {"cem_samples", "cem_elites", "cem_iterations", "cem_init_sigma", "cem_pick"})
    if unknown:
        raise SystemExit(f"unknown --cem setting(s) {[k[4:] for k in unknown]}; use samples, elites, iterations, init_sigma, pick")
    command = (f"python benchmarks/cem_probe.py --runs '{args.runs}' --tasks {' '.join(map(str, args.tasks))} "
               f"--seeds {' '.join(map(str, args.seeds))} --checkpoint {args.checkpoint} --scenes {args.scenes}"
               + (f" --cem {' '.join(args.cem)}" if args.cem else "")
               + (f" --pessimism {args.pessimism}" if args.pessimism is not None else "")
               + (f" --tag {args.tag}" if args.tag else ""))
    for task in args.tasks:
        for seed in args.seeds:
            run = Path(args.runs.format(task=task, seed=seed))
            if not run.exists():
                print(f"skip {run}: no such run", flush=True)
                continue
            t0 = time.perf_counter()
            learner, ckpt = load_policy(run, args.checkpoint)
            for key, value in cem.items():
                setattr(learner.config, key, value)
            if args.pessimism is not None:
                learner.config.critic_pessimism = args.pessimism
            learner.config.__post_init__()  # the same checks as a saved config
            cfg = SingleTaskConfig.from_dict(ckpt["config"])
            reward_model = make_reward_model(cfg)  # the reward this run learnt from, on its stage's scale
            set_scoring(reward_model, cfg.transform_of(ckpt["state"].get("stage", "forces")))
            scenes = InitialScenes(task, cfg.robot_look)
            with EpisodePool(workers=args.workers, render_every=cfg.render_every, goal_only=cfg.goal_only,
                             robot_look=cfg.robot_look, views=reward_views(reward_model)) as pool:
                ways = {name: evaluate_policy(learner, task, args.scenes, pool, scenes, use_cem=use_cem,
                                              reward_model=reward_model, per_episode=True)
                        for name, use_cem in (("actor", False), ("cem", True))}
            images = scenes.images(ways["cem"]["per_episode"]["seeds"])  # the scenes both ways acted on
            scenes.close()
            instr = [ckpt["instruction"]] * args.scenes
            # the heads' mean minus the cost (pessimism 0), and what CEM climbs (mean - k std - cost)
            mean_q = {name: learner.objective_values(images, instr, res["per_episode"]["actions"], pessimism=0.0)
                      for name, res in ways.items()}
            objective = {name: learner.objective_values(images, instr, res["per_episode"]["actions"])
                         for name, res in ways.items()}
            free = learner.half_range > 0
            r_actor = np.array(ways["actor"]["per_episode"]["reward"])
            r_cem = np.array(ways["cem"]["per_episode"]["reward"])
            row = {
                "task": task, "seed": seed, "run": str(run), "checkpoint": ckpt["loaded_from"], "reward": cfg.reward,
                "goal_only": cfg.goal_only, "trained_with_cem": cfg.use_cem, "scenes": args.scenes,
                "cem": {k[4:]: getattr(learner.config, k) for k in ("cem_samples", "cem_elites", "cem_iterations",
                                                                      "cem_init_sigma", "cem_pick")}
                | {"pessimism": learner.config.critic_pessimism},
                "success_actor": ways["actor"]["success_rate"], "success_cem": ways["cem"]["success_rate"],
                "reward_actor": round(float(r_actor.mean()), 4), "reward_cem": round(float(r_cem.mean()), 4),
                "scenes_cem_ahead": int(np.sum(r_cem > r_actor + TIE)),
                "scenes_cem_behind": int(np.sum(r_cem < r_actor - TIE)),
                # the heads' mean Q minus the action cost, CEM's action over the actor's
                "critic_gain": round(float(np.mean(mean_q["cem"] - mean_q["actor"])), 4),
                # what CEM climbs (mean - k std - cost, DDPGCEM.objective): > 0 unless the search failed
                "objective_gain": round(float(np.mean(objective["cem"] - objective["actor"])), 4),
                # mean |CEM action - actor action| over the dimensions that can move (a goal-only action's
                # forces cannot), as a fraction of each one's half range
                "action_change": round(float(np.mean(np.abs(ways["cem"]["per_episode"]["actions"][:, free]
                                                            - ways["actor"]["per_episode"]["actions"][:, free])
                                                     / learner.half_range[free])), 4),
                # random steps around the actor: do any raise the objective? (the critic's peak)
                "local_peak": local_peak(learner, images, instr, ways["actor"]["per_episode"]["actions"],
                                         np.random.default_rng([task, seed, 11])),
                "seconds": round(time.perf_counter() - t0, 1), "command": command,
            }
            result[run.name + args.tag] = row
            out.write_text(json.dumps(result, indent=1))
            print(f"{run.name}{args.tag}: success actor {row['success_actor']:.2f} cem {row['success_cem']:.2f}; reward actor "
                  f"{row['reward_actor']:.3f} cem {row['reward_cem']:.3f} (cem ahead on {row['scenes_cem_ahead']}, "
                  f"behind on {row['scenes_cem_behind']} of {args.scenes}); critic gain {row['critic_gain']:+.3f}, "
                  f"objective gain {row['objective_gain']:+.3f}",
                  flush=True)


if __name__ == "__main__":
    main()
