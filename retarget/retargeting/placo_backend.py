"""PlaCo IK backend: PlaCo's `KinematicsSolver` (QP over joint velocities) on the robot's URDF.

Tasks are soft with PlaCo's squared-error weights (cost^2 of `IKWeights`); joint limits and joint speed limits are
PlaCo's own constraints; a coupling (follower = leader) is a hard pair of half-spaces in joint space.

The floor and self-collisions (`retarget.retargeting.constraints`) are PlaCo's hard avoid-self-collisions
constraint, d + J dq >= margin for every collision pair closer than its trigger, on a collision model built from
our shapes (`retarget.robots.geometry.collision_model`, the simulator's pairs): the shapes' pairs, and each floor
piece paired with its own horizontal half-space (the floor seen by that piece), placed at the start of each frame
at the piece's floor (`FrameConstraints`) less the margin, so that the frame's steps together stay above it. Only
the frame's kept pairs are in the model's pair list; half-spaces of pieces left out are parked far below.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import placo

from retarget.conventions import quat_xyzw_to_wxyz
from retarget.retargeting.constraints import MAX_ITERATIONS, FrameConstraints
from retarget.retargeting.ik import FrameTargets, IKWeights
from retarget.robots.geometry import collision_model, piece_geometry, shapes_on_links
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pin_joint_q_index, placo_robot

RELAXED_WEIGHT = 1e6  # weight of the collision constraint in a step where it cannot hold (PlaCo: squared error)
PARKED_M = -1e3  # height of the half-space of a floor piece whose row is left out of the step


def _transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform of rotation R (3, 3) and translation p (3,) m."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


class PlacoIK:
    """PlaCo `KinematicsSolver` backend (the default)."""

    name = "placo"

    def __init__(self, robot: Robot, weights: IKWeights | None = None) -> None:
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
        w = IKWeights(**{k: v * v for k, v in (weights or IKWeights()).__dict__.items()})  # PlaCo: squared errors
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
        self.data = self.bot.model.createData()  # our own kinematics of PlaCo's state, for the frame's bounds
        self._placed = b""  # the posture whose frame placements `data` holds
        self._collision_model()
        self.contact_weight = w.floor_contact
        self.contacts = []  # per link with floor pieces, a task on its height (weight 0 while not pulled)
        for fid in self.frame.pieces.frame_ids:
            t = s.add_position_task(self.bot.model.frames[fid].name, np.zeros(3))
            t.mask.set_axises("z")
            t.configure("floor contact", "soft", 0.0)
            self.contacts.append(t)
        self.pulled: set[int] = set()
        self.height = np.full(len(self.floors), PARKED_M)  # of each floor piece's half-space, m
        self.collisions = s.add_avoid_self_collisions_constraint()
        self.collisions.configure("collisions", "hard")
        self.collisions.self_collisions_margin = self.frame.params.self_margin

    def _collision_model(self) -> None:
        """Put our shapes, the floor pieces and their half-spaces into PlaCo's collision model (PlaCo read the
        URDF's collision elements; ours are the ones the simulator collides); keep the shape pairs, the floor pairs
        and the half-spaces (live references into the model)."""
        geom = self.bot.collision_model
        for name in [g.name for g in geom.geometryObjects]:
            geom.removeGeometryObject(name)
        geom.removeAllCollisionPairs()
        model = self.bot.model
        ours = collision_model(self.robot, model)
        self.frame = FrameConstraints(self.robot, model, ours)
        for g in ours.geometryObjects:
            geom.addGeometryObject(g)
        self.shape_pairs = list(ours.collisionPairs)
        shapes = shapes_on_links(self.robot)
        pieces = self.frame.pieces
        self.floor_pairs = []
        for k, (piece, shape) in enumerate(zip(pieces.pieces, pieces.shape)):
            s = shapes[shape]
            fid = model.getFrameId(s.link, pin.FrameType.BODY)
            frame = model.frames[fid]
            T = s.T_link_shape.copy()
            T[:3, 3] = pieces.centre[k]
            i = geom.addGeometryObject(pin.GeometryObject(f"floor piece {k}", frame.parentJoint, fid,
                                                          frame.placement * pin.SE3(T), piece_geometry(piece)))
            parked = pin.SE3(np.eye(3), np.array([0.0, 0.0, PARKED_M]))
            j = geom.addGeometryObject(pin.GeometryObject(f"floor {k}", 0, 0, parked,
                                                          coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)))
            self.floor_pairs.append(pin.CollisionPair(i, j))
        self.floors = [geom.geometryObjects[p.second] for p in self.floor_pairs]
        self.shape_pair_ends = np.array([(p.first, p.second) for p in self.shape_pairs], dtype=int).reshape(-1, 2)
        self.floor_pair_ends = np.array([(p.first, p.second) for p in self.floor_pairs], dtype=int).reshape(-1, 2)
        self._active = b""  # the pairs and floor pieces in the model's pair list (`_place_rows`), as bytes

    def _start_frame(self, dt: float, touching: np.ndarray) -> None:
        """Set the frame's bounds (`FrameConstraints`): place each kept floor piece's half-space (park the others),
        keep the pairs to measure, and aim the contact tasks of the pulled pieces' links at the height that puts
        the piece on the floor."""
        f = self.frame
        f.start_frame(self.data, dt, touching, self._kinematics())
        low = f.low[:, 2]
        pulled = {}
        for k in f.pull:
            link = int(f.pieces.link[k])
            pulled[link] = min(pulled.get(link, np.inf), low[k])
        for link in self.pulled - set(pulled):
            self.contacts[link].configure("floor contact", "soft", 0.0)
        for link, z in pulled.items():
            height = self.data.oMf[f.pieces.frame_ids[link]].translation[2] - z
            self.contacts[link].target_world = np.array([0.0, 0.0, height])
            self.contacts[link].configure("floor contact", "soft", self.contact_weight)
        self.pulled = set(pulled)
        self._place_rows()

    def _place_rows(self) -> None:
        """Place the half-spaces of the floor pieces in the QP (park the others) and set the pairs in it."""
        f = self.frame
        near = np.isfinite(f.floor)
        height = np.where(near, f.floor - f.params.self_margin, PARKED_M)
        place = np.zeros((len(near), 3))
        place[:, 2] = height
        for k in np.flatnonzero(height != self.height).tolist():
            self.floors[k].placement.translation = place[k]
        self.height = height
        key = f.pairs.tobytes() + near.tobytes()
        if key != self._active:  # (consecutive frames mostly keep the same pairs)
            active = np.zeros((self.bot.collision_model.ngeoms,) * 2, dtype=bool)
            active[tuple(self.shape_pair_ends[f.pairs].T)] = True
            active[tuple(self.floor_pair_ends[near].T)] = True
            self.bot.collision_model.setCollisionPairs(active)
            self._active = key
        self.collisions.self_collisions_trigger = f.reach + f.params.self_margin

    def _kinematics(self) -> bytes:
        """Update our frame placements (`data`) to PlaCo's state unless they are of it already; returns the
        posture's name for `FrameConstraints.measure` (its bytes)."""
        posture = self.bot.state.q.tobytes()
        if posture != self._placed:
            pin.framesForwardKinematics(self.bot.model, self.data, self.bot.state.q)
            self._placed = posture
        return posture

    def _step(self) -> None:
        """One QP step. Where shapes are already too deep in each other or the floor for the limits to get them
        out in one step (an infeasible QP), the collision constraint is soft for that step, with a weight far above
        the tasks'."""
        try:
            self.solver.solve(True)
        except RuntimeError as exc:
            if "Infeasible" not in str(exc):
                raise
            self.collisions.configure("collisions", "soft", RELAXED_WEIGHT)
            try:
                self.solver.solve(True)
            finally:
                self.collisions.configure("collisions", "hard")
        self.bot.update_kinematics()

    def reset(self, p_world_base: np.ndarray, R_world_base: np.ndarray, q: np.ndarray) -> None:
        """Start from a configuration: base position (3,) m, base rotation (3, 3), joints (n,) rad."""
        for name, v in zip(self.robot.joint_names, q):
            self.bot.set_joint(name, float(v))
        self.bot.set_T_world_fbase(_transform(R_world_base, p_world_base))
        self.bot.update_kinematics()
        self.frame.forget()

    def solve(self, targets: FrameTargets, dt: float, iterations: int = 2) -> tuple[np.ndarray, np.ndarray,
                                                                                     np.ndarray]:
        """Track one frame's targets over `dt` s in `iterations` steps; returns the base position (3,) m, base
        quaternion w-x-y-z (4,) and joints (n,) rad."""
        self.pelvis.T_world_frame = _transform(targets.pelvis_rot, targets.pelvis_pos)
        self.torso.R_world_frame = targets.torso_rot
        self.feet[0].T_world_frame = _transform(targets.left_foot_rot, targets.left_foot_pos)
        self.feet[1].T_world_frame = _transform(targets.right_foot_rot, targets.right_foot_pos)
        self.hands[0].target_world = targets.left_hand_pos
        self.hands[1].target_world = targets.right_hand_pos
        self.head.target_world = targets.head_pos
        self._start_frame(dt, targets.touching)
        q_start = self.bot.state.q.copy()
        while True:
            self.solver.dt = dt / iterations
            for _ in range(iterations):
                self._step()
            posture = self._kinematics()
            if self.frame.missed(self.data, posture):  # solve the frame again with the rows it missed
                self._place_rows()
            elif iterations >= MAX_ITERATIONS or not (self.frame.in_floor(self.data, posture)
                                                      or self.frame.in_each_other(self.data, posture)):
                break
            else:
                iterations *= 2  # solve the frame again in smaller steps (see constraints)
            self.bot.state.q = q_start
            self.bot.update_kinematics()
        q_pin = self.bot.state.q  # free flyer: position (3,), quaternion x-y-z-w (4,), then the joints
        return q_pin[:3].copy(), quat_xyzw_to_wxyz(q_pin[3:7].copy()), q_pin[self.qi].copy()
