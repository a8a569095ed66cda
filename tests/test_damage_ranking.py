"""The default score ranks falls as physics does: a corpus of pairs of falls whose order physics settles (one physical
cause differs, the rest is the same fall), each ranked by `compare_falls` (constraints first, then f*) on the reports
of `evaluate_named`, in the nominal scenario and over the uncertainty set's armature and floor variants (a 2 ms step:
the orders do not depend on it), and at the default step over the whole set (slow).

A pair names the variants where physics does not settle it, and why: a variant that changes which fall it is (a
push turned by 20 degrees spins the robot onto a shoulder) is not the pair any more. Pairs left out, and why:
- the H1 dropped from two heights: the H1 does not stand under its fall gains, so both drops end in the same topple;
  on the carpet the topple's violations (0.848 against 0.835, valuable part and torque on a limit) differ by less
  than the drop's f* (0.38 against 0.46) can move the order (`DAMAGE_TIEBREAK` · f*/(1 + f*): 0.01);
- the H1 pushed forward at 1 against 2 m/s: the slower topple pivots the robot over its toes with the ankles pressed
  on their lower limits at 2.4 times their rating for 0.14 s, the faster one lifts the feet sooner (1.15 times): a
  constraint the weaker push breaks more, so push strength alone does not settle it;
- limp against no reaction: on the NAO's backward fall limp lands the head slower (3.03 against 3.27 m/s) but with
  a larger f* (joint impulses of a collapsing robot), on its forward fall the order flips with the push (x1.3) and the
  damping (x0.5): physics settles neither.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import pytest
from conftest import write_robot

from retarget.damage.evaluate import evaluate_named
from retarget.damage.feasibility import compare_falls, fall_key
from retarget.damage.report import DamageReport
from retarget.design.strategies import strategy_seeds
from retarget.robots.model import Robot, load_robot
from retarget.sequence import load_sequence
from retarget.sim.scenarios import Scenario, scenario
from retarget.sim.uncertainty import uncertainty_set

ROOT = Path(__file__).resolve().parents[1]
# the case study's H1 left design as the score before this round's made it (docs/case_study/h1/left/search/best.json
# at commit 9700f2d): kept here, so that the pair stays the same fall when the case study is searched again
H1_LEFT_DESIGN = Path(__file__).resolve().parent / "data" / "h1_left_elbow_landing.json"
# the demo's design before the overload constraint (a `retarget demo` at commit e5e06a1): it lands on the wrists and
# then presses both arms into the floor at their servos' torque limit for the rest of the fall; and the same design
# with one keyframe more, 0.6 s after its last, that sets every joint group's stiffness to 0 (tests/data, made once)
ARMS_PRESSED = Path(__file__).resolve().parent / "data" / "nao_front_arms_pressed.json"
ARMS_RELEASED = Path(__file__).resolve().parent / "data" / "nao_front_arms_released.json"
FAST_STEP = 0.002  # s: the default run's step (every pair ranks the same at it and at the default 0.5 ms)
REQUIRED = ("nominal", "armature x0.5", "armature x1.5", "floor carpet", "floor hard")  # the default run's variants
ANGLES = {f"push {a:+g} deg": "a 2 m/s push turned by 20 degrees spins the robot onto its shoulder: the head stays "
                              "off the floor (another fall, not a stronger push)" for a in (-20, 20)}


@dataclass(frozen=True)
class Fall:
    """One fall of a pair: a scenario (registered name and overrides) and what the robot does ("hold", "limp", a
    strategy seed of `retarget.design.strategies` by name, or a fall file)."""

    scenario: str
    what: str | Path = "hold"
    overrides: dict = field(default_factory=dict)

    def scen(self) -> Scenario:
        return scenario(self.scenario, **self.overrides)


@dataclass(frozen=True)
class Pair:
    """A pair of falls physics orders: `better` does less damage than `worse`, because of `why`; `unsettled`: the
    variants of the uncertainty set where physics does not settle it (label -> why)."""

    name: str
    robot: str
    better: Fall
    worse: Fall
    why: str
    unsettled: dict = field(default_factory=dict)


def _drop(h: float, **kw) -> Fall:
    return Fall("intentional", "hold", {"start_height": h, "after": 1.0, **kw})


CORPUS = [
    Pair("nao-drop-height", "nao", _drop(0.05), _drop(0.25),
         "dropped standing from higher, the feet land faster (2.2 against 1.0 m/s) with more momentum"),
    Pair("tiny-drop-height", "tiny", _drop(0.05), _drop(0.3),
         "a small robot without an impact-speed limit, both drops feasible: f* alone orders them"),
    Pair("nao-drop-carpet", "nao", _drop(0.25, floor="carpet"), _drop(0.25),
         "the same drop onto a softer floor: the same impulse, a quarter of the deceleration"),
    *[Pair(f"{r}-{d}-carpet", r, Fall(f"push-{d}", "hold", {"floor": "carpet"}), Fall(f"push-{d}"),
           "the same fall with no reaction on the carpet rather than the hard floor")
      for r, d in (("nao", "back"), ("nao", "front"), ("h1", "back"), ("h1", "front"))],
    Pair("nao-front-push", "nao", Fall("push-front"), Fall("push-front", "hold", {"speed": 2.0}),
         "no reaction pushed forward at 1 against 2 m/s: the stronger push lands everything faster"),
    Pair("nao-back-push", "nao", Fall("push-back"), Fall("push-back", "hold", {"speed": 2.0}),
         "no reaction pushed backward at 1 against 2 m/s", ANGLES),
    Pair("h1-back-push", "h1", Fall("push-back"), Fall("push-back", "hold", {"speed": 2.0}),
         "no reaction pushed backward at 1 against 2 m/s"),
    Pair("nao-back-crouch", "nao", Fall("push-back", "crouch"), Fall("push-back"),
         "crouching lowers the centre of mass: the torso lands first at 1.3 m/s, the head never touches (no "
         "reaction: head first at 3.2 m/s)"),
    Pair("nao-front-crouch", "nao", Fall("push-front", "crouch"), Fall("push-front"),
         "crouching lowers the head before it lands (2.6 against 3.2 m/s)"),
    Pair("nao-front-hands", "nao", Fall("push-front", "brace"), Fall("push-front"),
         "hands first against head first, the same push: the wrists land at 1.1 m/s and slow the head"),
    Pair("nao-back-hands", "nao", Fall("push-back", "brace"), Fall("push-back"),
         "hands first against head first, the same push: the head never touches"),
    Pair("nao-front-stalled-servos", "nao", Fall("push-front", ARMS_RELEASED), Fall("push-front", ARMS_PRESSED),
         "the same fall and landing, then the servos let go (0.6 s after the last target) rather than press the arms "
         "into the floor at their torque limit until the end: a stalled servo heats and its gears hold more than rated "
         "(2.8 s held over the rating beyond 0.1 s an episode, summed over joints, against 0.7 s)"),
    Pair("h1-left-design", "h1", Fall("push-left"), Fall("push-left", H1_LEFT_DESIGN),
         "the earlier case study's H1 left design swings the arms down onto the floor at 6 m/s and presses a shoulder "
         "yaw on its limit at 7 times its rating while lying; no reaction keeps its valuable parts within their "
         "limits too, with slower impacts and no joint on a limit: the design breaks every constraint more",
         {"push x0.7": "a weaker push than the design was made for: the design sets the torso computer down 0.75 m/s "
                       "over its limit (no reaction 0.41) but its impacts exceed theirs by less (4.6 against 5.5 m/s)",
          "push +20 deg": "a push turned 20 degrees towards the back, another fall than the design was made for: its "
                          "impacts exceed their limit by 3.0 m/s in all, no reaction's by 7.9"}),
]


@pytest.fixture(scope="module")
def robots(tmp_path_factory) -> dict[str, Robot]:
    """The shipped robots and the tests' small two-legged robot (tests/conftest.py), by name."""
    return {"nao": load_robot("nao"), "h1": load_robot("h1"),
            "tiny": load_robot(write_robot(tmp_path_factory.mktemp("tiny") / "tiny"))}


