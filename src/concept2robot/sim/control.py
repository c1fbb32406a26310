"""End-effector controllers that track a 7-D pose target (position, orientation, gripper).

``OperationalSpaceController`` is the paper's choice: task-space impedance control of the pose,
tau = J^T Lambda (Kp e - Kd e') + null-space posture + gravity/Coriolis compensation, recomputed at
every physics step (240 Hz). ``IKController`` is the simpler alternative: inverse kinematics to
joint targets and PyBullet's joint position servos.
"""
from __future__ import annotations

import numpy as np
import pybullet as pb

from .geometry import quat_to_matrix, rotation_error
from .world import ARM_JOINTS, EE_LINK, FINGER_JOINTS, MOVABLE, REST_POSE, World

_ZEROS9 = [0.0] * 9


class OperationalSpaceController:
    def __init__(self, world: World, kp_pos: float = 1200.0, kp_rot: float = 600.0,
                 kp_null: float = 20.0, damping_ratio: float = 1.0, dynamics_every: int = 2):
        """``dynamics_every``: physics steps between recomputing the Jacobian, mass matrix and bias
        forces (they change little in 8 ms); the pose error and torques are updated every step."""
        self.world = world
        self.dynamics_every = dynamics_every
        self._count = 0
        self._dyn = None
        self.kp = np.array([kp_pos] * 3 + [kp_rot] * 3)
        self.kd = 2.0 * damping_ratio * np.sqrt(self.kp)
        self.kp_null = kp_null
        self.kd_null = 2.0 * np.sqrt(kp_null)

    def reset(self) -> None:
        self._count = 0
        self._dyn = None

    def apply(self, target_pos: np.ndarray, target_rot: np.ndarray, target_vel: np.ndarray | None = None) -> None:
        """Compute and send joint torques for one physics step."""
        w = self.world
        c, robot = w.client, w.robot
        states = pb.getJointStates(robot, MOVABLE, physicsClientId=c)
        q9 = [s[0] for s in states]
        dq9 = [s[1] for s in states]
        q = np.array(q9[:7])
        dq = np.array(dq9[:7])
        ls = pb.getLinkState(robot, EE_LINK, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=c)
        pos = np.array(ls[4])
        rot = quat_to_matrix(ls[5])
        vel = np.concatenate([ls[6], ls[7]])
        if self._dyn is None or self._count % self.dynamics_every == 0:
            j_lin, j_ang = pb.calculateJacobian(robot, EE_LINK, [0.0, 0.0, 0.0], q9, dq9, _ZEROS9, physicsClientId=c)
            J = np.vstack([np.array(j_lin)[:, :7], np.array(j_ang)[:, :7]])
            M = np.array(pb.calculateMassMatrix(robot, q9, physicsClientId=c))[:7, :7]
            bias = np.array(pb.calculateInverseDynamics(robot, q9, dq9, _ZEROS9, physicsClientId=c))[:7]
            M_inv = np.linalg.inv(M)
            lam = np.linalg.inv(J @ M_inv @ J.T + 1e-6 * np.eye(6))
            null = np.eye(7) - J.T @ (M_inv @ J.T @ lam).T
            self._dyn = (J, M, bias, lam, null)
        self._count += 1
        J, M, bias, lam, null = self._dyn
        err = np.concatenate([target_pos - pos, rotation_error(target_rot, rot)])
        dvel = -vel if target_vel is None else np.concatenate([target_vel, np.zeros(3)]) - vel
        force = lam @ (self.kp * err + self.kd * dvel)
        tau = J.T @ force
        # null-space posture keeps the elbow near the rest pose without disturbing the hand
        tau += null @ (M @ (self.kp_null * (REST_POSE - q) - self.kd_null * dq))
        tau += bias
        tau = np.clip(tau, -w.torque_limit, w.torque_limit)
        pb.setJointMotorControlArray(robot, ARM_JOINTS, pb.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=c)


class IKController:
    """Inverse kinematics once per call, tracked by joint position servos."""

    def __init__(self, world: World, position_gain: float = 0.3):
        self.world = world
        self.position_gain = position_gain

    def reset(self) -> None:
        pass

    def apply(self, target_pos: np.ndarray, target_rot: np.ndarray, target_vel: np.ndarray | None = None) -> None:
        from .geometry import matrix_to_quat

        w = self.world
        sol = pb.calculateInverseKinematics(
            w.robot, EE_LINK, target_pos.tolist(), matrix_to_quat(target_rot).tolist(),
            lowerLimits=list(w.joint_low) + [0, 0], upperLimits=list(w.joint_high) + [0.04, 0.04],
            jointRanges=list(w.joint_high - w.joint_low) + [0.04, 0.04], restPoses=list(REST_POSE) + [0.02, 0.02],
            maxNumIterations=20, physicsClientId=w.client,
        )
        pb.setJointMotorControlArray(
            w.robot, ARM_JOINTS, pb.POSITION_CONTROL, targetPositions=list(sol[:7]),
            forces=w.torque_limit.tolist(), positionGains=[self.position_gain] * 7, physicsClientId=w.client,
        )


def make_controller(world: World, kind: str):
    if kind == "osc":
        return OperationalSpaceController(world)
    if kind == "ik":
        return IKController(world)
    raise ValueError(f"unknown controller {kind!r}; use 'osc' or 'ik'")


__all__ = ["OperationalSpaceController", "IKController", "make_controller", "FINGER_JOINTS"]
