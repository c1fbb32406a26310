"""Does the video reward see motion along the camera's axis? The straight motion that does each Table I
task, shifted towards (+x) or away from (-x) the camera, scored by a classifier.

    .venv/bin/python benchmarks/depth_probe.py --classifier builtin [--tasks 40 42 ...] [--scenes 10]
    .venv/bin/python benchmarks/depth_probe.py --classifier builtin --policy runs/bench_single/86_video_s3 [--checkpoint last] [--scales]

Why: stage-1 policies with forces fail by adding a large component along the camera's axis to the
right motion (42 carries the block 16-28 cm towards the camera, 86 seed 3 pulls 38 deg towards it).
A single fixed camera sees that axis only as a change of size and height in the image, so a classifier
may be blind to it, or even pay it (a closer object moves more pixels). Each task's reference goal
(``limits_probe.REFERENCE_GOALS``: one constant goal-only action that meets the predicate) acts on the
same held-out scenes with its goal's x moved by each offset. Per offset: the mean reward, our success
predicate and the reference implementation's. *Bias towards the camera*: the reward at +10 cm minus the
reward at 0 (> 0: the reward pays a drift towards the camera, which then fails our predicate).
Results go to benchmarks/results/depth_probe.json, keyed by classifier name and task.

``--policy RUN``: a trained policy's own actions instead (actor + CEM, goal and forces), first as they
are, then with the goal's x set to each of POLICY_X (m, the start-relative goal). If the reward pays the
policy's own off-line x more than an x that meets the predicate, a better optimiser of this reward
would not fix the failure: the reward limits it. Each row also records ``critic``, the learner's own value of
that action (heads' mean Q minus the action cost): where the reward pays a variant more and the critic does
not, the critic is what keeps the policy off it. Keyed ``policy:<run name>:<checkpoint>`` and classifier.
With ``--scales`` as well, the policy's goal keeps its direction and has its horizontal displacement (x, y)
scaled by each of POLICY_SCALES, its forces unchanged: does the reward pay the policy's own carry more than
the same carry made long enough to meet the predicate? Keyed ``policy_scale:<run name>:<checkpoint>``.
``--noise SIGMA`` as well: every scaled action also runs with the learner's exploration noise at SIGMA on its
forces, on its goal's other dimensions, and on all of it (rows ``<scale>+forces`` ...; the same draws at every
scale, so the rows differ by the length only). Why: in the replay buffers of 42 the reward shows no trend with
the carry's length, while the noiseless probe does; this says which noise hides it. Keyed
``policy_scale_noise:<run name>:<checkpoint>``.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from limits_probe import REFERENCE_GOALS, classifier_key

OFFSETS = (-0.2, -0.1, 0.0, 0.1, 0.2)  # m along world x: + is towards the camera
SCALES = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0)  # --scales: factors on the reference goal's displacement
POLICY_X = (-0.2, -0.1, 0.0, 0.1, 0.2)  # goal x (m) put in place of a policy's own
POLICY_SCALES = (0.75, 1.25, 1.5, 1.75)  # --policy --scales: factors on the policy goal's horizontal displacement


def outcome(results, reward) -> dict:
    """Mean reward, both predicates and the mean displacement of the task's last object (the moved one)."""
    from concept2robot.tasks.predicates import displacement

    r = reward.score([q.record for q in results])
    moved = np.mean([displacement(q.record, q.record.object_names[-1]) for q in results], axis=0)
    return {"reward": round(float(r.mean()), 4), "success": float(np.mean([q.success for q in results])),
            "reference_success": float(np.mean([bool(q.record.extras.get("reference_success")) for q in results])),
            "moved": [round(float(v), 3) for v in moved]}


def reference_rows(pool, task: int, seeds: list[int], reward, variants: dict) -> dict:
    """The task's reference goal on each scene, changed by each of ``variants`` (label -> a function that
    edits the (N, 350) goal-only actions in place), run and scored: label -> :func:`outcome`."""
    from concept2robot.envs.pool import Job
    from concept2robot.trajectory import TrajectoryModel

    rows = {}
    for label, change in variants.items():
        actions = np.zeros((len(seeds), TrajectoryModel(goal_only=True).action_dim), np.float32)
        actions[:, :7] = REFERENCE_GOALS[task]
        change(actions)
        rows[label] = outcome(pool.run([Job(task, s, a, keep_frames=True) for s, a in zip(seeds, actions)]), reward)
    return rows


def shifted_along_x(dx: float):
    """A change of the reference goals: their x moved by ``dx`` m (towards the camera for dx > 0)."""
    def change(actions: np.ndarray) -> None:
        actions[:, 0] += dx
    return change


