"""The fast integrator: a fixed-step, linearly implicit velocity step compiled with numba.

One step from ``t`` to ``t + h`` solves for the new velocities ``v+`` of
``q+ = qh + c v+`` and ``m (v+ - vh) / c = F(q+, v+)``: BDF2 (``qh = (4 q - q_old) / 3``,
``vh`` likewise, ``c = 2h/3``, second order) after a step in which no node
changed its contact or friction mode, implicit Euler (``qh = q``, ``vh = v``,
``c = h``) otherwise and in the first step (``solver.order = 1``: Euler
throughout), with

* the joint springs and dampers implicit: ``tau+ = k (psi(qp) + G (q+ - qp) - psi0(t+h)) + b G v+``
  (under ``drive.law = "torque"``: ``k (psi(qp) + G (q+ - qp)) + b G v+ - tau_act(t+h)``),
  linearised about the predicted ``qp = qh + c (2 v - v_old)`` (about ``q`` in Euler
  steps), the change of ``G = d psi / d q`` over the step explicit;
* the ground's Kelvin-Voigt force implicit: ``F_n+ = -k_g (zh + c z'+) - b_g z'+``;
* friction implicit: stuck nodes hold ``x'+ = 0`` exactly (the friction force is
  the multiplier), sliding nodes feel ``-mu F_n sgn(x')`` with ``F_n`` at the
  predicted velocity, smooth friction is linearised and corrected by Newton
  steps where the linearisation is off;
* the rods rigid: ``|rh + c r'+|^2 = L(t+h)^2`` linearised about the midpoint of
  ``rh`` and the predicted ``r+``, so each step lands on the constraint to O(h^3);
* the self-contact of a body with thickness (``body.radius > 0``): the touching pairs
  found at the state the step lands on without forces, each push implicit for its
  pair alone (:func:`~wormsim.selfcontact.add_self_contact`: stable at any step),
  then corrected at the solved state until it is implicit with the rest of the step
  (:func:`correct_contact`, :data:`CONTACT_TOL`).

Then ``q+ = qh + c v+``, and positions and velocities are projected onto the
rods (one Gauss-Newton step each, as in RATTLE), so no drift accumulates and no
Baumgarte terms are needed.  With ``W`` the inverse of the (diagonal)
mass-plus-ground-plus-friction matrix, ``v+ = W (b - G mu - J^T lam)``, where
the joint torque increments ``mu`` and rod multipliers ``lam`` solve an SPD
system that is banded with half-bandwidth 4 when the unknowns are interleaved
along the body: a banded LDL^T solve, O(N) per step.  Contact and friction
modes are settled per step by an active-set loop (contact on while ``z+ < 0``
and ``F_n+ > 0``; a sliding node whose ``x'`` would change sign sticks; a stuck
node whose friction demand exceeds ``mu0 F_n`` slides, the worst first).  A
mode change is a kink in time that no fixed step resolves; the Euler step that
follows it keeps the history of BDF2 from carrying the kink on.

Everything in the step loop is allocation-free; the workspace is made once
per run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from wormsim.contact import (
    AIR,
    SMOOTH,
    STICK,
    kelvin_voigt,
    slide_speed,
    sliding_friction,
    smooth_sign,
    static_friction_excess,
    touches,
)
from wormsim.demands import N_SUMS, SUM_ROWS, close_demands, record_demands, seed_demands
from wormsim.dynamics import ModelConstants
from wormsim.errors import InaccurateError, SimulationError
from wormsim.forces import (
    actuator_torque,
    joint_torque,
    muscle_power,
    servo_linearisation,
    travelling_wave_rotation_into,
)
from wormsim.kinematics import rod_angle_gradient, rod_length_wave_into, rod_turn, wrap_angle
from wormsim.model import N_QUADRATURES, POSITIVE_WORK, Prescribed, WormModel, actuator_outputs_at
from wormsim.params import Params
from wormsim.selfcontact import (
    SWEEP_AXIS,
    SWEEP_ORDER,
    SWEEP_PAIRS,
    add_self_contact,
    correct_self_contact,
    sweep_block,
    touch_block,
)
from wormsim.solvers.banded import back_substitute, factor_row, identity_row
from wormsim.solvers.base import Trajectory

STATUS_OK = 0
STATUS_DIVERGED = 1
"""The rods' length error passed :data:`MAX_LENGTH_ERROR`, or the state became non-finite."""
STATUS_SINGULAR = 2
"""The step's linear system was not positive definite (non-finite or degenerate state)."""
CAUSES = {
    STATUS_DIVERGED: "diverged: rod length error beyond {:g} or a non-finite state",
    STATUS_SINGULAR: "diverged: the step's linear system is not positive definite",
}
MAX_LENGTH_ERROR = 0.05
MAX_CHANGES = 3  # mode changes a node may make within one step
NEWTON_TOL = 0.1
"""Error of the linearised tanh(x'/v_eps) law (relative to mu F_n) that triggers a Newton step.  Against 0.01 it
moves the mean speed by at most 1.2e-5 m/s on the reference worm and 6 random gaits (smooth friction, at 4e-3 and
1e-3 s; 1e-4 of the reference worm's speed), under 2 % of the step's own error at 4e-3, and takes about 10 % off
the smooth run (1.17 instead of 1.30 solves per step on the reference worm)."""
BAND = 4  # half-bandwidth of the interleaved (lam, mu) system
FASTMATH = {"contract", "arcp", "nsz"}
"""LLVM may fuse multiply-adds, use reciprocals and ignore the sign of zero (4-5 % off the step on
the reference worm, side by side; results move in the last bits).  NaN and infinity keep their meaning, so the
divergence and positive-definiteness checks still hold."""
INTERNAL = {
    "cache": True,
    "fastmath": FASTMATH,
    "error_model": "numpy",
    "no_cpython_wrapper": True,
    "no_cfunc_wrapper": True,
    "_nrt": False,
}
"""Options of the kernel's own functions: called from compiled code only, so they get neither a Python nor a C
wrapper (wrappers lengthen the first compile by about a seventh; the tests call these functions through small
compiled shims of their own), and they allocate nothing, so they are compiled without reference counting
(``_nrt=False``)."""
PHASE = {**INTERNAL, "cache": False}
"""Options of the planar step's phases and helpers (:func:`planar_step`): :data:`INTERNAL`, not cached on their own
(the cached run carries their code, and saving each on its own would lengthen the first compile)."""
KERNEL = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy", "no_cfunc_wrapper": True}
"""Options of the functions Python calls into the kernel with (:func:`load_workspace`, the tests' shims of the
step)."""
RUN = {**KERNEL, "nogil": True, "_nrt": False}
"""Options of the run (:func:`planar_run`): called from Python, releasing the GIL, allocating nothing."""


@njit(**PHASE)
def _lengths(
    t: float,
    base: np.ndarray,
    pres: Prescribed,
    lengths: np.ndarray,
    rates: np.ndarray,
    accels: np.ndarray,
    inv_2l2: np.ndarray,
) -> None:
    """Rod lengths and rates (eq. 10, :func:`~wormsim.kinematics.rod_length_wave_into`) and ``1 / (2 L^2)`` at
    ``t``; constant rods (``eps = 0``) are filled once, at ``t = 0``."""
    if pres.stretch == 0.0 and t > 0.0:
        return
    rod_length_wave_into(t, base, pres.stretch, pres.stretch_omega, pres.stretch_phase, lengths, rates, accels)
    for i in range(base.shape[0]):
        inv_2l2[i] = 0.5 / (lengths[i] * lengths[i])


@njit(**PHASE)
def _project_rods(
    state: np.ndarray, rods: np.ndarray, inv_m: np.ndarray, mode: np.ndarray, compliance: float
) -> tuple[float, float, float]:
    """Project positions onto ``|r_i| = L_i`` and velocities onto ``d|r_i|/dt = L_i'`` (stuck x held).

    One mass-weighted Gauss-Newton step for each: the tridiagonal
    ``J W J^T`` is factorised once and solved for both right-hand sides, and
    ``q -= W J^T dl``, ``q' -= W J^T dl'`` (as in RATTLE), on the workspace's ``state`` and ``rods`` blocks
    (the rods' ``RX, RZ, PLAM .. POFF`` rows are scratch).  Returns the largest relative rod-length
    error ``|phi_i| / (2 L_i^2)`` after the projection, the largest stretching-rate
    error ``|r_i . r_i' / L_i - L_i'|`` (m/s; ``L_i`` stands for ``|r_i|``, equal to it
    within the length error) and the smallest ``cos`` of a rod's angle from +x
    (``(x_{i+1} - x_i) / L_i``; below 0 a rod points backwards).
    """
    x, z, vx, vz = state[X], state[Z], state[VX], state[VZ]
    lengths, rates, inv_2l2 = rods[LENGTH], rods[RATE], rods[INV_2L2]
    rx, rz, lam, lam_v, diag, off = rods[RX], rods[RZ], rods[PLAM], rods[PLAM_V], rods[PDIAG], rods[POFF]
    nr = lengths.shape[0]
    for i in range(nr):
        rx[i] = x[i + 1] - x[i]
        rz[i] = z[i + 1] - z[i]
    wxb = 0.0 if mode[0] == STICK else inv_m[0]
    for i in range(nr):
        wxa = wxb
        wxb = 0.0 if mode[i + 1] == STICK else inv_m[i + 1]
        wza, wzb = inv_m[i], inv_m[i + 1]
        diag[i] = 4.0 * (
            rx[i] * rx[i] * (wxa + wxb) + rz[i] * rz[i] * (wza + wzb) + compliance * lengths[i] ** 2 * (wza + wzb)
        )
        if i + 1 < nr:
            off[i] = -4.0 * (rx[i] * rx[i + 1] * wxb + rz[i] * rz[i + 1] * wzb)
        lam[i] = rx[i] * rx[i] + rz[i] * rz[i] - lengths[i] * lengths[i]
        lam_v[i] = 2.0 * (rx[i] * (vx[i + 1] - vx[i]) + rz[i] * (vz[i + 1] - vz[i]) - lengths[i] * rates[i])
    diag[0] = 1.0 / diag[0]
    for i in range(1, nr):  # Thomas algorithm; off[i] couples rods i and i+1; diag holds inverses
        f = off[i - 1] * diag[i - 1]
        diag[i] = 1.0 / (diag[i] - f * off[i - 1])
        lam[i] -= f * lam[i - 1]
        lam_v[i] -= f * lam_v[i - 1]
    lam[nr - 1] *= diag[nr - 1]
    lam_v[nr - 1] *= diag[nr - 1]
    for i in range(nr - 2, -1, -1):
        lam[i] = (lam[i] - off[i] * lam[i + 1]) * diag[i]
        lam_v[i] = (lam_v[i] - off[i] * lam_v[i + 1]) * diag[i]
    for p in range(inv_m.shape[0]):
        cx = 0.0
        cz = 0.0
        dx = 0.0
        dz = 0.0
        if p > 0:
            cx += rx[p - 1] * lam[p - 1]
            cz += rz[p - 1] * lam[p - 1]
            dx += rx[p - 1] * lam_v[p - 1]
            dz += rz[p - 1] * lam_v[p - 1]
        if p < nr:
            cx -= rx[p] * lam[p]
            cz -= rz[p] * lam[p]
            dx -= rx[p] * lam_v[p]
            dz -= rz[p] * lam_v[p]
        w = 2.0 * inv_m[p]
        if mode[p] != STICK:
            x[p] -= cx * w
            vx[p] -= dx * w
        z[p] -= cz * w
        vz[p] -= dz * w
    err = 0.0
    rate_err = 0.0
    min_cos = 1.0
    for i in range(nr):
        ddx = x[i + 1] - x[i]
        ddz = z[i + 1] - z[i]
        e = abs(ddx * ddx + ddz * ddz - lengths[i] * lengths[i]) * inv_2l2[i]
        if not e <= err:  # also catches NaN
            err = e
        inv_len = 2.0 * lengths[i] * inv_2l2[i]  # 1 / L_i without a division
        er = abs((ddx * (vx[i + 1] - vx[i]) + ddz * (vz[i + 1] - vz[i])) * inv_len - rates[i])
        if er > rate_err:
            rate_err = er
        c = ddx * inv_len
        if c < min_cos:
            min_cos = c
    return err, rate_err, min_cos


