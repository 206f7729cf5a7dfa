"""Units of the metrics, one per quantity: SI, angles in radians, ``"1"`` for pure numbers and counts.

:data:`METRIC_UNITS` is the one table used by the JSON of ``wormsim simulate --json`` (its ``units``
object), the attributes of a saved run (``Result.save``) and the variables of a scan store.  Data
(JSON, NetCDF, scan stores) spell units in SI as space-separated symbols with a slash, e.g. ``m/s``,
``N m/rad``, and ``"1"`` for a pure number or a count; so do the config's keys (``wormsim config``'s
comments, a scan store's coordinates, a report's table), where a name or a switch has no unit.  Degrees
appear only in human text, marked ``deg``.
"""

from __future__ import annotations

from collections.abc import Iterable

METRIC_UNITS: dict[str, str] = {
    "mean_speed": "m/s",
    "mean_ground_speed": "m/s",
    "mean_lateral_speed": "m/s",
    "window_start": "s",
    "window_end": "s",
    "distance": "m",
    "max_constraint_error": "1",
    "max_constraint_rate_error": "m/s",
    "max_rod_angle": "rad",
    "actuator_work": "J",
    "actuator_positive_work": "J",
    "cost_of_transport": "1",
    "peak_joint_torque": "N m",
    "rms_joint_torque": "N m",
    "peak_joint_power": "W",
    "joint_positive_work": "J",
    "final_kinetic_energy": "J",
    "contact_switches": "1",
    "stick_events": "1",
    "slip_events": "1",
    "dt": "s",
    "speed_error_estimate": "m/s",
    "wall_time_s": "s",
    "load_time_s": "s",
    "n_steps": "1",
    "n_rhs": "1",
}
"""Metric name (a field of :class:`wormsim.result.Metrics`, or a scan store variable) -> its unit."""

NON_NUMERIC_METRICS = frozenset({"friction", "integrator"})
"""Fields of :class:`wormsim.result.Metrics` that are names, not quantities: they have no unit."""


def metric_units(names: Iterable[str]) -> dict[str, str]:
    """``{name: unit}`` for those of ``names`` that have a unit, in their order."""
    return {name: METRIC_UNITS[name] for name in names if name in METRIC_UNITS}
