"""The floor and the robot's own body as constraints of the IK, shared by both backends.

Each IK step is linearised at the current posture; the floor's bounds are set at the start of each frame:

- floor: every floor piece of every shape (`retarget.robots.geometry.FloorPiece`; the lowest of them is the
  shape's lowest point, z m) may go down by at most `allowed_descent(z)` in the step: z + J_z dq >= z - allowed,
  so no shape ends below z = 0 and contact with the floor is allowed;
- approach speed: near the floor the descent over a frame of dt s is also bounded by the speed
  v(z) = v_max (1 + max(0, z - v_max dt - c) / d_brake), allowed(z) = min(z, v(z) dt) (-z, a rise, for a piece
  below the floor). A piece within v_max dt + c of the floor (c = `FLOOR_CONTACT_M`) descends at most at v_max;
  one higher up ends the frame above c (d_brake > v_max dt), so every shape comes into contact at most at v_max
  (`CollisionParams.max_floor_approach_speed`), and is slowed only within a few braking distances of the floor;
- self-collisions: every pair of shapes that the simulator collides (`retarget.robots.geometry.collision_model`)
  keeps a distance d + n . (v_B - v_A) dq >= margin (the distance's first-order change along the witness normal).

A frame whose steps still end with a shape more than half `FLOOR_CONTACT_M` in the floor or in another shape (a
linearisation broken by a large turn within the frame, or by a box's nearest corner changing) is solved again in
twice as many steps of half the length, so the joint speed limits still hold over the frame, up to `MAX_ITERATIONS`
steps.

Rows whose bound exceeds `CollisionParams.reach(dt)` are left out of the QP: no point moves that far in a frame.
Shape pairs whose bounding capsules are farther apart than that at the start of a frame are not even measured
(`FrameConstraints`), nor measured again in the frames after while their gap less `reach` per frame since stays
beyond it.

Of the rows within reach, a frame's QP starts with those that may bind (screening): rows whose bound is within
`CollisionParams.screen(dt)`, or within `PREDICT_FACTOR` times what the piece descended (the pair closed) over the
frame before. The others are checked at the frame's end (`FrameConstraints.missed`): a floor piece below its bound by
more than `MISSED_SPEED_FRACTION` of v_max dt (so it reaches the floor at most that fraction above v_max), or a pair
closer than the margin by more than `MISSED_TOLERANCE_M`, puts its row into the QP and the frame is solved again. A
row that does not bind leaves a QP's solution as it is, so the frame's posture is the one the QP with every row
gives, to within those tolerances, with a fraction of the rows in each step (bench_retarget_floor counts them and
the frames solved again). What the end of a frame cannot show is a pair left out that comes within the margin at the
frame's first step and is clear again at its end (a limb sweeping past another by more than the screening distance
plus both shapes' thickness within one frame): the prediction puts in the pairs that closed fast over the frame
before, and the simulator's self-collision check (the quality report) measures every output frame.

The approach-speed limit comes from the robot folder's robot.json ("retargeting": {"max_floor_approach_speed": m/s});
without one it is `HUMAN_FLOOR_APPROACH_SPEED` Froude-scaled to the robot: a speed scales with the square root of
the length, so v_max = 2.0 m/s sqrt(robot pelvis height / 0.95 m): 1.0 m/s for the NAO, 2.1 m/s for the H1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from retarget.errors import RobotFileError
from retarget.io import read_json
from retarget.retargeting.contacts import GROUPS, PULLED, contact_groups
from retarget.retargeting.targets import robot_geometry
from retarget.robots.geometry import bounding_capsules, floor_pieces, frame_poses
from retarget.robots.model import Robot

HUMAN_FLOOR_APPROACH_SPEED = 2.0
"""m/s: a limb put onto the floor rather than dropped, the speed of a free drop from 0.2 m (v = sqrt(2 g h)), a
fifth of an adult's standing pelvis height (a drop from the full 0.95 m lands at 4.3 m/s)."""
FLOOR_CONTACT_M = 0.005
"""A shape within this of z = 0 touches the floor; one more than this below it is in the floor (m)."""
MAX_ITERATIONS = 16  # steps per frame at most when a frame is solved again
HUMAN_PELVIS_HEIGHT_M = 0.95  # standing pelvis height of an adult, the length the default speed belongs to
BRAKING_FRACTION = 0.1  # braking distance d_brake / robot pelvis height (NAO 25 mm, H1 104 mm)
SELF_COLLISION_MARGIN_M = 0.01  # distance kept between shapes that may collide (IK linearisation slack)
REACH_FACTOR = 3.0
"""Constraint rows are kept within REACH_FACTOR * v_max * dt of their bound: shapes closing at up to 3 times the
approach speed (6 m/s at human scale), faster than limbs move in a fall."""
SCREEN_FACTOR = 0.5
"""A frame's QP starts with the rows within SCREEN_FACTOR * v_max * dt of their bound (see module doc); 0.5 measured
faster than 1 (more rows) and 0.25 (more frames solved again, and trajectories that part from every row's)."""
PREDICT_FACTOR = 2.0
"""... and with those within PREDICT_FACTOR times the piece's descent (the pair's closing) over the frame before."""
MISSED_TOLERANCE_M = 0.001
"""A pair left out of a frame's QP whose distance the frame's end brings this much (m) inside the margin is put in
(see module doc)."""
MISSED_SPEED_FRACTION = 0.01
"""A floor piece left out of a frame's QP that ends the frame below its bound by more than this fraction of
v_max * dt is put in: it would reach the floor more than this fraction above the approach speed."""


