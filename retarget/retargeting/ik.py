"""Whole-body IK backends on the robot's Pinocchio model: PlaCo (default) and pink.

Both solve one frame at a time, warm-started from the previous frame, with the same tasks and weights:
frame tasks (position + orientation) for pelvis, torso and feet, position tasks for hands and head, a weak
posture task towards the standing posture; joint limits as hard constraints, joint speed limits over the
frame's duration, and coupled joints (the NAO's HipYawPitch) as a hard equality.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from retarget.conventions import quat_xyzw_to_wxyz
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pin_joint_q_index, pinocchio_model, placo_robot


@dataclass(frozen=True)
class IKWeights:
    """Task costs in pink's sense: the QP minimises sum ||cost * error||^2 (positions in m, orientations in
    rad, posture in rad). PlaCo weighs squared errors directly, so it is given cost^2."""

    pelvis_position: float = 10.0
    pelvis_orientation: float = 3.0
    torso_orientation: float = 3.0
    foot_position: float = 10.0
    foot_orientation: float = 1.0
    hand_position: float = 3.0
    head_position: float = 1.0
    posture: float = 5e-2


@dataclass
class FrameTargets:
    """World targets for one frame: positions (3,) m, rotations (3, 3)."""

    pelvis_pos: np.ndarray
    pelvis_rot: np.ndarray
    torso_rot: np.ndarray
    head_pos: np.ndarray
    left_hand_pos: np.ndarray
    right_hand_pos: np.ndarray
    left_foot_pos: np.ndarray
    left_foot_rot: np.ndarray
    right_foot_pos: np.ndarray
    right_foot_rot: np.ndarray


def _T(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


class PlacoIK:
    """PlaCo `KinematicsSolver` backend."""

    name = "placo"

    def __init__(self, robot: Robot, weights: IKWeights | None = None) -> None:
        import placo

        self.robot = robot
        self.bot = placo_robot(robot)
        self.solver = placo.KinematicsSolver(self.bot)
        s = self.solver
        s.mask_fbase(False)
        s.enable_joint_limits(True)
        s.enable_velocity_limits(True)
        for j in robot.joints:
            self.bot.set_velocity_limit(j.name, j.velocity)
        f = robot.frames
        weights = weights or IKWeights()
        w = IKWeights(**{k: v * v for k, v in weights.__dict__.items()})  # PlaCo weighs squared errors
        self.pelvis = s.add_frame_task(f["pelvis"], np.eye(4))
        self.pelvis.configure("pelvis", "soft", w.pelvis_position, w.pelvis_orientation)
        self.torso = s.add_orientation_task(f["torso"], np.eye(3))
        self.torso.configure("torso", "soft", w.torso_orientation)
        self.feet = []
        for side in ("left", "right"):
            t = s.add_frame_task(f[f"{side}_foot"], np.eye(4))
            t.configure(f"{side}_foot", "soft", w.foot_position, w.foot_orientation)
            self.feet.append(t)
        self.hands = []
        for side in ("left", "right"):
            t = s.add_position_task(f[f"{side}_hand"], np.zeros(3))
            t.configure(f"{side}_hand", "soft", w.hand_position)
            self.hands.append(t)
        self.head = s.add_position_task(f["head"], np.zeros(3))
        self.head.configure("head", "soft", w.head_position)
        posture = s.add_joints_task()
        posture.set_joints(dict(zip(robot.joint_names, robot.standing.tolist())))
        posture.configure("posture", "soft", w.posture)
        self.qi = pin_joint_q_index(robot, self.bot.model)
        for follower, leader in robot.couplings:
            A = np.zeros((2, self.bot.model.nq))
            A[0, self.qi[robot.index(follower)]], A[0, self.qi[robot.index(leader)]] = 1.0, -1.0
            A[1] = -A[0]
            c = s.add_joint_space_half_spaces_constraint(A, np.zeros(2))
            c.configure("coupling", "hard")

    def reset(self, base_pos: np.ndarray, base_rot: np.ndarray, q: np.ndarray) -> None:
        """Start from a configuration (base position (3,) m, rotation (3, 3), joints (n,) rad)."""
        for name, v in zip(self.robot.joint_names, q):
            self.bot.set_joint(name, float(v))
        self.bot.set_T_world_fbase(_T(base_rot, base_pos))
        self.bot.update_kinematics()

    def solve(self, tg: FrameTargets, dt: float, iterations: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One frame: returns base position (3,), base quaternion w-x-y-z (4,), joints (n,)."""
        self.pelvis.T_world_frame = _T(tg.pelvis_rot, tg.pelvis_pos)
        self.torso.R_world_frame = tg.torso_rot
        self.feet[0].T_world_frame = _T(tg.left_foot_rot, tg.left_foot_pos)
        self.feet[1].T_world_frame = _T(tg.right_foot_rot, tg.right_foot_pos)
        self.hands[0].target_world = tg.left_hand_pos
        self.hands[1].target_world = tg.right_hand_pos
        self.head.target_world = tg.head_pos
        self.solver.dt = dt / iterations
        for _ in range(iterations):
            self.solver.solve(True)
            self.bot.update_kinematics()
        q = self.bot.state.q
        return q[:3].copy(), quat_xyzw_to_wxyz(q[3:7].copy()), q[self.qi].copy()


