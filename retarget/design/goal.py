"""The design goal, per design (one robot, one fall direction), checked over the uncertainty set
(`retarget.sim.uncertainty.uncertainty_set`: the nominal scenario first, then its variants) against the baselines
(`retarget.damage.evaluate.BASELINES`: no reaction, limp, B-Human's FallEngine, NAOqi's fall manager):

(a) feasible: the design keeps every constraint (`Feasibility.feasible`) wherever any baseline does, in the nominal
    fall and in all but `ALLOWED_MISSES` of the set's variants (a variant where no baseline is feasible asks nothing);
(b) no worse: in every variant, on f* and on every converged damage measure (`retarget.damage.measures.MEASURES`
    with `.converged`; lower is better), the design's value is at most the best baseline's there (the best by
    `fall_key`: constraints first, then f*);
(c) half the damage: f*(design) / f*(best baseline) is at most `DAMAGE_FRACTION` in the median variant.

`goal_check` simulates what it needs (batched, `retarget.damage.spread.spreads`: 4 falls per variant, 3 where the
design's spread is given); `goal_record` judges reports already made. Both return a JSON-ready record (`goal_record`)
whose "lines" say in words which parts were met.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from retarget.damage.evaluate import BASELINE_LABELS, BASELINES
from retarget.damage.feasibility import fall_key
from retarget.damage.measures import MEASURES
from retarget.damage.report import DamageReport
from retarget.damage.spread import Spread, spreads
from retarget.errors import RetargetError
from retarget.reports.terms import HEADLINE, measure_name, symbol
from retarget.robots.model import Robot
from retarget.sequence import FallSequence
from retarget.sim.scenarios import Scenario
from retarget.sim.uncertainty import uncertainty_set

FORMAT = "retarget-goal/1"
ALLOWED_MISSES = 1  # (a): the variants of the set, never the nominal one, where the design may be infeasible
DAMAGE_FRACTION = 0.5  # (c): f*(design) / f*(best baseline) at most this in the median variant
PARTS = ("a", "b", "c")
PART_NAMES = {"a": "feasible wherever a baseline is", "b": "no worse than the best baseline on every measure",
              "c": f"at most {DAMAGE_FRACTION:g} of the best baseline's f* at the median"}


def goal_measures() -> list[str]:
    """The measures (b) compares, lower better: f* (`HEADLINE`), then every converged registered measure."""
    return [HEADLINE, *(m.name for m in MEASURES.values() if m.converged)]


def _value(d: DamageReport, key: str) -> float | None:
    """A report's f* (`HEADLINE`) or registered measure `key`; None where it has none (or is not finite)."""
    v = d.objective_unit_free if key == HEADLINE else d.measures.get(key)
    return float(v) if v is not None and np.isfinite(v) else None


def _num(x: float | None) -> float | None:
    """A figure as JSON takes it: None for a missing or infinite one."""
    return float(x) if x is not None and np.isfinite(x) else None


def goal_check(robot: Robot, scen: Scenario, design: FallSequence, *, design_spread: Spread | None = None,
               variants: list[tuple[str, Scenario]] | None = None, nthread: int | None = None) -> dict:
    """The goal's record (`goal_record`) for the sequence `design` in `scen` over `variants` (default: the
    uncertainty set of `scen`, nominal first). The baselines are simulated in every variant with the batch path
    (`spreads`); `design_spread`: the design's spread over the same variants against no reaction (as
    `retarget.design.verdict.judge` makes it, `Verdict.spreads["designed"]`), whose reports are reused, so only
    limp, B-Human's and NAOqi's falls are simulated (3 per variant instead of 4)."""
    scen = replace(scen, reaction="sequence")
    variants = variants or uncertainty_set(scen)
    labels = [lab for lab, _ in variants]
    first, second, *others = BASELINES  # no reaction, limp, the named reactions
    if design_spread is not None and list(design_spread.labels) != labels:
        raise RetargetError(f"the design's spread is over other variants ({', '.join(design_spread.labels)}) than "
                            f"the goal's ({', '.join(labels)})", fix="pass the spread over the same variants")
    if design_spread is None:
        got = spreads(robot, scen, {"design": design, second: second, **{n: n for n in others}}, baseline=first,
                      variants=variants, nthread=nthread)
        design_reports, hold = got["design"].falls, got["design"].baselines
        rest = {second: got[second].falls, **{n: got[n].falls for n in others}}
    else:  # the design and no reaction are scored already: limp is the shared baseline of the named reactions
        got = spreads(robot, scen, {n: n for n in others}, baseline=second, variants=variants, nthread=nthread)
        design_reports, hold = design_spread.falls, design_spread.baselines
        rest = {second: next(iter(got.values())).baselines, **{n: got[n].falls for n in others}}
    record = goal_record(labels, design_reports, {first: hold, **rest})
    return {"robot": robot.name, "scenario": scen.name, **record}


