"""`c2r demo`: the whole pipeline on a small preset (what `make demo` runs).

1. environment throughput (a short `c2r bench env`);
2. demonstration videos by the non-robot hand for task 93 (pushing something from left to right), its
   mirror 94 and three nearby motions (100 pushing slightly, 55 poking, 86 pulling left to right);
3. the reward: the shipped video classifier (all 80 tasks, outlier exposure; ``--classifier builtin``)
   scored on those fresh demonstrations, which it has never seen. ``--train-classifier`` trains one
   on them instead (with background clips); measured: that few-minute, 5-class classifier is fooled
   (reward 0.74-0.81 for policies that never succeed), the shipped one is not;
4. stage 1 on task 93 from that video reward alone (DDPG + CEM, 1000 episodes), goal-only
   and with the robot painted as the demonstrator: the configuration measured to learn the pushes
   (README, Stage 1); ``--forces`` and ``--robot-look robot`` give the paper's full action and look;
5. evaluation of the policy by the task's success predicate, and videos of the oracle and of
   the learned policy. Every step writes into --out and resumes if re-run.
"""
from __future__ import annotations

import json
import os
import time


def register(sub) -> None:
    p = sub.add_parser("demo", help="the whole pipeline on a small preset (make demo)")
    p.add_argument("--out", default="runs/demo")
    p.add_argument("--task", type=int, default=93)
    p.add_argument("--partner", type=int, default=94)
    p.add_argument("--others", type=int, nargs="*", default=[100, 55, 86],
                   help="more classes for the classifier, so the reward must tell the task from nearby motions")
    p.add_argument("--demos-per-task", type=int, default=10)
    p.add_argument("--demo-seed", type=int, default=1,
                   help="seed of the demonstrations (the shipped classifier learnt from seed 0's: these are unseen)")
    p.add_argument("--classifier", default="builtin", help='the reward\'s classifier: "builtin" (shipped) or a checkpoint')
    p.add_argument("--train-classifier", action="store_true",
                   help="train the reward's classifier on the demo's own videos (use --demos-per-task 40)")
    p.add_argument("--background-per-task", type=int, default=25,
                   help="with --train-classifier: background clips per empty-handed task scene (outlier exposure; 0: none)")
    p.add_argument("--background-weight", type=float, default=0.5)
    p.add_argument("--classifier-epochs", type=int, default=25)
    p.add_argument("--episodes", type=int, default=1000, help="stage-1 training episodes")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--robot-look", choices=["robot", "hand"], default="hand",
                   help="hand (default): stage 1 sees the robot painted as the demonstrator (see README)")
    p.add_argument("--forces", action="store_true",
                   help="learn the per-step forces too (the paper's full action; default: goal only, H1)")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    from ..demos.generate import DemoConfig, generate
    from ..demos.video_io import write_video
    from ..envs.pool import EpisodePool, Job
    from ..learn.single_task import InitialScenes, SingleTaskConfig, load_policy, stage1_ddpg_config, train_single
    from ..rewards.training import evaluate_classifier, train_classifier
    from .bench import reference_style_episode, run_episodes

    out = args.out
    os.makedirs(out, exist_ok=True)
    report: dict = {}
    t0 = time.perf_counter()
    print("1/5 environment throughput")
    ours = run_episodes(args.task, 8, 1, 1)
    ref = reference_style_episode(2)
    report["throughput"] = {"episodes_per_s": ours["episodes_per_s"], "reference_episodes_per_s": ref["episodes_per_s"],
                            "speedup": ours["episodes_per_s"] / ref["episodes_per_s"]}
    print(f"    {ours['episodes_per_s']:.2f} episodes/s, {report['throughput']['speedup']:.1f}x the reference-style episode")

    print("2/5 demonstration videos (non-robot hand)")
    data = os.path.join(out, "demos")
    classes = [args.task, args.partner, *args.others]
    background = args.background_per_task if args.train_classifier else 0
    stats = generate(data, classes, DemoConfig(per_task=args.demos_per_task, workers=args.workers, seed=args.demo_seed,
                                               background_per_task=background))
    report["demos"] = stats

    ckpt = args.classifier
    if args.train_classifier:
        print("3/5 video classifier, trained on these demonstrations")
        ckpt = os.path.join(out, "classifier.pt")
        train_classifier(data, "compact", ckpt, epochs=args.classifier_epochs, seed=0, num_threads=1,
                         background_weight=args.background_weight if background else 0.0)
        splits = ["validation"]
    else:
        print(f"3/5 the reward's video classifier ({ckpt}) on these unseen demonstrations")
        splits = ["train", "validation"]  # none of them were seen by that classifier
    evals = [evaluate_classifier(data, ckpt, split=sp, confusion_png=os.path.join(out, f"classifier_{sp}_confusion.png"))
             for sp in splits]
    clips = sum(e["clips"] for e in evals)
    top1 = sum(e["top1"] * e["clips"] for e in evals) / max(1, clips)
    report["classifier"] = {"ckpt": str(ckpt), "trained_here": args.train_classifier, "heldout_top1": top1, "clips": clips}
    print(f"    top-1 {top1:.2f} on {clips} demonstrations it did not learn from")

    print(f"4/5 stage 1 on task {args.task} from the video reward")
    run = os.path.join(out, f"policy_{args.task}")
    # the schedule of the stage-1 benchmark (benchmarks/single_task_bench.py) at 1000 episodes
    every = max(8, args.episodes // 4)
    cfg = SingleTaskConfig(task=args.task, reward="video", classifier=ckpt, episodes=args.episodes,
                           eval_every=every, eval_episodes=20, checkpoint_every=every,
                           workers=args.workers, updates_per_episode=0.5, robot_look=args.robot_look,
                           goal_only=not args.forces,
                           ddpg=stage1_ddpg_config(args.episodes, warmup_episodes=min(150, args.episodes // 4)))
    summary = train_single(cfg, run)
    report["stage1"] = {k: summary[k] for k in ("final_success", "selected_success", "best_success", "episodes", "curve")}

    print("5/5 videos of the oracle and the learned policy")
    learner, _ = load_policy(run, "last")
    scenes = InitialScenes(args.task, args.robot_look)
    image = scenes.images([7])
    action = learner.act(image, [learner_instruction(args.task)], explore=False)[0]
    scenes.close()
    with EpisodePool(workers=1, render_every=1, robot_look=args.robot_look) as pool:
        oracle, policy = pool.run([Job(args.task, 7, "oracle"), Job(args.task, 7, action)])
    write_video(os.path.join(out, "oracle.mp4"), oracle.record.frames, fps=24)
    write_video(os.path.join(out, "policy.mp4"), policy.record.frames, fps=24)
    report["policy_episode_success"] = policy.success
    report["seconds"] = time.perf_counter() - t0
    with open(os.path.join(out, "report.json"), "w") as fh:
        json.dump(report, fh, indent=1)
    print(f"done in {report['seconds']:.0f} s: classifier top-1 {top1:.2f}, policy success "
          f"{summary['final_success']:.2f} at the end, {summary['selected_success']:.2f} for the checkpoint the "
          f"validation reward selected ({summary['best_success']:.2f} at best), report and videos in {out}/")
    return 0


def learner_instruction(task: int) -> str:
    from ..tasks.registry import get_task

    return get_task(task).template
