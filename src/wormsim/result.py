"""Results of a simulation: time series, derived quantities and metrics."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wormsim.config import config_toml
from wormsim.contact import STATE_NAMES
from wormsim.demands import ActuatorDemands
from wormsim.io import atomic_path
from wormsim.model import WORK_NAMES
from wormsim.params import Params
from wormsim.units import metric_units

if TYPE_CHECKING:
    import xarray as xr

RESULT_FILE = "result.nc"
CONFIG_FILE = "config.toml"


def command_attrs(law: str, angle_name: str) -> dict[str, str]:
    """NetCDF attributes of a wave's commands: rest angles (rad) under the angle law, actuator torques (N m) under
    the torque law."""
    if law == "torque":
        return {"units": "N m", "long_name": angle_name.replace("rest angle", "actuator torque").replace("muscle ", "")}
    return {"units": "rad", "long_name": angle_name}


DEMAND_VARIABLES = {
    "peak_torque": ("N m", "largest |torque| of the {} over the run"),
    "rms_torque": ("N m", "RMS torque of the {} over the run"),
    "peak_power": ("W", "largest |torque x rate| of the {} over the run"),
    "positive_work": ("J", "positive work of the {} over the run"),
}
"""The per-joint demand variables of a saved run (``joint_<name>`` and ``joint_<name>_lateral``)."""


def demand_variables(ds: xr.Dataset, demands: ActuatorDemands, suffix: str, what: str) -> None:
    """Add the per-joint demands to ``ds`` as ``joint_peak_torque{suffix}`` .. ``joint_positive_work{suffix}``."""
    for name, (units, long_name) in DEMAND_VARIABLES.items():
        attrs = {"units": units, "long_name": long_name.format(what)}
        ds[f"joint_{name}{suffix}"] = ("joint", getattr(demands, name), attrs)


@dataclass(frozen=True)
class Metrics:
    """Scalar figures of one run."""

    mean_speed: float
    """Centre-of-mass x displacement over the window, divided by its length, m/s."""
    window_start: float
    """Start of the mean-speed window: the largest whole number of drive periods that fits in
    ``[t_settle, t_end]`` and ends at ``t_end`` (the whole of it if no period fits), s."""
    window_end: float
    """End of the mean-speed window (``t_end``), s."""
    distance: float
    """Centre-of-mass x displacement over the whole run, m."""
    max_constraint_error: float
    """Largest relative rod-length error ``| |r_i| - L_i | / L_i`` over all steps."""
    max_constraint_rate_error: float
    """Largest rod stretching-rate error ``| d|r_i|/dt - L_i' |`` over all steps, m/s."""
    max_rod_angle: float
    """Largest angle of any rod from the +x direction over the run, rad (above pi/2 a rod points
    backwards: the body has folded over or tumbles), taken at every step."""
    actuator_work: float
    """Net work of the actuators over the run, J: under the angle law ``int sum -k (psi - psi0) psi0' dt``, under
    the torque law ``int sum tau_act psi' dt``; integrated with the state."""
    actuator_positive_work: float
    """Work of the actuators counting only each joint's positive power, J (what motors that cannot recover energy
    deliver); integrated with the state."""
    cost_of_transport: float
    """``actuator_work / (total mass * g * |distance|)``."""
    final_kinetic_energy: float
    """Kinetic energy of the body at ``t_end``, J."""
    contact_switches: int
    """Touchdowns plus lift-offs."""
    stick_events: int
    """Transitions of a node into sticking."""
    slip_events: int
    """Transitions of a stuck node into slipping."""
    friction: str
    """The friction law of the run: ``stickslip`` or ``smooth``."""
    integrator: str
    """The integrator of the run: ``fast`` or ``reference``."""
    dt: float
    """Fixed step the fast integrator used (NaN for the reference integrator), s."""
    speed_error_estimate: float
    """Step-doubling estimate of the mean speed's error (fast integrator with ``solver.check``), m/s."""
    wall_time_s: float
    """Wall time of the integration alone (no post-processing, no loading or compiling of machine code), s: the
    same for the first run in a process as for the next."""
    n_steps: int
    """Accepted steps of the finest run."""
    n_rhs: int
    """Right-hand-side evaluations (reference) or linear solves, all runs of the check included (fast)."""
    mean_ground_speed: float = 0.0
    """Centre-of-mass displacement in the ground plane, ``|(dx, dy)|``, over the window divided by its length,
    m/s (``|mean_speed|`` for a planar run)."""
    mean_lateral_speed: float = 0.0
    """Centre-of-mass y displacement over the window divided by its length, m/s (0 for a planar run)."""
    peak_joint_torque: float = 0.0
    """Largest ``|tau|`` any actuator delivers over the run, N m (:mod:`wormsim.demands`)."""
    rms_joint_torque: float = 0.0
    """Largest RMS torque of an actuator over the run, N m."""
    peak_joint_power: float = 0.0
    """Largest ``|tau psi'|`` of any actuator over the run, W."""
    joint_positive_work: float = 0.0
    """Largest positive work ``int max(tau psi', 0) dt`` of an actuator over the run, J."""
    load_time_s: float = 0.0
    """Wall time numba spent loading the run's compiled functions from its cache, or compiling them, s: a fraction
    of a second on the first run of each path in a process (tens of seconds where that path compiles), 0 on the
    next (:func:`wormsim.compilation.loading_time`).  Apart from :attr:`wall_time_s`."""

    def to_dict(self) -> dict[str, Any]:
        """The metrics as a ``{name: value}`` dict (the JSON of ``wormsim simulate --json``)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class LateralSeries:
    """Time series of a spatial run beyond the planar ones (``T`` samples, ``N`` nodes)."""

    y: np.ndarray
    """shape (T, N), node y, m"""
    vy: np.ndarray
    """shape (T, N), m/s"""
    friction_force_y: np.ndarray
    """shape (T, N), friction along y, N (``friction_force`` is its x component)"""
    psi_lateral: np.ndarray
    """shape (T, N-2), lateral bending angles, rad"""
    psi0_lateral: np.ndarray
    """shape (T, N-2), lateral rest angles, rad (under the torque law: the lateral actuator torques, N m)"""
    actuator_torque_lateral: np.ndarray
    """shape (T, N-2), the torques the lateral bending's actuators deliver, N m"""
    psi_rate_lateral: np.ndarray
    """shape (T, N-2), lateral angle rates, rad/s"""
    demands: ActuatorDemands | None = None
    """What each lateral actuator must deliver over the run (:mod:`wormsim.demands`), shapes (N-2,)."""

    @property
    def actuator_power_lateral(self) -> np.ndarray:
        """shape (T, N-2), the lateral actuators' output power ``tau psi'``, W"""
        return self.actuator_torque_lateral * self.psi_rate_lateral


