"""Parallel episode execution: a pool of worker processes, each with its own physics client.

A job names a task, a seed and an action (an array, or "oracle" / "random"); each worker keeps one
World and one TaskInstance per task, so a job costs a reset and an episode. Results depend only
on (task, seed, action), never on which worker ran them or in which order.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..sim.record import EpisodeRecord


@dataclass(frozen=True)
class Job:
    task: int
    seed: int
    action: np.ndarray | str  # an action, "oracle", "random", or "oracle:ID" (another task's oracle)
    judge: tuple[int, ...] = ()  # extra tasks whose success predicate is evaluated on the episode
    keep_frames: bool = True


@dataclass
class Result:
    job: Job
    record: EpisodeRecord
    success: bool
    judged: dict[int, bool] = field(default_factory=dict)
    initial_image: np.ndarray | None = None
    cpu_seconds: float = 0.0  # processor time the job took in the process that ran it


_WORKER: dict = {}


def _init_worker(render_every: int, controller: str, goal_only: bool, robot_look: str = "robot",
                 views: tuple[str, ...] = ()) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from ..sim.world import SimConfig, World
    from ..trajectory import TrajectoryModel

    _WORKER.clear()
    _WORKER["world"] = World(SimConfig(controller=controller, robot_look=robot_look, views=tuple(views)))
    _WORKER["model"] = TrajectoryModel(goal_only=goal_only)
    _WORKER["render_every"] = render_every
    _WORKER["tasks"] = {}


def _instance(task_id: int):
    from ..tasks.registry import get_task
    from ..tasks.runtime import TaskInstance

    tasks = _WORKER["tasks"]
    if task_id not in tasks:
        tasks[task_id] = TaskInstance(get_task(task_id), _WORKER["world"], _WORKER["model"],
                                      render_every=_WORKER["render_every"])
    return tasks[task_id]


def random_action(task_id: int, seed: int, model) -> np.ndarray:
    """Uniform random action in the action space; its own stream per (task, seed)."""
    low, high = model.action_low_high()
    rng = np.random.default_rng([task_id, seed, 7919])
    return rng.uniform(low, high)


def _run_job(job: Job) -> Result:
    from ..tasks.registry import get_task

    t_cpu0 = time.process_time()
    if isinstance(job.action, str) and job.action.startswith("oracle:"):
        source = int(job.action.split(":")[1])
        src = _instance(source)
        action = src.oracle(src.reset(job.seed))
    else:
        action = job.action
    inst = _instance(job.task)
    scene = inst.reset(job.seed)
    image = inst.render()
    if isinstance(action, str):
        if action == "oracle":
            action = inst.oracle(scene)
        elif action == "random":
            action = random_action(job.task, job.seed, inst.model)
        else:
            raise ValueError(f"unknown action {action!r}; use an array, 'oracle', 'random' or 'oracle:ID'")
    record = inst.run(action)
    judged = {}
    for other in job.judge:
        spec = get_task(other)
        judged[other] = (not record.failed) and bool(spec.success(record, scene))
    if not job.keep_frames:
        record.frames = record.frames[:0]
        record.views = {name: v[:0] for name, v in record.views.items()}
    return Result(job, record, bool(record.extras["success"]), judged, image, time.process_time() - t_cpu0)


class EpisodePool:
    """Run jobs in ``workers`` processes (0 or 1: in this process). Use as a context manager.

    ``views``: other cameras (``sim.world.CAMERAS`` names) that film each episode too, into
    ``record.views`` (for a reward that reads them)."""

    def __init__(self, workers: int = 1, render_every: int = 1, controller: str = "osc", goal_only: bool = False,
                 robot_look: str = "robot", views: tuple[str, ...] = ()):
        self.workers = max(1, int(workers))
        self._args = (render_every, controller, goal_only, robot_look, tuple(views))
        self._pool = None
        # processor seconds the worker processes spent on jobs (0 in-process: the caller's own
        # process_time counts those), so that a run's CPU figure holds when runs share the machine
        self.worker_cpu_seconds = 0.0
        if self.workers > 1:
            ctx = mp.get_context("spawn")
            self._pool = ctx.Pool(self.workers, initializer=_init_worker, initargs=self._args)
        else:
            _init_worker(*self._args)

    def map(self, jobs: list[Job], chunksize: int = 1):
        """Results in job order; an iterator, so a caller can show progress as they arrive."""
        if self._pool is None:
            for job in jobs:
                yield _run_job(job)
        else:
            for result in self._pool.imap(_run_job, jobs, chunksize=chunksize):
                self.worker_cpu_seconds += result.cpu_seconds
                yield result

    def run(self, jobs: list[Job]) -> list[Result]:
        return list(self.map(jobs))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
