"""Robot folders: one URDF (kinematics, inertia, limits, collision shapes) plus robot.json (what a URDF
cannot hold: servo model, standing posture, semantic frames, valuable parts, damage parameters).

`load_robot("nao")`, `load_robot("h1")` or `load_robot("path/to/my_robot")` return one `Robot`; the
Pinocchio, PlaCo and MuJoCo models are all built from its URDF (see `retarget.kinematics` and
`retarget.mjmodel`), so no second hand-kept model can drift from it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from retarget.conventions import SHAPE_KINDS
from retarget.errors import RobotFileError, warn
from retarget.io import read_json, shipped_dir
from retarget.robots.meshes import hull_vertices

ROBOTS_DIR = shipped_dir("robots")
FORMAT = "retarget-robot/1"
SEMANTIC_FRAMES = ("pelvis", "torso", "head", "left_hand", "right_hand", "left_foot", "right_foot")
LOADS = ("axial", "radial", "rotational", "radial_torque")
SERVO_FIELDS = ("kp", "kv", "damping", "armature", "frictionloss")
MIN_INERTIA = 1e-12  # kg m^2: the smallest principal moment of a link with mass


@dataclass(frozen=True)
class JointSpec:
    """A URDF joint. Positions in m in the parent link frame; limits in rad, N m, rad/s."""

    name: str
    kind: str  # "revolute" or "fixed"
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    effort: float
    velocity: float
    mimic: str | None  # the joint this one copies (multiplier 1, offset 0), or None


@dataclass(frozen=True)
class Shape:
    """A collision shape of a link, posed in the link at `xyz` (m), `rpy` (rad), with `size` (m): box (x, y, z),
    sphere (radius,), cylinder and capsule (radius, length along the shape's z; a capsule's length is that of the
    cylinder between its two hemispherical ends), as the URDF gives them; a mesh is collided as its convex hull, and
    its size is the hull's vertices in the shape's frame, scaled, (x0, y0, z0, x1, ...) (`hull`)."""

    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]

    @cached_property
    def hull(self) -> np.ndarray:
        """(K, 3) a mesh's hull vertices (m, shape frame), read-only."""
        out = np.reshape(np.array(self.size, dtype=float), (-1, 3))
        out.flags.writeable = False
        return out


@dataclass(frozen=True)
class ServoParams:
    """Position servo of one joint: kp (N m/rad), kv (N m s/rad) during the fall (the robot's own controller's
    gains), joint damping (N m s/rad), armature (kg m^2), frictionloss (N m); torque limit (N m) and speed limit
    (rad/s) from the URDF unless robot.json sets them; stance_kp, stance_kv the gains that hold the robot standing
    before the fall starts (robot.json "servo"."stance"; default: the fall gains)."""

    kp: float
    kv: float
    damping: float
    armature: float
    frictionloss: float
    torque_limit: float
    speed_limit: float
    stance_kp: float
    stance_kv: float


@dataclass(frozen=True)
class ValuablePart:
    """A part that must not hit the ground: its link, which of its shapes, and the allowed vertical
    contact speed (m/s)."""

    name: str
    link: str
    shape_index: tuple[int, ...]
    what: str
    max_vertical_speed: float


@dataclass(frozen=True)
class DamageParams:
    """What robot.json says about damage: the impulse window (s) after each impact, impulse thresholds per load
    (N s for forces, N m s for torques; per joint where given, else the defaults), joint weights beta_i (default 1),
    the joints of the objective in order (the NAO's paper joint IDs 1..22; empty: all joints in URDF order), and
    the largest acceptable first-contact speed (m/s)."""

    window_s: float
    default_thresholds: Mapping[str, float]
    thresholds: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    weights: Mapping[str, float] = field(default_factory=dict)
    paper_joint_ids: Mapping[str, str] = field(default_factory=dict)  # "1".."22" -> joint name
    max_impact_speed: float = math.inf


@dataclass(frozen=True)
class SimulationParams:
    """MuJoCo options of a robot: friction cone ("elliptic" or "pyramidal") and impratio (>= 1)."""

    cone: str = "elliptic"
    impratio: float = 10.0


