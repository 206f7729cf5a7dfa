"""The fast integrator's compiled step and run loop, for a chain of point masses in the plane or in space.

The chain moves along two node axes (x and z: the planar worm, :class:`~wormsim.model.WormModel`) or three (the
spatial one, :class:`~wormsim.spatial.worm.SpatialWorm`); the axes are part of the workspace's type
(:attr:`Workspace.axes`), so each dimension compiles a step of its own from the same code, and the planar step
has neither y nor the lateral angles (``K``, the bending angles per joint, is 1 in the plane and 2 in space:
:func:`bends`).

One step from ``t`` to ``t + h`` solves for the new node velocities ``v+`` (shape (3, N)) of
``P+ = Ph + c v+`` and ``m (v+ - vh) / c = F(P+, v+)``, BDF2 (``Ph = (4 P - P_old) / 3``, ``c = 2h/3``)
after a step without mode changes and implicit Euler (``Ph = P``, ``c = h``) otherwise, with

* every bending angle of every joint implicit: ``tau+ = k (psi(Pp) + G (P+ - Pp) - psi0(t+h)) + b G v+``
  (under the torque law ``k (psi(Pp) + G (P+ - Pp)) + b G v+ - tau_act(t+h)``,
  :func:`wormsim.forces.joint_torque`; the servo's limits linearised, :func:`wormsim.forces.servo_linearisation`),
  linearised about the predicted ``Pp`` (:func:`wormsim.spatial.geometry.bend_joints`);
* the Kelvin-Voigt ground implicit in ``z``;
* friction implicit: a stuck node holds its ground-plane velocity at zero (the friction force is the
  multiplier); a sliding one feels its law (along x in the plane, the anisotropic law in space) linearised about
  ``v_lin``, ``F(v+) ~ F(v_lin) - D (v+ - v_lin)`` (:func:`~wormsim.spatial.friction.friction_linearised`),
  re-linearised about ``v+`` (a Newton step) where that is off by more than :data:`NEWTON_TOL` of ``mu F_n``;
  ``v_lin`` starts at the predicted velocity (smooth law) or the last step's ``v+`` (Coulomb);
* the rods rigid, ``|Ph + c r'+|^2 = L(t+h)^2`` linearised about the midpoint of the step, so each step lands on
  the constraint to O(h^3);
* the self-contact (``body.radius > 0``): the touching pairs found at the state the step lands on without
  forces, each push implicit for its pair alone (:func:`~wormsim.selfcontact.add_self_contact`: stable at any
  step), then corrected at the solved state until implicit with the rest of the step
  (:func:`~wormsim.selfcontact.correct_contact`, :data:`~wormsim.selfcontact.CONTACT_TOL`).

Eliminating ``v+`` through the inverse ``W`` of the per-node mass-ground-friction matrix (a block in the ground
plane, a scalar in ``z``) leaves an SPD system in the rod multipliers and the ``K`` joint torque increments of
every joint.  Interleaved along the body (:func:`node_row`) it is banded with half-bandwidth ``3K + 1``
(:func:`band_width`: 4 in the plane, 7 in space), and a banded ``L D L^T`` solves it in O(N).  Contact and
stick/slip modes are settled per step by an active-set loop: contact while ``z+ < 0`` and ``F_n+ > 0``; a
sliding node whose velocity turns against its linearisation direction sticks (Coulomb); a stuck node whose
holding force leaves its static ellipse slides in its slip direction
(:func:`~wormsim.spatial.friction.slip_direction`), the worst first.  A pass after a change solves the planar chain's
system again only from the first row the change reaches (:func:`banded_solve`), so that a long chain, where more
nodes change mode per step, pays less per pass.  A mode change is a kink in time that no
fixed step resolves; the Euler step that follows it keeps BDF2's history from carrying the kink on.  Positions and
velocities are then projected onto the rods (one Gauss-Newton step each, as in RATTLE:
:func:`~wormsim.kinematics.project_rods`), so no drift accumulates and no Baumgarte terms are needed; in space each
rod's lateral-axis memory is set to its axis (the reference integrator lets it follow at a finite rate; only its
sign matters).

Everything in the step loop is allocation-free; the workspace is made once per run (:func:`make_workspace`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from wormsim import contact, forces
from wormsim.chain import (
    SPATIAL_AXES,
    WAVE_AMPLITUDE,
    WAVE_OFFSET,
    WAVE_OMEGA,
    WAVE_PHASE,
    WAVE_SHAPE,
    WAVE_SOFT_START,
    WAVE_THETA,
    ChainBody,
    ChainModel,
    axes_of,
)
from wormsim.contact import AIR, SLIP_FORWARD, SMOOTH, STICK, count_mode_changes
from wormsim.demands import SUM_ROWS, close_demands, record_demands
from wormsim.dynamics import AngleLaw, ChainConstants, angle_law
from wormsim.forces import servo_linearisation, travelling_wave_rotation_into
from wormsim.gravity import NORMAL, X, Y, gravity_forces_into
from wormsim.jit import INTERNAL_KERNEL, KERNEL, PHASE, inlined
from wormsim.kinematics import (
    LAST_X,
    LAST_Z,
    PROJECTION_ROWS,
    ROD_ANGLE,
    RodArrays,
    bend_planar_joints,
    centre_of_mass,
    heading_cosine,
    node_axes,
    project_rods,
    rod_length_wave_into,
)
from wormsim.model import POSITIVE_WORK
from wormsim.selfcontact import (
    CONTACT_FORCE,
    CONTACT_ROWS,
    WITH_SELF_CONTACT,
    corrected_self_contact,
    self_contact_pushes,
    sweep_block,
    touch_block,
)
from wormsim.solvers.banded import back_substitute, factor_row, identity_row
from wormsim.spatial.friction import (
    LIN_DXX,
    LIN_DXY,
    LIN_DYY,
    LIN_FX,
    LIN_FY,
    LIN_ROWS,
    LIN_START_X,
    LIN_START_Y,
    LIN_VX,
    LIN_VY,
    is_planar,
    linearisation_off,
    linearise_friction,
    linearise_smooth_friction,
    relinearise_friction,
    slip_direction,
    static_excess,
)
from wormsim.spatial.geometry import FRAME_ROWS, MAX_LATERAL_BEND, bend_joints, rod_frame
from wormsim.spatial.model import N_QUADRATURES, STOP_SPEED

kelvin_voigt = inlined(contact.kelvin_voigt, **INTERNAL_KERNEL)
touches = inlined(contact.touches, **INTERNAL_KERNEL)
static_friction_excess = inlined(contact.static_friction_excess, **INTERNAL_KERNEL)
joint_torque = inlined(forces.joint_torque, **INTERNAL_KERNEL)
muscle_power = inlined(forces.muscle_power, **INTERNAL_KERNEL)
actuator_torque = inlined(forces.actuator_torque, **INTERNAL_KERNEL)

STATUS_OK = 0
STATUS_DIVERGED = 1
"""The rods' length error passed :data:`MAX_LENGTH_ERROR`, or the state became non-finite."""
STATUS_SINGULAR = 2
"""The step's linear system was not positive definite (non-finite or degenerate state)."""
STATUS_SINGULAR_CONFIGURATION = 4
"""A lateral bend of :data:`~wormsim.spatial.geometry.MAX_LATERAL_BEND` or more, or a vertical body tangent of a node
in contact under direction-dependent friction."""
CAUSES = {
    STATUS_DIVERGED: "diverged: rod length error beyond {:g} or a non-finite state",
    STATUS_SINGULAR: "diverged: the step's linear system is not positive definite",
    STATUS_SINGULAR_CONFIGURATION: (
        "singular configuration: a lateral bend of 85 deg or more, or a vertical body tangent under "
        "direction-dependent friction"
    ),
}
"""Why a run stopped, by status (a ``{:g}`` takes :data:`MAX_LENGTH_ERROR`)."""
MAX_LENGTH_ERROR = 0.05
MAX_CHANGES = 3  # mode changes a node may make within one step
ACTUATOR_WORK, DAMPING_WORK, GROUND_WORK, FRICTION_WORK = range(4)
"""Entries of the works (``ws.work``, with :data:`~wormsim.model.POSITIVE_WORK`): the energy balance's."""


@njit(**INTERNAL_KERNEL, inline="always")
def bends(ws: Workspace) -> int:
    """``K``, the bending angles of a joint: 1 in the plane (about y), 2 in space (the vertical and the lateral
    angle); the dimension less one.  ``len(ws.axes)``: a constant of each compiled step, so the planar step has
    neither the lateral angles' code nor their rows in the system."""
    return len(ws.axes) - 1


@njit(**INTERNAL_KERNEL, inline="always")
def band_width(k: int) -> int:
    """Half-bandwidth of the interleaved (rods, joints) system of ``k`` angles per joint, ``3k + 1`` (7 in space, 4
    in the plane); also the row of the first rod's multiplier: the rows before it are identity rows (the missing
    unknowns of node 0 and padding), so that every other row has a full band (:func:`banded_solve`)."""
    return 3 * k + 1


@njit(**INTERNAL_KERNEL, inline="always")
def node_row(k: int, p: int) -> int:
    """First row of node ``p``'s ``3k + 2`` unknowns in the system: rod ``a``'s multiplier is row ``(k + 1) a +
    band_width(k)``, joint ``a``'s increments the ``k`` rows after it, and node ``p`` touches joint ``p - 2``'s
    increments, rod ``p - 1``, joint ``p - 1``'s, rod ``p``, joint ``p``'s."""
    return (k + 1) * p + k


