"""The shipped robot files against the published figures (../shared/robot-facts) and physics sanity."""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED, shared_or_skip

from retarget.robots.pinocchio_model import robot_height

REPO_ROBOTS = Path(__file__).resolve().parents[1] / "robots"  # the checkout's folder, with its generator


def _generator():
    spec = importlib.util.spec_from_file_location("generate", REPO_ROBOTS / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["generate"] = mod  # dataclasses look their module up by name
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", ["nao", "h1"])
def test_committed_urdf_is_generator_output(name):
    assert (REPO_ROBOTS / name / f"{name}.urdf").read_text() == _generator().render(name), (
        "robots/generate.py and the committed URDF disagree: run python robots/generate.py")


def _official_ranges_nao() -> dict[str, tuple[float, float]]:
    """Official ranges (deg) from the facts table's 'B-Human jointLimits.cfg 2019' column, which the
    facts page states equals Aldebaran's official ranges (including the right knee and ankle)."""
    text = shared_or_skip(SHARED / "robot-facts" / "nao.md").read_text()
    out = {}
    for row in re.findall(r"^\| ([LR]?[A-Z][A-Za-z]+)(?: \(mimic \w+\))? \|(.*)$", text, re.M):
        cols = [c.strip() for c in row[1].split("|")]
        m = re.match(r"(-?[\d.]+) … (-?[\d.]+)", cols[5]) if len(cols) > 5 else None
        if m:
            out[row[0]] = (float(m.group(1)), float(m.group(2)))
    return out


def _official_ranges_h1() -> dict[str, tuple[float, float]]:
    """Ranges (rad) from the facts table; hip pitch from Unitree's URDF (-3.14…2.53), as the facts say."""
    text = shared_or_skip(SHARED / "robot-facts" / "h1.md").read_text()
    out = {}
    row = r"^\| \w+_link \| \w+ \| [^|]+ \|[^|]*\| (\w+) \| [^|]+ \| (-?[\d.]+ -?[\d.]+) \|"
    for joint, rng in re.findall(row, text, re.M):
        lo, hi = (float(x) for x in rng.split())
        out[joint + "_joint"] = (-3.14, 2.53) if joint.endswith("hip_pitch") else (lo, hi)
    return out


def test_nao_ranges_equal_official(nao):
    official = _official_ranges_nao()
    assert len(official) == 26  # 24 modelled + 2 hand grippers (not modelled)
    for j in nao.joints:
        lo, hi = official[j.name]
        assert math.degrees(j.lower) == pytest.approx(lo, abs=1e-9), j.name
        assert math.degrees(j.upper) == pytest.approx(hi, abs=1e-9), j.name
    assert {n for n in official if "Hand" not in n} == set(nao.joint_names)


def test_h1_ranges_equal_official(h1):
    official = _official_ranges_h1()
    assert set(official) == set(h1.joint_names)
    for j in h1.joints:
        assert (j.lower, j.upper) == pytest.approx(official[j.name], abs=1e-12), j.name


def test_mass_and_height(nao, h1):
    assert nao.mass == pytest.approx(5.3054, abs=2e-4)  # ros-naoqi V5 URDF total
    assert robot_height(nao) == pytest.approx(0.57, abs=0.015)
    assert h1.mass == pytest.approx(59.338, abs=1e-6)  # unitree_ros h1.urdf HEAD masses
    assert robot_height(h1) == pytest.approx(1.80, abs=0.02)


def test_inertias_are_physical(robot):
    import pinocchio as pin

    from retarget.robots.pinocchio_model import pinocchio_model

    model = pinocchio_model(robot)
    for name, inertia in zip(model.names, model.inertias):
        if inertia.mass == 0:
            continue
        eig = np.linalg.eigvalsh(inertia.inertia)
        assert eig.min() > 0, name
        a, b, c = eig
        assert a + b >= c * (1 - 1e-9) and a + c >= b and b + c >= a, f"triangle inequality fails at {name}"
    assert isinstance(model, pin.Model)


def test_nao_paper_ids_cover_the_22_joints(nao):
    ids = nao.damage.paper_joint_ids
    assert sorted(int(k) for k in ids) == list(range(1, 23))
    assert set(ids.values()) == set(nao.joint_names) - {"LWristYaw", "RWristYaw"}


def test_nao_head_shell_meets_the_published_points(nao):
    """The head sphere reaches the top camera in front and the head's top touch sensor above (facts 1.1), and its
    back is not behind the torso's back: the first model's sphere (r 62 mm) stood 12 mm behind it and alone took the
    first contact of a fall backwards."""
    from retarget.robots.pinocchio_model import frame_placements, pinocchio_model, to_pin_q

    text = shared_or_skip(SHARED / "robot-facts" / "nao.md").read_text()
    top_z = float(re.search(r"HeadTouchMiddle at z ([\d.]+) above HeadPitch", text).group(1))
    model = pinocchio_model(nao)
    qpin = to_pin_q(nao, model, np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(nao.n))
    torso, head, camera = frame_placements(model, qpin, ["torso", "Head", "CameraTop"])
    (sphere,), (box,) = nao.links["Head"][1], nao.links["torso"][1]
    assert (sphere.kind, box.kind) == ("sphere", "box")
    centre, r = (head @ [*sphere.xyz, 1.0])[:3], sphere.size[0]
    torso_back = (torso @ [*box.xyz, 1.0])[0] - box.size[0] / 2
    assert centre[0] + r == pytest.approx(camera[0, 3], abs=1e-9)
    assert centre[2] + r - head[2, 3] == pytest.approx(top_z, abs=1e-9)
    assert centre[0] - r >= torso_back - 1e-9