class PinkIK:
    """pink backend (differential IK on the same Pinocchio model, QP solved by daqp)."""

    name = "pink"

    def __init__(self, robot: Robot, weights: IKWeights | None = None) -> None:
        import pink
        import pinocchio as pin
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        self.pin, self.pink = pin, pink
        self.robot = robot
        self.model = pinocchio_model(robot).copy()  # joint and speed limits come from the URDF
        self.data = self.model.createData()
        self.qi = pin_joint_q_index(robot, self.model)
        f, w = robot.frames, weights or IKWeights()
        self.pelvis = FrameTask(f["pelvis"], position_cost=w.pelvis_position, orientation_cost=w.pelvis_orientation)
        self.torso = FrameTask(f["torso"], position_cost=0.0, orientation_cost=w.torso_orientation)
        self.feet = [FrameTask(f[f"{s}_foot"], position_cost=w.foot_position, orientation_cost=w.foot_orientation)
                     for s in ("left", "right")]
        self.hands = [FrameTask(f[f"{s}_hand"], position_cost=w.hand_position, orientation_cost=0.0)
                      for s in ("left", "right")]
        self.head = FrameTask(f["head"], position_cost=w.head_position, orientation_cost=0.0)
        self.posture = PostureTask(cost=w.posture)
        q0 = pin.neutral(self.model)
        q0[self.qi] = robot.standing
        self.posture.set_target(q0)
        self.tasks = [self.pelvis, self.torso, *self.feet, *self.hands, self.head, self.posture]
        self.couplings: list = []
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model)]
        self.conf = None

    def reset(self, base_pos: np.ndarray, base_rot: np.ndarray, q: np.ndarray) -> None:
        from scipy.spatial.transform import Rotation

        qpin = self.pin.neutral(self.model)
        qpin[:3] = base_pos
        qpin[3:7] = Rotation.from_matrix(base_rot).as_quat()
        qpin[self.qi] = q
        self.conf = self.pink.Configuration(self.model, self.data, qpin)
        from pink.tasks import JointCouplingTask

        self.couplings = [JointCouplingTask([follower, leader], [1.0, -1.0], cost=1.0, configuration=self.conf)
                          for follower, leader in self.robot.couplings]

    def solve(self, tg: FrameTargets, dt: float, iterations: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        SE3 = self.pin.SE3
        eye = np.eye(3)
        self.pelvis.set_target(SE3(tg.pelvis_rot, tg.pelvis_pos))
        self.torso.set_target(SE3(tg.torso_rot, np.zeros(3)))
        self.feet[0].set_target(SE3(tg.left_foot_rot, tg.left_foot_pos))
        self.feet[1].set_target(SE3(tg.right_foot_rot, tg.right_foot_pos))
        self.hands[0].set_target(SE3(eye, tg.left_hand_pos))
        self.hands[1].set_target(SE3(eye, tg.right_hand_pos))
        self.head.set_target(SE3(eye, tg.head_pos))
        h = dt / iterations
        for _ in range(iterations):
            v = self.pink.solve_ik(self.conf, self.tasks, h, solver="daqp", limits=self.limits,
                                   constraints=self.couplings or None, safety_break=False)
            self.conf.integrate_inplace(v, h)
        q = self.conf.q
        return q[:3].copy(), quat_xyzw_to_wxyz(q[3:7].copy()), q[self.qi].copy()


BACKENDS = {"placo": PlacoIK, "pink": PinkIK}
