"""`c2r train single`: stage 1, one task with DDPG + CEM from a video, image or success reward."""
from __future__ import annotations

import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..learn.single_task import SingleTaskConfig


def register(sub) -> None:
    p = sub.add_parser("train", help="train policies (stage 1: single)")
    tsub = p.add_subparsers(dest="train_command", metavar="SUBCOMMAND")
    s = tsub.add_parser("single", help="one task, contextual bandit with DDPG + CEM")
    s.add_argument("--task", required=True)
    s.add_argument("--reward", choices=["video", "image", "success"], default="video")
    s.add_argument("--classifier", nargs="+", default=None, metavar="CKPT",
                   help="classifier checkpoint for the video / image reward; several: an ensemble (see --ensemble); "
                        "default for the video reward: builtin builtin-corner, the shipped classifiers of all 80 tasks "
                        "for the front camera and the table's corner camera (geometric mean). Each "
                        "scores the view of the camera its demonstrations were filmed from (`c2r demos generate "
                        "--camera side`), and every episode is filmed from each camera the reward reads")
    s.add_argument("--ensemble", choices=["geomean", "min", "mean"], default="geomean",
                   help="how several classifiers' task-class probabilities combine (a motion must fool all of them)")
    s.add_argument("--reward-transform", choices=["prob", "sigmoid", "log"], default=None,
                   help="how the class probability becomes the reward (default: prob; log with --refine)")
    s.add_argument("--forces-reward-transform", choices=["prob", "sigmoid", "log"], default=None,
                   help="the transform from the forces stage on, stored rewards converted at the switch "
                        "(default: log after a goal stage on prob, when --reward-transform is not given; "
                        "else --reward-transform's; prob keeps p in both stages, the default before session 26)")
    s.add_argument("--refine", action="store_true",
                   help="video reward: fine-tune the classifier on the policy's own episodes as negatives "
                        "of the task's class (VICE-style), alternating with stage 1")
    s.add_argument("--robot-look", choices=["robot", "hand", "objects"], default="robot",
                   help="hand: every frame shows the demonstrator's hand in the robot's place (cross-painting), "
                        "so the classifier scores videos like the ones it learnt from; objects: the robot is not "
                        "drawn, for a classifier whose demonstrations hid the hand (`c2r demos generate --hide-actor`)")
    s.add_argument("--goal-only", action="store_true", help="H1 ablation: goal only, no forces")
    s.add_argument("--goal-stage", type=float, default=None,
                   help="fraction of the episodes acting goal-only before the forces join (default 0.5, the "
                        "reference's two stages; 0: forces from the first episode)")
    s.add_argument("--oracle-explore", type=float, default=None, metavar="F",
                   help="ablation that uses task knowledge: this fraction of exploring episodes acts the task's "
                        "oracle motion (goal perturbed) instead of the learner's action (default 0: off)")
    s.add_argument("--oracle-noise", type=float, default=None, metavar="SIGMA",
                   help="with --oracle-explore: std of the oracle's goal perturbation, a fraction of each goal "
                        "dimension's half range (default 0.05)")
    s.add_argument("--no-cem", action="store_true", help="act with the actor alone (ablation)")
    s.add_argument("--episodes", type=int, default=None,
                   help="training episodes (default: 1000, the budget of the README's stage-1 figures)")
    s.add_argument("--warmup", type=int, default=None, help="random-action episodes before learning (default: 150)")
    s.add_argument("--noise-decay", type=int, default=None,
                   help="episodes over which exploration noise decays (default: --episodes)")
    s.add_argument("--updates-per-episode", type=float, default=None,
                   help="learner updates per training episode (default: SingleTaskConfig's)")
    s.add_argument("--eval-every", type=int, default=None,
                   help="episodes between evaluations and checkpoints (default: SingleTaskConfig's, 250)")
    s.add_argument("--eval-episodes", type=int, default=None,
                   help="test scenes per evaluation (default: SingleTaskConfig's, 20)")
    s.add_argument("--vision", choices=["compact", "resnet18"], default="compact")
    s.add_argument("--workers", type=int, default=2)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--device", default="cpu")
    s.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="any other DDPGConfig field, e.g. critic_heads=1 actor_imitation=0 force_knots=0 (ablations); "
                        "refine.FIELD=VALUE sets a RefineConfig field, e.g. refine.every=50")
    s.add_argument("--out", required=True, help="run directory (checkpoints, logs); an existing run resumes")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_single)
    p.set_defaults(func=lambda a: (p.print_help(), 0)[1])