@njit(**PHASE)
def _initial_modes(
    z: np.ndarray, vz: np.ndarray, vx: np.ndarray, k_ground: float, b_ground: float, law: int, mode: np.ndarray
) -> None:
    """Contact modes at the start, into ``mode``: contact by the indicator of eq. (13); at rest, stuck."""
    for p in range(z.shape[0]):
        if touches(z[p], kelvin_voigt(z[p], vz[p], k_ground, b_ground)):
            if law == SMOOTH:
                mode[p] = 1
            elif vx[p] == 0.0:
                mode[p] = STICK
            else:
                mode[p] = 1 if vx[p] > 0 else -1
        else:
            mode[p] = AIR


@njit(**PHASE)
def _write_state(
    row: np.ndarray, x: np.ndarray, z: np.ndarray, vx: np.ndarray, vz: np.ndarray, work: np.ndarray
) -> None:
    """The state ``[x, z, x', z', works]`` into ``row`` (shape (4N+5,))."""
    n = x.shape[0]
    for p in range(n):
        row[p] = x[p]
        row[n + p] = z[p]
        row[2 * n + p] = vx[p]
        row[3 * n + p] = vz[p]
    for w in range(work.shape[0]):
        row[4 * n + w] = work[w]


@njit(**INTERNAL)
def count_mode_changes(before: np.ndarray, after: np.ndarray) -> tuple[bool, int, int, int]:
    """A step's mode changes: whether any node changed, and its contact switches, stick events and slip events."""
    changed = False
    contacts = sticks = slips = 0
    for p in range(before.shape[0]):
        if after[p] != before[p]:
            changed = True
        if (after[p] == AIR) != (before[p] == AIR):
            contacts += 1
        if after[p] == STICK and before[p] != STICK:
            sticks += 1
        elif before[p] == STICK and after[p] != STICK and after[p] != AIR:
            slips += 1
    return changed, contacts, sticks, slips


class RunPlan(NamedTuple):
    """How a fixed-step run goes (:func:`planar_run`, :func:`~wormsim.solvers.fast_spatial.spatial_run`)."""

    dt: float
    """The step, s."""
    n_steps: int
    order: int
    """2: BDF2 after steps without mode changes, else implicit Euler; 1: implicit Euler throughout."""
    window_start: float
    """Start of the mean-speed window, s."""
    t0: float = 0.0
    """Time of the start state, s."""
    resume: bool = False
    """Whether the workspace holds the contact modes at the start state from the run before (a segment of a
    controlled run, :mod:`wormsim.control`); the first step is an Euler step either way."""


class Samples(NamedTuple):
    """Where a run writes its samples: every ``every``-th state (from step 0, and the last) into ``states``
    (S, state size) and its contact modes into ``modes`` (S, N) int; ``every = 0`` and empty arrays for metrics
    only."""

    every: int
    states: np.ndarray
    modes: np.ndarray


class PlanarBody(NamedTuple):
    """What a planar run takes of the model besides its constants: the node masses (N,), kg, the rods' base
    lengths (N-1,), m, and the prescribed motion (:class:`~wormsim.model.Prescribed`)."""

    masses: np.ndarray
    base_lengths: np.ndarray
    prescribed: Prescribed


class RunSummary(NamedTuple):
    """What one fixed-step run (:func:`planar_run`) yields besides its samples."""

    status: int
    """:data:`STATUS_OK`, :data:`STATUS_DIVERGED` or :data:`STATUS_SINGULAR`."""
    t_stop: float
    """Simulated time reached, s."""
    com_window_start: float
    """Centre-of-mass x at the start of the mean-speed window (interpolated within its step), m."""
    com_start: float
    """Centre-of-mass x at ``t = 0``, m."""
    com_end: float
    """Centre-of-mass x at ``t_stop``, m."""
    max_length_error: float
    """Largest relative rod-length error after any step."""
    max_rate_error: float
    """Largest rod stretching-rate error after any step, m/s."""
    actuator_work: float
    """Net work of the muscles, J."""
    actuator_positive_work: float
    """Work of the muscles counting each joint's positive power only, J."""
    stick_events: int
    slip_events: int
    contact_switches: int
    unsettled_steps: int
    """Steps whose active-set loop did not settle within its iteration limit."""
    linear_solves: int
    min_rod_cos: float
    """Smallest cosine of a rod's angle from +x over the run."""


# ---- rows of the workspace's blocks (PlanarWorkspace); named so that the phases read as the formulas ----
# state: the state and the state one step back, the works
X, Z, VX, VZ, X_OLD, Z_OLD, VX_OLD, VZ_OLD, WORK = range(9)
ACTUATOR_WORK, DAMPING_WORK, GROUND_WORK, FRICTION_WORK = range(4)
"""Entries of the works (``ws.state[WORK]``, with :data:`~wormsim.model.POSITIVE_WORK`): the energy balance's."""
# nodes: the step's history part, the predicted velocity, m vh / c plus the explicit forces, the explicit forces,
# each node's right-hand side b and diagonal W, the normal force, v+, the friction force, and the smooth law's
# linearisation (about x_lin: tanh and its slope 1 - tanh^2), tanh at v+
(XH, ZH, VHX, VHZ, VPX, VPZ, MVX, MVZ, FX, FZ, BX, BZ, WX, WZ, FN, VXN, VZN, FRICTION, X_LIN, TH_LIN, S2_LIN, TH_V) = (
    range(22)
)
# rods: at qh, their midpoints over the predicted step, the joints' linearisation rods with their angle gradients
# and their continuously followed angles (and those of the step before), lengths, rates, accelerations,
# 1 / (2 L^2), the constraint targets, the projection's scratch
(
    RX,
    RZ,
    MX,
    MZ,
    TARGET,
    INV_2L2,
    GRX,
    JX,
    JZ,
    LENGTH,
    RATE,
    PLAM,
    PLAM_V,
    PDIAG,
    POFF,
    GRZ,
    ACCEL,
    JX_LAST,
    JZ_LAST,
    ROD_ANGLE,
) = range(20)
# joints: the angles at the linearisation rods, the rest angles and rates at t and at t + h, the servo's
# linearisation, and the actuators' torque and power at the step's sample time
PSI, PSI0, PSI0_RATE, PSI0N, PSI0N_RATE, EXCESS, EXCESS_SLOPE, INV_JOINT_C, JOINT_ON, ACT_TORQUE, ACT_POWER = range(11)
# modes (int): at t + h, at t, changes within the step
MODE, MODE_START, CHANGES = range(3)
# system: 1 / D of the factorisation, the right-hand side then the solution
INV_PIVOT, SOLUTION = range(2)
# coefficients per node: 1 / m, and m / c, c / m, 1 / (m / c + b_g + c k_g) of the Euler step, then of BDF2
INV_M, M_C1, W_FREE1, W_GROUND1, M_C2, W_FREE2, W_GROUND2 = range(7)
# small: the banded solve's scratch
BAND_TMP = 0
# contact: the self-contact's state (the step's landing without forces, y = 0), its forces, the rods' bounds, a
# correction's change of the forces
CONTACT_POS, CONTACT_VEL, CONTACT_FORCE, CONTACT_BOUNDS, CONTACT_CHANGE = 0, 3, 6, 9, 15
CONTACT_TOL = 1e-2
"""Largest change of a touching pair's push, relative to the largest push, at which the corrections of the
self-contact (:func:`correct_contact`) stop: the contact is then implicit with the rest of the step."""


class PlanarWorkspace(NamedTuple):
    """Every array the planar step works on, made once per run (:func:`make_workspace`): a few 2-D blocks with
    one row per quantity, the rows named by the module's row constants (``ws.nodes[XH]``: ``xh``).  (Blocks, not
    one array per quantity: each allocation of another kind, and each field of a record, is more to compile.)
    Shapes for ``N`` nodes, ``S`` rows of the banded system."""

    state: np.ndarray
    """``X .. VZ_OLD`` (N,) in a row each, ``WORK`` the works of the balance and the positive actuator work
    (9, max(N, 5))."""
    nodes: np.ndarray
    """``XH .. TH_V`` (22, N)."""
    rods: np.ndarray
    """``RX .. ROD_ANGLE`` (20, N-1)."""
    joints: np.ndarray
    """``PSI .. PSI0N_RATE``; what the servo's limits add to the joint's torque this step, ``EXCESS + EXCESS_SLOPE
    psi'`` (:func:`~wormsim.forces.servo_linearisation`); and ``INV_JOINT_C``, the inverse of the torque's
    implicit coefficient in the joint's rate (``1 / (b + c k)`` without limits; 0 where there is none: the joint's
    unknown is an identity row), and ``JOINT_ON``, 1 where it has one and 0 where not; ``ACT_TORQUE``,
    ``ACT_POWER``: the torque each joint's actuator delivers and its power ``tau psi'`` at the step's sample time
    (:mod:`wormsim.demands`) (11, max(N-2, 1))."""
    demands: np.ndarray
    """The actuators' demands so far (:data:`wormsim.demands.SUM_ROWS`, max(N-2, 1))."""
    modes: np.ndarray
    """``MODE, MODE_START, CHANGES`` (3, N) int."""
    system: np.ndarray
    """``INV_PIVOT, SOLUTION`` (2, S)."""
    directions: np.ndarray
    """Directions of node p's five unknowns in its equation: x in row p, z in row N + p (2N, 5)."""
    band: np.ndarray
    """The banded system ``band[i, d] = A[i, i - d]``, then its factor ``L`` (S, 5)."""
    small: np.ndarray
    """``BAND_TMP`` (1, 8)."""
    coefficients: np.ndarray
    """``INV_M .. W_GROUND2`` (7, N)."""
    contact: np.ndarray
    """The self-contact's (:func:`self_contact`): the state it is taken at (x, y, z from ``CONTACT_POS``, their
    rates from ``CONTACT_VEL``), its forces (``CONTACT_FORCE``, 3 rows), the rods' bounding boxes
    (``CONTACT_BOUNDS``, 6 rows), a correction's change of its forces (``CONTACT_CHANGE``, 3 rows) (18, N); (18, 1)
    without self-contact."""
    touching: np.ndarray
    """The touching pairs' records (:func:`~wormsim.selfcontact.touch_block`)."""
    sweep: np.ndarray
    """The broad phase's (:mod:`wormsim.selfcontact`): the rods in their order along the sweep's axis (row 0) and
    that axis (row 3, first column), both kept from step to step, and the candidate pairs (rows 1, 2)
    (4, max(N-1, P)) int; (4, 1) without self-contact."""


