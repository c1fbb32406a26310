"""The task registry: every TaskSpec of the suite, looked up by Sth-Sth id or exact label template.

Family modules under ``concept2robot.tasks.families`` each export ``TASKS``; this module gathers
them, checks each template against the shipped Something-Something v2 label file, and registers a
gymnasium id per task (``concept2robot/Task93-v0``).
"""
from __future__ import annotations

import difflib
import importlib
import json
from functools import lru_cache
from importlib import resources

from .spec import TaskSpec

FAMILY_MODULES = ["tabletop", "relations", "pushing", "containers", "articulated", "dynamic", "handling"]


@lru_cache(maxsize=1)
def sthsth_labels() -> dict[str, int]:
    """Template -> class id (0..173) of the Something-Something v2 label file shipped with the package."""
    text = resources.files("concept2robot.data").joinpath("something-something-v2-labels.json").read_text()
    return {k: int(v) for k, v in json.loads(text).items()}


@lru_cache(maxsize=1)
def _tasks() -> dict[int, TaskSpec]:
    labels = sthsth_labels()
    by_id: dict[int, TaskSpec] = {}
    for name in FAMILY_MODULES:
        module = importlib.import_module(f"concept2robot.tasks.families.{name}")
        for spec in module.TASKS:
            if spec.id in by_id:
                raise RuntimeError(f"task id {spec.id} defined twice ({name})")
            if labels.get(spec.template) != spec.id:
                raise RuntimeError(f"task {spec.id}: template {spec.template!r} is not label {spec.id} of Sth-Sth v2")
            by_id[spec.id] = spec
    return dict(sorted(by_id.items()))


def all_tasks() -> list[TaskSpec]:
    return list(_tasks().values())


def task_ids() -> list[int]:
    return list(_tasks())


def get_task(key: int | str) -> TaskSpec:
    """A task by id (93, "93", "Task93") or by its exact template; unknown keys list close matches."""
    tasks = _tasks()
    if isinstance(key, str):
        k = key.strip()
        if k.lower().startswith("task"):
            k = k[4:]
        if k.isdigit():
            key = int(k)
        else:
            for spec in tasks.values():
                if spec.template == k:
                    return spec
            close = difflib.get_close_matches(k, [s.template for s in tasks.values()], n=3, cutoff=0.4)
            hint = f"; close matches: {close}" if close else ""
            raise KeyError(f"unknown task label {key!r}{hint}. `c2r tasks list` shows all tasks")
    if key in tasks:
        return tasks[key]
    near = sorted(tasks, key=lambda i: abs(i - int(key)))[:3]
    labels = {v: k for k, v in sthsth_labels().items()}
    extra = f" (Sth-Sth label {key} is {labels[key]!r}, which has no simulated task yet)" if key in labels else ""
    raise KeyError(f"unknown task id {key}{extra}; nearest ids: {near}. `c2r tasks list` shows all tasks")
