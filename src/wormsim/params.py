"""Parameters of a simulation: one frozen dataclass per config table.

The defaults are the reference scenario: Table 1 of the paper, completed by
our documented assumptions (see the README).  Every value is checked when the
object is made, so a :class:`Params` is always usable.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from wormsim.choices import DRIVE_LAW_NAMES, FRICTION_MODELS, INTEGRATORS, METHODS
from wormsim.errors import ConfigError
from wormsim.tables import Table, check_table, read_table, spline_tail, table_joints


def _spec(
    default: Any,
    rule: str,
    check: Callable[[Any], bool],
    kind: str = "float",
    choices: tuple[str, ...] = (),
    *,
    unit: str,
    follows: str = "",
) -> Any:
    """A config key: its default, its rule (text and check), its kind of value and its unit.

    ``unit`` is SI, space-separated with a slash (``"N m/rad"``, ``"1/s"``); ``"1"`` for a pure number (as
    in :data:`wormsim.units.METRIC_UNITS`), ``""`` for a name, a switch or a table (they have no unit).  It is
    metadata only (``wormsim config`` prints it).  A key with ``follows`` (a sentence such as
    ``"equal to joints.k"``) may be left unset (``None``, absent from TOML): its value then follows other keys
    (see the ``resolved`` properties).
    """
    meta = {"rule": rule, "check": check, "kind": kind, "choices": choices, "unit": unit, "follows": follows}
    return field(default=default, metadata=meta)


def _positive(x: float) -> bool:
    return x > 0


def _nonnegative(x: float) -> bool:
    return x >= 0


def _any(x: Any) -> bool:
    return True


class _Section:
    """Checks and normalises every field of a config table when it is made."""

    TABLE = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = _coerce(self.TABLE, f.name, getattr(self, f.name), f.metadata)
            object.__setattr__(self, f.name, value)


def _harmonic() -> Any:
    """A Fourier coefficient of a wave's shape (:class:`_Waveform`), 0 by default."""
    return _spec(0.0, "must be a finite number", _any, unit="rad")


def _table() -> Any:
    """A per-joint command table of one period (:mod:`wormsim.tables`), unset by default (the wave)."""
    return _spec(
        None,
        "must be a CSV file or a list of rows [phase, command per joint]",
        _any,
        kind="table",
        unit="",
        follows="no table: the travelling wave",
    )


class _Waveform:
    """The periodic shape of a travelling wave: ``w(phi) = A sin phi + sum_h (sin<h> sin h phi + cos<h> cos h phi)``
    for ``h = 1..4`` (``sin1`` is ``A``), ``phi = omega t + theta i (+ phase)``, the coefficients ``cos1``, ``sin2``,
    ``cos2`` .. ``cos4`` in the wave's unit (rad, or N m under the torque law); all 0: the paper's sine."""

    cos1: float
    sin2: float
    cos2: float
    sin3: float
    cos3: float
    sin4: float
    cos4: float

    table: Table | None

    @property
    def harmonics(self) -> tuple[float, ...]:
        """The Fourier coefficients beyond ``A``, in the order of :data:`wormsim.forces.HARMONIC_KEYS`."""
        return (self.cos1, self.sin2, self.cos2, self.sin3, self.cos3, self.sin4, self.cos4)

    @property
    def shaped(self) -> bool:
        """Whether the wave has a shape beyond its sine: a harmonic, or a table in its place."""
        return bool(self.table) or any(h != 0.0 for h in self.harmonics)

    def shape_array(self) -> np.ndarray:
        """The wave's shape as the compiled laws take it: the harmonics, then the table's splines if any
        (:func:`wormsim.tables.spline_tail`)."""
        return np.concatenate([np.array(self.harmonics, dtype=float), spline_tail(self.table)])