def goal_record(labels: Sequence[str], design: Sequence[DamageReport],
                baselines: Mapping[str, Sequence[DamageReport]]) -> dict:
    """Judge the goal's parts (module doc) from scored falls: per variant (`labels`, the nominal first) the design's
    report and each baseline's (name -> reports in `labels` order). Returns a JSON-ready dict: "format", "variants"
    (the labels), "baselines", "measures" (`goal_measures`), "allowed_misses", "damage_fraction", "met" (part ->
    bool), "all_met", one dict of figures per part ("a", "b", "c"), "per_variant" (the best baseline, who is feasible,
    the f* of each fall) and "lines" (the parts in words). Raises RetargetError where the counts disagree."""
    n = len(labels)
    if n == 0 or len(design) != n or any(len(r) != n for r in baselines.values()) or not baselines:
        raise RetargetError(f"the goal needs a report per variant for the design and every baseline ({n} variants, "
                            f"design {len(design)}, " + ", ".join(f"{k} {len(v)}" for k, v in baselines.items()) + ")",
                            fix="score every fall in every variant")
    names = list(baselines)
    keys = goal_measures()
    per_variant, missed, required, failures, ratios = [], [], [], [], {}
    for i, label in enumerate(labels):
        d = design[i]
        best = min(names, key=lambda b: fall_key(baselines[b][i]))
        feasible = [b for b in names if baselines[b][i].feasible]
        ok = bool(d.feasible)
        if feasible:
            required.append(label)
            if not ok:
                missed.append(label)
        failures += _worse(label, d, best, baselines[best][i], keys)
        ratios[label] = _damage_ratio(d, baselines[best][i])
        per_variant.append({"label": label, "best_baseline": best, "design_feasible": ok,
                            "feasible_baselines": feasible,
                            "f_star": {"design": _value(d, HEADLINE),
                                       **{b: _value(baselines[b][i], HEADLINE) for b in names}}})
    nominal = labels[0]
    part_a = {"met": nominal not in missed and len(missed) <= ALLOWED_MISSES, "required": len(required),
              "feasible_where_required": len(required) - len(missed), "missed": missed,
              "nominal_required": nominal in required, "nominal_met": nominal not in missed,
              "design_feasible": sum(v["design_feasible"] for v in per_variant)}
    failed = list(dict.fromkeys(f["variant"] for f in failures))
    worst = max(failures, key=lambda f: (f["ratio"] is None, f["ratio"] or 0.0)) if failures else None
    part_b = {"met": not failures, "variants_met": n - len(failed), "failed_variants": failed, "worst": worst,
              "failures": failures}
    values = [np.inf if r is None else r for r in ratios.values() if r is not False]
    median = float(np.median(values)) if values else None
    part_c = {"met": median is not None and median <= DAMAGE_FRACTION, "median_ratio": _num(median),
              "counted": len(values),
              "min_ratio": _num(min(values)) if values else None, "max_ratio": _num(max(values)) if values else None,
              "ratios": {k: (None if v is None or v is False else v) for k, v in ratios.items()}}
    record = {"format": FORMAT, "variants": list(labels), "baselines": names, "measures": keys,
              "allowed_misses": ALLOWED_MISSES, "damage_fraction": DAMAGE_FRACTION,
              "met": {"a": part_a["met"], "b": part_b["met"], "c": part_c["met"]},
              "a": part_a, "b": part_b, "c": part_c, "per_variant": per_variant}
    record["all_met"] = all(record["met"].values())
    record["lines"] = goal_lines(record)
    return record


