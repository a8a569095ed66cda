"""pink IK backend: differential IK on the robot's Pinocchio model, one QP per step solved by daqp.

Tasks are pink `FrameTask`s (costs of `IKWeights`) and a `PostureTask`; joint and speed limits come from the URDF
(`ConfigurationLimit`, `VelocityLimit`); a coupling (follower = leader) is a `JointCouplingTask` used as a
constraint.
"""

from __future__ import annotations

import numpy as np
import pink
import pinocchio as pin
from pink.limits import ConfigurationLimit, VelocityLimit
from pink.tasks import FrameTask, JointCouplingTask, PostureTask

from retarget.conventions import quat_wxyz_from_matrix, quat_xyzw_to_wxyz
from retarget.retargeting.ik import FrameTargets, IKWeights
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pin_joint_q_index, pinocchio_model, to_pin_q


class PinkIK:
    """pink backend (differential IK on the same Pinocchio model as PlaCo's)."""

    name = "pink"

    def __init__(self, robot: Robot, weights: IKWeights | None = None) -> None:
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
        q_standing = pin.neutral(self.model)
        q_standing[self.qi] = robot.standing
        self.posture.set_target(q_standing)
        self.tasks = [self.pelvis, self.torso, *self.feet, *self.hands, self.head, self.posture]
        self.couplings: list[JointCouplingTask] = []
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model)]
        self.conf: pink.Configuration | None = None

    def reset(self, p_world_base: np.ndarray, R_world_base: np.ndarray, q: np.ndarray) -> None:
        """Start from a configuration: base position (3,) m, base rotation (3, 3), joints (n,) rad."""
        q_pin = to_pin_q(self.robot, self.model, p_world_base, quat_wxyz_from_matrix(R_world_base), q)
        self.conf = pink.Configuration(self.model, self.data, q_pin)
        self.couplings = [JointCouplingTask([follower, leader], [1.0, -1.0], cost=1.0, configuration=self.conf)
                          for follower, leader in self.robot.couplings]

    def solve(self, targets: FrameTargets, dt: float, iterations: int = 2) -> tuple[np.ndarray, np.ndarray,
                                                                                     np.ndarray]:
        """Track one frame's targets over `dt` s in `iterations` steps; returns the base position (3,) m, base
        quaternion w-x-y-z (4,) and joints (n,) rad."""
        R_identity = np.eye(3)  # position-only tasks: their orientation cost is 0
        self.pelvis.set_target(pin.SE3(targets.pelvis_rot, targets.pelvis_pos))
        self.torso.set_target(pin.SE3(targets.torso_rot, np.zeros(3)))
        self.feet[0].set_target(pin.SE3(targets.left_foot_rot, targets.left_foot_pos))
        self.feet[1].set_target(pin.SE3(targets.right_foot_rot, targets.right_foot_pos))
        self.hands[0].set_target(pin.SE3(R_identity, targets.left_hand_pos))
        self.hands[1].set_target(pin.SE3(R_identity, targets.right_hand_pos))
        self.head.set_target(pin.SE3(R_identity, targets.head_pos))
        h = dt / iterations
        for _ in range(iterations):
            v = pink.solve_ik(self.conf, self.tasks, h, solver="daqp", limits=self.limits,
                              constraints=self.couplings or None, safety_break=False)
            self.conf.integrate_inplace(v, h)
        q_pin = self.conf.q  # free flyer: position (3,), quaternion x-y-z-w (4,), then the joints
        return q_pin[:3].copy(), quat_xyzw_to_wxyz(q_pin[3:7].copy()), q_pin[self.qi].copy()
