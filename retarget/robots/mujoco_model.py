"""The MuJoCo model of a robot, built from its URDF at load time (no second hand-kept model).

What is added in code: a free joint on the root link, a floor, one position servo per motor (the robot's
gains and torque limits), joint damping/armature/friction, one site per joint at the joint anchor with
its z axis along the joint axis carrying a `force` and a `torque` sensor, a floor `contact` sensor on every
link with shapes, an IMU (gyro and orientation, what the fall detector reads), `touch` sensors covering each
valuable part and the pose of its link (for its clearance above the floor). Only what is needed at every step
is a sensor: link poses and velocities (needed at a few impact instants) and energies follow from the recorded
qpos/qvel (`retarget.sim.result.link_motion_at`, `energies`), computed only where they are needed.

Collisions: robot shapes collide with the floor and with each other, except pairs of shapes that touch by
construction (links joined through shapeless links: `Robot.adjacent_shaped_links`) and pairs that already overlap
in the standing posture (`standing_overlaps`, found once per robot and recorded with every simulation). Each shaped
link carries a floor contact sensor and an any-contact sensor: their difference is its self-contact.
`self_collisions=False` builds the floor-only model (for comparisons and the benchmark).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from retarget.conventions import rpy_matrix, rpy_quat_wxyz, z_to_axis_quat_wxyz
from retarget.robots import sensors
from retarget.robots.meshes import simulator_mesh_file
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import standing_base_height

DEFAULT_TIMESTEP = 0.0005  # s: the convergence study's choice (benchmarks/bench_convergence.py, docs/convergence.md)
TOUCH_MARGIN = 0.005  # m by which a valuable part's touch site exceeds its shape


@dataclass(frozen=True)
class FloorParams:
    """Floor contact: sliding friction (-), MuJoCo solref (time constant s, damping ratio) and solimp. The floor
    has priority over the robot's shapes, so these are the contact's parameters (MuJoCo would otherwise mix them
    with the shapes' own)."""

    name: str = "hard"
    friction: float = 0.7
    solref: tuple[float, float] = (0.003, 1.0)
    solimp: tuple[float, float, float] = (0.9, 0.95, 0.001)


# The floors robots fall on, and what they measure like (tests/test_damage_model.py, docs/floors.md, written by
# benchmarks/bench_floors.py):
# - hard: a lab floor (concrete, tiles). Contact time constant 3 ms (MuJoCo resolves time constants of at least two
#   steps: the default 0.5 ms step has room; a 2 ms step is clamped to 4 ms): the NAO's head hitting it at 3 m/s
#   sinks about 3 mm (shell and floor together), the heavier H1's parts about 5 mm; a robot lying on it well under
#   0.1 mm. Stiffer (2 ms: 1 and 4 mm) would need a smaller step than 0.5 ms for the damage to converge (the
#   convergence study). Friction 0.7: hard plastic or rubber on dry concrete or tiles, 0.5-0.8.
# - carpet: the RoboCup field's artificial turf on its underlay, taken as about 10-15 mm of pile: the NAO's head
#   sinks about 17 mm into it (the H1 about 31 mm: the whole pile and underlay); the time constant 12 ms with damping
#   ratio 4 (an overdamped pile that does not bounce) leaves a lying NAO about 1 mm deep. Friction 0.9 (turf grips
#   more than a hard floor). The SPL rule book names the surface but not its pile depth: these are plausible
#   figures, not a measured carpet.
FLOORS = {
    "hard": FloorParams("hard", 0.7, (0.003, 1.0), (0.9, 0.95, 0.001)),
    "carpet": FloorParams("carpet", 0.9, (0.012, 4.0), (0.9, 0.95, 0.001)),
}
SHELL_SOLREF = (0.003, 1.0)  # robot shape against robot shape (self-contact): hard shells, like the hard floor


GEOM_OF_KIND = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
                "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
                "mesh": mujoco.mjtGeom.mjGEOM_MESH}
KIND_OF_GEOM = {int(v): k for k, v in GEOM_OF_KIND.items()}


