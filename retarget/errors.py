"""Errors a user can act on: each names the file, the place in it and the fix.

The CLI prints these without a traceback and exits non-zero; anything else is a bug.
"""

from __future__ import annotations

from pathlib import Path


class RetargetError(Exception):
    """An expected error caused by the user's input, with where it is and how to fix it."""

    def __init__(self, what: str, *, file: str | Path | None = None, where: str | None = None,
                 fix: str | None = None) -> None:
        self.what, self.file, self.where, self.fix = what, file, where, fix
        super().__init__(self.render())

    def render(self) -> str:
        """One readable message: `file: where: what (fix: ...)`."""
        head = ": ".join(str(p) for p in (self.file, self.where) if p)
        text = f"{head}: {self.what}" if head else self.what
        return f"{text}\n  fix: {self.fix}" if self.fix else text


class RobotFileError(RetargetError):
    """A robot folder (URDF or robot.json) that is missing, incomplete or invalid."""