class StepFormula(NamedTuple):
    """The formula of one step (implicit Euler or BDF2) of size ``h`` and its implicit coefficients."""

    c: float
    """Factor of ``v+`` in ``q+ = qh + c v+``, s."""
    history: float
    """Weight of ``q - q_old`` in ``qh`` (0 or 1/3)."""
    extrapolation: float
    """Weight of ``v - v_old`` in the predicted velocity (0 or 1)."""
    predicted: float
    """1 where the joints are linearised about the predicted ``q+`` (BDF2), 0 about ``q`` (Euler)."""
    joint: float
    """``b + c k``, N m s/rad."""
    ground: float
    """``b_g + c k_g``, N s/m."""
    has_joints: bool
    """Whether the joints have a spring or a damper (else their unknowns are identity rows)."""
    bdf2: bool


class StepReport(NamedTuple):
    """What one step of a fast kernel yields besides the new state in its workspace (:func:`planar_step`,
    :func:`wormsim.solvers.fast_spatial.spatial_step`)."""

    status: int
    """:data:`STATUS_OK`, :data:`STATUS_DIVERGED` (by the length error), :data:`STATUS_SINGULAR` (or the spatial
    kernel's singular configuration)."""
    solves: int
    """Linear solves of its active-set loop."""
    settled: bool
    """Whether the active-set loop settled within its iteration limit."""
    actuator_power: float
    """Actuator power at the step's sample time (``t + h`` in BDF2 steps, ``t`` in Euler steps), W."""
    positive_power: float
    """Its positive part, summed over the joints, W."""
    damping_power: float
    """Power of the joint dampers at ``t + h``, W."""
    ground_power: float
    friction_power: float
    length_error: float
    """Largest relative rod-length error after the projection."""
    rate_error: float
    """Largest stretching-rate error after the projection, m/s."""
    min_rod_cos: float
    """Smallest cosine of a rod's angle from the body's start heading after the step (+x in the plane)."""


@njit(**PHASE, inline="always")
def failed_step(status: int, solves: int, settled: bool) -> StepReport:
    """The :class:`StepReport` of a step that stopped with ``status`` (a singular system or configuration): no
    powers, no errors, the state left where the failure found it."""
    return StepReport(
        status=status,
        solves=solves,
        settled=settled,
        actuator_power=0.0,
        positive_power=0.0,
        damping_power=0.0,
        ground_power=0.0,
        friction_power=0.0,
        length_error=0.0,
        rate_error=0.0,
        min_rod_cos=1.0,
    )


@njit(**PHASE, inline="always")
def add_actuator_work(
    work: np.ndarray, report: StepReport, t_sample: float, t_power: float, power_last: float, positive_last: float
) -> None:
    """The actuators' net and positive work over a step into ``work`` (``ACTUATOR_WORK``, ``POSITIVE_WORK``), by
    the trapezoidal rule between their power sampled at ``t_power`` (``power_last``, ``positive_last``) and the
    step's sample at ``t_sample`` (``t + h`` in BDF2 steps, ``t`` in Euler steps)."""
    work[ACTUATOR_WORK] += 0.5 * (t_sample - t_power) * (report.actuator_power + power_last)
    work[POSITIVE_WORK] += 0.5 * (t_sample - t_power) * (report.positive_power + positive_last)


@njit(**PHASE, inline="always")
def add_dissipated_work(
    work: np.ndarray, report: StepReport, bdf2: bool, h: float, last: tuple[float, float, float]
) -> tuple[float, float, float]:
    """The dampers', the ground's and the friction's work over a step into ``work`` from their powers at ``t + h``:
    by the trapezoidal rule with those at ``t`` (``last``) in BDF2 steps, times ``h`` in Euler steps (the rule
    implicit Euler's dissipation follows; the balance closes best so).  Returns the powers at ``t + h``."""
    w_new, w_old = (0.5 * h, 0.5 * h) if bdf2 else (h, 0.0)
    work[DAMPING_WORK] += w_new * report.damping_power + w_old * last[0]
    work[GROUND_WORK] += w_new * report.ground_power + w_old * last[1]
    work[FRICTION_WORK] += w_new * report.friction_power + w_old * last[2]
    return report.damping_power, report.ground_power, report.friction_power


def make_workspace(n: int, self_contact: bool = False) -> PlanarWorkspace:
    """A zeroed workspace for ``n`` nodes (at least 2); :func:`fill_coefficients` and :func:`load_state` ready it.
    ``self_contact``: with the self-contact's blocks (``body.radius > 0``).

    Node p touches the five consecutive unknowns 2p+1 .. 2p+5 of the padded banded system: mu_{p-2}, lam_{p-1},
    mu_{p-1}, lam_p, mu_p (lam_k at 2k+4, mu_j at 2j+5), so the system has ``S = 2N + 4`` rows; the others are
    identity rows: 0..3 in front, 2N+1.. past the last node, and the mu rows without joint springs or dampers.
    (Made in Python: the compiled run allocates nothing, so it is compiled without reference counting.)
    """
    size = 2 * n + 4
    return PlanarWorkspace(
        state=np.zeros((9, max(n, N_QUADRATURES))),
        nodes=np.zeros((22, n)),
        rods=np.zeros((20, n - 1)),
        joints=np.zeros((11, max(n - 2, 1))),
        demands=np.zeros((SUM_ROWS, max(n - 2, 1))),
        modes=np.zeros((3, n), dtype=np.int64),
        system=np.zeros((2, size)),
        directions=np.zeros((2 * n, 5)),
        band=np.zeros((size, BAND + 1)),
        small=np.zeros((1, 8)),
        coefficients=np.zeros((7, n)),
        contact=np.zeros((18, n if self_contact else 1)),
        sweep=sweep_block(n, self_contact),
        touching=touch_block(n, self_contact),
    )


@njit(**PHASE, inline="always")
def fill_coefficients(ws: PlanarWorkspace, dt: float, masses: np.ndarray, const: ModelConstants) -> None:
    """The per-node coefficients of the Euler and the BDF2 step of size ``dt``."""
    n = masses.shape[0]
    c_euler, c_bdf2 = dt, 2.0 * dt / 3.0
    ground_euler = const.b_ground + c_euler * const.k_ground
    ground_bdf2 = const.b_ground + c_bdf2 * const.k_ground
    co = ws.coefficients
    for p in range(n):
        co[INV_M, p] = 1.0 / masses[p]
        co[M_C1, p] = masses[p] / c_euler
        co[M_C2, p] = masses[p] / c_bdf2
        co[W_FREE1, p] = 1.0 / co[M_C1, p]
        co[W_FREE2, p] = 1.0 / co[M_C2, p]
        co[W_GROUND1, p] = 1.0 / (co[M_C1, p] + ground_euler)
        co[W_GROUND2, p] = 1.0 / (co[M_C2, p] + ground_bdf2)


@njit(**PHASE, inline="always")
def load_state(ws: PlanarWorkspace, y: np.ndarray) -> None:
    """The state ``y`` (shape (4N+5,): x, z, x', z', the works) into ``ws``, as the state at ``t`` and one step
    back; each rod's followed angle from its direction, and the rods' directions as the last linearisation's."""
    s, rods = ws.state, ws.rods
    n = ws.nodes.shape[1]
    for p in range(n):
        s[X, p], s[Z, p], s[VX, p], s[VZ, p] = y[p], y[n + p], y[2 * n + p], y[3 * n + p]
        s[X_OLD, p], s[Z_OLD, p], s[VX_OLD, p], s[VZ_OLD, p] = s[X, p], s[Z, p], s[VX, p], s[VZ, p]
    for w in range(N_QUADRATURES):
        s[WORK, w] = y[4 * n + w]
    for i in range(n - 1):
        rods[JX_LAST, i] = y[i + 1] - y[i]
        rods[JZ_LAST, i] = y[n + i + 1] - y[n + i]
        rods[ROD_ANGLE, i] = math.atan2(rods[JZ_LAST, i], rods[JX_LAST, i])


@njit(**PHASE, inline="always")
def step_formula(h: float, bdf2: bool, const: ModelConstants) -> StepFormula:
    """:class:`StepFormula` of an Euler (``bdf2`` False) or a BDF2 step of size ``h``."""
    c = 2.0 * h / 3.0 if bdf2 else h
    flag = 1.0 if bdf2 else 0.0
    return StepFormula(
        c,
        1.0 / 3.0 if bdf2 else 0.0,
        flag,
        flag,
        const.damping + c * const.stiffness,
        const.b_ground + c * const.k_ground,
        const.damping + h * const.stiffness > 0.0,
        bdf2,
    )


@njit(**PHASE, forceinline=True)
def predict(ws: PlanarWorkspace, history: float, extrapolation: float) -> None:
    """``qh``, ``vh`` and the predicted velocity, branch-free (Euler: both weights 0); increments, so that
    ``x == x_old`` gives ``xh == x`` exactly."""
    s, nd = ws.state, ws.nodes
    for p in range(nd.shape[1]):
        nd[XH, p] = s[X, p] + history * (s[X, p] - s[X_OLD, p])
        nd[ZH, p] = s[Z, p] + history * (s[Z, p] - s[Z_OLD, p])
        nd[VHX, p] = s[VX, p] + history * (s[VX, p] - s[VX_OLD, p])
        nd[VHZ, p] = s[VZ, p] + history * (s[VZ, p] - s[VZ_OLD, p])
        nd[VPX, p] = s[VX, p] + extrapolation * (s[VX, p] - s[VX_OLD, p])
        nd[VPZ, p] = s[VZ, p] + extrapolation * (s[VZ, p] - s[VZ_OLD, p])


@njit(**PHASE)
def linearise_rods(ws: PlanarWorkspace, c: float, predicted: float) -> None:
    """Rods at ``qh``, their midpoints over the predicted step, the targets ``(L(t+h)^2 - |r_h|^2) / c`` of the
    linearised constraints, and the joints' linearisation rods (about the predicted ``q+`` in BDF2 steps, then
    second order; about ``q`` in Euler steps) with their angle gradients and angles, followed continuously."""
    nd, r = ws.nodes, ws.rods
    inv_c = 1.0 / c
    for i in range(r.shape[1]):
        r[RX, i] = nd[XH, i + 1] - nd[XH, i]
        r[RZ, i] = nd[ZH, i + 1] - nd[ZH, i]
        dpx = c * (nd[VPX, i + 1] - nd[VPX, i])
        dpz = c * (nd[VPZ, i + 1] - nd[VPZ, i])
        r[MX, i] = r[RX, i] + 0.5 * dpx
        r[MZ, i] = r[RZ, i] + 0.5 * dpz
        r[TARGET, i] = (r[LENGTH, i] * r[LENGTH, i] - (r[RX, i] * r[RX, i] + r[RZ, i] * r[RZ, i])) * inv_c
        r[JX, i] = r[RX, i] + predicted * dpx
        r[JZ, i] = r[RZ, i] + predicted * dpz
        r[GRX, i], r[GRZ, i] = rod_angle_gradient(r[JX, i], r[JZ, i])
        r[ROD_ANGLE, i] += rod_turn(r[JX_LAST, i], r[JZ_LAST, i], r[JX, i], r[JZ, i])
        r[JX_LAST, i] = r[JX, i]
        r[JZ_LAST, i] = r[JZ, i]


