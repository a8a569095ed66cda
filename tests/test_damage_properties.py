"""Properties of the damage score on constructed loads (numpy's seeded generator draws the cases; no simulation but
where one robot's drop checks the same in physics): the same impacts closer together never score lower than apart,
weight bearing (a robot lying at rest, a slow re-contact taking the weight) adds no impact load, and the unit-free
figures (f*'s ratios, the constraints' shares, gear load, time over rating) do not change with the units.

Loads are built as the score reads them, (T, n, 4) magnitudes per joint and load at a 0.5 ms step: a static level
(the weight a joint carries) plus one half-sine pulse per impact, each impact an `Impact` at the pulse's start.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import write_robot

from retarget.damage.feasibility import CONSTRAINTS, OVERLOAD_UNIT_S, feasibility, floor_limit_scale
from retarget.damage.impacts import DEBOUNCE_S, impact_spans
from retarget.damage.measures import MEASURES, FallContext
from retarget.damage.objective import unit_free_objective
from retarget.damage.report import Impact, ValuableContact
from retarget.damage.score import QUASI_STATIC_S, impact_integral, period_weights
from retarget.damage.signals import held_time, rows_for
from retarget.robots.mujoco_model import FLOORS

DT = 0.0005  # s
WINDOW = 0.05  # s: each impact's period (robot.json's default window)
WIDTH = rows_for(QUASI_STATIC_S, DT)
SCALES = (2.0, 0.5)  # N s, N m s: a robot's force and torque scales (any: f* ratios do not depend on them)
CASES = 300


def pulses(t: np.ndarray, starts: np.ndarray, amps: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """(T, *amps.shape[1:]) half-sine pulses: pulse k starts at starts[k] (s), lasts durations[k] (s), peaks at
    amps[k]."""
    x = (t[:, None] - starts[None, :]) / durations[None, :]  # (T, K)
    shape = np.where((x >= 0) & (x <= 1), np.sin(np.pi * np.clip(x, 0.0, 1.0)), 0.0)
    return np.tensordot(shape, amps, axes=(1, 0))


def impulses(t: np.ndarray, loads: np.ndarray, times: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """The score's impulses (loads.shape[1:]) of loads (T, ...) for impacts at `times` (s) approaching at `speeds`
    (m/s): each impact's own period, weight bearing removed (`retarget.damage.score.joint_impulses` on arrays)."""
    imps = [Impact(float(ti), "link", float(v), float(v)) for ti, v in zip(times, speeds)]
    starts, ends, weights = impact_spans(t, imps, WINDOW)
    return impact_integral(loads, period_weights(len(t), starts, ends, weights), np.full(len(t), DT), WIDTH)


def f_star(J: np.ndarray) -> float:
    return unit_free_objective(J, SCALES)


def _case(rng: np.random.Generator, n_joints: int = 3) -> dict:
    """A random fall's impacts: 1-8 of them with their own peaks (per joint and load), durations of 3-80 ms (some
    longer than their period) and approach speeds of 0.1-2 m/s (slow ones count in part), over a static level."""
    k = int(rng.integers(1, 9))
    return {"amps": rng.uniform(0.0, 100.0, (k, n_joints, 4)) * rng.uniform(0, 1, (k, 1, 1)),
            "durations": rng.uniform(0.003, 0.08, k), "speeds": rng.uniform(0.1, 2.0, k),
            "static": rng.uniform(0.0, 50.0, (n_joints, 4)), "span": float(rng.uniform(0.0, 0.3))}


def test_the_same_impacts_closer_together_never_score_lower_than_apart():
    rng = np.random.default_rng(20240532)
    t = np.arange(1, int(6.0 / DT) + 1) * DT
    worst = np.inf
    for _ in range(CASES):
        c = _case(rng)
        k = len(c["speeds"])
        apart = 0.5 + 0.5 * np.arange(k)  # s: each impact alone (0.5 s > its period and the quasi-static span)
        closer = 0.5 + np.sort(rng.uniform(0.0, c["span"], k))  # the same impacts anywhere in 0-0.3 s, overlapping
        a, b = (impulses(t, c["static"] + pulses(t, ts, c["amps"], c["durations"]), ts, c["speeds"])
                for ts in (apart, closer))
        assert (b >= a - 1e-9 * (1 + a)).all()
        assert f_star(b) >= f_star(a) * (1 - 1e-12)
        worst = min(worst, f_star(b) / max(f_star(a), 1e-300))
    assert worst >= 1 - 1e-12


