"""Stage-1 learning curves per task and reward; writes benchmarks/results/single_task.json.

    .venv/bin/python benchmarks/single_task_bench.py --tasks 40 42 86 87 93 94 104 105 \
        --rewards video success goal_only --seeds 0 1

With no other option every run is what `c2r train single --task T [--reward success] [--goal-only]`
gives with its defaults (the shipped front and corner classifiers, 1000 episodes, stage1_ddpg_config, 2 learner
updates per episode), and its rows are keyed by the kind alone ("video", "success", "goal_only"):
the README's headline. Each (task, kind, seed) trains one policy with `train_single`
(runs/bench_single/<task>_<kind>[_tag]_s<seed>), evaluated every --eval-every episodes on
--eval-episodes held-out scenes by the task's success predicate. Kinds: "video" / "image" /
"success" name the reward; "goal_only" is the H1 ablation with the video reward; "no_cem" the video
reward with CEM switched off (training and test); "refined" the video reward with the classifier
refined on the policy's own episodes (robot-domain negatives, log transform; `--set refine.every=50`
etc. change it). Any other setting needs a --tag. The JSON maps
task -> kind[+tag] -> {success (mean final over seeds), best_success, per_seed, episodes, cpu_hours,
curves, settings}; a later command with more seeds adds to an entry of the same settings.
Interrupted runs resume from their last checkpoint when the command is repeated.
"""
from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import time
from pathlib import Path

import numpy as np

from concept2robot.learn.ddpg import DDPGConfig
from concept2robot.rewards.reward import CLASSIFIER_REWARDS
from concept2robot.learn.single_task import (STAGE1_CLASSIFIERS, STAGE1_EPISODES, SingleTaskConfig, stage1_ddpg_config,
                                             train_single)

DEFAULTS = SingleTaskConfig()  # c2r train single's defaults, which the plain rows must match
# the row kinds --rewards takes; untagged, each is the plain row of c2r train single's defaults for it
ROW_KINDS = ("video", "image", "success", "goal_only", "no_cem", "refined")


def own_episode_fidelity(run_dir: Path) -> dict:
    """How well the reward told success from failure on the learner's own training episodes.

    The classifier's AUC in classifier.json is measured on oracle vs random / partner videos; a learner
    also visits motions neither covers, so this ranks the rewards of the replayed episodes that met the
    success predicate against those that did not (ROC AUC, Mann-Whitney; None without both kinds).
    """
    from concept2robot.learn.replay import ReplayBuffer

    path = run_dir / "replay.npz"
    if not path.exists():
        return {}
    data = ReplayBuffer.load(path).all()
    r, ok = np.asarray(data.rewards, float), np.asarray(data.successes, bool)
    from concept2robot.rewards.reward import roc_auc

    n_pos, n_neg = int(ok.sum()), int((~ok).sum())
    auc = roc_auc(r[ok], r[~ok])
    auc = None if auc is None else round(auc, 3)
    return {"train_successes": n_pos, "train_episodes": n_pos + n_neg, "reward_auc_own_episodes": auc,
            "reward_mean_success": round(float(r[ok].mean()), 3) if n_pos else None,
            "reward_mean_failure": round(float(r[~ok].mean()), 3) if n_neg else None}


def reward_of(kind: str) -> str:
    """The reward a row kind learns from: the ablation kinds all use the video reward."""
    return "video" if kind in ("goal_only", "no_cem", "refined") else kind


def forces_setting(cfg: SingleTaskConfig) -> dict:
    """{"forces_reward_transform": t} when the forces stage scores on another transform than the goal
    stage, else {}: rows from before that existed (one transform throughout) keep their settings."""
    differs = cfg.forces_reward_transform != cfg.reward_transform
    return {"forces_reward_transform": cfg.forces_reward_transform} if differs else {}


def costs_before_49(reward: str) -> dict:
    """The action and workspace costs stage 1 ran with from session 14 to 48 (the rows of that time
    record neither)."""
    return {"action_cost": 0.2 if reward in CLASSIFIER_REWARDS else 0.0, "workspace_cost": 0.0}


