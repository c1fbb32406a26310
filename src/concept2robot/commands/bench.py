"""`c2r bench env`: episode throughput, its breakdown, the reference-style episode, tracking error."""
from __future__ import annotations

import json
import math
import time

import numpy as np


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks")
    bsub = p.add_subparsers(dest="bench_command", metavar="SUBCOMMAND")
    e = bsub.add_parser("env", help="episodes per second and the time split per episode")
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--workers", type=int, default=1)
    e.add_argument("--task", type=int, default=93, help="task whose oracle actions are executed")
    e.add_argument("--render-every", type=int, default=1, help="1: initial frame + one per step (50 frames)")
    e.add_argument("--reference-episodes", type=int, default=3)
    e.add_argument("--json", action="store_true")
    e.add_argument("--out", default=None, help="also write the JSON result here")
    e.set_defaults(func=cmd_env)
    p.set_defaults(func=lambda a: (p.print_help(), 0)[1])


def run_episodes(task: int, episodes: int, workers: int, render_every: int, robot_look: str = "robot") -> dict:
    from ..envs.pool import EpisodePool, Job

    jobs = [Job(task, 1000 + i, "oracle", keep_frames=False) for i in range(episodes)]
    with EpisodePool(workers=workers, render_every=render_every, robot_look=robot_look) as pool:
        pool.run(jobs[: max(workers, 1)])  # warm up: worker start, scene build
        t0 = time.perf_counter()
        results = pool.run(jobs)
        wall = time.perf_counter() - t0
    parts = {k: float(np.mean([r.record.extras["timing_ms"][k] for r in results]))
             for k in ("physics", "control", "render", "other")}
    # reset + bookkeeping outside the executor counts as "other"
    per_episode_ms = 1000 * wall * workers / episodes
    parts["other"] += max(0.0, per_episode_ms - sum(parts.values()))
    return {"episodes": episodes, "workers": workers, "wall_s": wall, "episodes_per_s": episodes / wall,
            "ms_per_episode": 1000 * wall / episodes, "breakdown_ms": parts,
            "frames_per_episode": int(len(results[0].record.frame_steps)) if results else 0,
            "success_rate": float(np.mean([r.success for r in results]))}


def reference_style_episode(n: int = 3) -> dict:
    """What an episode cost in the reference: full-mesh Panda, a reset that drives the arm into
    place for ~300 physics steps, 49 control steps, and 50 TinyRenderer frames at 160x120."""
    import pybullet as pb
    import pybullet_data

    from ..sim.world import REFERENCE_CAMERA

    c = pb.connect(pb.DIRECT)
    try:
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.loadURDF("plane.urdf", physicsClientId=c)
        pb.loadURDF("table/table.urdf", [0.6, 0, -0.63], physicsClientId=c)
        robot = pb.loadURDF("franka_panda/panda.urdf", useFixedBase=True, physicsClientId=c)
        cube = pb.loadURDF("cube_small.urdf", [0.55, 0.0, 0.03], physicsClientId=c)
        cam = REFERENCE_CAMERA
        view = pb.computeViewMatrix(cam.eye, cam.target, [0, 0, 1], physicsClientId=c)
        proj = pb.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, 0.01, 5, physicsClientId=c)
        rest = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]
        times = {"reset": 0.0, "steps": 0.0, "render": 0.0}
        for _ in range(n):
            t0 = time.perf_counter()
            for j in range(7):
                pb.resetJointState(robot, j, 0.0, physicsClientId=c)
            pb.resetBasePositionAndOrientation(cube, [0.55, 0.0, 0.03], [0, 0, 0, 1], physicsClientId=c)
            pb.setJointMotorControlArray(robot, list(range(7)), pb.POSITION_CONTROL, targetPositions=rest,
                                         physicsClientId=c)
            for _ in range(300):
                pb.stepSimulation(physicsClientId=c)
            t1 = time.perf_counter()
            times["reset"] += t1 - t0
            for k in range(50):
                if k:
                    target = [0.5, 0.1 * math.sin(k / 8), 0.2]
                    q = pb.calculateInverseKinematics(robot, 11, target, physicsClientId=c)
                    pb.setJointMotorControlArray(robot, list(range(7)), pb.POSITION_CONTROL,
                                                 targetPositions=list(q[:7]), physicsClientId=c)
                    t2 = time.perf_counter()
                    pb.stepSimulation(physicsClientId=c)
                    times["steps"] += time.perf_counter() - t2
                t3 = time.perf_counter()
                pb.getCameraImage(cam.width, cam.height, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=c)
                times["render"] += time.perf_counter() - t3
        total = sum(times.values()) / n
        return {"s_per_episode": total, "breakdown_s": {k: v / n for k, v in times.items()},
                "episodes_per_s": 1.0 / total}
    finally:
        pb.disconnect(c)


