"""`retarget optimize`: design a fall with CMA-ES."""

from __future__ import annotations

from pathlib import Path

import click

from retarget.cli.common import (
    CONTROL_PERIOD_HELP,
    DEFAULT_ROBOT,
    FINITE,
    check_sequence,
    fall_line,
    refuse_not_scored,
    robot_option,
    scenario_option,
    sequence_robot,
)
from retarget.cli.group import cli

NO_LIMITS_HELP = ("Lift the bounds on work (budget, population, starts, cells) for a deliberate long run, as "
                  "RETARGET_NO_LIMITS=1 does.")


@cli.command()
@click.argument("fall", type=click.Path(dir_okay=False), required=False)
@robot_option
@scenario_option
@click.option("--push-speed", type=FINITE, default=None, help="Push strength (m/s); default 1.0.")
@click.option("--floor", type=click.Choice(["hard", "carpet"]), default="hard", show_default=True, help="Floor type.")
@click.option("--control-period", type=FINITE, default=None, help=CONTROL_PERIOD_HELP)
@click.option("--strategies/--no-strategies", default=True, show_default=True,
              help="Start from the strategy seeds (hold, limp, crouch, crouch-then-limp, brace, roll, bhuman, naoqi) "
                   "too.")
@click.option("--budget", type=click.IntRange(min=1), default=300, show_default=True,
              help="Candidate evaluations in all, the starts' own included (exactly); at most 100,000 without "
                   "--no-limits.")
@click.option("--starts", "n_starts", type=click.IntRange(min=1), default=2, show_default=True,
              help="How many of the best starts CMA-ES refines; at most 64 without --no-limits.")
@click.option("--parameterization", type=click.Choice(["joints", "basis", "portfolio"]), default="portfolio",
              show_default=True,
              help="What CMA-ES varies per keyframe: every joint's angle (joints), the coefficients of the "
                   "strategies' postures per joint group (basis), or joints from the best start and basis from the "
                   "next (portfolio; docs/studies/parameterization.md).")
@click.option("--valuable-goal/--no-valuable-goal", default=True, show_default=True,
              help="Keep the valuable parts (head, torso computer) off the floor as a goal of the cost; without it, "
                   "the design's f* beside one made with it is the goal's price.")
@click.option("--sample", "sample_name", type=click.Choice(["fast", "broad"]), default="fast", show_default=True,
              help="The variants of the uncertainty set every candidate is scored on: fast (nominal, weaker and "
                   "stronger push, lower friction) or broad (also the turned pushes, the other floor and the damping: "
                   "a design more robust over the set, in 2.25 times the time; docs/studies/sample.md).")
@click.option("--aggregate", type=click.Choice(["mean", "max"]), default="mean", show_default=True,
              help="A candidate's cost over the sample: the mean, or its worst variant (max: a higher minimum over "
                   "the set at the price of the median; docs/studies/sample.md).")
@click.option("--seed", type=int, default=1, show_default=True,
              help="Random seed, 0 to 2**32 - 1 (same seed, same result).")
@click.option("--spread/--no-spread", "with_spread", default=True, show_default=True,
              help="Score the result over the uncertainty set (min / median / max).")
@click.option("--resume/--no-resume", default=True, show_default=True, help="Resume the runs from their histories.")
@click.option("--no-limits", is_flag=True, help=NO_LIMITS_HELP)
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/optimize", show_default=True)
def optimize(fall, robot_name, scenario_name, push_speed, floor, control_period, strategies, budget, n_starts,
             parameterization, valuable_goal, sample_name, aggregate, seed, with_spread, resume, no_limits, output):
    """Design a fall: the strategy seeds and FALL (a sequence file, or a BVH whose first fall is retargeted; optional)
    scored over a sample of the uncertainty set, the best refined by CMA-ES, the result scored against no reaction
    (spread over the whole set) and reported."""
    from retarget.validate import lifted_limits

    with lifted_limits(no_limits):
        _optimize(fall, robot_name, scenario_name, push_speed, floor, control_period, strategies, budget, n_starts,
                  parameterization, valuable_goal, sample_name, aggregate, seed, with_spread, resume, output)