@njit(**INTERNAL_KERNEL, inline="always")
def slot_rod_in(k: int) -> int:
    """Slot of the rod ending at a node (``p - 1``) among its unknowns (:func:`node_row`): after joint ``p - 2``'s
    ``k`` increments.  A slot's index is also how far left of the node's first row it lies."""
    return k


@njit(**INTERNAL_KERNEL, inline="always")
def slot_rod_out(k: int) -> int:
    """Slot of the rod starting at a node (``p``)."""
    return 2 * k + 1


@njit(**INTERNAL_KERNEL, inline="always")
def slot_joint(k: int, offset: int, angle: int) -> int:
    """Slot of the increment of angle ``angle`` of joint ``p - offset`` (``offset`` 2, 1 or 0) at node ``p``."""
    return (2 - offset) * (k + 1) + angle


W_XX, W_XY, W_YY, W_NORMAL, WEIGHT_ROWS = 0, 1, 2, 3, 4
"""Rows of ``ws.weight``: ``W``'s ground-plane block (symmetric) and its normal part."""
ROD_H, ROD_MID, ROD_LIN, ROD_ROWS = range(4)
"""Blocks of ``ws.rods``: the rods at ``Ph``, at the midpoint of the predicted step, and at the joints'
linearisation point."""
LENGTH, LENGTH_RATE, LENGTH_ACCEL, INV_2L2, TARGET, ROD_SCALAR_ROWS = range(6)
"""Rows of ``ws.rod_scalars``: the rod lengths at ``t + h`` and their first two derivatives (eq. 10), ``1 / (2
L^2)``, and the targets of the linearised constraints."""
(
    ANGLE_V,
    ANGLE_L,
    EXCESS_V,
    EXCESS_L,
    EXCESS_SLOPE_V,
    EXCESS_SLOPE_L,
    INV_JOINT_C_V,
    INV_JOINT_C_L,
    JOINT_ON_V,
    JOINT_ON_L,
    ACT_TORQUE_V,
    ACT_TORQUE_L,
    ACT_POWER_V,
    ACT_POWER_L,
    RATE_P_V,
    RATE_P_L,
    TORQUE_V,
    TORQUE_L,
    ANGLE_ROWS,
) = range(19)
"""Rows of ``ws.angles``, each for the vertical (``_V``) and the lateral (``_L``) angle of every joint: the angle
at the linearisation point; what the servo's limits add to the torque this step, ``EXCESS + EXCESS_SLOPE psi'``
(:func:`~wormsim.forces.servo_linearisation`); the inverse of the torque's implicit coefficient in the angle's
rate (``1 / (b + c k)`` without limits; 0 where there is none: that unknown is an identity row) and 1 where there
is one (``JOINT_ON``); the torque the actuator delivers and its power ``tau psi'`` at the step's sample time
(:mod:`wormsim.demands`); the angle's rate ``G vp`` at the predicted velocities; the explicit spring torque
(:func:`joint_forces`)."""
PSI0_V, PSI0_RATE_V, PSI0_L, PSI0_RATE_L = range(4)
"""Rows of ``ws.rest`` from ``REST_NOW`` (at ``t``) or ``REST_NEXT`` (at ``t + h``): the rest angle (or the
torque command) of the vertical and the lateral wave and their rates."""
REST_NOW, REST_NEXT = 0, 4
GRAD_A_V, GRAD_B_V, GRAD_A_L, GRAD_B_L = range(4)
"""Rows of a joint's gradients ``ws.grad[j]`` (4, 3): its vertical angle's in its first and its second rod, then
its lateral angle's (:func:`~wormsim.spatial.geometry.bend_joints`)."""
MODE, MODE_START, CHANGES, MODE_ROWS = range(4)
"""Rows of ``ws.modes``: each node's mode at ``t + h``, at ``t``, and its changes within the step."""
SIN_V, COS_V, SIN_L, COS_L, ROTATION_ROWS = range(5)
"""Entries of ``ws.wave_rotation``: ``sin, cos`` of the vertical and of the lateral wave's ``theta``."""


class RunPlan(NamedTuple):
    """How a fixed-step run goes (:func:`chain_run`)."""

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


class StepReport(NamedTuple):
    """What one step yields besides the new state in its workspace (:func:`chain_step`)."""

    status: int
    """:data:`STATUS_OK`, :data:`STATUS_DIVERGED` (by the length error), :data:`STATUS_SINGULAR` or
    :data:`STATUS_SINGULAR_CONFIGURATION`."""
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


@njit(**INTERNAL_KERNEL, inline="always")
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


@njit(**INTERNAL_KERNEL, inline="always")
def add_actuator_work(
    work: np.ndarray, report: StepReport, t_sample: float, t_power: float, power_last: float, positive_last: float
) -> None:
    """The actuators' net and positive work over a step into ``work`` (``ACTUATOR_WORK``, ``POSITIVE_WORK``), by
    the trapezoidal rule between their power sampled at ``t_power`` (``power_last``, ``positive_last``) and the
    step's sample at ``t_sample`` (``t + h`` in BDF2 steps, ``t`` in Euler steps)."""
    work[ACTUATOR_WORK] += 0.5 * (t_sample - t_power) * (report.actuator_power + power_last)
    work[POSITIVE_WORK] += 0.5 * (t_sample - t_power) * (report.positive_power + positive_last)


@njit(**INTERNAL_KERNEL, inline="always")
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


class Workspace(NamedTuple):
    """Every array the step works on, made once per run (:func:`make_workspace`); shapes for ``N`` nodes and ``K``
    bending angles per joint (:func:`bends`)."""

    axes: tuple[int, ...]
    """The node axes the step moves, :data:`PLANAR_AXES` or :data:`SPATIAL_AXES`: their number is the dimension,
    part of the workspace's type, so each dimension compiles a step of its own."""
    self_contact: tuple[bool, ...]
    """:data:`~wormsim.selfcontact.WITH_SELF_CONTACT` where the workspace has the self-contact's blocks, else
    ``()``: part of the workspace's type, so that a step without self-contact compiles none of its code
    (:func:`~wormsim.selfcontact.self_contact_pushes`)."""
    pos: np.ndarray
    """Node positions at ``t`` (3, N), then at ``t + h``."""
    vel: np.ndarray
    """Node velocities (3, N)."""
    pos_old: np.ndarray
    """Positions one step back (3, N)."""
    vel_old: np.ndarray
    pos_h: np.ndarray
    """The step's history part ``Ph`` (3, N)."""
    vel_h: np.ndarray
    vel_p: np.ndarray
    """Predicted ``v+`` (3, N)."""
    momentum: np.ndarray
    """``m vh / c`` plus the explicit forces (3, N)."""
    rhs: np.ndarray
    """Right-hand side ``b`` of each node's equation (3, N)."""
    vel_new: np.ndarray
    """``v+`` (3, N)."""
    weight: np.ndarray
    """``W`` per node, rows ``W_XX .. W_NORMAL`` (4, N)."""
    lin: np.ndarray
    """Friction linearisation per node, rows ``LIN_VX .. LIN_START_Y`` (9, N)."""
    tangent: np.ndarray
    """Unit ground-plane body tangents (2, N)."""
    normal: np.ndarray
    """Normal force friction is scaled by (N,)."""
    holding: np.ndarray
    """Friction force of each node after the step (static for stuck nodes) (2, N)."""
    rods: np.ndarray
    """Rod vectors, blocks ``ROD_H, ROD_MID, ROD_LIN`` (3, 3, N-1)."""
    rod_scalars: np.ndarray
    """Rows ``LENGTH .. TARGET`` (5, N-1)."""
    directors: np.ndarray
    """The rods' lateral-axis memories (3, N-1)."""
    grad: np.ndarray
    """Gradients of each joint's angles in its two rods (:func:`~wormsim.spatial.geometry.bend_joints`)
    (N-2, 4, 3)."""
    frames: np.ndarray
    """The rods' frames and the joints' angle arguments (:func:`~wormsim.spatial.geometry.bend_joints`'s scratch)
    (FRAME_ROWS, N-1)."""
    angles: np.ndarray
    """Per joint, rows ``ANGLE_V .. TORQUE_L`` (18, N-2)."""
    rest: np.ndarray
    """Rest angles (or torque commands) and their rates, rows ``PSI0_V .. PSI0_RATE_L`` from ``REST_NOW`` at ``t``
    and from ``REST_NEXT`` at ``t + h`` (8, N-2)."""
    directions: np.ndarray
    """Direction of each of a node's ``3K + 2`` unknowns in its equation (N, 3K + 2, 3)."""
    band: np.ndarray
    """The banded system, ``band[i, d] = A[i, i - d]`` (S, 3K + 2)."""
    system_rhs: np.ndarray
    """The system's right-hand side, then its forward substitution ``L^-1 rhs`` (S,), which a solve after a
    mode change keeps for the rows before the first that changed."""
    solution: np.ndarray
    """The system's solution (S,)."""
    inv_pivot: np.ndarray
    """``1 / D`` of the factorisation (S,)."""
    band_scratch: np.ndarray
    """Scratch of :func:`banded_solve` (3K + 2,)."""
    modes: np.ndarray
    """Rows ``MODE, MODE_START, CHANGES`` (3, N) int."""
    projection: np.ndarray
    """Projection scratch, rows ``LAM .. OFF_DIAG`` (4, N-1)."""
    work: np.ndarray
    """The works of the balance, ``ACTUATOR_WORK .. FRICTION_WORK``, and the positive actuator work (5,)."""
    wave_rotation: np.ndarray
    """``SIN_V .. COS_L`` (4,) (:func:`set_wave_rotation`)."""
    demands: np.ndarray
    """The actuators' demands so far, the vertical angles' then the lateral's
    (:data:`wormsim.demands.SUM_ROWS`, 2 (N-2))."""
    contact: np.ndarray
    """The self-contact's blocks (:func:`~wormsim.selfcontact.self_contact`), rows ``CONTACT_POS ..
    CONTACT_CHANGE`` (15, N); (15, 1) without self-contact."""
    touching: np.ndarray
    """The touching pairs' records (:func:`~wormsim.selfcontact.touch_block`)."""
    sweep: np.ndarray
    """The broad phase's (:func:`~wormsim.selfcontact.sweep_block`), kept from step to step (4, max(N-1, P)) int;
    (4, 1) without self-contact."""


