"""BVH reader written for real files.

Handles per-joint channel orders (any of the six Euler orders, rotation channels before or after
position channels), 3- and 6-channel joints, End Sites, the file's own Frame Time, CRLF line endings,
trailing spaces, and a header frame count one more or one less than the rows that follow (a warning).
Anything else malformed (truncated motion, a row with the wrong number of values, a NaN, a bad hierarchy, a joint
name used twice, a Frame Time outside 10 µs..1 s, a value too large to be a position or an angle in any unit)
raises `BvhError` with the file name and line number.

Conventions: a joint's rotation channels compose intrinsically in the order listed (``Zrotation Yrotation
Xrotation`` → R = Rz · Ry · Rx); a joint with position channels takes its translation from them instead
of its OFFSET (the root's OFFSET is ignored when it has position channels, as LAFAN1 and most exporters
expect). Positions are returned in the file's units and axes: `retarget.motion` converts them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from retarget.errors import RetargetError, warn

CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
FRAME_TIMES = (1e-5, 1.0)  # s: 100,000 to 1 frames per second
MAX_MAGNITUDE = 1e6  # the largest OFFSET or motion value: a kilometre in mm, 2,800 turns in degrees


class BvhError(RetargetError):
    """A BVH file that cannot be read."""


@dataclass(frozen=True)
class BvhSkeleton:
    """Joint tree in file order. End Sites are joints with no channels named ``<parent>_End``.

    names (J,), parents (J,) (-1 for the root), offsets (J, 3) in file units, channels: per joint the
    tuple of channel names, channel_start (J,) index of each joint's first value in a motion row."""

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    channel_start: np.ndarray
    end_site: np.ndarray  # (J,) bool

    @property
    def n_channels(self) -> int:
        return int(sum(len(c) for c in self.channels))


@dataclass(frozen=True)
class BvhData:
    """A parsed BVH file: skeleton, frame time (s), the raw motion values (T, n_channels) and the line number
    (1-based) of the first motion row."""

    path: Path
    skeleton: BvhSkeleton
    frame_time: float
    values: np.ndarray
    first_line: int

    def line_of(self, frame: int) -> str:
        """Where motion frame `frame` (0-based) is in the file: "line N (frame k)"."""
        return f"line {self.first_line + frame} (frame {frame})"


def _fail(path: Path, line: int, what: str, fix: str | None = None) -> BvhError:
    return BvhError(what, file=path, where=f"line {line}", fix=fix)