def geom_size(shape, margin: float = 0.0) -> list[float]:
    """MuJoCo's size (3,) of a shape grown by `margin` (m): half sizes for a box, radius for a sphere, radius and
    half length for a cylinder or a capsule (of its cylinder part), half sizes of the hull's bounding box (in the
    shape's frame) for a mesh."""
    if shape.kind == "mesh":
        return (np.ptp(shape.hull, axis=0) / 2 + margin).tolist()
    if shape.kind == "box":
        return [s / 2 + margin for s in shape.size]
    if shape.kind == "sphere":
        return [shape.size[0] + margin, 0.0, 0.0]
    return [shape.size[0] + margin, shape.size[1] / 2 + (margin if shape.kind == "cylinder" else 0.0), 0.0]


def _site_for_shape(body: mujoco.MjsBody, name: str, shape, margin: float) -> None:
    """A site covering `shape` grown by `margin` (m): the same primitive, or for a mesh the box bounding its hull."""
    R = rpy_matrix(shape.rpy)
    if shape.kind == "mesh":
        kind, centre = mujoco.mjtGeom.mjGEOM_BOX, (shape.hull.min(axis=0) + shape.hull.max(axis=0)) / 2
    else:
        kind, centre = GEOM_OF_KIND[shape.kind], np.zeros(3)
    body.add_site(name=name, type=kind, size=geom_size(shape, margin), pos=(np.array(shape.xyz) + R @ centre).tolist(),
                  quat=list(rpy_quat_wxyz(shape.rpy)), group=4)


def _add_servo(spec: mujoco.MjSpec, joint: str) -> None:
    """A position servo whose gains can change at every step, as three actuators on the joint whose forces add
    up to kp (target - q) - kv q̇ (the joint's actuator-force range clamps the sum at the torque limit):
    `joint` a motor driven by kp · target (N m), `joint:kp` the force -kp · q with ctrl = kp (N m/rad), `joint:kv`
    the force -kv · q̇ with ctrl = kv (N m s/rad). `retarget.robots.mujoco_model.servo_controls` writes the three
    controls."""
    spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    for name, gain in ((f"{joint}:kp", [0.0, -1.0, 0.0]), (f"{joint}:kv", [0.0, 0.0, -1.0])):
        act = spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = mujoco.mjtGain.mjGAIN_AFFINE
        act.gainprm[:3] = gain
        act.ctrlrange = [0.0, 1e9]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE


def shaped_links(robot: Robot) -> tuple[str, ...]:
    """Links that have collision shapes (the ones that can touch the floor), URDF order."""
    return tuple(name for name, (_, shapes) in robot.links.items() if shapes)


FLOOR_BIT, ROBOT_BIT = 1, 2  # contype/conaffinity bits