def make_workspace(n: int, self_contact: bool = False, axes: tuple[int, ...] = SPATIAL_AXES) -> Workspace:
    """A workspace for ``n`` nodes moving along ``axes`` (:data:`PLANAR_AXES` or :data:`SPATIAL_AXES`);
    ``self_contact``: with the self-contact's blocks (``body.radius > 0``)."""
    nr, nj = n - 1, max(n - 2, 0)
    k = len(axes) - 1
    width = 3 * k + 1
    size = (k + 1) * n + width  # node n - 1's last unknown is row size - 1
    nodes = lambda rows: np.zeros((rows, n))  # noqa: E731
    return Workspace(
        axes=tuple(axes),
        self_contact=WITH_SELF_CONTACT if self_contact else (),
        pos=nodes(3),
        vel=nodes(3),
        pos_old=nodes(3),
        vel_old=nodes(3),
        pos_h=nodes(3),
        vel_h=nodes(3),
        vel_p=nodes(3),
        momentum=nodes(3),
        rhs=nodes(3),
        vel_new=nodes(3),
        weight=nodes(WEIGHT_ROWS),
        lin=nodes(LIN_ROWS),
        tangent=nodes(2),
        normal=np.zeros(n),
        holding=nodes(2),
        rods=np.zeros((ROD_ROWS, 3, nr)),
        rod_scalars=np.zeros((ROD_SCALAR_ROWS, nr)),
        directors=np.zeros((3, nr)),
        grad=np.zeros((nj, 4, 3)),
        frames=np.zeros((FRAME_ROWS, nr)),
        angles=np.zeros((ANGLE_ROWS, nj)),
        rest=np.zeros((2 * REST_NEXT, nj)),
        directions=np.zeros((n, width + 1, 3)),
        band=np.zeros((size, width + 1)),
        system_rhs=np.zeros(size),
        solution=np.zeros(size),
        inv_pivot=np.ones(size),
        band_scratch=np.zeros(width + 1),
        modes=np.zeros((MODE_ROWS, n), dtype=np.int64),
        projection=np.zeros((PROJECTION_ROWS, nr)),
        work=np.zeros(N_QUADRATURES),
        wave_rotation=np.zeros(ROTATION_ROWS),
        demands=np.zeros((SUM_ROWS, k * nj)),
        contact=np.zeros((CONTACT_ROWS, n if self_contact else 1)),
        sweep=sweep_block(n, self_contact),
        touching=touch_block(n, self_contact),
    )


class StepCoefficients(NamedTuple):
    """The formula of one step (implicit Euler or BDF2) and its implicit coefficients."""

    c: float
    """Factor of ``v+`` in ``P+ = Ph + c v+``, s."""
    history: float
    """Weight of ``P - P_old`` in ``Ph`` (0 or 1/3)."""
    extrapolation: float
    """Weight of ``v - v_old`` in the predicted velocity (0 or 1)."""
    predicted: float
    """1 where the joints are linearised about the predicted ``P+`` (BDF2), 0 about ``P`` (Euler)."""
    joint: tuple[float, float]
    """``b + c k`` of the vertical and of the lateral angles, N m s/rad."""
    ground: float
    """``b_g + c k_g``, N s/m."""


