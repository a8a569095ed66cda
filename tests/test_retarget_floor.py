"""The floor and the robot's own body inside the IK: exact lowest points for every shape kind, the simulator's
collision pairs, the approach-speed bound and where it comes from, both backends on any robot folder, the quality
report's floor and self-collision fields (older files still read), and the LAFAN1 falls of the issue."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from functools import cache
from itertools import combinations

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import BVH_DIR, shared_or_skip, tiny_meta, write_robot

from retarget.errors import RobotFileError
from retarget.mocap.motion import load_motion
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting import constraints
from retarget.retargeting.constraints import (
    FLOOR_CONTACT_M,
    HUMAN_FLOOR_APPROACH_SPEED,
    HUMAN_PELVIS_HEIGHT_M,
    MISSED_TOLERANCE_M,
    CollisionParams,
    FrameConstraints,
    collision_params,
)
from retarget.retargeting.pipeline import retarget, retarget_file
from retarget.retargeting.quality import QualityReport
from retarget.retargeting.targets import robot_geometry
from retarget.robots.geometry import (
    SHAPE_KINDS,
    bounding_capsules,
    collision_model,
    excluded_pairs,
    floor_pieces,
    frame_poses,
    lowest_points,
    segment_distances,
    shape_kind,
    shapes_on_links,
)
from retarget.robots.model import Shape, load_robot
from retarget.robots.mujoco_model import build_spec, standing_overlaps
from retarget.robots.pinocchio_model import pinocchio_model, to_pin_q

# the tiny robot's head as a capsule lying along y: radius 0.03 m, 0.06 m between the centres of its ends
CAPSULE_HEAD = '<origin xyz="0 0 0.05" rpy="1.5707963 0 0"/><geometry><capsule radius="0.03" length="0.06"/>'


def _capsule_robot(folder):
    from conftest import LEG, TINY_URDF

    legs = LEG.format(s="l", y=0.05) + LEG.format(s="r", y=-0.05)
    urdf = TINY_URDF.format(legs=legs).replace('<origin xyz="0 0 0.05"/><geometry><sphere radius="0.05"/>',
                                               CAPSULE_HEAD)
    assert "capsule" in urdf
    return load_robot(write_robot(folder, urdf=urdf))


def _random_configurations(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    model = pinocchio_model(robot)
    out = []
    for _ in range(n):
        quat = rng.normal(size=4)
        out.append(to_pin_q(robot, model, rng.normal(size=3), quat / np.linalg.norm(quat),
                            rng.uniform(robot.lower, robot.upper)))
    return np.array(out)


def test_lowest_points_are_exact_for_every_kind(tmp_path, nao, h1):
    """The lowest point from the floor pieces equals coal's distance from each shape (its own collision object) to
    the floor half-space, for boxes, spheres, cylinders and capsules in random postures."""
    floor = coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    for robot in (nao, h1, _capsule_robot(tmp_path / "capsule")):
        kinds = {s.shape.kind for s in shapes_on_links(robot)}
        model = pinocchio_model(robot)
        data = model.createData()
        qs = _random_configurations(robot, 50)
        expected = []
        for q in qs:
            pin.framesForwardKinematics(model, data, q)
            low = np.inf
            for s in shapes_on_links(robot):
                T = data.oMf[s.frame_id].homogeneous @ s.T_link_shape
                res = coal.DistanceResult()
                d = coal.distance(floor, coal.Transform3s(), shape_kind(s.shape).collision_geometry(s.shape.size),
                                  coal.Transform3s(T[:3, :3], T[:3, 3]), coal.DistanceRequest(), res)
                low = min(low, d)
            expected.append(low)
        np.testing.assert_allclose(lowest_points(robot, qs), expected, atol=1e-9)
        assert kinds <= set(SHAPE_KINDS)
    assert "capsule" in {s.shape.kind for s in shapes_on_links(_capsule_robot(tmp_path / "capsule2"))}


def test_a_mesh_kind_is_its_hull():
    """A mesh's floor pieces are its hull's vertices; its collision object and bounding capsule hold them all."""
    rng = np.random.default_rng(1)
    vertices = rng.normal(size=(20, 3)) * 0.05
    kind = SHAPE_KINDS["mesh"]
    size = tuple(vertices.ravel())
    pieces = kind.floor_pieces(size)
    np.testing.assert_allclose([p.centre for p in pieces], vertices)
    assert all(p.radius == 0 and not p.disc for p in pieces)
    a, radius = kind.bounding_capsule(size)
    assert (np.linalg.norm(vertices - a, axis=1) <= radius + 1e-12).all()
    res = coal.DistanceResult()
    d = coal.distance(coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0), coal.Transform3s(), kind.collision_geometry(size),
                      coal.Transform3s(np.eye(3), np.array([0.0, 0.0, 1.0])), coal.DistanceRequest(), res)
    assert d == pytest.approx(1.0 + vertices[:, 2].min())
    with pytest.raises(RobotFileError, match="shape kind 'cone' has no geometry"):
        shape_kind(Shape("cone", (0.1,), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))


def test_the_ik_avoids_the_pairs_the_simulator_collides(robot):
    """The collision model's pairs are all pairs of shaped links but those the simulator excludes (joined through
    shapeless links, overlapping when standing), which are exactly the MuJoCo model's excludes."""
    shaped = sorted({s.link for s in shapes_on_links(robot)})
    geom = collision_model(robot, pinocchio_model(robot))
    names = [g.name.split(":")[0] for g in geom.geometryObjects]
    pairs = {tuple(sorted((names[p.first], names[p.second]))) for p in geom.collisionPairs}
    excluded = excluded_pairs(robot)
    assert pairs == {p for p in combinations(shaped, 2) if p not in excluded}
    assert excluded == robot.adjacent_shaped_links() | set(standing_overlaps(robot))
    assert {tuple(sorted((e.bodyname1, e.bodyname2))) for e in build_spec(robot).excludes} == excluded