@njit(**PHASE, forceinline=True)
def joint_rate(grx: np.ndarray, grz: np.ndarray, vx: np.ndarray, vz: np.ndarray, j: int) -> float:
    """``G v`` of joint ``j``: its angle's rate at the node velocities ``(vx, vz)`` (N,), from its rods' angle
    gradients ``(grx, grz)`` (N-1,) (:func:`~wormsim.kinematics.rod_angle_gradient`): ``d psi / d P_j = g_j``,
    ``d P_{j+1} = -(g_j + g_{j+1})``, ``d P_{j+2} = g_{j+1}``."""
    return (
        grx[j] * vx[j]
        + grz[j] * vz[j]
        - (grx[j] + grx[j + 1]) * vx[j + 1]
        - (grz[j] + grz[j + 1]) * vz[j + 1]
        + grx[j + 1] * vx[j + 2]
        + grz[j + 1] * vz[j + 2]
    )


@njit(**PHASE)
def joint_forces(ws: PlanarWorkspace, masses: np.ndarray, const: ModelConstants, c_gvp: float, joint_c: float) -> None:
    """Gravity and the joints' explicit spring torques into ``FX, FZ``: each joint's angle at the linearisation
    rods (into ``PSI``), its torque ``k (psi - c_gvp G vp - psi0(t+h))`` under the angle law, ``k (psi - c_gvp
    G vp) - tau_act(t+h)`` under the torque law (:func:`~wormsim.forces.joint_torque`; the ``G v+`` part and the
    damper are implicit, through the joint's unknown).

    ``joint_c`` is the unlimited law's implicit coefficient ``b + c k``.  A servo with limits takes the law on the
    branch of its line active at the predicted rate ``G vp`` (:func:`~wormsim.forces.servo_linearisation`), exact
    on that branch: the explicit torque and ``INV_JOINT_C`` change (0 on a current limit under the angle law: the
    joint's torque is then explicit, its unknown an identity row), and the excess goes to ``EXCESS``."""
    nd, r, jt = ws.nodes, ws.rods, ws.joints
    k = const.stiffness
    limited = const.torque_limit < math.inf
    inv_joint_c = 1.0 / joint_c if joint_c > 0.0 else 0.0
    on = 1.0 if joint_c > 0.0 else 0.0
    for p in range(nd.shape[1]):
        nd[FX, p] = masses[p] * const.gravity[0]
        nd[FZ, p] = masses[p] * const.gravity[1]
    grx, grz, vpx, vpz = r[GRX], r[GRZ], nd[VPX], nd[VPZ]
    for j in range(nd.shape[1] - 2):
        psi = wrap_angle(r[ROD_ANGLE, j + 1] - r[ROD_ANGLE, j])  # = rod_turn(r_j, r_j+1)
        jt[PSI, j] = psi
        # BDF2: psi(q+) = psi(qp) + G (q+ - qp), q+ - qp = c (v+ - vp), and the G vp part is explicit
        gvp = joint_rate(grx, grz, vpx, vpz, j)
        tau = joint_torque(psi - c_gvp * gvp, 0.0, jt[PSI0N, j], k, 0.0, const.drive_law)  # implicit: G v+, b
        jt[INV_JOINT_C, j] = inv_joint_c
        jt[JOINT_ON, j] = on
        if limited:  # on the servo's branch at the predicted rate
            tau, implicit, jt[EXCESS, j], jt[EXCESS_SLOPE, j] = servo_linearisation(
                tau, joint_c, gvp, jt[PSI0N, j], const.drive_law, const.torque_limit, const.inv_speed_limit
            )
            jt[INV_JOINT_C, j] = 1.0 / implicit if implicit > 0.0 else 0.0
            jt[JOINT_ON, j] = 1.0 if implicit > 0.0 else 0.0
        # force = -tau d psi / d q ; d psi/dP_j = ga, dP_{j+1} = -(ga + gb), dP_{j+2} = gb
        nd[FX, j] -= tau * grx[j]
        nd[FZ, j] -= tau * grz[j]
        nd[FX, j + 1] += tau * (grx[j] + grx[j + 1])
        nd[FZ, j + 1] += tau * (grz[j] + grz[j + 1])
        nd[FX, j + 2] -= tau * grx[j + 1]
        nd[FZ, j + 2] -= tau * grz[j + 1]


@njit(**PHASE, forceinline=True)
def contact_state(ws: PlanarWorkspace, c: float, vx_row: int, vz_row: int, cleared: int) -> None:
    """The state the self-contact is taken at into ``CONTACT_POS, CONTACT_VEL`` (y = 0): positions ``qh + c v``
    and velocities ``v``, ``v`` the node rows ``vx_row, vz_row`` (``VHX, VHZ``: the landing without forces;
    ``VXN, VZN``: the solved state); the three rows from ``cleared`` zeroed (the forces to come)."""
    nd, sc = ws.nodes, ws.contact
    for p in range(nd.shape[1]):
        sc[CONTACT_POS, p] = nd[XH, p] + c * nd[vx_row, p]
        sc[CONTACT_POS + 2, p] = nd[ZH, p] + c * nd[vz_row, p]
        sc[CONTACT_VEL, p] = nd[vx_row, p]
        sc[CONTACT_VEL + 2, p] = nd[vz_row, p]
        for k in range(3):
            sc[cleared + k, p] = 0.0


@njit(**PHASE)
def self_contact(ws: PlanarWorkspace, const: ModelConstants, c: float) -> int:
    """The capsules' contact forces (:func:`~wormsim.selfcontact.add_self_contact`, linearly implicit per pair) at
    the state the step lands on without forces, ``qh + c vh`` and ``vh``, into the explicit forces ``FX, FZ`` and
    ``CONTACT_FORCE`` (whose power :func:`advance` counts with the ground's); returns how many pairs touch (their
    records in ``ws.touching``, for :func:`correct_contact`)."""
    nd, sc = ws.nodes, ws.contact
    n = nd.shape[1]
    contact_state(ws, c, VHX, VHZ, CONTACT_FORCE)
    sums = add_self_contact(
        sc[CONTACT_POS : CONTACT_POS + 3],
        sc[CONTACT_VEL : CONTACT_VEL + 3],
        ws.coefficients[INV_M],
        const.contact_radius,
        const.contact_stiffness,
        const.contact_damping,
        c,
        sc[CONTACT_BOUNDS : CONTACT_BOUNDS + 6],
        ws.sweep[SWEEP_ORDER, : n - 1],
        ws.sweep[SWEEP_AXIS, :1],
        ws.sweep[SWEEP_PAIRS : SWEEP_PAIRS + 2],
        ws.touching,
        sc[CONTACT_FORCE : CONTACT_FORCE + 3],
    )
    for p in range(n):
        nd[FX, p] += sc[CONTACT_FORCE, p]
        nd[FZ, p] += sc[CONTACT_FORCE + 2, p]
    return sums.touching


@njit(**PHASE)
def correct_contact(ws: PlanarWorkspace, const: ModelConstants, c: float, touching: int) -> bool:
    """The touching pairs' pushes corrected at the state the solve reached, ``qh + c v+`` and ``v+``
    (:func:`~wormsim.selfcontact.correct_self_contact`), the change added to the explicit forces and ``m vh / c``
    plus them (``MVX, MVZ``); True while a push changed by more than :data:`CONTACT_TOL` (solve again)."""
    nd, sc = ws.nodes, ws.contact
    n = nd.shape[1]
    contact_state(ws, c, VXN, VZN, CONTACT_CHANGE)
    change = correct_self_contact(
        sc[CONTACT_POS : CONTACT_POS + 3],
        sc[CONTACT_VEL : CONTACT_VEL + 3],
        const.contact_radius,
        const.contact_stiffness,
        const.contact_damping,
        c,
        ws.sweep[SWEEP_PAIRS : SWEEP_PAIRS + 2],
        ws.touching,
        touching,
        sc[CONTACT_CHANGE : CONTACT_CHANGE + 3],
    )
    for p in range(n):
        for k in (0, 2):
            sc[CONTACT_FORCE + k, p] += sc[CONTACT_CHANGE + k, p]
        nd[FX, p] += sc[CONTACT_CHANGE, p]
        nd[FZ, p] += sc[CONTACT_CHANGE + 2, p]
        nd[MVX, p] += sc[CONTACT_CHANGE, p]
        nd[MVZ, p] += sc[CONTACT_CHANGE + 2, p]
    return change > CONTACT_TOL


@njit(**PHASE, forceinline=True)
def unknown_directions(ws: PlanarWorkspace, uniform: float, per_joint: bool) -> None:
    """Directions of each node's five unknowns in its equation (zero where an unknown does not exist: a joint's
    where its torque has no implicit part: ``JOINT_ON`` 0 where ``per_joint``, else ``uniform`` 0 for every joint)."""
    r = ws.rods
    n = ws.nodes.shape[1]
    nr, nj = n - 1, n - 2
    ux, uz = ws.directions[:n], ws.directions[n:]
    on = ws.joints[JOINT_ON]
    for p in range(n):
        if p >= 1:  # rod p-1 ends at p
            ux[p, 1] = 2.0 * r[MX, p - 1]
            uz[p, 1] = 2.0 * r[MZ, p - 1]
        if p <= nr - 1:  # rod p starts at p
            ux[p, 3] = -2.0 * r[MX, p]
            uz[p, 3] = -2.0 * r[MZ, p]
        if 0 <= p - 2 < nj:
            f = on[p - 2] if per_joint else uniform
            ux[p, 0] = f * r[GRX, p - 1]
            uz[p, 0] = f * r[GRZ, p - 1]
        if 0 <= p - 1 < nj:
            f = on[p - 1] if per_joint else uniform
            ux[p, 2] = -f * (r[GRX, p - 1] + r[GRX, p])
            uz[p, 2] = -f * (r[GRZ, p - 1] + r[GRZ, p])
        if p < nj:
            f = on[p] if per_joint else uniform
            ux[p, 4] = f * r[GRX, p]
            uz[p, 4] = f * r[GRZ, p]


@njit(**PHASE, forceinline=True)
def start_modes(ws: PlanarWorkspace, const: ModelConstants, m_c: np.ndarray, ground: float) -> None:
    """Normal forces at the predicted velocity (the implicit formula), the modes at the step's start, the smooth
    law's linearisation about the predicted velocity, and ``m vh / c`` plus the explicit forces."""
    nd, md = ws.nodes, ws.modes
    inv_veps = 1.0 / const.v_eps
    smooth = const.law == SMOOTH
    for p in range(nd.shape[1]):
        nd[FN, p] = max(0.0, kelvin_voigt(nd[ZH, p], nd[VPZ, p], const.k_ground, ground)) if md[MODE, p] != AIR else 0.0
    for p in range(nd.shape[1]):
        md[MODE_START, p] = md[MODE, p]
        md[CHANGES, p] = 0
        nd[X_LIN, p] = nd[VPX, p]
        if smooth:
            nd[TH_LIN, p], nd[S2_LIN, p] = smooth_sign(nd[VPX, p] * inv_veps)
        nd[MVX, p] = m_c[p] * nd[VHX, p] + nd[FX, p]
        nd[MVZ, p] = m_c[p] * nd[VHZ, p] + nd[FZ, p]


