"""`retarget robots`: list robots and their joints."""

from __future__ import annotations

import click

from retarget.cli.group import cli


@cli.command()
@click.argument("robots", nargs=-1)
@click.option("--joints/--no-joints", default=True, help="List each robot's joints and limits.")
def robots(robots: tuple[str, ...], joints: bool) -> None:
    """List the available robots (or the named ones / robot folders) with joints, mass and height."""
    from retarget.robots.model import available_robots, load_robot
    from retarget.robots.pinocchio_model import robot_height

    for name in robots or available_robots():
        r = load_robot(name)
        click.echo(f"{r.name}: {r.description}")
        click.echo(f"  folder {r.folder}")
        click.echo(f"  {r.n} joints ({len(r.actuated)} motors), mass {r.mass:.3f} kg, height {robot_height(r):.3f} m")
        for follower, leader in r.couplings:
            click.echo(f"  {follower} is driven by {leader} (one motor)")
        click.echo("  frames: " + ", ".join(f"{k}={v}" for k, v in r.frames.items()))
        click.echo("  valuable parts: " + ", ".join(f"{p.name} ({p.what})" for p in r.valuable_parts))
        if joints:
            click.echo(f"  {'joint':<28}{'min deg':>9}{'max deg':>9}{'N m':>8}{'rad/s':>8}")
            for j in r.joints:
                click.echo(f"  {j.name:<28}{j.lower * 57.29578:>9.2f}{j.upper * 57.29578:>9.2f}"
                           f"{j.effort:>8.3f}{j.velocity:>8.3f}")
