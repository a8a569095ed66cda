"""The `retarget` command line.

Every expected error (`RetargetError`) is printed as one readable message, exit status 2, without a
traceback; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import sys

import click

from retarget import __version__
from retarget.errors import RetargetError


class _Group(click.Group):
    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except RetargetError as exc:
            click.echo(f"error: {exc.render()}", err=True)
            sys.exit(2)


@click.group(cls=_Group)
@click.version_option(__version__, prog_name="retarget")
def cli() -> None:
    """Turn human fall motion capture into low-damage robot fall sequences."""


@cli.command()
@click.argument("robots", nargs=-1)
@click.option("--joints/--no-joints", default=True, help="List each robot's joints and limits.")
def robots(robots: tuple[str, ...], joints: bool) -> None:
    """List the available robots (or the named ones / robot folders) with joints, mass and height."""
    from retarget.kinematics import robot_height
    from retarget.robot import available_robots, load_robot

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


def main() -> None:
    """Console entry point."""
    cli()


if __name__ == "__main__":
    main()