def scaled(k: float):
    """A change of the reference goals: their displacement (xyz) times ``k``."""
    def change(actions: np.ndarray) -> None:
        actions[:, :3] *= k
    return change


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--classifier", nargs="+", default=["builtin"],
                    help="one checkpoint, or several: an ensemble (geometric mean), each member scoring the view of "
                         "the camera it was trained on (e.g. builtin SIDE.pt: the front and the side)")
    ap.add_argument("--name", default=None, help="result key (default: the classifier's run directory or 'builtin')")
    ap.add_argument("--tasks", type=int, nargs="+", default=sorted(REFERENCE_GOALS))
    ap.add_argument("--scenes", type=int, default=10, help="held-out test scenes per task and offset")
    ap.add_argument("--policy", default=None, help="a run directory: probe its policy's actions instead")
    ap.add_argument("--checkpoint", choices=["selected", "best", "last"], default="last")
    ap.add_argument("--scales", action="store_true",
                    help="instead of shifting the reference goal along x, scale its displacement by each of SCALES: "
                         "does the reward pay the motion's length (42's predicate needs 10 cm closer, and the box "
                         "left in place)? Keyed 'scale:<task>'. With --policy: scale the policy goal's horizontal "
                         "displacement by each of POLICY_SCALES instead")
    ap.add_argument("--noise", type=float, default=None, metavar="SIGMA",
                    help="with --policy --scales: also run each scaled action with the learner's own exploration "
                         "noise at SIGMA (a fraction of each dimension's half range, as the schedule's sigma) added "
                         "to its forces only, to its goal's other dimensions (all but x, y), and to all of it; the "
                         "same draws at every scale. Does exploration hide the length signal from the critic?")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "depth_probe.json"))
    args = ap.parse_args()

    from tqdm import tqdm

    from concept2robot.envs.pool import EpisodePool
    from concept2robot.learn.single_task import EVAL_SEED_BASE
    from concept2robot.rewards.reward import make_reward, reward_views
    name = args.name or classifier_key(args.classifier)
    reward = make_reward("video", ckpt=args.classifier)
    args.views = reward_views(reward)
    seeds = [EVAL_SEED_BASE + i for i in range(args.scenes)]
    out = Path(args.out)
    result = json.loads(out.read_text()) if out.exists() else {}
    if args.policy:
        probe_policy(args, name, reward, seeds, result, out)
        return
    command = (f"python benchmarks/depth_probe.py --classifier {' '.join(args.classifier)} --tasks {' '.join(map(str, args.tasks))} "
               f"--scenes {args.scenes}" + (" --scales" if args.scales else ""))
    if args.scales:
        probe_scales(args, name, reward, seeds, result, out, command)
        return
    bar = tqdm(total=len(args.tasks), unit="task", desc=f"depth probe ({name})")
    shifts = {f"{dx:+.1f}": shifted_along_x(dx) for dx in OFFSETS}
    with EpisodePool(workers=args.workers, render_every=3, robot_look="robot", goal_only=True, views=args.views) as pool:
        for task in args.tasks:
            t0 = time.perf_counter()
            rows = reference_rows(pool, task, seeds, reward, shifts)
            bar.update(1)
            best = max(rows, key=lambda k: rows[k]["reward"])
            entry = {"offsets": rows, "best_offset": float(best),
                     "bias_towards_camera": round(rows["+0.1"]["reward"] - rows["+0.0"]["reward"], 4),
                     "scenes": len(seeds), "seconds": round(time.perf_counter() - t0, 1), "command": command}
            result.setdefault(name, {})[str(task)] = entry
            out.write_text(json.dumps(result, indent=1))
            bar.write(f"{name} task {task}: reward by offset " +
                      ", ".join(f"{k}: {v['reward']:.3f}" for k, v in rows.items()) +
                      f"; best {best}, bias towards the camera {entry['bias_towards_camera']:+.3f}")
    bar.close()


def probe_scales(args, name: str, reward, seeds: list[int], result: dict, out: Path, command: str) -> None:
    """Each task's reference goal with its displacement (xyz) scaled by each of SCALES."""
    from concept2robot.envs.pool import EpisodePool

    scales = {f"x{k:g}": scaled(k) for k in SCALES}
    with EpisodePool(workers=args.workers, render_every=3, robot_look="robot", goal_only=True, views=args.views) as pool:
        for task in args.tasks:
            t0 = time.perf_counter()
            rows = reference_rows(pool, task, seeds, reward, scales)
            best = max(rows, key=lambda key: rows[key]["reward"])
            entry = {"scales": rows, "best_scale": best, "scenes": len(seeds),
                     "seconds": round(time.perf_counter() - t0, 1), "command": command}
            result.setdefault(name, {})[f"scale:{task}"] = entry
            out.write_text(json.dumps(result, indent=1))
            print(f"{name} task {task}: reward [success] by scale of the reference goal " +
                  ", ".join(f"{key}: {v['reward']:.3f} [{v['success']:.2f}]" for key, v in rows.items()) + f"; best {best}",
                  flush=True)