@dataclass(frozen=True)
class Body(_Section):
    """``[body]``: the chain of point masses and rods."""

    TABLE = "body"

    N: int = _spec(20, "must be an integer >= 2", lambda n: n >= 2, kind="int", unit="1")
    """Number of point masses (nodes) ``N``; the chain has ``N - 1`` rods and ``N - 2`` joints."""
    m: float | tuple[float, ...] = _spec(
        2.0, "must be > 0 (a number, or a list of N numbers)", _positive, kind="mass", unit="kg"
    )
    """Mass of each node ``m``, kg (Table 1: 2 kg), or a list of ``N`` masses from tail to head."""
    L: float = _spec(0.1, "must be > 0", _positive, unit="m")
    """Rest length of each rod ``L``, m (not given by the paper; 0.1 m assumed)."""
    peristalsis_amplitude: float = _spec(0.0, "must be in [0, 1)", lambda e: 0 <= e < 1, unit="1")
    """Relative amplitude eps of the rod-length wave ``L_i(t) = L (1 + eps sin(Omega t + kappa i))``."""
    peristalsis_omega: float = _spec(0.0, "must be a finite number", _any, unit="rad/s")
    """Angular frequency Omega of the rod-length wave, rad/s."""
    peristalsis_phase: float = _spec(0.0, "must be a finite number", _any, unit="rad")
    """Phase shift kappa per rod of the rod-length wave, rad."""
    heading: float = _spec(0.0, "must be a finite number", _any, unit="rad")
    """Start heading: the straight start lies along (cos, sin, 0), rad from +x towards +y."""
    radius: float = _spec(0.0, "must be >= 0", _nonnegative, unit="m")
    """Radius of the rods' capsules (:mod:`wormsim.selfcontact`): rods that share no node may not come closer
    than twice it; 0: the paper's point chain, which passes through itself."""
    contact_stiffness: float | None = _spec(None, "must be > 0", _positive, unit="N/m", follows="equal to ground.k_g")
    """Stiffness of the capsules' Kelvin-Voigt self-contact; unset: the ground's ``k_g``."""
    contact_damping: float | None = _spec(
        None, "must be >= 0", _nonnegative, unit="N s/m", follows="equal to ground.b_g"
    )
    """Damping of the self-contact; unset: the ground's ``b_g``."""

    def masses(self) -> tuple[float, ...]:
        """Mass of each node, kg."""
        if isinstance(self.m, tuple):
            return self.m
        return (float(self.m),) * self.N

    @property
    def total_mass(self) -> float:
        """Mass of the whole body, kg."""
        return float(sum(self.masses()))

    def contact_law(self, ground: Ground) -> tuple[float, float, float]:
        """The self-contact's ``(radius, stiffness, damping)`` as the kernels take them (unset: the ground's)."""
        stiffness = ground.k_g if self.contact_stiffness is None else self.contact_stiffness
        damping = ground.b_g if self.contact_damping is None else self.contact_damping
        return self.radius, stiffness, damping


@dataclass(frozen=True)
class Joints(_Section):
    """``[joints]``: torsional spring-dampers at the interior nodes (eq. 11)."""

    TABLE = "joints"

    k: float = _spec(500.0, "must be >= 0", _nonnegative, unit="N m/rad")
    """Torsional stiffness ``k`` of the vertical bending springs (eqs. 5, 11), N m/rad."""
    b: float = _spec(50.0, "must be >= 0", _nonnegative, unit="N m s/rad")
    """Torsional damping ``b`` of the vertical bending (eqs. 5, 11), N m s/rad."""
    k_lateral: float | None = _spec(None, "must be >= 0", _nonnegative, unit="N m/rad", follows="equal to joints.k")
    """Stiffness of the lateral bending springs; unset: equal to ``k``."""
    b_lateral: float | None = _spec(None, "must be >= 0", _nonnegative, unit="N m s/rad", follows="equal to joints.b")
    """Damping of the lateral bending; unset: equal to ``b``."""

    torque_limit: float | None = _spec(None, "must be > 0", _positive, unit="N m", follows="no limit")
    """Stall torque ``T_s`` of the joints' servos (vertical bending); unset: no limit.  The torque a servo can
    deliver falls linearly with the joint's rate along its direction (a DC motor's line, down to 0 at the
    no-load speed) and is ``T_s`` against it (:func:`wormsim.forces.servo_torque`)."""
    speed_limit: float | None = _spec(None, "must be > 0", _positive, unit="rad/s", follows="no limit")
    """No-load speed ``omega_0`` of the servos; unset: the servo delivers ``T_s`` at any speed."""
    torque_limit_lateral: float | None = _spec(
        None, "must be > 0", _positive, unit="N m", follows="equal to joints.torque_limit"
    )
    """Stall torque of the lateral bending's servos; unset: that of the vertical ones."""
    speed_limit_lateral: float | None = _spec(
        None, "must be > 0", _positive, unit="rad/s", follows="equal to joints.speed_limit"
    )
    """No-load speed of the lateral bending's servos; unset: that of the vertical ones."""

    @property
    def servo(self) -> tuple[float, float]:
        """The vertical servos' ``(stall torque, 1 / no-load speed)`` as the kernels take them: ``(inf, 0)``
        without limits."""
        return _servo(self.torque_limit, self.speed_limit)

    @property
    def servo_lateral(self) -> tuple[float, float]:
        """The lateral servos' ``(stall torque, 1 / no-load speed)``."""
        stall = self.torque_limit if self.torque_limit_lateral is None else self.torque_limit_lateral
        speed = self.speed_limit if self.speed_limit_lateral is None else self.speed_limit_lateral
        return _servo(stall, speed)

    @property
    def stiffness_lateral(self) -> float:
        """Stiffness of the lateral bending springs, N m/rad: ``k_lateral``, or ``k`` when unset."""
        return self.k if self.k_lateral is None else self.k_lateral

    @property
    def damping_lateral(self) -> float:
        """Damping of the lateral bending, N m s/rad: ``b_lateral``, or ``b`` when unset."""
        return self.b if self.b_lateral is None else self.b_lateral


