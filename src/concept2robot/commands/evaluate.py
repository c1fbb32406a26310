"""`c2r eval`: success rate of a trained policy on a task's held-out scenes."""
from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("eval", help="success rate of a trained policy")
    p.add_argument("--policy", required=True, help="run directory of `c2r train single`")
    p.add_argument("--task", default=None, help="task id (default: the one it was trained on)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--checkpoint", choices=["selected", "best", "last"], default="last",
                   help="last: the final policy (default; what the benchmarks report); selected: best by the "
                        "reward on validation scenes (falls back to last in runs from before it existed); best: "
                        "best by the success predicate on the test scenes (optimistic)")
    p.add_argument("--no-cem", action="store_true")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--device", default=None, help="cpu or cuda (default: the device it was trained on)")
    p.add_argument("--per-episode", action="store_true",
                   help="also each scene: seed, success (and the reference predicate's), the goal the policy chose, "
                        "and each object's displacement and whether it is held at the end")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_eval)


def cmd_eval(args) -> int:
    from ..envs.pool import EpisodePool
    from ..learn.single_task import InitialScenes, evaluate_policy, load_policy
    from ..tasks.registry import get_task

    learner, ckpt = load_policy(args.policy, args.checkpoint, device=args.device)
    task = get_task(args.task if args.task is not None else ckpt["task"]).id
    look = ckpt["config"].get("robot_look", "robot")  # the policy sees what it was trained on
    scenes = InitialScenes(task, look)
    with EpisodePool(workers=args.workers, render_every=0, goal_only=learner.config.goal_only, robot_look=look) as pool:
        res = evaluate_policy(learner, task, args.episodes, pool, scenes, use_cem=not args.no_cem,
                              per_episode=args.per_episode)
    scenes.close()
    res = {"task": task, "policy": str(args.policy), "checkpoint": ckpt["loaded_from"].removesuffix(".pt"), **res}
    if args.per_episode:
        res["per_episode"] = per_episode_rows(res.pop("per_episode"))
    if args.json:
        print(json.dumps(res))
    else:
        ref = res["reference_success_rate"]
        ref_text = "" if ref is None else f"; by the reference implementation's looser predicate {ref:.2f}"
        for row in res.get("per_episode", []):
            moved = ", ".join(f"{name} moved {[round(v * 100, 1) for v in o['displacement']]} cm, rose at most "
                              f"{o['max_rise'] * 100:.1f} cm{' (held)' if o['held_at_end'] else ''}"
                              for name, o in row["objects"].items())
            print(f"  seed {row['seed']}: {'success' if row['success'] else 'failure'}; {moved}; "
                  f"goal {row['goal']}")
        print(f"task {task}: success {res['success_rate']:.2f} over {res['episodes']} episodes "
              f"({res['blowups']} physics blow-ups){ref_text}")
    return 0


def per_episode_rows(per: dict) -> list[dict]:
    """evaluate_policy's per-episode columns as one row per scene; of the action, only the goal (7 numbers)."""
    ref = per["reference_success"] or [None] * len(per["seeds"])
    return [{"seed": seed, "success": ok, "reference_success": r, "goal": [round(float(v), 3) for v in action[:7]],
             "objects": objects}
            for seed, ok, r, action, objects in zip(per["seeds"], per["success"], ref, per["actions"], per["objects"])]
