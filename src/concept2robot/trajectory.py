"""The spring-damper trajectory model of Concept2Robot (Eq. 1).

    y'' = kp (g - y) - kd y' + f(t),   integrated with semi-implicit Euler over T steps, dt = 1/T.

y is 7-D: end-effector position (m), axis-angle orientation (rad), gripper opening (0 closed .. 1 open),
all relative to the start pose; g is the goal delta. The action that a policy outputs is
``[goal delta (7), forces (T x 7)]`` flattened to ``7 + 7 T`` numbers (350 for T = 49).

Bounds (the action space): goal delta within +-GOAL_BOUNDS, the force at step t within
+-envelope[t] where the envelope decays linearly from T at t = 0 to 0 at t = T (reference values).
``validate_action`` rejects a wrong shape, NaN or inf with a ValueError and clips the rest.

Three views of the same model live here, and only here:
- ``rollout``: numpy, for execution;
- ``rollout_torch``: batched and differentiable w.r.t. goal and forces (imitation loss, Eq. 2);
- ``forces_for_path``: the inverse, the forces that make the system follow a given path exactly.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DOF = 7
GOAL_BOUNDS = np.array([0.5, 0.5, 0.5, 0.1, 0.1, 0.1, 1.0])


@dataclass(frozen=True)
class TrajectoryModel:
    """Parameters of Eq. 1; the defaults are the reference's (critically damped, kp = kd^2 / 4)."""

    kp: float = 36.0
    kd: float = 12.0
    steps: int = 49
    goal_bounds: np.ndarray = field(default_factory=lambda: GOAL_BOUNDS.copy())
    goal_only: bool = False  # the H1 ablation: forces are forced to zero

    @property
    def dt(self) -> float:
        return 1.0 / self.steps

    @property
    def action_dim(self) -> int:
        return DOF + DOF * self.steps

    def force_envelope(self) -> np.ndarray:
        """Per-step bound on |f|: T at t = 0 decaying linearly to 0 at t = T (shape (T,))."""
        T = self.steps
        return T - np.arange(T, dtype=np.float64)

    def action_low_high(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the flat action, as used by the gymnasium action space."""
        env = np.repeat(self.force_envelope()[:, None], DOF, axis=1)
        high = np.concatenate([self.goal_bounds, env.ravel()]).astype(np.float32)
        return -high, high

    def smooth_basis(self, knots: int) -> np.ndarray:
        """Columns that span goal deltas and smooth force profiles, each at its bound's scale: (A, 7 + 7 K).

        Why: white per-step noise on the 343 force numbers averages out inside the spring-damper and
        hardly bends the path; a few knots per dimension, linearly interpolated over time and scaled by
        the envelope, give exploration and CEM coherent detours (approach from the side, lift then push).
        The first 7 columns are the goal dimensions times their half range; then, per dimension, K hat
        functions over the T steps. ``knots = 0``: only the goal columns.
        """
        T = self.steps
        env = self.force_envelope()
        cols = [np.zeros((self.action_dim, DOF))]
        cols[0][:DOF, :DOF] = np.diag(self.goal_bounds)
        if knots > 0:
            t = np.arange(T, dtype=np.float64)
            if knots == 1:
                hats = np.ones((T, 1))
            else:
                centres = np.linspace(0.0, T - 1.0, knots)
                hats = np.clip(1.0 - np.abs(t[:, None] - centres[None, :]) / ((T - 1.0) / (knots - 1)), 0.0, 1.0)
            forces = np.zeros((self.action_dim, DOF * knots))
            for d in range(DOF):
                forces[DOF + d::DOF, d * knots:(d + 1) * knots] = hats * env[:, None]
            cols.append(forces)
        return np.concatenate(cols, axis=1)

    # --- action packing -------------------------------------------------------------------------
    def split(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat action -> (goal delta (7,), forces (T, 7))."""
        a = np.asarray(action, dtype=np.float64)
        return a[:DOF], a[DOF:].reshape(self.steps, DOF)

    def join(self, goal: np.ndarray, forces: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(goal, np.float64).ravel(), np.asarray(forces, np.float64).ravel()])

    def validate_action(self, action: np.ndarray) -> np.ndarray:
        """Check shape and finiteness (ValueError naming the problem), then clip into the bounds."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.action_dim,):
            if a.size == self.action_dim:
                a = a.reshape(self.action_dim)
            else:
                raise ValueError(
                    f"action has shape {a.shape}; expected ({self.action_dim},) = goal delta (7) + "
                    f"forces ({self.steps} x 7), flattened"
                )
        bad = ~np.isfinite(a)
        if bad.any():
            idx = np.flatnonzero(bad)[:5].tolist()
            raise ValueError(f"action contains NaN or inf at indices {idx}; every entry must be finite")
        low, high = self.action_low_high()
        a = np.clip(a, low, high)
        if self.goal_only:
            a[DOF:] = 0.0
        return a

    # --- forward (numpy) ------------------------------------------------------------------------
    def rollout(self, goal: np.ndarray, forces: np.ndarray | None = None) -> np.ndarray:
        """Integrate from y = 0, y' = 0; returns y_1..y_T, shape (T, 7), relative to the start."""
        T, dt = self.steps, self.dt
        g = np.asarray(goal, dtype=np.float64)
        f = np.zeros((T, DOF)) if forces is None or self.goal_only else np.asarray(forces, np.float64)
        y = np.zeros(DOF)
        v = np.zeros(DOF)
        out = np.empty((T, DOF))
        for t in range(T):
            acc = self.kp * (g - y) - self.kd * v + f[t]
            v = v + acc * dt
            y = y + v * dt
            out[t] = y
        return out

    def rollout_action(self, action: np.ndarray) -> np.ndarray:
        goal, forces = self.split(action)
        return self.rollout(goal, forces)

    def path_response(self) -> tuple[np.ndarray, np.ndarray]:
        """The path is linear in the action, the same in every dimension: y_t = from_goal[t] g +
        sum_s from_forces[t, s] f_s. Returns (from_goal (T,), from_forces (T, T)); from_forces is 0 when
        goal-only (the forces are ignored)."""
        T = self.steps
        from_goal = self.rollout(np.ones(DOF))[:, 0]
        from_forces = np.stack([self.rollout(np.zeros(DOF), np.outer(np.eye(T)[s], np.ones(DOF)))[:, 0]
                                for s in range(T)], axis=1)
        return from_goal, from_forces

    # --- inverse --------------------------------------------------------------------------------
    def forces_for_path(self, path: np.ndarray, goal: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Forces (T, 7) that make the semi-implicit Euler system reproduce ``path`` (y_1..y_T) exactly.

        The goal defaults to the path's end point, which keeps the forces small once the path settles.
        """
        T, dt = self.steps, self.dt
        y = np.asarray(path, dtype=np.float64)
        if y.shape != (T, DOF):
            raise ValueError(f"path has shape {y.shape}; expected ({T}, {DOF})")
        g = y[-1].copy() if goal is None else np.asarray(goal, np.float64)
        y_full = np.vstack([np.zeros(DOF), y])  # y_0 .. y_T
        v_full = np.vstack([np.zeros(DOF), np.diff(y_full, axis=0) / dt])  # v_0 .. v_T
        acc = np.diff(v_full, axis=0) / dt  # a_0 .. a_{T-1}
        forces = acc - self.kp * (g - y_full[:-1]) + self.kd * v_full[:-1]
        return g, forces


def rollout_torch(model: TrajectoryModel, goal, forces):
    """Batched differentiable rollout: goal (B, 7), forces (B, T, 7) -> y (B, T, 7)."""
    import torch

    T, dt = model.steps, model.dt
    y = torch.zeros_like(goal)
    v = torch.zeros_like(goal)
    out = []
    for t in range(T):
        f_t = 0.0 if model.goal_only else forces[:, t]
        acc = model.kp * (goal - y) - model.kd * v + f_t
        v = v + acc * dt
        y = y + v * dt
        out.append(y)
    return torch.stack(out, dim=1)
