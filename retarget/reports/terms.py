"""What the report page (`report_page`) and the verdict in words (`verdict_text`) both say, defined once: the names
and formats of objectives, measures and constraints, which objectives a fall's report carries, the ratio of two
falls' objectives, and the best fall (constraints first, `retarget.damage.feasibility.fall_key`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from retarget.damage.evaluate import ScoredFall
from retarget.damage.feasibility import fall_key
from retarget.damage.measures import MEASURES
from retarget.damage.report import DamageReport

# headline names of measures; any other measure shows under its registered name
MEASURE_NAMES = {"peak_floor_force": "peak contact force (10 ms)", "peak_joint_torque": "peak joint torque (5 ms)",
                 "valuable_hits": "valuable-part hits"}
# objective field -> (headline name, symbol, format); any other objective shows under its field name
OBJECTIVE_NAMES = {"objective": ("damage f (paper's Eq. 6)", "f", ".3f"),
                   "objective_unit_free": ("damage f* (unit-free)", "f*", ".4f")}
CONSTRAINT_NAMES = {"valuable_speed": "valuable part too fast", "impact_speed": "impact too fast",
                    "joint_range": "joint out of range", "limit_torque": "pressed on a limit",
                    "overload": "servo held over its rating"}
# the objective that names the least damaging fall and leads the answer: the unit-free f*, the one falls are
# designed and compared with (the paper's f stays beside it, for the reproduction)
HEADLINE = "objective_unit_free"
SPREAD_KEYS = ("min", "median", "max")
# a spread is that of the ratio of this objective unless it names another ("objective": key): the unit-free f*, the
# one the toolkit compares falls with (what `retarget score --spread` passes)
SPREAD_OBJECTIVE = "objective_unit_free"


def objectives(d: DamageReport) -> dict[str, float | None]:
    """The objectives a fall's report carries: `objective` (the paper's) and every other number field whose name
    starts with "objective" (a unit-free one, where the report has it)."""
    out = {}
    for f in dataclasses.fields(d):
        v = getattr(d, f.name)
        if f.name.startswith("objective") and (v is None or isinstance(v, (int, float))):
            out[f.name] = v
    return out


def best_fall(falls: Sequence[ScoredFall]) -> int | None:
    """Index of the best scored fall in the constraints' order (`retarget.damage.feasibility.fall_key`: feasible
    first, then the smaller violation, then the smaller f*; None with fewer than two falls or none scored): the
    headline's "ranks best" badge."""
    scored = [(fall_key(f.damage), i) for i, f in enumerate(falls) if f.damage.objective_unit_free is not None]
    return min(scored)[1] if len(falls) > 1 and scored else None


def ratio(ref: DamageReport, d: DamageReport, key: str) -> float | None:
    """The objective `key` of `ref` over that of `d` (> 1: d does less damage); None where either is missing."""
    a, b = objectives(ref).get(key), objectives(d).get(key)
    return a / b if a is not None and b else None


def symbol(key: str) -> str:
    """An objective's symbol: f, f*, else its field name in words."""
    return OBJECTIVE_NAMES[key][1] if key in OBJECTIVE_NAMES else key.replace("_", " ")


def objective_text(key: str, v: float | None) -> str:
    """An objective's value as the CLI prints it (f to 3 decimals, f* to 4; others 4 significant digits)."""
    return "n/a" if v is None else format(v, OBJECTIVE_NAMES[key][2] if key in OBJECTIVE_NAMES else ".4g")


def measure_name(name: str) -> str:
    """A measure's headline name (MEASURE_NAMES, else its registered name in words)."""
    return MEASURE_NAMES.get(name, name.replace("_", " "))


def measure_unit(name: str, d: DamageReport | None = None) -> str:
    """A measure's unit: the registry's, else the one its report recorded (`d.measure_units`), else ""."""
    m = MEASURES.get(name)
    return m.unit if m else (d.measure_units.get(name, "") if d is not None else "")