@njit(**PHASE, forceinline=True)
def node_systems(
    ws: PlanarWorkspace, const: ModelConstants, m_c: np.ndarray, w_free: np.ndarray, w_ground: np.ndarray
) -> None:
    """Each node's diagonal ``W`` (the inverse of mass / c plus the ground's and friction's damping) and its
    right-hand side ``b``: the smooth law linearised about ``X_LIN`` (a Newton iterate), a stuck node's ``x'``
    held (``W_x = 0``), a sliding one's Coulomb force explicit."""
    nd, mode = ws.nodes, ws.modes[MODE]
    mu = const.mu
    inv_veps = 1.0 / const.v_eps
    smooth = const.law == SMOOTH
    for p in range(nd.shape[1]):
        nd[BX, p] = nd[MVX, p]
        if mode[p] == AIR:
            nd[WX, p] = w_free[p]
            nd[WZ, p] = w_free[p]
            nd[BZ, p] = nd[MVZ, p]
        else:
            nd[WZ, p] = w_ground[p]
            nd[BZ, p] = nd[MVZ, p] - const.k_ground * nd[ZH, p]
            if smooth:  # tanh law linearised about x_lin (Newton iterate)
                fn, s2 = nd[FN, p], nd[S2_LIN, p]
                u = nd[X_LIN, p] * inv_veps
                nd[WX, p] = 1.0 / (m_c[p] + mu * fn * s2 * inv_veps)
                nd[BX, p] += -mu * fn * nd[TH_LIN, p] + mu * fn * s2 * u
            elif mode[p] == STICK:
                nd[WX, p] = 0.0
            else:
                nd[WX, p] = w_free[p]
                nd[BX, p] += sliding_friction(0.0, nd[FN, p], mu, const.law, const.v_eps, mode[p])


@njit(**PHASE, forceinline=True)
def weighted_direction(wx: np.ndarray, wz: np.ndarray, ux: np.ndarray, uz: np.ndarray, p: int, a: int) -> tuple:
    """``W u``: node ``p``'s diagonal ``W`` times the direction of its unknown ``a`` (its x and z parts)."""
    return wx[p] * ux[p, a], wz[p] * uz[p, a]


@njit(**PHASE, forceinline=True)
def block_entry(wu: tuple, x: float, z: float) -> float:
    """``u_a^T W v``: a weighted direction (:func:`weighted_direction`) against ``v = (x, z)`` (another
    direction of the node's, or its right-hand side ``b``)."""
    return wu[0] * x + wu[1] * z


@njit(**PHASE)
def assemble(ws: PlanarWorkspace, const: ModelConstants, formula: StepFormula) -> None:
    """The banded SPD system ``U^T W U + C`` and its right-hand side ``U^T W b - e``: the sum over the nodes of
    their 5x5 blocks ``u_a^T W u_c`` at row 2p+1 (:func:`make_workspace`), the rods' compliance and targets, the
    joints' ``1 / (b + c k)`` on the diagonal, identity rows where there is no unknown.

    Gathered row by row, each entry written once: rod ``k``'s row ``2k + 4`` holds node ``k``'s unknown 3 and node
    ``k + 1``'s unknown 1, joint ``k``'s row ``2k + 5`` node ``k``'s 4, ``k + 1``'s 2 and ``k + 2``'s 0, so each
    entry is the sum of those nodes' terms in node order, as a scatter of the blocks into a zeroed band adds them
    (the same bits, without a zeroing pass and a read-modify-write of the band).
    """
    nd, r = ws.nodes, ws.rods
    n = nd.shape[1]
    band, sol = ws.band, ws.system[SOLUTION]
    ux, uz = ws.directions[:n], ws.directions[n:]
    wx, wz, bx, bz = nd[WX], nd[WZ], nd[BX], nd[BZ]
    inv_joint_c = ws.joints[INV_JOINT_C]
    for i in range(BAND):
        identity_row(band, sol, i)
    for k in range(n - 1):
        i = 2 * k + 4  # rod k's multiplier
        w3 = weighted_direction(wx, wz, ux, uz, k, 3)
        w1 = weighted_direction(wx, wz, ux, uz, k + 1, 1)
        band[i, 0] = block_entry(w3, ux[k, 3], uz[k, 3]) + block_entry(w1, ux[k + 1, 1], uz[k + 1, 1])
        band[i, 0] += const.compliance * 4.0 * r[LENGTH, k] ** 2 * (wz[k] + wz[k + 1])
        band[i, 1] = block_entry(w3, ux[k, 2], uz[k, 2]) + block_entry(w1, ux[k + 1, 0], uz[k + 1, 0])
        band[i, 2] = block_entry(w3, ux[k, 1], uz[k, 1])
        band[i, 3] = block_entry(w3, ux[k, 0], uz[k, 0])
        band[i, 4] = 0.0
        sol[i] = block_entry(w3, bx[k], bz[k]) + block_entry(w1, bx[k + 1], bz[k + 1])
        sol[i] -= r[TARGET, k]
        i += 1  # joint k's torque increment
        if k >= n - 2 or not inv_joint_c[k] > 0.0:  # no joint, or no implicit part: no unknown
            identity_row(band, sol, i)
            continue
        w4 = weighted_direction(wx, wz, ux, uz, k, 4)
        w2 = weighted_direction(wx, wz, ux, uz, k + 1, 2)
        w0 = weighted_direction(wx, wz, ux, uz, k + 2, 0)
        band[i, 0] = (
            block_entry(w4, ux[k, 4], uz[k, 4])
            + block_entry(w2, ux[k + 1, 2], uz[k + 1, 2])
            + block_entry(w0, ux[k + 2, 0], uz[k + 2, 0])
        )
        band[i, 0] += inv_joint_c[k]
        band[i, 1] = block_entry(w4, ux[k, 3], uz[k, 3]) + block_entry(w2, ux[k + 1, 1], uz[k + 1, 1])
        band[i, 2] = block_entry(w4, ux[k, 2], uz[k, 2]) + block_entry(w2, ux[k + 1, 0], uz[k + 1, 0])
        band[i, 3] = block_entry(w4, ux[k, 1], uz[k, 1])
        band[i, 4] = block_entry(w4, ux[k, 0], uz[k, 0])
        sol[i] = (
            block_entry(w4, bx[k], bz[k])
            + block_entry(w2, bx[k + 1], bz[k + 1])
            + block_entry(w0, bx[k + 2], bz[k + 2])
        )
    for i in range(2 * n + 1, band.shape[0]):  # past the last node
        identity_row(band, sol, i)


ROW_REACH = (3, 4)
"""How far left of the diagonal the rows of rod ``k``'s multiplier and of joint ``k``'s increment (rows ``2k + 4``,
``2k + 5``) reach: the first column of any node's 5 rows that holds them (node ``k``'s first row ``2k + 1``).  The
factor ``L`` stays within this profile (no fill outside it)."""


