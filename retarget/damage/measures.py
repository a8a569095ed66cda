"""The registry of damage measures: a measure is one function of the scored fall, registered once, and it then
appears in every score (`DamageReport.measures`), in the reports (damage.json, report.html, the CLI's comparison;
the report card compares falls on it only where it converges at the default time step, `CONVERGED`),
in the designer's damage panel and, where it declares a penalty, in the optimizer's design cost.

To add one::

    @register("peak_head_speed", unit="m/s", description="...")
    def peak_head_speed(ctx: FallContext) -> float | None:
        ...

A measure returns a float, or None where it does not apply to this fall. A `penalty(value, robot)` turns its value
into a term of the design cost, in units of the no-reaction fall's objective (1.0 = as bad as not reacting).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from retarget.damage.impacts import DEBOUNCE_S, debounce
from retarget.damage.signals import moving_average, rows_for, savgol_even
from retarget.robots import sensors
from retarget.robots.model import Robot
from retarget.robots.mujoco_model import shaped_links
from retarget.sim.result import SimResult
from retarget.tracking.impact import impact_measures

# Filters, stated once (a measure that does not converge at the default time step is not a measurement):
LOAD_FILTER_S = 0.005  # s: joint torques are 5 ms moving averages (-3 dB at about 88 Hz); the raw peak is a
# single-step spike set by the floor's contact time constant, the 5 ms average converges (docs/convergence.md)
FLOOR_FORCE_FILTER_S = 0.01  # s: the floor force is a 10 ms moving average (-3 dB at about 44 Hz): the 5 ms one was
# 6 % off the 0.25 ms figure at the default step in the H1's front fall, the 10 ms one within 5 % in every baseline
CAMERA_FPS = 500.0  # frames/s: body points are sampled as the paper's high-speed camera films them, then
# smoothed and differentiated as `retarget track --smoother savgol` does (SAVGOL_WINDOW frames, order SAVGOL_ORDER),
# so simulated and filmed head acceleration and jerk compare; finite differences of the raw samples (before) left the
# head's jerk 11 % and its acceleration impulse 8 % off the 0.25 ms figures at the default step (docs/convergence.md)
SAVGOL_WINDOW, SAVGOL_ORDER = 15, 4  # `retarget.tracking.smoothing.savgol`'s defaults: 28 ms at 500 fps


@dataclass(frozen=True)
class FallContext:
    """What a measure may read: the simulation, the robot, the rows after the reaction starts (T,) bool, the
    impacts and the impulse-window rows (R,) the score found, the impulses (n, 4), the objective f and the torque
    about each joint's axis (T, n) N m, signed, filtered over LOAD_FILTER_S (None: not computed)."""

    result: SimResult
    robot: Robot
    after: np.ndarray
    impacts: list
    window_rows: np.ndarray
    impulses: np.ndarray
    objective: float
    axis_torque: np.ndarray | None = None
    cache: dict = field(default_factory=dict, compare=False)  # what several measures share, computed once

    def filtered_axis_torque(self) -> np.ndarray:
        """(T, n) N m: `axis_torque`, or computed here from the sensors when the score did not pass it."""
        if self.axis_torque is not None:
            return self.axis_torque
        r = self.result
        cols = [r.sensors[sensors.joint_torque(j)].start + 2 for j in self.robot.joint_names]  # z: the joint axis
        return moving_average(r.sensordata[:, cols], rows_for(LOAD_FILTER_S, r.meta["timestep_s"]))


CONVERGED = frozenset({"gear_load", "head_acceleration_impulse", "head_jerk", "peak_floor_force", "peak_joint_torque",
                       "time_over_rating", "valuable_hits"})
"""The package's measures that converge: within 5 % of their 0.25 ms value at the default step in every baseline of the
convergence study (docs/convergence.json's `converged`, written by benchmarks/bench_convergence.py;
tests/test_damage_model.py checks the two agree), on the hard floor and the carpet. The report compares falls on
these only. Every registered measure is in it since the floor force is filtered over 10 ms (5 ms: 6 % off) and the
head's path smoothed as `retarget track --smoother savgol` does (finite differences of the raw 500 fps samples: its
acceleration impulse 8 % and jerk 11 % off). A plug-in measure joins with `register(..., converged=True)` after its
own study (`DECLARED_CONVERGED`)."""
DECLARED_CONVERGED: set[str] = set()  # plug-in measures registered as converging