def test_a_chain_of_overlapping_impacts_is_not_weight_bearing():
    """Eight impacts whose loads overlap for 0.15 s, longer than the quasi-static span: the opening alone took their
    common level for weight bearing (f* 29 % lower than the same impacts apart); held neither before nor after
    them, it is impact load."""
    t = np.arange(1, int(3.0 / DT) + 1) * DT
    starts = 0.5 + 0.02 * np.arange(8)
    amps = np.full((8, 1, 4), 40.0)
    loads = 10.0 + pulses(t, starts, amps, np.full(8, 0.04))
    alone = sum(impulses(t, 10.0 + pulses(t, starts[k:k + 1], amps[k:k + 1], np.full(1, 0.04)), starts[k:k + 1],
                         np.ones(1)) for k in range(8))
    assert impulses(t, loads, starts, np.ones(8)) == pytest.approx(alone, rel=1e-9)
    assert alone == pytest.approx(np.full((1, 4), 8 * 40.0 * 0.04 * 2 / np.pi), rel=1e-3)  # each pulse's integral


def test_a_slow_re_contact_taking_the_weight_adds_no_impact_load():
    """A foot that comes down and takes the robot's weight: the load rises to the weight (at once or over 30 ms) and
    stays there. Only what rises above the weight and falls back (the landing's jolt) is impact load, the weight over
    the period is not."""
    rng = np.random.default_rng(7)
    t = np.arange(1, int(2.0 / DT) + 1) * DT
    for _ in range(50):
        weight = rng.uniform(1.0, 500.0, (2, 4))
        t0, rise = rng.uniform(0.3, 1.0), rng.uniform(0.0, 0.03)  # s: contact, and how long the weight takes to come
        ramp = np.clip((t - t0) / rise, 0.0, 1.0) if rise else (t >= t0).astype(float)
        taking = ramp[:, None, None] * weight
        for speed in (0.15, 0.5, 1.5):
            assert impulses(t, taking, np.array([t0]), np.array([speed])) == pytest.approx(np.zeros((2, 4)), abs=1e-9)
        # the landing's jolt on top of the weight once it is taken (10 ms, inside the impact's period) is impact load
        jolt = pulses(t, np.array([t0 + rise]), rng.uniform(0.0, 100.0, (1, 2, 4)), np.array([0.01]))
        assert impulses(t, taking + jolt, np.array([t0]), np.ones(1)) == pytest.approx(
            (jolt * DT).sum(axis=0), rel=1e-9, abs=1e-12)


def test_a_robot_lying_at_rest_adds_no_impact_load():
    """Lying on the floor the joints carry a steady load; small re-contacts (a hand settling, a bounce) on top of it
    count only what they add, however heavy the robot."""
    rng = np.random.default_rng(11)
    t = np.arange(1, int(3.0 / DT) + 1) * DT
    for _ in range(50):
        c = _case(rng)
        times = 1.0 + np.sort(rng.uniform(0.0, 1.0, len(c["speeds"])))
        bumps = pulses(t, times, c["amps"], c["durations"])
        bare = impulses(t, bumps, times, c["speeds"])
        for lying in (c["static"], 100 * c["static"]):
            assert impulses(t, lying + bumps, times, c["speeds"]) == pytest.approx(bare, rel=1e-9, abs=1e-9)
        assert impulses(t, np.broadcast_to(c["static"], (len(t), 3, 4)), times, c["speeds"]) == pytest.approx(
            np.zeros((3, 4)), abs=1e-9)


@pytest.mark.parametrize("height", [0.01, 0.02])
def test_a_small_drop_loads_the_legs_with_its_momentum_not_its_weight(tmp_path, height):
    """The small robot of tests/conftest.py dropped standing from 1-2 cm: each hip carries half the 2 kg body, each
    knee that and its 0.5 kg thigh. Their impulse is the momentum change of what they carry, between m·v (a dead
    landing) and 2·m·v (a full rebound), not that plus the weight over the 50 ms period (0.49 N s at a hip)."""
    from retarget.damage.evaluate import evaluate_named
    from retarget.robots.model import load_robot
    from retarget.sim.scenarios import scenario

    robot = load_robot(write_robot(tmp_path / "tiny"))
    d = evaluate_named(robot, scenario("intentional", start_height=height, after=0.5), "hold").damage
    v = np.sqrt(2 * 9.81 * height)
    assert [i.link for i in d.impacts] == ["foot_l", "foot_r"] and d.impacts[0].speed == pytest.approx(v, rel=0.02)
    radial = dict(zip(d.joints, d.impulses[:, 1]))  # N s: the joints' axes are horizontal, the weight is radial
    for joint, carried in (("hip", 1.0), ("knee", 1.5)):
        for side in "lr":
            assert carried * v < radial[f"{joint}_{side}"] < 2 * carried * v


