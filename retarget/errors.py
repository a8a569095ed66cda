"""Errors a user can act on: each names the file, the place in it and the fix; and warnings about input that is
doubtful but usable.

The CLI prints errors without a traceback and exits with their `exit_code` (2: bad input; 3: a fall that was
simulated but not scored, its report written); anything else is a bug. It prints each `RetargetWarning` as
`warning: ...` and keeps it in the provenance of the files it writes.
"""

from __future__ import annotations

import warnings
from pathlib import Path


class RetargetError(Exception):
    """An expected error caused by the user's input, with where it is and how to fix it."""

    exit_code = 2  # the CLI's exit status for this error

    def __init__(self, what: str, *, file: str | Path | None = None, where: str | None = None,
                 fix: str | None = None) -> None:
        self.what, self.file, self.where, self.fix = what, file, where, fix
        super().__init__(self.render())

    def render(self) -> str:
        """One readable message: `file: where: what (fix: ...)`."""
        return _render(self.what, self.file, self.where, self.fix)


def _render(what: str, file: str | Path | None, where: str | None, fix: str | None) -> str:
    head = ": ".join(str(p) for p in (file, where) if p)
    text = f"{head}: {what}" if head else what
    return f"{text}\n  fix: {fix}" if fix else text


class RobotFileError(RetargetError):
    """A robot folder (URDF or robot.json) that is missing, incomplete or invalid."""


class FallNotScored(RetargetError):
    """A fall that was simulated but could not be scored (the robot did not fall, or the simulation diverged); its
    report is written and says why."""

    exit_code = 3


class RetargetWarning(UserWarning):
    """Input that is doubtful but usable: what was done with it, where it is, and how to silence the warning."""


def warn(what: str, *, file: str | Path | None = None, where: str | None = None, fix: str | None = None) -> None:
    """Warn (`RetargetWarning`) about doubtful but usable input, written like an error: `file: where: what` and the
    fix (what to change so that the warning goes away)."""
    warnings.warn(_render(what, file, where, fix), RetargetWarning, stacklevel=3)