def recorded_set(overrides: dict, reward: str, episodes: int = STAGE1_EPISODES) -> dict:
    """The ``--set`` overrides as a row's settings record them, with the force noise the run used
    whenever it is not DDPGConfig's own 0.2 (and never when it is), and the same for the action and
    workspace costs against those of sessions 14-48. Why: the classifier rewards' defaults moved (the force
    noise to 0.05 in session 37, the costs in session 49), and a row run before must not take in seeds run
    after under the same command, nor the other way round."""
    learner = stage1_ddpg_config(episodes, reward, **{k: v for k, v in overrides.items() if "." not in k})
    before = costs_before_49(reward)
    recorded = {k: v for k, v in overrides.items() if k != "force_noise_scale" and k not in before}
    for name, value in before.items():
        if getattr(learner, name) != value:
            recorded[name] = getattr(learner, name)
    if learner.force_noise_scale != DDPGConfig.force_noise_scale:
        recorded["force_noise_scale"] = learner.force_noise_scale
    return recorded


def default_settings(kind: str) -> dict:
    """The settings of a row keyed by its kind alone: what `c2r train single` does by default."""
    defaults = SingleTaskConfig(reward=reward_of(kind), goal_only=kind == "goal_only")
    return {"episodes": STAGE1_EPISODES, "warmup": DEFAULTS.ddpg.warmup_episodes,
            "updates_per_episode": DEFAULTS.updates_per_episode, "eval_every": DEFAULTS.eval_every,
            "eval_episodes": DEFAULTS.eval_episodes, "robot_look": DEFAULTS.robot_look, "use_cem": kind != "no_cem",
            "classifier": None if kind == "success" else list(STAGE1_CLASSIFIERS),
            "set": recorded_set({}, reward_of(kind)), **forces_setting(defaults)}


def run_cpu_seconds(summary: dict, leg_wall_seconds: float) -> tuple[float, str]:
    """A finished run's processor time, its simulation workers' included, over all its legs, and how
    it was measured: ``process``, or ``wall_x2`` for runs from before that was recorded (no
    ``cpu_hours`` in their summary): their wall clock times the 2 cores they kept busy, which
    overstates a run that shared the machine with another.
    """
    if "cpu_hours" in summary:
        return summary["cpu_hours"] * 3600, "process"
    return 2 * (summary.get("wall_hours", 0.0) * 3600 or leg_wall_seconds), "wall_x2"


