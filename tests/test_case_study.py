"""The paper's case study on the NAO: the designed "Low" falls against the no-reaction "Head" falls.

The same seeds, budget and settings as examples/case_study.py (about 3 minutes on 2 cores)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from retarget.damage.evaluate import evaluate_named
from retarget.design.optimizer import Penalties, optimize
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget_file
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario

BUDGET = 900
HEAD_JOINTS = ("HeadYaw", "HeadPitch")
HEAD_WEIGHT = 5.0
DESIGN_SPEEDS = (0.8, 1.0, 1.25)
ALPHA = np.array([0.25, 0.25, 1.0, 1.0])


@cache
def designed(direction: str, tmp: str):
    from conftest import BVH_DIR, shared_or_skip

    nao = load_robot("nao")
    # the back fall is seeded from a captured human fall (LAFAN1, test data): from the authored breakfall the design
    # does not reach these claims (measured: the head touches; 0.79 x no reaction under one other push)
    clip = shipped_clip() if direction == "front" else shared_or_skip(BVH_DIR / "lafan1_pushAndFall1_subject1.bvh")
    seq = retarget_file(clip, nao, check_self_collisions=False)
    penalties = Penalties(joint_weights=tuple((j, HEAD_WEIGHT) for j in HEAD_JOINTS))
    res = optimize(nao, seq, [scenario(f"push-{direction}", speed=v) for v in DESIGN_SPEEDS], f"{tmp}/{direction}",
                   budget=BUDGET, seed=1, penalties=penalties, resume=False)
    return seq, res


@pytest.fixture(scope="module")
def tmp_dir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("case"))


@pytest.mark.slow
@pytest.mark.parametrize("direction", ["front", "back"])
def test_designed_low_fall_halves_the_head_fall(nao, direction, tmp_dir):
    seq, res = designed(direction, tmp_dir)
    scen = scenario(f"push-{direction}")
    head = evaluate_named(nao, scen, "hold").damage
    low = evaluate_named(nao, scen, res.best).damage
    seed = evaluate_named(nao, scen, seq).damage
    assert low.status == "ok"
    assert head.objective / low.objective >= 2.0  # the paper measured 1.89 and 1.96
    assert res.best_cost < res.seed_cost  # the optimizer improves on its human seed ...
    assert low.objective < seed.objective  # ... and on its objective
    assert not low.valuable_contacts  # the head does not hit the ground
    assert low.clearance["head"] > 0.0
    # the largest impulses are no longer on the head joints (alpha-weighted per joint, as the objective sums them)
    assert nao.joint_names[int(np.argmax(head.impulses @ ALPHA))] in HEAD_JOINTS
    assert nao.joint_names[int(np.argmax(low.impulses @ ALPHA))] not in HEAD_JOINTS
    assert low.impact_speed < head.impact_speed


@pytest.mark.slow
@pytest.mark.parametrize("direction", ["front", "back"])
def test_designs_still_beat_no_reaction_under_other_pushes(nao, direction, tmp_dir):
    _, res = designed(direction, tmp_dir)
    ratios = []
    for speed, angle in ((0.7, 0.0), (1.4, 0.0), (1.0, -20.0), (1.0, 20.0)):  # pushes not designed for
        scen = scenario(f"push-{direction}", speed=speed, angle_deg=angle)
        head = evaluate_named(nao, scen, "hold").damage
        low = evaluate_named(nao, scen, res.best).damage
        ratios.append(head.objective / low.objective)
    assert min(ratios) > 1.0, ratios