def build_spec(robot: Robot, *, timestep: float = DEFAULT_TIMESTEP, floor: FloorParams = FloorParams(),
               self_collisions: bool = True) -> mujoco.MjSpec:
    """The robot's MjSpec: its URDF plus floor, servos, sensors (see module doc)."""
    spec = mujoco.MjSpec.from_file(str(robot.urdf_path))
    for mesh in spec.meshes:  # by absolute path, an ASCII STL through its binary copy
        mesh.file = str(simulator_mesh_file(robot.urdf_path.parent / mesh.file))
    spec.compiler.fusestatic = False  # keep sole, hand and camera frames as bodies
    spec.modelname = robot.name
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # sparse constraint Jacobians: the same equations, objectives equal to ~1e-13 (measured on both robots),
    # and rollouts about 25 % faster than MuJoCo's automatic choice (dense below 60 dofs) on the NAO
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    # friction cone per robot (robot.json "simulation"). The shipped robots use elliptic cones with impratio 10:
    # the more faithful friction model, and without it a standing H1's feet creep apart. Pyramidal (MuJoCo's
    # default) runs about 20 % faster but changes fall objectives by up to 25 % (measured on the NAO).
    cone = robot.simulation.cone
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.impratio = robot.simulation.impratio
    root = spec.body(robot.root_link)
    root.add_freejoint(name="root")
    root.pos = [0.0, 0.0, standing_base_height(robot)]

    for g in spec.geoms:
        g.contype, g.conaffinity, g.condim = ROBOT_BIT, FLOOR_BIT | (ROBOT_BIT if self_collisions else 0), 3
        g.friction = [floor.friction, 0.005, 0.0001]
        g.solref = list(SHELL_SOLREF)
    if self_collisions:
        for a, b in sorted(robot.adjacent_shaped_links() | set(standing_overlaps(robot))):
            spec.add_exclude(bodyname1=a, bodyname2=b)
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            contype=FLOOR_BIT, conaffinity=0, condim=3, friction=[floor.friction, 0.005, 0.0001],
                            solref=list(floor.solref), solimp=[*floor.solimp, 0.5, 2.0], priority=1)
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1])

    mimic = dict(robot.couplings)
    for j, servo in zip(robot.joints, robot.servos):
        mj = spec.joint(j.name)
        mj.damping = [servo.damping, 0.0, 0.0]  # linear damping (MuJoCo 4 takes a polynomial)
        mj.armature, mj.frictionloss = servo.armature, servo.frictionloss
        body = spec.body(j.child)
        body.add_site(name=sensors.joint_site(j.name), pos=[0, 0, 0], quat=list(z_to_axis_quat_wxyz(j.axis)),
                      group=5)
        spec.add_sensor(name=sensors.joint_force(j.name), type=mujoco.mjtSensor.mjSENS_FORCE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=sensors.joint_site(j.name))
        spec.add_sensor(name=sensors.joint_torque(j.name), type=mujoco.mjtSensor.mjSENS_TORQUE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=sensors.joint_site(j.name))
        # MuJoCo's URDF import caps each joint's actuator force at the URDF effort: the servo's limit rules instead,
        # on the sum of the joint's three servo actuators
        mj.actfrcrange = [-servo.torque_limit, servo.torque_limit]
        mj.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        if j.name in mimic:
            continue  # driven through its leader by the URDF mimic's equality constraint
        _add_servo(spec, j.name)

    contact_data = sum(1 << int(f) for f in (mujoco.mjtConDataField.mjCONDATA_FOUND,
                                              mujoco.mjtConDataField.mjCONDATA_FORCE,
                                              mujoco.mjtConDataField.mjCONDATA_POS))
    for name in shaped_links(robot):
        # floor contact of this link: [contacts found, net force (3, contact frame), mean point (3, world)]
        sen = spec.add_sensor(name=sensors.floor_contact(name), type=mujoco.mjtSensor.mjSENS_CONTACT,
                              objtype=mujoco.mjtObj.mjOBJ_BODY, objname=name, reftype=mujoco.mjtObj.mjOBJ_GEOM,
                              refname="floor")
        sen.intprm = [contact_data, 3, 1]  # reduce: net force over the link's contacts
        if self_collisions:
            sen = spec.add_sensor(name=sensors.any_contact(name), type=mujoco.mjtSensor.mjSENS_CONTACT,
                                  objtype=mujoco.mjtObj.mjOBJ_BODY, objname=name)
            sen.intprm = [contact_data, 3, 1]

    imu = spec.body(robot.imu_link)
    imu.add_site(name=sensors.IMU_SITE, pos=[0, 0, 0], group=5)
    for tag, kind in ((sensors.IMU_GYRO, mujoco.mjtSensor.mjSENS_GYRO),
                      (sensors.IMU_QUAT, mujoco.mjtSensor.mjSENS_FRAMEQUAT)):
        spec.add_sensor(name=tag, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=sensors.IMU_SITE)

    for part in robot.valuable_parts:
        for name, kind in ((sensors.part_position(part.name), mujoco.mjtSensor.mjSENS_FRAMEPOS),
                           (sensors.part_orientation(part.name), mujoco.mjtSensor.mjSENS_FRAMEQUAT)):
            spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=part.link)
        body = spec.body(part.link)
        shapes = robot.links[part.link][1]
        for i in part.shape_index:
            site = sensors.part_touch(part.name, i)
            _site_for_shape(body, site, shapes[i], TOUCH_MARGIN)
            spec.add_sensor(name=site, type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=mujoco.mjtObj.mjOBJ_SITE,
                            objname=site)
    return spec


_OVERLAPS: dict[tuple, tuple[tuple[str, str], ...]] = {}


def standing_overlaps(robot: Robot) -> tuple[tuple[str, str], ...]:
    """Pairs (sorted) of non-adjacent links whose shapes overlap in the standing posture: excluded from
    self-collision (a shape model that overlaps at rest would push itself apart). Found once per robot folder."""
    key = (str(robot.urdf_path), robot.urdf_path.stat().st_mtime_ns, tuple(robot.standing.tolist()))
    if key not in _OVERLAPS:
        spec = build_spec(robot, self_collisions=False)
        for g in spec.geoms:
            if g.name != "floor":
                g.conaffinity |= ROBOT_BIT
        model = spec.compile()
        data = standing_state(model, robot)
        mujoco.mj_collision(model, data)
        adjacent = robot.adjacent_shaped_links()
        pairs = set()
        for c in data.contact[: data.ncon]:
            a, b = (model.body(model.geom_bodyid[g]).name for g in (c.geom1, c.geom2))
            pair = tuple(sorted((a, b)))
            if "world" not in pair and pair not in adjacent and c.dist < 0:
                pairs.add(pair)
        _OVERLAPS[key] = tuple(sorted(pairs))
    return _OVERLAPS[key]