@contextlib.contextmanager
def results_lock(out: Path):
    """Hold an exclusive lock on ``out``'s lock file (``out`` + ``.lock``) for one read-merge-write
    (closing the file lets go of it)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_name(out.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", type=int, nargs="+", default=[45, 93])
    ap.add_argument("--rewards", nargs="+", choices=ROW_KINDS, default=["video", "success", "goal_only"])
    ap.add_argument("--episodes", type=int, default=STAGE1_EPISODES)
    ap.add_argument("--warmup", type=int, default=DEFAULTS.ddpg.warmup_episodes)
    ap.add_argument("--eval-every", type=int, default=DEFAULTS.eval_every)
    ap.add_argument("--eval-episodes", type=int, default=DEFAULTS.eval_episodes)
    ap.add_argument("--classifier", nargs="+", default=list(STAGE1_CLASSIFIERS),
                    help="one checkpoint, or several for an ensemble reward (geometric mean); other than the "
                         "default (builtin builtin-corner) use with --tag")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="DDPGConfig overrides, e.g. critic_heads=1 actor_imitation=0 (ablations)")
    ap.add_argument("--robot-look", choices=["robot", "hand", "objects"], default="robot",
                    help="hand: frames show the demonstrator's hand in the robot's place; objects: the robot is not "
                         "drawn (with a --hide-actor classifier); use with --tag")
    ap.add_argument("--updates-per-episode", type=float, default=DEFAULTS.updates_per_episode,
                    help="learner updates (critic steps) per training episode; 0.5 in the rows without _u2 "
                         "from before session 10")
    ap.add_argument("--goal-stage", type=float, default=None,
                    help="fraction of the episodes acting goal-only before the forces join (default: SingleTaskConfig's)")
    ap.add_argument("--oracle-explore", type=float, default=None,
                    help="fraction of exploring episodes acting the task's oracle, goal perturbed (ablation; use with --tag)")
    ap.add_argument("--reward-transform", choices=["prob", "sigmoid", "log"], default=None,
                    help="the classifier's probability as reward (prob, the default), the reference's "
                         "sigmoid(num_classes p - 2), or log10 p mapped to [0, 1] (use with --tag)")
    ap.add_argument("--forces-reward-transform", choices=["prob", "sigmoid", "log"], default=None,
                    help="the transform from the forces stage on (default: --reward-transform's; use with --tag)")
    ap.add_argument("--no-cem", action="store_true", help="CEM off for every kind of this command (use with --tag)")
    ap.add_argument("--cache", default="data/cache78", help="decoded-frame cache of the demos (refined runs)")
    ap.add_argument("--tag", default="", help="suffix of the run directories and result keys")
    ap.add_argument("--runs", default="runs/bench_single")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "single_task.json"))
    args = ap.parse_args()

    from concept2robot.commands.train import classifier_arg, parse_overrides, split_overrides
    from concept2robot.provenance import code_version
    from concept2robot.rewards.robot_negatives import RefineConfig

    overrides = parse_overrides(args.set)
    ddpg_set, refine_set = split_overrides(args.set)
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    command = "python benchmarks/single_task_bench.py " + " ".join(
        f"--{k.replace('_', '-')}" if v is True else
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
        for k, v in vars(args).items() if k not in ("out", "runs") and v not in ("", [], False, None))  # None: not given
    suffix = f"_{args.tag}" if args.tag else ""
    for task in args.tasks:
        for kind in args.rewards:
            reward = reward_of(kind)
            refine = RefineConfig(**{"cache_dir": args.cache, **refine_set}) if kind == "refined" else None
            key = kind + suffix
            settings = {"episodes": args.episodes, "warmup": args.warmup, "updates_per_episode": args.updates_per_episode,
                        "eval_every": args.eval_every, "eval_episodes": args.eval_episodes,
                        "robot_look": args.robot_look, "use_cem": kind != "no_cem" and not args.no_cem,
                        "classifier": None if reward == "success" else args.classifier,
                        "set": recorded_set(overrides, reward, args.episodes)}
            if args.goal_stage is not None:  # only when given, so that the rows from before it keep their settings
                settings["goal_stage"] = args.goal_stage
            if args.oracle_explore is not None:
                settings["oracle_explore"] = args.oracle_explore
            if args.reward_transform is not None:
                settings["reward_transform"] = args.reward_transform
            settings |= forces_setting(SingleTaskConfig(  # the forces stage's transform as the run resolves it
                task=task, reward=reward, goal_only=kind == "goal_only", refine=refine,
                goal_stage=settings.get("goal_stage", DEFAULTS.goal_stage),
                reward_transform=args.reward_transform, forces_reward_transform=args.forces_reward_transform))
            if not args.tag and settings != default_settings(kind):
                raise SystemExit(f"{kind}: settings other than c2r train single's defaults need a --tag, so "
                                 f"that the row {kind!r} keeps meaning the defaults")
            prev = result.get(str(task), {}).get(key, {})
            if prev and prev.get("settings") != settings:
                raise SystemExit(f"task {task}: the row {key!r} ran other settings ({prev.get('settings')}); "
                                 f"this command's are {settings}. Give another --tag, or move the row away "
                                 f"first (benchmarks/move_rows.py {key}:NEW_NAME)")
            finals, bests = dict(prev.get("per_seed", {})), dict(prev.get("best_per_seed", {}))
            curves, cpu_seconds = dict(prev.get("curves", {})), prev.get("cpu_hours", 0.0) * 3600
            fidelity = dict(prev.get("own_episodes", {}))
            references = dict(prev.get("reference_per_seed", {}))
            selected = dict(prev.get("selected_per_seed", {}))
            code = dict(prev.get("code_per_seed", {}))
            classifiers = dict(prev.get("classifier_per_seed", {}))
            # the command each seed ran (rows moved under a plain key ran theirs with other flags)
            commands = {seed: prev["command"] for seed in finals} | dict(prev.get("command_per_seed", {}))
            # how each seed's CPU time was measured (run_cpu_seconds); seeds from before it was kept: wall x 2
            cpu_measure = {seed: "wall_x2" for seed in finals} | dict(prev.get("cpu_measure_per_seed", {}))
            for seed in args.seeds:
                cfg = SingleTaskConfig(
                    task=task, reward=reward, classifier=classifier_arg(settings["classifier"]),
                    episodes=args.episodes, seed=seed, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                    checkpoint_every=args.eval_every, goal_only=kind == "goal_only", use_cem=settings["use_cem"],
                    goal_stage=settings.get("goal_stage", DEFAULTS.goal_stage),
                    oracle_explore=settings.get("oracle_explore", DEFAULTS.oracle_explore),
                    reward_transform=settings.get("reward_transform"),
                    forces_reward_transform=args.forces_reward_transform,
                    workers=args.workers, updates_per_episode=args.updates_per_episode, refine=refine, robot_look=args.robot_look,
                    ddpg=stage1_ddpg_config(args.episodes, reward, **{"warmup_episodes": args.warmup, "seed": seed, **ddpg_set}),
                )
                t0 = time.perf_counter()
                started_code = code_version()  # before training: src/ may change while it runs
                run_dir = Path(args.runs) / f"{task}_{kind}{suffix}_s{seed}"
                finished = (run_dir / "summary.json").exists() and str(seed) in finals
                summary = train_single(cfg, run_dir, progress=True)
                seconds = 0.0
                if not finished:  # re-running a finished seed only refreshes its figures
                    seconds, cpu_measure[str(seed)] = run_cpu_seconds(summary, time.perf_counter() - t0)
                fidelity[str(seed)] = own_episode_fidelity(run_dir)
                finals[str(seed)] = summary["final_success"]
                if settings["classifier"]:
                    classifiers.setdefault(str(seed), " ".join(settings["classifier"]))
                if not finished:
                    code[str(seed)] = started_code
                else:
                    code.setdefault(str(seed), "unknown (finished before it was recorded)")
                if summary.get("selected_success") is not None:  # the checkpoint the validation reward chose
                    selected[str(seed)] = summary["selected_success"]
                bests[str(seed)] = summary["best_success"]
                commands.setdefault(str(seed), command)
                if summary["curve"] and summary["curve"][-1].get("reference_success_rate") is not None:
                    references[str(seed)] = summary["curve"][-1]["reference_success_rate"]
                curves[str(seed)] = [(c["episode"], c["success_rate"], round(c["reward_mean"], 4)) for c in summary["curve"]]
                print(f"task {task} {key} seed {seed}: final {finals[str(seed)]} (best {bests[str(seed)]})", flush=True)
                # Another command may have written other seeds of this row since this one started (two
                # benches on one task at once): keep theirs, and add this seed's processor time to theirs.
                # Under a lock: two benches that finish at once would otherwise both read the file before
                # either wrote it, and the second write would drop the first one's seed.
                with results_lock(out):
                    result = json.loads(out.read_text()) if out.exists() else {}
                    fresh = result.get(str(task), {}).get(key, {})
                    if fresh.get("settings") == settings:
                        cpu_seconds = fresh.get("cpu_hours", 0.0) * 3600
                        for mine, name in ((finals, "per_seed"), (bests, "best_per_seed"), (curves, "curves"),
                                           (fidelity, "own_episodes"), (references, "reference_per_seed"),
                                           (selected, "selected_per_seed"), (code, "code_per_seed"),
                                           (classifiers, "classifier_per_seed"), (commands, "command_per_seed"),
                                           (cpu_measure, "cpu_measure_per_seed")):
                            mine.update({s: v for s, v in fresh.get(name, {}).items() if s != str(seed)})
                    cpu_seconds += seconds
                    # written after every seed: a command killed part-way keeps the seeds it finished
                    entry = {
                        "success": float(np.mean(list(finals.values()))), "best_success": float(np.mean(list(bests.values()))),
                        "per_seed": finals, "best_per_seed": bests, "episodes": args.episodes,
                        # processor time of the runs, summed over seeds (run_cpu_seconds)
                        "cpu_hours": round(cpu_seconds / 3600, 3), "curves": curves, "own_episodes": fidelity,
                        "overrides": overrides, "settings": settings,
                        "command": command, "command_per_seed": commands,
                    }
                    entry["code_per_seed"] = code  # the commit each seed's run trained with (seeds run before
                    # this was recorded have none)
                    if classifiers:  # rows moved under a plain key kept their first seeds' full-precision original
                        entry["classifier_per_seed"] = classifiers
                    entry["cpu_measure_per_seed"] = cpu_measure
                    if selected:
                        entry["selected_per_seed"] = selected
                        entry["selected_success"] = float(np.mean(list(selected.values())))
                    if references:  # the reference implementation's looser predicate on the same final evaluation
                        entry["reference_per_seed"] = references
                        entry["reference_success"] = float(np.mean(list(references.values())))
                    result.setdefault(str(task), {})[key] = entry
                    partial = out.with_name(out.name + ".partial")  # replaced in one step: a reader never
                    partial.write_text(json.dumps(result, indent=1))  # sees half a file
                    partial.replace(out)
            print(f"task {task} {key}: success {entry['success']:.2f} over seeds {sorted(finals)}", flush=True)


if __name__ == "__main__":
    main()
