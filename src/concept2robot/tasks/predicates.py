"""Building blocks of success predicates, all read off an EpisodeRecord (evaluation only)."""
from __future__ import annotations

import numpy as np

from ..sim.record import EpisodeRecord


def displacement(rec: EpisodeRecord, name: str) -> np.ndarray:
    p = rec.positions(name)
    return p[-1] - p[0]


def along(rec: EpisodeRecord, name: str, direction) -> float:
    """Displacement of the object along a unit direction (m)."""
    return float(displacement(rec, name) @ np.asarray(direction, float))


def in_cone(vec: np.ndarray, direction, cos_min: float = 0.85) -> bool:
    """Whether ``vec`` points within acos(cos_min) (about 32 deg by default) of ``direction``."""
    d = np.asarray(direction, float)
    n, nd = np.linalg.norm(vec), np.linalg.norm(d)
    return bool(n > 1e-9 and nd > 1e-9 and (vec @ d) / (n * nd) >= cos_min)


def held_at_end(rec: EpisodeRecord, name: str) -> bool:
    return bool(rec.held[-1, rec.index(name)])


def held_throughout(rec: EpisodeRecord, name: str) -> bool:
    return bool(rec.held[:, rec.index(name)].all())


def ever_held(rec: EpisodeRecord, name: str) -> bool:
    return bool(rec.held[:, rec.index(name)].any())


def contact_steps(rec: EpisodeRecord, name: str) -> int:
    return int(rec.contact[1:, rec.index(name)].sum())


def touched(rec: EpisodeRecord, name: str) -> bool:
    return contact_steps(rec, name) > 0


def resting(rec: EpisodeRecord, name: str, rest_z: float, tol: float = 0.012) -> bool:
    """At the end the object sits at its resting height (on the table, upright) and is still."""
    p = rec.positions(name)
    return bool(abs(p[-1, 2] - rest_z) < tol and np.linalg.norm(p[-1] - p[-2]) < 0.004)


def upright(rec: EpisodeRecord, name: str, cos_min: float = 0.95) -> bool:
    """The object's z axis still points up at the end (it did not tip over)."""
    x, y, z, w = rec.object_poses[-1, rec.index(name), 3:]
    return bool(1 - 2 * (x * x + y * y) >= cos_min)


def max_height_gain(rec: EpisodeRecord, name: str) -> float:
    p = rec.positions(name)
    return float(p[:, 2].max() - p[0, 2])


def path_length(rec: EpisodeRecord, name: str) -> float:
    p = rec.positions(name)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def min_hand_distance(rec: EpisodeRecord, point: np.ndarray) -> float:
    return float(np.linalg.norm(rec.ee_positions - np.asarray(point), axis=1).min())


def hand_retreated(rec: EpisodeRecord, name: str, margin: float = 0.03) -> bool:
    """At the end the hand is farther from the object than at its closest approach, by ``margin``."""
    obj = rec.positions(name)
    d = np.linalg.norm(rec.ee_positions - obj, axis=1)
    return bool(d[-1] - d.min() >= margin)