@dataclass(frozen=True)
class CollisionParams:
    """The constraint parameters of one robot: the largest speed into the floor (m/s), the braking distance (m),
    the margin kept between shapes (m)."""

    max_floor_approach_speed: float
    braking_distance: float
    self_margin: float = SELF_COLLISION_MARGIN_M

    def allowed_descent(self, z: np.ndarray, dt: float) -> np.ndarray:
        """(P,) how far (m) floor pieces at heights z (P,) m may go down in a frame of dt s (negative: they must
        rise by that much)."""
        v = self.max_floor_approach_speed
        braking = max(self.braking_distance, 2.0 * v * dt)
        speed = v * (1.0 + np.maximum(z - v * dt - FLOOR_CONTACT_M, 0.0) / braking)
        return np.minimum(z, speed * dt)

    def reach(self, dt: float) -> float:
        """Distance (m) beyond which a constraint is left out of a frame of dt s."""
        return REACH_FACTOR * self.max_floor_approach_speed * dt

    def missed_floor_tolerance(self, dt: float) -> float:
        """How far (m) a floor piece left out of the QP of a frame of dt s may end below its bound (module doc)."""
        return MISSED_SPEED_FRACTION * self.max_floor_approach_speed * dt

    def screen(self, dt: float) -> float:
        """Distance (m) within which a constraint starts in the QP of a frame of dt s (see module doc)."""
        return SCREEN_FACTOR * self.max_floor_approach_speed * dt


def collision_params(robot: Robot) -> CollisionParams:
    """The robot's constraint parameters: robot.json's optional "retargeting" object ("max_floor_approach_speed",
    m/s, > 0), else the Froude-scaled default (see module doc); the braking distance from the pelvis height."""
    pelvis = robot_geometry(robot).pelvis_height
    path = robot.folder / "robot.json"
    section = read_json(path, "robot.json", RobotFileError).get("retargeting", {})
    if not isinstance(section, dict):
        raise RobotFileError("retargeting must be an object", file=path, where="retargeting",
                             fix='e.g. "retargeting": {"max_floor_approach_speed": 1.0}')
    speed = section.get("max_floor_approach_speed")
    if speed is None:
        speed = HUMAN_FLOOR_APPROACH_SPEED * math.sqrt(pelvis / HUMAN_PELVIS_HEIGHT_M)
    elif isinstance(speed, bool) or not isinstance(speed, (int, float)) or not 0 < speed < math.inf:
        raise RobotFileError("max_floor_approach_speed must be a positive number (m/s)", file=path,
                             where="retargeting.max_floor_approach_speed")
    return CollisionParams(float(speed), BRAKING_FRACTION * pelvis)