def test_approach_speed_reaches_the_floor_no_faster_than_the_limit():
    """Over a frame, a piece may go down to the floor, never below it; one that comes within contact distance of the
    floor does so at most at the limit, whatever its height and the frame's length; a piece below the floor
    rises."""
    params = CollisionParams(max_floor_approach_speed=1.0, braking_distance=0.025)
    z = np.linspace(-0.02, 1.0, 20001)
    for dt in (1 / 240, 1 / 60, 0.0183, 1 / 30, 0.1):
        allowed = params.allowed_descent(z, dt)
        end = z - allowed
        assert (end >= -1e-15).all() and (end[z < 0] == 0).all()
        arrives = (z > FLOOR_CONTACT_M) & (end <= FLOOR_CONTACT_M)
        assert (allowed[arrives] / dt <= 1.0 + 1e-9).all()
        # far from the floor the bound grows with the height: it only brakes near the floor
        assert allowed[-1] / dt > 5.0
    assert (np.diff(params.allowed_descent(z, 1 / 30)) >= -1e-12).all()


def test_the_approach_speed_comes_from_robot_json_or_froude_scaling(tmp_path, nao, h1):
    for robot, speed, shipped in ((nao, 1.02, 1.0), (h1, 2.10, 2.1)):
        pelvis = robot_geometry(robot).pelvis_height
        default = HUMAN_FLOOR_APPROACH_SPEED * math.sqrt(pelvis / HUMAN_PELVIS_HEIGHT_M)
        assert default == pytest.approx(speed, abs=0.01)  # the Froude-scaled default ...
        assert collision_params(robot).max_floor_approach_speed == shipped  # ... that the robot folders state
    meta = tiny_meta()
    meta["retargeting"] = {"max_floor_approach_speed": 0.3}
    tiny = load_robot(write_robot(tmp_path / "slow", meta))
    assert collision_params(tiny).max_floor_approach_speed == 0.3
    for bad in (-1, 0, "fast", True, float("inf")):
        meta["retargeting"] = {"max_floor_approach_speed": bad}
        folder = write_robot(tmp_path / f"bad_{bad}", json.loads(json.dumps(meta, allow_nan=True)))
        with pytest.raises(RobotFileError, match="retargeting.max_floor_approach_speed: max_floor_approach_speed"):
            collision_params(load_robot(folder))
    meta["retargeting"] = [1.0]
    with pytest.raises(RobotFileError, match="retargeting: retargeting must be an object"):
        collision_params(load_robot(write_robot(tmp_path / "list", meta)))


@cache
def _tiny_falls(folder: str, backend: str) -> QualityReport:
    seq = retarget_file(shipped_clip(), load_robot(folder), backend=backend)
    return QualityReport.from_dict(seq.diagnostics)


