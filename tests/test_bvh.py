"""BVH reading: known answers for every rotation order, real files, and a corpus of broken files."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
from bvh_fixtures import ORDERS, chain_bvh
from conftest import BVH_DIR, shared_or_skip

from retarget.errors import RetargetError
from retarget.mocap.bvh import BvhError, forward_kinematics, read_bvh
from retarget.mocap.falls import find_falls, foot_on_floor
from retarget.mocap.motion import load_motion, up_rotation
from retarget.mocap.skeleton import map_skeleton


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("variant", ["plain", "rotation_first", "six_channel_child"])
def test_global_positions_recovered_for_every_rotation_order(tmp_path, order, variant):
    path = tmp_path / f"{order}.bvh"
    truth = chain_bvh(path, order, root_rot_first=variant == "rotation_first",
                      six_channel_child=variant == "six_channel_child")
    pos, _ = forward_kinematics(read_bvh(path))
    assert pos.shape == truth["positions"].shape
    np.testing.assert_allclose(pos, truth["positions"], atol=1e-9, rtol=0)


def test_y_up_source_turns_z_up_right_handed():
    R = up_rotation("y")
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 0, 1])
    assert np.linalg.det(R) == pytest.approx(1.0)
    for up in ("x", "z", "-x", "-y", "-z"):
        R = up_rotation(up)
        v = np.zeros(3)
        v["xyz".index(up[-1])] = -1.0 if up.startswith("-") else 1.0
        np.testing.assert_allclose(R @ v, [0, 0, 1], atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)


def _real(name: str):
    return shared_or_skip(BVH_DIR / name)


@pytest.mark.parametrize("name", sorted(p.name for p in BVH_DIR.glob("*.bvh")) or ["missing.bvh"])
def test_every_shared_file_parses_and_its_falls_are_found(name):
    path = _real(name)
    motion = load_motion(path)
    assert motion.source["up_axis"] == "y"
    assert motion.source["units"] == ("cmu" if name.startswith("cmu") else "cm")
    assert 1.5 < motion.leg_length / 0.5 < 2.0  # a human leg, 0.75-1.0 m
    falls = find_falls(motion)
    assert len(falls) >= (1 if name.startswith("cmu") else 3)
    on_floor = foot_on_floor(motion).any(axis=1)
    for f in falls:
        assert f.onset < f.impact <= f.end
        assert f.drop_m > 0.3
        # the onset is where balance goes, never in the air: a foot on the floor, and (in every file) balanced
        assert on_floor[f.onset] and f.onset_balanced
    if name.startswith("lafan1"):
        assert motion.frame_time == pytest.approx(1 / 30, rel=1e-4)
        # LAFAN1's root OFFSET equals the first frame's position: counting both would double the pelvis height
        assert 0.8 < motion.kp("pelvis")[0, 2] < 1.05


def test_cmu_frame_time_without_leading_zero():
    data = read_bvh(_real("cmu_90_16_fall_on_face_crop_120fps.bvh"))
    assert data.frame_time == pytest.approx(0.0083333)
    assert data.values.shape == (125, 96)


def _lafan_text() -> str:
    return _real("lafan1_pushAndFall1_subject1.bvh").read_text()


def test_namespace_prefixes_and_biovision_names(tmp_path):
    text = _lafan_text()
    mixamo = text
    for n in ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot", "Head",
              "LeftArm", "LeftForeArm", "LeftHand", "RightArm", "RightForeArm", "RightHand", "LeftShoulder",
              "RightShoulder", "Spine2", "Spine1", "Neck", "LeftToe", "RightToe"):
        for kind in ("JOINT", "ROOT"):
            mixamo = mixamo.replace(f"{kind} {n}\n", f"{kind} mixamorig:{n}\n")
    (tmp_path / "mixamo.bvh").write_text(mixamo)
    m = load_motion(tmp_path / "mixamo.bvh")
    assert m.source["mapping"]["l_shoulder"] == "mixamorig:LeftArm"
    # Biovision style: LeftCollar (clavicle), LeftShoulder (upper arm), LeftElbow, LeftWrist, LeftHip/Knee/Ankle
    bio = text
    for side in ("Left", "Right"):
        for old, new in (("Shoulder", "Collar"), ("Arm", "Shoulder"), ("ForeArm", "Elbow"), ("Hand", "Wrist"),
                         ("UpLeg", "Hip"), ("Leg", "Knee"), ("Foot", "Ankle")):
            bio = bio.replace(f"JOINT {side}{old}\n", f"JOINT {side}{new}\n")
    (tmp_path / "bio.bvh").write_text(bio)
    mb = load_motion(tmp_path / "bio.bvh")
    assert mb.source["mapping"]["l_shoulder"] == "LeftShoulder"
    assert mb.source["mapping"]["l_hip"] == "LeftHip"
    ref = load_motion(_real("lafan1_pushAndFall1_subject1.bvh"))
    for key in ("l_shoulder", "l_elbow", "l_wrist", "l_hip", "l_knee", "l_ankle"):
        np.testing.assert_allclose(mb.kp(key), ref.kp(key), atol=1e-12)


def test_units_override_and_up_override():
    path = _real("lafan1_pushAndFall1_subject1.bvh")
    cm = load_motion(path)
    m = load_motion(path, units="m")
    assert m.source["units"] == "m"
    assert m.leg_length == pytest.approx(cm.leg_length * 100, rel=1e-9)
    with pytest.raises(RetargetError, match="unknown units"):
        load_motion(path, units="furlong")


def test_unknown_skeleton_lists_unplaced_names_and_how_to_map(tmp_path):
    names = ("Root", "Thing1", "Thing2", "Bar", "Baz")
    with pytest.raises(RetargetError) as exc:
        map_skeleton(names, source=tmp_path / "x.bvh")
    msg = str(exc.value)
    assert "cannot place keypoints pelvis, head" in msg or "cannot place keypoints head" in msg
    assert "Thing1" in msg and "--mapping" in msg
    mapping = {"pelvis": "Root", "head": "Bar"}
    (tmp_path / "map.json").write_text(json.dumps(mapping))
    with pytest.raises(RetargetError, match="cannot place keypoints l_shoulder"):
        map_skeleton(names, tmp_path / "map.json")
    (tmp_path / "bad.json").write_text(json.dumps({"pelvis": "Nope"}))
    with pytest.raises(RetargetError, match="names joint 'Nope', which the skeleton lacks"):
        map_skeleton(names, tmp_path / "bad.json")


def test_user_mapping_overrides(tmp_path):
    path = _real("lafan1_pushAndFall1_subject1.bvh")
    (tmp_path / "map.json").write_text(json.dumps({"chest": "Spine"}))
    m = load_motion(path, mapping=tmp_path / "map.json")
    assert m.source["mapping"]["chest"] == "Spine"


GOOD = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.01
0 90 0 0 0 0 0 0 0
0 90 0 0 0 0 1 2 3
0 90 0 0 0 0 4 5 6
"""


