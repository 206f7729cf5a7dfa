"""Constraints on a run's metrics for the searches: ``METRIC<=VALUE`` and ``METRIC>=VALUE``.

Both optimisers (Nelder-Mead, CMA-ES) and NSGA-II use only the order of the values they are given, so a
constrained problem is handed to them as one scalar per evaluation by the feasibility-first rule (Deb 2000,
"An efficient constraint handling method for genetic algorithms", Comput. Methods Appl. Mech. Eng. 186:311):
every feasible gait ranks by its objective ahead of every infeasible one, and the infeasible ones rank by how
far they are from the constraints (:func:`total_violation`: each constraint's violation relative to its bound).
The search is thus led towards the feasible region from outside it, not merely told that a point failed, and
its result satisfies every constraint.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from wormsim.errors import ConfigError
from wormsim.params import Params

METRIC_DOMAINS: dict[str, tuple[float, float]] = {
    "mean_speed": (-math.inf, math.inf),
    "mean_ground_speed": (0.0, math.inf),
    "mean_lateral_speed": (-math.inf, math.inf),
    "distance": (-math.inf, math.inf),
    "cost_of_transport": (-math.inf, math.inf),
    "max_constraint_error": (0.0, math.inf),
    "max_rod_angle": (0.0, math.pi),
    "actuator_work": (-math.inf, math.inf),
    "actuator_positive_work": (0.0, math.inf),
    "peak_joint_torque": (0.0, math.inf),
    "rms_joint_torque": (0.0, math.inf),
    "peak_joint_power": (0.0, math.inf),
    "joint_positive_work": (0.0, math.inf),
    "stick_events": (0.0, math.inf),
    "slip_events": (0.0, math.inf),
    "contact_switches": (0.0, math.inf),
}
"""The metrics a constraint may name (the numeric ones of a batch row), with the range each can take."""

SERVO_TORQUES = ("peak_joint_torque", "rms_joint_torque")
"""Metrics no servo can push past its stall torque (the RMS is at most the peak)."""
SERVO_SLACK = 1e-2
"""The fast step's linearised servo may overshoot its stall torque by a few 1e-4 at a branch switch: a
``>=`` bound above the box's largest stall torque is refused only beyond this relative margin."""

_PATTERN = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<=|>=)\s*(\S+)\s*$")


@dataclass(frozen=True)
class Constraint:
    """``metric <= bound`` (``sense = "<="``) or ``metric >= bound``."""

    metric: str
    sense: str
    bound: float

    @property
    def text(self) -> str:
        """How it is written: ``peak_joint_torque<=40``."""
        return f"{self.metric}{self.sense}{self.bound:g}"

    @property
    def scale(self) -> float:
        """What a violation is measured against: ``|bound|``, or 1 for a bound of 0."""
        return abs(self.bound) if self.bound != 0.0 else 1.0

    def violation(self, value: float | None) -> float:
        """How far ``value`` is outside the constraint, in the metric's unit (0 inside; inf for no value)."""
        if value is None or not math.isfinite(value):
            return math.inf
        excess = value - self.bound if self.sense == "<=" else self.bound - value
        return max(0.0, excess)


def parse_constraint(text: str) -> Constraint:
    """``"METRIC<=VALUE"`` or ``"METRIC>=VALUE"`` as a :class:`Constraint`.

    Raises
    ------
    ConfigError
        Not of that form, an unknown metric, a bound that is not a finite number, or one outside the metric's
        range that no run can meet (``peak_joint_torque<=-1``, ``max_rod_angle>=4``).
    """
    match = _PATTERN.match(text)
    if match is None:
        raise ConfigError(f"--constraint {text!r}: expected METRIC<=VALUE or METRIC>=VALUE")
    metric, sense, raw = match.groups()
    if metric not in METRIC_DOMAINS:
        raise ConfigError(f"--constraint {text!r}: unknown metric {metric!r}; one of {', '.join(METRIC_DOMAINS)}")
    try:
        bound = float(raw)
    except ValueError:
        raise ConfigError(f"--constraint {text!r}: {raw!r} is not a number") from None
    if not math.isfinite(bound):
        raise ConfigError(f"--constraint {text!r}: the bound must be finite")
    lo, hi = METRIC_DOMAINS[metric]
    if (sense == "<=" and bound < lo) or (sense == ">=" and bound > hi):
        where = f">= {lo:g}" if sense == "<=" else f"<= {hi:g}"
        raise ConfigError(f"--constraint {text!r}: no run can meet it ({metric} is always {where})")
    return Constraint(metric, sense, bound)


def parse_constraints(items: Sequence[str]) -> tuple[Constraint, ...]:
    """:func:`parse_constraint` of each; the same constraint twice is refused."""
    out = tuple(parse_constraint(item) for item in items)
    texts = [c.text for c in out]
    for text in texts:
        if texts.count(text) > 1:
            raise ConfigError(f"--constraint {text}: given more than once")
    return out


def largest_stall_torque(base: Params, keys: Sequence[str], upper: Sequence[float]) -> float:
    """The largest stall torque any actuator has in the box (inf when one is unlimited), N m: the servo keys'
    upper bounds where they are varied, the base's values where not (a lateral limit left unset follows the
    vertical one)."""
    updates = {k: u for k, u in zip(keys, upper, strict=True) if k.startswith("joints.torque_limit")}
    joints = base.updated(updates).joints if updates else base.joints
    stall, _ = joints.servo
    stall_lateral, _ = joints.servo_lateral
    return max(stall, stall_lateral)


def check_reachable(
    constraints: Sequence[Constraint], base: Params, keys: Sequence[str], upper: Sequence[float]
) -> None:
    """Refuse a constraint that no point of the box can meet: a peak or RMS torque of at least more than the
    largest stall torque the box's servos have.

    Raises
    ------
    ConfigError
    """
    stall = largest_stall_torque(base, keys, upper)
    for c in constraints:
        if c.metric in SERVO_TORQUES and c.sense == ">=" and c.bound > stall * (1.0 + SERVO_SLACK):
            raise ConfigError(
                f"--constraint {c.text}: no point of the box can meet it (its servos' stall torque is at most "
                f"{stall:g} N m)"
            )


def total_violation(row: Mapping[str, Any], constraints: Sequence[Constraint]) -> float:
    """The sum of the constraints' violations by a batch row, each relative to its bound (:attr:`Constraint.scale`);
    0 when it meets them all, inf when a metric is missing."""
    return sum(c.violation(_number(row.get(c.metric))) / c.scale for c in constraints)


def constraint_record(row: Mapping[str, Any], constraints: Sequence[Constraint]) -> dict[str, dict[str, float | None]]:
    """For an evaluation's log: each constraint's metric value and violation (0 inside, in the metric's unit)."""
    out: dict[str, dict[str, float | None]] = {}
    for c in constraints:
        value = _number(row.get(c.metric))
        violation = c.violation(value)
        out[c.text] = {"value": value, "violation": violation if math.isfinite(violation) else None}
    return out


def _number(value: Any) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None