@pytest.mark.parametrize("backend", ["placo", "pink"])
def test_any_robot_folder_falls_onto_the_floor_clear_of_itself(tmp_path_factory, backend):
    """The tiny test robot (a capsule head here) retargeted with either backend: nothing in the floor, contact no
    faster than its limit, no self-collision, and its body lies on the floor in most frames where the human's does
    (it reaches the floor no faster than its limit, a few frames after the human's joint centres come within their
    contact heights)."""
    folder = tmp_path_factory.mktemp("robots") / "tiny"
    _capsule_robot(folder)
    report = _tiny_falls(str(folder), backend)
    assert not report.floor_lifted and report.floor_penetration_frames == 0
    assert report.floor_penetration_max_m < FLOOR_CONTACT_M
    assert report.joint_limit_violations == 0 and report.speed_limit_violations == 0
    for part in report.floor_contact.values():
        assert part.approach_speed_max <= 1.01 * report.max_floor_approach_speed
    assert report.self_collisions == () and report.self_collision_frames == 0
    body = report.floor_contact["body"]
    assert body.human_frames > 0 and body.both_frames >= 0.5 * body.human_frames


def test_the_shipped_dive_keeps_the_nao_s_legs_apart(nao):
    """The issue: the CMU dive had the NAO's thighs overlapping in 60 of 63 frames and its shins in 48 (frames 46-108,
    from the apex; now 103 frames, 6-108, from where the NAO's detector would fire after the take-off)."""
    report = QualityReport.from_dict(retarget_file(shipped_clip(), nao).diagnostics)
    assert report.frames == 103 and report.self_collisions == () and report.self_collision_frames == 0
    assert report.floor_penetration_frames == 0


def test_an_older_report_reads_with_its_lift(tmp_path):
    """Files from before the floor was a constraint of the IK kept the lift applied afterwards."""
    seq = retarget(load_motion(shipped_clip()), load_robot("nao"), 40, 50, check_self_collisions=False)
    d = dict(seq.diagnostics)
    for key in ("floor_penetration_max_m", "floor_penetration_frames", "lowest_point_m", "floor_lifted",
                "floor_contact", "max_floor_approach_speed"):
        del d[key]
    d.update(floor_lift_max_m=0.0156, floor_lift_frames=7, lowest_point_after_lift_m=0.0)
    older = QualityReport.from_dict(d)
    assert older.floor_lifted and older.floor_penetration_max_m == 0.0156 and older.floor_penetration_frames is None
    assert older.floor_contact is None and older.self_collisions is None
    assert "floor: robot lifted after the IK by up to 15.6 mm; lowest point 0.0 mm" in older.summary_lines()
    assert QualityReport.from_dict(older.as_dict()) == older
    new = QualityReport.from_dict(seq.diagnostics)
    assert QualityReport.from_dict(new.as_dict()) == new and not new.floor_lifted
    assert replace(new, floor_lifted=True).summary_lines()[3].startswith("floor: robot lifted")


ISSUE_CLIPS = [("lafan1_pushAndFall1_subject1.bvh", 1500, 2500), ("lafan1_fallAndGetUp1_subject4.bvh", 0, 2000)]


@pytest.mark.parametrize("robot_name", ["nao", "h1"])
@pytest.mark.parametrize("clip", ISSUE_CLIPS, ids=lambda c: f"{c[0][:-4]}[{c[1]}:{c[2]}]")
def test_the_issue_s_clips_stay_out_of_the_floor_and_of_themselves(clip, robot_name):
    """The issue's frames: before, the NAO was lifted by up to 156 mm in 966 of 1,000 frames, the H1 by 344 mm in
    703; now nothing is lifted and no shape is more than 5 mm in the floor or in another."""
    name, first, last = clip
    motion = load_motion(shared_or_skip(BVH_DIR / name))
    robot = load_robot(robot_name)
    report = QualityReport.from_dict(retarget(motion, robot, first, last).diagnostics)
    assert report.floor_penetration_frames == 0 and report.floor_penetration_max_m < FLOOR_CONTACT_M
    assert report.self_collision_frames == 0
    assert report.joint_limit_violations == 0 and report.speed_limit_violations == 0
    for part in report.floor_contact.values():
        assert part.approach_speed_max <= 1.01 * report.max_floor_approach_speed