@dataclass(frozen=True)
class Robot:
    """One robot loaded from its folder. Joint order everywhere is `joint_names` (URDF order)."""

    name: str
    folder: Path
    urdf_path: Path
    description: str
    root_link: str
    joints: tuple[JointSpec, ...]  # revolute joints, URDF order
    fixed_joints: tuple[JointSpec, ...]
    links: Mapping[str, tuple[float, tuple[Shape, ...]]]  # link -> (mass kg, shapes)
    frames: Mapping[str, str]  # semantic name -> link name
    imu_link: str
    valuable_parts: tuple[ValuablePart, ...]
    standing: np.ndarray  # (n,) rad
    servos: tuple[ServoParams, ...]  # (n,)
    damage: DamageParams
    simulation: SimulationParams = field(default_factory=SimulationParams)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def n(self) -> int:
        return len(self.joints)

    @cached_property
    def lower(self) -> np.ndarray:
        """(n,) lower joint limits, rad."""
        return np.array([j.lower for j in self.joints])

    @cached_property
    def upper(self) -> np.ndarray:
        """(n,) upper joint limits, rad."""
        return np.array([j.upper for j in self.joints])

    @cached_property
    def speed_limit(self) -> np.ndarray:
        """(n,) joint speed limits, rad/s."""
        return np.array([s.speed_limit for s in self.servos])

    @property
    def mass(self) -> float:
        """Total mass, kg."""
        return float(sum(m for m, _ in self.links.values()))

    @property
    def couplings(self) -> tuple[tuple[str, str], ...]:
        """(follower, leader) pairs of joints that are one motor (URDF mimic, multiplier 1)."""
        return tuple((j.name, j.mimic) for j in self.joints if j.mimic)

    @property
    def actuated(self) -> tuple[str, ...]:
        """Joints with their own motor (followers of a coupling are driven through their leader)."""
        return tuple(j.name for j in self.joints if not j.mimic)

    def chain(self, link: str) -> tuple[str, ...]:
        """The revolute joints from the root link down to `link`, root first."""
        parent = {j.child: j for j in self.joints + self.fixed_joints}
        out = []
        while link in parent:
            j = parent[link]
            if j.kind == "revolute":
                out.append(j.name)
            link = j.parent
        return tuple(reversed(out))

    def joint_groups(self) -> dict[str, tuple[str, ...]]:
        """The joints in three groups, by the chains they lie on: "legs" (root to the feet), "arms" (root to the
        hands, but the joints the legs share) and "trunk" (the rest: waist, neck, head), robot joint order."""
        legs = {j for f in ("left_foot", "right_foot") for j in self.chain(self.frames[f])}
        arms = {j for f in ("left_hand", "right_hand") for j in self.chain(self.frames[f])} - legs
        trunk_of_arms = set.intersection(*(set(self.chain(self.frames[f])) for f in ("left_hand", "right_hand")))
        arms -= trunk_of_arms  # a waist joint both arms hang from belongs to the trunk
        return {"legs": tuple(j for j in self.joint_names if j in legs),
                "arms": tuple(j for j in self.joint_names if j in arms),
                "trunk": tuple(j for j in self.joint_names if j not in legs | arms)}

    def adjacent_shaped_links(self) -> frozenset[tuple[str, str]]:
        """Pairs (sorted) of links with shapes joined through links without shapes only (the two halves of a 2- or
        3-axis joint, or parent and child): their shapes touch by construction, so they never count as
        colliding."""
        parent = {j.child: j.parent for j in self.joints + self.fixed_joints}
        shaped = {ln for ln, (_, shapes) in self.links.items() if shapes}
        pairs = set()
        for ln in shaped:
            p = parent.get(ln)
            while p is not None:
                if p in shaped:
                    pairs.add(tuple(sorted((ln, p))))
                    break
                p = parent.get(p)
        return frozenset(pairs)

    def index(self, joint: str) -> int:
        """Position of `joint` in `joint_names`."""
        try:
            return self.joint_names.index(joint)
        except ValueError:
            raise RobotFileError(f"no joint named {joint!r}", file=self.urdf_path,
                                 fix=f"use one of: {', '.join(self.joint_names)}") from None

    def thresholds(self) -> np.ndarray:
        """(n, 4) impulse thresholds per joint: axial, radial (N s), rotational, radial torque (N m s)."""
        d = self.damage
        base = [d.default_thresholds[k] for k in LOADS]
        return np.array([[d.thresholds.get(j, {}).get(k, base[i]) for i, k in enumerate(LOADS)]
                         for j in self.joint_names], dtype=float)

    def weights(self) -> np.ndarray:
        """(n,) joint importance weights beta_i (default 1)."""
        w = self.damage.weights
        return np.array([float(w.get(j, 1.0)) for j in self.joint_names])

    @property
    def objective_joints(self) -> tuple[str, ...]:
        """The joints the objective sums over, in order (the paper's joint IDs where given)."""
        ids = self.damage.paper_joint_ids
        return tuple(ids[str(k)] for k in range(1, len(ids) + 1)) if ids else self.joint_names

    def paper_joint_id(self, joint: str) -> str:
        """The paper's joint ID of `joint` ("" where it has none)."""
        return next((k for k, v in self.damage.paper_joint_ids.items() if v == joint), "")