def _worse(label: str, d: DamageReport, best: str, b: DamageReport, keys: list[str]) -> list[dict]:
    """The measures on which the design `d` is worse than the best baseline `b` (named `best`) in one variant: its
    value above the baseline's, or missing where the baseline has one (a design not scored). "ratio": design /
    baseline (None where the baseline's is 0 or the design's missing)."""
    out = []
    for key in keys:
        dv, bv = _value(d, key), _value(b, key)
        if bv is None or (dv is not None and dv <= bv):
            continue
        out.append({"variant": label, "measure": key, "design": dv, "baseline": bv, "best_baseline": best,
                    "ratio": dv / bv if dv is not None and bv > 0 else None})
    return out


def _damage_ratio(d: DamageReport, b: DamageReport) -> float | None | bool:
    """f*(design) / f*(best baseline) in one variant: None where the design has no f* (it counts as worst), False
    where the baseline has none or 0 (the variant does not count)."""
    dv, bv = _value(d, HEADLINE), _value(b, HEADLINE)
    if bv is None or bv <= 0:
        return False
    return None if dv is None else dv / bv


def _label(key: str) -> str:
    """A measure's name in a sentence: f* or the measure's headline name."""
    return symbol(key) if key == HEADLINE else measure_name(key)


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def goal_lines(record: Mapping) -> list[str]:
    """The goal's record (`goal_record`) in words: one sentence per part, then which parts were met."""
    n, a, b, c = len(record["variants"]), record["a"], record["b"], record["c"]
    a_line = (f"Goal (a), {PART_NAMES['a']} (in the nominal fall and in all but {record['allowed_misses']} of the {n} "
              f"variants), {_met(a['met'])}: the design is feasible in {a['feasible_where_required']} of the "
              f"{a['required']} variants where a baseline is (in {a['design_feasible']} of {n} in all)")
    if not a["required"]:
        a_line += "; no baseline is feasible in any variant, so it asks nothing"
    if a["missed"]:
        a_line += (f"; infeasible where a baseline is feasible in {', '.join(a['missed'])}"
                   + ("" if a["nominal_met"] else " (the nominal fall among them)"))
    b_line = (f"Goal (b), {PART_NAMES['b']} ({', '.join(_label(k) for k in record['measures'])}) in every variant, "
              f"{_met(b['met'])}: no worse on all of them in {b['variants_met']} of {n} variants")
    if (w := b["worst"]) is not None:
        how = (f"{w['design']:.4g} against {w['baseline']:.4g}" if w["design"] is not None
               else f"not scored against {w['baseline']:.4g}")
        times = f", {w['ratio']:.2f}×" if w["ratio"] is not None else ""
        who = BASELINE_LABELS.get(w["best_baseline"], w["best_baseline"])
        b_line += f"; worst: {_label(w['measure'])} {how} ({who}{times}) in {w['variant']}"
    if c["median_ratio"] is not None:
        most = "a fall not scored" if c["max_ratio"] is None else f"{c['max_ratio']:.2f}"
        c_text = (f"f*(design) / f*(best baseline) {c['median_ratio']:.2f} in the median of {c['counted']} variants "
                  f"(from {c['min_ratio']:.2f} to {most})")
    else:
        c_text = ("the design was not scored in the median variant" if c["counted"] else
                  "no variant has a best baseline with an f* to compare with")
    met = [p for p in PARTS if record["met"][p]]
    verdict = ("every part met." if len(met) == len(PARTS) else f"met {', '.join(f'({p})' for p in met) or 'none'}; "
               f"not met {', '.join(f'({p})' for p in PARTS if p not in met)}.")
    return [a_line + ".", b_line + ".", f"Goal (c), {PART_NAMES['c']}, {_met(c['met'])}: {c_text}.",
            f"Goal: {verdict}"]


def goal_cell(record: Mapping | None) -> str:
    """One design's goal in a table cell: "(a) yes 14/14 · (b) no · (c) no 0.81" (the figures: (a) feasible where
    required, (c) the median ratio), or "not checked" where there is no record."""
    if not record:
        return "not checked"
    yes = {p: "yes" if record["met"][p] else "**no**" for p in PARTS}
    a, c = record["a"], record["c"]
    ratio = "" if c["median_ratio"] is None else f" {c['median_ratio']:.2f}"
    return (f"(a) {yes['a']} {a['feasible_where_required']}/{a['required']} · (b) {yes['b']} "
            f"{record['b']['variants_met']}/{len(record['variants'])} · (c) {yes['c']}{ratio}")
