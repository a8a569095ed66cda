"""The package's layout: stages import only upstream stages, the wheel lists every package, and a damage measure
added through the registry reaches every consumer."""

from __future__ import annotations

import ast
import json
import tomllib
from pathlib import Path

import pytest

from retarget.damage import measures
from retarget.damage.evaluate import evaluate_named
from retarget.design import session
from retarget.design.optimizer import Penalties, penalised_cost
from retarget.reports.damage_report import write_report
from retarget.sim.scenarios import scenario

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "retarget"
# each stage may import the stages to its left (and the shared top-level modules)
ORDER = ["mocap", "robots", "retargeting", "sim", "damage", "tracking", "reports", "library", "design", "cli"]
SHARED = {"conventions", "detector", "errors", "io", "data"}
# tracking measures video and is compared with the simulator only by the CLI: it must not need sim, damage or IK
FORBIDDEN = {"tracking": {"sim", "damage", "retargeting", "design", "robots"}}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom) and n.module and n.module.startswith("retarget."):
            out.add(n.module.split(".")[1])
        elif isinstance(n, ast.Import):
            out |= {a.name.split(".")[1] for a in n.names if a.name.startswith("retarget.")}
    return out


@pytest.mark.parametrize("stage", ORDER)
def test_stages_import_only_upstream_stages(stage):
    allowed = set(ORDER[:ORDER.index(stage) + 1]) | SHARED
    for path in (PKG / stage).rglob("*.py"):
        bad = _imports(path) - allowed
        bad |= _imports(path) & FORBIDDEN.get(stage, set())
        assert not bad, f"{path.relative_to(ROOT)} imports downstream stages {sorted(bad)}"


def test_top_level_modules_import_no_stage():
    for name in SHARED - {"data"}:
        assert not _imports(PKG / f"{name}.py") - SHARED, name


def test_the_wheel_lists_every_package_folder():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {"retarget"} | {"retarget." + p.parent.relative_to(PKG).as_posix().replace("/", ".")
                              for p in PKG.rglob("__init__.py") if p.parent != PKG}
    assert folders <= listed, f"packages missing from pyproject.toml: {sorted(folders - listed)}"
    robots = {f"retarget.data.robots.{p.parent.name}" for p in (ROOT / "robots").glob("*/robot.json")}
    assert robots | {"retarget.data.mocap", "retarget.design.web"} <= listed, "a shipped robot folder is not listed"


@pytest.fixture
def extra_measure():
    """A measure added the way a user adds one: one registered function."""
    @measures.register("head_window_share", unit="-", description="share of the impulse windows in the fall",
                       penalty=lambda v, robot: 10.0 * v)
    def head_window_share(ctx: measures.FallContext) -> float:
        return len(ctx.window_rows) / len(ctx.result.times)

    yield "head_window_share"
    measures.unregister("head_window_share")


def test_a_registered_measure_reaches_score_report_designer_and_optimizer(nao, extra_measure, tmp_path):
    fall = evaluate_named(nao, scenario("push-back", after=1.0), "hold")
    d = fall.damage
    value = d.measures[extra_measure]
    assert 0 < value < 1
    # the score and its JSON
    assert d.as_dict()["measures"][extra_measure] == {"value": value, "unit": "-"}
    # the report: damage.json and report.html
    summary = write_report(nao, [fall, fall], tmp_path / "report")
    saved = json.loads((tmp_path / "report" / "damage.json").read_text())
    assert saved["falls"][0]["damage"]["measures"][extra_measure]["value"] == pytest.approx(value)
    assert summary["comparison"]["measures"][extra_measure]["ratio_a_over_b"] == pytest.approx(1.0)
    assert extra_measure in (tmp_path / "report" / "report.html").read_text()
    # the designer's damage panel
    panel = {m["name"]: m for m in session.summary(d, nao)["measures"]}
    assert panel[extra_measure]["value"] == pytest.approx(value)
    assert panel[extra_measure]["description"] == "share of the impulse windows in the fall"
    # the optimizer's design cost: its penalty is one of the fractions that multiply the objective
    pen = Penalties(cap=100.0)
    cost, parts = penalised_cost(d, nao, pen)
    assert parts[extra_measure] == pytest.approx(10.0 * value)
    fractions = sum(v for k, v in parts.items() if k not in ("objective", "penalty"))
    assert parts["penalty"] == pytest.approx(fractions)
    assert cost == pytest.approx(parts["objective"] * (1 + fractions))
    without = penalised_cost(d, nao, pen)[0]
    measures.unregister(extra_measure)
    assert penalised_cost(d.__class__(**{**d.__dict__, "measures": {}}), nao, pen)[0] < without


def test_measure_names_are_unique(extra_measure):
    with pytest.raises(ValueError, match="already registered"):
        measures.register(extra_measure, unit="-", description="")(lambda ctx: 0.0)
