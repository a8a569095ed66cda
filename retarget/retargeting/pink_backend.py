"""pink IK backend: differential IK on the robot's Pinocchio model, one QP per step solved by daqp.

Tasks are pink `FrameTask`s (costs of `IKWeights`), a `PostureTask` and a `FloorContactTask`; joint and speed
limits come from the URDF (`ConfigurationLimit`, `VelocityLimit`); a coupling (follower = leader) is a
`JointCouplingTask` used as a constraint. The floor and self-collisions (`retarget.retargeting.constraints`) are a
`CollisionLimit`: the same rows as PlaCo's avoid-self-collisions constraint in the PlaCo backend. (pink's own
`SelfCollisionBarrier` is not used: its distance gradient keeps the witness direction inside an overlap, where it
points the wrong way, and it keeps a fixed number of pairs.)
"""

from __future__ import annotations

import numpy as np
import pink
import pinocchio as pin
from pink.exceptions import NoSolutionFound
from pink.limits import ConfigurationLimit, Limit, VelocityLimit
from pink.tasks import FrameTask, JointCouplingTask, PostureTask, Task

from retarget.conventions import quat_wxyz_from_matrix, quat_xyzw_to_wxyz
from retarget.retargeting.constraints import MAX_ITERATIONS, FrameConstraints
from retarget.retargeting.ik import FrameTargets, IKWeights
from retarget.robots.geometry import collision_model
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pin_joint_q_index, pinocchio_model, to_pin_q

WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _point_rows(J: np.ndarray, origin: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(K, nv) rows n . v_p of the velocity of points p (K, 3) m moving with a body whose Jacobian J (6, nv) is
    taken at `origin` (3,) m with world-aligned axes, along normals n (K, 3)."""
    r = points - origin
    return normals @ J[:3] + np.cross(r, normals) @ J[3:]


def _floor_rows(f: FrameConstraints, model: pin.Model, data: pin.Data, pieces: np.ndarray, low: np.ndarray
                ) -> np.ndarray:
    """(K, nv) rows of the vertical speed of the lowest points `low` (P, 3) m of floor pieces (K indices)."""
    rows = np.zeros((len(pieces), model.nv))
    up = np.array([0.0, 0.0, 1.0])
    for link in np.unique(f.pieces.link[pieces]):
        at = np.flatnonzero(f.pieces.link[pieces] == link)
        fid = f.pieces.frame_ids[link]
        J = pin.getFrameJacobian(model, data, fid, WORLD)
        rows[at] = _point_rows(J, data.oMf[fid].translation, low[pieces[at]], np.tile(up, (len(at), 1)))
    return rows


class FloorContactTask(Task):
    """Pulls the frame's pulled floor pieces (`FrameConstraints.pull`) down to the floor: error their heights (m)."""

    def __init__(self, frame: FrameConstraints, cost: float) -> None:
        super().__init__(cost=cost)
        self.frame = frame

    def compute_error(self, configuration: pink.Configuration) -> np.ndarray:
        """(K,) heights (m) of the pulled pieces' lowest points."""
        return self.frame.pieces.lowest(configuration.data)[self.frame.pull, 2]

    def compute_jacobian(self, configuration: pink.Configuration) -> np.ndarray:
        """(K, nv) rows of their vertical speed."""
        low = self.frame.pieces.lowest(configuration.data)
        return _floor_rows(self.frame, configuration.model, configuration.data, self.frame.pull, low)

    def __repr__(self) -> str:
        return f"FloorContactTask(cost={self.cost}, pulled={self.frame.pull.tolist()})"


class CollisionLimit(Limit):
    """Floor and self-collision rows (see `retarget.retargeting.constraints`) as pink's G dq <= h."""

    def __init__(self, robot: Robot, model: pin.Model) -> None:
        self.frame = FrameConstraints(robot, model, collision_model(robot, model))
        self.geom, self.geom_data = self.frame.geom, self.frame.geom_data  # (placed again before each use)
        self.joints = np.array([[self.geom.geometryObjects[p.first].parentJoint,
                                 self.geom.geometryObjects[p.second].parentJoint] for p in self.geom.collisionPairs],
                               dtype=int).reshape(-1, 2)
        self.relaxed = False  # bounds no tighter than 0: "no deeper", feasible whenever the posture is in its limits

    def compute_qp_inequalities(self, configuration: pink.Configuration, dt: float
                                ) -> tuple[np.ndarray, np.ndarray] | None:
        """Rows G (K, nv) and bounds h (K,) m of the floor pieces and shape pairs kept this frame, the pairs only
        when closer than the reach: -(rate of the distance) . dq <= distance - bound."""
        model, data = configuration.model, configuration.data
        f = self.frame
        G, h = [], []
        near = np.flatnonzero(np.isfinite(f.floor))
        if len(near):
            low = f.pieces.lowest(data)
            G.append(-_floor_rows(f, model, data, near, low))
            h.append(low[near, 2] - f.floor[near])
        pin.updateGeometryPlacements(model, data, self.geom, self.geom_data)
        margin = f.params.self_margin
        for k in f.pairs.tolist():
            pin.computeDistance(self.geom, self.geom_data, k)
            res = self.geom_data.distanceResults[k]
            d = res.min_distance
            if d - margin >= f.reach:
                continue
            pA, pB = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
            n = pB - pA
            length = np.linalg.norm(n)
            if length < 1e-12:
                continue
            n = n / length if d >= 0 else -n / length  # inside an overlap the witnesses point the other way
            ja, jb = self.joints[k].tolist()
            row = (_point_rows(pin.getJointJacobian(model, data, jb, WORLD), data.oMi[jb].translation, pB[None],
                               n[None])
                   - _point_rows(pin.getJointJacobian(model, data, ja, WORLD), data.oMi[ja].translation, pA[None],
                                 n[None]))
            G.append(-row)
            h.append([d - margin])
        if not G:
            return None
        bounds = np.concatenate(h)
        return np.vstack(G), np.maximum(bounds, 0.0) if self.relaxed else bounds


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
        self.collisions = CollisionLimit(robot, self.model)
        self.tasks.append(FloorContactTask(self.collisions.frame, w.floor_contact))
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model), self.collisions]
        self.conf: pink.Configuration | None = None

    def reset(self, p_world_base: np.ndarray, R_world_base: np.ndarray, q: np.ndarray) -> None:
        """Start from a configuration: base position (3,) m, base rotation (3, 3), joints (n,) rad."""
        q_pin = to_pin_q(self.robot, self.model, p_world_base, quat_wxyz_from_matrix(R_world_base), q)
        self.conf = pink.Configuration(self.model, self.data, q_pin)
        self.collisions.frame.forget()
        self.couplings = [JointCouplingTask([follower, leader], [1.0, -1.0], cost=1.0, configuration=self.conf)
                          for follower, leader in self.robot.couplings]

    def _step(self, h: float) -> np.ndarray:
        """One QP step of h s: the velocity (nv,). Where shapes are already too deep in each other or the floor for
        the limits to get them out in one step, the step only keeps them from going deeper."""
        def qp() -> np.ndarray:
            return pink.solve_ik(self.conf, self.tasks, h, solver="daqp", limits=self.limits,
                                 constraints=self.couplings or None, safety_break=False)

        try:
            return qp()
        except NoSolutionFound:
            self.collisions.relaxed = True
            try:
                return qp()
            finally:
                self.collisions.relaxed = False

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
        frame = self.collisions.frame
        frame.start_frame(self.conf.data, dt, targets.touching, self.conf.q.tobytes())
        q_start = self.conf.q.copy()
        while True:
            h = dt / iterations
            for _ in range(iterations):
                self.conf.integrate_inplace(self._step(h), h)
            posture = self.conf.q.tobytes()  # names the configuration: measured once, at the end and next start
            if frame.missed(self.conf.data, posture):  # solve the frame again with the rows it missed
                pass
            elif iterations >= MAX_ITERATIONS or not (frame.in_floor(self.conf.data, posture)
                                                      or frame.in_each_other(self.conf.data, posture)):
                break
            else:
                iterations *= 2  # solve the frame again in smaller steps (see constraints)
            self.conf.update(q_start)
        q_pin = self.conf.q  # free flyer: position (3,), quaternion x-y-z-w (4,), then the joints
        return q_pin[:3].copy(), quat_xyzw_to_wxyz(q_pin[3:7].copy()), q_pin[self.qi].copy()