@dataclass(frozen=True)
class Result:
    """Time series of one run (``T`` samples, ``N`` nodes) and its :class:`Metrics`.

    Arrays are indexed ``[time, ...]``.  Contact state codes are 0 air,
    1 slip, 2 stick.  In the saved Dataset (:meth:`to_xarray`, :meth:`save`) every variable has a
    ``units`` attribute, and the attribute ``metric_units_json`` maps each metric to its unit
    (:data:`wormsim.units.METRIC_UNITS`: SI, angles in rad, ``"1"`` for pure numbers).
    """

    params: Params
    t: np.ndarray
    """shape (T,), s"""
    q: np.ndarray
    """shape (T, 2N): ``[x_1..x_N, z_1..z_N]``, m"""
    qd: np.ndarray
    """shape (T, 2N), m/s"""
    state: np.ndarray
    """shape (T, N), int8 contact state"""
    normal_force: np.ndarray
    """shape (T, N), N"""
    friction_force: np.ndarray
    """shape (T, N), N"""
    psi: np.ndarray
    """shape (T, N-2) joint angles, rad"""
    psi_rate: np.ndarray
    """shape (T, N-2) joint angle rates, rad/s"""
    psi0: np.ndarray
    """shape (T, N-2) muscle rest angles, rad (under ``drive.law = "torque"``: the actuator torques, N m)"""
    multipliers: np.ndarray
    """shape (T, N-1) rod multipliers lambda, N/m"""
    actuator_torque: np.ndarray
    """shape (T, N-2): the torque each joint's actuator delivers along ``+psi`` (its servo's, with the limits
    ``joints.torque_limit``, ``speed_limit``): ``-(k (psi - psi0) + b psi')`` under the angle law (the whole
    spring-damper is the servo), ``tau_act`` under the torque law; N m"""
    kinetic_energy: np.ndarray
    gravitational_energy: np.ndarray
    spring_energy: np.ndarray
    ground_energy: np.ndarray
    """Elastic energy ``k_g z^2 / 2`` of the ground springs in contact, J"""
    work: np.ndarray
    """shape (T, 4): work so far of actuators, joint damping, ground normal forces, friction, J"""
    metrics: Metrics
    lateral: LateralSeries | None = None
    """The spatial model's series out of the x-z plane (None for a planar run: all zero)."""
    demands: ActuatorDemands | None = None
    """What each joint's (vertical) actuator must deliver over the run, taken by the integrator at every step
    (:mod:`wormsim.demands`), shapes (N-2,); the lateral actuators' in ``lateral.demands``."""

    @property
    def actuator_power(self) -> np.ndarray:
        """shape (T, N-2), each joint actuator's output power ``tau psi'`` at the samples, W"""
        return self.actuator_torque * self.psi_rate

    @property
    def n_nodes(self) -> int:
        """Number of nodes ``N``."""
        return self.q.shape[1] // 2

    @property
    def x(self) -> np.ndarray:
        """Node x positions, shape (T, N), m."""
        return self.q[:, : self.n_nodes]

    @property
    def z(self) -> np.ndarray:
        """Node z positions (height), shape (T, N), m."""
        return self.q[:, self.n_nodes :]

    @property
    def com_x(self) -> np.ndarray:
        """Centre-of-mass x, shape (T,)."""
        m = np.asarray(self.params.body.masses())
        return self.x @ m / m.sum()

    def to_xarray(self) -> xr.Dataset:  # xarray imported here: a metrics-only run does not need it
        """A self-describing :class:`xarray.Dataset` of the whole run.

        Attributes of the Dataset: ``config_toml`` (the complete config), ``metrics_json`` (every
        metric), each numeric or string metric by its name, and ``metric_units_json``, a JSON object
        ``{metric: unit}`` (:data:`wormsim.units.METRIC_UNITS`; e.g. ``"max_rod_angle": "rad"``).
        """
        n = self.n_nodes
        node = np.arange(1, n + 1)
        metrics = self.metrics.to_dict()
        import xarray as xr

        ds = xr.Dataset(
            {
                "x": (("time", "node"), self.x, {"units": "m", "long_name": "horizontal position"}),
                "z": (("time", "node"), self.z, {"units": "m", "long_name": "vertical position"}),
                "vx": (("time", "node"), self.qd[:, :n], {"units": "m/s"}),
                "vz": (("time", "node"), self.qd[:, n:], {"units": "m/s"}),
                "contact_state": (
                    ("time", "node"),
                    self.state,
                    {"units": "1", "flag_values": [0, 1, 2], "flag_meanings": " ".join(STATE_NAMES)},
                ),
                "normal_force": (("time", "node"), self.normal_force, {"units": "N"}),
                "friction_force": (("time", "node"), self.friction_force, {"units": "N"}),
                "psi": (("time", "joint"), self.psi, {"units": "rad", "long_name": "joint angle"}),
                "psi_rate": (("time", "joint"), self.psi_rate, {"units": "rad/s", "long_name": "joint angle rate"}),
                "psi0": (("time", "joint"), self.psi0, command_attrs(self.params.drive.law, "muscle rest angle")),
                "actuator_torque": (
                    ("time", "joint"),
                    self.actuator_torque,
                    {"units": "N m", "long_name": "torque the joint's actuator delivers"},
                ),
                "actuator_power": (
                    ("time", "joint"),
                    self.actuator_power,
                    {"units": "W", "long_name": "output power of the joint's actuator"},
                ),
                "multiplier": (
                    ("time", "rod"),
                    self.multipliers,
                    {"units": "N/m", "long_name": "Lagrange multiplier"},
                ),
                "kinetic_energy": ("time", self.kinetic_energy, {"units": "J"}),
                "gravitational_energy": ("time", self.gravitational_energy, {"units": "J"}),
                "spring_energy": ("time", self.spring_energy, {"units": "J"}),
                "ground_energy": ("time", self.ground_energy, {"units": "J"}),
                "work": (("time", "force"), self.work, {"units": "J", "long_name": "work done so far"}),
                "com_x": ("time", self.com_x, {"units": "m", "long_name": "centre of mass x"}),
            },
            coords={
                "time": ("time", self.t, {"units": "s"}),
                "node": ("node", node),
                "joint": ("joint", node[1:-1], {"long_name": "node index of the joint"}),
                "rod": ("rod", node[:-1]),
                "force": ("force", list(WORK_NAMES)),
            },
            attrs={
                "title": "wormsim simulation",
                "config_toml": config_toml(self.params),
                "metrics_json": json.dumps(metrics),
                "metric_units_json": json.dumps(metric_units(metrics)),
                **{k: v for k, v in metrics.items() if isinstance(v, (int, float, str))},
            },
        )
        lat = self.lateral
        if lat is not None:  # a spatial run: the series out of the x-z plane
            m = np.asarray(self.params.body.masses())
            ds["y"] = (("time", "node"), lat.y, {"units": "m", "long_name": "lateral position"})
            ds["vy"] = (("time", "node"), lat.vy, {"units": "m/s"})
            ds["friction_force_y"] = (("time", "node"), lat.friction_force_y, {"units": "N"})
            ds["psi_lateral"] = (("time", "joint"), lat.psi_lateral, {"units": "rad", "long_name": "lateral angle"})
            ds["psi0_lateral"] = (
                ("time", "joint"),
                lat.psi0_lateral,
                command_attrs(self.params.lateral_law, "lateral rest angle"),
            )
            ds["psi_rate_lateral"] = (
                ("time", "joint"),
                lat.psi_rate_lateral,
                {"units": "rad/s", "long_name": "lateral angle rate"},
            )
            ds["actuator_torque_lateral"] = (
                ("time", "joint"),
                lat.actuator_torque_lateral,
                {"units": "N m", "long_name": "torque the lateral actuator delivers"},
            )
            ds["actuator_power_lateral"] = (
                ("time", "joint"),
                lat.actuator_power_lateral,
                {"units": "W", "long_name": "output power of the lateral actuator"},
            )
            ds["com_y"] = ("time", lat.y @ m / m.sum(), {"units": "m", "long_name": "centre of mass y"})
            if lat.demands is not None:
                demand_variables(ds, lat.demands, "_lateral", "lateral actuator")
        if self.demands is not None:
            demand_variables(ds, self.demands, "", "joint's actuator")
        return ds

    def save(self, directory: str | PathLike[str]) -> tuple[Path, Path]:
        """Write ``result.nc`` (NetCDF) and ``config.toml`` into ``directory``, atomically.

        Both files are written under temporary names first and renamed only
        when both are complete.  ``result.nc`` is :meth:`to_xarray` (metric units in its attribute
        ``metric_units_json``); existing files of those names are replaced.
        """
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        nc_path, toml_path = directory / RESULT_FILE, directory / CONFIG_FILE
        ds = self.to_xarray()
        with atomic_path(nc_path) as tmp_nc, atomic_path(toml_path) as tmp_toml:
            ds.to_netcdf(tmp_nc, engine="netcdf4")
            tmp_toml.write_text(config_toml(self.params), encoding="utf-8")
        return nc_path, toml_path
