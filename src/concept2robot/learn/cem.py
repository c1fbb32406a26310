"""Cross-entropy method over the action, scored by the critic (paper: used at train and test time).

Initialised at the actor's action (so CEM refines the policy rather than searching from scratch), it
samples M candidates from a diagonal Gaussian, clips them into the bounds, keeps the N best by score,
refits mean and std to those elites, and repeats. The actor's own action is always one of the
candidates of the first round, so the returned action never scores worse than it.

Defaults: 64 samples, 6 elites, 4 iterations (paper: 4 iterations; the reference's unused CEM had
100 samples / 10 elites / sigma 0.1); the initial sigma is 0.1 of each dimension's half range, a local
refinement around the actor (exploration noise is added separately by the learner).

With ``basis`` (A x P, e.g. ``TrajectoryModel.smooth_basis``), CEM searches P offset coefficients z
instead of the A numbers: candidate = clip(init + basis z). Smooth force detours are then reachable in
4 iterations, which 343 independent per-step perturbations are not.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

ScoreFn = Callable[[np.ndarray], np.ndarray]


def cem_search(
    score_fn: ScoreFn,
    init_action: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    samples: int = 64,
    elites: int = 6,
    iterations: int = 4,
    init_sigma: float = 0.1,
    min_sigma: float = 1e-3,
    rng: np.random.Generator | None = None,
    basis: np.ndarray | None = None,
    pick: str = "best",
) -> tuple[np.ndarray, np.ndarray | float]:
    """Maximise ``score_fn`` starting from ``init_action``; returns (best action, its score).

    ``init_action`` is ``(A,)`` for one context or ``(B, A)`` for B contexts searched together.
    ``score_fn`` gets all candidates at once, shape ``(M, A)`` or ``(B, M, A)``, and returns scores of
    shape ``(M,)`` or ``(B, M)`` (higher is better; non-finite scores count as -inf). ``init_sigma`` and
    ``min_sigma`` are fractions of the half range ``(high - low) / 2`` per dimension (with ``basis``:
    the std of the coefficients, whose columns carry their own scale).
    ``pick``: ``best`` returns the best-scoring candidate seen (never worse than the actor's action by
    the score); ``mean`` returns the final elite mean, which averages over the elites rather than
    trusting the single candidate whose score a noisy critic over-estimated most (the winner's curse).
    Returns ``(A,)`` and a float, or ``(B, A)`` and ``(B,)``.
    """
    if pick not in ("best", "mean"):
        raise ValueError(f"unknown CEM pick {pick!r}; use best or mean")
    if samples < 2 or not 1 <= elites <= samples or iterations < 1:
        raise ValueError(f"need samples >= 2, 1 <= elites <= samples, iterations >= 1; got {samples}, {elites}, {iterations}")
    rng = rng if rng is not None else np.random.default_rng()
    init = np.asarray(init_action, dtype=np.float64)
    single = init.ndim == 1
    if single:
        init = init[None]
    if init.ndim != 2:
        raise ValueError(f"init_action must be (A,) or (B, A); got shape {init.shape}")
    if not np.isfinite(init).all():
        raise ValueError("init_action contains NaN or inf")
    B, A = init.shape
    low = np.broadcast_to(np.asarray(low, np.float64), (A,))
    high = np.broadcast_to(np.asarray(high, np.float64), (A,))
    start = np.clip(init, low, high)
    if basis is not None:
        basis = np.asarray(basis, np.float64)
        if basis.ndim != 2 or basis.shape[0] != A:
            raise ValueError(f"basis must be (A={A}, P); got shape {basis.shape}")
        P = basis.shape[1]
        mean = np.zeros((B, P))
        std = np.full((B, P), float(init_sigma))
        floor = np.full(P, float(min_sigma))

        def to_actions(z: np.ndarray) -> np.ndarray:
            return np.clip(start[:, None, :] + z @ basis.T, low, high)
    else:
        half = (high - low) / 2.0
        floor = min_sigma * half
        mean = start.copy()
        std = np.broadcast_to(init_sigma * half, (B, A)).copy()

        def to_actions(z: np.ndarray) -> np.ndarray:
            return np.clip(z, low, high)

    best_a = start.copy()
    best_s = np.full(B, -np.inf)

    def score(cands: np.ndarray) -> np.ndarray:
        s = np.asarray(score_fn(cands[0] if single else cands), dtype=np.float64)
        s = s.reshape(B, -1)
        if s.shape[1] != cands.shape[1]:
            raise ValueError(f"score_fn returned {s.size} scores for {B * cands.shape[1]} candidates")
        return np.where(np.isfinite(s), s, -np.inf)

    rows = np.arange(B)[:, None]
    for it in range(iterations):
        z = mean[:, None, :] + std[:, None, :] * rng.standard_normal((B, samples, mean.shape[1]))
        if it == 0:
            z[:, 0] = mean  # the actor's action competes too
        cands = to_actions(z)
        if basis is None:
            z = cands  # refit to what was scored
        s = score(cands)
        order = np.argsort(-s, axis=1)[:, :elites]
        top = s[rows, order[:, :1]][:, 0]
        better = top > best_s
        best_s = np.where(better, top, best_s)
        best_a[better] = cands[np.arange(B), order[:, 0]][better]
        elite = z[rows, order]  # (B, N, dim)
        mean = elite.mean(axis=1)
        std = np.maximum(elite.std(axis=1), floor)

    if pick == "mean":
        best_a = to_actions(mean[:, None, :])[:, 0]
        best_s = score(best_a[:, None, :])[:, 0]
    if single:
        return best_a[0], float(best_s[0])
    return best_a, best_s