def _edit(text: str, old: str, new: str, count: int = 1) -> str:
    assert old in text
    return text.replace(old, new, count)


BROKEN = {
    "truncated_row": (lambda t: t.rstrip("\n")[:-4] + "\n", "line 21", "truncated motion: the last row has"),
    "missing_rows": (lambda t: _edit(t, "Frames: 3", "Frames: 9"), "line", "truncated motion: the header says 9"),
    "too_many_rows": (lambda t: _edit(t, "Frames: 3", "Frames: 1"), "line 17", "the header says 1 frames but 3"),
    "wrong_channel_count": (lambda t: _edit(t, "CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), "line 9",
                            "CHANNELS says 4 but lists 3"),
    "row_wrong_length": (lambda t: _edit(t, "0 90 0 0 0 0 1 2 3", "0 90 0 0 0 0 1 2"), "line 20",
                         "a motion row has 8 values"),
    "nan_value": (lambda t: _edit(t, "0 90 0 0 0 0 4 5 6", "0 90 0 0 0 0 4 nan 6"), "line 21",
                  "joint 'Spine'"),
    "not_a_number": (lambda t: _edit(t, "0 90 0 0 0 0 4 5 6", "0 90 0 0 0 0 4 x 6"), "line 21", "not a number"),
    "unbalanced_braces": (lambda t: _edit(t, "  }\n}\nMOTION", "  }\nMOTION"), "line", "MOTION before the hierarchy"),
    "missing_offset": (lambda t: _edit(t, "    OFFSET 0 10 0\n    CHANNELS", "    CHANNELS"), "line 13",
                       "joint 'Spine' has no OFFSET"),
    "joint_outside_root": (lambda t: "HIERARCHY\nJOINT X\n{\n}\n", "line 2", "JOINT outside any ROOT"),
    "no_hierarchy": (lambda t: "hello\n", "line 1", "expected HIERARCHY"),
    "no_motion": (lambda t: t.split("MOTION")[0], "line", "no MOTION section"),
    "bad_frame_time": (lambda t: _edit(t, "Frame Time: 0.01", "Frame Time: -1"), "line 18", "Frame Time must be"),
    "bad_channel_name": (lambda t: _edit(t, "CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"), "line 9",
                         "unsupported channels"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_files_get_their_documented_error(tmp_path, case):
    edit, where, what = BROKEN[case]
    path = tmp_path / f"{case}.bvh"
    path.write_text(edit(GOOD))
    with pytest.raises(BvhError) as exc:
        read_bvh(path)
    msg = str(exc.value)
    assert str(path) in msg and where in msg and what in msg, msg


def test_header_count_off_by_one_warns_and_uses_the_rows(tmp_path):
    path = tmp_path / "off.bvh"
    path.write_text(_edit(GOOD, "Frames: 3", "Frames: 4"))
    with pytest.warns(UserWarning, match="header says 4 frames, 3 rows follow"):
        data = read_bvh(path)
    assert data.values.shape == (3, 9)
    path.write_text(_edit(GOOD, "Frames: 3", "Frames: 2"))
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        assert read_bvh(path).values.shape == (3, 9)


def test_binary_and_missing_files(tmp_path):
    (tmp_path / "bin.bvh").write_bytes(b"\x89PNG\x00\xff\xfe")
    with pytest.raises(BvhError, match="cannot read file"):
        read_bvh(tmp_path / "bin.bvh")
    with pytest.raises(BvhError, match="file not found"):
        read_bvh(tmp_path / "none.bvh")


def test_cli_reports_a_broken_file_without_traceback(tmp_path):
    path = tmp_path / "broken.bvh"
    path.write_text(BROKEN["nan_value"][0](GOOD))
    res = subprocess.run([sys.executable, "-m", "retarget.cli", "seed", str(path)], capture_output=True, text=True)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    assert f"{path}: line 21" in res.stderr


def test_motion_file_round_trip_and_errors(tmp_path):
    from retarget.mocap.motion import save_motion

    m = load_motion(_real("cmu_90_16_fall_on_face_crop_120fps.bvh"))
    save_motion(m, tmp_path / "m.motion.json")
    back = load_motion(tmp_path / "m.motion.json")
    np.testing.assert_allclose(back.positions, m.positions, atol=1e-9)
    assert back.names == m.names and dict(back.keypoints) == dict(m.keypoints)
    assert back.frame_time == m.frame_time
    (tmp_path / "bad.motion.json").write_text('{"format": "retarget-motion/1",\n "names": [}')
    with pytest.raises(RetargetError, match="line 2 column"):
        load_motion(tmp_path / "bad.motion.json")
    (tmp_path / "other.motion.json").write_text('{"format": "x"}')
    with pytest.raises(RetargetError, match="not a motion file"):
        load_motion(tmp_path / "other.motion.json")