_SEEDS: dict[tuple[str, str], dict] = {}


def _what(robot: Robot, fall: Fall):
    """What `evaluate_named` plays for a fall: a baseline's name, a strategy seed (built once per robot and
    direction) or the fall file's sequence."""
    if isinstance(fall.what, Path):
        return load_sequence(fall.what)
    if fall.what in ("hold", "limp"):
        return fall.what
    key = (robot.name, fall.scenario.removeprefix("push-"))
    if key not in _SEEDS:
        _SEEDS[key] = strategy_seeds(robot, key[1])
    return _SEEDS[key][fall.what]


def _summary(d: DamageReport) -> str:
    """One line of a report's ranking figures: f*, the constraints' violation and its parts, the measures."""
    if d.status != "ok":
        return f"{d.status}: {'; '.join(d.problems)}"
    feas = d.feasibility
    parts = ", ".join(f"{k} {v:.3f}" for k, v in feas.amounts.items() if v)
    measures = ", ".join(f"{k} {v:.4g}" for k, v in d.measures.items() if v is not None)
    return (f"f* {d.objective_unit_free:.4f}, violation {feas.violation:.3f} ({parts or 'feasible'}), first contact "
            f"{d.first_contact} at {d.impact_speed or 0:.2f} m/s; {measures}")