def test_impulses_and_f_star_ratios_do_not_change_with_the_unit_of_load():
    rng = np.random.default_rng(3)
    t = np.arange(1, int(3.0 / DT) + 1) * DT
    for _ in range(20):
        falls = []
        for _ in range(2):
            c = _case(rng)
            times = 0.5 + np.sort(rng.uniform(0.0, c["span"], len(c["speeds"])))
            falls.append((c["static"] + pulses(t, times, c["amps"], c["durations"]), times, c["speeds"]))
        J = [impulses(t, *f) for f in falls]
        for unit in (1e-3, 1e3):  # kN or mN (N m s and its multiples alike)
            Jc = [impulses(t, unit * loads, times, speeds) for loads, times, speeds in falls]
            assert Jc[0] == pytest.approx(unit * J[0], rel=1e-9)
            scaled = unit_free_objective(Jc[0], tuple(unit * s for s in SCALES))
            assert scaled == pytest.approx(f_star(J[0]), rel=1e-9)
            assert (unit_free_objective(Jc[0], SCALES) / unit_free_objective(Jc[1], SCALES)
                    == pytest.approx(f_star(J[0]) / f_star(J[1]), rel=1e-9))


def _feasibility(unit_speed: float, unit_angle: float, unit_torque: float, rng: np.random.Generator):
    """`feasibility` of one random fall with speeds, angles and torques given in units `unit_*` times m/s, rad, N m."""
    speeds = rng.uniform(0.0, 5.0, 6)
    impacts = [Impact(0.1 * k, "link", unit_speed * v, unit_speed * v) for k, v in enumerate(speeds)]
    contacts = [ValuableContact("head", 0.3, unit_speed * 2.0, unit_speed * 0.5, 100.0)]
    n = 4
    return feasibility(impacts, contacts, unit_speed * 1.5, unit_angle * rng.uniform(0, 0.1, n),
                       unit_angle * rng.uniform(1.0, 3.0, n), unit_torque * rng.uniform(0, 5.0, n),
                       unit_torque * rng.uniform(1.0, 20.0, n), overload=rng.uniform(0.0, 0.5, n))


def test_the_constraints_shares_do_not_change_with_the_units():
    for seed in range(10):
        ref = _feasibility(1.0, 1.0, 1.0, np.random.default_rng(seed))
        assert not ref.feasible
        for units in ((1000.0, 180 / np.pi, 1000.0), (1 / 3.6, 1.0, 0.1)):  # mm/s, deg, N mm; km/h, N dm
            other = _feasibility(*units, np.random.default_rng(seed))
            assert other.amounts == pytest.approx(ref.amounts, rel=1e-12)
            assert other.violation == pytest.approx(ref.violation, rel=1e-12)


def test_the_floor_limit_scale_is_a_ratio_of_the_floors_contact_damping():
    hard, carpet = FLOORS["hard"], FLOORS["carpet"]
    assert floor_limit_scale({"floor_solref": list(hard.solref), "floor_solimp": list(hard.solimp)}) == 1.0
    assert floor_limit_scale({}) == 1.0  # a record without its floor: the reference floor
    expected = (carpet.solref[0] * carpet.solimp[1]) / (hard.solref[0] * hard.solimp[1])
    assert floor_limit_scale({"floor_solref": list(carpet.solref)}) == pytest.approx(expected) == pytest.approx(4.0)
    # the damping ratio does not enter (b = 2 / (d_max · time constant)), the impedance does
    assert floor_limit_scale({"floor_solref": [carpet.solref[0], 1.0]}) == pytest.approx(expected)
    assert floor_limit_scale({"floor_solref": list(hard.solref), "floor_solimp": [0.9, 0.475, 0.001]}) == 0.5


def _torque_context(axis_torque: np.ndarray, rated: np.ndarray) -> FallContext:
    """A FallContext holding only what the torque measures read: the filtered axis torques (T, n) and the ratings."""
    robot = SimpleNamespace(servos=[SimpleNamespace(torque_limit=float(r)) for r in rated])
    result = SimpleNamespace(meta={"timestep_s": DT})
    after = np.ones(len(axis_torque), dtype=bool)
    return FallContext(result, robot, after, [], np.arange(0), np.zeros((len(rated), 4)), 0.0, axis_torque)


@pytest.mark.parametrize("name", ["gear_load", "time_over_rating"])
def test_the_torque_measures_against_the_rating_do_not_change_with_the_unit_of_torque(name):
    rng = np.random.default_rng(5)
    tau = rng.normal(0.0, 10.0, (4000, 5))
    rated = rng.uniform(2.0, 20.0, 5)
    ref = MEASURES[name].compute(_torque_context(tau, rated))
    assert ref > 0
    for unit in (1000.0, 0.1):
        assert MEASURES[name].compute(_torque_context(unit * tau, unit * rated)) == pytest.approx(ref, rel=1e-12)