def parse_overrides(pairs: list[str]) -> dict:
    """``KEY=VALUE`` strings -> dict, each value read as JSON where it parses (1, 0.5, true, null)."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE, got {pair!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def split_overrides(pairs: list[str]) -> tuple[dict, dict]:
    """``--set`` pairs -> (DDPGConfig fields, RefineConfig fields given as ``refine.FIELD``)."""
    from ..rewards.robot_negatives import RefineConfig

    ddpg, refine = {}, {}
    for key, value in parse_overrides(pairs).items():
        if key.startswith("refine."):
            field = key[len("refine."):]
            if field not in RefineConfig.__dataclass_fields__:
                raise ValueError(f"unknown refine field {field!r}; choose from {sorted(RefineConfig.__dataclass_fields__)}")
            refine[field] = value
        else:
            ddpg[key] = value
    return ddpg, refine


def classifier_arg(paths: list[str] | None) -> str | list[str] | None:
    """``--classifier`` values as the config holds them: one path, or a list for an ensemble."""
    if not paths:
        return None
    return paths[0] if len(paths) == 1 else list(paths)


def single_config(args) -> SingleTaskConfig:
    """The run's config from `c2r train single`'s options; an option left out takes SingleTaskConfig's value."""
    from ..learn.single_task import STAGE1_CLASSIFIERS, STAGE1_EPISODES, SingleTaskConfig, stage1_ddpg_config
    from ..rewards.robot_negatives import RefineConfig
    from ..tasks.registry import get_task

    task = get_task(args.task).id
    ddpg_set, refine_set = split_overrides(args.set)
    if refine_set and not args.refine:
        raise ValueError("refine.* settings need --refine")
    episodes = STAGE1_EPISODES if args.episodes is None else args.episodes
    schedule = {k: v for k, v in (("warmup_episodes", args.warmup), ("noise_decay_episodes", args.noise_decay))
                if v is not None}
    classifier = args.classifier or (list(STAGE1_CLASSIFIERS) if args.reward == "video" else None)
    defaults = SingleTaskConfig()
    eval_every = defaults.eval_every if args.eval_every is None else args.eval_every
    eval_episodes = defaults.eval_episodes if args.eval_episodes is None else args.eval_episodes
    goal_stage = defaults.goal_stage if args.goal_stage is None else args.goal_stage
    return SingleTaskConfig(
        task=task, reward=args.reward, classifier=classifier_arg(classifier), ensemble_combine=args.ensemble,
        reward_transform=args.reward_transform, forces_reward_transform=args.forces_reward_transform,
        refine=RefineConfig(**refine_set) if args.refine else None, robot_look=args.robot_look,
        episodes=episodes, seed=args.seed, eval_every=eval_every, eval_episodes=eval_episodes,
        checkpoint_every=eval_every, workers=args.workers, use_cem=not args.no_cem, goal_only=args.goal_only,
        goal_stage=goal_stage,
        oracle_explore=defaults.oracle_explore if args.oracle_explore is None else args.oracle_explore,
        oracle_noise=defaults.oracle_noise if args.oracle_noise is None else args.oracle_noise,
        **({} if args.updates_per_episode is None else {"updates_per_episode": args.updates_per_episode}),
        ddpg=stage1_ddpg_config(episodes, args.reward, **{**schedule, "vision": args.vision, "seed": args.seed,
                                             "device": args.device, **ddpg_set}),
    )


def cmd_single(args) -> int:
    from ..learn.single_task import train_single

    cfg = single_config(args)
    task = cfg.task
    summary = train_single(cfg, args.out, progress=not args.json)
    if args.json:
        print(json.dumps(summary))
    else:
        sel = summary["selected"]
        sel_text = "" if sel is None else f", selected (episode {sel['episode']}, by the validation reward) {sel['success_rate']}"
        print(f"task {task}: final success {summary['final_success']}{sel_text}, best {summary['best_success']} "
              f"after {summary['episodes']} episodes -> {args.out}")
    return 0
