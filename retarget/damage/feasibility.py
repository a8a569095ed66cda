"""Constraints as constraints (method.md, Eq. 2-5): a fall is first judged on whether it is feasible, then on its
damage. Every comparison of falls and the design cost follow that order:

- a feasible fall always beats an infeasible one;
- between feasible falls, the smaller damage wins (f*, or the design cost's damage ratio);
- between infeasible falls, the smaller violation wins; the damage moves the order by at most `DAMAGE_TIEBREAK`
  of the violation's scale (`order_cost`: DAMAGE_TIEBREAK · f*/(1 + f*)), so it separates only violations closer
  than DAMAGE_TIEBREAK times the difference of f*/(1 + f*) (0.01 for f* 0.38 against 0.46). The same fall on a
  softer floor is not a larger violation: the speed limits scale with the floor (below).

The constraints, each measured in its own unit (`Feasibility`):
- valuable parts: every valuable part either never touches the ground or touches it at a vertical speed at most
  its limit (robot.json `valuable_parts[].max_vertical_speed`): the excess, m/s, summed over parts;
- impact speed: every floor impact of a link at most the robot's `max_impact_speed`: the excess, m/s, summed over
  impacts (the paper names the first contact only; every link's impact can break its shell);
- joint ranges: every joint inside its range (beyond the servo's overshoot tolerance): the excess, rad, the
  largest per joint summed over joints;
- limit torque: no joint pressed on its range limit harder than its rated torque (the servo's torque limit): the
  excess of the filtered axis torque while it holds the joint back from the limit (the stop's reaction; a torque
  driving the joint away from its limit does not count), N m, the largest per joint summed over joints;
- overload: no joint holds more than its rated torque for longer than an impact lasts (`QUASI_STATIC_S`): the time
  of its episodes above the rating beyond QUASI_STATIC_S each, s, summed over joints (the brief loads of impacts
  count in the damage instead). A servo held at its torque limit is stalled: the NAO's limits (the URDF efforts) are
  1.4-2.3 times its motors' nominal continuous torques at the joint (../shared/robot-facts, the motor table), so the
  motor heats at 2-5 times the losses it can shed for as long as it is held.

The speed limits (robot.json's) are for the hard floor (`retarget.robots.mujoco_model.FLOORS`): a softer floor stops
a part more gently, so on it they are higher by `floor_limit_scale` (the carpet: 4 times): a part's peak deceleration
on a floor is its approach speed times the contact's damping per unit mass (MuJoCo's b = 2 / (d_max · time
constant): the largest term, at first touch), so a speed on a floor of damping b is as hard on the part as that speed
times b / b_hard on the hard floor. The simulated peak floor forces bear it out (hard / carpet 3.5-4.2 for the NAO
and the H1 pushed back, front and dropped, tests/test_damage_ranking.py): without it a fall on the carpet ranked below
the same fall on the hard floor, its links sinking deeper and touching at speeds the hard floor never sees (the H1's
shoulders at 3.6 m/s pushed backwards, the NAO's wrists 0.1 m/s faster pushed forwards).

The violation is their sum with each amount divided by its own limit (m/s by m/s, rad by the joint's range, N m by
the rated N m, the overload's s by OVERLOAD_UNIT_S): unit-free, 0 exactly when the fall is feasible. The per-joint
impulse thresholds of Eq. 2 are reported (`DamageReport.violations`) but not constraints: their figures have no
source yet (robot.json's defaults), and their loads already count in the damage. OVERLOAD_UNIT_S (10 s) is an
estimate, not a figure with a source: no source gives how long a stalled servo takes to fail; a small motor's winding
heats over tens of seconds, and at 10 s a servo stalled for the whole of a fall (1-3 s) weighs less than a head
strike at several times its speed limit, which can break a part in one impact, but more than the small excess speeds
a design trades it for (the search pressed the NAO's arms into the floor at their limit for 2.9 s beyond the
tolerance, summed over joints, to land its wrists 0.04 m/s slower).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from retarget.robots.mujoco_model import FLOORS

if TYPE_CHECKING:
    from retarget.damage.report import DamageReport, Impact, ValuableContact

CONSTRAINTS = ("valuable_speed", "impact_speed", "joint_range", "limit_torque", "overload")
REFERENCE_FLOOR = "hard"  # the floor type (`retarget.robots.mujoco_model.FLOORS`) robot.json's speed limits are for
FEASIBLE_CEILING = 100.0  # any feasible fall's cost is at most this; an infeasible one's is above it
DAMAGE_TIEBREAK = 0.25  # at most this much of the violation's scale is moved by the damage between infeasible falls
OVERLOAD_UNIT_S = 10.0  # s held over the rating that make one unit of violation (module doc: an estimate)
VIOLATION_CAP = 800.0  # so an infeasible fall stays below a failed simulation's cost (the optimizer's FAIL_COST)


@dataclass(frozen=True)
class Feasibility:
    """Which constraints a fall keeps (module doc): each constraint's violation in its own unit, the valuable parts
    that touched the ground, and `violation`, their unit-free sum (0: feasible). `amounts` has the per-constraint
    normalised shares of `violation` (CONSTRAINTS order keys)."""

    valuable_speed_excess: float  # m/s, summed over valuable parts
    impact_speed_excess: float  # m/s, summed over floor impacts
    joint_range_excess: float  # rad, summed over joints
    limit_torque_excess: float  # N m, summed over joints
    valuable_parts_down: tuple[str, ...]
    amounts: dict[str, float]  # constraint -> its normalised violation (unit-free)
    overload_s: float = 0.0  # s, summed over joints

    @property
    def violation(self) -> float:
        """The unit-free total violation (0 when feasible)."""
        return float(sum(self.amounts.values()))

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0

    @property
    def holds(self) -> dict[str, bool]:
        """Per constraint, whether the fall keeps it."""
        return {k: self.amounts.get(k, 0.0) == 0.0 for k in CONSTRAINTS}

    def weighted(self, weights: Mapping[str, float] | None = None) -> float:
        """The violation with each constraint's share times its weight (missing: 1; 0 drops a constraint)."""
        w = weights or {}
        return float(sum(w.get(k, 1.0) * v for k, v in self.amounts.items()))

    def as_dict(self) -> dict:
        """JSON-ready: the amounts in their units, the normalised shares, which constraints hold, feasible."""
        return {"feasible": self.feasible, "violation": self.violation, "holds": self.holds,
                "valuable_speed_excess_m_s": self.valuable_speed_excess,
                "impact_speed_excess_m_s": self.impact_speed_excess,
                "joint_range_excess_rad": self.joint_range_excess,
                "limit_torque_excess_N_m": self.limit_torque_excess, "overload_s": self.overload_s,
                "valuable_parts_down": list(self.valuable_parts_down), "normalised": dict(self.amounts)}