def test_bounding_capsules_hold_their_shapes_and_segment_distances_are_exact():
    """Points inside each kind of shape lie within its bounding capsule (the broad phase never drops a pair that
    may touch), and the segment distance equals a dense search over both segments."""
    rng = np.random.default_rng(2)
    inside = {"box": ((0.3, 0.1, 0.05), lambda n: rng.uniform(-0.5, 0.5, (n, 3)) * (0.3, 0.1, 0.05)),
              "sphere": ((0.07,), lambda n: _in_ball(rng, n) * 0.07),
              "cylinder": ((0.04, 0.3), lambda n: np.column_stack([_in_ball(rng, n)[:, :2] * 0.04,
                                                                   rng.uniform(-0.15, 0.15, n)])),
              "capsule": ((0.03, 0.2), lambda n: _in_ball(rng, n) * 0.03 + np.outer(rng.uniform(-0.1, 0.1, n),
                                                                                   (0.0, 0.0, 1.0)))}
    for kind, (size, sample) in inside.items():
        a, radius = SHAPE_KINDS[kind].bounding_capsule(size)
        points = sample(2000)
        s = np.clip(points @ a / max(a @ a, 1e-12) / 2 + 0.5, 0.0, 1.0)
        distance = np.linalg.norm(points - (-a + np.outer(s, 2 * a)), axis=1)
        assert (distance <= radius + 1e-12).all(), kind
    p1, q1, p2, q2 = (rng.normal(size=(200, 3)) for _ in range(4))
    q2[:20] = p2[:20]  # some segments are points
    grid = np.linspace(0.0, 1.0, 401)
    for k in range(200):
        a = p1[k] + np.outer(grid, q1[k] - p1[k])
        b = p2[k] + np.outer(grid, q2[k] - p2[k])
        brute = np.linalg.norm(a[:, None] - b[None], axis=2).min()
        assert segment_distances(p1[k:k + 1], q1[k:k + 1], p2[k:k + 1], q2[k:k + 1])[0] == pytest.approx(
            brute, abs=2e-3 * (1 + np.linalg.norm(q1[k] - p1[k]) + np.linalg.norm(q2[k] - p2[k])))
        assert segment_distances(p1[k:k + 1], q1[k:k + 1], p2[k:k + 1], q2[k:k + 1])[0] <= brute + 1e-12


def _in_ball(rng, n):
    """(n, 3) points uniform in the unit ball."""
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True) * rng.uniform(0, 1, (n, 1)) ** (1 / 3)


@pytest.mark.parametrize("robot_name", ["nao", "h1"])
def test_the_fall_starts_from_the_first_frame_s_own_posture(robot_name):
    """The robot is brought onto the first frame before the fall starts: the first frame tracks its targets as well
    as the frames after it while the human stands still (before, the H1's first frame of this clip was 181 mm off,
    its later ones 28 mm)."""
    motion = load_motion(shared_or_skip(BVH_DIR / "lafan1_fallAndGetUp1_subject4.bvh"))
    report = QualityReport.from_dict(retarget(motion, load_robot(robot_name), 0, 30).diagnostics)
    error = np.array(report.keypoint_error.per_frame_mean)
    assert error[0] <= 1.1 * error.min()


def test_pairs_are_measured_again_only_when_they_may_be_near(h1):
    """Along a retargeted fall, the pairs within reach of a frame when far pairs are measured again only once they
    may be within reach equal the pairs found by measuring every pair in every frame; the bounding spheres' gaps stand
    in for the capsules' only beyond the bound, as lower bounds."""
    seq = retarget(load_motion(shipped_clip()), h1)
    model = pinocchio_model(h1)
    data = model.createData()
    geom = collision_model(h1, model)
    kept, fresh = FrameConstraints(h1, model, geom), FrameConstraints(h1, model, geom)
    capsules, ids = bounding_capsules(h1), floor_pieces(h1).frame_ids
    touching = np.zeros(len(kept.group_pieces), dtype=bool)
    dt = float(seq.times[1] - seq.times[0])
    skipped = 0
    for qp in to_pin_q(h1, model, seq.base.position, seq.base.quaternion_wxyz, seq.targets):
        pin.framesForwardKinematics(model, data, qp)
        kept.start_frame(data, dt, touching)
        fresh.forget()
        fresh.start_frame(data, dt, touching)
        assert np.array_equal(kept.near_pairs, fresh.near_pairs)
        skipped += int((kept._due > 0).sum())
        poses = frame_poses(data, ids)
        exact = capsules.gaps(poses, kept.pair_shapes)
        bound = capsules.gaps(poses, kept.pair_shapes, 0.1)
        assert np.allclose(bound[exact <= 0.1], exact[exact <= 0.1], atol=1e-12)
        assert (bound <= exact + 1e-12).all() and (bound[exact > 0.1] > 0.1 - 1e-12).all()
    assert skipped > 0  # the test saw pairs left unmeasured


