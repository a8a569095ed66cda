"""Impacts: the start of a new floor contact by a robot link, approaching fast enough."""

from __future__ import annotations

import numpy as np

from retarget.robots.model import Robot

DEBOUNCE_S = 0.01
IMPACT_MIN_SPEED = 0.2  # m/s: slower new contacts (settling on the floor) are not impacts


def debounce(on: np.ndarray, gap: int) -> np.ndarray:
    """(T, B) bool with every False run of at most `gap` steps between two True steps filled in."""
    T = len(on)
    idx = np.arange(T)[:, None]
    last = np.maximum.accumulate(np.where(on, idx, -1), axis=0)  # last True at or before each step (-1: none)
    nxt = np.minimum.accumulate(np.where(on, idx, T)[::-1], axis=0)[::-1]  # next True at or after (T: none)
    return on | ((last >= 0) & (nxt < T) & (nxt - last - 1 <= gap))


def foot_links(robot: Robot) -> set[str]:
    """The shaped links carrying the feet (the nearest shaped ancestor-or-self of each foot frame)."""
    parent = {j.child: j.parent for j in robot.joints + robot.fixed_joints}
    out = set()
    for key in ("left_foot", "right_foot"):
        ln = robot.frames[key]
        while ln is not None and not robot.links[ln][1]:
            ln = parent.get(ln)
        if ln:
            out.add(ln)
    return out
