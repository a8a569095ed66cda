"""What several commands share: scenario options, loading a fall or a baseline, printing falls, quality and reports."""

from __future__ import annotations

from pathlib import Path

import click

from retarget.errors import RetargetError


def print_falls(falls) -> None:
    click.echo(f"{len(falls)} fall(s) found:")
    for f in falls:
        click.echo(f"  [{f.index}] {f.onset_s:7.2f} s → impact {f.impact_s:7.2f} s ({f.first_contact}), rest "
                   f"{f.end_s:7.2f} s; pelvis drop {f.drop_m:.2f} m, peak descent {f.peak_descent_speed:.2f} m/s")


def quality_summary(seq) -> str:
    """The retargeting quality report in a few lines."""
    from retarget.retargeting.quality import QualityReport

    report = QualityReport.from_dict(seq.diagnostics)
    return "\n".join([f"{len(seq.times)} frames, {seq.duration:.3f} s on the robot "
                      f"(time scale {seq.provenance['parameters']['time_scale']:.3f}), {len(seq.keyframes)} keyframes",
                      *report.summary_lines()])


SCENARIO_HELP = ("push-back (pushed from the front, falls backwards), push-front, push-left, push-right, "
                 "or intentional (the sequence starts at t = 0)")


def scenario_options(f):
    f = click.option("--scenario", "scenario_name", default="push-back", show_default=True, help=SCENARIO_HELP)(f)
    f = click.option("--push-speed", type=float, default=None,
                     help="Push strength as the whole-body speed it would give (m/s); default 1.0.")(f)
    f = click.option("--timestep", type=float, default=None, help="Simulation timestep (s), at most 0.002.")(f)
    f = click.option("--floor", type=click.Choice(["hard", "carpet"]), default="hard", show_default=True,
                     help="Floor type: hard (lab floor: concrete, tiles) or carpet (artificial turf).")(f)
    return click.option("--friction", type=float, default=None,
                        help="Floor friction coefficient; default: the floor type's (hard 0.7, carpet 0.9).")(f)


def make_scenario(name: str, push_speed, timestep, friction, floor="hard"):
    from retarget.sim.scenarios import scenario

    return scenario(name, speed=push_speed, timestep=timestep, friction=friction, floor=floor)


def load_fall(arg: str, robot):
    """A sequence file, or a baseline name (hold, limp)."""
    from retarget.damage.evaluate import BASELINES
    from retarget.retargeting.sequence import load_sequence

    if arg in BASELINES:
        return arg
    seq = load_sequence(arg)
    if seq.robot != robot.name:
        from retarget.errors import RetargetError

        raise RetargetError(f"the sequence is for robot {seq.robot!r}, not {robot.name!r}", file=arg,
                            fix=f"pass --robot {seq.robot} or retarget the fall onto {robot.name}")
    return seq


def spread_over_uncertainty(robot, scen, fall, baseline: str, out, prov) -> dict:
    """Score `fall` and the baseline over the uncertainty set, print the ranges, write out/spread.json; the
    unit-free ratio's range as the report takes it."""
    from tqdm import tqdm

    from retarget.damage.spread import spread
    from retarget.io import write_json_atomic
    from retarget.sim.uncertainty import uncertainty_set

    variants = uncertainty_set(scen)
    with tqdm(total=1, desc=f"{len(variants)} variants", unit="set", disable=None) as bar:
        s = spread(robot, scen, fall, baseline=baseline, variants=variants)
        bar.update(1)
    for key, name in (("ratio_unit_free", "f*(no reaction) / f*"), ("ratio", "f(no reaction) / f"),
                      ("objective_unit_free", "f*"), ("objective", "f")):
        r = getattr(s, key)
        if r.median is not None:
            click.echo(f"spread over {len(variants)} variants: {name} min {r.min:.3f}, median {r.median:.3f}, "
                       f"max {r.max:.3f}")
    write_json_atomic(Path(out) / "spread.json", {"format": "retarget-spread/1", **s.as_dict(), "provenance": prov})
    r = s.ratio_unit_free
    return {"min": r.min, "median": r.median, "max": r.max, "n": len(variants)} if r.median is not None else {}


def report(robot, falls, out, prov, spread: dict | None = None) -> None:
    from retarget.reports.damage_report import write_report

    summary = write_report(robot, falls, out, provenance=prov, spread=spread)
    for f in falls:
        d = f.damage
        if d.status == "ok":
            touched = ", ".join(c.part for c in d.valuable_contacts) or "none"
            click.echo(f"{f.label:>14}: f = {d.objective:9.3f}, f* = {d.objective_unit_free:.4f}; first contact "
                       f"{d.first_contact} at {d.impact_speed:.2f} m/s; valuable parts on the ground: {touched}; "
                       f"{len(d.violations)} threshold/constraint flags")
        else:
            click.echo(f"{f.label:>14}: {d.status}: {'; '.join(d.messages)}")
    if "comparison" in summary and summary["comparison"]["objective"]["ratio_a_over_b"] is not None:
        click.echo(f"ratio f({falls[0].label}) / f({falls[1].label}) = "
                   f"{summary['comparison']['objective']['ratio_a_over_b']:.3f}")
        click.echo(f"unit-free ratio f*({falls[0].label}) / f*({falls[1].label}) = "
                   f"{summary['comparison']['objective_unit_free']['ratio_a_over_b']:.3f}")
    click.echo(f"report written to {out}/report.html (tables, plots, damage.json)")
    bad = [f for f in falls if f.damage.status == "diverged"]
    if bad:
        raise RetargetError(f"the simulation of {bad[0].label!r} diverged and was not scored: "
                            + "; ".join(bad[0].damage.messages),
                            fix="check the sequence (joint speeds, targets) or use a smaller --timestep")


def pair(text: str, what: str, n: int) -> list[float]:

    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != n:
        raise RetargetError(f"{what}: expected {n} comma-separated numbers, got {text!r}")
    return vals
