"""The damage of one fall, as a typed report."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from retarget.robots.model import LOADS


@dataclass
class Impact:
    time: float  # s
    link: str
    speed: float  # m/s of the contact point just before contact
    vertical_speed: float  # m/s, downward positive


@dataclass
class DamageReport:
    """The damage of one fall. impulses (n, 4) N s / N m s in `joints` order."""

    robot: str
    status: str
    joints: tuple[str, ...]
    impulses: np.ndarray
    impacts: list[Impact]
    first_contact: str | None
    impact_speed: float | None
    valuable_contacts: list[dict]
    violations: list[str]
    objective: float | None
    objective_joints: tuple[str, ...]
    params: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)  # time series for plots (first contact point, energies)
    # per valuable part: the lowest height its shapes reach over the fall (m); about 0 when it touches
    clearance: dict = field(default_factory=dict)

    @property
    def worst_joint(self) -> dict[str, str]:
        """Per load: the joint with the largest impulse."""
        return {k: self.joints[int(np.argmax(self.impulses[:, i]))] for i, k in enumerate(LOADS)}

    def as_dict(self, with_series: bool = False) -> dict:
        d = asdict(self)
        d["impulses"] = {j: dict(zip(LOADS, map(float, row))) for j, row in zip(self.joints, self.impulses)}
        d["worst_joint"] = self.worst_joint
        if not with_series:
            d.pop("series")
        return d