def _parse_hierarchy(path: Path, lines: list[str]) -> tuple[BvhSkeleton, int]:
    """Parse HIERARCHY; returns the skeleton and the index of the MOTION line."""
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_site: list[bool] = []
    stack: list[int] = []
    pending: int | None = None  # joint declared, waiting for its "{"
    declared: dict[str, int] = {}  # joint name -> line of its ROOT/JOINT
    i = 0
    while i < len(lines) and not lines[i].strip():
        i += 1
    if i >= len(lines) or lines[i].strip().upper() != "HIERARCHY":
        raise _fail(path, i + 1, "expected HIERARCHY", "a BVH file starts with HIERARCHY")
    i += 1
    while i < len(lines):
        tok = lines[i].split()
        ln = i + 1
        i += 1
        if not tok:
            continue
        key = tok[0].upper()
        if key in ("ROOT", "JOINT"):
            if key == "ROOT" and (stack or names):
                raise _fail(path, ln, "a second ROOT", "a BVH file holds one skeleton")
            if key == "JOINT" and not stack:
                raise _fail(path, ln, "JOINT outside any ROOT")
            if len(tok) < 2:
                raise _fail(path, ln, f"{key} without a name")
            name = " ".join(tok[1:])
            if name in declared:
                raise _fail(path, ln, f"joint {name!r} is declared twice (first at line {declared[name]})",
                            "give every joint its own name")
            declared[name] = ln
            names.append(name)
            parents.append(stack[-1] if stack else -1)
            offsets.append([math.nan] * 3)
            channels.append(())
            end_site.append(False)
            pending = len(names) - 1
        elif key == "END":
            if not stack:
                raise _fail(path, ln, "End Site outside any joint")
            names.append(f"{names[stack[-1]]}_End")
            parents.append(stack[-1])
            offsets.append([math.nan] * 3)
            channels.append(())
            end_site.append(True)
            pending = len(names) - 1
        elif key == "{":
            if pending is None:
                raise _fail(path, ln, "'{' without a joint before it")
            stack.append(pending)
            pending = None
        elif key == "}":
            if not stack:
                raise _fail(path, ln, "unbalanced '}'")
            j = stack.pop()
            if any(math.isnan(v) for v in offsets[j]):
                raise _fail(path, ln, f"joint {names[j]!r} has no OFFSET")
        elif key == "OFFSET":
            if not stack:
                raise _fail(path, ln, "OFFSET outside any joint")
            try:
                off = [float(v) for v in tok[1:]]
            except ValueError:
                off = []
            if len(off) != 3 or not all(math.isfinite(v) for v in off):
                raise _fail(path, ln, f"OFFSET needs 3 finite numbers, got {' '.join(tok[1:])!r}")
            if max(map(abs, off)) > MAX_MAGNITUDE:
                raise _fail(path, ln, f"OFFSET {' '.join(tok[1:])} is larger than {MAX_MAGNITUDE:g} (in any unit "
                            "a bone is shorter)", "check the exporter's units")
            offsets[stack[-1]] = off
        elif key == "CHANNELS":
            if not stack or end_site[stack[-1]]:
                raise _fail(path, ln, "CHANNELS outside a joint (End Sites have none)")
            try:
                n = int(tok[1])
            except (IndexError, ValueError):
                raise _fail(path, ln, "CHANNELS needs a count") from None
            chans = tuple(tok[2:])
            if n != len(chans):
                raise _fail(path, ln, f"CHANNELS says {n} but lists {len(chans)}: {' '.join(chans)}",
                            "make the count equal the channel names that follow")
            bad = [c for c in chans if c not in CHANNELS]
            if bad or n not in (3, 6) or len(set(chans)) != n:
                raise _fail(path, ln, f"unsupported channels {' '.join(chans)}",
                            "use 3 rotations, or 3 positions and 3 rotations, each once")
            if sum(c.endswith("rotation") for c in chans) != 3:
                raise _fail(path, ln, "a joint needs its three rotation channels")
            channels[stack[-1]] = chans
        elif key == "MOTION":
            if stack or pending is not None:
                raise _fail(path, ln, "MOTION before the hierarchy is closed", "check the '{' and '}' pairs")
            if not names:
                raise _fail(path, ln, "no joints before MOTION")
            break
        else:
            raise _fail(path, ln, f"unexpected {tok[0]!r} in the hierarchy")
    else:
        raise _fail(path, len(lines), "no MOTION section", "the file is truncated or not a BVH file")
    counts = [len(c) for c in channels]
    start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
    skel = BvhSkeleton(tuple(names), np.array(parents), np.array(offsets, dtype=float), tuple(channels), start,
                       np.array(end_site))
    return skel, i - 1


def _header_value(path: Path, lines: list[str], i: int, label: str) -> str:
    if i >= len(lines) or not lines[i].strip().lower().startswith(label.lower()):
        raise _fail(path, i + 1, f"expected '{label}'", "MOTION is followed by 'Frames: N' and 'Frame Time: dt'")
    return lines[i].split(":", 1)[1].strip()


