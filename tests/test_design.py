"""Fall design: parameterisation, reproducibility, resuming without losing evaluations, improvement."""

from __future__ import annotations

import json
import subprocess
import sys
from functools import cache

import numpy as np
import pytest

from retarget.design import optimizer as design_mod
from retarget.design.optimizer import decode, design_from_sequence, optimize
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget_file
from retarget.retargeting.sequence import save_sequence
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario


@cache
def _seed():
    nao = load_robot("nao")
    return retarget_file(shipped_clip(), nao, check_self_collisions=False)


def test_zero_parameters_decode_to_the_keyframed_seed(nao):
    seq = _seed()
    d = design_from_sequence(nao, seq, n_keyframes=6)
    s0 = decode(d, nao, np.zeros(d.dim))
    assert len(s0.times) == 6 and s0.times[0] == 0
    keyed = seq.sample(d.key_times)
    np.testing.assert_allclose(s0.targets, keyed, atol=1e-12)
    x = np.full(d.dim, 10.0)  # far outside: clipped to the joint ranges
    s1 = decode(d, nao, x)
    assert (s1.targets <= nao.upper + 1e-12).all() and (s1.targets >= nao.lower - 1e-12).all()
    np.testing.assert_array_equal(s1.targets[:, nao.index("RHipYawPitch")], s1.targets[:, nao.index("LHipYawPitch")])


def _run(out, budget, **kw):
    return optimize(load_robot("nao"), _seed(), [scenario("push-front")], out, budget=budget, popsize=8, seed=3,
                    nthread=2, **kw)


def test_same_seed_same_result(tmp_path):
    a = _run(tmp_path / "a", 16)
    b = _run(tmp_path / "b", 16)
    assert [h["cost"] for h in a.history] == [h["cost"] for h in b.history]
    np.testing.assert_array_equal(a.best.targets, b.best.targets)
    lines = (tmp_path / "a" / "history.jsonl").read_text().splitlines()
    assert len(lines) == 1 + 16 and json.loads(lines[0])["generation"] == -1


def test_stopped_run_resumes_without_losing_evaluations(tmp_path, monkeypatch):
    full = _run(tmp_path / "full", 24)
    calls = {"n": 0}

    def stop_after_second_generation(n, best):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path / "cut", 24, progress=stop_after_second_generation)
    done = (tmp_path / "cut" / "history.jsonl").read_text().splitlines()
    assert len(done) == 1 + 16  # seed + two generations, the second not yet told to CMA-ES
    evaluated = []
    original = design_mod.Evaluator.__call__
    monkeypatch.setattr(design_mod.Evaluator, "__call__",
                        lambda self, seqs: evaluated.append(len(seqs)) or original(self, seqs))
    resumed = _run(tmp_path / "cut", 24)
    assert evaluated == [8]  # only the third generation: nothing already evaluated ran again
    assert [h["cost"] for h in resumed.history] == [h["cost"] for h in full.history]
    np.testing.assert_array_equal(resumed.best.targets, full.best.targets)


def test_checkpoint_of_other_parameters_is_refused(tmp_path):
    from retarget.errors import RetargetError

    _run(tmp_path / "x", 8)
    with pytest.raises(RetargetError, match="other parameters"):
        optimize(load_robot("nao"), _seed(), [scenario("push-back")], tmp_path / "x", budget=8, popsize=8, seed=3)


def test_optimizer_improves_on_its_human_seed(tmp_path):
    res = _run(tmp_path / "imp", 48)
    assert res.best_cost < res.seed_cost
    assert res.best.provenance["parameters"]["budget"] == 48


def test_cli_optimize(tmp_path):
    save_sequence(_seed(), tmp_path / "seed.json")
    res = subprocess.run([sys.executable, "-m", "retarget.cli", "optimize", str(tmp_path / "seed.json"),
                          "--scenario", "push-front", "--budget", "20", "-o", str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "cost: seed" in res.stdout
    for name in ("best.json", "history.jsonl", "optimize.json", "checkpoint.pkl", "report/report.html"):
        assert (tmp_path / "out" / name).is_file()
