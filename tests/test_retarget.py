"""Retargeting real human falls onto NAO and H1: limits, floor, own body, speeds, coupling, backend agreement; the
sequence file with its base trajectory and quality report; the IK backend registry; `retarget seed`."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from conftest import BVH_DIR, shared_or_skip

from retarget.conventions import quat_wxyz_from_matrix
from retarget.detector import Detector
from retarget.errors import RetargetError, RetargetWarning
from retarget.library.export import export_sequence
from retarget.mocap.falls import find_falls, reaction_frame
from retarget.mocap.motion import load_motion
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.contacts import GROUPS
from retarget.retargeting.ik import BACKENDS, FrameTargets, IKWeights
from retarget.retargeting.pipeline import (
    froude_time_scale,
    retarget,
    retarget_fall,
    retarget_file,
    sequence_frame_positions,
)
from retarget.retargeting.quality import (
    HELD_FRACTION,
    HELD_S,
    FloorContact,
    KeypointErrors,
    QualityReport,
    held_at_limits,
)
from retarget.retargeting.targets import standing_pelvis_height
from retarget.robots.geometry import SelfCollision
from retarget.robots.model import load_robot
from retarget.robots.pinocchio_model import robot_height
from retarget.sequence import (
    FallSequence,
    extract_keyframes,
    keyframe_sequence,
    load_sequence,
    save_sequence,
    sequence_to_dict,
)

FILES = sorted(p.name for p in BVH_DIR.glob("*.bvh")) or ["missing.bvh"]


@cache
def _motion(name: str):
    return load_motion(shared_or_skip(BVH_DIR / name))


@cache
def _seq(name: str, robot: str, backend: str) -> FallSequence:
    return retarget_fall(_motion(name), load_robot(robot), backend=backend,
                         check_self_collisions=backend == "placo").sequence


@pytest.mark.parametrize("robot_name", ["nao", "h1"])
@pytest.mark.parametrize("name", FILES)
def test_every_fall_retargets_within_limits_above_the_floor_and_clear_of_itself(name, robot_name):
    robot = load_robot(robot_name)
    seq = _seq(name, robot_name, "placo")
    report = QualityReport.from_dict(seq.diagnostics)
    q = seq.targets
    assert report.joint_limit_violations == 0
    assert (q >= robot.lower - 1e-12).all() and (q <= robot.upper + 1e-12).all()
    # the floor is a constraint of the IK: nothing is lifted afterwards, no shape is in the floor
    assert not report.floor_lifted and report.floor_penetration_frames == 0
    assert report.lowest_point_m > -0.005 and report.floor_penetration_max_m < 0.005
    # limbs come into contact no faster than the limit (1 % for the IK's linearisation)
    assert all(c.approach_speed_max <= 1.01 * report.max_floor_approach_speed for c in report.floor_contact.values())
    assert report.speed_limit_violations == 0
    speeds = np.abs(np.diff(q, axis=0)) / np.diff(seq.times)[:, None]
    assert (speeds <= robot.speed_limit * (1 + 1e-6)).all()
    for follower, leader in robot.couplings:
        np.testing.assert_allclose(q[:, robot.index(follower)], q[:, robot.index(leader)], atol=1e-6)
    # the robot follows the human: mean keypoint error below 15 % of the robot's height
    assert report.keypoint_error.mean < 0.15 * robot_height(robot)
    # self-collisions are avoided by the IK: the simulator's own collision model finds none
    assert report.self_collisions == () and report.self_collision_frames == 0


@pytest.mark.parametrize("robot_name", ["nao", "h1"])
@pytest.mark.parametrize("name", FILES)
def test_placo_and_pink_agree(name, robot_name):
    """Bound reached: mean distance between the two solutions' task frames (pelvis, head, hands, feet)
    below 3 % of the robot's height on every clip (measured: at most 2.0 %, the NAO on lafan1_pushAndFall1_subject1;
    H1 at most 0.6 %) but the CMU dive on the NAO, 7 % (measured 6.1 %): retargeted from its take-off, it asks the
    NAO to jump 0.5 m with its arms swung back, which neither solution reaches, each in its own way. Both respect the
    same hard limits."""
    robot = load_robot(robot_name)
    a, b = _seq(name, robot_name, "placo"), _seq(name, robot_name, "pink")
    pink_report = QualityReport.from_dict(b.diagnostics)
    assert pink_report.joint_limit_violations == 0 and pink_report.speed_limit_violations == 0
    assert pink_report.floor_penetration_frames == 0 and pink_report.floor_penetration_max_m < 0.005
    assert pink_report.self_collisions is None  # not checked
    dist = np.linalg.norm(sequence_frame_positions(robot, a) - sequence_frame_positions(robot, b), axis=2)
    bound = 0.07 if (name, robot_name) == ("cmu_90_16_fall_on_face_crop_120fps.bvh", "nao") else 0.03
    assert dist.mean() < bound * robot_height(robot)


def test_froude_time_scaling_and_override(nao):
    m = _motion(FILES[-1])
    first = find_falls(m)[0].onset
    seq = retarget(m, nao, first, first + 10, check_self_collisions=False)
    s = seq.provenance["parameters"]
    expected = np.sqrt(s["robot_pelvis_height_m"] / standing_pelvis_height(m))
    assert s["time_scale"] == pytest.approx(expected)
    np.testing.assert_allclose(np.diff(seq.times), m.frame_time * expected, rtol=1e-9)
    slow = retarget(m, nao, first, first + 10, time_scale=2.0, check_self_collisions=False)
    np.testing.assert_allclose(np.diff(slow.times), m.frame_time * 2.0, rtol=1e-9)


def test_sequence_round_trip_and_exports(tmp_path, nao):
    seq = _seq(FILES[-1], "nao", "placo")
    path = save_sequence(seq, tmp_path / "fall.json")
    back = load_sequence(path)
    np.testing.assert_allclose(back.targets, seq.targets, atol=1e-9)
    np.testing.assert_allclose(back.times, seq.times, atol=1e-9)
    assert back.joint_names == seq.joint_names and back.keyframes == seq.keyframes
    # the base trajectory is its own field of the file, kept exactly (the sequence holds it at the file's precision)
    assert "base_trajectory" in json.loads(path.read_text()) and "base_trajectory" not in back.provenance
    np.testing.assert_array_equal(back.base.position, seq.base.position)
    np.testing.assert_array_equal(back.base.quaternion_wxyz, seq.base.quaternion_wxyz)
    assert back.provenance["versions"]["placo"] == "0.10.2"
    assert back.provenance["inputs"]["motion"]["sha256"]
    csv_text = export_sequence(seq, tmp_path / "fall.csv").read_text().splitlines()
    assert csv_text[0].split(",") == ["time_s", *seq.joint_names]
    assert len(csv_text) == len(seq.times) + 1
    timeline = json.loads(export_sequence(seq, tmp_path / "fall.naoqi.json").read_text())
    assert "RHipYawPitch" not in timeline["names"] and len(timeline["names"]) == nao.n - 1
    for times, angles in zip(timeline["timeLists"], timeline["angleLists"]):
        assert times[0] > 0 and np.all(np.diff(times) > 0) and len(times) == len(angles)


def test_keyframes_keep_the_error_under_the_bound():
    seq = _seq(FILES[-1], "nao", "placo")
    for bound in (0.02, 0.1):
        keys = extract_keyframes(seq, max_error=bound)
        reduced = keyframe_sequence(seq, keys)
        err = np.abs(reduced.sample(seq.times) - seq.targets).max()
        assert err <= bound + 1e-12
    assert len(extract_keyframes(seq, max_error=0.1)) <= len(extract_keyframes(seq, max_error=0.02))
    assert len(extract_keyframes(seq, count=5)) == 5


def test_corrupt_sequence_file_is_reported(tmp_path):
    from retarget.errors import RetargetError

    (tmp_path / "a.json").write_text('{"format": "retarget-fall/1", "robot": "nao"}')
    with pytest.raises(RetargetError, match="missing field 'joint_names'"):
        load_sequence(tmp_path / "a.json")
    seq = _seq(FILES[-1], "nao", "placo")
    bad = replace(seq, keyframes=())
    save_sequence(bad, tmp_path / "b.json")
    d = json.loads((tmp_path / "b.json").read_text())
    d["times"][3] = d["times"][2]
    (tmp_path / "b.json").write_text(json.dumps(d))
    with pytest.raises(RetargetError, match="is not after the one before it"):
        load_sequence(tmp_path / "b.json")


def test_a_file_with_the_base_in_its_provenance_still_reads(tmp_path, nao):
    """Files written before the base trajectory had its own field kept it in the provenance."""
    seq = _seq(FILES[-1], "nao", "placo")
    d = sequence_to_dict(seq)
    d["provenance"]["base_trajectory"] = d.pop("base_trajectory")
    (tmp_path / "older.json").write_text(json.dumps(d))
    back = load_sequence(tmp_path / "older.json")
    assert "base_trajectory" not in back.provenance
    np.testing.assert_array_equal(back.base.position, seq.base.position)
    # the same robot poses, but for the file's 1e-9 rad on the joint targets
    np.testing.assert_allclose(sequence_frame_positions(nao, back), sequence_frame_positions(nao, seq), atol=1e-8)
    assert sequence_to_dict(back) == sequence_to_dict(seq)  # saved again, it has the current layout


def test_keyframes_keep_their_base_and_a_designed_sequence_has_none(tmp_path, nao):
    seq = _seq(FILES[-1], "nao", "placo")
    keys = (0, 5, len(seq.times) - 1)
    ks = keyframe_sequence(seq, keys)
    np.testing.assert_array_equal(ks.base.quaternion_wxyz, seq.base.quaternion_wxyz[list(keys)])
    with pytest.raises(ValueError, match="base trajectory has"):
        replace(seq, times=seq.times[:3], targets=seq.targets[:3])
    designed = FallSequence(nao.name, nao.joint_names, np.array([0.0, 0.5]), np.tile(nao.standing, (2, 1)))
    assert "base_trajectory" not in sequence_to_dict(designed)
    assert load_sequence(save_sequence(designed, tmp_path / "designed.json")).base is None
    with pytest.raises(RetargetError, match="no base trajectory"):
        sequence_frame_positions(nao, designed)
    d = sequence_to_dict(seq)
    del d["base_trajectory"]["quaternion_wxyz"]
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(RetargetError, match="base_trajectory: missing field 'quaternion_wxyz'"):
        load_sequence(tmp_path / "bad.json")


def _report(**changes) -> QualityReport:
    errors = KeypointErrors((0.01, 0.02, 0.03), (0.02, 0.03, 0.04), 0.04, 0.02, {"pelvis": 0.01, "head": 0.04})
    contact = {"hands": FloorContact(1, 2, 1, 0.5), "feet": FloorContact(3, 3, 3, 0.25),
               "body": FloorContact(0, 1, 0, 0.0)}
    report = QualityReport(frames=3, dt_s=0.01, keypoint_error=errors, joint_limit_violations=0,
                           joint_limit_margin_min_rad={"A": 0.5, "B": 0.01234},
                           peak_speed_over_limit={"A": 0.5, "B": 1.25}, speed_limit_violations=2,
                           floor_penetration_max_m=0.0123, floor_penetration_frames=2,
                           lowest_point_m=-0.0123, ik_seconds=0.5, ik_frames_per_second=6.0,
                           self_collisions=(SelfCollision(("LThigh", "RThigh"), 2, 1),), self_collision_frames=2,
                           floor_contact=contact, max_floor_approach_speed=1.0)
    return replace(report, **changes)


def test_quality_report_round_trip_and_summary(tmp_path):
    seq = _seq(FILES[-1], "nao", "placo")
    report = QualityReport.from_dict(seq.diagnostics)
    assert json.dumps(report.as_dict()) == json.dumps(dict(seq.diagnostics))  # the file's JSON, key order included
    assert QualityReport.from_dict(_report().as_dict()) == _report()
    unchecked = QualityReport.from_dict(_report(self_collisions=None, self_collision_frames=None).as_dict())
    assert unchecked.self_collisions is None and unchecked.self_collision_frames is None
    assert _report().summary_lines() == [
        "keypoint error after scaling: mean 20.0 mm, worst 40.0 mm (head)",
        "joint-limit violations: 0; smallest margin 0.0123 rad",
        "peak joint speed: 1.25 × limit (B); speed-limit violations: 2",
        "floor: deepest point 12.3 mm below, 2 frames more than 5 mm; lowest point -12.3 mm",
        "frames on the floor, robot/human (both): hands 1/2 (1), feet 3/3 (3), body 0/1 (0)",
        "fastest speed into the floor: hands 0.50, feet 0.25, body 0.00 m/s (limit 1.00 m/s)",
        "self-collisions: LThigh–RThigh (2 frames) in 2 frames",
    ]
    assert _report(self_collisions=(), self_collision_frames=0).summary_lines()[-1] == "self-collisions: none"
    d = _report().as_dict()
    del d["speed_limit_violations"]
    with pytest.raises(RetargetError, match="diagnostics: the quality report lacks field 'speed_limit_violations'"):
        QualityReport.from_dict(d, tmp_path / "fall.json")


def test_retarget_file_finds_chooses_and_retargets_the_fall(nao):
    motion = load_motion(shipped_clip())
    run = retarget_fall(motion, nao, check_self_collisions=False)
    falls = find_falls(motion)
    fall = falls[0]
    react = reaction_frame(motion, fall, froude_time_scale(motion, nao))
    assert react is not None and fall.onset <= react < fall.impact
    # from where the human's trunk would fire the robot's detector (its latency after), to the fall's end
    assert run.falls == tuple(falls) and (run.first, run.last) == (react, fall.end + 1)
    used = run.sequence.provenance["human_fall"]
    assert used["frames"] == [run.first, run.last] and used["fall"] == fall.as_dict()
    assert used["reaction_frame"] == react and used["aligned_to_detector"]
    assert used["times_s"] == pytest.approx([run.first * motion.frame_time, fall.end_s], abs=1e-6)
    later = reaction_frame(motion, fall, froude_time_scale(motion, nao), Detector(tilt_deg=60.0, rate=1e9))
    assert react < later < fall.impact  # a detector that fires later starts the sequence later
    assert run.quality.frames == run.last - run.first == len(run.sequence.times)
    seq = retarget_file(shipped_clip(), nao, check_self_collisions=False)
    np.testing.assert_array_equal(seq.targets, run.sequence.targets)
    ranged = retarget_file(shipped_clip(), nao, start=0.2, end=0.3, backend="pink", time_scale=1.0,
                           check_self_collisions=False)
    params = ranged.provenance["parameters"]
    assert params["frames"] == [24, 37] and params["backend"] == "pink" and params["time_scale"] == 1.0
    assert ranged.provenance["human_fall"] == {"frames": [24, 37], "times_s": pytest.approx([0.2, 0.3], abs=1e-5)}
    with pytest.raises(RetargetError, match="fall 1 does not exist: 1 falls found"):
        retarget_fall(motion, nao, fall_index=1)


class StandingIK:
    """A backend added through the registry: the standing posture, carried by the pelvis target."""

    name = "standing"

    def __init__(self, robot, weights=None) -> None:
        self.robot = robot

    def reset(self, p_world_base: np.ndarray, R_world_base: np.ndarray, q: np.ndarray) -> None:
        assert p_world_base.shape == (3,) and R_world_base.shape == (3, 3) and q.shape == (self.robot.n,)

    def solve(self, targets: FrameTargets, dt: float, iterations: int = 2):
        assert targets.pelvis_pos.shape == (3,) and targets.left_foot_rot.shape == (3, 3)
        assert targets.touching.shape == (len(GROUPS),) and targets.touching.dtype == bool
        return targets.pelvis_pos.copy(), quat_wxyz_from_matrix(targets.pelvis_rot), self.robot.standing.copy()


def test_a_backend_added_to_the_registry_is_used(nao, monkeypatch):
    from retarget.retargeting.targets import human_targets

    monkeypatch.setitem(BACKENDS, "standing", f"{__name__}:StandingIK")
    motion = load_motion(shipped_clip())
    seq = retarget(motion, nao, 40, 50, backend="standing", check_self_collisions=False)
    np.testing.assert_array_equal(seq.targets, np.tile(nao.standing, (10, 1)))
    targets, _ = human_targets(motion, nao, 40, 50)
    np.testing.assert_allclose(seq.base.position[:, :2], targets.pelvis_pos[:, :2], atol=1e-6)
    assert seq.provenance["parameters"]["backend"] == "standing"
    with pytest.raises(RetargetError, match="unknown IK backend 'nope'"):
        retarget(motion, nao, backend="nope")


def test_seed_command(tmp_path):
    cli = [sys.executable, "-m", "retarget.cli", "seed", str(shipped_clip())]
    res = subprocess.run([*cli, "--robot", "nao", "--keyframes", "6", "-o", str(tmp_path / "fall.json")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "1 fall(s) found" in res.stdout and "retargeted frames 6..108 onto nao with placo" in res.stdout
    assert "joint-limit violations: 0" in res.stdout and "0 frames more than 5 mm" in res.stdout
    seq = load_sequence(tmp_path / "fall.json")
    assert len(seq.keyframes) == 6 and len(seq.base.position) == len(seq.times) == 103
    res = subprocess.run([*cli, "--list", "-o", str(tmp_path / "listed.json")], capture_output=True, text=True)
    assert res.returncode == 0 and "[0]" in res.stdout and not (tmp_path / "listed.json").exists()
    res = subprocess.run([*cli, "--backend", "nope"], capture_output=True, text=True)
    assert res.returncode == 2 and "'placo'" in res.stderr and "'pink'" in res.stderr


def test_a_task_frame_held_far_at_joint_limits_is_found_only_when_it_is(h1):
    """A span is held when a task frame stays more than HELD_FRACTION of the robot's height from its target for at
    least HELD_S s with a joint at its limit through it: a shorter or nearer span, or one with every joint free,
    is not."""
    dt, T, k = 0.02, 300, 4  # k: left_foot in TASK_FRAMES
    far = HELD_FRACTION * robot_height(h1) * 1.2
    err = np.full((T, 6), 0.01)
    q = np.tile(h1.standing, (T, 1))
    n = int(HELD_S / dt) + 5
    err[50:50 + n, k] = far
    knee = h1.index("left_knee_joint")
    q[40:60 + n, knee] = h1.upper[knee]
    spans = held_at_limits(h1, err, q, dt)
    assert [(s.frame, s.first, s.last, s.joints) for s in spans] == [("left_foot", 50, 50 + n, ("left_knee_joint",))]
    assert spans[0].error_m == pytest.approx(far)
    short = err.copy()
    short[50 + n - 10:50 + n, k] = 0.01
    assert held_at_limits(h1, short, q, dt) == ()
    assert held_at_limits(h1, np.minimum(err, 0.9 * far / 1.2), q, dt) == ()
    assert held_at_limits(h1, err, np.tile(h1.standing, (T, 1)), dt) == ()


def test_a_limb_held_against_its_limits_is_reported_and_warned(h1):
    """With a heavier head task (10 instead of 8) the H1's left leg folds against its hip, knee and ankle limits
    when the LAFAN1 subject gets up (frames 1030-1250 of lafan1_fallAndGetUp3_subject1) and stays 0.6 m from its
    target: the retarget warns, naming the clip and the frames, and the quality report keeps the spans (through its
    file's round trip); the default weights follow the human there and warn nothing."""
    motion = load_motion(shared_or_skip(BVH_DIR / "lafan1_fallAndGetUp3_subject1.bvh"))
    with pytest.warns(RetargetWarning, match=r"lafan1_fallAndGetUp3_subject1.bvh: frames \d+-\d+: the robot stops "
                                             r"following the human, held at joint limits"):
        seq = retarget(motion, h1, 1030, 1250, check_self_collisions=False,
                       weights=replace(IKWeights(), head_position=10.0))
    report = QualityReport.from_dict(seq.diagnostics)
    assert "left_foot" in {s.frame for s in report.held_at_limits}
    assert all({"left_knee_joint", "left_ankle_joint"} <= set(s.joints) for s in report.held_at_limits
               if s.frame == "left_foot")
    assert QualityReport.from_dict(json.loads(json.dumps(report.as_dict()))) == report
    assert any(line.startswith("held at joint limits:") for line in report.summary_lines())
    with warnings.catch_warnings():
        warnings.simplefilter("error", RetargetWarning)
        default = QualityReport.from_dict(retarget(motion, h1, 1030, 1250, check_self_collisions=False).diagnostics)
    assert default.held_at_limits == ()
    older = {k: v for k, v in default.as_dict().items() if k != "held_at_limits"}
    assert QualityReport.from_dict(older).held_at_limits is None