@dataclass(frozen=True)
class Measure:
    name: str
    unit: str
    description: str
    compute: Callable[[FallContext], float | None]
    penalty: Callable[[float, Robot], float] | None = None

    @property
    def converged(self) -> bool:
        """Whether the measure (by name) converges at the default time step (`CONVERGED`, or declared so when it was
        registered): falls are compared on it."""
        return self.name in CONVERGED or self.name in DECLARED_CONVERGED


MEASURES: dict[str, Measure] = {}


def register(name: str, *, unit: str, description: str, penalty: Callable[[float, Robot], float] | None = None,
             converged: bool = False):
    """Decorator: register `compute(ctx) -> float | None` as the measure `name`; `converged`: it converges at the
    default time step (a study of its own, as benchmarks/bench_convergence.py does for the package's: `CONVERGED`)."""
    def wrap(compute: Callable[[FallContext], float | None]) -> Callable[[FallContext], float | None]:
        if name in MEASURES:
            raise ValueError(f"a damage measure named {name!r} is already registered")
        MEASURES[name] = Measure(name, unit, description, compute, penalty)
        if converged:
            DECLARED_CONVERGED.add(name)
        return compute
    return wrap


def unregister(name: str) -> None:
    """Remove a measure (for tests and plug-ins that replace one)."""
    MEASURES.pop(name, None)
    DECLARED_CONVERGED.discard(name)


def compute_all(ctx: FallContext) -> dict[str, float | None]:
    """Every registered measure of one fall, by name (registration order)."""
    out = {}
    for m in MEASURES.values():
        v = m.compute(ctx)
        out[m.name] = None if v is None else float(v)
    return out


def penalties(measures: dict[str, float | None], robot: Robot) -> dict[str, float]:
    """The design-cost terms of the measures that declare a penalty (and have a value)."""
    return {name: float(MEASURES[name].penalty(v, robot)) for name, v in measures.items()
            if name in MEASURES and MEASURES[name].penalty is not None and v is not None}


@register("peak_floor_force", unit="N",
          description="largest whole-body floor contact force after the reaction starts (sum over links), "
                      "a 10 ms moving average")
def peak_floor_force(ctx: FallContext) -> float | None:
    r = ctx.result
    cols = [r.sensors[sensors.floor_contact(ln)].start + 1 for ln in shaped_links(ctx.robot)]
    if not ctx.after.any():
        return None
    S = r.sensordata[:, np.array(cols)[:, None] + np.arange(3)]  # (T, links, 3) contact frames
    total = np.sqrt(np.einsum("tlk,tlk->tl", S, S)).sum(axis=1)  # (T,) N
    return float(moving_average(total, rows_for(FLOOR_FORCE_FILTER_S, r.meta["timestep_s"]))[ctx.after].max())


@register("valuable_hits", unit="count",
          description="ground contacts of valuable parts after the reaction starts (a touch broken for less than the "
                      "impact debounce time counts once)")
def valuable_hits(ctx: FallContext) -> float | None:
    r = ctx.result
    hits = 0
    gap = int(round(DEBOUNCE_S / r.meta["timestep_s"]))
    for part in ctx.robot.valuable_parts:
        touch = sum(r.sensor(sensors.part_touch(part.name, i))[:, 0] for i in part.shape_index) > 0
        touch = debounce((touch & ctx.after)[:, None], gap)[:, 0]  # a touch that flickers is one hit
        hits += int(np.count_nonzero(touch[1:] & ~touch[:-1]) + (1 if len(touch) and touch[0] else 0))
    return float(hits)


def _rated(robot: Robot) -> np.ndarray:
    """(n,) N m: each joint's rated torque (its servo's torque limit)."""
    return np.array([sv.torque_limit for sv in robot.servos])


@register("peak_joint_torque", unit="N m",
          description="largest torque about a joint's axis over all joints after the reaction starts (motor, "
                      "passive, joint-limit and rotor-inertia torques: what the gearbox carries), a 5 ms moving "
                      "average")
def peak_joint_torque(ctx: FallContext) -> float | None:
    if not ctx.after.any():
        return None
    return float(np.abs(ctx.filtered_axis_torque()[ctx.after]).max())


@register("gear_load", unit="x rated",
          description="largest gear-train load relative to the joint's rating: the 5 ms filtered axis torque over "
                      "the servo's rated torque, worst joint, after the reaction starts")