def mujoco_model(robot: Robot, *, timestep: float = DEFAULT_TIMESTEP, floor: FloorParams = FloorParams(),
                 self_collisions: bool = True) -> mujoco.MjModel:
    """Compiled MuJoCo model of the robot (see `build_spec`)."""
    return build_spec(robot, timestep=timestep, floor=floor, self_collisions=self_collisions).compile()


@dataclass(frozen=True)
class MjIndex:
    """Where each robot quantity sits in a compiled model's arrays (robot joint order)."""

    qpos: np.ndarray  # (n,) qpos address of each joint
    motor_joint: np.ndarray  # (m,) robot joint index of each motor (every joint but the coupled followers)
    act_command: np.ndarray  # (m,) actuator of each motor's kp · target command
    act_kp: np.ndarray  # (m,) actuator of each motor's stiffness
    act_kv: np.ndarray  # (m,) actuator of each motor's damping
    sensors: dict  # sensor name (see retarget.robots.sensors) -> slice into sensordata

    @staticmethod
    def of(model: mujoco.MjModel, robot: Robot) -> MjIndex:
        names = robot.joint_names
        sensor_slices = {}
        for i in range(model.nsensor):
            s = model.sensor(i)
            sensor_slices[s.name] = slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))
        motors = [j for j in names if j in robot.actuated]
        return MjIndex(
            qpos=np.array([model.jnt_qposadr[model.joint(n).id] for n in names]),
            motor_joint=np.array([names.index(j) for j in motors]),
            act_command=np.array([model.actuator(j).id for j in motors]),
            act_kp=np.array([model.actuator(f"{j}:kp").id for j in motors]),
            act_kv=np.array([model.actuator(f"{j}:kv").id for j in motors]),
            sensors=sensor_slices,
        )


def servo_gains(robot: Robot, idx: MjIndex, phase: str) -> tuple[np.ndarray, np.ndarray]:
    """(m,) kp (N m/rad) and kv (N m s/rad) of the motors: "stance" (holding the robot up before the fall) or
    "fall" (the robot's own controller's gains, from the reaction's start)."""
    servos = [robot.servos[i] for i in idx.motor_joint]
    if phase == "stance":
        return np.array([s.stance_kp for s in servos]), np.array([s.stance_kv for s in servos])
    return np.array([s.kp for s in servos]), np.array([s.kv for s in servos])


def servo_controls(idx: MjIndex, nu: int, targets: np.ndarray, kp: np.ndarray, kv: np.ndarray) -> np.ndarray:
    """(..., nu) actuator controls of motor targets (..., m) rad with gains kp, kv (..., m) (broadcast)."""
    targets, kp, kv = np.broadcast_arrays(targets, kp, kv)
    out = np.empty((*targets.shape[:-1], nu))
    out[..., idx.act_command] = kp * targets
    out[..., idx.act_kp] = kp
    out[..., idx.act_kv] = kv
    return out


def motor_limits(robot: Robot, idx: MjIndex) -> tuple[np.ndarray, np.ndarray]:
    """(m,) lower and upper joint limits (rad) of the motors: servo targets stay inside."""
    return robot.lower[idx.motor_joint], robot.upper[idx.motor_joint]


def standing_state(model: mujoco.MjModel, robot: Robot) -> mujoco.MjData:
    """MjData with the robot standing upright in its standing posture, feet on the floor, at rest,
    and the servos holding that posture with their stance gains."""
    data = mujoco.MjData(model)
    idx = MjIndex.of(model, robot)
    data.qpos[:3] = [0.0, 0.0, standing_base_height(robot)]
    data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    data.qpos[idx.qpos] = robot.standing
    data.ctrl[:] = servo_controls(idx, model.nu, robot.standing[idx.motor_joint], *servo_gains(robot, idx, "stance"))
    mujoco.mj_forward(model, data)
    return data
