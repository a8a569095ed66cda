"""What a newcomer expects of a Python toolkit: a short README, a public API the examples use, `python -m retarget`,
typed, help text without placeholders, one default scenario and one --robot rule, -v/-q."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

import retarget
from retarget.cli import cli

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_reads_in_five_minutes():
    lines = (ROOT / "README.md").read_text().splitlines()
    print(f"README: {len(lines)} lines")
    assert len(lines) <= 250


def test_every_public_name_resolves_and_is_documented():
    for name in retarget.__all__:
        obj = getattr(retarget, name)
        assert name == "__version__" or obj.__doc__, name
    assert set(dir(retarget)) >= set(retarget.__all__)
    with pytest.raises(AttributeError):
        retarget.no_such_name  # noqa: B018


def test_the_examples_use_only_the_public_api():
    for script in sorted((ROOT / "examples").glob("*.py")):
        for n in ast.walk(ast.parse(script.read_text())):
            if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("retarget"):
                assert n.module == "retarget", f"{script.name} imports from {n.module}: use `from retarget import ...`"
                assert {a.name for a in n.names} <= set(retarget.__all__), script.name
            elif isinstance(n, ast.Import):
                assert all(a.name == "retarget" or not a.name.startswith("retarget") for a in n.names), script.name


def test_python_dash_m_retarget_and_the_package_is_typed():
    res = subprocess.run([sys.executable, "-m", "retarget", "--version"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and retarget.__version__ in res.stdout, res.stderr
    assert (ROOT / "retarget" / "py.typed").is_file()
    assert f"## {retarget.__version__}" in (ROOT / "CHANGELOG.md").read_text()


def _commands(group, prefix=()):
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            yield from _commands(cmd, (*prefix, name))
        else:
            yield (*prefix, name), cmd


@pytest.mark.parametrize("path", [p for p, _ in _commands(cli)], ids=" ".join)
def test_help_text_has_no_placeholders(path):
    res = CliRunner().invoke(cli, [*path, "--help"])
    assert res.exit_code == 0, res.output
    assert "None]" not in res.output and "<=None" not in res.output, res.output


def test_one_default_scenario_and_one_robot_rule():
    scenario_defaults = {" ".join(p): next(o.default for o in c.params if o.name == "scenario_name")
                         for p, c in _commands(cli) if any(o.name == "scenario_name" for o in c.params)}
    assert set(scenario_defaults.values()) == {"push-front"}, scenario_defaults
    robot_defaults = {" ".join(p): next(o.default for o in c.params if o.name == "robot_name")
                      for p, c in _commands(cli) if any(o.name == "robot_name" for o in c.params)}
    # None: the robot the input file names, else nao; commands whose input names no robot default to nao itself
    assert set(robot_defaults.values()) <= {None, "nao"}, robot_defaults


def test_quiet_hides_progress_and_verbose_logs(tmp_path):
    args = ["compare", "hold", "limp", "--timestep", "0.002", "--after", "0.5", "-o", str(tmp_path / "c")]
    loud = CliRunner().invoke(cli, ["-vv", *args])
    assert loud.exit_code == 0, loud.output
    assert "DEBUG retarget.io: wrote" in loud.stderr
    quiet = CliRunner().invoke(cli, ["-q", *args])
    assert quiet.exit_code == 0 and "DEBUG" not in quiet.stderr and "INFO" not in quiet.stderr


def test_the_api_reference_lists_every_public_name():
    page = (ROOT / "docs" / "api.md").read_text()
    for name, where in retarget._API.items():
        module, _, attr = where.partition(":")
        assert f"::: {module}.{attr or name}" in page, name


def test_outputs_record_the_running_code_s_version():
    """Provenance names the version of the code that made the numbers (`retarget.__version__`), not the one an
    editable install's metadata kept from when it was installed."""
    from retarget.io import provenance

    assert provenance(None)["versions"]["retarget"] == retarget.__version__