def ranked(robot: Robot, pair: Pair, labels, timestep: float | None = None) -> dict[str, tuple]:
    """Per variant label (of `labels` that both falls' uncertainty sets hold and physics settles): the reports of the
    better and the worse fall, at `timestep` (s) where given."""
    sets = []
    for fall in (pair.better, pair.worse):
        scen = fall.scen() if timestep is None else replace(fall.scen(), timestep=timestep)
        sets.append(dict(uncertainty_set(scen)))
    out = {}
    for label in labels:
        if label in pair.unsettled or label not in sets[0] or label not in sets[1]:
            continue
        out[label] = tuple(evaluate_named(robot, s[label], _what(robot, f)).damage
                           for s, f in zip(sets, (pair.better, pair.worse)))
    return out


def assert_ranked(pair: Pair, reports: dict[str, tuple]) -> None:
    assert reports, f"{pair.name}: no variant to rank"
    wrong = {label: (a, b) for label, (a, b) in reports.items() if compare_falls(a, b) != -1}
    assert not wrong, f"{pair.name} ({pair.why}) ranked wrong in " + "; ".join(
        f"{label}: better {fall_key(a)} [{_summary(a)}] against worse {fall_key(b)} [{_summary(b)}]"
        for label, (a, b) in wrong.items())


@pytest.mark.parametrize("pair", CORPUS, ids=lambda p: p.name)
def test_the_score_ranks_the_pair_as_physics_does(robots, pair):
    assert_ranked(pair, ranked(robots[pair.robot], pair, REQUIRED, FAST_STEP))


@pytest.mark.slow
@pytest.mark.parametrize("pair", CORPUS, ids=lambda p: p.name)
def test_the_score_ranks_the_pair_as_physics_does_over_the_whole_uncertainty_set(robots, pair):
    labels = [lab for lab, _ in uncertainty_set(pair.worse.scen())]
    assert_ranked(pair, ranked(robots[pair.robot], pair, labels))


def test_the_corpus_is_a_dozen_pairs_each_with_its_physics():
    assert len(CORPUS) >= 12 and len({p.name for p in CORPUS}) == len(CORPUS)
    assert all(p.why for p in CORPUS) and all(all(p.unsettled.values()) for p in CORPUS)
    assert H1_LEFT_DESIGN.is_file()  # the case study's design is in the repository


def _raw_peak_floor_force(robot: Robot, scen: Scenario) -> float:
    """N: the largest whole-body floor contact force (sum over links, unfiltered) after the reaction starts."""
    import numpy as np

    from retarget.robots import sensors
    from retarget.robots.mujoco_model import shaped_links

    res = evaluate_named(robot, scen, "hold").result
    cols = np.array([res.sensors[sensors.floor_contact(ln)].start + 1 for ln in shaped_links(robot)])
    F = res.sensordata[:, cols[:, None] + np.arange(3)]
    return float(np.linalg.norm(F, axis=2).sum(axis=1)[res.times >= res.start_time].max())


@pytest.mark.parametrize(("robot_name", "fall"), [("nao", Fall("push-back")), ("h1", Fall("push-front")),
                                                  ("nao", _drop(0.25))])
def test_the_carpet_s_speed_limits_are_the_hard_floor_s_times_their_peak_force_ratio(robots, robot_name, fall):
    """The speed limits scale with the floor (`retarget.damage.feasibility.floor_limit_scale`: 4 on the carpet) as the
    simulated peak floor force of the same fall does: it hits the hard floor 3.5-4.2 times harder."""
    robot = robots[robot_name]
    hard, carpet = (_raw_peak_floor_force(robot, replace(fall.scen(), floor=f)) for f in ("hard", "carpet"))
    report = evaluate_named(robot, replace(fall.scen(), floor="carpet"), "hold").damage
    scale = report.params["speed_limit_scale"]
    assert scale == pytest.approx(4.0)
    assert hard / carpet == pytest.approx(scale, rel=0.15)
    limits = {part.name: part.max_vertical_speed for part in robot.valuable_parts}
    assert all(c.max_vertical_speed == pytest.approx(scale * limits[c.part]) for c in report.valuable_contacts)
