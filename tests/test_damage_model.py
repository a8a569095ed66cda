"""The damage model's trustworthiness: unit-free objective, self-collisions, floors, time step, servo model."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.damage.evaluate import evaluate_named
from retarget.damage.objective import objective, unit_free_objective
from retarget.robots.pinocchio_model import damage_scales, robot_height, standing_com_height
from retarget.sim.scenarios import scenario


@pytest.fixture(scope="module")
def nao_falls(nao):
    """Two real falls of the NAO: no reaction and limp, pushed backwards."""
    return [evaluate_named(nao, scenario("push-back"), r).damage for r in ("hold", "limp")]


def test_unit_free_ratios_do_not_change_with_the_unit_of_impulse(nao, nao_falls):
    a, b = (d.impulses[[d.joints.index(j) for j in d.objective_joints]] for d in nao_falls)
    s = damage_scales(nao)
    ratio = unit_free_objective(a, s) / unit_free_objective(b, s)
    for c in (1e-3, 1000.0):
        assert unit_free_objective(c * a, s) / unit_free_objective(c * b, s) == pytest.approx(ratio, rel=1e-12)
    # the paper's f does change: its worst-joint terms grow as c^1.5
    paper = objective(a) / objective(b)
    assert abs(objective(1000 * a) / objective(1000 * b) - paper) > 1e-3 * paper


def test_unit_free_objective_is_the_reports(nao, nao_falls):
    d = nao_falls[0]
    idx = [d.joints.index(j) for j in d.objective_joints]
    assert d.objective_unit_free == pytest.approx(unit_free_objective(d.impulses[idx], damage_scales(nao)))
    assert d.params["unit_free"]["force_scale_N_s"] == pytest.approx(damage_scales(nao)[0])


def test_damage_scales_are_the_robots_toppling_momentum(robot):
    h = standing_com_height(robot)
    assert 0.3 * robot_height(robot) < h < 0.7 * robot_height(robot)
    p, L = damage_scales(robot)
    assert p == pytest.approx(robot.mass * np.sqrt(9.81 * h))
    assert L == pytest.approx(p * h)


# the convergence study (benchmarks/bench_convergence.py writes docs/convergence.md and .json). One rollout of a fall is
# not a measurement (a 1 % change of the push moves a single fall's f by up to 30 % at a coarse step), so each result is
# the median over five pushes (0.96-1.04 m/s): at the default 0.5 ms step f, f* (within 2.6 %), the first-contact speed
# and the measures that converge (`CONVERGED`) of the hard-floor baselines are within 5 % of the 0.25 ms result; the
# NAO's rigid backward fall strikes head and torso in the same millisecond, so which is first (and its speed, 14.6 %
# off) flips with the step: its speed is not checked.
BASELINES = [(r, "hard", d, reaction)
             for r in ("nao", "h1") for d in ("back", "front") for reaction in ("hold", "limp")]
FAST = {("nao", "hard", "front", "hold"), ("h1", "hard", "front", "hold")}
FIRST_CONTACT_FLIPS = {("nao", "hard", "back", "hold")}


def _median_damage(robot, floor, direction, reaction, dt) -> dict[str, float]:
    """Per figure (f, f*, the first-contact speed and every measure of `CONVERGED`), its median over five pushes."""
    from retarget.damage.measures import CONVERGED

    ds = [evaluate_named(robot, scenario(f"push-{direction}", floor=floor, timestep=dt, speed=s), reaction).damage
          for s in (0.96, 0.98, 1.0, 1.02, 1.04)]
    figures = {k: [getattr(d, k) for d in ds] for k in ("objective", "objective_unit_free", "impact_speed")}
    figures |= {m: [d.measures[m] for d in ds] for m in sorted(CONVERGED)}
    return {k: float(np.median(v)) for k, v in figures.items()}


@pytest.mark.parametrize(("robot_name", "floor", "direction", "reaction"),
                         [pytest.param(*b, marks=() if b in FAST else pytest.mark.slow) for b in BASELINES])
def test_the_default_time_step_is_converged(robot_name, floor, direction, reaction):
    from retarget.robots.model import load_robot
    from retarget.robots.mujoco_model import DEFAULT_TIMESTEP

    robot = load_robot(robot_name)
    at = _median_damage(robot, floor, direction, reaction, DEFAULT_TIMESTEP)
    ref = _median_damage(robot, floor, direction, reaction, 0.00025)
    if (robot_name, floor, direction, reaction) in FIRST_CONTACT_FLIPS:
        del at["impact_speed"], ref["impact_speed"]
    off = {k: at[k] / ref[k] - 1 for k in at if ref[k] and abs(at[k] / ref[k] - 1) > 0.05}
    assert not off and all(at[k] == 0 for k in at if not ref[k]), off


def test_the_head_is_smoothed_and_differentiated_as_retarget_track_does(nao):
    """The simulated head's path at 500 fps gives the velocity, acceleration and jerk `retarget track --smoother
    savgol` gives for the same samples, and its impact measures are those the tracker computes from them."""
    from retarget.damage.measures import SAVGOL_ORDER, SAVGOL_WINDOW, FallContext, head_at_camera_rate
    from retarget.tracking.impact import impact_measures
    from retarget.tracking.smoothing import savgol

    fall = evaluate_named(nao, scenario("push-front"), "hold")
    r = fall.result
    path = head_at_camera_rate(FallContext(r, nao, r.times >= r.start_time, [], np.arange(0), np.zeros((nao.n, 4)),
                                           0.0))
    t = path["times"]
    assert np.diff(t) == pytest.approx(0.002, abs=1e-9)  # 500 fps
    tracked = np.stack([savgol(path["position"][:, k], t, SAVGOL_WINDOW, SAVGOL_ORDER)[0] for k in range(3)], -1)
    for k, name in enumerate(("velocity", "acceleration", "jerk"), start=1):
        scale = np.abs(tracked[k]).max()
        assert np.abs(path[name] - tracked[k]).max() <= 1e-9 * scale, name
    m = impact_measures(t, tracked[1], tracked[2], tracked[3], up=2)
    assert fall.damage.measures["head_jerk"] == pytest.approx(m["peak_jerk_m_s3"], rel=1e-9)
    assert fall.damage.measures["head_acceleration_impulse"] == pytest.approx(
        m["vertical_acceleration_impulse_m_s"], rel=1e-9)


def test_the_measures_compared_are_those_the_convergence_study_found_converged():
    """`CONVERGED` is docs/convergence.json's verdict (benchmarks/bench_convergence.py), which studied every
    registered measure; the report card compares falls on those only."""
    import json
    from pathlib import Path

    from retarget.damage.measures import CONVERGED, MEASURES

    study = json.loads((Path(__file__).resolve().parents[1] / "docs" / "convergence.json").read_text())
    assert set(study["converged"]) == CONVERGED
    assert set(study["converged"]) | set(study["not_converged"]) == set(MEASURES)
    assert all(study["worst_deviation"][m] <= study["tolerance"] for m in CONVERGED)
    assert all(not study["worst_deviation"][m] <= study["tolerance"] for m in study["not_converged"])
    assert all(MEASURES[m].converged for m in CONVERGED) and not any(MEASURES[m].converged for m in
                                                                     study["not_converged"])


ARM_URDF = """<?xml version="1.0"?>
<robot name="arm">
  <link name="body"><inertial><origin xyz="0 0 0.05"/><mass value="5.0"/>
    <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.075"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.3 0.3 0.1"/></geometry></collision></link>
  <link name="post"><inertial><origin xyz="0 0 0.05"/><mass value="0.2"/>
    <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.00002"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.02 0.02 0.1"/></geometry></collision></link>
  <link name="arm"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
    <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.0017" iyz="0" izz="0.0017"/></inertial>
    <collision><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.03 0.02"/></geometry></collision></link>
  <link name="head"><collision><origin xyz="-0.1 0 0.02"/><geometry><sphere radius="0.02"/></geometry></collision>
    </link>
  <link name="hand_l"/><link name="hand_r"/><link name="sole_l"/><link name="sole_r"/>
  <joint name="hinge1" type="revolute"><parent link="body"/><child link="post"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="50" velocity="10"/></joint>
  <joint name="hinge2" type="revolute"><parent link="post"/><child link="arm"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="50" velocity="10"/></joint>
  <joint name="head_fix" type="fixed"><parent link="body"/><child link="head"/><origin xyz="0 0 0.1"/></joint>
  <joint name="hl" type="fixed"><parent link="body"/><child link="hand_l"/><origin xyz="0 0.15 0.05"/></joint>
  <joint name="hr" type="fixed"><parent link="body"/><child link="hand_r"/><origin xyz="0 -0.15 0.05"/></joint>
  <joint name="sl" type="fixed"><parent link="body"/><child link="sole_l"/><origin xyz="0 0.1 0"/></joint>
  <joint name="sr" type="fixed"><parent link="body"/><child link="sole_r"/><origin xyz="0 -0.1 0"/></joint>
</robot>
"""


def test_self_contact_impulse_equals_the_momentum_change_of_a_limb_dropped_on_the_body(tmp_path):
    """An arm on a free hinge falls onto its own robot's body: the self-contact force the damage model reads
    (every contact of the arm minus its floor contacts) is the one that stopped it. Over the impact, its
    impulse equals the arm's momentum change minus what the hinge and gravity gave (within 2 %)."""
    import mujoco
    from conftest import tiny_meta, write_robot

    from retarget.robots import sensors
    from retarget.robots.model import load_robot
    from retarget.sim.result import link_motion_at
    from retarget.sim.rollout import simulate

    meta = {**tiny_meta(), "name": "arm", "urdf": "tiny.urdf",
            "frames": {"pelvis": "body", "torso": "body", "head": "head", "left_hand": "hand_l",
                       "right_hand": "hand_r", "left_foot": "sole_l", "right_foot": "sole_r"},
            "standing": {"hinge1": 0.0, "hinge2": -1.2},
            "servo": {"default": {"kp": 0.0, "kv": 0.0, "damping": 0.0, "armature": 0.0, "frictionloss": 0.0},
                      "joints": {"hinge1": {"kp": 200.0, "kv": 5.0}}}}
    robot = load_robot(write_robot(tmp_path / "arm", meta, ARM_URDF))
    res = simulate(robot, scenario("intentional", reaction="hold", after=0.6))
    model, dt = res.model, res.meta["timestep_s"]
    on_arm = -(res.sensor(sensors.any_contact("arm"))[:, sensors.CONTACT_FORCE]
               - res.sensor(sensors.floor_contact("arm"))[:, sensors.CONTACT_FORCE])  # (T, 3) N, world
    touching = np.linalg.norm(on_arm, axis=1) > 1e-6
    assert touching.any(), "the arm never hit the body"
    first = int(np.argmax(touching))
    a, b = first - 5, first + int(round(0.03 / dt))
    # the hinge's force on the arm (its sensor is in the joint site's frame) and gravity
    rows = np.arange(a, b + 1)
    R = link_motion_at(res, rows, "arm")["rot"]
    q = model.site_quat[model.site(sensors.joint_site("hinge2")).id]
    R_site = np.zeros(9)
    mujoco.mju_quat2Mat(R_site, q)
    F_hinge = np.einsum("tij,jk,tk->ti", R, R_site.reshape(3, 3), res.sensor(sensors.joint_force("hinge2"))[rows])
    m = model.body_mass[model.body("arm").id]
    gravity = m * model.opt.gravity
    # the arm's centre-of-mass velocity at the states before row a's step and after row b's
    data = mujoco.MjData(model)

    def v_com(state_row: int) -> np.ndarray:
        data.qpos[:], data.qvel[:] = res.state_qpos[state_row], res.state_qvel[state_row]
        mujoco.mj_forward(model, data)
        v6 = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, model.body("arm").id, v6, 0)
        return v6[3:]

    dp = m * (v_com(b) - v_com(a - 1))
    contact_impulse = on_arm[rows].sum(axis=0) * dt
    other = (F_hinge + gravity).sum(axis=0) * dt
    assert np.linalg.norm(contact_impulse) > 0.05  # a real impact (N s)
    np.testing.assert_allclose(contact_impulse, dp - other, rtol=0, atol=0.02 * np.linalg.norm(contact_impulse))
    # and the damage model reports it as a self-impact of the arm on the body
    from retarget.damage.score import score

    d = score(res, robot)
    assert any({i.link, i.partner} == {"arm", "body"} for i in d.self_impacts)


# documented in retarget/robots/mujoco_model.py (FLOORS) and docs/floors.md: mm at impact and lying at rest
SINK_MM = {("nao", "hard"): ((1.0, 5.0), (0.0, 0.1)), ("h1", "hard"): ((3.0, 9.0), (0.0, 0.1)),
           ("nao", "carpet"): ((10.0, 20.0), (0.5, 3.0)), ("h1", "carpet"): ((20.0, 45.0), (0.5, 3.0))}


@pytest.mark.parametrize(("robot_name", "floor"), list(SINK_MM))
def test_each_floor_sinks_as_documented(robot_name, floor):
    from retarget.robots.model import load_robot
    from retarget.sim.result import floor_penetration
    from retarget.sim.rollout import simulate

    res = simulate(load_robot(robot_name), scenario("push-back", floor=floor, reaction="hold", after=3.0))
    T = len(res.times)
    impact = floor_penetration(res, range(0, T, 4)).max() * 1000
    rest = floor_penetration(res, range(T - int(0.1 / res.meta["timestep_s"]), T, 10)).mean() * 1000
    (lo, hi), (rlo, rhi) = SINK_MM[(robot_name, floor)]
    assert lo <= impact <= hi
    assert rlo <= rest <= rhi


def test_the_spread_covers_the_uncertainty_set_and_its_nominal_is_the_plain_score(nao):
    from retarget.damage.spread import spread
    from retarget.sim.uncertainty import uncertainty_set

    scen = scenario("push-back")
    labels = [lab for lab, _ in uncertainty_set(scen)]
    assert len(labels) == 15 and labels[0] == "nominal"
    s = spread(nao, scen, "limp")
    assert s.labels == tuple(labels)
    plain = evaluate_named(nao, scen, "limp").damage  # the single path: the batched variants give the same numbers
    assert s.falls[0].objective == plain.objective and s.falls[0].objective_unit_free == plain.objective_unit_free
    assert s.baselines[0].objective == evaluate_named(nao, scen, "hold").damage.objective
    r = s.ratio_unit_free
    assert r.min <= s.baselines[0].objective_unit_free / s.falls[0].objective_unit_free <= r.max
    assert r.min < r.median < r.max  # the variants do move the damage
    assert all(d.status == "ok" for d in s.falls + s.baselines)


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
def test_spreads_share_one_baseline_and_give_each_fall_its_own_spread(nao):
    from retarget.damage.spread import spread, spreads

    scen = scenario("push-back")
    both = spreads(nao, scen, {"limp": "limp", "hold": "hold"})
    alone = spread(nao, scen, "limp")
    assert [d.objective for d in both["limp"].falls] == [d.objective for d in alone.falls]
    assert [h.objective for h in both["limp"].baselines] == [h.objective for h in alone.baselines]
    assert both["hold"].ratio_unit_free.min == both["hold"].ratio_unit_free.max == 1.0  # the baseline against itself


def test_the_armature_variants_scale_every_joint_s_reflected_rotor_inertia(nao):
    from retarget.sim.rollout import scenario_model
    from retarget.sim.uncertainty import ARMATURE_SCALES, uncertainty_set

    scen = scenario("push-back")
    nominal = scenario_model(nao, scen).dof_armature.copy()
    assert nominal[6:].min() > 0 and not nominal[:6].any()  # the joints' armature; the free joint has none
    variants = dict(uncertainty_set(scen))
    for s in ARMATURE_SCALES:
        v = variants[f"armature x{s:g}"]
        assert v.armature_scale == s and v.as_dict()["armature_scale"] == s
        assert scenario_model(nao, v).dof_armature == pytest.approx(s * nominal, rel=1e-12)
    assert "armature_scale" not in scen.as_dict()  # a default field is not written: older records read the same


@pytest.mark.parametrize("height", [0.05, 0.2])
def test_a_drop_lands_the_feet_at_the_free_fall_speed(nao, height):
    d = evaluate_named(nao, scenario("intentional", start_height=height, after=0.5), "hold").damage
    feet = [i for i in d.impacts if i.link in ("l_ankle", "r_ankle")]
    assert len(feet) >= 2 and feet[0].time == pytest.approx(np.sqrt(2 * height / 9.81), abs=0.002)
    assert feet[0].speed == pytest.approx(np.sqrt(2 * 9.81 * height), rel=0.02)