class FrameConstraints:
    """What enters the QP during one frame, set at its start and grown by `missed`: each floor piece's floor in the
    QP (the height it must stay above, m; -inf where its row is left out) and its bound (-inf only beyond reach), the
    shape pairs of a collision model (`geom`, of the Pinocchio `model` the backend solves on) in the QP and those
    within reach (indices into its collision pairs, whose objects are the shapes in `shapes_on_links` order), and the
    floor pieces the contact task pulls to the floor (the lowest of each `PULLED` contact group the human touches the
    floor with)."""

    def __init__(self, robot: Robot, model: pin.Model, geom: pin.GeometryModel) -> None:
        self.params = collision_params(robot)
        self.pieces = floor_pieces(robot)
        self.capsules = bounding_capsules(robot)
        self.pair_shapes = np.array([[p.first, p.second] for p in geom.collisionPairs], dtype=int).reshape(-1, 2)
        self.model, self.geom, self.geom_data = model, geom, pin.GeometryData(geom)  # for `in_each_other`
        self.floor = np.full(len(self.pieces.pieces), -np.inf)
        self.bound = self.floor.copy()
        self.pairs = np.arange(len(self.pair_shapes))
        self.near_pairs = self.pairs
        self._left = self.pairs[:0]  # the pairs within reach left out of the QP
        self.reach = np.inf
        self.group_pieces = tuple(np.flatnonzero(np.isin(self.pieces.shape, shapes) & (g in PULLED))
                                  for g, shapes in zip(GROUPS, contact_groups(robot)))
        self.pull = np.zeros(0, dtype=int)
        self.low = np.zeros((len(self.pieces.pieces), 3))  # the pieces' lowest points when last measured, m
        self._poses = np.zeros((len(self.pieces.frame_ids), 4, 4))  # the links' poses then
        self._measured: bytes | None = None  # the posture measured
        self._due = np.zeros(len(self.pair_shapes), dtype=int)  # frames before a pair's gap must be measured again
        self._dt = math.nan  # the frame time `_due` counts in, s
        self._gaps: tuple = (None, None, None)  # (the posture measured, pairs, gaps): `_due_gaps`
        self._start_z = np.full(len(self.pieces.pieces), -np.inf)  # the pieces' heights at the last start, m
        self._start_gap = np.full(len(self.pair_shapes), -np.inf)  # the pairs' gaps then (-inf: not measured), m

    def measure(self, data: pin.Data, posture: bytes | None = None) -> None:
        """Measure the floor pieces' lowest points (`low`) and the links' poses for the frame placements in `data`;
        `posture` names the configuration (its bytes): measuring the same posture again reuses the measurement."""
        if posture is None or posture != self._measured:
            self._poses = frame_poses(data, self.pieces.frame_ids)
            self.low = self.pieces.lowest(data, self._poses)
        self._measured = posture

    def start_frame(self, data: pin.Data, dt: float, touching: np.ndarray, posture: bytes | None = None) -> None:
        """Set the floors, the pairs and the pulled pieces for a frame of dt s from the frame placements in `data`
        (of the configuration `posture`, see `measure`) and the contact groups the human touches the floor with
        (G,)."""
        self.measure(data, posture)
        if dt != self._dt:  # (the gaps kept were of pairs due in frames of the old length, the last start's too)
            self._due[:], self._dt, self._gaps = 0, dt, (None, None, None)
            self._start_z[:], self._start_gap[:] = -np.inf, -np.inf
        z = self.low[:, 2]
        allowed = self.params.allowed_descent(z, dt)
        self.reach, screen = self.params.reach(dt), self.params.screen(dt)
        self.bound = np.where(allowed < self.reach, z - allowed, -np.inf)
        descent = np.maximum(self._start_z - z, 0.0)
        self.floor = np.where(allowed < np.maximum(screen, PREDICT_FACTOR * descent), self.bound, -np.inf)
        self._start_z = z.copy()
        self.pull = np.array(sorted({int(k[np.argmin(z[k])]) for k, on in zip(self.group_pieces, touching)
                                     if on and len(k)}), dtype=int)
        # a pair whose gap was g frames ago is still at least g less `reach` per frame since (see module doc):
        # measured again only when that could be within its bound
        check, gap = self._due_gaps(posture)
        margin = self.params.self_margin
        self._due -= 1
        self._due[check] = np.floor((gap - self.reach - margin) / self.reach)
        self._gaps = (None, None, None)  # they were of the pairs due before this update
        closing = np.maximum(self._start_gap[check] - gap, 0.0)
        self._start_gap[:] = -np.inf
        self._start_gap[check] = gap
        near = gap < self.reach + margin
        screened = gap < margin + np.maximum(screen, PREDICT_FACTOR * closing)
        self.near_pairs, self.pairs, self._left = check[near], check[near & screened], check[near & ~screened]

    def missed(self, data: pin.Data, posture: bytes | None = None) -> bool:
        """Whether the frame's end (frame and joint placements in `data`, of the configuration `posture`, see
        `measure`) misses a bound whose row was left out of the QP: a floor piece below its bound by more than
        `CollisionParams.missed_floor_tolerance`, a pair within reach closer than the margin by more than
        `MISSED_TOLERANCE_M` (coal's distance). Their rows are put into the QP (`floor`, `pairs`), for the frame to be
        solved again."""
        self.measure(data, posture)
        tolerance = self.params.missed_floor_tolerance(self._dt)
        out = ~np.isfinite(self.floor) & (self.low[:, 2] < self.bound - tolerance)
        self.floor[out] = self.bound[out]
        left = self._closer(data, posture, self._left, self.params.self_margin - MISSED_TOLERANCE_M)
        if len(left):
            self.pairs = np.union1d(self.pairs, left)
            self._left = np.setdiff1d(self._left, left, assume_unique=True)
        return bool(out.any() or len(left))

    def _closer(self, data: pin.Data, posture: bytes | None, pairs: np.ndarray, distance: float) -> np.ndarray:
        """Those of `pairs` (among the pairs due, as every pair within reach is) whose shapes are closer than
        `distance` (m) for the joint placements in `data`: by their bounding capsules' gaps first, then by coal's
        signed distance."""
        if not len(pairs):
            return pairs
        check, gap = self._due_gaps(posture)
        pairs = pairs[gap[np.searchsorted(check, pairs)] < distance]
        if not len(pairs):
            return pairs
        pin.updateGeometryPlacements(self.model, data, self.geom, self.geom_data)
        return np.array([k for k in pairs.tolist()
                         if pin.computeDistance(self.geom, self.geom_data, k).min_distance < distance], dtype=int)

    def _due_gaps(self, posture: bytes | None) -> tuple[np.ndarray, np.ndarray]:
        """The pairs due to be measured (indices into the collision pairs) and their bounding capsules' gaps (m,
        a lower bound on the shapes' distance; the bounding spheres' gap where that exceeds the frame's bound) in
        the posture measured last; kept for that posture until the pairs due change, so the check at a frame's end
        serves the next frame's start."""
        if posture is None or self._gaps[0] != posture:
            check = np.flatnonzero(self._due <= 0)
            gap = self.capsules.gaps(self._poses, self.pair_shapes[check], self.reach + self.params.self_margin)
            self._gaps = (posture, check, gap)
        return self._gaps[1], self._gaps[2]

    def forget(self) -> None:
        """Forget what was measured (a new start posture, not the continuation of the last frame)."""
        self._measured, self._dt = None, math.nan
        self._gaps = (None, None, None)
        self._start_z[:], self._start_gap[:] = -np.inf, -np.inf

    def in_floor(self, data: pin.Data, posture: bytes | None = None) -> bool:
        """Whether a shape is more than half `FLOOR_CONTACT_M` below z = 0 for the frame placements in `data` (of
        the configuration `posture`, see `measure`)."""
        self.measure(data, posture)
        return bool(self.low[:, 2].min() < -0.5 * FLOOR_CONTACT_M)

    def in_each_other(self, data: pin.Data, posture: bytes | None = None) -> bool:
        """Whether the shapes of a pair due to be measured (every pair that may be near) overlap by more than half
        `FLOOR_CONTACT_M` for the joint placements in `data` (of the configuration `posture`, see `measure`): the
        pairs whose bounding capsules overlap that much are measured exactly (coal's signed distance)."""
        self.measure(data, posture)
        return len(self._closer(data, posture, self._due_gaps(posture)[0], -0.5 * FLOOR_CONTACT_M)) > 0
