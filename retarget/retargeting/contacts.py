"""Where the human touches the floor, and which of the robot's shapes should touch it then.

The body is split into contact groups that every robot folder has: head, torso and pelvis (the shapes of the links
of those frames), hands and feet (the shapes of the link of the hand or foot frame or, where that link has none,
of its nearest ancestor with shapes), knees and elbows (the nearest shapes on both sides of the joint halfway along
the leg or arm in the zero pose). A human group touches the floor where one of its keypoints is
within its contact height, as `retarget.mocap.falls` finds impacts; for the groups in `PULLED` (torso, knees,
elbows, which have no target of their own, and feet) the IK then pulls the lowest point of the robot's group down to
the floor (a soft task, `IKWeights.floor_contact`; the floor constraint stops it there). Head, pelvis and hands
follow their targets, which hold the human's own height above the floor (pulling them too tracks the human worse
on the LAFAN1 falls).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from retarget.mocap.falls import CONTACT_HEIGHT_BY_KEYPOINT, CONTACT_HEIGHT_M
from retarget.mocap.motion import Motion
from retarget.robots.geometry import shapes_on_links
from retarget.robots.model import JointSpec, Robot
from retarget.robots.pinocchio_model import pinocchio_model, to_pin_q

GROUP_KEYPOINTS: dict[str, tuple[str, ...]] = {
    "head": ("head", "head_top"), "torso": ("chest", "l_shoulder", "r_shoulder"),
    "pelvis": ("pelvis", "l_hip", "r_hip"),
    "left_hand": ("l_wrist",), "right_hand": ("r_wrist",), "left_foot": ("l_ankle", "l_toe"),
    "right_foot": ("r_ankle", "r_toe"), "left_knee": ("l_knee",), "right_knee": ("r_knee",),
    "left_elbow": ("l_elbow",), "right_elbow": ("r_elbow",)}
"""Contact group → the human keypoints that touch the floor for it."""
GROUPS = tuple(GROUP_KEYPOINTS)
PULLED = ("torso", "left_knee", "right_knee", "left_elbow", "right_elbow", "left_foot", "right_foot")
"""The groups the IK pulls to the floor where the human touches it with them."""


def human_contacts(motion: Motion, first: int, last: int) -> np.ndarray:
    """(T, G) whether the human touches the floor with each group (`GROUPS`) in frames first..last-1."""
    out = np.zeros((last - first, len(GROUPS)), dtype=bool)
    for g, names in enumerate(GROUP_KEYPOINTS.values()):
        for k in names:
            if motion.has(k):
                out[:, g] |= motion.kp(k)[first:last, 2] < CONTACT_HEIGHT_BY_KEYPOINT.get(k, CONTACT_HEIGHT_M)
    return out


def _middle_joint(robot: Robot, chain: list[JointSpec], end: str) -> JointSpec | None:
    """The revolute joint of a limb `chain` (joints from its end up) halfway along the limb: from its first joint
    through its joints to the frame `end`, in the zero pose."""
    revolute = [j for j in reversed(chain) if j.kind == "revolute"]
    if len(revolute) < 2:
        return None
    model = pinocchio_model(robot)
    data = model.createData()
    pin.framesForwardKinematics(model, data, to_pin_q(robot, model, np.zeros(3), np.array([1.0, 0, 0, 0]),
                                                      np.zeros(robot.n)))
    points = [data.oMi[model.getJointId(j.name)].translation for j in revolute]
    points.append(data.oMf[model.getFrameId(end, pin.FrameType.BODY)].translation)
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return revolute[int(np.argmin(np.abs(along[:-1] - along[-1] / 2)))]


def contact_groups(robot: Robot) -> tuple[tuple[int, ...], ...]:
    """Per group (`GROUPS`), the indices of its shapes (`shapes_on_links` order); empty where the robot has none."""
    parent = {j.child: j for j in robot.joints + robot.fixed_joints}
    shapes = shapes_on_links(robot)
    shaped = {s.link for s in shapes}
    f = robot.frames

    def carrier(link: str | None) -> str | None:
        while link is not None and link not in shaped:
            link = parent[link].parent if link in parent else None
        return link

    trunk = {carrier(f[k]) for k in ("head", "torso", "pelvis")}
    links: dict[str, set[str | None]] = {k: {carrier(f[k])} for k in ("head", "torso", "pelvis")}
    for side in ("left", "right"):
        for end, middle in (("hand", "elbow"), ("foot", "knee")):
            frame = f[f"{side}_{end}"]
            links[f"{side}_{end}"] = {carrier(frame)} - trunk
            chain, link = [], frame
            while link in parent and link not in trunk:
                chain.append(parent[link])
                link = parent[link].parent
            joint = _middle_joint(robot, chain, frame)
            below = [j.child for j in reversed(chain[: chain.index(joint) + 1])] if joint else []
            first_below = next((ln for ln in below if ln in shaped), None)
            links[f"{side}_{middle}"] = {first_below, carrier(joint.parent)} - trunk if joint else set()
    return tuple(tuple(k for k, s in enumerate(shapes) if s.link in links[g]) for g in GROUPS)
