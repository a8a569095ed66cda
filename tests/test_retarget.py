"""Retargeting real human falls onto NAO and H1: limits, floor, speeds, coupling, backend agreement."""

from __future__ import annotations

import json
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from conftest import BVH_DIR, shared_or_skip

from retarget.mocap.falls import choose_fall, find_falls
from retarget.mocap.motion import load_motion
from retarget.retargeting.pipeline import retarget, sequence_frame_positions
from retarget.retargeting.sequence import (
    export_sequence,
    extract_keyframes,
    keyframe_sequence,
    load_sequence,
    save_sequence,
)
from retarget.retargeting.targets import standing_pelvis_height
from retarget.robots.model import load_robot
from retarget.robots.pinocchio_model import robot_height

FILES = sorted(p.name for p in BVH_DIR.glob("*.bvh")) or ["missing.bvh"]


@cache
def _motion(name: str):
    return load_motion(shared_or_skip(BVH_DIR / name))


@cache
def _seq(name: str, robot: str, backend: str):
    m = _motion(name)
    first, last = choose_fall(m, find_falls(m))
    return retarget(m, load_robot(robot), first, last, backend=backend, check_self_collisions=backend == "placo")


@pytest.mark.parametrize("robot_name", ["nao", "h1"])
@pytest.mark.parametrize("name", FILES)
def test_every_fall_retargets_within_limits_and_above_the_floor(name, robot_name):
    robot = load_robot(robot_name)
    seq = _seq(name, robot_name, "placo")
    d = seq.diagnostics
    q = seq.targets
    assert d["joint_limit_violations"] == 0
    assert (q >= robot.lower - 1e-12).all() and (q <= robot.upper + 1e-12).all()
    assert d["lowest_point_after_lift_m"] > -0.005
    assert d["speed_limit_violations"] == 0
    speeds = np.abs(np.diff(q, axis=0)) / np.diff(seq.times)[:, None]
    assert (speeds <= robot.speed_limit * (1 + 1e-6)).all()
    for follower, leader in robot.couplings:
        np.testing.assert_allclose(q[:, robot.index(follower)], q[:, robot.index(leader)], atol=1e-6)
    # the robot follows the human: mean keypoint error below 15 % of the robot's height
    assert d["keypoint_error_m"]["mean"] < 0.15 * robot_height(robot)
    assert isinstance(d["self_collisions"], list)


@pytest.mark.parametrize("robot_name", ["nao", "h1"])
@pytest.mark.parametrize("name", FILES)
def test_placo_and_pink_agree(name, robot_name):
    """Bound reached: mean distance between the two solutions' task frames (pelvis, head, hands, feet)
    below 3 % of the robot's height on every clip (measured: at most 2.7 %, the CMU dive on H1; NAO at most
    1.7 %). Both respect the same hard limits."""
    robot = load_robot(robot_name)
    a, b = _seq(name, robot_name, "placo"), _seq(name, robot_name, "pink")
    assert b.diagnostics["joint_limit_violations"] == 0 and b.diagnostics["speed_limit_violations"] == 0
    dist = np.linalg.norm(sequence_frame_positions(robot, a) - sequence_frame_positions(robot, b), axis=2)
    assert dist.mean() < 0.03 * robot_height(robot)


def test_froude_time_scaling_and_override(nao):
    m = _motion(FILES[-1])
    first, last = choose_fall(m, find_falls(m))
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
    with pytest.raises(RetargetError, match="strictly increasing"):
        load_sequence(tmp_path / "b.json")
