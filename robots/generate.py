"""Write robots/nao/nao.urdf and robots/h1/h1.urdf from the figures in robots/*/README.md.

The URDFs are the single source of kinematics, inertia, limits and collision shapes (boxes, spheres, cylinders and
capsules); this script is how
they were written, so the tables below are the figures and the XML is derived.  Run
``python robots/generate.py`` after changing a figure; ``tests/test_robot_files.py`` checks that the
committed URDFs equal this script's output.

Units: metres, kilograms, kg m^2 (about the link CoM), radians, N m, rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

DEG = math.pi / 180.0


@dataclass
class Link:
    """One URDF link: inertial (mass kg, CoM m, inertia kg m^2 about the CoM) and primitive shapes."""

    name: str
    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # (ixx, iyy, izz, ixy, ixz, iyz)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    # (kind, size, xyz, rpy): kind in box|sphere|cylinder|capsule; size as URDF wants it
    shapes: list[tuple[str, tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = field(
        default_factory=list
    )


@dataclass
class Joint:
    """One URDF joint: revolute with limits, or fixed."""

    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    effort: float = 0.0
    velocity: float = 0.0
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fixed: bool = False
    mimic: str | None = None


def _f(x: float) -> str:
    return f"{x + 0.0:.15g}"  # + 0.0: no "-0"


def _v(xs: tuple[float, ...]) -> str:
    return " ".join(_f(x) for x in xs)


Shape = tuple[str, tuple[float, ...], tuple[float, ...], tuple[float, ...]]


def capsule(a: tuple[float, float, float], b: tuple[float, float, float], radius: float) -> Shape:
    """A capsule of `radius` (m) whose end hemispheres are centred at a and b (3,) m (MuJoCo's `fromto`)."""
    d = [q - p for p, q in zip(a, b)]
    length = math.sqrt(sum(x * x for x in d))
    ux, uy, uz = (x / length for x in d)
    if uz < 0:  # a capsule is the same from either end: a vertical one needs no rotation
        ux, uy, uz = -ux, -uy, -uz
    # rpy turning z onto the axis: R = Ry(pitch) Rx(roll) takes z to (cos roll sin pitch, -sin roll, cos roll cos pitch)
    rpy = (-math.asin(uy), math.atan2(ux, uz), 0.0)
    return "capsule", (radius, length), tuple((p + q) / 2 for p, q in zip(a, b)), rpy


def limb(end: tuple[float, float, float], radius: float) -> Shape:
    """A capsule of `radius` (m) along a link from its origin (the joint) to `end` (3,) m, its surface touching both."""
    norm = math.sqrt(sum(x * x for x in end))
    inset = [radius * x / norm for x in end]
    return capsule(tuple(inset), tuple(x - i for x, i in zip(end, inset)), radius)


def mirror(shapes: list[Shape]) -> list[Shape]:
    """The shapes mirrored through the x-z plane (the other side's link): y negated, roll and yaw negated (each
    kind is symmetric about its own x-z plane)."""
    return [(k, s, (x, -y, z), (-r, p, -w)) for k, s, (x, y, z), (r, p, w) in shapes]


def urdf_text(name: str, links: list[Link], joints: list[Joint], header: str) -> str:
    """Render links and joints as URDF XML text."""
    out = ['<?xml version="1.0"?>', f"<!-- {header} -->", f"<robot name={quoteattr(name)}>"]
    for ln in links:
        out.append(f'  <link name="{ln.name}">')
        if ln.mass > 0:
            ixx, iyy, izz, ixy, ixz, iyz = ln.inertia
            out += [
                "    <inertial>",
                f'      <origin xyz="{_v(ln.com)}" rpy="0 0 0"/>',
                f'      <mass value="{_f(ln.mass)}"/>',
                f'      <inertia ixx="{_f(ixx)}" ixy="{_f(ixy)}" ixz="{_f(ixz)}" iyy="{_f(iyy)}"'
                f' iyz="{_f(iyz)}" izz="{_f(izz)}"/>',
                "    </inertial>",
            ]
        for kind, size, xyz, rpy in ln.shapes:
            if kind == "box":
                geo = f'<box size="{_v(size)}"/>'
            elif kind == "sphere":
                geo = f'<sphere radius="{_f(size[0])}"/>'
            else:  # cylinder or capsule (MuJoCo's URDF extension: length of the part between the end hemispheres)
                geo = f'<{kind} radius="{_f(size[0])}" length="{_f(size[1])}"/>'
            for tag in ("visual", "collision"):
                out += [
                    f"    <{tag}>",
                    f'      <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>',
                    f"      <geometry>{geo}</geometry>",
                    f"    </{tag}>",
                ]
        out.append("  </link>")
    for j in joints:
        kind = "fixed" if j.fixed else "revolute"
        out.append(f'  <joint name="{j.name}" type="{kind}">')
        out.append(f'    <parent link="{j.parent}"/>')
        out.append(f'    <child link="{j.child}"/>')
        out.append(f'    <origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/>')
        if not j.fixed:
            out.append(f'    <axis xyz="{_v(j.axis)}"/>')
            out.append(
                f'    <limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" effort="{_f(j.effort)}"'
                f' velocity="{_f(j.velocity)}"/>'
            )
            if j.mimic:
                out.append(f'    <mimic joint="{j.mimic}" multiplier="1" offset="0"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------------------------
# NAO H25 V5 (V6 differs only in the head mass; see robots/nao/README.md)
# ----------------------------------------------------------------------------------------------

HALF_PI = math.pi / 2

# Per-side tables: (link, mass, com, (ixx, iyy, izz, ixy, ixz, iyz)) from the V5 URDF inertials.
NAO_LEFT = {
    "LPelvis": (0.06981, (-0.00781, -0.01114, 0.02661), (2.3407e-05, 4.76355e-05, 4.97021e-05, 1.07922e-06, -1.76003e-06, 2.76058e-06)),
    "LHip": (0.14053, (-0.01549, 0.00029, -0.00515), (2.38445e-05, 6.08246e-05, 5.43691e-05, -6.53605e-07, 7.12893e-06, -2.14072e-07)),
    "LThigh": (0.38968, (0.00138, 0.00221, -0.05373), (0.000509844, 0.000465358, 0.000301098, 2.11296e-06, 5.64129e-05, -7.91029e-06)),
    "LTibia": (0.30142, (0.00453, 0.00225, -0.04936), (0.000446171, 0.000388084, 0.000185516, 3.70584e-06, -3.09008e-05, 6.01953e-06)),
    "LAnklePitch": (0.13416, (0.00045, 0.00029, 0.00685), (3.22034e-05, 6.7943e-05, 5.48269e-05, -8.83212e-09, 4.27549e-06, 2.84849e-07)),
    "l_ankle": (0.17184, (0.02542, 0.0033, -0.03239), (8.72911e-05, 0.000353024, 0.000412846, 8.71925e-06, -2.10563e-06, 3.73459e-07)),
    "LShoulder": (0.09304, (-0.00165, -0.02663, 0.00014), (1.83025e-05, 1.39005e-05, 2.01862e-05, 2.06011e-06, 1.88776e-09, -3.66592e-07)),
    "LBicep": (0.15777, (0.02455, 0.00563, 0.0033), (8.7181e-05, 0.000274712, 0.000241812, -2.53381e-05, -1.4213e-05, 4.71439e-07)),
    "LElbow": (0.06483, (-0.02744, 0.0, -0.00014), (5.59588e-06, 2.66179e-05, 2.76294e-05, 4.21e-09, 2.92241e-07, -1.84e-09)),
    "LForeArm": (0.07761, (0.02556, 0.00281, 0.00076), (2.46746e-05, 3.83837e-05, 3.59708e-05, 3.23152e-06, 1.58221e-06, 1.39194e-07)),
    "l_wrist": (0.18533, (0.03434, -0.00088, 0.00308), (6.86477e-05, 0.000135756, 0.000133228, 1.15465e-07, -2.87254e-06, 2.67539e-06)),
}
NAO_RIGHT = {
    "RPelvis": (0.06981, (-0.00781, 0.01114, 0.02661), (3.18766e-05, 5.18361e-05, 5.39657e-05, -1.07152e-06, -1.77295e-06, -7.00664e-06)),
    "RHip": (0.14053, (-0.01549, -0.00029, -0.00515), (2.38475e-05, 6.0824e-05, 5.43727e-05, 6.12085e-07, 7.10235e-06, 2.12392e-07)),
    "RThigh": (0.38968, (0.00138, -0.00221, -0.05373), (0.000510607, 0.0004665, 0.000301333, -2.02799e-06, 5.69893e-05, 7.09563e-06)),
    "RTibia": (0.30142, (0.00453, -0.00225, -0.04936), (0.000446921, 0.000387711, 0.000183741, -3.96872e-06, -3.94009e-05, -5.00034e-06)),
    "RAnklePitch": (0.13416, (0.00045, -0.00029, 0.00685), (3.22017e-05, 6.79885e-05, 5.48747e-05, 4.68321e-08, 4.28821e-06, -2.71089e-07)),
    "r_ankle": (0.17184, (0.02542, -0.0033, -0.03239), (8.71513e-05, 0.000352156, 0.000412125, -8.53992e-06, -2.35184e-06, -4.81708e-07)),
    "RShoulder": (0.09304, (-0.00165, 0.02663, 0.00014), (1.83025e-05, 1.39005e-05, 2.01862e-05, -2.06011e-06, 1.88776e-09, 3.66592e-07)),
    "RBicep": (0.15777, (0.02455, -0.00563, 0.0033), (0.000103401, 0.00027077, 0.000254529, 5.48849e-05, -1.32643e-05, 9.16707e-06)),
    "RElbow": (0.06483, (-0.02744, 0.0, -0.00014), (5.59588e-06, 2.66179e-05, 2.76294e-05, 4.21e-09, 2.92241e-07, -1.84e-09)),
    "RForeArm": (0.07761, (0.02556, -0.00281, 0.00076), (2.47331e-05, 3.84719e-05, 3.59319e-05, -3.2418e-06, 9.06451e-07, -1.38804e-07)),
    "r_wrist": (0.18533, (0.03434, 0.00088, 0.00308), (6.86477e-05, 0.000135756, 0.000133228, 1.13165e-05, -2.87254e-06, 3.68003e-06)),
}

# Official ranges in degrees (Aldebaran joint pages; B-Human jointLimits.cfg agrees).
NAO_RANGES_DEG = {
    "HeadYaw": (-119.5, 119.5), "HeadPitch": (-38.5, 29.5),
    "LShoulderPitch": (-119.5, 119.5), "LShoulderRoll": (-18.0, 76.0), "LElbowYaw": (-119.5, 119.5),
    "LElbowRoll": (-88.5, -2.0), "LWristYaw": (-104.5, 104.5),
    "RShoulderPitch": (-119.5, 119.5), "RShoulderRoll": (-76.0, 18.0), "RElbowYaw": (-119.5, 119.5),
    "RElbowRoll": (2.0, 88.5), "RWristYaw": (-104.5, 104.5),
    "LHipYawPitch": (-65.62, 42.44), "LHipRoll": (-21.74, 45.29), "LHipPitch": (-88.0, 27.73),
    "LKneePitch": (-5.29, 121.04), "LAnklePitch": (-68.15, 52.86), "LAnkleRoll": (-22.79, 44.06),
    "RHipYawPitch": (-65.62, 42.44), "RHipRoll": (-45.29, 21.74), "RHipPitch": (-88.0, 27.73),
    "RKneePitch": (-5.90, 121.47), "RAnklePitch": (-67.97, 53.40), "RAnkleRoll": (-44.06, 22.80),
}
# (effort N m, velocity rad/s) from the ros-naoqi V5 URDF limits.
NAO_EFFORT_SPEED = {
    "HeadYaw": (1.547, 8.26797), "HeadPitch": (1.532, 7.19407),
    "HipYawPitch": (3.348, 4.16174), "HipRoll": (3.348, 4.16174), "HipPitch": (3.023, 6.40239),
    "KneePitch": (3.023, 6.40239), "AnklePitch": (3.023, 6.40239), "AnkleRoll": (3.348, 4.16174),
    "ShoulderPitch": (1.329, 8.26797), "ShoulderRoll": (1.7835, 7.19407), "ElbowYaw": (1.547, 8.26797),
    "ElbowRoll": (1.532, 7.19407), "WristYaw": (0.4075, 24.6229),
}
NAO_RIGHT_EFFORT = {"HipPitch": 3.0226, "KneePitch": 3.0226, "AnklePitch": 3.0226, "ShoulderRoll": 1.783}

# Lengths (m), Aldebaran "H25 Links V3.3".
NECK_OFFSET_Z = 0.1265
SHOULDER_OFFSET_Y, SHOULDER_OFFSET_Z = 0.098, 0.100
UPPER_ARM, ELBOW_OFFSET_Y, LOWER_ARM = 0.105, 0.015, 0.05595
HAND_OFFSET_X, HAND_OFFSET_Z = 0.05775, 0.01231
HIP_OFFSET_Y, HIP_OFFSET_Z = 0.050, 0.085
THIGH, TIBIA, FOOT_HEIGHT = 0.100, 0.1029, 0.04519
# Points of the shells (m): the top camera (ros-naoqi V5 URDF CameraTop, torso frame at the zero pose) and the head's
# top touch sensor (HeadTouchMiddle, above the HeadPitch axis); the torso's depth (SimRobot's torso box).
CAMERA_TOP_X, CAMERA_TOP_Z, HEAD_TOP_Z = 0.05871, 0.19014, 0.1099
TORSO_DEPTH = 0.10
# The head sphere reaches the top camera in front, the top touch sensor above and the torso's back behind.
HEAD_RADIUS = (CAMERA_TOP_X + TORSO_DEPTH / 2) / 2
HEAD_CENTRE = (CAMERA_TOP_X - HEAD_RADIUS, 0.0, HEAD_TOP_Z - HEAD_RADIUS)
# Limb capsules from joint to joint, radii from SimRobot's limb boxes (thigh and tibia 70 mm, upper arm 50 mm,
# forearm 47 mm across).
LEG_RADIUS, UPPER_ARM_RADIUS, FOREARM_RADIUS = 0.035, 0.025, 0.0235


def _nao_joint(name: str, parent: str, child: str, xyz, axis) -> Joint:
    side = name[0] if name[0] in "LR" and name[1].isupper() else ""
    motor = name[1:] if side else name
    effort, speed = NAO_EFFORT_SPEED[motor]
    if side == "R":
        effort = NAO_RIGHT_EFFORT.get(motor, effort)
    lo, hi = NAO_RANGES_DEG[name]
    return Joint(name, parent, child, xyz, axis, lo * DEG, hi * DEG, effort, speed)


def nao() -> tuple[list[Link], list[Joint]]:
    """The NAO H25 V5 model: 24 revolute joints (no hand grippers) and fixed semantic frames."""
    links = [
        Link("torso", 1.04956, (-0.00413, 0.0, 0.04342),
             (0.00308361, 0.0028835, 0.0015924, 1.43116e-05, -3.30211e-05, -2.70793e-05),
             [("box", (TORSO_DEPTH, 0.12, 0.19), (0.0, 0.0, 0.02), (0, 0, 0))]),
        Link("Neck", 0.07842, (-1e-05, 0.0, -0.02742),
             (1.60324e-05, 1.70394e-05, 5.53372e-06, 1.57e-09, 3.16276e-09, -5.295e-08)),
        Link("Head", 0.60533, (-0.00112, 0.0, 0.05258),
             (0.000957766, 0.000816836, 0.000984976, 8.78814e-06, 5.33702e-06, -2.99579e-05),
             [("sphere", (HEAD_RADIUS,), HEAD_CENTRE, (0, 0, 0))]),
        Link("pelvis"), Link("CameraTop"), Link("l_sole"), Link("r_sole"), Link("l_gripper"), Link("r_gripper"),
    ]
    shapes = {
        "Thigh": [limb((0, 0, -THIGH), LEG_RADIUS)],
        "Tibia": [limb((0, 0, -TIBIA), LEG_RADIUS)],
        "ankle": [("box", (0.15, 0.075, 0.03), (0.02, 0.0, -(FOOT_HEIGHT - 0.015)), (0, 0, 0))],
        "Bicep": [limb((UPPER_ARM, 0, 0), UPPER_ARM_RADIUS)],
        "ForeArm": [limb((LOWER_ARM, 0, 0), FOREARM_RADIUS)],
        "wrist": [("box", (0.08, 0.05, 0.05), (0.04, 0.0, -0.005), (0, 0, 0))],
    }
    for table in (NAO_LEFT, NAO_RIGHT):
        for name, (mass, com, inertia) in table.items():
            key = name[1:] if name[0] in "LR" else name[2:]
            sh = list(shapes.get(key, []))
            if name[0] == "r" or name[0] == "R":
                sh = mirror(sh)
            links.append(Link(name, mass, com, inertia, sh))

    joints = [
        _nao_joint("HeadYaw", "torso", "Neck", (0, 0, NECK_OFFSET_Z), (0, 0, 1)),
        _nao_joint("HeadPitch", "Neck", "Head", (0, 0, 0), (0, 1, 0)),
        Joint("CameraTop_joint", "Head", "CameraTop", (CAMERA_TOP_X, 0.0, CAMERA_TOP_Z - NECK_OFFSET_Z), fixed=True),
        Joint("pelvis_joint", "torso", "pelvis", (0.0, 0.0, -HIP_OFFSET_Z), fixed=True),
    ]
    for s, sign, lo in (("L", 1.0, "l"), ("R", -1.0, "r")):
        joints += [
            _nao_joint(f"{s}HipYawPitch", "torso", f"{s}Pelvis", (0, sign * HIP_OFFSET_Y, -HIP_OFFSET_Z),
                       (0, 0.7071067811865476, -sign * 0.7071067811865476)),
            _nao_joint(f"{s}HipRoll", f"{s}Pelvis", f"{s}Hip", (0, 0, 0), (1, 0, 0)),
            _nao_joint(f"{s}HipPitch", f"{s}Hip", f"{s}Thigh", (0, 0, 0), (0, 1, 0)),
            _nao_joint(f"{s}KneePitch", f"{s}Thigh", f"{s}Tibia", (0, 0, -THIGH), (0, 1, 0)),
            _nao_joint(f"{s}AnklePitch", f"{s}Tibia", f"{s}AnklePitch", (0, 0, -TIBIA), (0, 1, 0)),
            _nao_joint(f"{s}AnkleRoll", f"{s}AnklePitch", f"{lo}_ankle", (0, 0, 0), (1, 0, 0)),
            Joint(f"{lo}_sole_joint", f"{lo}_ankle", f"{lo}_sole", (0, 0, -FOOT_HEIGHT), fixed=True),
            _nao_joint(f"{s}ShoulderPitch", "torso", f"{s}Shoulder",
                       (0, sign * SHOULDER_OFFSET_Y, SHOULDER_OFFSET_Z), (0, 1, 0)),
            _nao_joint(f"{s}ShoulderRoll", f"{s}Shoulder", f"{s}Bicep", (0, 0, 0), (0, 0, 1)),
            _nao_joint(f"{s}ElbowYaw", f"{s}Bicep", f"{s}Elbow", (UPPER_ARM, sign * ELBOW_OFFSET_Y, 0), (1, 0, 0)),
            _nao_joint(f"{s}ElbowRoll", f"{s}Elbow", f"{s}ForeArm", (0, 0, 0), (0, 0, 1)),
            _nao_joint(f"{s}WristYaw", f"{s}ForeArm", f"{lo}_wrist", (LOWER_ARM, 0, 0), (1, 0, 0)),
            Joint(f"{lo}_gripper_joint", f"{lo}_wrist", f"{lo}_gripper", (HAND_OFFSET_X, 0, -HAND_OFFSET_Z),
                  fixed=True),
        ]
    for j in joints:
        if j.name == "RHipYawPitch":
            j.mimic = "LHipYawPitch"
    return links, joints


# ----------------------------------------------------------------------------------------------
# Unitree H1 (19 DoF).  Masses: unitree_ros h1.urdf HEAD (2025-12-31).  The public tables give no CoM
# or inertia for H1 links, so both are computed here from each link's primitive shapes (solid, uniform
# density, mass shared by volume): approximate, and said so in robots/h1/README.md.
# ----------------------------------------------------------------------------------------------

def _solid(kind: str, size: tuple[float, ...], rpy: tuple[float, ...]) -> tuple[float, tuple[float, float, float]]:
    """Volume (m^3) and principal inertia per unit mass (m^2) of a primitive, in the link frame axes."""
    if kind == "box":
        a, b, c = size
        vol, d = a * b * c, ((b * b + c * c) / 12, (a * a + c * c) / 12, (a * a + b * b) / 12)
    elif kind == "sphere":
        r = size[0]
        vol, d = 4 / 3 * math.pi * r**3, (0.4 * r * r,) * 3
    else:
        r, h = size
        ax, rad = r * r / 2, (3 * r * r + h * h) / 12
        vol = math.pi * r * r * h
        if abs(rpy[1]) > 1e-9:  # cylinder turned to lie along x
            d = (ax, rad, rad)
        elif abs(rpy[0]) > 1e-9:  # along y
            d = (rad, ax, rad)
        else:
            d = (rad, rad, ax)
    return vol, d


def shape_inertial(mass: float, shapes) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    """CoM (m) and CoM-frame inertia (kg m^2, ixx iyy izz ixy ixz iyz) of solid primitives sharing `mass`."""
    parts = [(_solid(k, s, r), p) for k, s, p, r in shapes]
    vtot = sum(v for (v, _), _ in parts)
    com = tuple(sum(v * p[i] for (v, _), p in parts) / vtot for i in range(3))
    ixx = iyy = izz = ixy = ixz = iyz = 0.0
    for (v, d), p in parts:
        m = mass * v / vtot
        x, y, z = (p[i] - com[i] for i in range(3))
        ixx += m * (d[0] + y * y + z * z)
        iyy += m * (d[1] + x * x + z * z)
        izz += m * (d[2] + x * x + y * y)
        ixy -= m * x * y
        ixz -= m * x * z
        iyz -= m * y * z
    return com, (ixx, iyy, izz, ixy, ixz, iyz)


H1_MASS = {
    "pelvis": 5.983, "hip_yaw": 2.965, "hip_roll": 2.715, "hip_pitch": 4.953, "knee": 2.824, "ankle": 0.725,
    "torso_link": 17.789, "shoulder_pitch": 1.142, "shoulder_roll": 0.852, "shoulder_yaw": 0.862,
    "elbow": 0.745,
}
SHOULDER_TILT = 0.43633  # rad, 25 deg about x (quat 0.976296 0.216438 0 0)


def h1() -> tuple[list[Link], list[Joint]]:
    """The Unitree H1 model: 19 revolute joints, Unitree's joint and link names, primitive shapes."""
    y90 = (0.0, HALF_PI, 0.0)
    x90 = (HALF_PI, 0.0, 0.0)
    # The mass model: the solids each link's mass is spread over (uniform density) for its CoM and inertia. They are
    # the first collision shapes of this model, kept so that the dynamics stay those the H1 figures were made with.
    solids = {
        "pelvis": [("cylinder", (0.05, 0.2), (0.0, 0.0, -0.05), x90)],
        "hip_yaw": [("cylinder", (0.06, 0.07), (-0.067, 0.0, 0.0), (0, 0, 0))],
        "hip_roll": [("cylinder", (0.05, 0.06), (0.0, 0.0, 0.0), y90)],
        "hip_pitch": [("cylinder", (0.045, 0.36), (0.0, 0.0, -0.2), (0, 0, 0))],
        "knee": [("cylinder", (0.03, 0.34), (0.02, 0.0, -0.2), (0, 0, 0)),
                 ("sphere", (0.05,), (0.0, 0.0, -0.115), (0, 0, 0))],
        "ankle": [("box", (0.203, 0.07, 0.028), (0.0525, 0.0, -0.056), (0, 0, 0))],
        "torso_link": [("box", (0.14, 0.2, 0.44), (0.0, 0.0, 0.25), (0, 0, 0)),
                       ("cylinder", (0.06, 0.08), (0.0, 0.0, 0.64), (0, 0, 0)),
                       ("sphere", (0.073,), (0.045, 0.0, 0.68), (0, 0, 0))],
        "shoulder_pitch": [("sphere", (0.04,), (0.0, 0.05, 0.0), (0, 0, 0))],
        "shoulder_roll": [("sphere", (0.04,), (0.0, 0.0, -0.05), (0, 0, 0))],
        "shoulder_yaw": [("cylinder", (0.03, 0.35), (0.0, 0.0, -0.025), (0, 0, 0))],
        "elbow": [("cylinder", (0.025, 0.28), (0.14, 0.0, -0.0075), y90),
                  ("sphere", (0.033,), (0.28, 0.0, -0.015), (0, 0, 0))],
    }
    # The collision shapes: menagerie's primitives (left side; capsules by their end centres). The torso link's
    # shapes keep their order (robot.json's valuable parts name them by index): box, head capsule, helmet.
    foot = 0.014
    shapes = {
        "pelvis": [capsule((0, -0.1, -0.05), (0, 0.1, -0.05), 0.05)],
        "hip_yaw": [("cylinder", (0.06, 0.07), (-0.067, 0.0, 0.0), y90)],
        "hip_roll": [("cylinder", (0.05, 0.06), (0.0, -0.02, 0.0), x90)],
        "hip_pitch": [capsule((0.02, 0, -0.4), (-0.02, 0, 0.02), 0.03), capsule((0.02, 0, -0.4), (0.02, 0, 0.02), 0.03),
                      ("cylinder", (0.05, 0.04), (0.0, -0.07, 0.0), x90)],
        "knee": [capsule((0.02, 0, -0.4), (0.02, 0, 0), 0.025), ("sphere", (0.05,), (0.0, 0.0, -0.115), (0, 0, 0))],
        "ankle": [capsule((-0.035, 0, -0.056), (0.02, 0, -0.045), foot),
                  capsule((0.02, 0, -0.045), (0.115, 0, -0.056), foot),
                  capsule((0.14, -0.03, -0.056), (0.14, 0.03, -0.056), foot)],
        "torso_link": [("box", (0.14, 0.2, 0.44), (0.0, 0.0, 0.25), (0, 0, 0)),
                       capsule((0.05, 0, 0.6), (0.05, 0, 0.68), 0.06),
                       ("sphere", (0.073,), (0.045, 0.0, 0.68), (0, 0, 0))],
        "shoulder_pitch": [],
        "shoulder_roll": [capsule((0, 0.01, 0.008), (0, -0.07, -0.02), 0.04)],
        "shoulder_yaw": [capsule((0, 0, 0.15), (0, 0, -0.2), 0.03)],
        "elbow": [capsule((0, 0, 0), (0.28, 0, -0.015), 0.025), ("sphere", (0.033,), (0.28, 0.0, -0.015), (0, 0, 0))],
    }

    def link(key: str, name: str, mirrored: bool) -> Link:
        side = mirror if mirrored else list
        com, inertia = shape_inertial(H1_MASS[key], side(solids[key]))
        return Link(name, H1_MASS[key], com, inertia, side(shapes[key]))

    links = [link("pelvis", "pelvis", False), link("torso_link", "torso_link", False),
             Link("head_link"), Link("imu_link")]
    joints = [
        Joint("torso_joint", "pelvis", "torso_link", (0, 0, 0), (0, 0, 1), -2.35, 2.35, 200, 23),
        Joint("head_joint", "torso_link", "head_link", (0.045, 0.0, 0.68), fixed=True),
        Joint("imu_joint", "torso_link", "imu_link", (-0.04452, -0.01891, 0.27756), fixed=True),
    ]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for key in ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle",
                    "shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow"):
            links.append(link(key, f"{side}_{key}_link", sign < 0))
        links += [Link(f"{side}_sole_link"), Link(f"{side}_hand_link")]
        roll_lo, roll_hi = (-0.34, 3.11) if sign > 0 else (-3.11, 0.34)
        yaw_lo, yaw_hi = (-1.3, 4.45) if sign > 0 else (-4.45, 1.3)
        p = f"{side}_"
        joints += [
            Joint(p + "hip_yaw_joint", "pelvis", p + "hip_yaw_link", (0, sign * 0.0875, -0.1742), (0, 0, 1),
                  -0.43, 0.43, 200, 23),
            Joint(p + "hip_roll_joint", p + "hip_yaw_link", p + "hip_roll_link", (0.039468, 0, 0), (1, 0, 0),
                  -0.43, 0.43, 200, 23),
            Joint(p + "hip_pitch_joint", p + "hip_roll_link", p + "hip_pitch_link", (0, sign * 0.11536, 0),
                  (0, 1, 0), -3.14, 2.53, 200, 23),
            Joint(p + "knee_joint", p + "hip_pitch_link", p + "knee_link", (0, 0, -0.4), (0, 1, 0),
                  -0.26, 2.05, 300, 14),
            Joint(p + "ankle_joint", p + "knee_link", p + "ankle_link", (0, 0, -0.4), (0, 1, 0),
                  -0.87, 0.52, 40, 9),
            Joint(p + "sole_joint", p + "ankle_link", p + "sole_link", (0, 0, -0.070), fixed=True),
            Joint(p + "shoulder_pitch_joint", "torso_link", p + "shoulder_pitch_link",
                  (0.0055, sign * 0.15535, 0.42999), (0, 1, 0), -2.87, 2.87, 40, 9,
                  rpy=(sign * SHOULDER_TILT, 0, 0)),
            Joint(p + "shoulder_roll_joint", p + "shoulder_pitch_link", p + "shoulder_roll_link",
                  (-0.0055, sign * 0.0565, -0.0165), (1, 0, 0), roll_lo, roll_hi, 40, 9,
                  rpy=(-sign * SHOULDER_TILT, 0, 0)),
            Joint(p + "shoulder_yaw_joint", p + "shoulder_roll_link", p + "shoulder_yaw_link",
                  (0, 0, -0.1343), (0, 0, 1), yaw_lo, yaw_hi, 18, 20),
            Joint(p + "elbow_joint", p + "shoulder_yaw_link", p + "elbow_link", (0.0185, 0, -0.198), (0, 1, 0),
                  -1.25, 2.61, 18, 20),
            Joint(p + "hand_joint", p + "elbow_link", p + "hand_link", (0.28, 0, -0.015), fixed=True),
        ]
    return links, joints


ROBOTS = {
    "nao": (nao, "NAO H25 V5, written by robots/generate.py from robots/nao/README.md figures"),
    "h1": (h1, "Unitree H1, written by robots/generate.py from robots/h1/README.md figures"),
}


def render(name: str) -> str:
    """The URDF text of one shipped robot."""
    build, header = ROBOTS[name]
    links, joints = build()
    return urdf_text(name, links, joints, header)


def main() -> None:
    here = Path(__file__).resolve().parent
    for name in ROBOTS:
        path = here / name / f"{name}.urdf"
        path.write_text(render(name))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