def tracking_error(controller: str, seconds: float = 3.0, radius: float = 0.05) -> dict:
    """Mean / max distance between the hand and a 10 cm circle traced in ``seconds`` at 240 Hz."""
    from ..sim.control import make_controller
    from ..sim.geometry import down_quat, quat_to_matrix
    from ..sim.world import PHYSICS_HZ, SimConfig, World

    w = World(SimConfig(controller=controller))
    try:
        center = np.array([0.5, 0.0, 0.25])
        w.place_gripper(center + [radius, 0, 0])
        ctrl = make_controller(w, controller)
        rot = quat_to_matrix(down_quat(0.0))
        n = int(seconds * PHYSICS_HZ)
        errs = []
        t0 = time.perf_counter()
        for i in range(1, n + 1):
            ph = 2 * math.pi * i / n
            target = center + radius * np.array([math.cos(ph), math.sin(ph), 0.0])
            vel = radius * 2 * math.pi / seconds * np.array([-math.sin(ph), math.cos(ph), 0.0])
            ctrl.apply(target, rot, vel)
            w.step()
            errs.append(np.linalg.norm(w.ee_state()[0] - target))
        us = 1e6 * (time.perf_counter() - t0) / n
        return {"controller": controller, "mean_mm": 1000 * float(np.mean(errs)), "max_mm": 1000 * float(np.max(errs)),
                "us_per_physics_step": us}
    finally:
        w.close()


def cmd_env(args) -> int:
    ours = run_episodes(args.task, args.episodes, args.workers, args.render_every)
    ref = reference_style_episode(args.reference_episodes)
    result = {
        "task": args.task, "workers": args.workers, "render_every": args.render_every,
        "episodes_per_s": ours["episodes_per_s"], "ms_per_episode": ours["ms_per_episode"],
        "breakdown_ms": ours["breakdown_ms"], "frames_per_episode": ours["frames_per_episode"],
        "reference_episodes_per_s": ref["episodes_per_s"], "reference_breakdown_s": ref["breakdown_s"],
        "speedup": ours["episodes_per_s"] / ref["episodes_per_s"],
        "tracking": [tracking_error("osc"), tracking_error("ik")],
        "oracle_success": ours["success_rate"],
    }
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(result, fh, indent=1)
    if args.json:
        print(json.dumps(result))
    else:
        b = result["breakdown_ms"]
        print(f"ours: {result['episodes_per_s']:.2f} episodes/s with {args.workers} worker(s), "
              f"{result['frames_per_episode']} frames each; per episode: physics {b['physics']:.0f} ms, "
              f"control {b['control']:.0f} ms, rendering {b['render']:.0f} ms, rest {b['other']:.0f} ms")
        rb = ref["breakdown_s"]
        print(f"reference-style: {ref['episodes_per_s']:.2f} episodes/s (reset {rb['reset']:.2f} s, "
              f"50 frames {rb['render']:.2f} s, 49 steps {rb['steps']:.2f} s)")
        print(f"speed-up: {result['speedup']:.1f}x")
        for t in result["tracking"]:
            print(f"tracking ({t['controller']}): 10 cm circle in 3 s, mean {t['mean_mm']:.2f} mm, "
                  f"max {t['max_mm']:.2f} mm, {t['us_per_physics_step']:.0f} us per physics step")
    return 0