def probe_policy(args, name: str, reward, seeds: list[int], result: dict, out: Path) -> None:
    """The policy's own actions, then the same with the goal's x replaced by each of POLICY_X (or, with
    --scales, its horizontal displacement scaled by each of POLICY_SCALES)."""
    from concept2robot.envs.pool import EpisodePool, Job
    from concept2robot.learn.single_task import InitialScenes, load_policy
    from concept2robot.trajectory import DOF, GOAL_BOUNDS

    if args.noise is not None and not args.scales:
        raise SystemExit("--noise goes with --policy --scales")
    learner, ckpt = load_policy(args.policy, args.checkpoint)
    task = int(ckpt["task"])
    scenes = InitialScenes(task, ckpt["config"].get("robot_look", "robot"))
    images, instr = scenes.images(seeds), [ckpt["instruction"]] * len(seeds)
    actions = learner.act(images, instr, explore=False, use_cem=True)
    scenes.close()
    t0 = time.perf_counter()
    rows = {}
    with EpisodePool(workers=args.workers, render_every=3, robot_look="robot", goal_only=learner.config.goal_only,
                     views=args.views) as pool:
        noises = {"": None}
        if args.noise is not None:
            learner.rng = np.random.default_rng(0)
            full = learner.noise(len(seeds), args.noise)
            forces_only, goal_other = full.copy(), np.zeros_like(full)
            forces_only[:, :DOF] = 0.0
            goal_other[:, 2:DOF] = full[:, 2:DOF]
            noises.update({"+forces": forces_only, "+goal": goal_other, "+all": full})
        for v in (None, *(POLICY_SCALES if args.scales else POLICY_X)):
            for suffix, offset in noises.items():
                a = actions.copy()
                if v is not None and args.scales:  # kept inside the action space's goal bounds
                    a[:, :2] = np.clip(a[:, :2] * v, -GOAL_BOUNDS[:2], GOAL_BOUNDS[:2])
                elif v is not None:
                    a[:, 0] = v
                if offset is not None:
                    a = learner._clip(a + offset)
                key = ("own" if v is None else (f"x{v:g}" if args.scales else f"{v:+.1f}")) + suffix
                rows[key] = outcome(pool.run([Job(task, s, q, keep_frames=True) for s, q in zip(seeds, a)]), reward)
                # what the learner believes of the same action: the heads' mean Q minus the action cost (what the
                # actor and CEM climb, without the pessimism), on the forces stage's reward scale
                rows[key]["critic"] = round(float(np.mean(learner.objective_values(images, instr, a, pessimism=0.0))), 4)
    best = max(rows, key=lambda k: rows[k]["reward"])
    meets = [k for k in rows if k != "own" and "+" not in k and rows[k]["success"] >= 0.8]
    entry = {"task": task, "goal": [round(float(v), 3) for v in np.mean(actions[:, :7], 0)], "rows": rows,
             "best": best, "best_meeting_predicate": max(meets, key=lambda k: rows[k]["reward"]) if meets else None,
             "scenes": len(seeds), "seconds": round(time.perf_counter() - t0, 1),
             "command": f"python benchmarks/depth_probe.py --classifier {' '.join(args.classifier)} --policy {args.policy} "
                        f"--checkpoint {args.checkpoint} --scenes {args.scenes}" + (" --scales" if args.scales else "")
                        + (f" --noise {args.noise:g}" if args.noise is not None else "")}
    if args.noise is not None:
        entry["noise_sigma"] = args.noise
    kind = "policy_scale_noise" if args.noise is not None else ("policy_scale" if args.scales else "policy")
    result.setdefault(name, {})[f"{kind}:{Path(args.policy).name}:{args.checkpoint}"] = entry
    out.write_text(json.dumps(result, indent=1))
    print(f"{name} {Path(args.policy).name} ({args.checkpoint}, goal x {entry['goal'][0]:+.2f}): " +
          ", ".join(f"{k}: {v['reward']:.3f} ({v['success']:.2f}; critic {v['critic']:.3f})" for k, v in rows.items()) +
          f"; best {best}")


if __name__ == "__main__":
    main()
