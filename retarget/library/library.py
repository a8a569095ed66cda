"""A fall library: for one robot, a designed fall per direction, each with the tilt directions at detection it is
meant for, and the detector that picks among them (`retarget-library/1`, JSON).

Directions are those of `retarget.detector.tilt_direction_deg` (0 front, 90 left, 180 back, -90 right); a fall's
range runs counter-clockwise from `from_deg` to `to_deg`. A direction in no range goes to the fall whose range's
middle is nearest (`FallLibrary.pick`); `gaps` and overlaps are reported when the library is built or read.

`build_library` assembles a library from `retarget optimize` results (a folder with best.json, search.json and
verdict.json, or a sequence file), one per direction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from retarget.detector import Detector
from retarget.errors import RetargetError, warn
from retarget.io import file_sha256, provenance, read_json, versioned_object, write_json_atomic
from retarget.retargeting.sequence import FallSequence, load_sequence, sequence_from_dict, sequence_to_dict

LIBRARY_FORMAT = "retarget-library/1"
DIRECTION_RANGES = {"front": (-45.0, 45.0), "left": (45.0, 135.0), "back": (135.0, -135.0),
                    "right": (-135.0, -45.0)}
"""The default range (deg, counter-clockwise from, to) of each of the four named falls."""
DEFAULT_CONTROL_PERIOD_S = 0.01  # the runtime is fed IMU samples at 100 Hz (the NAO's DCM runs at 100 Hz)


def wrap_deg(a: float) -> float:
    """An angle (deg) in (-180, 180]."""
    return a - 360.0 * math.ceil((a - 180.0) / 360.0)


@dataclass(frozen=True)
class LibraryFall:
    """One fall of a library: its name, the direction range (deg) it is meant for, the sequence, and where it came
    from (the source file, its SHA-256, and the design's verdict figures when the source had them)."""

    name: str
    from_deg: float
    to_deg: float
    sequence: FallSequence
    source: Mapping[str, Any] = field(default_factory=dict)

    @property
    def width_deg(self) -> float:
        """The range's width (deg, in (0, 360])."""
        w = (self.to_deg - self.from_deg) % 360.0
        return w if w > 0 else 360.0

    @property
    def middle_deg(self) -> float:
        return wrap_deg(self.from_deg + self.width_deg / 2)

    def covers(self, direction_deg: float) -> bool:
        return (direction_deg - self.from_deg) % 360.0 < self.width_deg


@dataclass(frozen=True)
class FallLibrary:
    """A robot's falls, the detector that starts them, the control period (s) the runtime is fed at, and whether
    the runtime plays the picked fall (`blend` False) or interpolates between the two falls whose range middles
    surround the direction (`neighbours`)."""

    robot: str
    joint_names: tuple[str, ...]
    falls: tuple[LibraryFall, ...]
    detector: Detector = field(default_factory=Detector)
    control_period_s: float = DEFAULT_CONTROL_PERIOD_S
    provenance: Mapping[str, Any] = field(default_factory=dict)
    blend: bool = False

    def pick(self, direction_deg: float) -> LibraryFall:
        """The fall for a tilt direction (deg): the one whose range holds it, else the nearest range middle."""
        for f in self.falls:
            if f.covers(direction_deg):
                return f
        return min(self.falls, key=lambda f: abs(wrap_deg(direction_deg - f.middle_deg)))

    def neighbours(self, direction_deg: float) -> tuple[LibraryFall, LibraryFall, float]:
        """The falls A and B whose range middles surround the direction (counter-clockwise from A to B) and the
        weight w (0..1) of B: w = the angle from A's middle to the direction over that from A's to B's."""
        ordered = sorted(self.falls, key=lambda f: f.middle_deg % 360.0)
        if len(ordered) == 1:
            return ordered[0], ordered[0], 0.0
        d = direction_deg % 360.0
        k = max((i for i, f in enumerate(ordered) if f.middle_deg % 360.0 <= d), default=len(ordered) - 1)
        a, b = ordered[k], ordered[(k + 1) % len(ordered)]
        span = (b.middle_deg - a.middle_deg) % 360.0 or 360.0
        return a, b, ((direction_deg - a.middle_deg) % 360.0) / span

    def gaps(self) -> list[tuple[float, float]]:
        """The direction ranges (deg, from, to) that no fall covers, at 1 deg resolution."""
        free = [d for d in range(-179, 181) if not any(f.covers(d) for f in self.falls)]
        out: list[tuple[float, float]] = []
        for d in free:
            if out and d == out[-1][1] + 1:
                out[-1] = (out[-1][0], d)
            else:
                out.append((d, d))
        return [(float(a), float(b)) for a, b in out]

    def overlaps(self) -> list[tuple[str, str]]:
        """Pairs of falls whose ranges overlap."""
        return [(a.name, b.name) for i, a in enumerate(self.falls) for b in self.falls[i + 1:]
                if any(a.covers(d) and b.covers(d) for d in range(-179, 181))]


def library_to_dict(lib: FallLibrary) -> dict[str, Any]:
    """The library as its file's JSON object."""
    return {"format": LIBRARY_FORMAT, "robot": lib.robot, "joint_names": list(lib.joint_names),
            "detector": lib.detector.__dict__, "control_period_s": lib.control_period_s, "blend": lib.blend,
            "falls": [{"name": f.name, "from_deg": f.from_deg, "to_deg": f.to_deg, "source": dict(f.source),
                       "sequence": sequence_to_dict(f.sequence)} for f in lib.falls],
            "provenance": dict(lib.provenance)}


def _number(d: Mapping, key: str, file, where: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise RetargetError(f"{key} must be a number in [{lo:g}, {hi:g}], not {v!r}", file=file,
                            where=f"{where}.{key}" if where else key)
    return float(v)


def library_from_dict(d: Any, file: str | Path | None = None) -> FallLibrary:
    """The library of a file's JSON object; anything else gets a `RetargetError` naming the field."""
    versioned_object(d, LIBRARY_FORMAT, "fall library", "retarget library build",
                     ("robot", "joint_names", "falls", "detector"), file)
    det = d["detector"]
    if not isinstance(det, dict) or set(det) != set(Detector.__dataclass_fields__):
        raise RetargetError(f"detector must have exactly {', '.join(Detector.__dataclass_fields__)}", file=file,
                            where="detector")
    detector = Detector(**{k: _number(det, k, file, "detector", 0.0) for k in det})
    period = _number(d, "control_period_s", file, "", 1e-4, 1.0) if "control_period_s" in d \
        else DEFAULT_CONTROL_PERIOD_S
    if not isinstance(d["falls"], list) or not d["falls"]:
        raise RetargetError("falls must be a non-empty list", file=file, where="falls")
    names = tuple(d["joint_names"]) if isinstance(d["joint_names"], list) else ()
    falls = []
    for k, f in enumerate(d["falls"]):
        where = f"falls[{k}]"
        if not isinstance(f, dict) or not isinstance(f.get("name"), str) or "sequence" not in f:
            raise RetargetError("a fall needs a name and a sequence", file=file, where=where)
        seq = sequence_from_dict(f["sequence"], file)
        if seq.robot != d["robot"] or seq.joint_names != names:
            raise RetargetError(f"fall {f['name']!r} is for robot {seq.robot!r} with other joints than the "
                                f"library's ({d['robot']!r})", file=file, where=where,
                                fix="build the library from designs of one robot (retarget library build)")
        falls.append(LibraryFall(f["name"], _number(f, "from_deg", file, where, -360, 360),
                                 _number(f, "to_deg", file, where, -360, 360), seq, dict(f.get("source", {}))))
    blend = d.get("blend", False)
    if not isinstance(blend, bool):
        raise RetargetError(f"blend must be true or false, not {blend!r}", file=file, where="blend")
    lib = FallLibrary(d["robot"], names, tuple(falls), detector, period, dict(d.get("provenance", {})), blend)
    _warn_coverage(lib, file)
    return lib


def _warn_coverage(lib: FallLibrary, file: str | Path | None) -> None:
    if lib.gaps():
        warn("no fall covers the directions " + ", ".join(f"{a:g}..{b:g} deg" for a, b in lib.gaps())
             + "; they get the fall of the nearest range", file=file, where="falls",
             fix="widen the falls' ranges (from_deg, to_deg) or add a fall for them")
    if lib.overlaps():
        warn("overlapping ranges: " + ", ".join(f"{a} and {b}" for a, b in lib.overlaps())
             + "; the first listed wins", file=file, where="falls", fix="make the ranges meet without overlap")


def replace_fall(lib: FallLibrary, name: str, seq: FallSequence) -> FallLibrary:
    """The library with fall `name`'s sequence replaced by `seq` (its range kept, its source marked edited)."""
    if name not in [f.name for f in lib.falls]:
        raise RetargetError(f"the library has no fall {name!r}", where="falls",
                            fix=f"use one of {', '.join(f.name for f in lib.falls)}")
    seq = _in_order(seq, lib.joint_names, None)
    falls = tuple(replace(f, sequence=seq, source={**f.source, "edited_with": "retarget design"})
                  if f.name == name else f for f in lib.falls)
    return replace(lib, falls=falls)


def save_library(lib: FallLibrary, path: str | Path) -> Path:
    """Write the library as JSON (atomically)."""
    return write_json_atomic(path, library_to_dict(lib))


def load_library(path: str | Path) -> FallLibrary:
    """Read a library file; a file that is not one gets a `RetargetError` naming the field."""
    return library_from_dict(read_json(path, "library file"), Path(path))


def design_source(path: str | Path) -> tuple[FallSequence, dict[str, Any]]:
    """A designed fall and its source record from an optimize result folder (its best.json, and the verdict's
    figures from verdict.json when there) or from a sequence file."""
    path = Path(path)
    seq_file = path / "best.json" if path.is_dir() else path
    if not seq_file.is_file():
        raise RetargetError("no designed fall here", file=path,
                            fix="give a folder written by retarget optimize (with best.json) or a sequence file")
    seq = load_sequence(seq_file)
    source: dict[str, Any] = {"file": str(seq_file), "sha256": file_sha256(seq_file)}
    verdict = path / "verdict.json"
    if path.is_dir() and verdict.is_file():
        spreads = read_json(verdict, "verdict file").get("spreads", {})
        source["spreads"] = spreads
    search = path / "search.json"
    if path.is_dir() and search.is_file():
        s = read_json(search, "search file")
        source["scenario"], source["winner"] = s.get("scenario", {}).get("name"), s.get("winner")
    return seq, source


def build_library(robot_name: str, joint_names: tuple[str, ...], designs: Mapping[str, str | Path], *,
                  detector: Detector | None = None, control_period_s: float = DEFAULT_CONTROL_PERIOD_S,
                  ranges: Mapping[str, tuple[float, float]] = DIRECTION_RANGES, blend: bool = False) -> FallLibrary:
    """A library from one design per direction name (`designs`: name → optimize folder or sequence file), each
    meant for its `ranges` entry; the sequences are put in the robot's joint order `joint_names`."""
    falls = []
    for name, path in designs.items():
        if name not in ranges:
            raise RetargetError(f"no direction range for {name!r}", where=name,
                                fix=f"name the designs by direction ({', '.join(ranges)})")
        seq, source = design_source(path)
        if seq.robot != robot_name:
            raise RetargetError(f"the design is for robot {seq.robot!r}, not {robot_name!r}", file=path,
                                fix=f"design the {name} fall for {robot_name} (retarget optimize --robot "
                                    f"{robot_name})")
        falls.append(LibraryFall(name, *ranges[name], _in_order(seq, joint_names, path), source))
    lib = FallLibrary(robot_name, tuple(joint_names), tuple(falls), detector or Detector(), control_period_s,
                      provenance({k: Path(v) / "best.json" if Path(v).is_dir() else Path(v)
                                  for k, v in designs.items()}), blend)
    _warn_coverage(lib, None)
    return lib


def _in_order(seq: FallSequence, joint_names: tuple[str, ...], path) -> FallSequence:
    """The sequence with its targets (and stiffness) in the order `joint_names`."""
    if seq.joint_names == tuple(joint_names):
        return seq
    missing = [n for n in joint_names if n not in seq.joint_names]
    if missing:
        raise RetargetError(f"the design has no targets for joints {missing}", file=path,
                            fix="design the fall for this robot")
    return replace(seq, joint_names=tuple(joint_names), targets=seq.for_robot(tuple(joint_names)))