def _servo(stall: float | None, speed: float | None) -> tuple[float, float]:
    return (math.inf if stall is None else stall), (0.0 if speed is None else 1.0 / speed)


@dataclass(frozen=True)
class Drive(_Section, _Waveform):
    """``[drive]``: the travelling-wave rest angles of the muscles (eqs. 12, 19)."""

    TABLE = "drive"

    A: float = _spec(1.3, "must be a finite number", _any, unit="rad")
    """Amplitude ``A`` of the rest-angle wave ``psi0_i = A sin(omega t + theta i) + c`` (eq. 12), rad."""
    omega: float = _spec(2.0, "must be >= 0", _nonnegative, unit="rad/s")
    """Angular frequency ``omega`` of the wave, rad/s; the lateral wave shares it."""
    theta: float = _spec(5.25, "must be a finite number", _any, unit="rad")
    """Phase shift ``theta`` (the paper's vartheta) from joint to joint, rad; ``i`` is the 1-based node index."""
    c: float = _spec(0.0, "must be a finite number", _any, unit="rad")
    """Constant ``c`` added to the rest angles (eq. 12), rad."""
    soft_start: float = _spec(1.0, "must be >= 0 (0 switches the soft start off)", _nonnegative, unit="1/s")
    """Rate ``a`` of the soft start ``1 - exp(-a t)``, 1/s."""
    law: str = _spec(
        "angle", "must be one of " + ", ".join(DRIVE_LAW_NAMES), _any, kind="str", choices=DRIVE_LAW_NAMES, unit=""
    )
    """``angle``: the wave is the springs' rest angle, ``tau = k (psi - psi0) + b psi'`` (eq. 12, the paper's);
    ``torque``: the wave is an actuator torque on a passive joint, ``tau = k psi + b psi' - tau_act``."""
    torque: float = _spec(0.0, "must be a finite number", _any, unit="N m")
    """Amplitude ``T`` of the actuator torque ``tau_act = (T sin(omega t + theta i) + T_c)(1 - e^{-a t})`` (torque
    law only; the angle law reads ``A`` and ``c``)."""
    torque_offset: float = _spec(0.0, "must be a finite number", _any, unit="N m")
    """Offset ``T_c`` of the actuator torque (torque law only)."""
    cos1: float = _harmonic()
    sin2: float = _harmonic()
    cos2: float = _harmonic()
    sin3: float = _harmonic()
    cos3: float = _harmonic()
    sin4: float = _harmonic()
    cos4: float = _harmonic()
    table: Table | None = _table()
    """One period of each joint's command (rest angle, or torque under the torque law) from a CSV file, in place of
    the wave (:mod:`wormsim.tables`): rows ``phase, command_2 .. command_{N-1}``, the phase from 0 to 1 over
    ``2 pi / omega``."""

    @property
    def wave_amplitude(self) -> float:
        """The wave's amplitude under its law: ``A`` (rad) or ``torque`` (N m)."""
        return self.torque if self.law == "torque" else self.A

    @property
    def wave_offset(self) -> float:
        """The wave's offset under its law: ``c`` (rad) or ``torque_offset`` (N m)."""
        return self.torque_offset if self.law == "torque" else self.c


