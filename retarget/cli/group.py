"""The `retarget` command group: every expected error (`RetargetError`) is printed as one readable message,
exit status 2, without a traceback; anything else is a bug and keeps its traceback."""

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
        except KeyboardInterrupt:
            click.echo("interrupted: the files already written are kept (optimize resumes from its checkpoint "
                       "when run again with the same options)", err=True)
            sys.exit(130)


@click.group(cls=_Group)
@click.version_option(__version__, prog_name="retarget")
def cli() -> None:
    """Turn human fall motion capture into low-damage robot fall sequences."""
