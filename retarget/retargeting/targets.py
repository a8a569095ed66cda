"""Human keypoints → robot-scaled world targets for the IK.

Targets (world, m): the human keypoints scaled by s = robot pelvis height / human standing pelvis height
(`standing_pelvis_height`), after turning the clip so the human faces +x at the first frame and putting the pelvis
over the origin. Hands are placed from the scaled shoulder with the arm scaled by robot arm length / human arm
length, so a robot with relatively longer or shorter arms still reaches where the human's hands point. Orientation
targets for pelvis and torso come from the hip and shoulder lines; feet from the ankle→toe line (flat-foot pitch
taken where the foot is on the ground). The contact groups the human touches the floor with come along
(`retarget.retargeting.contacts.human_contacts`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from retarget.mocap.motion import Motion
from retarget.retargeting.contacts import human_contacts
from retarget.retargeting.ik import FrameTargets
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import frame_placements, pinocchio_model, to_pin_q


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _frame_from(left: np.ndarray, right: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations with y along right→left and z as close to `up` as orthogonality allows."""
    y = _unit(left - right)
    x = _unit(np.cross(y, up))
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def _rot_z(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((*np.shape(yaw), 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


@dataclass(frozen=True)
class RobotGeometry:
    """Sizes of the robot used for scaling (m), from its zero pose."""

    pelvis_height: float
    arm_length: float


def robot_geometry(robot: Robot) -> RobotGeometry:
    """The robot's pelvis height above the sole and left arm length (shoulder joint to hand frame) in the zero
    pose; a hand fixed to the torso (no joint between them) has an arm of length 0."""
    model = pinocchio_model(robot)
    q = to_pin_q(robot, model, np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(robot.n))
    f = robot.frames
    pel, lfoot = frame_placements(model, q, [f["pelvis"], f["left_foot"]])
    parents = {j.child: j for j in robot.joints + robot.fixed_joints}
    torso_links = {f["torso"], f["pelvis"], robot.root_link}
    link, shoulder = f["left_hand"], None
    while link in parents and link not in torso_links:
        j = parents[link]
        if j.kind == "revolute":
            shoulder = j
        link = j.parent
    if shoulder is None:
        return RobotGeometry(float(pel[2, 3] - lfoot[2, 3]), 0.0)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    sh = data.oMi[model.getJointId(shoulder.name)].translation
    hand = data.oMf[model.getFrameId(f["left_hand"], pin.FrameType.BODY)].translation
    return RobotGeometry(float(pel[2, 3] - lfoot[2, 3]), float(np.linalg.norm(hand - sh)))


def standing_pelvis_height(motion: Motion) -> float:
    """Human pelvis height when standing straight (m): leg length (hip–knee–ankle) plus the ankle's height
    above the floor with the foot down (5th percentile). Taken from the skeleton, so a clip that starts in the
    air or on the ground still scales right."""
    ankle = np.minimum(motion.kp("l_ankle")[:, 2], motion.kp("r_ankle")[:, 2])
    return motion.leg_length + max(0.0, float(np.percentile(ankle, 5)))


def human_targets(motion: Motion, robot: Robot, first: int, last: int) -> tuple[FrameTargets, dict[str, float]]:
    """Robot-scaled world targets over frames first..last-1 (T = last - first: positions (T, 3) m, rotations
    (T, 3, 3)) and the scaling used (scales, pelvis heights and arm lengths in m, heading in rad)."""
    geo = robot_geometry(robot)
    P = motion.positions
    h_stand = standing_pelvis_height(motion)
    s = geo.pelvis_height / h_stand
    arm_h = float(np.median(np.linalg.norm(motion.kp("l_shoulder") - motion.kp("l_elbow"), axis=1)
                            + np.linalg.norm(motion.kp("l_elbow") - motion.kp("l_wrist"), axis=1)))
    s_arm = geo.arm_length / arm_h
    seg = slice(first, last)
    kp = {k: P[seg, motion.keypoints[k]] for k in motion.keypoints}
    chest = kp.get("chest", kp["pelvis"])
    neck = kp.get("neck", kp["head"])
    if np.median(np.linalg.norm(neck - chest, axis=1)) < 0.05:  # CMU's Neck sits on Spine1
        neck = kp["head"]
    R_pel = _frame_from(kp["l_hip"], kp["r_hip"], chest - kp["pelvis"])
    R_torso = _frame_from(kp["l_shoulder"], kp["r_shoulder"], neck - chest)
    # turn the clip so the human faces +x at its first frame, pelvis over the origin
    yaw0 = np.arctan2(R_pel[0, 1, 0], R_pel[0, 0, 0])
    Rw = _rot_z(-yaw0)
    origin = np.array([kp["pelvis"][0, 0], kp["pelvis"][0, 1], 0.0])

    def place(p: np.ndarray) -> np.ndarray:
        return s * ((p - origin) @ Rw.T)

    out = {"pelvis_pos": place(kp["pelvis"]), "pelvis_rot": Rw @ R_pel, "torso_rot": Rw @ R_torso,
           "head_pos": place(kp["head"])}
    for side, h in (("left", "l"), ("right", "r")):
        out[f"{side}_hand_pos"] = place(kp[f"{h}_shoulder"]) + s_arm * ((kp[f"{h}_wrist"] - kp[f"{h}_shoulder"]) @ Rw.T)
        ankle = kp[f"{h}_ankle"]
        toe = kp.get(f"{h}_toe")
        fwd = (toe - ankle) if toe is not None else R_pel[:, :, 0]
        fwd = fwd @ Rw.T
        yaw = np.arctan2(fwd[:, 1], fwd[:, 0])
        pitch = np.arctan2(-fwd[:, 2], np.linalg.norm(fwd[:, :2], axis=1))
        full_ankle = P[:, motion.keypoints[f"{h}_ankle"]]
        full_fwd = (P[:, motion.keypoints[f"{h}_toe"]] - full_ankle) if toe is not None else None
        on_ground = full_ankle[:, 2] < np.percentile(full_ankle[:, 2], 20) + 0.02
        pitch0 = (float(np.median(np.arctan2(-full_fwd[on_ground, 2], np.linalg.norm(full_fwd[on_ground, :2], axis=1))))
                  if full_fwd is not None else 0.0)
        out[f"{side}_foot_rot"] = _rot_z(yaw) @ Rotation.from_euler("y", (pitch - pitch0)[:, None]).as_matrix()
        # the sole frame sits below the ankle: keep the human ankle's height above the floor, scaled
        out[f"{side}_foot_pos"] = place(ankle) - np.array([0, 0, s * np.percentile(full_ankle[:, 2], 5)])
    scaling = {"scale": s, "arm_scale": s_arm, "human_pelvis_height_m": h_stand,
               "robot_pelvis_height_m": geo.pelvis_height, "human_arm_length_m": arm_h,
               "robot_arm_length_m": geo.arm_length, "heading_rad": float(yaw0)}
    return FrameTargets(**out, touching=human_contacts(motion, first, last)), scaling