@dataclass(frozen=True)
class DriveLateral(_Section, _Waveform):
    """``[drive_lateral]``: the lateral travelling wave, ``(A sin(omega t + theta i + phase) + c)(1 - e^{-a t})``.

    It shares ``omega`` and the soft start ``a`` with ``[drive]``; ``i`` is the 1-based node index of the joint.
    All zero by default: no lateral drive, a planar worm.
    """

    TABLE = "drive_lateral"

    A: float = _spec(0.0, "must be a finite number", _any, unit="rad")
    """Amplitude of the lateral rest-angle wave, rad."""
    theta: float = _spec(0.0, "must be a finite number", _any, unit="rad")
    """Phase shift of the lateral wave from joint to joint, rad."""
    c: float = _spec(0.0, "must be a finite number", _any, unit="rad")
    """Constant added to the lateral rest angles, rad."""
    phase: float = _spec(0.0, "must be a finite number", _any, unit="rad")
    """Phase of the lateral wave ahead of the vertical one, rad."""
    law: str | None = _spec(
        None,
        "must be one of " + ", ".join(DRIVE_LAW_NAMES),
        _any,
        kind="str",
        choices=DRIVE_LAW_NAMES,
        unit="",
        follows="equal to drive.law",
    )
    """The lateral wave's law (as ``drive.law``); unset: that of ``[drive]``."""
    torque: float = _spec(0.0, "must be a finite number", _any, unit="N m")
    """Amplitude of the lateral actuator torque (torque law only)."""
    torque_offset: float = _spec(0.0, "must be a finite number", _any, unit="N m")
    """Offset of the lateral actuator torque (torque law only)."""
    cos1: float = _harmonic()
    sin2: float = _harmonic()
    cos2: float = _harmonic()
    sin3: float = _harmonic()
    cos3: float = _harmonic()
    sin4: float = _harmonic()
    cos4: float = _harmonic()
    table: Table | None = _table()
    """One period of each joint's command (rest angle, or torque under the torque law) from a CSV file, in place of
    the wave (:mod:`wormsim.tables`): rows ``phase, command_2 .. command_{N-1}``, the phase from 0 to 1 over
    ``2 pi / omega``."""


@dataclass(frozen=True)
class Ground(_Section):
    """``[ground]``: Kelvin-Voigt contact (eq. 13) and friction."""

    TABLE = "ground"

    k_g: float = _spec(1e5, "must be > 0", _positive, unit="N/m")
    """Stiffness ``k_g`` of the Kelvin-Voigt ground (eq. 13), N/m."""
    b_g: float = _spec(1e3, "must be >= 0", _nonnegative, unit="N s/m")
    """Damping ``b_g`` of the Kelvin-Voigt ground (eq. 13), N s/m."""
    mu: float = _spec(0.5, "must be >= 0", _nonnegative, unit="1")
    """Kinetic friction coefficient (forward: along the body's tangent towards the head)."""
    mu0: float = _spec(0.6, "must be >= 0", _nonnegative, unit="1")
    """Static friction coefficient (forward)."""
    mu_backward: float | None = _spec(None, "must be >= 0", _nonnegative, unit="1", follows="equal to ground.mu")
    """Kinetic coefficient for sliding backwards (towards the tail); unset: equal to ``mu``."""
    mu_lateral: float | None = _spec(None, "must be >= 0", _nonnegative, unit="1", follows="equal to ground.mu")
    """Kinetic coefficient for sliding across the body; unset: equal to ``mu``."""
    mu0_backward: float | None = _spec(
        None, "must be >= 0", _nonnegative, unit="1", follows="mu_backward times mu0 / mu"
    )
    """Static coefficient backwards; unset: ``mu_backward`` times the forward ratio ``mu0 / mu``."""
    mu0_lateral: float | None = _spec(None, "must be >= 0", _nonnegative, unit="1", follows="mu_lateral times mu0 / mu")
    """Static coefficient across the body; unset: ``mu_lateral`` times ``mu0 / mu``."""
    v_eps: float = _spec(1e-3, "must be > 0", _positive, unit="m/s")
    """Velocity scale of the smooth friction law ``mu F_n tanh(v / v_eps)``, m/s."""
    friction: str = _spec(
        "stickslip", "must be one of " + ", ".join(FRICTION_MODELS), _any, kind="str", choices=FRICTION_MODELS, unit=""
    )
    """``stickslip``: Coulomb friction with true static sticking; ``smooth``: ``mu F_n tanh(v / v_eps)``."""

    @property
    def kinetic(self) -> tuple[float, float, float]:
        """Kinetic coefficients ``(forward, backward, lateral)``, the unset ones resolved."""
        back = self.mu if self.mu_backward is None else self.mu_backward
        lat = self.mu if self.mu_lateral is None else self.mu_lateral
        return self.mu, back, lat

    @property
    def static(self) -> tuple[float, float, float]:
        """Static coefficients ``(forward, backward, lateral)``, the unset ones resolved."""
        ratio = self.mu0 / self.mu if self.mu > 0 else 1.0
        _, back, lat = self.kinetic
        back0 = back * ratio if self.mu0_backward is None else self.mu0_backward
        lat0 = lat * ratio if self.mu0_lateral is None else self.mu0_lateral
        return self.mu0, back0, lat0

    @property
    def isotropic(self) -> bool:
        """Whether every direction has the same coefficients (the planar model's law)."""
        kin, sta = self.kinetic, self.static
        return kin[0] == kin[1] == kin[2] and sta[0] == sta[1] == sta[2]


