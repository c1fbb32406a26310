"""`c2r demos generate` / `merge`: demonstration videos by the non-robot hand, in the Sth-Sth v2 layout."""
from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("demos", help="demonstration videos (Something-Something v2 layout)")
    dsub = p.add_subparsers(dest="demos_command", metavar="SUBCOMMAND")
    g = dsub.add_parser("generate", help="render randomised demonstrations, keep the successful ones")
    g.add_argument("--out", required=True, help="dataset root (labels.json, train.json, validation.json, videos/)")
    g.add_argument("--tasks", nargs="*", default=None, help="task ids (default: all)")
    g.add_argument("--per-task", type=int, default=20)
    g.add_argument("--background-per-task", type=int, default=0,
                   help="also this many unlabelled 'nothing happens' clips per empty-handed task scene (split "
                        "'background': the hand moves beside the objects and touches none; for "
                        "`c2r classifier train --background-weight`)")
    g.add_argument("--near-miss-per-task", type=int, default=0,
                   help="also this many unlabelled near misses per task (split 'background'): the task's own "
                        "motion turned off its direction (--near-miss-turn), kept when it fails the task's predicate")
    g.add_argument("--near-miss-turn", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                   help="degrees a near miss turns the motion about the vertical, either way (default 40 80)")
    g.add_argument("--near-miss-raise", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                   help="near misses are instead the motion raised LOW-HIGH m, the gripper never changing "
                        "(done in the air, never let go; e.g. 0.12 0.3; 0 0: the motion itself, never letting go)")
    g.add_argument("--near-miss-scale", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                   help="near misses are instead the motion with its reach scaled by a fraction LOW-HIGH about the "
                        "object it starts at (a carry or push that stops short, or above 1 goes too far; e.g. 0.3 0.75)")
    g.add_argument("--motion-variety", action="store_true",
                   help="vary each demonstration's key poses: skip a via-point, take a detour, reach each pose a "
                        "little elsewhere and earlier or later (kept only if the task's predicate holds), so the "
                        "classifier learns the outcome, not one script's motion")
    g.add_argument("--camera", default="front",
                   help="the camera pose the clips are filmed from: a name (sim.world.CAMERAS: front, side, "
                        "reference) or a pose of your own, EYE:TARGET in metres (e.g. "
                        "0.9,0.8,0.8:0.5,0,0.05); "
                        "a classifier trained on them scores the robot's episodes from that camera, e.g. "
                        "`--classifier builtin SIDE.pt` scores each episode from the front and the side")
    g.add_argument("--hide-actor", action="store_true",
                   help="the hand acts but is not drawn: clips show what the objects do and nothing of who does it; "
                        "a classifier trained on them scores robot episodes filmed without the robot "
                        "(`c2r train single --robot-look objects`)")
    g.add_argument("--workers", type=int, default=2)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--json", action="store_true", help="print the yield table as JSON")
    g.set_defaults(func=cmd_generate)
    m = dsub.add_parser("merge", help="several data sets as one new one (e.g. near misses made two ways), for "
                                      "one classifier")
    m.add_argument("sources", nargs="+", help="data set roots in the Sth-Sth v2 layout (same labels, camera, actor)")
    m.add_argument("--out", required=True, help="the new data set's root (must not exist or be empty)")
    m.add_argument("--copy", action="store_true", help="copy the videos (default: hard links where possible)")
    m.add_argument("--json", action="store_true", help="print the summary as JSON")
    m.set_defaults(func=cmd_merge)
    p.set_defaults(func=lambda a: (p.print_help(), 0)[1])


def cmd_generate(args) -> int:
    import time

    from ..demos.generate import DemoConfig, generate, yield_table
    from ..tasks.registry import get_task, task_ids

    tasks = [get_task(t).id for t in args.tasks] if args.tasks else task_ids()
    before = yield_table(args.out)  # a resumed data set's clips so far
    raise_m = tuple(args.near_miss_raise) if args.near_miss_raise else None
    scale = tuple(args.near_miss_scale) if args.near_miss_scale else None
    t0 = time.perf_counter()
    stats = generate(args.out, tasks, DemoConfig(per_task=args.per_task, seed=args.seed, workers=args.workers,
                                                 background_per_task=args.background_per_task,
                                                 near_miss_per_task=args.near_miss_per_task,
                                                 motion_variety=args.motion_variety, camera=args.camera,
                                                 hide_actor=args.hide_actor,
                                                 **({"near_miss_turn": tuple(args.near_miss_turn)}
                                                    if args.near_miss_turn else {}),
                                                 near_miss_raise=raise_m, near_miss_scale=scale),
                     progress=not args.json)
    elapsed = time.perf_counter() - t0
    kept = sum(stats[str(t)]["kept"] for t in tasks if str(t) in stats)
    unlabelled = [k for k in stats if k.startswith(("background ", "near_miss ")) and int(k.split()[1]) in tasks]

    def made(key: str) -> int:  # clips this run added (a resumed data set keeps its earlier ones)
        return stats.get(key, {}).get("kept", 0) - before.get(key, {}).get("kept", 0)

    made_demos, made_unlabelled = sum(made(str(t)) for t in tasks), sum(made(k) for k in unlabelled)
    if args.json:
        print(json.dumps({"tasks": {t: stats.get(str(t)) for t in tasks}, "seconds": elapsed, "kept": kept,
                          "made": made_demos, "made_unlabelled": made_unlabelled,
                          "unlabelled": {k: stats[k] for k in unlabelled}}))
    else:
        for t in tasks:
            s = stats.get(str(t), {})
            print(f"{t:>4}  kept {s.get('kept', 0):>4} of {s.get('attempts', 0):>4} attempts "
                  f"(yield {s.get('yield', 0):.2f})  {get_task(t).template}")
        for key in unlabelled:
            print(f"{key}: kept {stats[key]['kept']} of {stats[key]['attempts']} attempts")
        print(f"{made_demos} demonstrations and {made_unlabelled} unlabelled clips made in {elapsed:.0f} s "
              f"({(made_demos + made_unlabelled) / max(elapsed, 1e-9):.2f} per s); {kept} demonstrations of "
              f"these tasks in {args.out}")
    short = [t for t in tasks if stats.get(str(t), {}).get("kept", 0) < args.per_task]
    if short:
        print(f"warning: fewer than {args.per_task} kept for tasks {short} (low yield)")
    return 0


def cmd_merge(args) -> int:
    from ..demos.merge import merge_datasets

    summary = merge_datasets(args.sources, args.out, link=not args.copy)
    if args.json:
        print(json.dumps(summary))
    else:
        clips = ", ".join(f"{n} {split}" for split, n in summary["clips"].items())
        print(f"merged {len(summary['sources'])} data sets into {summary['out']}: {clips} clips "
              f"({summary['moved']} given new ids; merged.json says which)")
    return 0