def test_configurations_convert_one_at_a_time_or_all_at_once(h1):
    """`to_pin_q` of a trajectory (T, ...) is the configurations of its frames one by one."""
    rng = np.random.default_rng(4)
    model = pinocchio_model(h1)
    p, quat, q = rng.normal(size=(5, 3)), rng.normal(size=(5, 4)), rng.uniform(h1.lower, h1.upper, (5, h1.n))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    assert np.array_equal(to_pin_q(h1, model, p, quat, q), [to_pin_q(h1, model, *x) for x in zip(p, quat, q)])


def _frame_constraints(robot):
    """A robot's Pinocchio model and data, its `FrameConstraints` on the simulator's collision model, and a contact
    state with no group on the floor."""
    model = pinocchio_model(robot)
    frame = FrameConstraints(robot, model, collision_model(robot, model))
    return model, model.createData(), frame, np.zeros(len(frame.group_pieces), dtype=bool)


def _pair_distances(frame, data):
    """(K,) coal's signed distances (m) of every collision pair of `frame`'s model, for the joint placements in
    `data` (on a geometry data of its own)."""
    gdata = pin.GeometryData(frame.geom)
    pin.updateGeometryPlacements(frame.model, data, frame.geom, gdata)
    return np.array([pin.computeDistance(frame.geom, gdata, k).min_distance
                     for k in range(len(frame.geom.collisionPairs))])


def test_a_frame_ending_with_shapes_in_each_other_is_found(nao, h1):
    """`in_each_other` (which makes a frame be solved again in smaller steps) is true exactly when some pair of
    shapes that the simulator collides overlaps by more than half `FLOOR_CONTACT_M`, by coal's signed distance
    over every pair, in random postures: its bounding-capsule filter drops no deep pair."""
    seen = set()
    for robot in (nao, h1):
        model, data, frame, touching = _frame_constraints(robot)
        for q in _random_configurations(robot, 60, seed=7):
            pin.framesForwardKinematics(model, data, q)
            frame.forget()
            frame.start_frame(data, 0.02, touching)
            deepest = _pair_distances(frame, data).min()
            expected = deepest < -0.5 * FLOOR_CONTACT_M
            assert frame.in_each_other(data) == expected, deepest
            seen.add(expected)
    assert seen == {True, False}  # both cases were met


def test_the_rows_a_frame_missed_are_those_whose_bound_its_end_misses(nao, h1):
    """`missed` puts into the QP exactly the rows left out at a frame's start (screening) whose bound the frame's
    end misses: floor pieces below their bound by more than the floor tolerance (1 % of a frame's approach), and
    pairs within reach closer than the margin by more than `MISSED_TOLERANCE_M` by coal's distance over every pair;
    in random moves from random postures near the floor, where both kinds are met."""
    seen = set()
    for robot in (nao, h1):
        model, data, frame, touching = _frame_constraints(robot)
        dt = 0.02
        reach, margin = frame.params.reach(dt), frame.params.self_margin
        rng = np.random.default_rng(3)
        for q0 in _random_configurations(robot, 40, seed=11):
            pin.framesForwardKinematics(model, data, q0)
            q0[2] += rng.uniform(0.0, 2.0 * reach) - frame.pieces.lowest(data)[:, 2].min()  # lowest within 2 reaches
            q1 = q0.copy()
            q1[2] -= rng.uniform(0.0, reach)
            q1[7:] = np.clip(q1[7:] + rng.normal(0.0, 0.05, model.nq - 7), model.lowerPositionLimit[7:],
                             model.upperPositionLimit[7:])
            pin.framesForwardKinematics(model, data, q0)
            frame.forget()
            frame.start_frame(data, dt, touching)
            floor, bound, pairs, near = frame.floor.copy(), frame.bound, frame.pairs, frame.near_pairs
            assert np.isfinite(floor).sum() < np.isfinite(bound).sum() or len(pairs) < len(near)  # rows left out
            pin.framesForwardKinematics(model, data, q1)
            added = frame.missed(data)
            z = frame.pieces.lowest(data)[:, 2]
            floor_missed = ~np.isfinite(floor) & (z < bound - frame.params.missed_floor_tolerance(dt))
            assert np.array_equal(np.isfinite(frame.floor), np.isfinite(floor) | floor_missed)
            assert np.array_equal(frame.floor[floor_missed], bound[floor_missed])
            d = _pair_distances(frame, data)
            left = np.setdiff1d(near, pairs)
            assert np.array_equal(frame.pairs, np.union1d(pairs, left[d[left] < margin - MISSED_TOLERANCE_M]))
            assert added == bool(floor_missed.any() or len(frame.pairs) > len(pairs))
            assert not frame.missed(data)  # nothing more to put in
            seen |= {("floor", bool(floor_missed.any())), ("pairs", len(frame.pairs) > len(pairs))}
    assert seen == {(k, v) for k in ("floor", "pairs") for v in (True, False)}  # every case was met


