"""retarget: turn human fall motion capture into low-damage robot fall sequences.

Pipeline: BVH → human Motion → whole-body IK → FallSequence → MuJoCo simulation → damage score → design.

The public API (the names below; each is loaded on first use, so `import retarget` stays light)::

    import retarget

    robot = retarget.load_robot("nao")                        # a shipped robot, or the path of a robot folder
    seq = retarget.retarget_file(retarget.shipped_clip(), robot).sequence   # a BVH fall onto the robot
    scen = retarget.scenario("push-front")                    # pushed from behind, falls forwards
    fall = retarget.evaluate_named(robot, scen, seq)          # simulated and scored (fall.damage)
    retarget.write_report([retarget.evaluate_named(robot, scen, "hold"), fall], "out/report")

Stages: `load_robot`, `read_bvh`, `load_motion`, `retarget_file` / `retarget_fall`, `load_sequence` / `save_sequence`
/ `export_sequence`, `scenario`, `uncertainty_set`, `simulate` / `simulate_batch`, `score`, `evaluate_named`,
`spread`, `write_report`, `run_design` / `DesignConfig` / `DesignResult` (the design workflow: search, verdict,
files, report), `goal_check` (the design goal's parts, against the baselines), `strategy_seeds`, `design_fall`,
`judge`, `build_library` / `load_library` / `save_library` / `evaluate_library` / `write_evaluation` /
`evaluation_summary`, `write_naoqi_module` / `write_servo_tables`, `FallRuntime`, `designer_session` /
`designer_server` (the interactive designer), `track_video`, `ScaleBar`, `derivatives`, `write_frames` (frames with a
pixel grid), `read_points`, `write_track` (CSV, track.json, plots, report), `write_sample_fall` (a recording to try
them on); pictures and models: `key_frames`, `mujoco_model`, `robot_height`; watching falls: `render_video` (an MP4
of falls side by side), `view_fall` (MuJoCo's viewer), `scenario_spec` / `write_mjcf` (the simulator's model as
MJCF); the verdict in words: `verdict_lines` / `SearchOutcome`; errors: `RetargetError`, `RetargetWarning`.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.3.0"

# public name -> the module that defines it ("module:name" where the public name differs from the module's)
_API: dict[str, str] = {
    "load_robot": "retarget.robots.model",
    "available_robots": "retarget.robots.model",
    "Robot": "retarget.robots.model",
    "read_bvh": "retarget.mocap.bvh",
    "load_motion": "retarget.mocap.motion",
    "Motion": "retarget.mocap.motion",
    "shipped_clip": "retarget.mocap.shipped",
    "retarget_file": "retarget.retargeting.pipeline",
    "retarget_fall": "retarget.retargeting.pipeline",
    "FallSequence": "retarget.sequence",
    "load_sequence": "retarget.sequence",
    "save_sequence": "retarget.sequence",
    "export_sequence": "retarget.library.export",
    "scenario": "retarget.sim.scenarios",
    "Scenario": "retarget.sim.scenarios",
    "uncertainty_set": "retarget.sim.uncertainty",
    "simulate": "retarget.sim.rollout",
    "simulate_batch": "retarget.sim.rollout",
    "run_to_trigger": "retarget.sim.rollout",
    "score": "retarget.damage.score",
    "evaluate_named": "retarget.damage.evaluate",
    "ScoredFall": "retarget.damage.evaluate",
    "spread": "retarget.damage.spread",
    "write_report": "retarget.reports.damage_report",
    "comparison": "retarget.reports.damage_report",
    "strategy_seeds": "retarget.design.strategies",
    "run_design": "retarget.design.workflow",
    "goal_check": "retarget.design.goal",
    "DesignConfig": "retarget.design.search",
    "DesignResult": "retarget.design.workflow",
    "design_fall": "retarget.design.search",
    "search_scenarios": "retarget.design.search",
    "judge": "retarget.design.verdict",
    "build_library": "retarget.library.library",
    "load_library": "retarget.library.library",
    "save_library": "retarget.library.library",
    "evaluate_library": "retarget.library.evaluate",
    "write_naoqi_module": "retarget.library.deploy",
    "write_servo_tables": "retarget.library.deploy",
    "FallRuntime": "retarget.library.runtime",
    "write_evaluation": "retarget.library.report",
    "evaluation_summary": "retarget.library.report:summary_lines",
    "designer_session": "retarget.designer.session:new_session",
    "designer_server": "retarget.designer.webapp:make_server",
    "mujoco_model": "retarget.robots.mujoco_model",
    "robot_height": "retarget.robots.pinocchio_model",
    "key_frames": "retarget.reports.pictures",
    "verdict_lines": "retarget.reports.verdict_text",
    "SearchOutcome": "retarget.reports.verdict_text",
    "render_video": "retarget.reports.pictures",
    "view_fall": "retarget.sim.render",
    "scenario_spec": "retarget.sim.render",
    "write_mjcf": "retarget.sim.render",
    "track_video": "retarget.tracking.pipeline",
    "ScaleBar": "retarget.tracking.calibration",
    "derivatives": "retarget.tracking.smoothing",
    "write_frames": "retarget.tracking.stills",
    "read_points": "retarget.tracking.points",
    "write_track": "retarget.reports.track_report",
    "write_sample_fall": "retarget.tracking.synthetic",
    "RetargetError": "retarget.errors",
    "RetargetWarning": "retarget.errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    """Load a public name's module on first use (PEP 562)."""
    if name in _API:
        module, _, attr = _API[name].partition(":")
        value = getattr(import_module(module), attr or name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'retarget' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)

