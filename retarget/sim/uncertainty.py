"""The model's uncertainty, as a set of scenario variants: one fall re-simulated over it gives a spread of damage, not
a point (one rollout of a chaotic fall is not a measurement).

The set around a nominal scenario varies, one at a time: the push's strength (±30 %) and direction (±20°), the
floor's friction (0.5 and 1.0), the floor type (the other one), the robot's passive joint damping (±50 %), the time
step (halved), and the standing posture (two seeded random offsets of 0.01 rad per joint). `sample` is a smaller,
fixed subset for the optimizer, which scores every candidate on it.
"""

from __future__ import annotations

from dataclasses import replace

from retarget.robots.mujoco_model import FLOORS
from retarget.sim.scenarios import Scenario

PUSH_SCALES = (0.7, 1.3)
PUSH_ANGLES_DEG = (-20.0, 20.0)
FRICTIONS = (0.5, 1.0)
DAMPING_SCALES = (0.5, 1.5)
PERTURBATION_RAD = 0.01
PERTURBATION_SEEDS = (1, 2)


def uncertainty_set(scen: Scenario) -> list[tuple[str, Scenario]]:
    """(label, scenario) for the nominal scenario and each of its variants (module doc); an intentional fall has
    no push to vary."""
    out = [("nominal", scen)]
    if scen.push is not None:
        out += [(f"push x{s:g}", replace(scen, push=replace(scen.push, speed=scen.push.speed * s)))
                for s in PUSH_SCALES]
        out += [(f"push {a:+g} deg", replace(scen, push=replace(scen.push, angle_deg=scen.push.angle_deg + a)))
                for a in PUSH_ANGLES_DEG]
    out += [(f"friction {f:g}", replace(scen, friction=f)) for f in FRICTIONS]
    out += [(f"floor {fl}", replace(scen, floor=fl, friction=None)) for fl in FLOORS if fl != scen.floor]
    out += [(f"damping x{d:g}", replace(scen, damping_scale=scen.damping_scale * d)) for d in DAMPING_SCALES]
    out.append(("time step / 2", replace(scen, timestep=scen.timestep / 2)))
    out += [(f"start +{PERTURBATION_RAD:g} rad #{k}", replace(scen, perturbation=PERTURBATION_RAD, seed=k))
            for k in PERTURBATION_SEEDS]
    return out


def sample(scen: Scenario) -> list[tuple[str, Scenario]]:
    """A fixed subset of the set for scoring design candidates: the nominal scenario, the weaker and the stronger
    push, and the lower friction (the variants that moved the damage most in the audit)."""
    full = dict(uncertainty_set(scen))
    keys = ["nominal", *(f"push x{s:g}" for s in PUSH_SCALES if scen.push is not None), "friction 0.5"]
    return [(k, full[k]) for k in keys if k in full]