@njit(**INTERNAL_KERNEL)
def banded_solve(
    band: np.ndarray,
    inv_pivot: np.ndarray,
    rhs: np.ndarray,
    solution: np.ndarray,
    tmp: np.ndarray,
    axes: tuple[int, ...],
    first_group: int,
) -> bool:
    """Solve ``A x = rhs`` for the SPD system of :func:`assemble` (``ws.band``, ``ws.system_rhs``; ``x`` into
    ``solution``, ``ws.solution``) of a chain moving along ``axes`` (``ws.axes``: ``k = len(axes) - 1`` angles per
    joint, :func:`bends`): half-bandwidth ``w = 3k + 1`` (:func:`band_width`), given by its lower band ``band[i, d]
    = A[i, i - d]`` (shape (S, w + 1)), the first ``w`` rows identity rows (the padding, :func:`assemble`), then
    groups of ``k + 1`` rows (a rod's, its joint's ``k``).

    Row ``r`` of a group reaches ``2k + 1 + r`` left of the diagonal (rod ``a``'s row holds node ``a``'s outgoing rod,
    slot ``2k + 1`` of the node's first row; its joint's rows one further each), and the factor ``L`` stays within
    that profile.  ``L D L^T`` row by row (:func:`~wormsim.solvers.banded.factor_row`: unit ``L`` overwrites the
    band, ``inv_pivot = 1 / D``) with the forward substitution alongside, in place in ``rhs``, from group
    ``first_group`` on: the rows before it are those of the last solve, factored and substituted (a mode change at
    a node changes only the rows from its first unknown on, so the rows before give the same bits again).  Then
    the back substitution of every row (:func:`~wormsim.solvers.banded.back_substitute`); ``tmp``
    (``ws.band_scratch``) is scratch.  The reaches are constants of each compiled solve (the factor's loops then
    have constant bounds).  Returns False if a pivot is not positive (the solution is then garbage).
    """
    k = len(axes) - 1
    size = band.shape[0]
    width = band_width(k)
    reach = slot_rod_out(k)
    for i in range(width):
        inv_pivot[i] = 1.0 / band[i, 0]
    positive = True
    for group in range(first_group, (size - width) // (k + 1)):
        i = width + (k + 1) * group
        positive &= factor_row(band, inv_pivot, rhs, tmp, i, reach)
        positive &= factor_row(band, inv_pivot, rhs, tmp, i + 1, reach + 1)
        if k == 2:
            positive &= factor_row(band, inv_pivot, rhs, tmp, i + 2, reach + 2)
    if not positive:
        return False
    for i in range(size):  # the forward substitution kept for the next solve's first rows
        solution[i] = rhs[i]
    back_substitute(band, inv_pivot, solution, size, width)
    return True


@njit(**INTERNAL_KERNEL, inline="always")
def predict(ws: Workspace, history: float, extrapolation: float) -> None:
    """``Ph``, ``vh`` and the predicted velocity (increments, so that ``P == P_old`` gives ``Ph == P`` exactly)."""
    for d in node_axes(ws):
        for p in range(ws.pos.shape[1]):
            ws.pos_h[d, p] = ws.pos[d, p] + history * (ws.pos[d, p] - ws.pos_old[d, p])
            ws.vel_h[d, p] = ws.vel[d, p] + history * (ws.vel[d, p] - ws.vel_old[d, p])
            ws.vel_p[d, p] = ws.vel[d, p] + extrapolation * (ws.vel[d, p] - ws.vel_old[d, p])


@njit(**PHASE)
def linearise_rods(ws: Workspace, c: float, predicted: float) -> None:
    """Rods at ``Ph``, their midpoints over the predicted step, the joints' linearisation rods and the targets
    ``(L(t+h)^2 - |r_h|^2) / c`` of the linearised constraints ``2 m . r'+ = target``."""
    lengths = ws.rod_scalars[LENGTH]
    target = ws.rod_scalars[TARGET]
    for a in range(ws.rods.shape[2]):
        size2 = 0.0
        for d in node_axes(ws):
            r = ws.pos_h[d, a + 1] - ws.pos_h[d, a]
            dp = c * (ws.vel_p[d, a + 1] - ws.vel_p[d, a])
            ws.rods[ROD_H, d, a] = r
            ws.rods[ROD_MID, d, a] = r + 0.5 * dp
            ws.rods[ROD_LIN, d, a] = r + predicted * dp
            size2 += r * r
        target[a] = (lengths[a] * lengths[a] - size2) / c


@njit(**INTERNAL_KERNEL, inline="always")
def joint_rate(ws: Workspace, vel: np.ndarray, j: int, angle: int) -> float:
    """``G v`` of angle ``angle`` (0 vertical, 1 lateral) of joint ``j``: its rate at the node velocities ``vel``
    (3, N), from the joint's gradients ``ws.grad[j]`` in its two rods (:func:`~wormsim.spatial.geometry.bend_joints`,
    :func:`~wormsim.kinematics.bend_planar_joints`)."""
    g = ws.grad[j]
    rate = 0.0
    for d in node_axes(ws):
        rate += g[GRAD_A_V + 2 * angle, d] * (vel[d, j + 1] - vel[d, j]) + g[GRAD_B_V + 2 * angle, d] * (
            vel[d, j + 2] - vel[d, j + 1]
        )
    return rate


@njit(**PHASE)
def joint_forces(ws: Workspace, masses: np.ndarray, const: ChainConstants, coef: StepCoefficients) -> float:
    """Gravity and the joints' explicit spring torques into ``ws.momentum``'s force part.

    Each joint's angles and gradients are taken at the linearisation rods; the spring torque is
    ``k (psi - psi0(t+h) - c_gvp G vp)`` under the angle law, ``k (psi - c_gvp G vp) - tau_act(t+h)`` under the
    torque law (:func:`~wormsim.forces.joint_torque`; its ``G v+`` part is implicit, through the joint's unknown;
    ``c_gvp`` is ``c`` in BDF2 steps, 0 in Euler steps).  The angles go to ``ws.angles``, with the implicit
    coefficients (``b + c k`` of each angle, ``coef.joint``), which a servo with limits changes: it takes the law on
    the branch of its line active at the predicted rate (:func:`~wormsim.forces.servo_linearisation`).  Returns
    ``max |psi_lat|`` (rad; 0 in the plane).
    """
    k = bends(ws)
    gravity_forces_into(ws.momentum, masses, const.gravity)
    if k == 1:
        bend_planar_joints(ws.rods[ROD_LIN], ws.directors, ws.frames[:2], ws.grad, ws.angles[ANGLE_V])
    else:
        bend_joints(ws.rods[ROD_LIN], ws.directors, ws.frames, ws.grad, ws.angles[ANGLE_V : ANGLE_L + 1])
    c_gvp = coef.c * coef.predicted
    largest = 0.0
    force = ws.momentum
    for angle in range(k):
        law = angle_law(const, angle)
        implicit_c = coef.joint[angle]
        limited = law.torque_limit < math.inf
        psi0 = ws.rest[REST_NEXT + PSI0_V + 2 * angle]
        for j in range(ws.grad.shape[0]):
            psi = ws.angles[ANGLE_V + angle, j]
            if angle == 1:
                largest = max(largest, abs(psi))
            rate = joint_rate(ws, ws.vel_p, j, angle)
            ws.angles[RATE_P_V + angle, j] = rate
            tau = joint_torque(psi - c_gvp * rate, 0.0, psi0[j], law.stiffness, 0.0, law.drive_law)
            implicit = implicit_c
            if limited:  # on the servo's branch at the predicted rate
                tau, implicit, ws.angles[EXCESS_V + angle, j], ws.angles[EXCESS_SLOPE_V + angle, j] = (
                    servo_linearisation(
                        tau, implicit_c, rate, psi0[j], law.drive_law, law.torque_limit, law.inv_speed_limit
                    )
                )
            ws.angles[INV_JOINT_C_V + angle, j] = 1.0 / implicit if implicit > 0.0 else 0.0
            ws.angles[JOINT_ON_V + angle, j] = 1.0 if implicit > 0.0 else 0.0
            ws.angles[TORQUE_V + angle, j] = tau
    for j in range(ws.grad.shape[0]):  # the pairs of forces, both angles' written out (no loop over them)
        g = ws.grad[j]
        tau_v = ws.angles[TORQUE_V, j]
        tau_l = ws.angles[TORQUE_L, j]
        for d in node_axes(ws):
            ga = tau_v * g[GRAD_A_V, d]
            gb = tau_v * g[GRAD_B_V, d]
            if k == 2:
                ga += tau_l * g[GRAD_A_L, d]
                gb += tau_l * g[GRAD_B_L, d]
            force[d, j] += ga
            force[d, j + 1] -= ga - gb
            force[d, j + 2] -= gb
    return largest


@njit(**PHASE)
def unknown_directions(ws: Workspace) -> None:
    """Each node's ``3K + 2`` unknowns' directions in its equation ``m v+ / c + sum_a u_a s_a = b``
    (:func:`node_row`): joint ``p-2``'s increments, rod ``p-1``, joint ``p-1``'s, rod ``p``, joint ``p``'s (zero
    where one does not exist, and for an increment whose torque has no implicit part this step: ``JOINT_ON`` 0)."""
    k = bends(ws)
    n = ws.directions.shape[0]
    nr = n - 1
    nj = ws.grad.shape[0]
    mid = ws.rods[ROD_MID]
    u, g, on = ws.directions, ws.grad, ws.angles
    for p in range(n):  # every entry written (a zero where its unknown does not exist): no pass to clear them
        for d in node_axes(ws):
            u[p, slot_rod_in(k), d] = 2.0 * mid[d, p - 1] if p >= 1 else 0.0
            u[p, slot_rod_out(k), d] = -2.0 * mid[d, p] if p < nr else 0.0
        for angle in range(k):
            a_row, b_row, on_row = GRAD_A_V + 2 * angle, GRAD_B_V + 2 * angle, JOINT_ON_V + angle
            s2, s1, s0 = slot_joint(k, 2, angle), slot_joint(k, 1, angle), slot_joint(k, 0, angle)
            f2 = on[on_row, p - 2] if p >= 2 else 0.0
            f1 = on[on_row, p - 1] if 1 <= p <= nj else 0.0
            f0 = on[on_row, p] if p < nj else 0.0
            for d in node_axes(ws):
                # P_{j+2} of joint j = p - 2: d psi / dP = d psi / d r_b
                u[p, s2, d] = g[p - 2, b_row, d] * f2 if p >= 2 else 0.0
                # P_{j+1} of joint j = p - 1: d/dr_a - d/dr_b
                u[p, s1, d] = (g[p - 1, a_row, d] - g[p - 1, b_row, d]) * f1 if 1 <= p <= nj else 0.0
                # P_j of joint j = p: -d/dr_a
                u[p, s0, d] = -g[p, a_row, d] * f0 if p < nj else 0.0


@njit(**PHASE)
def body_tangents(ws: Workspace) -> bool:
    """Unit ground-plane body tangents at the nodes from the linearisation rods (``P_{i+1} - P_{i-1}``; the end
    rods at the ends); False if one is undefined (a vertical chord)."""
    n = ws.tangent.shape[1]
    lin_rods = ws.rods[ROD_LIN]
    ok = True
    if bends(ws) == 1:  # along +x or -x: the sign of the chord's x
        for p in range(n):
            tx = (lin_rods[X, p - 1] if p >= 1 else 0.0) + (lin_rods[X, p] if p < n - 1 else 0.0)
            ws.tangent[X, p] = 1.0 if tx >= 0.0 else -1.0
            ok = ok and tx != 0.0
        return ok
    for p in range(n):
        tx = 0.0
        ty = 0.0
        if p >= 1:
            tx += lin_rods[X, p - 1]
            ty += lin_rods[Y, p - 1]
        if p < n - 1:
            tx += lin_rods[X, p]
            ty += lin_rods[Y, p]
        size = math.sqrt(tx * tx + ty * ty)
        if size > 0.0:
            ws.tangent[X, p] = tx / size
            ws.tangent[Y, p] = ty / size
        else:
            ws.tangent[X, p] = 1.0
            ws.tangent[Y, p] = 0.0
            ok = False
    return ok


@njit(**PHASE)
def start_friction(ws: Workspace, const: ChainConstants, ground: float) -> None:
    """Normal forces at the predicted velocity (``max(0, -k_g zh - (b_g + c k_g) z'p)``) and the friction's
    linearisation points: every node's predicted velocity (smooth law), each sliding node's solution of the last
    step (Coulomb)."""
    for p in range(ws.normal.shape[0]):
        mode = ws.modes[MODE, p]
        if mode != AIR:
            ws.normal[p] = max(0.0, kelvin_voigt(ws.pos_h[NORMAL, p], ws.vel_p[NORMAL, p], const.k_ground, ground))
        else:
            ws.normal[p] = 0.0
    if const.law == SMOOTH:  # every node has its point (of no force in the air), so that a landing has it too
        linearise_smooth_friction(ws.lin, ws.vel_p, ws.tangent, ws.normal, const)
        return
    for p in range(ws.normal.shape[0]):
        mode = ws.modes[MODE, p]
        if mode == AIR or mode == STICK:
            continue
        else:
            # along the velocity the last step solved for (before its projection, which may turn a slow node's
            # velocity around), unless that runs against the direction its friction was applied with: a node
            # out of mode changes (MAX_CHANGES) keeps its slide's direction, and sticks in this step's first pass
            vx, vy = ws.vel_new[X, p], ws.vel_new[Y, p]
            if not vx * ws.lin[LIN_VX, p] + vy * ws.lin[LIN_VY, p] > 0.0:
                vx, vy = ws.lin[LIN_VX, p], ws.lin[LIN_VY, p]
            linearise_friction(ws.lin, ws.tangent, ws.normal, p, vx, vy, const)
            ws.lin[LIN_START_X, p] = vx
            ws.lin[LIN_START_Y, p] = vy


@njit(**PHASE)
def node_systems(ws: Workspace, masses: np.ndarray, const: ChainConstants, c: float, ground: float, first: int) -> None:
    """Each node's ``W`` (the inverse of mass / c plus ground and friction damping) and right-hand side ``b``, from
    node ``first`` on (those before it kept from the last solve)."""
    for p in range(first, masses.shape[0]):
        m_c = masses[p] / c
        mode = ws.modes[MODE, p]
        for d in node_axes(ws):
            ws.rhs[d, p] = ws.momentum[d, p]
        if mode == AIR:
            ws.weight[W_XX, p] = 1.0 / m_c
            ws.weight[W_XY, p] = 0.0
            ws.weight[W_YY, p] = 1.0 / m_c
            ws.weight[W_NORMAL, p] = 1.0 / m_c
            continue
        ws.weight[W_NORMAL, p] = 1.0 / (m_c + ground)
        ws.rhs[NORMAL, p] -= const.k_ground * ws.pos_h[NORMAL, p]
        if mode == STICK:
            ws.weight[W_XX, p] = 0.0
            ws.weight[W_XY, p] = 0.0
            ws.weight[W_YY, p] = 0.0
            continue
        if bends(ws) == 1:  # the plane's x: a scalar
            ws.rhs[X, p] += ws.lin[LIN_FX, p] + ws.lin[LIN_DXX, p] * ws.lin[LIN_VX, p]
            ws.weight[W_XX, p] = 1.0 / (m_c + ws.lin[LIN_DXX, p])
            continue
        vx, vy, fx, fy = ws.lin[LIN_VX, p], ws.lin[LIN_VY, p], ws.lin[LIN_FX, p], ws.lin[LIN_FY, p]
        dxx, dxy, dyy = ws.lin[LIN_DXX, p], ws.lin[LIN_DXY, p], ws.lin[LIN_DYY, p]
        ws.rhs[X, p] += fx + dxx * vx + dxy * vy
        ws.rhs[Y, p] += fy + dxy * vx + dyy * vy
        axx, ayy = m_c + dxx, m_c + dyy
        det = axx * ayy - dxy * dxy
        ws.weight[W_XX, p] = ayy / det
        ws.weight[W_XY, p] = -dxy / det
        ws.weight[W_YY, p] = axx / det


@njit(**INTERNAL_KERNEL, inline="always")
def weighted_direction(w: np.ndarray, u: np.ndarray, p: int, a: int, planar: bool) -> tuple[float, float, float]:
    """``W u``: node ``p``'s ``W`` (``w[:, p]``: ``W_xx, W_xy, W_yy, W_zz``) times the direction of its unknown
    ``a``; ``planar``: of a planar chain (no y, a compile-time constant: :func:`bends`)."""
    wxx, wxy, wyy, wzz = w[W_XX, p], w[W_XY, p], w[W_YY, p], w[W_NORMAL, p]
    ux, uy, uz = u[p, a, X], u[p, a, Y], u[p, a, NORMAL]
    if planar:
        return wxx * ux, 0.0, wzz * uz
    return wxx * ux + wxy * uy, wxy * ux + wyy * uy, wzz * uz


@njit(**INTERNAL_KERNEL, inline="always")
def block_entry(wu: tuple[float, float, float], u: np.ndarray, p: int, c: int, planar: bool) -> float:
    """``u_a^T W u_c`` of node ``p``, from its weighted direction ``wu = W u_a`` (:func:`weighted_direction`)."""
    if planar:
        return wu[X] * u[p, c, X] + wu[NORMAL] * u[p, c, NORMAL]
    return wu[X] * u[p, c, X] + wu[Y] * u[p, c, Y] + wu[NORMAL] * u[p, c, NORMAL]


@njit(**INTERNAL_KERNEL, inline="always")
def block_rhs(wu: tuple[float, float, float], b: np.ndarray, p: int, planar: bool) -> float:
    """``u_a^T W b`` of node ``p`` (``b``: the nodes' right-hand sides, (3, N))."""
    if planar:
        return wu[X] * b[X, p] + wu[NORMAL] * b[NORMAL, p]
    return wu[X] * b[X, p] + wu[Y] * b[Y, p] + wu[NORMAL] * b[NORMAL, p]


@njit(**PHASE)
def gathered_row(ws: Workspace, i: int, first: int, wu: tuple, reach: tuple, width: int) -> None:
    """Row ``i`` of the system (``ws.band``, ``ws.solution``) from the nodes ``first, first + 1, ..`` that hold its
    unknown, as their unknowns ``reach[q]`` (``wu[q]``: :func:`weighted_direction` of each), entry ``d`` (up to the
    half-bandwidth ``width``) the sum of their terms ``u_a^T W u_{a - d}`` in node order (as a scatter of their
    blocks into a zeroed band adds them: the same bits)."""
    u = ws.directions
    for d in range(width + 1):
        v = 0.0
        for q in range(len(reach)):
            if d <= reach[q]:
                v += block_entry(wu[q], u, first + q, reach[q] - d, bends(ws) == 1)
        ws.band[i, d] = v
    r = 0.0
    for q in range(len(reach)):
        r += block_rhs(wu[q], ws.rhs, first + q, bends(ws) == 1)
    ws.system_rhs[i] = r


@njit(**PHASE)
def assemble(ws: Workspace, const: ChainConstants, first_rod: int) -> None:
    """The banded system ``U^T W U + C`` and its right-hand side ``U^T W b - e``: the sum over the nodes of their
    blocks ``u_a^T W u_c`` (:func:`node_row`), the rods' compliance and targets, the joints' ``1 / (b + c k)`` on the
    diagonal, identity rows where there is no unknown (the padding, the missing joints at the ends, an angle
    without an implicit part this step).

    Gathered row by row, each entry written once (:func:`gathered_row`): rod ``a``'s row holds node ``a``'s
    outgoing rod and node ``a + 1``'s incoming one; the row of joint ``a``'s angle holds its slot at nodes ``a``,
    ``a + 1`` and ``a + 2`` (:func:`slot_joint`).  No zeroing pass and no read-modify-write of the band.
    """
    k = bends(ws)
    band, sol = ws.band, ws.system_rhs
    w, u = ws.weight, ws.directions
    n = u.shape[0]
    lengths = ws.rod_scalars[LENGTH]
    first = band_width(k)
    if first_rod == 0:
        for i in range(first):
            identity_row(band, sol, i)
    rod_out, rod_in = slot_rod_out(k), slot_rod_in(k)
    for a in range(first_rod, n - 1):
        i = (k + 1) * a + first
        wu = (weighted_direction(w, u, a, rod_out, k == 1), weighted_direction(w, u, a + 1, rod_in, k == 1))
        gathered_row(ws, i, a, wu, (rod_out, rod_in), first)
        band[i, 0] += const.compliance * 4.0 * lengths[a] ** 2 * (w[W_NORMAL, a] + w[W_NORMAL, a + 1])
        sol[i] -= ws.rod_scalars[TARGET, a]
        for angle in range(k):
            row = i + 1 + angle
            if a >= n - 2 or not ws.angles[INV_JOINT_C_V + angle, a] > 0.0:  # no joint, or no implicit part
                identity_row(band, sol, row)
                continue
            reach = (slot_joint(k, 0, angle), slot_joint(k, 1, angle), slot_joint(k, 2, angle))
            wu3 = (
                weighted_direction(w, u, a, reach[0], k == 1),
                weighted_direction(w, u, a + 1, reach[1], k == 1),
                weighted_direction(w, u, a + 2, reach[2], k == 1),
            )
            gathered_row(ws, row, a, wu3, reach, first)
            band[row, 0] += ws.angles[INV_JOINT_C_V + angle, a]
    for i in range((k + 1) * (n - 1) + first, sol.shape[0]):  # past the last rod
        identity_row(band, sol, i)


@njit(**PHASE)
def new_velocities(ws: Workspace) -> None:
    """``v+ = W (b - U s)`` per node, and the holding force ``U s - b`` of the stuck nodes."""
    w = ws.weight
    for p in range(ws.directions.shape[0]):
        u = ws.directions[p]
        sx = 0.0
        sy = 0.0
        sz = 0.0
        k = bends(ws)
        first = node_row(k, p)
        for a in range(band_width(k) + 1):
            s = ws.solution[first + a]
            sx += u[a, X] * s
            if k == 2:
                sy += u[a, Y] * s
            sz += u[a, NORMAL] * s
        rx, ry, rz = ws.rhs[X, p] - sx, ws.rhs[Y, p] - sy, ws.rhs[NORMAL, p] - sz
        ws.vel_new[NORMAL, p] = w[W_NORMAL, p] * rz
        ws.holding[X, p] = -rx
        if k == 1:
            ws.vel_new[X, p] = w[W_XX, p] * rx
            continue
        ws.vel_new[X, p] = w[W_XX, p] * rx + w[W_XY, p] * ry
        ws.vel_new[Y, p] = w[W_XY, p] * rx + w[W_YY, p] * ry
        ws.holding[Y, p] = -ry


@njit(**PHASE)
def settle_modes(ws: Workspace, const: ChainConstants, coef: StepCoefficients) -> int:
    """One pass of the active-set rules over the nodes after a solve; returns the first node whose mode or friction
    linearisation changed (N: none did, the modes are settled)."""
    mode = ws.modes[MODE]
    changes = ws.modes[CHANGES]
    n = mode.shape[0]
    first = n
    worst = -1
    worst_excess = 0.0
    smooth = const.law == SMOOTH
    for p in range(mode.shape[0]):
        if changes[p] >= MAX_CHANGES:
            continue  # a node that keeps flipping keeps its last mode for this step
        zn = ws.pos_h[NORMAL, p] + coef.c * ws.vel_new[NORMAL, p]
        fnn = kelvin_voigt(ws.pos_h[NORMAL, p], ws.vel_new[NORMAL, p], const.k_ground, coef.ground)
        vx, vy = ws.vel_new[X, p], ws.vel_new[Y, p]
        if mode[p] == AIR:
            if touches(zn, fnn):
                first = min(first, p)
                changes[p] += 1
                ws.normal[p] = fnn
                if not smooth and vx == 0.0 and vy == 0.0:
                    mode[p] = STICK
                else:  # about its last linearisation point (smooth law) or the velocity it lands with (Coulomb)
                    mode[p] = SLIP_FORWARD
                    if smooth:
                        relinearise_friction(
                            ws.lin, ws.tangent, ws.normal, p, ws.lin[LIN_VX, p], ws.lin[LIN_VY, p], const
                        )
                    else:
                        relinearise_friction(ws.lin, ws.tangent, ws.normal, p, vx, vy, const)
        elif not touches(zn, fnn):
            first = min(first, p)
            changes[p] += 1
            mode[p] = AIR
        elif mode[p] == STICK and is_planar(const):
            excess = static_friction_excess(ws.holding[X, p], ws.normal[p], const.mu0_forward)
            if excess > worst_excess:
                worst_excess = excess
                worst = p
        elif mode[p] == STICK:
            excess = static_excess(
                ws.holding[X, p],
                ws.holding[Y, p],
                ws.tangent[X, p],
                ws.tangent[Y, p],
                ws.normal[p],
                const.mu0_forward,
                const.mu0_backward,
                const.mu0_lateral,
            )
            if excess > worst_excess:
                worst_excess = excess
                worst = p
        elif not smooth and vx * ws.lin[LIN_VX, p] + vy * ws.lin[LIN_VY, p] < 0.0:
            first = min(first, p)  # the slide ran out within the step
            changes[p] += 1
            mode[p] = STICK
        elif (smooth or not is_planar(const)) and linearisation_off(ws.lin, ws.tangent, ws.normal, p, vx, vy, const):
            # (Coulomb's force on a line is constant along a slide: exact until the slide runs out, the rule above)
            first = min(first, p)  # a Newton step on the friction law
            changes[p] += 1
            vlx, vly = ws.lin[LIN_VX, p], ws.lin[LIN_VY, p]
            far = math.sqrt(vlx * vlx + vly * vly) > const.v_eps and vx * vlx + vy * vly < 0.0
            if smooth and far:  # from the far side of zero: restart at rest, where the law is steepest
                relinearise_friction(ws.lin, ws.tangent, ws.normal, p, 0.0, 0.0, const)
            else:
                relinearise_friction(ws.lin, ws.tangent, ws.normal, p, vx, vy, const)
    if worst >= 0 and first == n:
        first = worst
        changes[worst] += 1
        mode[worst] = SLIP_FORWARD
        ux, uy = (
            (-1.0 if ws.holding[X, worst] > 0.0 else 1.0, 0.0)
            if is_planar(const)
            else slip_direction(
                -ws.holding[X, worst],
                -ws.holding[Y, worst],
                ws.tangent[X, worst],
                ws.tangent[Y, worst],
                const.mu_forward,
                const.mu_backward,
                const.mu_lateral,
            )
        )
        # linearised about a creep at STOP_SPEED (the speed the reference integrator releases a node with): its
        # friction is then the kinetic force along the slip direction, stiff across it, and the next pass or step
        # follows the velocity it gains.  Not about the speed its demand would give within the step: where two
        # neighbours are stuck, the rod between them carries whatever tension the vertical forces ask of it through
        # a lever of its slope (thousands of N on a nearly level rod), a creep of nanometres relieves it, and a
        # release linearised at demand * c / m (metres per second) chattered between stick and slip (the random
        # gait of tests/spatial: mean speed 20 % off the reference's, 10x its stick events)
        relinearise_friction(ws.lin, ws.tangent, ws.normal, worst, STOP_SPEED * ux, STOP_SPEED * uy, const)
    return first


@njit(**PHASE)
def reversed_slides(ws: Workspace, const: ChainConstants) -> bool:
    """Whether a node slid through the whole step under Coulomb friction but ends it linearised against the
    direction it started with (it left the ground and landed again the other way): a jump in its friction, as
    a mode change is (the planar model's slip modes carry the direction, so there it is one)."""
    if const.law == SMOOTH:
        return False
    for p in range(ws.normal.shape[0]):
        if ws.modes[MODE, p] == SLIP_FORWARD and ws.modes[MODE_START, p] == SLIP_FORWARD:
            if ws.lin[LIN_VX, p] * ws.lin[LIN_START_X, p] + ws.lin[LIN_VY, p] * ws.lin[LIN_START_Y, p] < 0.0:
                return True
    return False


@njit(**PHASE)
def advance(
    ws: Workspace, const: ChainConstants, coef: StepCoefficients, bdf2: bool
) -> tuple[float, float, float, float, float]:
    """Move to ``t + h``: ``P+ = Ph + c v+`` (stuck nodes held in the ground plane), the friction force each
    node felt into ``ws.holding``; returns the dampers', ground's and friction's powers at ``t + h`` and the
    actuators' power and its positive part (summed over the joints' angles) at the step's sample time, W, less
    what the servos' limits took off the torques (``ws.angles[EXCESS_V ..]``) times the same rates; the actuators'
    demands at the same time into ``ws.angles[ACT_TORQUE_V ..]`` (:func:`actuator_demands`)."""
    n = ws.pos.shape[1]
    p_ground = 0.0
    p_fric = 0.0
    for p in range(n):
        mode = ws.modes[MODE, p]
        if mode == STICK:
            ws.vel_new[X, p] = 0.0
            ws.vel_new[Y, p] = 0.0
        elif mode == AIR:
            ws.holding[X, p] = 0.0
            ws.holding[Y, p] = 0.0
        elif bends(ws) == 1:  # the linearised law the step applied, on the line
            ws.holding[X, p] = ws.lin[LIN_FX, p] - ws.lin[LIN_DXX, p] * (ws.vel_new[X, p] - ws.lin[LIN_VX, p])
        else:  # the linearised law the step applied
            ex = ws.vel_new[X, p] - ws.lin[LIN_VX, p]
            ey = ws.vel_new[Y, p] - ws.lin[LIN_VY, p]
            ws.holding[X, p] = ws.lin[LIN_FX, p] - ws.lin[LIN_DXX, p] * ex - ws.lin[LIN_DXY, p] * ey
            ws.holding[Y, p] = ws.lin[LIN_FY, p] - ws.lin[LIN_DXY, p] * ex - ws.lin[LIN_DYY, p] * ey
        if mode != AIR:
            p_ground += (
                kelvin_voigt(ws.pos_h[NORMAL, p], ws.vel_new[NORMAL, p], const.k_ground, coef.ground)
                * ws.vel_new[NORMAL, p]
            )
        p_fric += ws.holding[X, p] * ws.vel_new[X, p] + ws.holding[Y, p] * ws.vel_new[Y, p]
    for d in node_axes(ws):  # the state moves on in a loop of its own, without the modes' branches
        for p in range(n):
            ws.pos_old[d, p] = ws.pos[d, p]
            ws.vel_old[d, p] = ws.vel[d, p]
            ws.pos[d, p] = ws.pos_h[d, p] + coef.c * ws.vel_new[d, p]
            ws.vel[d, p] = ws.vel_new[d, p]
    if const.contact_radius > 0.0:  # the self-contact's forces, counted with the ground's (both contact forces)
        for d in node_axes(ws):
            for p in range(n):
                p_ground += ws.contact[CONTACT_FORCE + d, p] * ws.vel[d, p]
    p_damp = 0.0
    # the actuators' power at the step's sample time: at t + h with the solved rates G v+ (BDF2), at t with the
    # rates G v there (Euler, where the predicted velocity is v); the angle law's does not depend on the rates, the
    # torque law's tau_act psi' does, and rates predicted for t + h miss what an event within the step does to them
    rest = ws.rest
    row = REST_NEXT if bdf2 else REST_NOW
    power = 0.0
    positive = 0.0
    for angle in range(bends(ws)):
        law = angle_law(const, angle)
        for j in range(ws.grad.shape[0]):
            rate = joint_rate(ws, ws.vel, j, angle)
            p_damp -= law.damping * rate * rate
            if not bdf2:
                rate = ws.angles[RATE_P_V + angle, j]  # Euler: the predicted velocity is v
            joint_power = muscle_power(
                ws.angles[ANGLE_V + angle, j],
                rate,
                rest[row + PSI0_V + 2 * angle, j],
                rest[row + PSI0_RATE_V + 2 * angle, j],
                law.stiffness,
                law.drive_law,
            )
            if law.torque_limit < math.inf:  # the servo's torque fell short of the law's by the excess
                joint_power -= (ws.angles[EXCESS_V + angle, j] + ws.angles[EXCESS_SLOPE_V + angle, j] * rate) * rate
            actuator_demands(ws, law, coef, j, angle, bdf2, rate)
            power += joint_power
            positive += max(joint_power, 0.0)
    return p_damp, p_ground, p_fric, power, positive


@njit(**PHASE)
def actuator_demands(
    ws: Workspace, law: AngleLaw, coef: StepCoefficients, j: int, angle: int, bdf2: bool, rate: float
) -> None:
    """The torque and the power ``tau psi'`` of the actuator of angle ``angle`` of joint ``j`` at the step's sample
    time into ``ws.angles[ACT_TORQUE_V + angle]``, ``[ACT_POWER_V + angle]``, by the clipped law
    (:func:`~wormsim.forces.actuator_torque`) at the state there: in BDF2 steps the end (the angle the step's
    linearisation gives, ``psi + G (P+ - Pp)``, the solved rate), in Euler steps the start; ``rate`` the rate there,
    with the command there."""
    row = REST_NEXT if bdf2 else REST_NOW
    psi = ws.angles[ANGLE_V + angle, j]
    if bdf2:
        psi += coef.c * (rate - coef.predicted * ws.angles[RATE_P_V + angle, j])
    torque = actuator_torque(
        psi,
        rate,
        ws.rest[row + PSI0_V + 2 * angle, j],
        law.stiffness,
        law.damping,
        law.drive_law,
        law.torque_limit,
        law.inv_speed_limit,
    )
    ws.angles[ACT_TORQUE_V + angle, j] = torque
    ws.angles[ACT_POWER_V + angle, j] = torque * rate


@njit(**INTERNAL_KERNEL, inline="always")
def rods_view(ws: Workspace) -> RodArrays:
    """The :class:`~wormsim.kinematics.RodArrays` of ``ws``: its state, its rods' figures and scratch."""
    s = ws.rod_scalars
    return RodArrays(
        ws.axes, ws.pos, ws.vel, ws.modes[MODE], s[LENGTH], s[LENGTH_RATE], s[INV_2L2], ws.rods[ROD_H], ws.projection
    )


@njit(**PHASE)
def update_directors(ws: Workspace, cos_heading: float, sin_heading: float) -> float:
    """Set each rod's axis memory to its lateral axis at the new positions, with the sign the old memory gives
    (spatial chains; a planar chain's lateral axis is y); returns the smallest cosine of a rod's angle from the start
    heading (:func:`~wormsim.kinematics.heading_cosine`, from the same rod directions)."""
    pos, m = ws.pos, ws.directors
    least = 1.0
    for a in range(m.shape[1]):
        rx, ry, rz = pos[X, a + 1] - pos[X, a], pos[Y, a + 1] - pos[Y, a], pos[NORMAL, a + 1] - pos[NORMAL, a]
        tx, ty, _, m[X, a], m[Y, a], m[NORMAL, a], _, _, _, _ = rod_frame(rx, ry, rz, m[X, a], m[Y, a], m[NORMAL, a])
        least = min(least, cos_heading * tx + sin_heading * ty)
    return least


@njit(**INTERNAL_KERNEL, inline="always")
def step_coefficients(h: float, bdf2: bool, const: ChainConstants) -> StepCoefficients:
    """:class:`StepCoefficients` of an Euler (``bdf2`` False) or a BDF2 step of size ``h``."""
    c = 2.0 * h / 3.0 if bdf2 else h
    history = 1.0 / 3.0 if bdf2 else 0.0
    flag = 1.0 if bdf2 else 0.0
    return StepCoefficients(
        c,
        history,
        flag,
        flag,
        (const.damping + c * const.stiffness, const.damping_lateral + c * const.stiffness_lateral),
        const.b_ground + c * const.k_ground,
    )


@njit(**INTERNAL_KERNEL, inline="always")
def chain_step(
    ws: Workspace,
    masses: np.ndarray,
    inv_mass: np.ndarray,
    const: ChainConstants,
    h: float,
    bdf2: bool,
    cos_heading: float,
    sin_heading: float,
) -> StepReport:
    """One step of size ``h`` on the workspace: from the state at ``t`` in ``ws.pos, ws.vel, ws.modes[MODE]`` (and
    one step back in ``ws.pos_old, ws.vel_old``) to the state at ``t + h`` in the same arrays.

    The rod lengths at ``t + h`` (``ws.rod_scalars``) and the rest angles at ``t`` and ``t + h`` (``ws.rest``)
    must be filled in by the caller.  ``bdf2`` False makes it an implicit Euler step.
    """
    coef = step_coefficients(h, bdf2, const)
    predict(ws, coef.history, coef.extrapolation)
    linearise_rods(ws, coef.c, coef.predicted)
    largest_lateral = joint_forces(ws, masses, const, coef)
    touching = self_contact_pushes(ws, inv_mass, const, coef.c)
    tangents_ok = body_tangents(ws)
    anisotropic = not (const.mu_forward == const.mu_backward == const.mu_lateral)
    if largest_lateral >= MAX_LATERAL_BEND or (anisotropic and not tangents_ok):
        return failed_step(STATUS_SINGULAR_CONFIGURATION, 0, True)
    unknown_directions(ws)
    for p in range(masses.shape[0]):
        m_c = masses[p] / coef.c
        for d in node_axes(ws):
            ws.momentum[d, p] += m_c * ws.vel_h[d, p]
        ws.modes[MODE_START, p] = ws.modes[MODE, p]
        ws.modes[CHANGES, p] = 0
    start_friction(ws, const, coef.ground)
    settled = False
    solves = 0
    n = masses.shape[0]
    first_node = 0  # the first node whose system changed since the last solve
    for _iteration in range(2 * n + 4):
        solves += 1
        # a pass after a mode change solves again from the first group of rows that holds an unknown of the first
        # node that changed (rod first_node - 2's), over the last pass's factor before it: the same bits as a
        # whole solve.  The whole solve is written apart, its loops from 0 (from a bound known only at run time,
        # the first pass took 4-7 % longer), and the spatial chain, whose passes after the first are rare (about
        # 1.0 solves per step on the reference snake), has it alone
        if bends(ws) == 2 or first_node == 0:
            node_systems(ws, masses, const, coef.c, coef.ground, 0)
            assemble(ws, const, 0)
            solved = banded_solve(ws.band, ws.inv_pivot, ws.system_rhs, ws.solution, ws.band_scratch, ws.axes, 0)
        else:
            first_rod = max(first_node - 2, 0)
            node_systems(ws, masses, const, coef.c, coef.ground, first_node)
            assemble(ws, const, first_rod)
            solved = banded_solve(
                ws.band, ws.inv_pivot, ws.system_rhs, ws.solution, ws.band_scratch, ws.axes, first_rod
            )
        if not solved:
            return failed_step(STATUS_SINGULAR, solves, False)
        new_velocities(ws)
        first_node = settle_modes(ws, const, coef)
        if first_node < n:
            continue
        if corrected_self_contact(ws, const, coef.c, touching):
            first_node = 0
            continue  # the modes settled, the self-contact's pushes not yet
        settled = True
        break
    p_damp, p_ground, p_fric, power, positive = advance(ws, const, coef, bdf2)
    err, rate_err, rod_cos = project_rods(rods_view(ws), inv_mass, const.compliance, cos_heading, sin_heading)
    if bends(ws) == 2:  # the rods' lateral axes, from which the heading's cosines come exactly
        rod_cos = update_directors(ws, cos_heading, sin_heading)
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


class RunSummary(NamedTuple):
    """What one fixed-step run (:func:`chain_run`) yields besides its samples."""

    status: int
    t_stop: float
    """Simulated time reached, s."""
    com_start: tuple[float, float]
    """Centre-of-mass ``(x, y)`` at ``t = 0``, m."""
    com_window_start: tuple[float, float]
    """... at the start of the mean-speed window (interpolated within its step)."""
    com_end: tuple[float, float]
    """... at ``t_stop``."""
    max_length_error: float
    max_rate_error: float
    """m/s."""
    actuator_work: float
    """J."""
    actuator_positive_work: float
    stick_events: int
    slip_events: int
    contact_switches: int
    unsettled_steps: int
    linear_solves: int
    min_heading_cos: float
    """Smallest cosine of a rod's angle from the start heading over the run."""


@njit(**PHASE)
def initial_modes(ws: Workspace, const: ChainConstants) -> None:
    """Contact modes at the start: contact by the indicator of eq. (13); at rest under Coulomb friction, stuck."""
    for p in range(ws.pos.shape[1]):
        z, z_rate = ws.pos[NORMAL, p], ws.vel[NORMAL, p]
        if touches(z, kelvin_voigt(z, z_rate, const.k_ground, const.b_ground)):
            if const.law != SMOOTH and ws.vel[X, p] == 0.0 and ws.vel[Y, p] == 0.0:
                ws.modes[MODE, p] = STICK
            else:
                ws.modes[MODE, p] = SLIP_FORWARD
                ws.lin[LIN_VX, p] = ws.vel[X, p]
                ws.lin[LIN_VY, p] = ws.vel[Y, p]
        else:
            ws.modes[MODE, p] = AIR


@njit(**PHASE)
def load_state(ws: Workspace, y: np.ndarray) -> None:
    """``[positions, velocities, directors, works]`` into the workspace (:mod:`wormsim.spatial.model`: each a row
    per axis; a planar chain's ``[x, z, x', z', works]``, :mod:`wormsim.model`); the state one step back is the
    same."""
    n = ws.pos.shape[1]
    nr = n - 1
    dim = len(ws.axes)
    for i, d in enumerate(ws.axes):
        for p in range(n):
            ws.pos[d, p] = y[i * n + p]
            ws.vel[d, p] = y[dim * n + i * n + p]
            ws.pos_old[d, p] = ws.pos[d, p]
            ws.vel_old[d, p] = ws.vel[d, p]
    if dim == 3:
        for d in range(3):
            for a in range(nr):
                ws.directors[d, a] = y[6 * n + d * nr + a]
    else:  # the rods' angles, from the positions
        for a in range(nr):
            rx, rz = ws.pos[X, a + 1] - ws.pos[X, a], ws.pos[NORMAL, a + 1] - ws.pos[NORMAL, a]
            ws.directors[ROD_ANGLE, a] = math.atan2(rz, rx)
            ws.directors[LAST_X, a] = rx
            ws.directors[LAST_Z, a] = rz
    for w in range(N_QUADRATURES):
        ws.work[w] = y[work_start(ws) + w]


@njit(**PHASE)
def store_state(ws: Workspace, row: np.ndarray) -> None:
    """The workspace's state into ``row`` (the layout of :func:`load_state`)."""
    n = ws.pos.shape[1]
    nr = n - 1
    dim = len(ws.axes)
    for i, d in enumerate(ws.axes):
        for p in range(n):
            row[i * n + p] = ws.pos[d, p]
            row[dim * n + i * n + p] = ws.vel[d, p]
    if dim == 3:
        for d in range(3):
            for a in range(nr):
                row[6 * n + d * nr + a] = ws.directors[d, a]
    for w in range(N_QUADRATURES):
        row[work_start(ws) + w] = ws.work[w]


@njit(**INTERNAL_KERNEL, inline="always")
def work_start(ws: Workspace) -> int:
    """Index of the first work in the state: after the positions, the velocities and (in space) the directors."""
    n = ws.pos.shape[1]
    dim = len(ws.axes)
    return 2 * dim * n + (3 * (n - 1) if dim == 3 else 0)


@njit(**INTERNAL_KERNEL)
def set_wave_rotation(ws: Workspace, vertical: np.ndarray, lateral: np.ndarray) -> None:
    """The rotation from joint to joint of both waves (``sin, cos`` of their ``theta``) into ``ws``, once per
    run: :func:`prescribe` reads it."""
    rot = ws.wave_rotation
    rot[SIN_V], rot[COS_V] = math.sin(vertical[WAVE_THETA]), math.cos(vertical[WAVE_THETA])
    rot[SIN_L], rot[COS_L] = math.sin(lateral[WAVE_THETA]), math.cos(lateral[WAVE_THETA])


@njit(**INTERNAL_KERNEL)
def prescribe(
    ws: Workspace,
    t: float,
    base_lengths: np.ndarray,
    vertical: np.ndarray,
    lateral: np.ndarray,
    stretch: np.ndarray,
    row: int,
) -> None:
    """Rod lengths (eq. 10) at ``t`` into ``ws.rod_scalars``, and the rest angles of both waves (eqs. 12, 19)
    at ``t`` into ``ws.rest[row : row + 4]`` (their rotations set by :func:`set_wave_rotation`)."""
    s = ws.rod_scalars
    amplitude, omega, phase = stretch[0], stretch[1], stretch[2]  # the peristaltic wave (eq. 10)
    if amplitude != 0.0 or not s[LENGTH, 0] > 0.0:  # constant rods: filled once (a length is never 0)
        rod_length_wave_into(t, base_lengths, amplitude, omega, phase, s[LENGTH], s[LENGTH_RATE], s[LENGTH_ACCEL])
        for a in range(base_lengths.shape[0]):
            s[INV_2L2, a] = 0.5 / (s[LENGTH, a] * s[LENGTH, a])
    r, rot = ws.rest, ws.wave_rotation
    travelling_wave_rotation_into(
        t,
        vertical[WAVE_AMPLITUDE],
        vertical[WAVE_OMEGA],
        vertical[WAVE_THETA],
        rot[SIN_V],
        rot[COS_V],
        vertical[WAVE_PHASE],
        vertical[WAVE_OFFSET],
        vertical[WAVE_SOFT_START],
        vertical[WAVE_SHAPE:],
        r[row + PSI0_V],
        r[row + PSI0_RATE_V],
    )
    if bends(ws) == 1:
        return
    travelling_wave_rotation_into(
        t,
        lateral[WAVE_AMPLITUDE],
        lateral[WAVE_OMEGA],
        lateral[WAVE_THETA],
        rot[SIN_L],
        rot[COS_L],
        lateral[WAVE_PHASE],
        lateral[WAVE_OFFSET],
        lateral[WAVE_SOFT_START],
        lateral[WAVE_SHAPE:],
        r[row + PSI0_L],
        r[row + PSI0_RATE_L],
    )


@njit(**KERNEL, nogil=True, _nrt=False)
def chain_run(
    ws: Workspace,
    y0: np.ndarray,
    body: ChainBody,
    const: ChainConstants,
    plan: RunPlan,
    samples: Samples,
    y_end: np.ndarray,
) -> RunSummary:
    """Integrate ``plan.n_steps`` fixed steps of size ``plan.dt`` from the state ``y0`` (shape (9N + 2,)) at
    ``plan.t0``, with the samples of ``samples`` (states of shape (S, 9N + 2)); the state where the run stopped is
    written into ``y_end`` (the same shape; :func:`load_state`, :func:`store_state` in the one call, which saves a
    controlled run two calls with the workspace per piece).  Every figure of the summary is taken at every step.

    Compiled without reference counting (it allocates nothing: the body carries the inverse masses), with its loop
    (:func:`run_steps`) and the step (:func:`chain_step`) inlined by numba.  Called as a function from the loop,
    the step costs 1.4-1.7 times as much on a planar chain (the workspace's dozens of arrays passed on every call,
    nothing hoisted out of the loop across the call).
    """
    load_state(ws, y0)
    summary = run_steps(ws, body, const, plan, samples)
    store_state(ws, y_end)
    return summary


@njit(**PHASE)
def store_sample(ws: Workspace, row: np.ndarray, modes: np.ndarray, work_since: float, positive_since: float) -> None:
    """A sample of the run: the state into ``row`` (:func:`store_state`), the modes into ``modes``, with the actuator
    work and its positive part since their last sample time (``work_since``, ``positive_since``, J) added."""
    store_state(ws, row)
    for p in range(modes.shape[0]):
        modes[p] = ws.modes[MODE, p]
    row[work_start(ws)] += work_since
    row[work_start(ws) + POSITIVE_WORK] += positive_since


@njit(**PHASE)
def next_commands(ws: Workspace) -> None:
    """The rest angles (or commands) at ``t + h`` become the next step's at ``t`` (``ws.rest``)."""
    for row in range(REST_NEXT - REST_NOW):
        for j in range(ws.rest.shape[1]):
            ws.rest[REST_NOW + row, j] = ws.rest[REST_NEXT + row, j]


@njit(**INTERNAL_KERNEL, inline="always")
def run_steps(
    ws: Workspace,
    body: ChainBody,
    const: ChainConstants,
    plan: RunPlan,
    samples: Samples,
) -> RunSummary:
    """The loop of :func:`chain_run` (inlined into it)."""
    masses, base_lengths, vertical, lateral, stretch, heading, inv_mass = body
    dt, n_steps, order, window_start, t0, resume = plan
    out_every, out_y, out_mode = samples
    nj = ws.grad.shape[0]
    h = dt
    cos_h, sin_h = math.cos(heading), math.sin(heading)
    if not resume:
        initial_modes(ws, const)
    set_wave_rotation(ws, vertical, lateral)
    prescribe(ws, t0, base_lengths, vertical, lateral, stretch, REST_NOW)
    t = t0
    com_start = centre_of_mass(ws.pos, masses)
    com_prev = com_start
    com_ws = com_start if window_start <= t0 else (math.nan, math.nan)
    min_cos = heading_cosine(ws.pos, cos_h, sin_h)
    status = STATUS_OK
    max_err = 0.0
    max_rate_err = 0.0
    sticks = slips = contacts = unsettled = solves = 0
    i_out = 0
    restart = True
    t_power = t0  # actuator power: trapezoidal rule over the times it is sampled at
    t_demand = t0  # the actuators' demands: the same
    power_last = 0.0
    positive_last = 0.0
    dissipated_last = (0.0, 0.0, 0.0)  # damping, ground, friction
    com = com_start
    for step in range(n_steps + 1):
        if out_every > 0 and (step % out_every == 0 or step == n_steps) and i_out < out_y.shape[0]:
            store_sample(ws, out_y[i_out], out_mode[i_out], (t - t_power) * power_last, (t - t_power) * positive_last)
            i_out += 1
        if step == n_steps:
            break
        t_next = t0 + (step + 1) * h
        prescribe(ws, t_next, base_lengths, vertical, lateral, stretch, REST_NEXT)
        bdf2 = order == 2 and not restart
        report = chain_step(ws, masses, inv_mass, const, h, bdf2, cos_h, sin_h)
        solves += report.solves
        if report.status == STATUS_SINGULAR or report.status == STATUS_SINGULAR_CONFIGURATION:
            status = report.status
            break
        unsettled += 0 if report.settled else 1
        t_sample = t_next if bdf2 else t
        half_span = 0.5 * (t_sample - t_demand)  # the demands, sampled with the actuator power
        for angle in range(bends(ws)):
            record_demands(
                ws.demands, ws.angles[ACT_TORQUE_V + angle], ws.angles[ACT_POWER_V + angle], half_span, angle * nj
            )
        t_demand = t_sample
        add_actuator_work(ws.work, report, t_sample, t_power, power_last, positive_last)
        t_power, power_last, positive_last = t_sample, report.actuator_power, report.positive_power
        restart, c_switch, c_stick, c_slip = count_mode_changes(ws.modes[MODE_START], ws.modes[MODE])
        restart = restart or reversed_slides(ws, const)  # the next step is an Euler step after a jump
        contacts += c_switch
        sticks += c_stick
        slips += c_slip
        dissipated_last = add_dissipated_work(ws.work, report, bdf2, h, dissipated_last)
        next_commands(ws)
        max_rate_err = max(max_rate_err, report.rate_error)
        min_cos = min(min_cos, report.min_rod_cos)
        com = centre_of_mass(ws.pos, masses)
        if t < window_start <= t_next:
            f = (window_start - t) / h
            com_ws = (com_prev[0] + (com[0] - com_prev[0]) * f, com_prev[1] + (com[1] - com_prev[1]) * f)
        com_prev = com
        t = t_next
        err = report.length_error
        if not (err <= MAX_LENGTH_ERROR) or not (math.isfinite(com[0]) and math.isfinite(com[1])):
            status = STATUS_DIVERGED
            max_err = max(max_err, err) if math.isfinite(err) else math.inf
            break
        max_err = max(max_err, err)
    ws.work[ACTUATOR_WORK] += (t - t_power) * power_last  # the tail after the last power sample
    ws.work[POSITIVE_WORK] += (t - t_power) * positive_last
    close_demands(ws.demands, t - t_demand)
    return RunSummary(
        status=status,
        t_stop=t,
        com_start=com_start,
        com_window_start=com_ws,
        com_end=com,
        max_length_error=max_err,
        max_rate_error=max_rate_err,
        actuator_work=ws.work[ACTUATOR_WORK],
        actuator_positive_work=ws.work[POSITIVE_WORK],
        stick_events=sticks,
        slip_events=slips,
        contact_switches=contacts,
        unsettled_steps=unsettled,
        linear_solves=solves,
        min_heading_cos=min_cos,
    )


def chain_workspace(chain: ChainModel) -> Workspace:
    """A workspace for ``chain``: its node axes, and the self-contact's blocks where its body has a radius."""
    n = chain.body.masses.shape[0]
    return make_workspace(n, chain.const.contact_radius > 0.0, axes_of(chain.const))
