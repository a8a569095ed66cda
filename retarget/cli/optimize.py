"""`retarget optimize`: design a fall with CMA-ES."""

from __future__ import annotations

from pathlib import Path

import click

from retarget.cli.common import FINITE, SCENARIO_HELP, check_sequence, command_provenance, fall_line, with_warnings
from retarget.cli.group import cli


@cli.command()
@click.argument("fall", type=click.Path(dir_okay=False))
@click.option("--robot", "robot_name", default=None, help="Robot name or folder (default: the sequence's robot).")
@click.option("--scenario", "scenario_names", multiple=True, default=["push-back"], show_default=True,
              help="Scenario to design for; repeat for several (" + SCENARIO_HELP + ").")
@click.option("--push-speed", "push_speeds", type=FINITE, multiple=True,
              help="Push strength(s) (m/s); repeat for several. Every scenario is combined with every speed.")
@click.option("--friction", "frictions", type=FINITE, multiple=True, help="Floor friction(s); repeat for several.")
@click.option("--after", type=FINITE, default=None,
              help="Seconds simulated after the reaction starts (default 2.5); a longer sequence is cut.")
@click.option("--aggregate", type=click.Choice(["mean", "max"]), default="mean", show_default=True,
              help="Average or worst case over the scenarios.")
@click.option("--budget", type=click.IntRange(min=1), default=3000, show_default=True,
              help="Candidate evaluations, exactly (the seed's own evaluation besides).")
@click.option("--keyframes", type=click.IntRange(min=2), default=6, show_default=True, help="Keyframes in the design.")
@click.option("--seed", type=int, default=1, show_default=True, help="Random seed (same seed, same result).")
@click.option("--resume/--no-resume", default=True, show_default=True, help="Resume from out/history.jsonl.")
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/optimize", show_default=True)
def optimize(fall, robot_name, scenario_names, push_speeds, frictions, after, aggregate, budget, keyframes, seed,
             resume, output):
    """Design a better fall: CMA-ES over the keyframes of FALL, minimising the paper's objective with penalties."""
    from tqdm import tqdm

    from retarget.damage.evaluate import evaluate_named
    from retarget.design.optimizer import optimize as run
    from retarget.retargeting.sequence import load_sequence
    from retarget.robots.model import load_robot
    from retarget.sim.scenarios import scenario

    seq = load_sequence(fall)
    robot = load_robot(robot_name or seq.robot)
    scens = [scenario(n, speed=sp, friction=fr, after=after)
             for n in scenario_names for sp in (push_speeds or [None]) for fr in (frictions or [None])]
    check_sequence(seq, robot, scens[0], fall)
    click.echo(f"designing on {robot.name} over {len(scens)} scenario(s), budget {budget} evaluations, seed {seed}")
    with tqdm(total=budget, unit="eval", disable=None) as bar:
        def progress(n, best):
            bar.update(n)
            bar.set_postfix(best=f"{best:.3f}")

        res = run(robot, seq, scens, output, budget=budget, seed=seed, n_keyframes=keyframes, aggregate=aggregate,
                  resume=resume, progress=progress)
    click.echo(f"cost: seed {res.seed_cost:.3f} → best {res.best_cost:.3f} after {res.evaluations} evaluations")
    falls = [evaluate_named(robot, scens[0], "hold"), evaluate_named(robot, scens[0], seq, "seed"),
             evaluate_named(robot, scens[0], res.best, "designed")]
    click.echo(f"in {scens[0].name}:")
    for f in falls:
        click.echo(fall_line(f))
    from retarget.reports.damage_report import write_report
    from retarget.retargeting.sequence import save_sequence

    save_sequence(with_warnings(res.best), Path(output) / "best.json")
    write_report(robot, [falls[0], falls[2]], Path(output) / "report",
                 provenance=command_provenance({"fall": fall}, scenario=scens[0].as_dict()))
    click.echo(f"wrote {output}/best.json, history.jsonl, optimize.json, report/report.html")