def read_bvh(path: str | Path) -> BvhData:
    """Read a BVH file. Raises `BvhError` (file, line, fix) for anything malformed."""
    path = Path(path)
    try:
        text = path.read_text(errors="strict")
    except FileNotFoundError:
        raise BvhError("file not found", file=path) from None
    except (UnicodeDecodeError, OSError) as exc:
        raise BvhError(f"cannot read file: {exc}", file=path, fix="a BVH file is plain text") from None
    lines = text.splitlines()
    skel, m = _parse_hierarchy(path, lines)
    try:
        n_frames = int(_header_value(path, lines, m + 1, "Frames"))
    except ValueError:
        raise _fail(path, m + 2, "Frames is not a whole number") from None
    try:
        frame_time = float(_header_value(path, lines, m + 2, "Frame Time"))
    except ValueError:
        raise _fail(path, m + 3, "Frame Time is not a number") from None
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise _fail(path, m + 3, f"Frame Time must be a positive number of seconds, got {frame_time}")
    if not FRAME_TIMES[0] <= frame_time <= FRAME_TIMES[1]:
        raise _fail(path, m + 3, f"Frame Time {frame_time:g} s is outside {FRAME_TIMES[0]:g}..{FRAME_TIMES[1]:g} s "
                    f"({1 / FRAME_TIMES[0]:,.0f} to {1 / FRAME_TIMES[1]:g} frames per second)",
                    "write the time between frames in seconds (0.008333 at 120 fps)")
    first = m + 3
    rows = lines[first:]
    while rows and not rows[-1].strip():
        rows.pop()
    nc = skel.n_channels
    counts = [len(r.split()) for r in rows]
    for k, c in enumerate(counts):
        if c != nc:
            if k == len(rows) - 1 and 0 < c < nc:
                raise _fail(path, first + k + 1, f"truncated motion: the last row has {c} of {nc} values",
                            "the file was cut off; re-export it or drop the last row")
            raise _fail(path, first + k + 1, f"a motion row has {c} values, the hierarchy declares {nc} channels")
    if not rows:
        raise _fail(path, first + 1, "no motion rows")
    if len(rows) < n_frames - 1:
        raise _fail(path, first + len(rows), f"truncated motion: the header says {n_frames} frames, "
                    f"the file holds {len(rows)}", "the file was cut off; re-export it")
    if len(rows) > n_frames + 1:
        raise _fail(path, m + 2, f"the header says {n_frames} frames but {len(rows)} rows follow",
                    "set 'Frames:' to the number of motion rows")
    if len(rows) != n_frames:
        warn(f"header says {n_frames} frames, {len(rows)} rows follow; using the rows", file=path,
             where=f"line {m + 2}", fix=f"set 'Frames: {len(rows)}'")
    try:
        values = np.array(" ".join(rows).split(), dtype=float).reshape(len(rows), nc)
    except ValueError:
        for k, r in enumerate(rows):
            try:
                [float(v) for v in r.split()]
            except ValueError as exc:
                raise _fail(path, first + k + 1, f"not a number: {exc}") from None
        raise
    for bad, what, fix in ((~np.isfinite(values), "", "motion values must be finite numbers"),
                           (np.abs(values) > MAX_MAGNITUDE, f" is larger than {MAX_MAGNITUDE:g}: not a position or "
                            "an angle in any unit", "repair or delete that frame")):
        if bad.any():
            k, c = np.argwhere(bad)[0]
            joint = skel.names[int(np.searchsorted(skel.channel_start, c, side="right") - 1)]
            raise _fail(path, first + int(k) + 1, f"value {values[k, c]:g} in channel {c + 1} (joint {joint!r}){what}",
                        fix)
    return BvhData(path, skel, frame_time, values, first + 1)


def forward_kinematics(data: BvhData, frames: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Global joint positions (T, J, 3) in file units and global rotations (T, J, 3, 3) in file axes."""
    sk = data.skeleton
    vals = data.values if frames is None else data.values[frames]
    T, J = len(vals), len(sk.names)
    pos = np.zeros((T, J, 3))
    rot = np.zeros((T, J, 3, 3))
    for j in range(J):
        chans = sk.channels[j]
        s = sk.channel_start[j]
        local_t = np.broadcast_to(sk.offsets[j], (T, 3))
        if chans:
            rot_idx = [s + k for k, c in enumerate(chans) if c.endswith("rotation")]
            order = "".join(chans[k][0] for k, c in enumerate(chans) if c.endswith("rotation"))
            local_r = Rotation.from_euler(order.upper(), vals[:, rot_idx], degrees=True).as_matrix()
            if len(chans) == 6:
                pos_idx = [s + next(k for k, c in enumerate(chans) if c == f"{ax}position") for ax in "XYZ"]
                local_t = vals[:, pos_idx]
        else:
            local_r = np.broadcast_to(np.eye(3), (T, 3, 3))
        p = sk.parents[j]
        if p < 0:
            pos[:, j] = local_t
            rot[:, j] = local_r
        else:
            pos[:, j] = pos[:, p] + np.einsum("tij,tj->ti", rot[:, p], local_t)
            rot[:, j] = rot[:, p] @ local_r
    return pos, rot