def test_screened_rows_give_the_posture_of_every_row(nao, h1):
    """Rows that do not bind leave the QP's solution as it is: the shipped fall retargeted with the rows screened
    (the default) is the one retargeted with every row within reach in every step, on both robots, to within what a
    bound missed by at most `MISSED_TOLERANCE_M` moves (1e-3 rad, a millimetre at a metre) and exactly in most
    frames; with every row left out at each frame's start (no screening distance, no prediction), the rows `missed`
    puts in alone (it puts some in) keep the shapes out of the floor and out of each other."""
    motion = load_motion(shipped_clip())
    missed = FrameConstraints.missed
    for robot in (nao, h1):
        screened = retarget(motion, robot)
        put_in = []
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(constraints, "SCREEN_FACTOR", constraints.REACH_FACTOR)
            every = retarget(motion, robot)
            mp.setattr(constraints, "SCREEN_FACTOR", 0.0)
            mp.setattr(constraints, "PREDICT_FACTOR", 0.0)
            mp.setattr(FrameConstraints, "missed", lambda f, *a, out=put_in: out.append(missed(f, *a)) or out[-1])
            lazy = retarget(motion, robot)
        np.testing.assert_allclose(screened.targets, every.targets, atol=1e-3)
        assert (np.abs(screened.targets - every.targets).max(axis=1) < 1e-9).mean() > 0.8
        assert sum(put_in) > 0
        report = QualityReport.from_dict(lazy.diagnostics)
        assert report.floor_penetration_frames == 0 and report.floor_penetration_max_m < 0.005
        assert report.self_collisions == ()


def test_a_level_disc_s_lowest_point_is_at_its_height_from_a_rounded_rotation(h1):
    """A cylinder end lying level on the floor has its lowest point at its own height, also for a rotation that is
    off by a rounded quaternion's norm (a sequence file keeps 6 decimals): the lowest-point direction within the
    disc comes from a unit axis (from the axis as rotated, a level disc's lowest point was a whole radius, 60 mm on
    the H1's hip-yaw cylinders, below it)."""
    pieces = floor_pieces(h1)
    R = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # link x (the hip-yaw cylinders' axis) up
    poses = np.tile(np.eye(4), (len(pieces.frame_ids), 1, 1))
    poses[:, :3, :3] = R
    hip = [k for k, s in enumerate(shapes_on_links(h1)) if s.link == "left_hip_yaw_link"]
    discs = np.flatnonzero(np.isin(pieces.shape, hip) & pieces.disc)
    assert len(discs) == 2
    level = pieces.lowest(None, poses)[discs, 2]
    centres = np.einsum("ij,pj->pi", R, pieces.centre[discs])[:, 2]
    np.testing.assert_allclose(level, centres, atol=1e-12)
    for scale in (1 - 1e-6, 1 + 1e-6):  # a rotation from a quaternion of norm 1 -+ 5e-7
        poses[:, :3, :3] = scale * R
        np.testing.assert_allclose(pieces.lowest(None, poses)[discs, 2], centres * scale, atol=1e-9)


@pytest.mark.parametrize("backend", ["placo", "pink"])
@pytest.mark.parametrize("frames", [(270, 320), (1195, 1225)])
def test_a_cylinder_end_lying_level_does_not_rock_into_the_floor(backend, frames, h1):
    """The H1 kneeling and sitting in lafan1_fallAndGetUp2_subject2 has a hip-yaw cylinder lying on an end: with
    the lowest point alone as its floor row, each step rocked the disc so that its opposite rim went down, 6-10 mm
    into the floor (PlaCo: 2-4 frames of each range, solved again at 16 steps; pink: 1 frame of the first, 9.7 mm
    deep); its rim points' rows (`RIM_POINTS`) keep it out."""
    motion = load_motion(shared_or_skip(BVH_DIR / "lafan1_fallAndGetUp2_subject2.bvh"))
    report = QualityReport.from_dict(retarget(motion, h1, *frames, backend=backend,
                                              check_self_collisions=False).diagnostics)
    assert report.floor_penetration_frames == 0 and report.floor_penetration_max_m < FLOOR_CONTACT_M
