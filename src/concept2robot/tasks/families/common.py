"""Helpers shared by the task families beyond the first table-top set: box relations, releases,
tilts, and probes that record object-object contacts or joint positions into the episode record."""
from __future__ import annotations

import numpy as np
import pybullet as pb

from ...sim.record import EpisodeRecord
from ...sim.world import TABLE_TOP_Z
from ..spec import Scene


def release_step(r: EpisodeRecord, name: str) -> int | None:
    """First step at which an object held at the start is no longer held (None: never let go)."""
    held = r.held[:, r.index(name)]
    if not held[0]:
        return None
    free = np.flatnonzero(~held)
    return int(free[0]) if len(free) else None


def bottom_at_release(r: EpisodeRecord, s: Scene, name: str) -> float:
    """Height of the object's bottom (upright) at the last held step; +inf when it was never released."""
    k = release_step(r, name)
    if k is None:
        return float("inf")
    return float(r.positions(name)[k - 1, 2] - s.specs[name].half_height())


def still(r: EpisodeRecord, name: str, tol: float = 0.004) -> bool:
    p = r.positions(name)
    return bool(np.linalg.norm(p[-1] - p[-2]) < tol)


def up_cos(r: EpisodeRecord, name: str, k: int = -1) -> float:
    """Cosine between the object's z axis and world up at step k."""
    x, y = r.object_poses[k, r.index(name), 3:5]
    return float(1 - 2 * (x * x + y * y))


def up_cos_all(r: EpisodeRecord, name: str) -> np.ndarray:
    q = r.object_poses[:, r.index(name), 3:]
    return 1 - 2 * (q[:, 0] ** 2 + q[:, 1] ** 2)


def on_table(r: EpisodeRecord, s: Scene, name: str, tol: float = 0.012) -> bool:
    """Resting upright on the table at the end."""
    z = r.positions(name)[-1, 2]
    return bool(abs(z - (TABLE_TOP_Z + s.specs[name].half_height())) < tol and still(r, name))


def top_z(s: Scene, name: str, r: EpisodeRecord | None = None, k: int = -1) -> float:
    z = r.positions(name)[k, 2] if r is not None else s.pos(name)[2]
    return float(z + s.specs[name].half_height())


def gaps(a: np.ndarray, ha: np.ndarray, b: np.ndarray, hb: np.ndarray) -> np.ndarray:
    """Per-axis gap between two axis-aligned boxes (negative: they overlap along that axis)."""
    return np.abs(a - b) - (ha + hb)


def on_top_of(r: EpisodeRecord, s: Scene, name: str, support: str, tol: float = 0.012) -> bool:
    """At the end ``name`` rests upright on the top face of ``support``, its centre over the support."""
    a, b = r.positions(name)[-1], r.positions(support)[-1]
    ha, hb = s.half(name), s.half(support)
    return bool(np.all(np.abs(a[:2] - b[:2]) < hb[:2]) and abs(a[2] - (b[2] + hb[2] + ha[2])) < tol
                and still(r, name))


def moved(r: EpisodeRecord, name: str) -> float:
    p = r.positions(name)
    return float(np.linalg.norm(p[-1] - p[0]))


def max_speed(r: EpisodeRecord, name: str, dt: float) -> np.ndarray:
    """Per-step speed of an object (m/s), shape (T,)."""
    p = r.positions(name)
    return np.linalg.norm(np.diff(p, axis=0), axis=1) / dt


def contact_probe(pairs: tuple[tuple[str, str], ...]):
    """A probe recording whether each pair of objects touches: extras['touch:a:b'] (T + 1,) of 0/1."""

    def probe(world) -> dict:
        out = {}
        for a, b in pairs:
            hit = pb.getContactPoints(world.objects[a], world.objects[b], physicsClientId=world.client)
            out[f"touch:{a}:{b}"] = 1.0 if hit else 0.0
        return out

    return probe


def joint_probe(name: str):
    """A probe recording an articulated object's joint positions: extras['joints:name'] (T + 1, n)."""

    def probe(world) -> dict:
        return {f"joints:{name}": world.joint_positions(name)}

    return probe


def combine(*probes):
    def probe(world) -> dict:
        out = {}
        for p in probes:
            out.update(p(world))
        return out

    return probe


def touch_steps(r: EpisodeRecord, a: str, b: str) -> int:
    return int(np.asarray(r.extras[f"touch:{a}:{b}"])[1:].sum())


def segment_hits_box(p0: np.ndarray, p1: np.ndarray, centre: np.ndarray, quat: np.ndarray, half: np.ndarray) -> bool:
    """Whether the segment p0-p1 passes through an oriented box (slab test in the box frame)."""
    m = np.array(pb.getMatrixFromQuaternion(list(quat))).reshape(3, 3)
    a, b = m.T @ (np.asarray(p0) - centre), m.T @ (np.asarray(p1) - centre)
    d = b - a
    t0, t1 = 0.0, 1.0
    for i in range(3):
        if abs(d[i]) < 1e-12:
            if abs(a[i]) > half[i]:
                return False
            continue
        u, v = (-half[i] - a[i]) / d[i], (half[i] - a[i]) / d[i]
        if u > v:
            u, v = v, u
        t0, t1 = max(t0, u), min(t1, v)
        if t0 > t1:
            return False
    return True