@njit(**PHASE)
def banded_solve(band: np.ndarray, inv_pivot: np.ndarray, rhs: np.ndarray, tmp: np.ndarray) -> bool:
    """Solve ``A x = rhs`` in place for the SPD system of :func:`assemble`: half-bandwidth :data:`BAND`, given by
    its lower band ``band[i, d] = A[i, i - d]`` (shape (S, BAND + 1)), the first :data:`BAND` rows identity rows,
    then pairs of rows (a rod's, a joint's), each within its :data:`ROW_REACH` profile.

    ``L D L^T`` row by row (:func:`~wormsim.solvers.banded.factor_row`: unit ``L`` overwrites the band,
    ``inv_pivot = 1 / D``) with the forward substitution alongside, then the back substitution
    (:func:`~wormsim.solvers.banded.back_substitute`); ``tmp`` (shape (BAND + 1,)) is scratch.  Returns False if a
    pivot is not positive (the solution is then garbage).  (It replaced a solve in two chains from both ends, met
    in the middle through a 4x4 Schur complement: as fast at N = 20, 10 % slower at N = 50, and a fifth of the
    code and of the compile.)
    """
    size = band.shape[0]
    for i in range(BAND):
        inv_pivot[i] = 1.0 / band[i, 0]
    positive = True
    for pair in range((size - BAND) // 2):
        i = BAND + 2 * pair
        positive &= factor_row(band, inv_pivot, rhs, tmp, i, ROW_REACH[0])
        positive &= factor_row(band, inv_pivot, rhs, tmp, i + 1, ROW_REACH[1])
    if not positive:
        return False
    back_substitute(band, inv_pivot, rhs, size, BAND)
    return True


@njit(**PHASE, inline="always")
def solve(ws: PlanarWorkspace) -> bool:
    """The assembled system solved in place (:func:`banded_solve`); False if it is not positive definite."""
    return banded_solve(ws.band, ws.system[INV_PIVOT], ws.system[SOLUTION], ws.small[BAND_TMP])


@njit(**PHASE, forceinline=True)
def new_velocities(ws: PlanarWorkspace, const: ModelConstants) -> None:
    """``v+ = W (b - U s)`` per node, the holding force ``U s - b`` of the stuck nodes, and the smooth law at
    ``v+``."""
    nd, mode = ws.nodes, ws.modes[MODE]
    n = nd.shape[1]
    sol = ws.system[SOLUTION]
    ux, uz = ws.directions[:n], ws.directions[n:]
    inv_veps = 1.0 / const.v_eps
    smooth = const.law == SMOOTH
    for p in range(n):
        o = 2 * p + 1
        sx = 0.0
        sz = 0.0
        for a in range(5):
            sx += ux[p, a] * sol[o + a]
            sz += uz[p, a] * sol[o + a]
        nd[VXN, p] = nd[WX, p] * (nd[BX, p] - sx)
        nd[VZN, p] = nd[WZ, p] * (nd[BZ, p] - sz)
        nd[FRICTION, p] = sx - nd[BX, p] if mode[p] == STICK else 0.0
        if smooth:
            nd[TH_V, p], _ = smooth_sign(nd[VXN, p] * inv_veps)


@njit(**PHASE)
def settle_modes(ws: PlanarWorkspace, const: ModelConstants, formula: StepFormula) -> bool:
    """One pass of the active-set rules over the nodes at ``v+``; True if a mode (or the smooth law's
    linearisation) changed, so that the step must solve again.

    Contact while ``z+ < 0`` and ``F_n+ > 0``; a sliding node whose ``x'`` would change sign sticks (Coulomb); a
    stuck node whose holding force exceeds ``mu0 F_n`` slides, the worst first and only when nothing else
    changed; the smooth law gets a Newton step where its linearisation is off by more than :data:`NEWTON_TOL`.
    A node that changed :data:`MAX_CHANGES` times keeps its last mode for this step.
    """
    nd, mode, changes = ws.nodes, ws.modes[MODE], ws.modes[CHANGES]
    inv_veps = 1.0 / const.v_eps
    smooth = const.law == SMOOTH
    kg, c, ground = const.k_ground, formula.c, formula.ground
    changed = False
    worst = -1
    worst_excess = 0.0
    for p in range(nd.shape[1]):
        zn = nd[ZH, p] + c * nd[VZN, p]
        fnn = kelvin_voigt(nd[ZH, p], nd[VZN, p], kg, ground)
        vxn = nd[VXN, p]
        if changes[p] >= MAX_CHANGES:
            continue  # a node that keeps flipping keeps its last mode for this step
        if mode[p] == AIR:
            if touches(zn, fnn):
                changed = True
                changes[p] += 1
                nd[FN, p] = fnn
                if smooth:
                    mode[p] = 1
                elif vxn == 0.0:
                    mode[p] = STICK
                else:
                    mode[p] = 1 if vxn > 0.0 else -1
        elif not touches(zn, fnn):
            changed = True
            changes[p] += 1
            mode[p] = AIR
        elif smooth:
            # Newton on the tanh law where its linearisation was off by more than NEWTON_TOL
            u_new = vxn * inv_veps
            u_lin = nd[X_LIN, p] * inv_veps
            if abs(nd[TH_V, p] - nd[TH_LIN, p] - nd[S2_LIN, p] * (u_new - u_lin)) > NEWTON_TOL:
                changed = True
                changes[p] += 1
                # from the far side of zero, restart at the inflection point
                if u_new * u_lin < 0.0 and abs(u_lin) > 1.0:
                    nd[X_LIN, p], nd[TH_LIN, p], nd[S2_LIN, p] = 0.0, 0.0, 1.0
                else:
                    th = nd[TH_V, p]
                    nd[X_LIN, p], nd[TH_LIN, p], nd[S2_LIN, p] = vxn, th, 1.0 - th * th
        else:
            if mode[p] == STICK:
                excess = static_friction_excess(nd[FRICTION, p], nd[FN, p], const.mu0)
                if excess > worst_excess:
                    worst_excess = excess
                    worst = p
            elif slide_speed(mode[p], vxn) < 0.0:
                changed = True
                changes[p] += 1
                mode[p] = STICK
    if worst >= 0 and not changed:
        changed = True
        changes[worst] += 1
        mode[worst] = -1 if nd[FRICTION, worst] > 0.0 else 1
    return changed


@njit(**PHASE)
def advance(
    ws: PlanarWorkspace, const: ModelConstants, formula: StepFormula
) -> tuple[float, float, float, float, float]:
    """Move to ``t + h``: ``q+ = qh + c v+`` (stuck nodes' ``x'`` zero), the friction each node felt into
    ``FRICTION``, the commands at ``t + h`` into those at ``t``.

    Returns the dampers', ground's and friction's powers at ``t + h`` and the actuators' power and its positive
    part at the step's sample time (W): each joint's drive law (:func:`~wormsim.forces.muscle_power`) at its
    linearisation angle, at ``t + h`` with the solved rate ``G v+`` in BDF2 steps, at ``t`` with the rate ``G v``
    there in Euler steps (the angle law's power does not depend on the rate; the torque law's ``tau_act psi'``
    does, and a rate predicted for ``t + h`` misses what an event within the step does to it), less what the
    servo's limits took off the torque (``EXCESS``) times the same rate.  The torque each actuator delivers at the
    same sample time and its power ``tau psi'`` go into ``ACT_TORQUE``, ``ACT_POWER``: the clipped law
    (:func:`~wormsim.forces.actuator_torque`) at the state there (in BDF2 steps the angle the step's linearisation
    gives at ``t + h``, ``psi + G (q+ - qp)``).
    """
    s, nd, jt, mode = ws.state, ws.nodes, ws.joints, ws.modes[MODE]
    limited = const.torque_limit < math.inf
    grx, grz = ws.rods[GRX], ws.rods[GRZ]
    mu, c = const.mu, formula.c
    inv_veps = 1.0 / const.v_eps
    smooth = const.law == SMOOTH
    p_damp = 0.0
    p_ground = 0.0
    p_fric = 0.0
    for p in range(nd.shape[1]):
        if mode[p] == STICK:
            nd[VXN, p] = 0.0
        elif mode[p] != AIR:
            if smooth:
                # the linearised law the step applied (within NEWTON_TOL of tanh(x'+ / v_eps))
                nd[FRICTION, p] = (
                    -mu * nd[FN, p] * (nd[TH_LIN, p] + nd[S2_LIN, p] * (nd[VXN, p] - nd[X_LIN, p]) * inv_veps)
                )
            else:
                nd[FRICTION, p] = sliding_friction(0.0, nd[FN, p], mu, const.law, const.v_eps, mode[p])
        else:
            nd[FRICTION, p] = 0.0
        if mode[p] != AIR:
            p_ground += kelvin_voigt(nd[ZH, p], nd[VZN, p], const.k_ground, formula.ground) * nd[VZN, p]
        p_fric += nd[FRICTION, p] * nd[VXN, p]
        s[X_OLD, p], s[Z_OLD, p], s[VX_OLD, p], s[VZ_OLD, p] = s[X, p], s[Z, p], s[VX, p], s[VZ, p]
        s[X, p] = nd[XH, p] + c * nd[VXN, p]
        s[Z, p] = nd[ZH, p] + c * nd[VZN, p]
        s[VX, p] = nd[VXN, p]
        s[VZ, p] = nd[VZN, p]
    vx, vz = s[VX], s[VZ]
    if const.contact_radius > 0.0:  # the self-contact's forces, counted with the ground's (both contact forces)
        for p in range(nd.shape[1]):
            p_ground += ws.contact[CONTACT_FORCE, p] * vx[p] + ws.contact[CONTACT_FORCE + 2, p] * vz[p]
    # the rate the actuator power is sampled with: v+ at t + h (BDF2), v at t (Euler, where vp = v)
    sample_vx, sample_vz = (vx, vz) if formula.bdf2 else (nd[VPX], nd[VPZ])
    rest = PSI0N if formula.bdf2 else PSI0
    power = 0.0
    positive = 0.0
    for j in range(nd.shape[1] - 2):
        rate = joint_rate(grx, grz, vx, vz, j)
        p_damp -= const.damping * rate * rate
        rate_sample = rate if formula.bdf2 else joint_rate(grx, grz, sample_vx, sample_vz, j)
        joint_power = muscle_power(
            jt[PSI, j], rate_sample, jt[rest, j], jt[rest + 1, j], const.stiffness, const.drive_law
        )
        if limited:  # the servo's torque fell short of the law's by the excess
            joint_power -= (jt[EXCESS, j] + jt[EXCESS_SLOPE, j] * rate_sample) * rate_sample
        # the actuator's torque and power at the same sample time, by the clipped law at the state there: in BDF2
        # steps the end (the angle the step's linearisation gives, psi + G (q+ - qp), the solved rate), in Euler
        # steps the start (the angle and rate at t; vp = v), with the command there
        psi_sample = jt[PSI, j]
        if formula.bdf2:
            psi_sample += c * (rate - formula.predicted * joint_rate(grx, grz, nd[VPX], nd[VPZ], j))
        delivered = actuator_torque(
            psi_sample,
            rate_sample,
            jt[rest, j],
            const.stiffness,
            const.damping,
            const.drive_law,
            const.torque_limit,
            const.inv_speed_limit,
        )
        jt[ACT_TORQUE, j] = delivered
        jt[ACT_POWER, j] = delivered * rate_sample
        power += joint_power
        positive += max(joint_power, 0.0)
        jt[PSI0, j] = jt[PSI0N, j]
        jt[PSI0_RATE, j] = jt[PSI0N_RATE, j]
    return p_damp, p_ground, p_fric, power, positive


@njit(**PHASE, inline="always")
def project(ws: PlanarWorkspace, const: ModelConstants) -> tuple[float, float, float]:
    """Positions and velocities projected onto the rods (:func:`_project_rods`); returns its length error,
    rate error and smallest rod cosine."""
    return _project_rods(ws.state, ws.rods, ws.coefficients[INV_M], ws.modes[MODE], const.compliance)


@njit(**PHASE, inline="always")
def planar_step(ws: PlanarWorkspace, masses: np.ndarray, const: ModelConstants, h: float, bdf2: bool) -> StepReport:
    """One step of size ``h`` on the workspace: from the state at ``t`` in ``ws.state`` (and one step back) and
    the modes at ``t`` in ``ws.modes[MODE]`` to the state and modes at ``t + h`` in the same rows.

    The rod lengths at ``t + h`` (``ws.rods[LENGTH ..]``) and the rest angles at ``t`` and ``t + h``
    (``ws.joints[PSI0 ..]``) must be filled in by the caller.  ``bdf2`` False makes it an implicit Euler step.
    """
    f = step_formula(h, bdf2, const)
    co = ws.coefficients
    m_c = co[M_C2] if bdf2 else co[M_C1]
    w_free = co[W_FREE2] if bdf2 else co[W_FREE1]
    w_ground = co[W_GROUND2] if bdf2 else co[W_GROUND1]
    predict(ws, f.history, f.extrapolation)
    linearise_rods(ws, f.c, f.predicted)
    joint_forces(ws, masses, const, f.c * f.predicted, f.joint if f.has_joints else 0.0)
    touching = self_contact(ws, const, f.c) if const.contact_radius > 0.0 else 0
    unknown_directions(ws, 1.0 if f.has_joints else 0.0, const.torque_limit < math.inf)
    start_modes(ws, const, m_c, f.ground)
    settled = False
    solves = 0
    for _iteration in range(2 * masses.shape[0] + 4):
        solves += 1
        node_systems(ws, const, m_c, w_free, w_ground)
        assemble(ws, const, f)
        if not solve(ws):
            return failed_step(STATUS_SINGULAR, solves, False)
        new_velocities(ws, const)
        if settle_modes(ws, const, f):
            continue
        if touching > 0 and correct_contact(ws, const, f.c, touching):
            continue  # the modes settled, the self-contact's pushes not yet
        settled = True
        break
    p_damp, p_ground, p_fric, power, positive = advance(ws, const, f)
    err, rate_err, rod_cos = project(ws, const)
    status = STATUS_OK if err <= MAX_LENGTH_ERROR else STATUS_DIVERGED
    return StepReport(
        status=status,
        solves=solves,
        settled=settled,
        actuator_power=power,
        positive_power=positive,
        damping_power=p_damp,
        ground_power=p_ground,
        friction_power=p_fric,
        length_error=err,
        rate_error=rate_err,
        min_rod_cos=rod_cos,
    )


@njit(**PHASE, inline="always")
def wave_arguments(pres: Prescribed) -> tuple[float, float, float, float, float, float, float]:
    """The muscle wave's arguments of :func:`~wormsim.forces.travelling_wave_rotation_into` up to the soft start:
    the joint-to-joint rotation (sin, cos of ``theta``) computed once per run, no phase."""
    return (pres.amplitude, pres.omega, pres.theta, math.sin(pres.theta), math.cos(pres.theta), 0.0, pres.offset)


@njit(**PHASE, inline="always")
def prescribe(ws: PlanarWorkspace, t: float, base_lengths: np.ndarray, pres: Prescribed, wave: tuple, row: int) -> None:
    """Rod lengths and rates (eq. 10) at ``t`` into ``ws.rods`` (constant rods once, at ``t = 0``) and the muscles'
    rest angles and rates (eqs. 12, 19) at ``t`` into ``ws.joints[row], [row + 1]`` (``PSI0`` or ``PSI0N``), by the
    reference model's laws; ``wave`` carries the joint-to-joint rotation computed once per run."""
    r, jt = ws.rods, ws.joints
    _lengths(t, base_lengths, pres, r[LENGTH], r[RATE], r[ACCEL], r[INV_2L2])
    travelling_wave_rotation_into(t, *wave, pres.soft_start, pres.harmonics, jt[row], jt[row + 1])


@njit(**PHASE, inline="always")
def centre_of_mass_x(ws: PlanarWorkspace, masses: np.ndarray, total_mass: float) -> float:
    """Centre-of-mass ``x``, m."""
    com = 0.0
    for p in range(masses.shape[0]):
        com += masses[p] * ws.state[X, p]
    return com / total_mass


@njit(**PHASE, inline="always")
def write_state(ws: PlanarWorkspace, row: np.ndarray) -> None:
    """The state ``[x, z, x', z', works]`` into ``row`` (shape (4N+5,))."""
    s = ws.state
    _write_state(
        row,
        s[X, : ws.nodes.shape[1]],
        s[Z, : ws.nodes.shape[1]],
        s[VX, : ws.nodes.shape[1]],
        s[VZ, : ws.nodes.shape[1]],
        s[WORK, :N_QUADRATURES],
    )


@njit(**PHASE, inline="always")
def start_figures(ws: PlanarWorkspace, masses: np.ndarray) -> tuple[float, float]:
    """The body's mass, kg, and the smallest cosine of a rod's angle to the x axis at the run's start."""
    total_mass = 0.0
    for p in range(masses.shape[0]):
        total_mass += masses[p]
    min_cos = 1.0
    for i in range(masses.shape[0] - 1):
        min_cos = min(min_cos, (ws.state[X, i + 1] - ws.state[X, i]) / ws.rods[LENGTH, i])
    return total_mass, min_cos


@njit(**PHASE, inline="always")
def store_sample(
    ws: PlanarWorkspace, row: np.ndarray, modes: np.ndarray, work_since: float, positive_since: float
) -> None:
    """A sample of the run: the state into ``row`` (:func:`write_state`), the modes into ``modes``, with the actuator
    work and its positive part since their last sample time (``work_since``, ``positive_since``, J) added."""
    write_state(ws, row)
    n = modes.shape[0]
    for p in range(n):  # a loop: the slice assignment compiles numba's shape-mismatch message (2.8 s)
        modes[p] = ws.modes[MODE, p]
    row[4 * n] += work_since
    row[4 * n + POSITIVE_WORK] += positive_since


@njit(**PHASE, inline="always")
def sample_demands(ws: PlanarWorkspace, report: StepReport, t_sample: float, t_demand: float) -> float:
    """The actuators' demands sampled with the actuator power at ``t_sample`` (``t_demand``: their last sample; the
    run's start state's at first, seeded by the caller, or at a resumed piece's start the last piece's); returns the
    new last sample time (unchanged after a singular step, which has no demands)."""
    if report.status == STATUS_SINGULAR:
        return t_demand
    record_demands(ws.demands, ws.joints[ACT_TORQUE], ws.joints[ACT_POWER], 0.5 * (t_sample - t_demand), 0)
    return t_sample


@njit(**PHASE, inline="always")
def close_run(
    ws: PlanarWorkspace, t: float, t_power: float, power_last: float, positive_last: float, t_demand: float
) -> None:
    """The works' and the demands' tails after their last samples (``t_power``, ``t_demand``) up to the run's end
    ``t``."""
    work = ws.state[WORK]
    work[ACTUATOR_WORK] += (t - t_power) * power_last
    work[POSITIVE_WORK] += (t - t_power) * positive_last
    close_demands(ws.demands, t - t_demand)


@njit(**RUN)
def planar_run(
    ws: PlanarWorkspace,
    y0: np.ndarray,
    body: PlanarBody,
    const: ModelConstants,
    plan: RunPlan,
    samples: Samples,
    y_end: np.ndarray,
) -> RunSummary:
    """Integrate ``plan.n_steps`` fixed steps of size ``plan.dt`` from the state ``y0`` (shape (4N+5,)) at
    ``plan.t0``, with the samples of ``samples`` (states of shape (S, 4N+5)); the state where the run stopped is
    written into ``y_end``.  Every figure of the :class:`RunSummary` is taken at every step.  ``ws`` is a fresh
    workspace (:func:`make_workspace`), or the one of the run before with ``plan.resume``; the run allocates
    nothing (it is compiled without reference counting)."""
    masses, base_lengths, pres = body.masses, body.base_lengths, body.prescribed
    h, n_steps, order, window_start, t0, resume = plan
    out_every, out_y, out_mode = samples
    n = masses.shape[0]
    s, md = ws.state, ws.modes
    work = s[WORK]
    fill_coefficients(ws, h, masses, const)
    load_state(ws, y0)
    if not resume:
        _initial_modes(s[Z, :n], s[VZ, :n], s[VX, :n], const.k_ground, const.b_ground, const.law, md[MODE])
    wave = wave_arguments(pres)  # the joint-to-joint rotation of the muscle wave, computed once
    prescribe(ws, t0, base_lengths, pres, wave, PSI0)
    total_mass, min_cos = start_figures(ws, masses)
    status = STATUS_OK
    t = t0
    com_start = centre_of_mass_x(ws, masses, total_mass)
    com = com_prev = com_start
    com_ws = com_start if window_start <= t0 else math.nan
    max_err = max_rate_err = 0.0
    stick_events = slip_events = contact_switches = unsettled = solves = 0
    i_out = 0
    restart = True  # the next step is an Euler step (no history yet, or a mode just changed)
    t_power = t_demand = t0  # the actuator power's and demands' last sample times (trapezoidal rules over them)
    power_last = positive_last = 0.0  # the actuator power and the sum of its joints' positive parts, at t_power
    dissipated_last = (0.0, 0.0, 0.0)  # the dampers', ground's and friction's power at t (unused by a first step)
    for step in range(n_steps + 1):
        if out_every > 0 and (step % out_every == 0 or step == n_steps) and i_out < out_y.shape[0]:
            store_sample(ws, out_y[i_out], out_mode[i_out], (t - t_power) * power_last, (t - t_power) * positive_last)
            i_out += 1
        if step == n_steps:
            break
        t_next = t0 + (step + 1) * h
        prescribe(ws, t_next, base_lengths, pres, wave, PSI0N)
        # BDF2 (q+ = (4q - q_old)/3 + (2h/3) v+, likewise for v) after steps without mode changes, else Euler
        bdf2 = order == 2 and not restart
        report = planar_step(ws, masses, const, h, bdf2)
        solves += report.solves
        t_sample = t_next if bdf2 else t  # where the actuator power was sampled
        add_actuator_work(work, report, t_sample, t_power, power_last, positive_last)
        t_demand = sample_demands(ws, report, t_sample, t_demand)
        t_power, power_last, positive_last = t_sample, report.actuator_power, report.positive_power
        if report.status == STATUS_SINGULAR:
            status = STATUS_SINGULAR
            t = t_next
            break
        if not report.settled:
            unsettled += 1
        restart, contacts, sticks, slips = count_mode_changes(md[MODE_START], md[MODE])
        contact_switches += contacts
        stick_events += sticks
        slip_events += slips
        dissipated_last = add_dissipated_work(work, report, bdf2, h, dissipated_last)
        min_cos = min(min_cos, report.min_rod_cos)
        max_rate_err = max(max_rate_err, report.rate_error)
        com = centre_of_mass_x(ws, masses, total_mass)
        if t < window_start <= t_next:
            com_ws = com_prev + (com - com_prev) * (window_start - t) / h
        com_prev = com
        t = t_next
        err = report.length_error
        if not (err <= MAX_LENGTH_ERROR) or not math.isfinite(com):
            status = STATUS_DIVERGED
            max_err = max(max_err, err) if math.isfinite(err) else math.inf
            break
        if err > max_err:
            max_err = err
    close_run(ws, t, t_power, power_last, positive_last, t_demand)
    write_state(ws, y_end)
    return RunSummary(
        status=status,
        t_stop=t,
        com_window_start=com_ws,
        com_start=com_start,
        com_end=com,
        max_length_error=max_err,
        max_rate_error=max_rate_err,
        actuator_work=work[ACTUATOR_WORK],
        actuator_positive_work=work[POSITIVE_WORK],
        stick_events=stick_events,
        slip_events=slip_events,
        contact_switches=contact_switches,
        unsettled_steps=unsettled,
        linear_solves=solves,
        min_rod_cos=min_cos,
    )


@njit(**KERNEL)
def load_workspace(ws: PlanarWorkspace, y: np.ndarray, masses: np.ndarray, const: ModelConstants, dt: float) -> None:
    """:func:`fill_coefficients` for the step ``dt``, the state ``y`` and its initial modes into ``ws``: a workspace
    ready for :func:`planar_run` (or one step) from ``y``, made from Python (:mod:`wormsim.control` runs piece by
    piece on it)."""
    fill_coefficients(ws, dt, masses, const)
    load_state(ws, y)
    n = masses.shape[0]
    s = ws.state
    _initial_modes(s[Z, :n], s[VZ, :n], s[VX, :n], const.k_ground, const.b_ground, const.law, ws.modes[MODE])


STATUS_INACCURATE = 3
"""The run finished, but the step-doubling error estimate of its mean speed stayed above tolerance at the finest
step tried (see :func:`speed_tolerance`)."""
CAUSES[STATUS_INACCURATE] = "inaccurate: the mean speed's error estimate stays above tolerance"
STATUS_NAMES = {
    STATUS_OK: "ok",
    STATUS_DIVERGED: "diverged",
    STATUS_SINGULAR: "diverged",
    STATUS_INACCURATE: "inaccurate",
}


class FastOutcome(NamedTuple):
    """What :func:`fast_simulation` yields: how it ended and the finest run's summary."""

    status: int
    """The finest run's status, or :data:`STATUS_INACCURATE` if its check failed."""
    run: RunSummary
    """The finest run (the one whose samples were saved)."""
    linear_solves: int
    """Linear solves of every run, the check's included."""
    n_steps: int
    """Steps of the finest run."""
    dt: float
    """Step of the finest run, s."""
    speed_error_estimate: float
    """Step-doubling estimate of the mean speed's error, m/s (NaN without the check)."""
    max_rod_angle: float
    """Largest angle of a rod from +x over the finest run, rad."""
    demand_sums: np.ndarray
    """The actuators' raw demand sums over the finest run (:mod:`wormsim.demands`), shape (4, N-2)."""


SPEED_FLOOR = 1e-9
"""m/s: mean speeds and error estimates below this are zero to the integrator's resolution (30 nm over 30 s)."""


def speed_tolerance(speed: float, speed_rtol: float, speed_atol: float) -> float:
    """What the step-doubling check accepts as the mean speed's error, m/s:
    ``max(rtol |v|, min(atol, |v| / 2), SPEED_FLOOR)``.

    The absolute part is capped at half the speed, so an estimate larger than the speed is never accepted
    (with ``check_rtol < 1``), except where both are below :data:`SPEED_FLOOR`: a worm that does not move.
    """
    return max(speed_rtol * abs(speed), min(speed_atol, 0.5 * abs(speed)), SPEED_FLOOR)


def fast_simulation(
    y0: np.ndarray,
    masses: np.ndarray,
    base_lengths: np.ndarray,
    pres: Prescribed,
    const: ModelConstants,
    n_steps: int,
    dt: float,
    window_start: float,
    out_every: int,
    settings: FastSettings,
    out_y: np.ndarray,
    out_mode: np.ndarray,
    y_end: np.ndarray,
) -> FastOutcome:
    """:func:`planar_run` (``settings.order``), with the step-doubling check of the mean speed
    (:func:`step_doubling`, if ``settings.check``).

    Plain Python around the compiled :func:`planar_run` (which releases the GIL): the loop costs
    microseconds, where compiling it with the kernel inlined three times would lengthen the first run's compile.
    """
    span = n_steps * dt - window_start
    body = PlanarBody(masses, base_lengths, pres)
    workspaces: dict[float, PlanarWorkspace] = {}  # by step: the finest run's holds the demands
    start_torque, start_rate = actuator_outputs_at(
        np.zeros(1), np.ascontiguousarray(y0[None, :]), base_lengths, pres, const
    )

    def run(step: float, steps: int, every: int, into_y: np.ndarray, into_mode: np.ndarray, end: np.ndarray):
        workspaces[step] = ws = make_workspace(masses.shape[0], const.contact_radius > 0.0)
        seed_demands(ws.demands, start_torque[0], start_rate[0])
        plan = RunPlan(dt=step, n_steps=steps, order=settings.order, window_start=window_start)
        return planar_run(ws, y0, body, const, plan, Samples(every, into_y, into_mode), end)

    def velocity(res: RunSummary) -> tuple[float, ...]:
        return ((res.com_end - res.com_window_start) / span,)

    checked = step_doubling(run, velocity, n_steps, dt, out_every, settings, out_y, out_mode, y_end)
    res = checked.run
    angle = math.acos(max(-1.0, min(1.0, res.min_rod_cos)))
    sums = workspaces[checked.dt].demands[:N_SUMS, : masses.shape[0] - 2].copy()
    return FastOutcome(
        checked.status,
        res,
        checked.linear_solves,
        checked.n_steps,
        checked.dt,
        checked.speed_error_estimate,
        angle,
        sums,
    )


class CheckedRun(NamedTuple):
    """What :func:`step_doubling` yields."""

    status: int
    """The finest run's status, or :data:`STATUS_INACCURATE` if its check failed."""
    run: Any
    """The finest run's summary (the one whose samples were saved)."""
    linear_solves: int
    """Linear solves of every run, the check's included."""
    n_steps: int
    """Steps of the finest run."""
    dt: float
    """Step of the finest run, s."""
    speed_error_estimate: float
    """Step-doubling estimate of the mean velocity's error (its norm), m/s; NaN without the check."""


def step_doubling(
    run: Callable[[float, int, int, np.ndarray, np.ndarray, np.ndarray], Any],
    velocity: Callable[[Any], tuple[float, ...]],
    n_steps: int,
    dt: float,
    out_every: int,
    settings: FastSettings,
    out_y: np.ndarray,
    out_mode: np.ndarray,
    y_end: np.ndarray,
) -> CheckedRun:
    """A fixed-step run with an optional step-doubling check of its mean velocity, for any fast kernel.

    ``run(dt, n_steps, out_every, out_y, out_mode, y_end)`` runs the kernel and returns its summary (with
    ``status`` and ``linear_solves``); ``velocity(summary)`` is its mean velocity over the window (one
    component for the planar worm, two in the ground plane for the spatial chain).  With ``settings.check``, the
    run is repeated at twice the step; the norm of the difference of the two velocities estimates the error of
    the finer one (it equals that error at first order and is three times it at second: safe either way).
    While it exceeds :func:`speed_tolerance` of the velocity's norm the step is halved, up to
    ``settings.max_refinements`` times; samples and ``y_end`` are those of the finest run.
    """
    res = run(dt, n_steps, out_every, out_y, out_mode, y_end)
    solves = res.linear_solves
    status = res.status
    estimate = math.nan
    if settings.check and status == STATUS_OK:
        coarse = run(2.0 * dt, n_steps // 2, 0, out_y[:0], out_mode[:0], np.empty_like(y_end))
        solves += coarse.linear_solves
        v_coarse = velocity(coarse) if coarse.status == STATUS_OK else None
        level = 0
        while True:
            v = velocity(res)
            if v_coarse is None:
                estimate = math.inf
            else:
                estimate = math.hypot(*(a - b for a, b in zip(v, v_coarse, strict=True)))
            if estimate <= speed_tolerance(math.hypot(*v), settings.speed_rtol, settings.speed_atol):
                break
            if level == settings.max_refinements:
                status = STATUS_INACCURATE
                break
            level += 1
            v_coarse = v
            n_steps *= 2
            dt *= 0.5
            out_every *= 2
            res = run(dt, n_steps, out_every, out_y, out_mode, y_end)
            solves += res.linear_solves
            if res.status != STATUS_OK:
                status = res.status
                break
    return CheckedRun(status, res, solves, n_steps, dt, estimate)


def step_count(t_end: float, dt: float) -> tuple[int, float]:
    """An even number of fixed steps, and the step dividing ``t_end`` exactly (at most ``dt``).

    Even, so that the step-doubling check can run at twice the step.
    """
    n_steps = max(2, math.ceil(t_end / dt - 1e-9))
    n_steps += n_steps % 2
    return n_steps, t_end / n_steps


@dataclass(frozen=True)
class FastSettings:
    """Settings of the fast integrator (the ``[solver]`` keys it reads)."""

    dt: float = 4e-3
    """Largest step, s (the step used divides ``t_end`` into an even number of steps)."""
    order: int = 2
    """2: BDF2 (an Euler step after each mode change); 1: implicit Euler throughout."""
    check: bool = True
    """Estimate the mean speed's error by step doubling and refine the step while it is too large."""
    speed_rtol: float = 0.01
    speed_atol: float = 1e-3
    """m/s; see :func:`speed_tolerance`."""
    max_refinements: int = 4

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ValueError(f"the fast integrator's order must be 1 (implicit Euler) or 2 (BDF2), not {self.order}")

    @classmethod
    def from_params(cls, params: Params) -> FastSettings:
        s = params.solver
        return cls(s.dt, s.order, s.check, s.check_rtol, s.check_atol, s.max_refinements)


def sample_steps(t_end: float, settings: FastSettings, output_dt: float) -> tuple[int, float, int, int]:
    """Steps, step size, sampling stride and number of samples of a run with samples every ``output_dt``.

    Samples are taken at step times, every ``round(output_dt / step)`` steps and at ``t_end``; known before the
    run (refinements of the check halve the step and double the stride, so the count stays).
    """
    n_steps, h = step_count(t_end, settings.dt)
    out_every = max(1, min(n_steps, round(output_dt / h)))
    samples = n_steps // out_every + 1 + (1 if n_steps % out_every else 0)
    return n_steps, h, out_every, samples


class OutputPlan(NamedTuple):
    """The steps of a fast run and the arrays its samples and end state go into (:func:`output_plan`)."""

    n_steps: int
    dt: float
    """s."""
    out_every: int
    """A sample every ``out_every`` steps (0: metrics only)."""
    samples: int
    out_y: np.ndarray
    """(samples, state size)."""
    out_mode: np.ndarray
    """(samples, N) int."""
    y_end: np.ndarray
    """(state size,)."""


def output_plan(
    t_end: float, settings: FastSettings, output_dt: float | None, state_size: int, n_nodes: int
) -> OutputPlan:
    """Steps and sample arrays of a fast run of ``t_end``: samples every ``output_dt`` (:func:`sample_steps`), or
    none at all without it (metrics only: no series is allocated)."""
    if output_dt is None:
        n_steps, dt = step_count(t_end, settings.dt)
        out_every, samples = 0, 0
    else:
        n_steps, dt, out_every, samples = sample_steps(t_end, settings, output_dt)
    return OutputPlan(
        n_steps,
        dt,
        out_every,
        samples,
        np.empty((samples, state_size)),
        np.empty((samples, n_nodes), dtype=np.int64),
        np.empty(state_size),
    )


def run_fast(
    model: WormModel,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    settings: FastSettings,
    output_dt: float | None = None,
) -> tuple[FastOutcome, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run :func:`fast_simulation` on ``model``; raises nothing, the outcome's status says how it ended.

    Parameters
    ----------
    model : WormModel
        With the built-in drive and rod lengths.
    y0 : ndarray, shape (4N+5,)
    t_end, window_start : float
        Duration and start of the mean-speed window, s.
    settings : FastSettings
    output_dt : float, optional
        Spacing of the saved samples; ``None`` saves none (metrics only: no series is allocated).

    Returns
    -------
    outcome : FastOutcome
    t : ndarray, shape (S,)
        Sample times (empty without ``output_dt``).
    y : ndarray, shape (S, 4N+5)
    mode : ndarray of int64, shape (S, N)
    y_end : ndarray, shape (4N+5,)
        The state where the run stopped.
    """
    if model.custom:
        raise ValueError("the fast integrator takes the built-in drive and rod lengths only; use 'reference'")
    y0 = np.asarray(y0, dtype=float)
    plan = output_plan(t_end, settings, output_dt, y0.size, model.n_nodes)
    outcome = fast_simulation(
        y0,
        model.masses,
        model.base_lengths,
        model.prescribed,
        model.const,
        plan.n_steps,
        plan.dt,
        window_start,
        plan.out_every,
        settings,
        plan.out_y,
        plan.out_mode,
        plan.y_end,
    )
    times = sample_times(plan.samples, plan.out_every * plan.dt, t_end)
    return outcome, times, plan.out_y, plan.out_mode, plan.y_end


def sample_times(samples: int, spacing: float, t_end: float) -> np.ndarray:
    """Times of ``samples`` samples ``spacing`` apart from 0, the last at ``t_end``, shape (samples,)."""
    t = np.minimum(np.arange(samples, dtype=float) * spacing, t_end)
    if samples:
        t[-1] = t_end
    return t


def failure_cause(outcome: FastOutcome, causes: dict[int, str] = CAUSES) -> str:
    """Why a run did not end with :data:`STATUS_OK`, in one line (without the time); ``causes`` by status."""
    cause = causes[outcome.status].format(MAX_LENGTH_ERROR)
    if outcome.status == STATUS_INACCURATE:
        cause += f" ({outcome.speed_error_estimate:.3g} m/s at dt = {outcome.dt:.3g} s)"
    return cause


def fast_trajectory(
    outcome: Any,
    t: np.ndarray,
    out_y: np.ndarray,
    out_mode: np.ndarray,
    y_end: np.ndarray,
    work_start: int,
    coms: tuple[tuple[float, float], tuple[float, float], tuple[float, float]],
    causes: dict[int, str] = CAUSES,
) -> Trajectory:
    """A fast run's samples and summary as a :class:`Trajectory` (either kernel's outcome).

    ``work_start``: index of the first work in the state; ``coms``: the centre of mass ``(x, y)`` at the start,
    the window's start and the end.

    Raises
    ------
    InaccurateError, SimulationError
        If the run did not end with :data:`STATUS_OK` (:func:`failure_cause` says why).
    """
    run = outcome.run
    if outcome.status == STATUS_INACCURATE:
        raise InaccurateError(run.t_stop, failure_cause(outcome, causes))
    if outcome.status != STATUS_OK:
        raise SimulationError(run.t_stop, failure_cause(outcome, causes))
    traj = Trajectory(t, out_y, out_mode.astype(np.int8))
    traj.y_end = y_end
    (traj.com_start, traj.com_y_start), (traj.com_window_start, traj.com_y_window_start) = coms[0], coms[1]
    traj.com_end, traj.com_y_end = coms[2]
    traj.work_end = y_end[work_start:].copy()
    traj.max_length_error, traj.max_rate_error = run.max_length_error, run.max_rate_error
    traj.stick_events, traj.slip_events, traj.contact_switches = run.stick_events, run.slip_events, run.contact_switches
    traj.n_steps, traj.n_rhs = outcome.n_steps, outcome.linear_solves
    traj.dt, traj.speed_error_estimate = outcome.dt, outcome.speed_error_estimate
    traj.max_rod_angle = outcome.max_rod_angle
    traj.demand_sums, traj.demand_duration = outcome.demand_sums, run.t_stop
    return traj


def integrate_fast(
    model: WormModel,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    settings: FastSettings,
    output_dt: float | None = None,
) -> Trajectory:
    """:func:`run_fast`, packaged as a :class:`Trajectory`.

    Raises
    ------
    SimulationError
        If the run diverges, or (with the check) its error estimate stays above tolerance.
    ValueError
        For Python control or rod-length functions, which only the reference integrator takes.
    """
    outcome, t, out_y, out_mode, y_end = run_fast(model, y0, t_end, window_start, settings, output_dt)
    run = outcome.run
    coms = ((run.com_start, 0.0), (run.com_window_start, 0.0), (run.com_end, 0.0))
    return fast_trajectory(outcome, t, out_y, out_mode, y_end, 4 * model.n_nodes, coms)