def gear_load(ctx: FallContext) -> float | None:
    if not ctx.after.any():
        return None
    return float((np.abs(ctx.filtered_axis_torque()[ctx.after]) / _rated(ctx.robot)).max())


@register("time_over_rating", unit="s",
          description="time the joints' 5 ms filtered axis torques spend above their rated torque after the "
                      "reaction starts, summed over joints")
def time_over_rating(ctx: FallContext) -> float | None:
    if not ctx.after.any():
        return None
    over = np.abs(ctx.filtered_axis_torque()[ctx.after]) > _rated(ctx.robot)
    return float(over.sum() * ctx.result.meta["timestep_s"])


def head_at_camera_rate(ctx: FallContext) -> dict | None:
    """The head's centre (the valuable part named "head", else the first one; the mean of its shapes' centres)
    after the reaction starts, sampled at CAMERA_FPS, smoothed and differentiated as `retarget track --smoother
    savgol` does (`retarget.tracking.smoothing.savgol`, SAVGOL_WINDOW frames of order SAVGOL_ORDER): times (F,) s,
    the sampled position (m), velocity, acceleration, jerk (F, 3) (world, z up). None when the robot has no
    valuable part or fewer frames than SAVGOL_WINDOW."""
    parts = ctx.robot.valuable_parts
    if not parts or not ctx.after.any():
        return None
    part = next((p for p in parts if p.name == "head"), parts[0])
    r = ctx.result
    step = rows_for(1.0 / CAMERA_FPS, r.meta["timestep_s"])
    rows = np.nonzero(ctx.after)[0][::step]
    if len(rows) < SAVGOL_WINDOW:
        return None
    shapes = ctx.robot.links[part.link][1]
    offset = np.mean([shapes[i].xyz for i in part.shape_index], axis=0)  # (3,) m in the part's link frame
    pos = r.sensor(sensors.part_position(part.name))[rows]
    w, x, y, z = r.sensor(sensors.part_orientation(part.name))[rows].T
    rot_offset = np.stack([  # R(q) @ offset for unit quaternions w-x-y-z, (F, 3)
        (1 - 2 * (y * y + z * z)) * offset[0] + 2 * (x * y - w * z) * offset[1] + 2 * (x * z + w * y) * offset[2],
        2 * (x * y + w * z) * offset[0] + (1 - 2 * (x * x + z * z)) * offset[1] + 2 * (y * z - w * x) * offset[2],
        2 * (x * z - w * y) * offset[0] + 2 * (y * z + w * x) * offset[1] + (1 - 2 * (x * x + y * y)) * offset[2],
    ], axis=1)
    t = r.times[rows]
    # the frames are evenly spaced: `retarget.tracking.smoothing.savgol` is `signals.savgol_even` then (equal within
    # 1e-11, tests/test_damage_model.py; its fit at every frame on uneven times costs 20 times as much)
    _, v, a, j = savgol_even(pos + rot_offset, SAVGOL_WINDOW, SAVGOL_ORDER, float(t[1] - t[0]))
    return {"times": t, "position": pos + rot_offset, "velocity": v, "acceleration": a, "jerk": j}


def _head_impact(ctx: FallContext) -> dict | None:
    """`retarget.tracking.impact.impact_measures` of the head filmed at CAMERA_FPS (None: no head); once per fall."""
    if "head_impact" not in ctx.cache:
        path = head_at_camera_rate(ctx)
        ctx.cache["head_impact"] = None if path is None else impact_measures(
            path["times"], path["velocity"], path["acceleration"], path["jerk"], up=2)
    return ctx.cache["head_impact"]


@register("head_acceleration_impulse", unit="m/s",
          description="the head's vertical acceleration impulse at its impact (its largest acceleration, +-20 ms), "
                      "filmed at 500 fps, smoothed and differentiated as retarget track --smoother savgol does")
def head_acceleration_impulse(ctx: FallContext) -> float | None:
    m = _head_impact(ctx)
    return None if m is None else m["vertical_acceleration_impulse_m_s"]


@register("head_jerk", unit="m/s^3",
          description="the head's peak jerk at its impact (+-20 ms), filmed at 500 fps, smoothed and differentiated "
                      "as retarget track --smoother savgol does (the paper's proxy for neck damage)")
def head_jerk(ctx: FallContext) -> float | None:
    m = _head_impact(ctx)
    return None if m is None else m["peak_jerk_m_s3"]