def _floats(text: str | None, n: int, default: float, file: Path, where: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(x) for x in text.split())
    except ValueError:
        vals = ()
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise RobotFileError(f"expected {n} finite numbers, got {text!r}", file=file, where=where)
    return vals


def _origin(el: ET.Element, file: Path, where: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    o = el.find("origin")
    if o is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    return (_floats(o.get("xyz"), 3, 0.0, file, where + " origin xyz"),
            _floats(o.get("rpy"), 3, 0.0, file, where + " origin rpy"))


def _shape(el: ET.Element, xyz: tuple[float, ...], rpy: tuple[float, ...], path: Path, where: str) -> Shape:
    """The shape of a URDF `<geometry>` child element `el` (box, sphere, cylinder, capsule or mesh) at xyz, rpy."""
    if el.tag == "mesh":
        name = el.get("filename", "")
        if "://" in name or not name:
            raise RobotFileError(f"{where}: mesh filename {name!r} is not a path", file=path,
                                 fix="give the mesh file's path relative to the URDF's folder (package:// and other "
                                     "URIs cannot be resolved), e.g. meshes/head.stl")
        scale = _floats(el.get("scale"), 3, 1.0, path, where + " mesh scale")
        hull = hull_vertices(path.parent / name, scale, path, where)  # type: ignore[arg-type]
        return Shape("mesh", tuple(hull.ravel().tolist()), xyz, rpy)  # type: ignore[arg-type]
    if el.tag == "box":
        return Shape("box", _floats(el.get("size"), 3, 0.0, path, where + " box size"), xyz, rpy)  # type: ignore[arg-type]
    radius = _floats(el.get("radius"), 1, 0.0, path, where + " radius")
    if el.tag == "sphere":
        return Shape("sphere", radius, xyz, rpy)  # type: ignore[arg-type]
    length = _floats(el.get("length"), 1, 0.0, path, where + " length")
    return Shape(el.tag, (radius[0], length[0]), xyz, rpy)  # type: ignore[arg-type]  # cylinder or capsule


def _parse_urdf(path: Path):
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise RobotFileError(f"cannot read URDF: {exc}", file=path,
                             fix="check that the file exists and is well-formed XML") from None
    links: dict[str, tuple[float, tuple[Shape, ...]]] = {}
    inertias: dict[str, np.ndarray] = {}  # link -> (3, 3) kg m^2
    for ln in root.findall("link"):
        name = ln.get("name")
        if not name:
            raise RobotFileError("a <link> has no name", file=path)
        if name in links:
            raise RobotFileError(f"link {name!r} is defined twice", file=path, where=f"link {name!r}",
                                 fix="give every link its own name")
        mass_el = ln.find("inertial/mass")
        mass = _floats(mass_el.get("value", "0"), 1, 0.0, path, f"link {name!r} mass")[0] if mass_el is not None \
            else 0.0
        if mass < 0:
            raise RobotFileError(f"mass {mass} kg is negative", file=path, where=f"link {name!r} mass",
                                 fix="give the link's mass in kg (>= 0)")
        inertias[name] = _inertia(ln.find("inertial/inertia"), path, f"link {name!r} inertia")
        shapes = []
        for k, col in enumerate(ln.findall("collision")):
            where = f"link {name!r} collision {k}"
            xyz, rpy = _origin(col, path, where)
            geo = col.find("geometry")
            el = geo[0] if geo is not None and len(geo) else None
            if el is None or el.tag not in SHAPE_KINDS:
                raise RobotFileError(f"{where}: only {', '.join(SHAPE_KINDS)} shapes are supported", file=path,
                                     fix="describe the shape as one of these (a mesh as an STL or OBJ file)")
            shapes.append(_shape(el, xyz, rpy, path, where))
        links[name] = (mass, tuple(shapes))
    joints = []
    for j in root.findall("joint"):
        name, kind = j.get("name", ""), j.get("type", "")
        where = f"joint {name!r}"
        if any(other.name == name for other in joints):
            raise RobotFileError(f"{where} is defined twice", file=path, where=where,
                                 fix="give every joint its own name")
        if kind not in ("revolute", "fixed"):
            raise RobotFileError(f"{where}: type {kind!r} is not supported", file=path,
                                 fix="use revolute joints (with limits) or fixed joints")
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            raise RobotFileError(f"{where} needs <parent link=...> and <child link=...>", file=path)
        xyz, rpy = _origin(j, path, where)
        axis = _floats(j.find("axis").get("xyz") if j.find("axis") is not None else None, 3, 0.0, path,
                       where + " axis") if kind == "revolute" else (0.0, 0.0, 1.0)
        lim = j.find("limit")
        if kind == "revolute":
            if lim is None or any(lim.get(a) is None for a in ("lower", "upper", "effort", "velocity")):
                raise RobotFileError(f"{where}: <limit> needs lower, upper, effort and velocity", file=path,
                                     fix="add the official joint range, torque and speed limits")
            lower, upper, effort, vel = (_floats(lim.get(a), 1, 0.0, path, f"{where} limit {a}")[0]
                                         for a in ("lower", "upper", "effort", "velocity"))
            if not lower < upper or effort <= 0 or vel <= 0:
                raise RobotFileError(f"{where}: limits must satisfy lower < upper, effort > 0, velocity > 0",
                                     file=path)
            if abs(np.linalg.norm(axis) - 1.0) > 1e-6:
                raise RobotFileError(f"{where}: axis {axis} is not a unit vector", file=path)
        else:
            lower = upper = effort = vel = 0.0
        mim = j.find("mimic")
        if mim is not None and (_floats(mim.get("multiplier"), 1, 1.0, path, f"{where} mimic multiplier") != (1.0,)
                                or _floats(mim.get("offset"), 1, 0.0, path, f"{where} mimic offset") != (0.0,)):
            raise RobotFileError(f"{where}: only mimic with multiplier 1 and offset 0 is supported", file=path)
        joints.append(JointSpec(name, kind, parent.get("link", ""), child.get("link", ""), xyz, rpy,  # type: ignore[arg-type]
                                axis, lower, upper, effort, vel, mim.get("joint") if mim is not None else None))  # type: ignore[arg-type]
    for j in joints:
        for ln in (j.parent, j.child):
            if ln not in links:
                raise RobotFileError(f"joint {j.name!r} names link {ln!r}, which the URDF does not define",
                                     file=path)
        first = next(o for o in joints if o.child == j.child)
        if first is not j:
            raise RobotFileError(f"link {j.child!r} has two parents, through joints {first.name!r} and {j.name!r} "
                                 "(a loop)", file=path, where=f"joint {j.name!r}",
                                 fix="a robot is a tree: attach each link by one joint")
    _check_inertia(links, inertias, joints, path)
    return links, joints


def _inertia(el: ET.Element | None, file: Path, where: str) -> np.ndarray:
    """(3, 3) inertia matrix (kg m^2) of a URDF <inertia> element (zero where it has none)."""
    if el is None:
        return np.zeros((3, 3))
    ixx, ixy, ixz, iyy, iyz, izz = (_floats(el.get(k), 1, 0.0, file, f"{where} {k}")[0]
                                    for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _physical(inertia: np.ndarray) -> bool:
    """True for the inertia of a solid body: positive principal moments, each at most the sum of the other two."""
    moments = np.linalg.eigvalsh(inertia)
    return bool(moments[0] > MIN_INERTIA and moments[2] <= moments[0] + moments[1] + 1e-12)


def _check_inertia(links: Mapping[str, tuple[float, tuple[Shape, ...]]], inertias: Mapping[str, np.ndarray],
                   joints: list[JointSpec], path: Path) -> None:
    """Every link with mass needs the inertia of a solid body, and every link a revolute joint moves needs mass
    and inertia, its own or that of a link fixed to it (the simulator cannot move a body without them)."""
    for name, (mass, _) in links.items():
        if mass > 0 and not _physical(inertias[name]):
            raise RobotFileError(f"the inertia of link {name!r} is not that of a solid body (its principal moments "
                                 "must be positive, each at most the sum of the other two)", file=path,
                                 where=f"link {name!r} inertia", fix="give the link's inertia tensor (kg m^2)")
    if sum(mass for mass, _ in links.values()) <= 0:
        raise RobotFileError("the robot has no mass", file=path, fix="give each link's <inertial> mass (kg)")
    fixed = {}
    for j in joints:
        if j.kind == "fixed":
            fixed.setdefault(j.parent, []).append(j.child)
    for j in joints:
        if j.kind != "revolute":
            continue
        group, k = [j.child], 0
        while k < len(group):
            group += fixed.get(group[k], [])
            k += 1
        if not any(links[ln][0] > 0 for ln in group):
            raise RobotFileError(f"link {j.child!r}, moved by joint {j.name!r}, has no mass (nor any link fixed to it)",
                                 file=path, where=f"link {j.child!r} inertial",
                                 fix="give the link its mass (kg) and inertia (kg m^2)")


def _is_number(value: Any, minimum: float = -math.inf) -> bool:
    """True for a finite JSON number (not a boolean) >= minimum."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= minimum


def _number(value: Any, file: Path, where: str, *, positive: bool = False) -> float:
    """A robot.json value that must be a finite number (and > 0 where `positive`)."""
    if not _is_number(value) or positive and value <= 0:
        raise RobotFileError(f"{value!r} is not a {'positive ' if positive else ''}finite number", file=file,
                             where=where, fix="write the value as a number (no quotes)")
    return float(value)


def _object(value: Any, file: Path, where: str) -> dict:
    """A robot.json value that must be a JSON object."""
    if not isinstance(value, dict):
        raise RobotFileError(f"expected an object {{...}}, got {value!r}", file=file, where=where)
    return value


def _require(meta: dict, key: str, kind: type | tuple[type, ...], file: Path, expected: str) -> Any:
    if key not in meta:
        raise RobotFileError(f"missing field {key!r}", file=file, where=key, fix=f"add {key!r}: {expected}")
    if not isinstance(meta[key], kind):
        raise RobotFileError(f"field {key!r} has the wrong type", file=file, where=key,
                             fix=f"expected {expected}")
    return meta[key]


def robot_folder(name_or_path: str | Path) -> Path:
    """The folder of a shipped robot (by name) or of a user's robot (by path)."""
    p = Path(name_or_path)
    if (ROBOTS_DIR / str(name_or_path) / "robot.json").is_file() and not p.is_dir():
        return ROBOTS_DIR / str(name_or_path)
    if p.is_dir():
        return p.resolve()
    raise RobotFileError(f"unknown robot {str(name_or_path)!r}",
                         fix=f"use one of {', '.join(available_robots())} or the path of a robot folder "
                             "holding robot.json and a URDF")


def available_robots() -> list[str]:
    """Names of the shipped robots."""
    return sorted(p.parent.name for p in ROBOTS_DIR.glob("*/robot.json"))


def load_robot(name_or_path: str | Path) -> Robot:
    """Load and validate a robot folder (robot.json + URDF). Raises `RobotFileError` naming the file,
    the field and what is expected."""
    folder = robot_folder(name_or_path)
    meta_path = folder / "robot.json"
    if not meta_path.is_file():
        raise RobotFileError("robot.json is missing", file=meta_path,
                             fix="a robot folder holds robot.json and the URDF it names")
    meta = read_json(meta_path, "robot.json", RobotFileError)
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise RobotFileError("unknown format", file=meta_path, where="format", fix=f'set "format": "{FORMAT}"')
    name = _require(meta, "name", str, meta_path, "the robot's name (text)")
    urdf_path = folder / _require(meta, "urdf", str, meta_path, "the URDF's file name in this folder")
    links, all_joints = _parse_urdf(urdf_path)
    joints = tuple(j for j in all_joints if j.kind == "revolute")
    names = [j.name for j in joints]
    root_link = _require(meta, "root_link", str, meta_path, "the URDF's root link (the floating base)")
    children = {j.child for j in all_joints}
    roots = [ln for ln in links if ln not in children]
    orphans = [ln for ln in roots if ln != root_link]
    if orphans and root_link in roots:
        raise RobotFileError(f"links {orphans} are attached by no joint", file=urdf_path,
                             fix="add the joint that connects them to the robot (or remove the links)")
    if roots != [root_link]:
        raise RobotFileError(f"root_link is {root_link!r} but the URDF's root link is {roots}",
                             file=meta_path, where="root_link", fix="name the URDF's one root link")
    reached = [root_link]
    for ln in reached:
        reached += [j.child for j in all_joints if j.parent == ln]
    cut_off = [ln for ln in links if ln not in reached]
    if cut_off:
        raise RobotFileError(f"links {cut_off} are joined to each other in a loop, not to {root_link!r}",
                             file=urdf_path, fix="a robot is a tree: attach each link by one joint to the robot")
    for j in joints:
        if j.mimic and j.mimic not in names:
            raise RobotFileError(f"joint {j.name!r} mimics unknown joint {j.mimic!r}", file=urdf_path)

    frames = _require(meta, "frames", dict, meta_path, "an object mapping semantic frames to links")
    for key in SEMANTIC_FRAMES:
        if frames.get(key) not in links:
            raise RobotFileError(f"frame {key!r} is missing or names no URDF link ({frames.get(key)!r})",
                                 file=meta_path, where=f"frames.{key}",
                                 fix=f"map {key!r} to one of the URDF's links")
    imu_link = _require(meta, "imu_link", str, meta_path, "the link that carries the IMU")
    if imu_link not in links:
        raise RobotFileError(f"imu_link {imu_link!r} is not a URDF link", file=meta_path, where="imu_link")

    parts = []
    for k, vp in enumerate(_require(meta, "valuable_parts", list, meta_path, "a list of parts")):
        where = f"valuable_parts[{k}]"
        if not isinstance(vp, dict) or vp.get("link") not in links:
            raise RobotFileError("needs a 'link' that the URDF defines", file=meta_path, where=where)
        n_shapes = len(links[vp["link"]][1])
        idx = tuple(vp.get("shape_index", range(n_shapes)))
        if not idx or any(not isinstance(i, int) or not 0 <= i < n_shapes for i in idx):
            raise RobotFileError(f"shape_index must pick shapes 0..{n_shapes - 1} of link {vp['link']!r}",
                                 file=meta_path, where=where)
        parts.append(ValuablePart(str(vp.get("name", vp["link"])), vp["link"], idx, str(vp.get("what", "")),
                                  _number(vp.get("max_vertical_speed", 0.5), meta_path, f"{where}.max_vertical_speed",
                                          positive=True)))

    standing_map = _require(meta, "standing", dict, meta_path, "an object of joint angles (rad)")
    missing = [n for n in names if n not in standing_map]
    unknown = [n for n in standing_map if n not in names]
    if missing or unknown:
        raise RobotFileError(f"standing posture: missing joints {missing}, unknown joints {unknown}",
                             file=meta_path, where="standing", fix="give one angle (rad) per URDF joint")
    standing = np.array([_number(standing_map[n], meta_path, f"standing.{n}") for n in names])
    for j, q in zip(joints, standing):
        if not j.lower <= q <= j.upper:
            raise RobotFileError(f"standing angle of {j.name} ({q} rad) is outside [{j.lower}, {j.upper}]",
                                 file=meta_path, where=f"standing.{j.name}")

    servo = _require(meta, "servo", dict, meta_path, '{"default": {kp, kv, damping, armature, frictionloss}}')
    default = _object(servo.get("default", {}), meta_path, "servo.default")
    per_joint = _object(servo.get("joints", {}), meta_path, "servo.joints")
    servos = []
    for j in joints:
        p = {**default, **_object(per_joint.get(j.name, {}), meta_path, f"servo.joints.{j.name}")}
        bad = [f for f in SERVO_FIELDS if not _is_number(p.get(f), 0.0)]
        if bad:
            raise RobotFileError(f"servo of {j.name}: fields {bad} missing or negative (or not finite)",
                                 file=meta_path, where="servo", fix=f"give {', '.join(SERVO_FIELDS)} as numbers >= 0")
        stance_of = _object(servo.get("stance", {}), meta_path, "servo.stance")
        stance = {"kp": p["kp"], "kv": p["kv"], **_object(stance_of.get("default", {}), meta_path, "servo.stance"),
                  **_object(_object(stance_of.get("joints", {}), meta_path, "servo.stance.joints").get(j.name, {}),
                            meta_path, f"servo.stance.joints.{j.name}")}
        if any(not _is_number(stance.get(f), 0.0) for f in ("kp", "kv")):
            raise RobotFileError(f"stance servo of {j.name}: kp and kv must be numbers >= 0", file=meta_path,
                                 where="servo.stance")
        torque = _number(p.get("torque_limit", j.effort), meta_path, f"servo.{j.name}.torque_limit", positive=True)
        if torque > j.effort * (1 + 1e-9):
            warn(f"torque_limit {torque} N m is above the URDF effort {j.effort} N m; the servo's limit is used",
                 file=meta_path, where=f"servo.{j.name}.torque_limit",
                 fix="give a torque limit within the URDF's effort, or raise the effort")
        servos.append(ServoParams(*(float(p[f]) for f in SERVO_FIELDS), torque,
                                  _number(p.get("speed_limit", j.velocity), meta_path, f"servo.{j.name}.speed_limit",
                                          positive=True), float(stance["kp"]), float(stance["kv"])))

    damage = _require(meta, "damage", dict, meta_path, "window_s and default_thresholds")
    thr = damage.get("default_thresholds", {})
    if not isinstance(thr, dict) or any(not _is_number(thr.get(k)) or thr[k] <= 0 for k in LOADS):
        raise RobotFileError("default_thresholds needs positive numbers for " + ", ".join(LOADS),
                             file=meta_path, where="damage.default_thresholds")
    if not _is_number(damage.get("window_s")) or damage["window_s"] <= 0:
        raise RobotFileError("window_s must be a positive number of seconds", file=meta_path,
                             where="damage.window_s")
    per_joint_thr = _object(damage.get("thresholds", {}), meta_path, "damage.thresholds")
    weights = _object(damage.get("weights", {}), meta_path, "damage.weights")
    for j in list(per_joint_thr) + list(weights):
        if j not in names:
            raise RobotFileError(f"unknown joint {j!r}", file=meta_path, where="damage")
    for j, loads in per_joint_thr.items():
        for k, v in _object(loads, meta_path, f"damage.thresholds.{j}").items():
            if k not in LOADS:
                raise RobotFileError(f"unknown load {k!r}", file=meta_path, where=f"damage.thresholds.{j}",
                                     fix=f"use {', '.join(LOADS)}")
            _number(v, meta_path, f"damage.thresholds.{j}.{k}", positive=True)
    for j, v in weights.items():
        if not _is_number(v, 0.0):
            raise RobotFileError(f"weight {v!r} is not a number >= 0", file=meta_path, where=f"damage.weights.{j}")

    simulation = meta.get("simulation", {})
    if not isinstance(simulation, dict) or simulation.get("cone", "elliptic") not in ("pyramidal", "elliptic") \
            or not _is_number(simulation.get("impratio", 1.0), 1.0):
        raise RobotFileError("simulation needs cone 'pyramidal' or 'elliptic' and impratio >= 1", file=meta_path,
                             where="simulation")
    cone = simulation.get("cone", "elliptic")
    sim_params = SimulationParams(cone, float(simulation.get("impratio", 10.0 if cone == "elliptic" else 1.0)))
    ids = damage.get("paper_joint_ids", {})
    if not isinstance(ids, dict) or sorted(ids, key=str) != sorted(map(str, range(1, len(ids) + 1)), key=str) \
            or any(v not in names for v in ids.values()):
        raise RobotFileError("paper_joint_ids must map 1..N to URDF joints", file=meta_path,
                             where="damage.paper_joint_ids")
    vmax = damage.get("max_impact_speed", math.inf)
    if not (_is_number(vmax) or vmax == math.inf) or not vmax > 0:
        raise RobotFileError("max_impact_speed must be a positive number (m/s)", file=meta_path,
                             where="damage.max_impact_speed")
    damage_params = DamageParams(
        float(damage["window_s"]), MappingProxyType({k: float(thr[k]) for k in LOADS}),
        MappingProxyType({j: MappingProxyType(dict(v)) for j, v in per_joint_thr.items()}),
        MappingProxyType({j: float(v) for j, v in weights.items()}),
        MappingProxyType(dict(ids)), float(vmax))
    return Robot(name=name, folder=folder, urdf_path=urdf_path, description=str(meta.get("description", "")),
                 root_link=root_link, joints=joints, fixed_joints=tuple(j for j in all_joints if j.kind == "fixed"),
                 links=MappingProxyType(links), frames=MappingProxyType(dict(frames)), imu_link=imu_link,
                 valuable_parts=tuple(parts), standing=standing, servos=tuple(servos),
                 damage=damage_params, simulation=sim_params)
