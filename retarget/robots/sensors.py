"""The names of the MuJoCo sites and sensors the package adds to a robot model, in one place.

`retarget.robots.mujoco_model` builds the sensors under these names; the simulator and the damage scoring find
them by the same functions, so no other module spells a sensor name.
"""

from __future__ import annotations

IMU_SITE = "imu"
IMU_GYRO = "imu_gyro"  # (3,) rad/s, IMU frame
IMU_QUAT = "imu_quat"  # (4,) w-x-y-z, world orientation of the IMU site


def joint_site(joint: str) -> str:
    """The site at a joint's anchor, its z axis along the joint axis."""
    return f"jsite:{joint}"


def joint_force(joint: str) -> str:
    """(3,) N: the force the parent transmits to the joint's child subtree, in the joint site's frame."""
    return f"force:{joint}"


def joint_torque(joint: str) -> str:
    """(3,) N m: the torque the parent transmits to the joint's child subtree, in the joint site's frame."""
    return f"torque:{joint}"


def floor_contact(link: str) -> str:
    """(7,): contacts found, net force (3, world frame, N) on the link, force-weighted contact point (3, world, m)
    of a link on the floor (MuJoCo's contact sensor, reduced to the net force)."""
    return f"contact:{link}"


def any_contact(link: str) -> str:
    """(7,): like `floor_contact`, over every contact of the link (the floor and the robot's own shapes): the
    self-contacts are this minus the floor's."""
    return f"anycontact:{link}"


CONTACT_FOUND = 0  # column of a floor_contact sensor holding the number of contacts
CONTACT_FORCE = slice(1, 4)  # columns holding the net contact force (world frame, N)
CONTACT_POINT = slice(4, 7)  # columns holding the force-weighted mean contact point (world, m)


def part_position(part: str) -> str:
    """(3,) m: world position of a valuable part's link frame."""
    return f"vpos:{part}"


def part_orientation(part: str) -> str:
    """(4,) w-x-y-z: world orientation of a valuable part's link frame."""
    return f"vquat:{part}"


def part_touch(part: str, shape: int) -> str:
    """(1,) N: normal force on the touch site covering shape `shape` of a valuable part (the site and its sensor
    share this name)."""
    return f"touch:{part}:{shape}"
