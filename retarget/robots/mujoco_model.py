"""The MuJoCo model of a robot, built from its URDF at load time (no second hand-kept model).

What is added in code: a free joint on the root link, a floor, one position servo per motor (the robot's
gains and torque limits), joint damping/armature/friction, one site per joint at the joint anchor with
its z axis along the joint axis carrying a `force` and a `torque` sensor, a floor `contact` sensor on every
link with shapes, an IMU (gyro and orientation, what the fall detector reads), `touch` sensors covering each
valuable part and the pose of its link (for its clearance above the floor). Only what is needed at every step
is a sensor: link poses and velocities (needed at a few impact instants) and energies follow from the recorded
qpos/qvel (`retarget.sim.result.link_motion_at`, `energies`), computed only where they are needed.

Collisions: robot shapes collide with the floor only (contype 1 / conaffinity 0 on the robot, 0 / 1 on
the floor): self-collisions are not simulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from retarget.conventions import rpy_quat_wxyz, z_to_axis_quat_wxyz
from retarget.robots import sensors
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import standing_base_height

DEFAULT_TIMESTEP = 0.002  # s; damage impulses want <= 2 ms (see README, "Damage measurement")
TOUCH_MARGIN = 0.005  # m by which a valuable part's touch site exceeds its shape


@dataclass(frozen=True)
class FloorParams:
    """Floor contact: sliding friction (-), MuJoCo solref (time constant s, damping ratio)."""

    friction: float = 1.0
    solref: tuple[float, float] = (0.02, 1.0)


GEOM_OF_KIND = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
                "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}
KIND_OF_GEOM = {int(v): k for k, v in GEOM_OF_KIND.items()}


def geom_size(shape, margin: float = 0.0) -> list[float]:
    """MuJoCo's size (3,) of a URDF primitive shape grown by `margin` (m): half sizes for a box, radius for a
    sphere, radius and half length for a cylinder."""
    if shape.kind == "box":
        return [s / 2 + margin for s in shape.size]
    if shape.kind == "sphere":
        return [shape.size[0] + margin, 0.0, 0.0]
    return [shape.size[0] + margin, shape.size[1] / 2 + margin, 0.0]


def _site_for_shape(body: mujoco.MjsBody, name: str, shape, margin: float) -> None:
    body.add_site(name=name, type=GEOM_OF_KIND[shape.kind], size=geom_size(shape, margin), pos=list(shape.xyz),
                  quat=list(rpy_quat_wxyz(shape.rpy)), group=4)


def shaped_links(robot: Robot) -> tuple[str, ...]:
    """Links that have collision shapes (the ones that can touch the floor), URDF order."""
    return tuple(name for name, (_, shapes) in robot.links.items() if shapes)


def build_spec(robot: Robot, *, timestep: float = DEFAULT_TIMESTEP, floor: FloorParams = FloorParams()
               ) -> mujoco.MjSpec:
    """The robot's MjSpec: its URDF plus floor, servos, sensors (see module doc)."""
    spec = mujoco.MjSpec.from_file(str(robot.urdf_path))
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
        g.contype, g.conaffinity, g.condim = 1, 0, 3
        g.friction = [floor.friction, 0.005, 0.0001]
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            contype=0, conaffinity=1, condim=3, friction=[floor.friction, 0.005, 0.0001],
                            solref=list(floor.solref))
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
        if j.name in mimic:
            continue  # driven through its leader by the URDF mimic's equality constraint
        act = spec.add_actuator(name=j.name, target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=servo.kp, kv=servo.kv)
        act.ctrlrange = [j.lower, j.upper]
        act.ctrllimited = True
        act.forcerange = [-servo.torque_limit, servo.torque_limit]
        act.forcelimited = True

    contact_data = sum(1 << int(f) for f in (mujoco.mjtConDataField.mjCONDATA_FOUND,
                                              mujoco.mjtConDataField.mjCONDATA_FORCE,
                                              mujoco.mjtConDataField.mjCONDATA_POS))
    for name in shaped_links(robot):
        # floor contact of this link: [contacts found, net force (3, contact frame), mean point (3, world)]
        sen = spec.add_sensor(name=sensors.floor_contact(name), type=mujoco.mjtSensor.mjSENS_CONTACT,
                              objtype=mujoco.mjtObj.mjOBJ_BODY, objname=name, reftype=mujoco.mjtObj.mjOBJ_GEOM,
                              refname="floor")
        sen.intprm = [contact_data, 3, 1]  # reduce: net force over the link's contacts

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


def mujoco_model(robot: Robot, *, timestep: float = DEFAULT_TIMESTEP, floor: FloorParams = FloorParams()
                 ) -> mujoco.MjModel:
    """Compiled MuJoCo model of the robot (see `build_spec`)."""
    return build_spec(robot, timestep=timestep, floor=floor).compile()


@dataclass(frozen=True)
class MjIndex:
    """Where each robot quantity sits in a compiled model's arrays (robot joint order)."""

    qpos: np.ndarray  # (n,) qpos address of each joint
    actuator_joint: np.ndarray  # (nu,) robot joint index driven by each actuator
    sensors: dict  # sensor name (see retarget.robots.sensors) -> slice into sensordata

    @staticmethod
    def of(model: mujoco.MjModel, robot: Robot) -> MjIndex:
        names = robot.joint_names
        sensor_slices = {}
        for i in range(model.nsensor):
            s = model.sensor(i)
            sensor_slices[s.name] = slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))
        return MjIndex(
            qpos=np.array([model.jnt_qposadr[model.joint(n).id] for n in names]),
            actuator_joint=np.array([names.index(model.actuator(a).name) for a in range(model.nu)]),
            sensors=sensor_slices,
        )


def standing_state(model: mujoco.MjModel, robot: Robot) -> mujoco.MjData:
    """MjData with the robot standing upright in its standing posture, feet on the floor, at rest,
    and servo targets set to that posture."""
    data = mujoco.MjData(model)
    idx = MjIndex.of(model, robot)
    data.qpos[:3] = [0.0, 0.0, standing_base_height(robot)]
    data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    data.qpos[idx.qpos] = robot.standing
    data.ctrl[:] = robot.standing[idx.actuator_joint]
    mujoco.mj_forward(model, data)
    return data
