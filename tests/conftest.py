"""Shared fixtures: the shipped robots, the shared test data, and a small user robot folder."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering (before anything imports mujoco)

import json
from pathlib import Path

import pytest

from retarget.robots.model import load_robot

SHARED = Path(__file__).resolve().parents[2] / "shared"
if not SHARED.is_dir():  # a checkout whose shared/ sits inside the repo
    SHARED = Path(__file__).resolve().parents[1] / "shared"
BVH_DIR = SHARED / "data" / "bvh"


def shared_or_skip(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared test data not found at {path}")
    return path


@pytest.fixture(scope="session", params=["nao", "h1"])
def robot(request):
    return load_robot(request.param)


@pytest.fixture(scope="session")
def nao():
    return load_robot("nao")


@pytest.fixture(scope="session")
def h1():
    return load_robot("h1")


TINY_URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="body"><inertial><origin xyz="0 0 0.1"/><mass value="2.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial>
    <collision><origin xyz="0 0 0.1"/><geometry><box size="0.1 0.16 0.2"/></geometry></collision></link>
  <link name="head"><collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="hand_l"/><link name="hand_r"/>
{legs}
  <joint name="head_fix" type="fixed"><parent link="body"/><child link="head"/><origin xyz="0 0 0.2"/></joint>
  <joint name="hand_l_fix" type="fixed"><parent link="body"/><child link="hand_l"/><origin xyz="0 0.1 0.1"/></joint>
  <joint name="hand_r_fix" type="fixed"><parent link="body"/><child link="hand_r"/><origin xyz="0 -0.1 0.1"/></joint>
</robot>
"""
LEG = """  <link name="thigh_{s}"><inertial><origin xyz="0 0 -0.075"/><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0002"/></inertial>
    <collision><origin xyz="0 0 -0.075"/><geometry><cylinder radius="0.02" length="0.15"/></geometry></collision></link>
  <link name="foot_{s}"><inertial><origin xyz="0.02 0 -0.1"/><mass value="0.3"/>
    <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/></inertial>
    <collision><origin xyz="0.02 0 -0.1"/><geometry><box size="0.12 0.06 0.04"/></geometry></collision></link>
  <link name="sole_{s}"/>
  <joint name="hip_{s}" type="revolute"><parent link="body"/><child link="thigh_{s}"/><origin xyz="0 {y} 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.0" effort="20" velocity="6"/></joint>
  <joint name="knee_{s}" type="revolute"><parent link="thigh_{s}"/><child link="foot_{s}"/><origin xyz="0 0 -0.15"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="2.0" effort="20" velocity="6"/></joint>
  <joint name="sole_{s}_fix" type="fixed"><parent link="foot_{s}"/><child link="sole_{s}"/>
    <origin xyz="0 0 -0.12"/></joint>
"""


def tiny_meta() -> dict:
    return {
        "format": "retarget-robot/1", "name": "tiny", "urdf": "tiny.urdf", "root_link": "body",
        "frames": {"pelvis": "body", "torso": "body", "head": "head", "left_hand": "hand_l",
                   "right_hand": "hand_r", "left_foot": "sole_l", "right_foot": "sole_r"},
        "imu_link": "body",
        "valuable_parts": [{"name": "head", "link": "head", "what": "camera", "max_vertical_speed": 0.5}],
        "standing": {"hip_l": 0.0, "knee_l": 0.0, "hip_r": 0.0, "knee_r": 0.0},
        "servo": {"default": {"kp": 50.0, "kv": 1.0, "damping": 0.5, "armature": 0.01, "frictionloss": 0.0}},
        "damage": {"window_s": 0.05, "default_thresholds": {"axial": 5, "radial": 5, "rotational": 1,
                                                             "radial_torque": 1}},
    }


def write_robot(folder: Path, meta: dict | None = None, urdf: str | None = None) -> Path:
    """Write a small two-legged robot folder (robot.json + tiny.urdf) and return it."""
    folder.mkdir(parents=True, exist_ok=True)
    legs = LEG.format(s="l", y=0.05) + LEG.format(s="r", y=-0.05)
    (folder / "tiny.urdf").write_text(urdf if urdf is not None else TINY_URDF.format(legs=legs))
    (folder / "robot.json").write_text(json.dumps(meta if meta is not None else tiny_meta()))
    return folder


@pytest.fixture
def tiny_robot_dir(tmp_path):
    return write_robot(tmp_path / "tiny")
