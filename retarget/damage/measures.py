"""The registry of damage measures: a measure is one function of the scored fall, registered once, and it then
appears in every score (`DamageReport.measures`), in the reports (damage.json, report.html, the CLI's comparison),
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
from dataclasses import dataclass

import numpy as np

from retarget.damage.impacts import DEBOUNCE_S, debounce
from retarget.robots import sensors
from retarget.robots.model import Robot
from retarget.robots.mujoco_model import shaped_links
from retarget.sim.result import SimResult


@dataclass(frozen=True)
class FallContext:
    """What a measure may read: the simulation, the robot, the rows after the reaction starts (T,) bool, the
    impacts and the impulse-window rows (R,) the score found, the impulses (n, 4) and the objective f."""

    result: SimResult
    robot: Robot
    after: np.ndarray
    impacts: list
    window_rows: np.ndarray
    impulses: np.ndarray
    objective: float


@dataclass(frozen=True)
class Measure:
    name: str
    unit: str
    description: str
    compute: Callable[[FallContext], float | None]
    penalty: Callable[[float, Robot], float] | None = None


MEASURES: dict[str, Measure] = {}


def register(name: str, *, unit: str, description: str, penalty: Callable[[float, Robot], float] | None = None):
    """Decorator: register `compute(ctx) -> float | None` as the measure `name`."""
    def wrap(compute: Callable[[FallContext], float | None]) -> Callable[[FallContext], float | None]:
        if name in MEASURES:
            raise ValueError(f"a damage measure named {name!r} is already registered")
        MEASURES[name] = Measure(name, unit, description, compute, penalty)
        return compute
    return wrap


def unregister(name: str) -> None:
    """Remove a measure (for tests and plug-ins that replace one)."""
    MEASURES.pop(name, None)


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
          description="largest whole-body floor contact force after the reaction starts (sum over links)")
def peak_floor_force(ctx: FallContext) -> float | None:
    r = ctx.result
    cols = [r.sensors[sensors.floor_contact(ln)].start + 1 for ln in shaped_links(ctx.robot)]
    if not ctx.after.any():
        return None
    S = r.sensordata[ctx.after]  # (T, sensor columns) after the reaction starts
    F = np.stack([S[:, c:c + 3] for c in cols], axis=1)  # (T, links, 3) contact frames
    return float(np.linalg.norm(F, axis=2).sum(axis=1).max())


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


@register("peak_joint_torque", unit="N m",
          description="largest torque about a joint's axis over all joints after the reaction starts (motor, "
                      "passive and joint-limit torques: what the gearbox carries)")
def peak_joint_torque(ctx: FallContext) -> float | None:
    r = ctx.result
    if not ctx.after.any():
        return None
    cols = [r.sensors[sensors.joint_torque(j)].start + 2 for j in ctx.robot.joint_names]  # z: the joint axis
    return float(np.abs(r.sensordata[ctx.after][:, cols]).max())