@dataclass(frozen=True)
class Solver(_Section):
    """``[solver]``: time integration."""

    TABLE = "solver"

    integrator: str = _spec(
        "fast", "must be one of " + ", ".join(INTEGRATORS), _any, kind="str", choices=INTEGRATORS, unit=""
    )
    """``fast``: the fixed-step linearly implicit integrator; ``reference``: the event-driven stiff one."""
    alpha: float = _spec(10.0, "must be >= 0", _nonnegative, unit="1/s")
    """Baumgarte parameter ``alpha`` (eq. 17) of the reference integrator, 1/s."""
    beta: float = _spec(10.0, "must be >= 0", _nonnegative, unit="1/s")
    """Baumgarte parameter ``beta`` (eq. 17) of the reference integrator, 1/s."""
    rtol: float = _spec(1e-6, "must be in (0, 1)", lambda x: 0 < x < 1, unit="1")
    """Relative tolerance of the reference integrator."""
    atol: float = _spec(1e-9, "must be > 0", _positive, unit="state units")
    """Absolute tolerance of the reference integrator, in the unit of each state component (m, m/s or J)."""
    method: str = _spec("Radau", "must be one of " + ", ".join(METHODS), _any, kind="str", choices=METHODS, unit="")
    """scipy stiff method used by the reference integrator."""
    dt: float = _spec(4e-3, "must be in (0, 0.1]", lambda x: 0 < x <= 0.1, unit="s")
    """Step of the fast integrator, s."""
    order: int = _spec(2, "must be 1 or 2", lambda o: o in (1, 2), kind="int", unit="1")
    """Fast integrator's formula: 2 = BDF2 (an Euler step after each mode change), 1 = implicit Euler."""
    check: bool = _spec(True, "must be true or false", _any, kind="bool", unit="")
    """Fast integrator: estimate the mean speed's error by step doubling, and refine the step if needed."""
    check_rtol: float = _spec(0.01, "must be in (0, 1)", lambda x: 0 < x < 1, unit="1")
    """Relative tolerance of that estimate."""
    check_atol: float = _spec(1e-3, "must be > 0", _positive, unit="m/s")
    """Absolute tolerance of that estimate, m/s (the larger of the two applies)."""
    max_refinements: int = _spec(4, "must be an integer in [0, 10]", lambda r: 0 <= r <= 10, kind="int", unit="1")
    """How many times the check may halve the step."""