def _held(durations_s, gaps_s, above=2.0, rated=1.0) -> float:
    """`held_time` (s) of one joint whose load is `above` its rating `rated` in episodes of the given durations, with
    the given gaps (s) below the rating between them (in N m, loads in between at half the rating)."""
    rows = []
    for d, g in zip(durations_s, [*gaps_s, 0.2]):
        rows += [above] * rows_for(d, DT) + [0.5 * rated] * rows_for(g, DT)
    over = np.abs(np.array(rows))[:, None] > rated
    return float(held_time(over, DT, rows_for(DEBOUNCE_S, DT))[0])


def test_an_impact_s_brief_overload_is_not_held_and_a_stalled_servo_is():
    assert _held([0.05], []) == 0.0  # an impact's load above the rating, 50 ms: the impulses count it
    assert _held([0.09, 0.09, 0.09], [0.05, 0.05]) == 0.0  # three impacts apart: none held
    assert _held([0.6], []) == pytest.approx(0.5, abs=2 * DT)  # held 0.6 s: 0.5 s beyond the tolerance
    # a stalled servo whose load dips under the rating for less than the debounce time stays one episode
    dip = DEBOUNCE_S / 2
    assert _held([0.3, 0.3], [dip]) == pytest.approx(0.6 + dip - QUASI_STATIC_S, abs=2 * DT)
    # the longer the hold, the larger the violation; it does not depend on the unit of torque
    held = [_held([d], []) for d in (0.2, 0.5, 1.0, 2.0)]
    assert held == sorted(held) and held[0] > 0
    assert _held([1.0], [], above=2000.0, rated=1000.0) == _held([1.0], [])


def test_the_overload_s_share_is_its_time_held_over_the_unit():
    rng = np.random.default_rng(3)
    f = feasibility([], [], 1.5, np.zeros(3), np.ones(3), np.zeros(3), np.ones(3), overload=np.array([0.5, 0.0, 2.0]))
    assert f.overload_s == pytest.approx(2.5) and not f.feasible and not f.holds["overload"]
    assert f.amounts["overload"] == pytest.approx(2.5 / OVERLOAD_UNIT_S)
    assert all(f.holds[k] for k in CONSTRAINTS if k != "overload")
    ok = feasibility([], [], 1.5, np.zeros(3), np.ones(3), np.zeros(3), rng.uniform(1, 2, 3), overload=np.zeros(3))
    assert ok.feasible


def test_the_properties_cover_the_score_s_filters():
    """What these tests assume of the score: a 0.1 s quasi-static span (2 periods) and the robots' 50 ms window."""
    assert QUASI_STATIC_S == pytest.approx(2 * WINDOW)
    assert Path(__file__).with_name("conftest.py").is_file()


def test_the_even_savitzky_golay_is_exact_on_a_quartic_and_is_scipy_s_filter():
    from scipy.signal import savgol_filter

    from retarget.damage.signals import savgol_even

    t = np.arange(200) * 0.002
    x = np.stack([1 + 2 * t - 3 * t**2 + 4 * t**3 - 5 * t**4, 0.5 * t**2], axis=-1)  # (200, 2)
    exact = [x, np.stack([2 - 6 * t + 12 * t**2 - 20 * t**3, t], -1),
             np.stack([-6 + 24 * t - 60 * t**2, 0 * t + 1], -1), np.stack([24 - 120 * t, 0 * t], -1)]
    got = savgol_even(x, 15, 4, 0.002)
    for k in range(4):
        assert got[k] == pytest.approx(exact[k], abs=1e-6 * (1 + np.abs(exact[k]).max()))
    noisy = x + np.random.default_rng(1).normal(0, 1e-3, x.shape)
    got = savgol_even(noisy, 15, 4, 0.002)
    for k in range(4):
        ref = savgol_filter(noisy, 15, 4, deriv=k, delta=0.002, axis=0, mode="interp")
        assert np.abs(got[k] - ref).max() <= 1e-9 * np.abs(ref).max()


def test_debounce_fills_exactly_the_short_gaps_between_touches():
    from retarget.damage.impacts import debounce
    from retarget.damage.signals import runs

    rng = np.random.default_rng(11)
    for _ in range(CASES):
        on = rng.random((int(rng.integers(1, 80)), int(rng.integers(1, 4)))) < rng.uniform(0.0, 1.0)
        gap = int(rng.integers(0, 8))
        want = on.copy()
        for b in range(on.shape[1]):
            for a, e in runs(~on[:, b]):  # a False run [a, e): filled when inside the record and short
                if a > 0 and e < len(on) and e - a <= gap:
                    want[a:e, b] = True
        assert (debounce(on, gap) == want).all()
