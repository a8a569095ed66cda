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


# the convergence study (benchmarks/bench_convergence.py writes the whole table to docs/convergence.md): at the
# default time step the first-contact speed and the unit-free f* of the hard-floor baselines are within 5 % of the
# 0.25 ms result (the paper's f too, but for the NAO's limp back fall: 5.2 %). On the carpet the front falls with no
# reaction are not (f* 7-8 %): see docs/convergence.md.
CONVERGED = [(r, "hard", d, reaction) for r in ("nao", "h1") for d in ("back", "front")
             for reaction in ("hold", "limp")]


@pytest.mark.parametrize(("robot_name", "floor", "direction", "reaction"), CONVERGED)
def test_the_default_time_step_is_converged(robot_name, floor, direction, reaction):
    from retarget.robots.model import load_robot
    from retarget.robots.mujoco_model import DEFAULT_TIMESTEP

    robot = load_robot(robot_name)
    coarse, fine = (evaluate_named(robot, scenario(f"push-{direction}", floor=floor, timestep=dt), reaction).damage
                    for dt in (DEFAULT_TIMESTEP, 0.00025))
    assert coarse.first_contact == fine.first_contact
    assert coarse.impact_speed == pytest.approx(fine.impact_speed, rel=0.05)
    assert coarse.objective_unit_free == pytest.approx(fine.objective_unit_free, rel=0.05)