@dataclass(frozen=True)
class Run(_Section):
    """``[run]``: duration, metrics window and gravity."""

    TABLE = "run"

    t_end: float = _spec(30.0, "must be > 0", _positive, unit="s")
    """Simulated duration, s."""
    t_settle: float | None = _spec(
        None, "must be >= 0", _nonnegative, unit="s", follows="10 s for run.t_end >= 30 s, else run.t_end / 3"
    )
    """Settling time before the mean-speed window starts, s; unset: :attr:`settling_time`'s rule."""
    g: float = _spec(9.81, "must be >= 0", _nonnegative, unit="m/s^2")
    """Gravitational acceleration along -z, m/s^2."""
    output_dt: float = _spec(0.02, "must be > 0", _positive, unit="s")
    """Spacing of the saved time series, s."""

    @property
    def settling_time(self) -> float:
        """The settling time in effect, s: ``t_settle``, or where it is unset :data:`SETTLE_TIME` for runs of
        :data:`SETTLE_RUN` or longer and a third of ``t_end`` below (the reference scenario's 10 s of 30 s, and
        a window over the last two thirds of a shorter run)."""
        if self.t_settle is not None:
            return self.t_settle
        return SETTLE_TIME if self.t_end >= SETTLE_RUN else self.t_end / 3.0


SETTLE_TIME = 10.0
"""``run.t_settle`` when it is unset and ``run.t_end >= SETTLE_RUN``, s."""
SETTLE_RUN = 30.0
"""The shortest ``run.t_end`` whose unset ``run.t_settle`` is :data:`SETTLE_TIME`, s (below: ``t_end / 3``)."""


SECTIONS: dict[str, type] = {
    "body": Body,
    "joints": Joints,
    "drive": Drive,
    "drive_lateral": DriveLateral,
    "ground": Ground,
    "solver": Solver,
    "run": Run,
}


def _coerce(table: str, key: str, value: Any, meta: Mapping[str, Any]) -> Any:
    name = f"{table}.{key}"
    kind = meta["kind"]
    if value is None and meta.get("follows"):
        return None  # unset: follows other keys

    def bad(what: str) -> ConfigError:
        return ConfigError(f"{name} = {value!r}: {what}")

    if kind == "str":
        if not isinstance(value, str):
            raise bad(f"wrong type {type(value).__name__}, expected a string; {meta['rule']}")
        if value not in meta["choices"]:
            raise bad(meta["rule"])
        return value
    if kind == "table":
        if isinstance(value, str):
            return read_table(value, name)
        if isinstance(value, (list, tuple)) and all(isinstance(row, (list, tuple)) for row in value):
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for row in value for v in row):
                raise ConfigError(f"{name}: a table's cells must be numbers")
            return check_table(value, name)
        raise ConfigError(f"{name} = {str(value)[:60]!r}: {meta['rule']}")
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad(f"wrong type {type(value).__name__}, expected true or false")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad(f"wrong type {type(value).__name__}; {meta['rule']}")
        if not meta["check"](value):
            raise bad(meta["rule"])
        return value
    if kind == "mass" and isinstance(value, (list, tuple)):
        return tuple(_number(name, v, meta) for v in value)
    return _number(name, value, meta)


def _plain(value: Any) -> Any:
    """A config value as TOML writes it: tuples (a list of masses, a table's rows) as lists."""
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _number(name: str, value: Any, meta: Mapping[str, Any]) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} = {value!r}: wrong type {type(value).__name__}, expected a number; {meta['rule']}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name} = {value!r}: must be a finite number")
    if not meta["check"](value):
        raise ConfigError(f"{name} = {value!r}: {meta['rule']}")
    return value


def _build_section(table: str, values: Mapping[str, Any]) -> Any:
    cls = SECTIONS[table]
    names = [f.name for f in dataclasses.fields(cls)]
    for key in values:
        if key not in names:
            raise ConfigError(f"unknown key {table}.{key}; known keys of [{table}]: {', '.join(names)}")
    return cls(**values)