def _optimize(fall, robot_name, scenario_name, push_speed, floor, control_period, strategies, budget, n_starts,
              parameterization, valuable_goal, sample_name, aggregate, seed, with_spread, resume, output) -> None:
    from retarget.design.optimizer import check_budget, check_seed
    from retarget.design.search import NO_VALUABLE_GOAL, DesignConfig
    from retarget.robots.model import load_robot
    from retarget.sim.scenarios import scenario

    check_seed(seed)  # before any work (design_fall checks them again, with the rest)
    check_budget(budget)
    config = DesignConfig(budget=budget, n_starts=n_starts, seed=seed, strategies=strategies,
                          parameterization=parameterization, sample=sample_name, aggregate=aggregate, resume=resume,
                          **({} if valuable_goal else {"penalties": NO_VALUABLE_GOAL}))
    seeds = {}
    if fall:
        seq, robot = _seed_of(fall, robot_name)
        seeds["human" if Path(fall).suffix.lower() == ".bvh" else Path(fall).stem] = seq
    else:
        robot = load_robot(robot_name or DEFAULT_ROBOT)
    scen = scenario(scenario_name, speed=push_speed, floor=floor, control_period=control_period)
    if fall:
        check_sequence(seeds[next(iter(seeds))], robot, scen, fall)
    design_and_report(robot, scen, output, config, seeds=seeds, with_spread=with_spread,
                      inputs={"fall": fall} if fall else {})


def _seed_of(fall: str, robot_name: str | None):
    """The seed sequence of a sequence file or a BVH file, and its robot."""
    from retarget.retargeting.pipeline import retarget_file
    from retarget.robots.model import load_robot
    from retarget.sequence import load_sequence

    if Path(fall).suffix.lower() == ".bvh":
        robot = load_robot(robot_name or DEFAULT_ROBOT)
        click.echo(f"retargeting the first fall of {fall} onto {robot.name} ...")
        return retarget_file(fall, robot), robot
    return load_sequence(fall), sequence_robot(fall, robot_name)


def design_and_report(robot, scen, output, config, *, seeds=None, with_spread=True, inputs=None, report_dir=None,
                      shown_starts: tuple[str, ...] = ()) -> None:
    """Run the design workflow (`retarget.design.workflow.run_design` with `config`, a `DesignConfig`) with a progress
    bar, and print what it found, the design goal's parts met or not after the verdict (shared by `optimize`, `demo`
    and `library build`); the report goes to `report_dir` (default output/report); `shown_starts`: starts reported
    beside the winning one."""
    from tqdm import tqdm

    from retarget.cli.group import progress_disabled, recorded_warnings
    from retarget.design.workflow import describe, design_starts, run_design

    click.echo(describe(robot, scen, config, design_starts(robot, scen, config, seeds)))
    with tqdm(total=config.budget, unit="eval", disable=progress_disabled()) as bar:
        def progress(n, best):
            bar.update(n)
            bar.set_postfix(best=f"{best:.3f}")

        made = run_design(robot, scen, output, config, seeds=seeds, with_spread=with_spread, report_dir=report_dir,
                      shown_starts=shown_starts, inputs=inputs, progress=progress, warnings_so_far=recorded_warnings)
    click.echo(made.search_line() + "; cost parts: "
               + ", ".join(f"{k} {v:.3f}" for k, v in made.search.cost_parts.items() if k != "cost"))
    for line in [*made.verdict.lines(), *(made.goal["lines"] if made.goal else [])]:
        click.echo(line)
    click.echo(f"in {scen.name}:")
    for f in made.verdict.shown():
        click.echo(fall_line(f))
    for label, s in made.verdict.spreads.items():
        r = s.ratio_unit_free
        if r.median is not None:
            click.echo(f"{label}: over {len(s.labels)} variants f*(no reaction) / f* = min {r.min:.2f}, median "
                       f"{r.median:.2f}, max {r.max:.2f}")
    for w in made.verdict.warnings:
        click.echo(f"WARNING: {w}")
    click.echo(f"wrote {output}/best.json, search.json, verdict.json, start_*/ (CMA-ES runs); "
               f"report: {made.report / 'report.html'}")
    refuse_not_scored(made.verdict.falls, made.report / "damage.json")
