"""Pinocchio, PlaCo and MuJoCo models built from one URDF agree, and the MuJoCo robot behaves physically."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import tiny_meta, write_robot
from scipy.spatial.transform import Rotation

from retarget.errors import RobotFileError
from retarget.robots.model import load_robot
from retarget.robots.mujoco_model import MjIndex, mujoco_model, servo_controls, servo_gains, standing_state
from retarget.robots.pinocchio_model import pinocchio_model, placo_robot, to_pin_q


def _random_config(robot, rng):
    q = rng.uniform(robot.lower, robot.upper)
    for follower, leader in robot.couplings:
        q[robot.index(follower)] = q[robot.index(leader)]
    quat = Rotation.random(random_state=rng).as_quat()  # x y z w
    return rng.normal(size=3), np.array([quat[3], *quat[:3]]), q


def test_pinocchio_and_mujoco_agree_on_every_joint_and_frame(robot):
    model_pin = pinocchio_model(robot)
    data_pin = model_pin.createData()
    model_mj = mujoco_model(robot)
    data_mj = mujoco.MjData(model_mj)
    idx = MjIndex.of(model_mj, robot)
    frames = sorted(set(robot.frames.values()) | {p.link for p in robot.valuable_parts}
                    | {j.child for j in robot.fixed_joints})
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(50):
        pos, quat, q = _random_config(robot, rng)
        data_mj.qpos[:3], data_mj.qpos[3:7] = pos, quat
        data_mj.qpos[idx.qpos] = q
        mujoco.mj_kinematics(model_mj, data_mj)
        qpin = to_pin_q(robot, model_pin, pos, quat, q)
        pin.framesForwardKinematics(model_pin, data_pin, qpin)
        for j in robot.joints:
            p_pin = data_pin.oMi[model_pin.getJointId(j.name)].translation
            p_mj = data_mj.xanchor[model_mj.joint(j.name).id]
            worst = max(worst, np.abs(p_pin - p_mj).max())
            # the joint-wrench site's z axis is the joint axis
            z_site = data_mj.site_xmat[model_mj.site(f"jsite:{j.name}").id].reshape(3, 3)[:, 2]
            np.testing.assert_allclose(z_site, data_mj.xaxis[model_mj.joint(j.name).id], atol=1e-9)
        for link in frames:
            M = data_pin.oMf[model_pin.getFrameId(link, pin.FrameType.BODY)]
            b = model_mj.body(link).id
            worst = max(worst, np.abs(M.translation - data_mj.xpos[b]).max())
            np.testing.assert_allclose(M.rotation, data_mj.xmat[b].reshape(3, 3), atol=1e-9)
    assert worst < 1e-6


def test_mujoco_inertias_and_limits_come_from_the_urdf(robot):
    model = mujoco_model(robot)
    assert mujoco.mj_getTotalmass(model) == pytest.approx(robot.mass, rel=1e-12)
    for j, servo in zip(robot.joints, robot.servos):
        jid = model.joint(j.name).id
        assert tuple(model.jnt_range[jid]) == pytest.approx((j.lower, j.upper), abs=1e-12)
        # the servo's torque limit clamps the sum of the joint's servo actuators (not MuJoCo's URDF effort cap)
        assert tuple(model.jnt_actfrcrange[jid]) == (-servo.torque_limit, servo.torque_limit)
        assert model.jnt_actfrclimited[jid]


def test_placo_loads_the_same_robot(robot):
    placo_bot = placo_robot(robot)
    assert set(robot.joint_names) <= set(placo_bot.joint_names())


def _tilt_deg(quat_wxyz: np.ndarray) -> float:
    w, x, y, z = quat_wxyz
    return float(np.degrees(np.arccos(np.clip(Rotation.from_quat([x, y, z, w]).as_matrix()[2, 2], -1, 1))))


def test_stands_for_5_s_under_its_own_servos(robot):
    model = mujoco_model(robot)
    data = standing_state(model, robot)
    feet = [model.body(robot.frames[k]).id for k in ("left_foot", "right_foot")]
    feet0 = data.xpos[feet].copy()
    tilt = 0.0
    for _ in range(int(5.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        tilt = max(tilt, _tilt_deg(data.qpos[3:7]))
    assert tilt < 5.0
    assert np.abs(data.xpos[feet] - feet0).max() < 0.005  # feet stay put (m)
    assert all(w.number == 0 for w in data.warning)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_falls_when_pushed_hard_at_the_torso(robot, direction):
    model = mujoco_model(robot)
    data = standing_state(model, robot)
    torso = model.body(robot.frames["torso"]).id
    impulse = 1.5 * robot.mass  # N s: 1.5 m/s of whole-body speed
    duration = 0.1
    tilt = 0.0
    for _ in range(int(3.0 / model.opt.timestep)):
        data.xfrc_applied[torso, 0] = direction * impulse / duration if data.time < duration else 0.0
        mujoco.mj_step(model, data)
        tilt = max(tilt, _tilt_deg(data.qpos[3:7]))
    assert tilt > 60.0
    assert all(w.number == 0 for w in data.warning)


def test_nao_hip_yaw_pitch_is_one_motor(nao):
    model = mujoco_model(nao)
    assert "RHipYawPitch" not in [model.actuator(i).name for i in range(model.nu)]
    model.opt.gravity[:] = 0.0  # no load on the legs: the servo reaches its command
    data = standing_state(model, nao)
    idx = MjIndex.of(model, nao)
    targets = nao.standing[idx.motor_joint].copy()
    targets[list(idx.motor_joint).index(nao.index("LHipYawPitch"))] = -0.5
    data.ctrl[:] = servo_controls(idx, model.nu, targets, *servo_gains(nao, idx, "fall"))
    for _ in range(int(round(1.0 / model.opt.timestep))):
        mujoco.mj_step(model, data)
    ql, qr = data.qpos[idx.qpos[nao.index("LHipYawPitch")]], data.qpos[idx.qpos[nao.index("RHipYawPitch")]]
    assert ql < -0.3
    assert qr == pytest.approx(ql, abs=0.01)


def test_user_robot_folder_loads_through_the_same_path(tiny_robot_dir):
    r = load_robot(tiny_robot_dir)
    assert r.name == "tiny" and r.joint_names == ("hip_l", "knee_l", "hip_r", "knee_r")
    assert r.mass == pytest.approx(3.6)
    model = mujoco_model(r)
    # one servo per motor, as three actuators (command, stiffness, damping)
    assert len(MjIndex.of(model, r).motor_joint) == 4 and model.nu == 3 * 4
    assert model.sensor("force:knee_l").dim[0] == 3
    assert set(r.joint_names) <= set(placo_robot(r).joint_names())


@pytest.mark.parametrize("edit, message", [
    (lambda m: m.pop("frames"), "missing field 'frames'"),
    (lambda m: m["frames"].update(head="nose"), "frame 'head' is missing or names no URDF link"),
    (lambda m: m["standing"].pop("knee_r"), "missing joints ['knee_r']"),
    (lambda m: m["standing"].update(ankle_l=0.0), "unknown joints ['ankle_l']"),
    (lambda m: m["standing"].update(knee_l=3.0), "outside"),
    (lambda m: m["servo"]["default"].pop("kp"), "fields ['kp'] missing or negative"),
    (lambda m: m.update(format="v0"), "unknown format"),
    (lambda m: m.update(root_link="thigh_l"), "root_link is 'thigh_l'"),
    (lambda m: m["damage"]["default_thresholds"].pop("axial"), "default_thresholds needs positive numbers"),
])
def test_broken_robot_json_names_file_and_field(tmp_path, edit, message):
    meta = tiny_meta()
    edit(meta)
    folder = write_robot(tmp_path / "bad", meta)
    with pytest.raises(RobotFileError) as exc:
        load_robot(folder)
    assert message in str(exc.value)
    assert str(folder / "robot.json") in str(exc.value)


def test_urdf_missing_a_joint_is_reported(tmp_path):
    folder = write_robot(tmp_path / "bad")
    urdf = (folder / "tiny.urdf").read_text()
    start = urdf.index('<joint name="knee_r"')
    (folder / "tiny.urdf").write_text(urdf[:start] + urdf[urdf.index("</joint>", start) + 8:])
    with pytest.raises(RobotFileError, match=r"links \['foot_r'\] are attached by no joint"):
        load_robot(folder)


@pytest.mark.parametrize("urdf, message", [
    ("<robot><link", "cannot read URDF"),
    ('<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/>'
     '<child link="b"/><axis xyz="0 1 0"/></joint></robot>', "<limit> needs lower, upper, effort and velocity"),
    ('<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="c"/>'
     '<axis xyz="0 1 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>',
     "names link 'c', which the URDF does not define"),
    ('<robot name="x"><link name="a"><collision><geometry><cone radius="1"/></geometry></collision></link>'
     '</robot>', "only box, sphere, cylinder, capsule, mesh shapes"),
    ('<robot name="x"><link name="a"><collision><geometry><mesh filename="a.stl"/></geometry></collision></link>'
     '</robot>', r"tiny\.urdf: link 'a' collision 0: cannot read mesh file '.*/a\.stl'"),
    ('<robot name="x"><link name="a"><collision><geometry><mesh filename="package://x/a.stl"/></geometry>'
     '</collision></link></robot>', "mesh filename 'package://x/a.stl' is not a path"),
    ('<robot name="x"><link name="a"><collision><geometry><mesh filename="a.dae"/></geometry></collision></link>'
     '</robot>', "neither STL nor OBJ"),
])
def test_broken_urdf_is_reported(tmp_path, urdf, message):
    folder = write_robot(tmp_path / "bad", urdf=urdf)
    with pytest.raises(RobotFileError, match=message):
        load_robot(folder)


def test_invalid_json_gives_line_and_column(tmp_path):
    folder = write_robot(tmp_path / "bad")
    (folder / "robot.json").write_text('{"format": "retarget-robot/1",\n "name": }')
    with pytest.raises(RobotFileError, match="line 2 column"):
        load_robot(folder)
    json.loads('{"ok": 1}')