@dataclass(frozen=True)
class Params:
    """All parameters of one simulation; the defaults are the reference scenario."""

    body: Body = field(default_factory=Body)
    joints: Joints = field(default_factory=Joints)
    drive: Drive = field(default_factory=Drive)
    drive_lateral: DriveLateral = field(default_factory=DriveLateral)
    ground: Ground = field(default_factory=Ground)
    solver: Solver = field(default_factory=Solver)
    run: Run = field(default_factory=Run)

    def __post_init__(self) -> None:
        for table, cls in SECTIONS.items():
            if not isinstance(getattr(self, table), cls):
                raise ConfigError(f"[{table}] must be a {cls.__name__}")
        if self.ground.mu0 < self.ground.mu:
            raise ConfigError(
                f"ground.mu0 = {self.ground.mu0!r}: must be >= ground.mu = {self.ground.mu!r} "
                "(static friction cannot be below kinetic)"
            )
        names = ("backward", "lateral")
        for name, kinetic, static in zip(names, self.ground.kinetic[1:], self.ground.static[1:], strict=True):
            if static < kinetic:
                raise ConfigError(
                    f"ground.mu0_{name} = {static!r}: must be >= ground.mu_{name} = {kinetic!r} "
                    "(static friction cannot be below kinetic)"
                )
        for table, section, (amplitude, offset) in (
            ("drive", self.drive, (self.drive.wave_amplitude, self.drive.wave_offset)),
            ("drive_lateral", self.drive_lateral, self.lateral_wave),
        ):
            if not section.table:
                continue
            joints = table_joints(section.table)
            if joints != self.body.N - 2:
                raise ConfigError(
                    f"{table}.table: {joints} command columns for {self.body.N - 2} joints (body.N = {self.body.N})"
                )
            if amplitude != 0.0 or offset != 0.0 or any(h != 0.0 for h in section.harmonics):
                raise ConfigError(
                    f"{table}.table replaces the wave: its amplitude, offset and harmonics must be 0 "
                    f"(got {amplitude!r}, {offset!r})"
                )
        j = self.joints
        if j.speed_limit is not None and j.torque_limit is None:
            raise ConfigError(
                f"joints.speed_limit = {j.speed_limit!r}: a no-load speed needs a stall torque, joints.torque_limit"
            )
        if j.speed_limit_lateral is not None and math.isinf(j.servo_lateral[0]):
            raise ConfigError(
                f"joints.speed_limit_lateral = {j.speed_limit_lateral!r}: a no-load speed needs a stall torque, "
                "joints.torque_limit_lateral (or joints.torque_limit)"
            )
        if self.run.t_settle is not None and self.run.t_settle >= self.run.t_end:
            raise ConfigError(f"run.t_settle = {self.run.t_settle!r}: must be < run.t_end = {self.run.t_end!r}")
        if isinstance(self.body.m, tuple) and len(self.body.m) != self.body.N:
            raise ConfigError(f"body.m: a list of masses must have N = {self.body.N} entries, got {len(self.body.m)}")
        for table, section, law in (
            ("drive", self.drive, self.drive.law),
            ("drive_lateral", self.drive_lateral, self.lateral_law),
        ):
            if law == "angle" and (section.torque != 0.0 or section.torque_offset != 0.0):
                key = "torque" if section.torque != 0.0 else "torque_offset"
                raise ConfigError(
                    f"{table}.{key} = {getattr(section, key)!r}: an actuator torque needs {table}.law = 'torque' "
                    f"(under the angle law the wave is {table}.A, {table}.c)"
                )

        lat = self.drive_lateral
        if self.lateral_law == "torque" and (lat.A != 0.0 or lat.c != 0.0):
            key = "A" if lat.A != 0.0 else "c"
            follows = " (it follows drive.law)" if lat.law is None else ""
            raise ConfigError(
                f"drive_lateral.{key} = {getattr(lat, key)!r}: a rest angle is not read under the torque law"
                f"{follows}; give the wave as drive_lateral.torque, torque_offset, or set drive_lateral.law = 'angle'"
            )

    @property
    def lateral_law(self) -> str:
        """The lateral wave's law: ``drive_lateral.law``, unset following ``drive.law``."""
        return self.drive.law if self.drive_lateral.law is None else self.drive_lateral.law

    @property
    def lateral_wave(self) -> tuple[float, float]:
        """The lateral wave's amplitude and offset under its law: ``(A, c)`` (rad) or ``(torque, torque_offset)``
        (N m)."""
        lat = self.drive_lateral
        return (lat.torque, lat.torque_offset) if self.lateral_law == "torque" else (lat.A, lat.c)

    @property
    def bending_driven(self) -> bool:
        """Whether a wave drives the joints' bending: a vertical or lateral amplitude, offset or harmonic."""
        waves = ((self.drive.wave_amplitude, self.drive.wave_offset), self.lateral_wave)
        return any(v != 0.0 for wave in waves for v in wave) or self.drive.shaped or self.drive_lateral.shaped

    @property
    def motion_omega(self) -> float:
        """Angular frequency of the body's periodic motion, rad/s, whose whole periods the mean-speed window spans.

        ``drive.omega`` while only the joints are driven; ``|body.peristalsis_omega|`` while only the rods'
        lengths are (an earthworm's peristalsis).  With both, their common frequency where the two are
        commensurate (``omega / Omega = p / q`` with ``q <= 12``: ``omega / p``), else ``drive.omega``.
        """
        rods = abs(self.body.peristalsis_omega) if self.body.peristalsis_amplitude > 0.0 else 0.0
        if rods == 0.0:
            return self.drive.omega
        if not self.bending_driven:
            return rods
        ratio = Fraction(self.drive.omega / rods).limit_denominator(12)
        if ratio > 0 and math.isclose(float(ratio), self.drive.omega / rods, rel_tol=1e-12):
            return self.drive.omega / ratio.numerator
        return self.drive.omega

    @property
    def is_spatial(self) -> bool:
        """Whether the run needs the spatial model: a lateral drive, a start heading off +x, or friction that
        depends on direction.  Otherwise the worm stays in the x-z plane and the planar model is exact."""
        lateral = self.lateral_wave
        lateral_on = lateral != (0.0, 0.0) or self.drive_lateral.shaped
        return lateral_on or self.body.heading != 0.0 or not self.ground.isotropic

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Params:
        """Build from nested mappings ``{table: {key: value}}``, checking every entry."""
        if not isinstance(data, Mapping):
            raise ConfigError("a config must be a table of tables")
        for table, values in data.items():
            if table not in SECTIONS:
                raise ConfigError(f"unknown table [{table}]; known tables: {', '.join(SECTIONS)}")
            if not isinstance(values, Mapping):
                raise ConfigError(f"[{table}] must be a table, got {type(values).__name__}")
        return cls(**{t: _build_section(t, data.get(t, {})) for t in SECTIONS})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested plain-data form, as written to TOML."""
        out: dict[str, dict[str, Any]] = {}
        for table in SECTIONS:
            section = dataclasses.asdict(getattr(self, table))
            out[table] = {k: _plain(v) for k, v in section.items() if v is not None}
        return out

    def updated(self, updates: Mapping[str, Any]) -> Params:
        """A copy with ``{"table.key": value}`` entries replaced (and re-checked)."""
        data = self.to_dict()
        for dotted, value in updates.items():
            table, _, key = dotted.partition(".")
            if not key:
                raise ConfigError(f"{dotted!r}: expected table.key")
            if table not in SECTIONS:
                raise ConfigError(f"unknown table [{table}] in {dotted!r}; known tables: {', '.join(SECTIONS)}")
            data[table][key] = value
        return Params.from_dict(data)


def key_kind(dotted: str) -> str:
    """The kind of value a config key takes: ``"float"``, ``"int"``, ``"bool"``, ``"str"`` or ``"mass"``.

    Raises
    ------
    ConfigError
        ``dotted`` is not ``table.key`` of a known table and key.
    """
    return str(key_meta(dotted, "kind"))


def key_meta(dotted: str, name: str) -> Any:
    """What a config key's field declares under ``name`` (:func:`_spec`: ``"unit"``, ``"kind"``, ``"follows"``
    (what an unset value takes), ``"rule"``, ...); None where it declares nothing.

    Raises
    ------
    ConfigError
        ``dotted`` is not ``table.key`` of a known table and key.
    """
    table, _, key = dotted.partition(".")
    if not key:
        raise ConfigError(f"{dotted!r}: expected table.key")
    if table not in SECTIONS:
        raise ConfigError(f"unknown table [{table}] in {dotted!r}; known tables: {', '.join(SECTIONS)}")
    for f in dataclasses.fields(SECTIONS[table]):
        if f.name == key:
            return f.metadata.get(name)
    names = ", ".join(f.name for f in dataclasses.fields(SECTIONS[table]))
    raise ConfigError(f"unknown key {dotted}; known keys of [{table}]: {names}")


def key_value(params: Params, dotted: str) -> Any:
    """The value of config key ``table.key`` in ``params``."""
    key_kind(dotted)
    table, _, key = dotted.partition(".")
    return getattr(getattr(params, table), key)