def contact_damping(solref: Sequence[float], solimp: Sequence[float]) -> float:
    """1/s: MuJoCo's contact damping per unit mass, b = 2 / (d_max · time constant), for a solref (time constant s,
    damping ratio) and solimp (d_0, d_max, width, ...); the peak deceleration of a part striking at speed v is b · v."""
    timeconst, dmax = float(solref[0]), float(solimp[1])
    if timeconst <= 0 or not 0 < dmax < 1:
        raise ValueError(f"a floor's solref needs a positive time constant and its solimp a d_max in (0, 1): "
                         f"{list(solref)}, {list(solimp)}")
    return 2.0 / (dmax * timeconst)


def floor_limit_scale(meta: Mapping) -> float:
    """How much higher the speed limits are on the floor of a simulation record (`SimResult.meta`: floor_solref and,
    where recorded, floor_solimp) than on the reference floor they are given for (module doc): b_reference / b_floor,
    1 on the hard floor, 4 on the carpet. A record without its floor's solref counts as the reference floor."""
    ref = FLOORS[REFERENCE_FLOOR]
    solref = meta.get("floor_solref")
    if solref is None:
        return 1.0
    return contact_damping(ref.solref, ref.solimp) / contact_damping(solref, meta.get("floor_solimp", ref.solimp))


def feasibility(impacts: list[Impact], contacts: list[ValuableContact], max_impact_speed: float,
                range_excess: np.ndarray, range_width: np.ndarray, limit_excess: np.ndarray,
                rated: np.ndarray, *, overload: np.ndarray) -> Feasibility:
    """The constraints of one fall from its floor impacts, valuable-part contacts (their limits on the fall's floor),
    the impact-speed limit on the fall's floor (m/s: robot.json's times `floor_limit_scale`), per joint (n,) its range
    excess beyond the tolerance (rad, >= 0), range width (rad), its axis torque's excess over the rated torque while
    on a limit (N m, >= 0), its rated torque (N m) and `overload`, how long it held more than its rating beyond
    QUASI_STATIC_S (s, >= 0, `retarget.damage.score.held_overload`)."""
    v_ex = [max(0.0, c.vertical_speed - c.max_vertical_speed) for c in contacts]
    i_ex = np.array([max(0.0, imp.speed - max_impact_speed) for imp in impacts])
    amounts = {"valuable_speed": float(sum(e / c.max_vertical_speed for e, c in zip(v_ex, contacts))),
               "impact_speed": float(i_ex.sum() / max_impact_speed),
               "joint_range": float((range_excess / range_width).sum()),
               "limit_torque": float((limit_excess / rated).sum()),
               "overload": float(np.sum(overload) / OVERLOAD_UNIT_S)}
    return Feasibility(float(sum(v_ex)), float(i_ex.sum()), float(range_excess.sum()), float(limit_excess.sum()),
                       tuple(c.part for c in contacts), amounts, float(np.sum(overload)))


def order_cost(violation: float, damage: float) -> float:
    """The one scalar that orders falls as the module doc says (lower is better): a feasible fall's damage
    (>= 0, at most FEASIBLE_CEILING), or FEASIBLE_CEILING + its violation (capped at VIOLATION_CAP) plus
    DAMAGE_TIEBREAK · damage / (1 + damage). What the design search minimises and `fall_key` sorts by."""
    damage = max(0.0, float(damage))
    if violation <= 0.0:
        return min(damage, FEASIBLE_CEILING)
    return FEASIBLE_CEILING + min(float(violation), VIOLATION_CAP) + DAMAGE_TIEBREAK * damage / (1.0 + damage)


def fall_key(report: DamageReport) -> tuple[int, float]:
    """Sort key of a scored fall (`DamageReport`): (0, f*) when feasible, (1, `order_cost`) when not, (2, inf) when
    it was not scored (diverged, no fall). Sorting falls by it puts the best first."""
    feas = getattr(report, "feasibility", None)
    if report.status != "ok" or feas is None or report.objective_unit_free is None:
        return 2, float("inf")
    cost = order_cost(feas.violation, report.objective_unit_free)
    return (0 if feas.feasible else 1), cost


def compare_falls(a: DamageReport, b: DamageReport) -> int:
    """-1 when fall report `a` is better than `b` (module doc's order), 1 when worse, 0 when they rank equal."""
    ka, kb = fall_key(a), fall_key(b)
    return -1 if ka < kb else (1 if ka > kb else 0)
