"""The fast integrator of the spatial chain: the planar fast step (:mod:`wormsim.solvers.fast`) in 3-D.

One step from ``t`` to ``t + h`` solves for the new node velocities ``v+`` (shape (3, N)) of
``P+ = Ph + c v+`` and ``m (v+ - vh) / c = F(P+, v+)``, BDF2 (``Ph = (4 P - P_old) / 3``, ``c = 2h/3``)
after a step without mode changes and implicit Euler (``Ph = P``, ``c = h``) otherwise, with

* both bending angles of every joint implicit: ``tau+ = k (psi(Pp) + G (P+ - Pp) - psi0(t+h)) + b G v+``
  for the vertical angle and likewise for the lateral one (under the torque law ``k (psi(Pp) + G (P+ - Pp)) +
  b G v+ - tau_act(t+h)``, :func:`wormsim.forces.joint_torque`), linearised about the predicted ``Pp``
  (:func:`wormsim.spatial.geometry.joint_bending`);
* the Kelvin-Voigt ground implicit in ``z``;
* friction implicit: a stuck node holds its ground-plane velocity at zero (the friction force is the
  multiplier); a sliding one feels the anisotropic law linearised about ``v_lin``,
  ``F(v+) ~ F(v_lin) - D (v+ - v_lin)`` (:func:`~wormsim.spatial.friction.friction_linearised`), re-linearised
  about ``v+`` (a Newton step) where that is off by more than :data:`~wormsim.solvers.fast.NEWTON_TOL`
  of ``mu F_n``; ``v_lin`` starts at the predicted velocity (smooth law) or the last step's ``v+`` (Coulomb);
* the rods rigid, linearised about the midpoint of the step;
* the self-contact (``body.radius > 0``) as in the planar step: pairs found and pushed at the state the step
  lands on without forces (:func:`~wormsim.selfcontact.add_self_contact`), the pushes corrected at the solved
  state until implicit with the rest (:func:`correct_contact`).

Eliminating ``v+`` through the inverse ``W`` of the per-node mass-ground-friction matrix (a 2x2 block in
the ground plane, a scalar in ``z``) leaves an SPD system in the rod multipliers and the two joint torque
increments of every joint.  Interleaved along the body (rod ``k`` at row ``3k + 7``, joint ``j``'s
vertical and lateral increments at ``3j + 8``, ``3j + 9``) node ``p`` touches the 8 rows ``3p + 2 .. 3p + 9``,
so the system is banded with half-bandwidth 7 and a banded ``L D L^T`` solves it in O(N).  Contact and
stick/slip modes are settled per step by an active-set loop, as in the planar step: contact while
``z+ < 0`` and ``F_n+ > 0``; a sliding node whose velocity turns against its linearisation direction sticks
(Coulomb); a stuck node whose holding force leaves its static ellipse slides in its slip direction
(:func:`~wormsim.spatial.friction.slip_direction`), the worst first.  Positions and velocities are then
projected onto the rods, and each rod's lateral-axis memory is set to its axis (the reference integrator
lets it follow at a finite rate; only its sign matters).

The planar worm is the special case ``y = 0``: every lateral quantity stays zero, and the step is the planar
one (the same formulas; the unknowns are ordered differently, so results agree to rounding).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from wormsim.contact import AIR, COULOMB, SLIP_FORWARD, SMOOTH, STICK, kelvin_voigt, touches
from wormsim.demands import N_SUMS, SUM_ROWS, close_demands, record_demands, seed_demands
from wormsim.forces import (
    actuator_torque,
    joint_torque,
    muscle_power,
    servo_linearisation,
    travelling_wave_rotation_into,
)
from wormsim.kinematics import rod_length_wave_into
from wormsim.selfcontact import add_self_contact, correct_self_contact, sweep_block, touch_block
from wormsim.solvers import fast
from wormsim.solvers.banded import back_substitute, factor_row, identity_row
from wormsim.solvers.base import Trajectory
from wormsim.solvers.fast import CAUSES as PLANAR_CAUSES
from wormsim.solvers.fast import (
    CONTACT_TOL,
    FASTMATH,
    MAX_CHANGES,
    MAX_LENGTH_ERROR,
    NEWTON_TOL,
    STATUS_DIVERGED,
    STATUS_NAMES,
    STATUS_OK,
    STATUS_SINGULAR,
    FastSettings,
    StepReport,
    count_mode_changes,
    output_plan,
    sample_times,
    step_doubling,
)
from wormsim.spatial.friction import (
    SATURATION,
    friction_force,
    friction_linearised,
    slip_direction,
    static_excess,
)
from wormsim.spatial.geometry import FRAME_ROWS, MAX_LATERAL_BEND, bend_joints, rod_frame
from wormsim.spatial.model import N_QUADRATURES, STOP_SPEED, SpatialConstants

if TYPE_CHECKING:
    from wormsim.spatial.worm import SpatialWorm

KERNEL = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}
"""numba options of the functions Python calls (the run, the state's loading and storing): the planar kernel's."""
INTERNAL_KERNEL = {**KERNEL, "no_cpython_wrapper": True, "no_cfunc_wrapper": True, "_nrt": False}
"""Options of the functions only compiled code calls: without Python and C wrappers (which took a fifth of the
cold compile) and without reference counting (``_nrt=False``: they may not allocate; the atomic reference counts on
the workspace's 30 arrays at every access and call took a third of the step's time)."""
NO_FASTMATH_INTERNAL_KERNEL = {**INTERNAL_KERNEL, "fastmath": False}
""":data:`INTERNAL_KERNEL` without fastmath, for a loop LLVM vectorises (:func:`linearise_smooth_friction`).  Inlined
into the step with the step's fastmath, that loop gave results 1e-12 apart in a process that had just compiled it
and in one that loaded it from numba's cache, from the first step on (the gym snake's random episode then diverged
at 0.9 s in the second only); the rest of the step, and this loop compiled without fastmath, give the same bits
both ways.  Why is not known."""

BAND = 7
"""Half-bandwidth of the interleaved (rods, joints) system."""
OFFSET = BAND
"""Row of the first rod's multiplier: rows 0..6 are identity rows (the missing unknowns of node 0 and padding),
so that every other row has a full band (:func:`banded_solve`)."""
NODE_ROW = OFFSET - 5
"""Node ``p``'s 8 unknowns are the rows ``3p + NODE_ROW .. 3p + NODE_ROW + 7``."""
STATUS_SINGULAR_CONFIGURATION = 4
"""A lateral bend of :data:`MAX_LATERAL_BEND` or more, or a vertical body tangent of a node in contact under
direction-dependent friction."""
SPATIAL_STATUS_NAMES = {**STATUS_NAMES, STATUS_SINGULAR_CONFIGURATION: "diverged"}
"""Status names as the batch tables give them (a singular configuration stops a run as a divergence does)."""
CAUSES = {
    **PLANAR_CAUSES,
    STATUS_SINGULAR_CONFIGURATION: (
        "singular configuration: a lateral bend of 85 deg or more, or a vertical body tangent under "
        "direction-dependent friction"
    ),
}


class SpatialWorkspace(NamedTuple):
    """Every array the step works on, made once per run (:func:`make_workspace`); shapes for ``N`` nodes."""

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
    """``W`` per node: ``W_xx, W_xy, W_yy, W_zz`` (4, N)."""
    lin: np.ndarray
    """Friction linearisation per node: ``v_lin`` (x, y), ``F(v_lin)`` (x, y), ``D_xx, D_xy, D_yy``, and ``v_lin``
    at the step's start (x, y) (9, N)."""
    tangent: np.ndarray
    """Unit ground-plane body tangents (2, N)."""
    normal: np.ndarray
    """Normal force friction is scaled by (N,)."""
    holding: np.ndarray
    """Friction force of each node after the step (static for stuck nodes) (2, N)."""
    rods: np.ndarray
    """Rods at ``Ph``, their midpoints over the step, and at the joints' linearisation point (3, 3, N-1)."""
    rod_scalars: np.ndarray
    """Lengths, rates, accelerations, ``1 / (2 L^2)`` and the constraint targets (5, N-1)."""
    directors: np.ndarray
    """The rods' lateral-axis memories (3, N-1)."""
    grad: np.ndarray
    """Gradients of each joint's angles in its two rods (:func:`~wormsim.spatial.geometry.bend_joints`)
    (N-2, 4, 3)."""
    frames: np.ndarray
    """The rods' frames and the joints' angle arguments (:func:`~wormsim.spatial.geometry.bend_joints`'s scratch)
    (FRAME_ROWS, N-1)."""
    angles: np.ndarray
    """Per joint, vertical then lateral: the angles at the linearisation point (rows 0, 1); what the servos' limits
    add to the torques this step, ``excess + excess_slope psi'`` (rows 2, 3 and 4, 5;
    :func:`~wormsim.forces.servo_linearisation`); the inverses of the torques' implicit coefficients in the angles'
    rates (rows 6, 7: ``1 / (b + c k)`` without limits; 0 where there is none: that unknown is an identity row);
    and 1 where there is one, 0 where not (rows 8, 9); the torques the actuators deliver at the step's sample
    time (rows 10, 11) and their powers ``tau psi'`` (rows 12, 13; :mod:`wormsim.demands`); the angles' rates
    ``G vp`` at the predicted velocities (rows 14, 15) (16, N-2)."""
    rest: np.ndarray
    """Rest angles and rates at ``t``: ``psi0, psi0', lat0, lat0'`` (4, N-2); rows 4..7 the same at ``t + h``."""
    directions: np.ndarray
    """Direction of each of a node's 8 unknowns in its equation (N, 8, 3)."""
    band: np.ndarray
    """The banded system, ``band[i, d] = A[i, i - d]`` (S, 8)."""
    solution: np.ndarray
    """Right-hand side, then solution (S,)."""
    inv_pivot: np.ndarray
    """``1 / D`` of the factorisation (S,)."""
    band_scratch: np.ndarray
    """Scratch of :func:`banded_solve` (BAND + 1,)."""
    modes: np.ndarray
    """Mode at ``t + h``, at ``t``, and changes within the step (3, N) int."""
    projection: np.ndarray
    """Projection scratch (4, N-1)."""
    work: np.ndarray
    """The works of the balance and the positive actuator work (5,)."""
    wave_rotation: np.ndarray
    """``sin, cos`` of the vertical and of the lateral wave's ``theta`` (4,) (:func:`set_wave_rotation`)."""
    demands: np.ndarray
    """The actuators' demands so far, the vertical angles' then the lateral's
    (:data:`wormsim.demands.SUM_ROWS`, 2 (N-2))."""
    contact: np.ndarray
    """The self-contact's (:func:`self_contact`): the positions it is taken at (rows 0..2), its forces (3..5), the
    rods' bounding boxes (6..11), a correction's change of its forces (12..14) (15, N); (15, 1) without
    self-contact."""
    touching: np.ndarray
    """The touching pairs' records (:func:`~wormsim.selfcontact.touch_block`)."""
    sweep: np.ndarray
    """The broad phase's (:mod:`wormsim.selfcontact`): the rods in their order along the sweep's axis (row 0) and
    that axis (row 3, first column), both kept from step to step, and the candidate pairs (rows 1, 2)
    (4, max(N-1, P)) int; (4, 1) without self-contact."""


def make_workspace(n: int, self_contact: bool = False) -> SpatialWorkspace:
    """A workspace for ``n`` nodes; ``self_contact``: with the self-contact's blocks (``body.radius > 0``)."""
    nr, nj = n - 1, max(n - 2, 0)
    size = 3 * n + 5 + NODE_ROW
    nodes = lambda k: np.zeros((k, n))  # noqa: E731
    return SpatialWorkspace(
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
        weight=nodes(4),
        lin=nodes(9),
        tangent=nodes(2),
        normal=np.zeros(n),
        holding=nodes(2),
        rods=np.zeros((3, 3, nr)),
        rod_scalars=np.zeros((5, nr)),
        directors=np.zeros((3, nr)),
        grad=np.zeros((nj, 4, 3)),
        frames=np.zeros((FRAME_ROWS, nr)),
        angles=np.zeros((16, nj)),
        rest=np.zeros((8, nj)),
        directions=np.zeros((n, 8, 3)),
        band=np.zeros((size, BAND + 1)),
        solution=np.zeros(size),
        inv_pivot=np.ones(size),
        band_scratch=np.zeros(BAND + 1),
        modes=np.zeros((3, n), dtype=np.int64),
        projection=np.zeros((4, nr)),
        work=np.zeros(N_QUADRATURES),
        wave_rotation=np.zeros(4),
        demands=np.zeros((SUM_ROWS, 2 * nj)),
        contact=np.zeros((15, n if self_contact else 1)),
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
    joint: float
    """``b + c k`` of the vertical angles, N m s/rad."""
    joint_lateral: float
    """``b_lat + c k_lat`` of the lateral angles."""
    ground: float
    """``b_g + c k_g``, N s/m."""


ROW_REACH = (5, 6, 7)
"""How far left of the diagonal the rows of rod ``k``, of joint ``k``'s vertical and of its lateral increment
(rows ``3k + OFFSET + 0, 1, 2``) reach: the first column of any node's 8 rows that holds them (node ``k``'s first
row ``3k + NODE_ROW``).  The factor ``L`` stays within this profile (no fill outside it)."""


@njit(**INTERNAL_KERNEL)
def banded_solve(band: np.ndarray, inv_pivot: np.ndarray, rhs: np.ndarray, tmp: np.ndarray) -> bool:
    """Solve ``A x = rhs`` in place for the SPD system of :func:`assemble`: half-bandwidth :data:`BAND`, given by
    its lower band ``band[i, d] = A[i, i - d]`` (shape (S, BAND + 1)), the first :data:`BAND` rows identity rows
    (the padding, :func:`assemble`), then ``N`` triples of rows (a rod's, a joint's two), each
    within its :data:`ROW_REACH` profile.

    ``L D L^T`` row by row (:func:`~wormsim.solvers.banded.factor_row`: unit ``L`` overwrites the band,
    ``inv_pivot = 1 / D``) with the forward substitution alongside, then the back substitution
    (:func:`~wormsim.solvers.banded.back_substitute`); ``tmp`` (shape (BAND + 1,)) is scratch.  Returns False if a
    pivot is not positive (the solution is then garbage).
    """
    size = band.shape[0]
    for i in range(BAND):
        inv_pivot[i] = 1.0 / band[i, 0]
    positive = True
    for triple in range((size - BAND) // 3):
        i = BAND + 3 * triple
        positive &= factor_row(band, inv_pivot, rhs, tmp, i, ROW_REACH[0])
        positive &= factor_row(band, inv_pivot, rhs, tmp, i + 1, ROW_REACH[1])
        positive &= factor_row(band, inv_pivot, rhs, tmp, i + 2, ROW_REACH[2])
    if not positive:
        return False
    back_substitute(band, inv_pivot, rhs, size, BAND)
    return True


@njit(**INTERNAL_KERNEL, inline="always")
def predict(ws: SpatialWorkspace, history: float, extrapolation: float) -> None:
    """``Ph``, ``vh`` and the predicted velocity (increments, so that ``P == P_old`` gives ``Ph == P`` exactly)."""
    for d in range(3):
        for p in range(ws.pos.shape[1]):
            ws.pos_h[d, p] = ws.pos[d, p] + history * (ws.pos[d, p] - ws.pos_old[d, p])
            ws.vel_h[d, p] = ws.vel[d, p] + history * (ws.vel[d, p] - ws.vel_old[d, p])
            ws.vel_p[d, p] = ws.vel[d, p] + extrapolation * (ws.vel[d, p] - ws.vel_old[d, p])


@njit(**INTERNAL_KERNEL, inline="always")
def linearise_rods(ws: SpatialWorkspace, c: float, predicted: float) -> None:
    """Rods at ``Ph``, their midpoints over the predicted step, the joints' linearisation rods and the targets
    ``(L(t+h)^2 - |r_h|^2) / c`` of the linearised constraints ``2 m . r'+ = target``."""
    lengths = ws.rod_scalars[0]
    target = ws.rod_scalars[4]
    for a in range(ws.rods.shape[2]):
        size2 = 0.0
        for d in range(3):
            r = ws.pos_h[d, a + 1] - ws.pos_h[d, a]
            dp = c * (ws.vel_p[d, a + 1] - ws.vel_p[d, a])
            ws.rods[0, d, a] = r
            ws.rods[1, d, a] = r + 0.5 * dp
            ws.rods[2, d, a] = r + predicted * dp
            size2 += r * r
        target[a] = (lengths[a] * lengths[a] - size2) / c


@njit(**INTERNAL_KERNEL)
def joint_rates(grad: np.ndarray, vel: np.ndarray, j: int) -> tuple[float, float]:
    """``G v`` of joint ``j``: the rates of its vertical and lateral angles at the node velocities ``vel`` (3, N),
    from its gradients ``grad`` (4, 3) in its two rods (:func:`~wormsim.spatial.geometry.joint_bending`)."""
    rate_v = 0.0
    rate_l = 0.0
    for d in range(3):
        dva = vel[d, j + 1] - vel[d, j]
        dvb = vel[d, j + 2] - vel[d, j + 1]
        rate_v += grad[0, d] * dva + grad[1, d] * dvb
        rate_l += grad[2, d] * dva + grad[3, d] * dvb
    return rate_v, rate_l


@njit(**INTERNAL_KERNEL, inline="always")
def joint_forces(
    ws: SpatialWorkspace, masses: np.ndarray, const: SpatialConstants, c_gvp: float, joint_v: float, joint_l: float
) -> float:
    """Gravity and the joints' explicit spring torques into ``ws.momentum``'s force part.

    Each joint's angles and gradients are taken at the linearisation rods; the spring torque is
    ``k (psi - psi0(t+h) - c_gvp G vp)`` under the angle law, ``k (psi - c_gvp G vp) - tau_act(t+h)`` under the
    torque law (:func:`~wormsim.forces.joint_torque`; its ``G v+`` part is implicit, through the joint's unknown).
    The angles go to ``ws.angles``, with the implicit coefficients ``joint_v``, ``joint_l`` (``b + c k`` of each
    angle), which a servo with limits changes: it takes the law on the branch of its line active at the predicted
    rate (:func:`~wormsim.forces.servo_linearisation`).  Returns ``max |psi_lat|`` (rad).
    """
    n = masses.shape[0]
    force = ws.momentum
    for p in range(n):
        for d in range(3):
            force[d, p] = masses[p] * const.gravity[d]
    lin_rods = ws.rods[2]
    largest = 0.0
    limited = const.torque_limit < math.inf or const.torque_limit_lateral < math.inf
    inv_v = 1.0 / joint_v if joint_v > 0.0 else 0.0
    inv_l = 1.0 / joint_l if joint_l > 0.0 else 0.0
    on_v = 1.0 if joint_v > 0.0 else 0.0
    on_l = 1.0 if joint_l > 0.0 else 0.0
    bend_joints(lin_rods, ws.directors, ws.frames, ws.grad, ws.angles[0:2])
    for j in range(ws.grad.shape[0]):
        g = ws.grad[j]
        psi, lat = ws.angles[0, j], ws.angles[1, j]
        largest = max(largest, abs(lat))
        rate_v, rate_l = joint_rates(g, ws.vel_p, j)
        ws.angles[14, j], ws.angles[15, j] = rate_v, rate_l
        tau_v = joint_torque(psi - c_gvp * rate_v, 0.0, ws.rest[4, j], const.stiffness, 0.0, const.drive_law)
        tau_l = joint_torque(
            lat - c_gvp * rate_l, 0.0, ws.rest[6, j], const.stiffness_lateral, 0.0, const.drive_law_lateral
        )
        ws.angles[6, j] = inv_v
        ws.angles[7, j] = inv_l
        ws.angles[8, j] = on_v
        ws.angles[9, j] = on_l
        if limited:  # on the servos' branches at the predicted rates
            tau_v, implicit_v, ws.angles[2, j], ws.angles[4, j] = servo_linearisation(
                tau_v, joint_v, rate_v, ws.rest[4, j], const.drive_law, const.torque_limit, const.inv_speed_limit
            )
            tau_l, implicit_l, ws.angles[3, j], ws.angles[5, j] = servo_linearisation(
                tau_l,
                joint_l,
                rate_l,
                ws.rest[6, j],
                const.drive_law_lateral,
                const.torque_limit_lateral,
                const.inv_speed_limit_lateral,
            )
            ws.angles[6, j] = 1.0 / implicit_v if implicit_v > 0.0 else 0.0
            ws.angles[7, j] = 1.0 / implicit_l if implicit_l > 0.0 else 0.0
            ws.angles[8, j] = 1.0 if implicit_v > 0.0 else 0.0
            ws.angles[9, j] = 1.0 if implicit_l > 0.0 else 0.0
        for d in range(3):
            ga = tau_v * g[0, d] + tau_l * g[2, d]
            gb = tau_v * g[1, d] + tau_l * g[3, d]
            force[d, j] += ga
            force[d, j + 1] -= ga - gb
            force[d, j + 2] -= gb
    return largest


@njit(**INTERNAL_KERNEL, inline="always")
def contact_positions(ws: SpatialWorkspace, c: float, vel: np.ndarray, cleared: int) -> None:
    """The positions the self-contact is taken at, ``Ph + c vel`` (``vel``: ``vh``, the landing without forces,
    or ``v+``, the solved state), into ``ws.contact[0:3]``; its three rows from ``cleared`` zeroed."""
    for d in range(3):
        for p in range(ws.pos.shape[1]):
            ws.contact[d, p] = ws.pos_h[d, p] + c * vel[d, p]
            ws.contact[cleared + d, p] = 0.0


@njit(**INTERNAL_KERNEL, inline="always")
def self_contact(ws: SpatialWorkspace, inv_mass: np.ndarray, const: SpatialConstants, c: float) -> int:
    """The capsules' contact forces (:func:`~wormsim.selfcontact.add_self_contact`, linearly implicit per pair) at
    the state the step lands on without forces, ``Ph + c vh`` and ``vh``, into ``ws.momentum``'s force part and
    ``ws.contact[3:6]`` (whose power :func:`advance` counts with the ground's); returns how many pairs touch (their
    records in ``ws.touching``, for :func:`correct_contact`)."""
    sc = ws.contact
    n = ws.pos.shape[1]
    contact_positions(ws, c, ws.vel_h, 3)
    sums = add_self_contact(
        sc[0:3],
        ws.vel_h,
        inv_mass,
        const.contact_radius,
        const.contact_stiffness,
        const.contact_damping,
        c,
        sc[6:12],
        ws.sweep[0, : n - 1],
        ws.sweep[3, :1],
        ws.sweep[1:3],
        ws.touching,
        sc[3:6],
    )
    for d in range(3):
        for p in range(n):
            ws.momentum[d, p] += sc[3 + d, p]
    return sums.touching


@njit(**INTERNAL_KERNEL, inline="always")
def correct_contact(ws: SpatialWorkspace, const: SpatialConstants, c: float, touching: int) -> bool:
    """The touching pairs' pushes corrected at the state the solve reached, ``Ph + c v+`` and ``v+``
    (:func:`~wormsim.selfcontact.correct_self_contact`), the change added to ``ws.momentum`` and ``ws.contact[3:6]``;
    True while a push changed by more than :data:`~wormsim.solvers.fast.CONTACT_TOL` (solve again)."""
    sc = ws.contact
    n = ws.pos.shape[1]
    contact_positions(ws, c, ws.vel_new, 12)
    change = correct_self_contact(
        sc[0:3],
        ws.vel_new,
        const.contact_radius,
        const.contact_stiffness,
        const.contact_damping,
        c,
        ws.sweep[1:3],
        ws.touching,
        touching,
        sc[12:15],
    )
    for d in range(3):
        for p in range(n):
            sc[3 + d, p] += sc[12 + d, p]
            ws.momentum[d, p] += sc[12 + d, p]
    return change > CONTACT_TOL


@njit(**INTERNAL_KERNEL, inline="always")
def unknown_directions(ws: SpatialWorkspace) -> None:
    """Each node's 8 unknowns' directions in its equation ``m v+ / c + sum_a u_a s_a = b``: joint ``p-2``'s two
    increments, rod ``p-1``, joint ``p-1``'s, rod ``p``, joint ``p``'s (zero where one does not exist, and for a
    vertical or lateral increment whose torque has no implicit part this step: ``ws.angles[8:]`` 0)."""
    n = ws.directions.shape[0]
    nr = n - 1
    nj = ws.grad.shape[0]
    mid = ws.rods[1]
    u, g, on = ws.directions, ws.grad, ws.angles
    for p in range(n):  # every entry written (a zero where its unknown does not exist): no pass to clear them
        v2 = on[8, p - 2] if p >= 2 else 0.0
        w2 = on[9, p - 2] if p >= 2 else 0.0
        v1 = on[8, p - 1] if 1 <= p <= nj else 0.0
        w1 = on[9, p - 1] if 1 <= p <= nj else 0.0
        v0 = on[8, p] if p < nj else 0.0
        w0 = on[9, p] if p < nj else 0.0
        for d in range(3):
            # P_{j+2} of joint j = p - 2: d psi / dP = d psi / d r_b
            u[p, 0, d] = g[p - 2, 1, d] * v2 if p >= 2 else 0.0
            u[p, 1, d] = g[p - 2, 3, d] * w2 if p >= 2 else 0.0
            u[p, 2, d] = 2.0 * mid[d, p - 1] if p >= 1 else 0.0
            # P_{j+1} of joint j = p - 1: d/dr_a - d/dr_b
            u[p, 3, d] = (g[p - 1, 0, d] - g[p - 1, 1, d]) * v1 if 1 <= p <= nj else 0.0
            u[p, 4, d] = (g[p - 1, 2, d] - g[p - 1, 3, d]) * w1 if 1 <= p <= nj else 0.0
            u[p, 5, d] = -2.0 * mid[d, p] if p < nr else 0.0
            # P_j of joint j = p: -d/dr_a
            u[p, 6, d] = -g[p, 0, d] * v0 if p < nj else 0.0
            u[p, 7, d] = -g[p, 2, d] * w0 if p < nj else 0.0


@njit(**INTERNAL_KERNEL, inline="always")
def body_tangents(ws: SpatialWorkspace) -> bool:
    """Unit ground-plane body tangents at the nodes from the linearisation rods (``P_{i+1} - P_{i-1}``; the end
    rods at the ends); False if one is undefined (a vertical chord)."""
    n = ws.tangent.shape[1]
    lin_rods = ws.rods[2]
    ok = True
    for p in range(n):
        tx = 0.0
        ty = 0.0
        if p >= 1:
            tx += lin_rods[0, p - 1]
            ty += lin_rods[1, p - 1]
        if p < n - 1:
            tx += lin_rods[0, p]
            ty += lin_rods[1, p]
        size = math.sqrt(tx * tx + ty * ty)
        if size > 0.0:
            ws.tangent[0, p] = tx / size
            ws.tangent[1, p] = ty / size
        else:
            ws.tangent[0, p] = 1.0
            ws.tangent[1, p] = 0.0
            ok = False
    return ok


@njit(**INTERNAL_KERNEL, inline="always")
def linearise_friction(
    lin: np.ndarray, tangent: np.ndarray, normal: np.ndarray, p: int, vx: float, vy: float, const: SpatialConstants
) -> None:
    """Node ``p``'s friction linearised about ``(vx, vy)`` into ``lin[:, p]`` (``ws.lin``; the workspace's
    arrays are passed one by one to the functions called per node, and these are inlined).

    Parameters
    ----------
    lin : ndarray, shape (9, N)
    tangent : ndarray, shape (2, N)
    normal : ndarray, shape (N,)
    """
    linearise_friction_with_law(lin, tangent, normal, p, vx, vy, const, const.law)


@njit(**INTERNAL_KERNEL, inline="always")
def linearise_friction_with_law(
    lin: np.ndarray,
    tangent: np.ndarray,
    normal: np.ndarray,
    p: int,
    vx: float,
    vy: float,
    const: SpatialConstants,
    law: int,
) -> None:
    """:func:`linearise_friction` by the friction law ``law`` (:data:`~wormsim.contact.COULOMB` or ``SMOOTH``)."""
    fx, fy, dxx, dxy, dyy = friction_linearised(
        vx,
        vy,
        tangent[0, p],
        tangent[1, p],
        normal[p],
        const.mu_forward,
        const.mu_backward,
        const.mu_lateral,
        law,
        const.v_eps,
    )
    lin[0, p] = vx
    lin[1, p] = vy
    lin[2, p] = fx
    lin[3, p] = fy
    lin[4, p] = dxx
    lin[5, p] = dxy
    lin[6, p] = dyy


@njit(**INTERNAL_KERNEL)
def relinearise_friction(
    lin: np.ndarray, tangent: np.ndarray, normal: np.ndarray, p: int, vx: float, vy: float, const: SpatialConstants
) -> None:
    """:func:`linearise_friction` as a call of its own, for the mode rules' rarer cases (a landing, a Newton step, a
    release): inlined at each of them, the law's code made the step's compile 60 % longer."""
    linearise_friction(lin, tangent, normal, p, vx, vy, const)


@njit(**NO_FASTMATH_INTERNAL_KERNEL)
def linearise_smooth_friction(
    lin: np.ndarray, velocity: np.ndarray, tangent: np.ndarray, normal: np.ndarray, const: SpatialConstants
) -> None:
    """Every node's smooth friction linearised about its ground-plane velocity, into ``lin[:7]`` (as
    :func:`linearise_friction`), in two passes: all nodes by the saturated law, then the nodes slower than the
    saturation (``|v| < SATURATION v_eps``) again by the full one.

    Saturated (``tanh(|v| / v_eps) = 1`` to the last bit), the smooth law is Coulomb's: the same force, ``phi' = 0``
    and ``g = 1 / |v|``.  Without tanh and the law's branches the first pass vectorises (the nodes mostly slide
    fast: node by node it took 0.60 us, in these passes 0.24 us, of the reference snake's step).  Coulomb's ``g``
    takes ``|v|`` at least 1e-12 m/s, hence the second pass from at least that speed.  Compiled on its own, without
    fastmath (:data:`NO_FASTMATH_INTERNAL_KERNEL`).

    Parameters
    ----------
    lin : ndarray, shape (9, N)
    velocity : ndarray, shape (3, N)
    tangent : ndarray, shape (2, N)
    normal : ndarray, shape (N,)
    """
    for p in range(normal.shape[0]):
        linearise_friction_with_law(lin, tangent, normal, p, velocity[0, p], velocity[1, p], const, COULOMB)
    slow = max(SATURATION * const.v_eps, 1e-12)
    for p in range(normal.shape[0]):
        vx, vy = velocity[0, p], velocity[1, p]
        if vx * vx + vy * vy < slow * slow:
            linearise_friction_with_law(lin, tangent, normal, p, vx, vy, const, SMOOTH)


@njit(**INTERNAL_KERNEL, inline="always")
def start_friction(ws: SpatialWorkspace, const: SpatialConstants, ground: float) -> None:
    """Normal forces at the predicted velocity (``max(0, -k_g zh - (b_g + c k_g) z'p)``) and the friction's
    linearisation points: every node's predicted velocity (smooth law), each sliding node's solution of the last
    step (Coulomb)."""
    for p in range(ws.normal.shape[0]):
        mode = ws.modes[0, p]
        if mode != AIR:
            ws.normal[p] = max(0.0, kelvin_voigt(ws.pos_h[2, p], ws.vel_p[2, p], const.k_ground, ground))
        else:
            ws.normal[p] = 0.0
    if const.law == SMOOTH:  # every node has its point (of no force in the air), so that a landing has it too
        linearise_smooth_friction(ws.lin, ws.vel_p, ws.tangent, ws.normal, const)
        return
    for p in range(ws.normal.shape[0]):
        mode = ws.modes[0, p]
        if mode == AIR or mode == STICK:
            continue
        else:
            # along the velocity the last step solved for (before its projection, which may turn a slow node's
            # velocity around), unless that runs against the direction its friction was applied with: a node
            # out of mode changes (MAX_CHANGES) keeps its slide's direction, and sticks in this step's first pass
            vx, vy = ws.vel_new[0, p], ws.vel_new[1, p]
            if not vx * ws.lin[0, p] + vy * ws.lin[1, p] > 0.0:
                vx, vy = ws.lin[0, p], ws.lin[1, p]
            linearise_friction(ws.lin, ws.tangent, ws.normal, p, vx, vy, const)
            ws.lin[7, p] = vx
            ws.lin[8, p] = vy


@njit(**INTERNAL_KERNEL, inline="always")
def node_systems(ws: SpatialWorkspace, masses: np.ndarray, const: SpatialConstants, c: float, ground: float) -> None:
    """Each node's ``W`` (the inverse of mass / c plus ground and friction damping) and right-hand side ``b``."""
    for p in range(masses.shape[0]):
        m_c = masses[p] / c
        mode = ws.modes[0, p]
        for d in range(3):
            ws.rhs[d, p] = ws.momentum[d, p]
        if mode == AIR:
            ws.weight[0, p] = 1.0 / m_c
            ws.weight[1, p] = 0.0
            ws.weight[2, p] = 1.0 / m_c
            ws.weight[3, p] = 1.0 / m_c
            continue
        ws.weight[3, p] = 1.0 / (m_c + ground)
        ws.rhs[2, p] -= const.k_ground * ws.pos_h[2, p]
        if mode == STICK:
            ws.weight[0, p] = 0.0
            ws.weight[1, p] = 0.0
            ws.weight[2, p] = 0.0
            continue
        vx, vy, fx, fy = ws.lin[0, p], ws.lin[1, p], ws.lin[2, p], ws.lin[3, p]
        dxx, dxy, dyy = ws.lin[4, p], ws.lin[5, p], ws.lin[6, p]
        ws.rhs[0, p] += fx + dxx * vx + dxy * vy
        ws.rhs[1, p] += fy + dxy * vx + dyy * vy
        axx, ayy = m_c + dxx, m_c + dyy
        det = axx * ayy - dxy * dxy
        ws.weight[0, p] = ayy / det
        ws.weight[1, p] = -dxy / det
        ws.weight[2, p] = axx / det


@njit(**INTERNAL_KERNEL, inline="always")
def weighted_direction(w: np.ndarray, u: np.ndarray, p: int, a: int) -> tuple[float, float, float]:
    """``W u``: node ``p``'s ``W`` (``w[:, p]``: ``W_xx, W_xy, W_yy, W_zz``) times the direction of its unknown
    ``a``."""
    wxx, wxy, wyy, wzz = w[0, p], w[1, p], w[2, p], w[3, p]
    return wxx * u[p, a, 0] + wxy * u[p, a, 1], wxy * u[p, a, 0] + wyy * u[p, a, 1], wzz * u[p, a, 2]


@njit(**INTERNAL_KERNEL, inline="always")
def block_entry(wu: tuple[float, float, float], u: np.ndarray, p: int, c: int) -> float:
    """``u_a^T W u_c`` of node ``p``, from its weighted direction ``wu = W u_a`` (:func:`weighted_direction`)."""
    return wu[0] * u[p, c, 0] + wu[1] * u[p, c, 1] + wu[2] * u[p, c, 2]


@njit(**INTERNAL_KERNEL, inline="always")
def block_rhs(wu: tuple[float, float, float], b: np.ndarray, p: int) -> float:
    """``u_a^T W b`` of node ``p`` (``b``: the nodes' right-hand sides, (3, N))."""
    return wu[0] * b[0, p] + wu[1] * b[1, p] + wu[2] * b[2, p]


@njit(**INTERNAL_KERNEL, inline="always")
def gathered_row(
    band: np.ndarray, sol: np.ndarray, i: int, u: np.ndarray, b: np.ndarray, k: int, wu: tuple, reach: tuple
) -> None:
    """Row ``i`` of the system from the nodes ``k, k + 1, ..`` that hold its unknown, as their unknowns ``reach[q]``
    (``wu[q]``: :func:`weighted_direction` of each), entry ``d`` the sum of their terms ``u_a^T W u_{a - d}`` in
    node order (as a scatter of their blocks into a zeroed band adds them: the same bits)."""
    for d in range(BAND + 1):
        v = 0.0
        for q in range(len(reach)):
            if d <= reach[q]:
                v += block_entry(wu[q], u, k + q, reach[q] - d)
        band[i, d] = v
    r = 0.0
    for q in range(len(reach)):
        r += block_rhs(wu[q], b, k + q)
    sol[i] = r


@njit(**INTERNAL_KERNEL, inline="always")
def assemble(ws: SpatialWorkspace, const: SpatialConstants, coef: StepCoefficients) -> None:
    """The banded system ``U^T W U + C`` and its right-hand side ``U^T W b - e``: the sum over the nodes of their
    8x8 blocks ``u_a^T W u_c`` at row ``3p + NODE_ROW``, the rods' compliance and targets, the joints' ``1 / (b + c
    k)`` on the diagonal, identity rows where there is no unknown (the padding, the missing joints at the ends, a
    joint's angle without an implicit part this step).

    Gathered row by row, each entry written once (:func:`gathered_row`): rod ``k``'s row ``3k + OFFSET`` holds node
    ``k``'s unknown 5 and node ``k + 1``'s 2; joint ``k``'s vertical row (``+ 1``) node ``k``'s 6, ``k + 1``'s 3 and
    ``k + 2``'s 0; its lateral row (``+ 2``) 7, 4 and 1.  (No zeroing pass and no read-modify-write of the band:
    0.91 of a scatter's time, measured.)
    """
    band, sol = ws.band, ws.solution
    w, u, b = ws.weight, ws.directions, ws.rhs
    n = u.shape[0]
    lengths = ws.rod_scalars[0]
    for i in range(OFFSET):
        identity_row(band, sol, i)
    for k in range(n - 1):
        i = 3 * k + OFFSET
        gathered_row(
            band, sol, i, u, b, k, (weighted_direction(w, u, k, 5), weighted_direction(w, u, k + 1, 2)), (5, 2)
        )
        band[i, 0] += const.compliance * 4.0 * lengths[k] ** 2 * (w[3, k] + w[3, k + 1])
        sol[i] -= ws.rod_scalars[4, k]
        if k >= n - 2:  # no joint
            identity_row(band, sol, i + 1)
            identity_row(band, sol, i + 2)
            continue
        # joint k's two increments, written out: through a helper taking the reach as an argument the assembly took
        # 3x as long (2262 against 721 ns in a harness)
        if ws.angles[6, k] > 0.0:  # joint k's vertical increment (none without an implicit part)
            wu = (
                weighted_direction(w, u, k, 6),
                weighted_direction(w, u, k + 1, 3),
                weighted_direction(w, u, k + 2, 0),
            )
            gathered_row(band, sol, i + 1, u, b, k, wu, (6, 3, 0))
            band[i + 1, 0] += ws.angles[6, k]
        else:
            identity_row(band, sol, i + 1)
        if ws.angles[7, k] > 0.0:  # its lateral increment
            wu = (
                weighted_direction(w, u, k, 7),
                weighted_direction(w, u, k + 1, 4),
                weighted_direction(w, u, k + 2, 1),
            )
            gathered_row(band, sol, i + 2, u, b, k, wu, (7, 4, 1))
            band[i + 2, 0] += ws.angles[7, k]
        else:
            identity_row(band, sol, i + 2)
    for i in range(3 * (n - 1) + OFFSET, sol.shape[0]):  # past the last rod
        identity_row(band, sol, i)


@njit(**INTERNAL_KERNEL, inline="always")
def new_velocities(ws: SpatialWorkspace) -> None:
    """``v+ = W (b - U s)`` per node, and the holding force ``U s - b`` of the stuck nodes."""
    w = ws.weight
    for p in range(ws.directions.shape[0]):
        u = ws.directions[p]
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for a in range(8):
            s = ws.solution[3 * p + NODE_ROW + a]
            sx += u[a, 0] * s
            sy += u[a, 1] * s
            sz += u[a, 2] * s
        rx, ry, rz = ws.rhs[0, p] - sx, ws.rhs[1, p] - sy, ws.rhs[2, p] - sz
        ws.vel_new[0, p] = w[0, p] * rx + w[1, p] * ry
        ws.vel_new[1, p] = w[1, p] * rx + w[2, p] * ry
        ws.vel_new[2, p] = w[3, p] * rz
        ws.holding[0, p] = -rx
        ws.holding[1, p] = -ry


@njit(**INTERNAL_KERNEL, inline="always")
def linearisation_off(
    lin: np.ndarray, tangent: np.ndarray, normal: np.ndarray, p: int, vx: float, vy: float, const: SpatialConstants
) -> bool:
    """Whether the friction the step applied to node ``p`` (linearised in ``lin[:, p]``) is off the law at its new
    velocity ``(vx, vy)`` by more than :data:`~wormsim.solvers.fast.NEWTON_TOL` of ``mu F_n`` (``mu`` the largest
    coefficient; arrays as :func:`linearise_friction` takes them).  Compared squared: without a square root and a
    division per node the mode rules took 473 instead of 547 ns (a harness, the reference snake)."""
    ex = vx - lin[0, p]
    ey = vy - lin[1, p]
    applied_x = lin[2, p] - lin[4, p] * ex - lin[5, p] * ey
    applied_y = lin[3, p] - lin[5, p] * ex - lin[6, p] * ey
    fx, fy = friction_force(
        vx,
        vy,
        tangent[0, p],
        tangent[1, p],
        normal[p],
        const.mu_forward,
        const.mu_backward,
        const.mu_lateral,
        const.law,
        const.v_eps,
    )
    scale = max(const.mu_forward, const.mu_backward, const.mu_lateral) * normal[p]
    bound = NEWTON_TOL * scale
    return scale > 0.0 and (fx - applied_x) ** 2 + (fy - applied_y) ** 2 > bound * bound


@njit(**INTERNAL_KERNEL, inline="always")
def settle_modes(ws: SpatialWorkspace, const: SpatialConstants, coef: StepCoefficients) -> bool:
    """One pass of the active-set rules over the nodes after a solve; returns whether any mode changed."""
    mode = ws.modes[0]
    changes = ws.modes[2]
    changed = False
    worst = -1
    worst_excess = 0.0
    smooth = const.law == SMOOTH
    for p in range(mode.shape[0]):
        if changes[p] >= MAX_CHANGES:
            continue  # a node that keeps flipping keeps its last mode for this step
        zn = ws.pos_h[2, p] + coef.c * ws.vel_new[2, p]
        fnn = kelvin_voigt(ws.pos_h[2, p], ws.vel_new[2, p], const.k_ground, coef.ground)
        vx, vy = ws.vel_new[0, p], ws.vel_new[1, p]
        if mode[p] == AIR:
            if touches(zn, fnn):
                changed = True
                changes[p] += 1
                ws.normal[p] = fnn
                if not smooth and vx == 0.0 and vy == 0.0:
                    mode[p] = STICK
                else:  # about its last linearisation point (smooth law) or the velocity it lands with (Coulomb)
                    mode[p] = SLIP_FORWARD
                    if smooth:
                        relinearise_friction(ws.lin, ws.tangent, ws.normal, p, ws.lin[0, p], ws.lin[1, p], const)
                    else:
                        relinearise_friction(ws.lin, ws.tangent, ws.normal, p, vx, vy, const)
        elif not touches(zn, fnn):
            changed = True
            changes[p] += 1
            mode[p] = AIR
        elif mode[p] == STICK:
            excess = static_excess(
                ws.holding[0, p],
                ws.holding[1, p],
                ws.tangent[0, p],
                ws.tangent[1, p],
                ws.normal[p],
                const.mu0_forward,
                const.mu0_backward,
                const.mu0_lateral,
            )
            if excess > worst_excess:
                worst_excess = excess
                worst = p
        elif not smooth and vx * ws.lin[0, p] + vy * ws.lin[1, p] < 0.0:
            changed = True  # the slide ran out within the step
            changes[p] += 1
            mode[p] = STICK
        elif linearisation_off(ws.lin, ws.tangent, ws.normal, p, vx, vy, const):
            changed = True  # a Newton step on the friction law
            changes[p] += 1
            vlx, vly = ws.lin[0, p], ws.lin[1, p]
            far = math.sqrt(vlx * vlx + vly * vly) > const.v_eps and vx * vlx + vy * vly < 0.0
            if smooth and far:  # from the far side of zero: restart at rest, where the law is steepest
                relinearise_friction(ws.lin, ws.tangent, ws.normal, p, 0.0, 0.0, const)
            else:
                relinearise_friction(ws.lin, ws.tangent, ws.normal, p, vx, vy, const)
    if worst >= 0 and not changed:
        changed = True
        changes[worst] += 1
        mode[worst] = SLIP_FORWARD
        ux, uy = slip_direction(
            -ws.holding[0, worst],
            -ws.holding[1, worst],
            ws.tangent[0, worst],
            ws.tangent[1, worst],
            const.mu_forward,
            const.mu_backward,
            const.mu_lateral,
        )
        # linearised about a creep at STOP_SPEED (the speed the reference integrator releases a node with): its
        # friction is then the kinetic force along the slip direction, stiff across it, and the next pass or step
        # follows the velocity it gains.  Not about the speed its demand would give within the step: where two
        # neighbours are stuck, the rod between them carries whatever tension the vertical forces ask of it through
        # a lever of its slope (thousands of N on a nearly level rod), a creep of nanometres relieves it, and a
        # release linearised at demand * c / m (metres per second) chattered between stick and slip (the random
        # gait of tests/spatial: mean speed 20 % off the reference's, 10x its stick events)
        relinearise_friction(ws.lin, ws.tangent, ws.normal, worst, STOP_SPEED * ux, STOP_SPEED * uy, const)
    return changed


@njit(**INTERNAL_KERNEL, inline="always")
def reversed_slides(ws: SpatialWorkspace, const: SpatialConstants) -> bool:
    """Whether a node slid through the whole step under Coulomb friction but ends it linearised against the
    direction it started with (it left the ground and landed again the other way): a jump in its friction, as
    a mode change is (the planar model's slip modes carry the direction, so there it is one)."""
    if const.law == SMOOTH:
        return False
    for p in range(ws.normal.shape[0]):
        if ws.modes[0, p] == SLIP_FORWARD and ws.modes[1, p] == SLIP_FORWARD:
            if ws.lin[0, p] * ws.lin[7, p] + ws.lin[1, p] * ws.lin[8, p] < 0.0:
                return True
    return False


@njit(**INTERNAL_KERNEL, inline="always")
def advance(
    ws: SpatialWorkspace, const: SpatialConstants, coef: StepCoefficients, bdf2: bool
) -> tuple[float, float, float, float, float]:
    """Move to ``t + h``: ``P+ = Ph + c v+`` (stuck nodes held in the ground plane), the friction force each
    node felt into ``ws.holding``; returns the dampers', ground's and friction's powers at ``t + h`` and the
    actuators' power and its positive part (summed over the joints' angles) at the step's sample time, W, less
    what the servos' limits took off the torques (``ws.angles[2:]``) times the same rates; the actuators' demands
    at the same time into ``ws.angles[10:14]`` (:func:`actuator_demands`)."""
    n = ws.pos.shape[1]
    p_ground = 0.0
    p_fric = 0.0
    for p in range(n):
        mode = ws.modes[0, p]
        if mode == STICK:
            ws.vel_new[0, p] = 0.0
            ws.vel_new[1, p] = 0.0
        elif mode == AIR:
            ws.holding[0, p] = 0.0
            ws.holding[1, p] = 0.0
        else:  # the linearised law the step applied
            ex = ws.vel_new[0, p] - ws.lin[0, p]
            ey = ws.vel_new[1, p] - ws.lin[1, p]
            ws.holding[0, p] = ws.lin[2, p] - ws.lin[4, p] * ex - ws.lin[5, p] * ey
            ws.holding[1, p] = ws.lin[3, p] - ws.lin[5, p] * ex - ws.lin[6, p] * ey
        if mode != AIR:
            p_ground += kelvin_voigt(ws.pos_h[2, p], ws.vel_new[2, p], const.k_ground, coef.ground) * ws.vel_new[2, p]
        p_fric += ws.holding[0, p] * ws.vel_new[0, p] + ws.holding[1, p] * ws.vel_new[1, p]
    for d in range(3):  # the state moves on in a loop of its own, without the modes' branches (35 ns less)
        for p in range(n):
            ws.pos_old[d, p] = ws.pos[d, p]
            ws.vel_old[d, p] = ws.vel[d, p]
            ws.pos[d, p] = ws.pos_h[d, p] + coef.c * ws.vel_new[d, p]
            ws.vel[d, p] = ws.vel_new[d, p]
    if const.contact_radius > 0.0:  # the self-contact's forces, counted with the ground's (both contact forces)
        for d in range(3):
            for p in range(n):
                p_ground += ws.contact[3 + d, p] * ws.vel[d, p]
    p_damp = 0.0
    # the actuators' power at the step's sample time: at t + h with the solved rates G v+ (BDF2), at t with the
    # rates G v there (Euler, where the predicted velocity is v); the angle law's does not depend on the rates, the
    # torque law's tau_act psi' does, and rates predicted for t + h miss what an event within the step does to them
    rest = ws.rest
    row = 4 if bdf2 else 0
    power = 0.0
    positive = 0.0
    limited = const.torque_limit < math.inf or const.torque_limit_lateral < math.inf
    for j in range(ws.grad.shape[0]):
        rate_v, rate_l = joint_rates(ws.grad[j], ws.vel, j)
        p_damp -= const.damping * rate_v * rate_v + const.damping_lateral * rate_l * rate_l
        if not bdf2:
            rate_v, rate_l = ws.angles[14, j], ws.angles[15, j]  # Euler: the predicted velocity is v
        power_v = muscle_power(
            ws.angles[0, j], rate_v, rest[row, j], rest[row + 1, j], const.stiffness, const.drive_law
        )
        power_l = muscle_power(
            ws.angles[1, j],
            rate_l,
            rest[row + 2, j],
            rest[row + 3, j],
            const.stiffness_lateral,
            const.drive_law_lateral,
        )
        if limited:  # the servos' torques fell short of the laws' by the excesses
            power_v -= (ws.angles[2, j] + ws.angles[4, j] * rate_v) * rate_v
            power_l -= (ws.angles[3, j] + ws.angles[5, j] * rate_l) * rate_l
        actuator_demands(ws, const, coef, j, bdf2, rate_v, rate_l)
        power += power_v + power_l
        positive += max(power_v, 0.0) + max(power_l, 0.0)
    return p_damp, p_ground, p_fric, power, positive


@njit(**INTERNAL_KERNEL, inline="always")
def actuator_demands(
    ws: SpatialWorkspace,
    const: SpatialConstants,
    coef: StepCoefficients,
    j: int,
    bdf2: bool,
    rate_v: float,
    rate_l: float,
) -> None:
    """Joint ``j``'s two actuators' torques and powers ``tau psi'`` at the step's sample time into
    ``ws.angles[10:14]``, by the clipped laws (:func:`~wormsim.forces.actuator_torque`) at the state there: in
    BDF2 steps the end (the angles the step's linearisation gives, ``psi + G (P+ - Pp)``, the solved rates), in
    Euler steps the start; ``rate_v``, ``rate_l`` the rates there, with the commands there."""
    row = 4 if bdf2 else 0
    psi, lat = ws.angles[0, j], ws.angles[1, j]
    if bdf2:
        pred_v, pred_l = ws.angles[14, j], ws.angles[15, j]
        psi += coef.c * (rate_v - coef.predicted * pred_v)
        lat += coef.c * (rate_l - coef.predicted * pred_l)
    torque_v = actuator_torque(
        psi,
        rate_v,
        ws.rest[row, j],
        const.stiffness,
        const.damping,
        const.drive_law,
        const.torque_limit,
        const.inv_speed_limit,
    )
    torque_l = actuator_torque(
        lat,
        rate_l,
        ws.rest[row + 2, j],
        const.stiffness_lateral,
        const.damping_lateral,
        const.drive_law_lateral,
        const.torque_limit_lateral,
        const.inv_speed_limit_lateral,
    )
    ws.angles[10, j] = torque_v
    ws.angles[11, j] = torque_l
    ws.angles[12, j] = torque_v * rate_v
    ws.angles[13, j] = torque_l * rate_l


@njit(**INTERNAL_KERNEL, inline="always")
def project_rods(ws: SpatialWorkspace, inv_mass: np.ndarray, compliance: float) -> tuple[float, float]:
    """Project positions onto ``|r_a| = L_a`` and velocities onto ``d|r_a|/dt = L_a'`` (stuck nodes held in the
    ground plane): one mass-weighted Gauss-Newton step each, through the tridiagonal ``J W J^T``, as RATTLE.

    Returns the largest relative length error ``|phi_a| / (2 L_a^2)`` and stretching-rate error (m/s) after it.
    """
    pos, vel, mode = ws.pos, ws.vel, ws.modes[0]
    lengths, rates, inv_2l2 = ws.rod_scalars[0], ws.rod_scalars[1], ws.rod_scalars[3]
    lam, lam_v, diag, off = ws.projection[0], ws.projection[1], ws.projection[2], ws.projection[3]
    r = ws.rods[0]  # scratch: the rods at the new positions
    nr = lengths.shape[0]
    for a in range(nr):
        for d in range(3):
            r[d, a] = pos[d, a + 1] - pos[d, a]
    for a in range(nr):
        wa, wb = inv_mass[a], inv_mass[a + 1]
        ha = 0.0 if mode[a] == STICK else wa  # the ground-plane weights
        hb = 0.0 if mode[a + 1] == STICK else wb
        plane2 = r[0, a] * r[0, a] + r[1, a] * r[1, a]
        diag[a] = 4.0 * (plane2 * (ha + hb) + r[2, a] * r[2, a] * (wa + wb) + compliance * lengths[a] ** 2 * (wa + wb))
        if a + 1 < nr:
            off[a] = -4.0 * ((r[0, a] * r[0, a + 1] + r[1, a] * r[1, a + 1]) * hb + r[2, a] * r[2, a + 1] * wb)
        phi = -lengths[a] * lengths[a]
        phid = -lengths[a] * rates[a]
        for d in range(3):
            phi += r[d, a] * r[d, a]
            phid += r[d, a] * (vel[d, a + 1] - vel[d, a])
        lam[a] = phi
        lam_v[a] = 2.0 * phid
    diag[0] = 1.0 / diag[0]
    for a in range(1, nr):  # Thomas algorithm; diag holds inverses
        f = off[a - 1] * diag[a - 1]
        diag[a] = 1.0 / (diag[a] - f * off[a - 1])
        lam[a] -= f * lam[a - 1]
        lam_v[a] -= f * lam_v[a - 1]
    lam[nr - 1] *= diag[nr - 1]
    lam_v[nr - 1] *= diag[nr - 1]
    for a in range(nr - 2, -1, -1):
        lam[a] = (lam[a] - off[a] * lam[a + 1]) * diag[a]
        lam_v[a] = (lam_v[a] - off[a] * lam_v[a + 1]) * diag[a]
    for p in range(inv_mass.shape[0]):
        w = 2.0 * inv_mass[p]
        for d in range(3):
            cp = 0.0
            cv = 0.0
            if p > 0:
                cp += r[d, p - 1] * lam[p - 1]
                cv += r[d, p - 1] * lam_v[p - 1]
            if p < nr:
                cp -= r[d, p] * lam[p]
                cv -= r[d, p] * lam_v[p]
            if d == 2 or mode[p] != STICK:
                pos[d, p] -= cp * w
                vel[d, p] -= cv * w
    err = 0.0
    rate_err = 0.0
    for a in range(nr):
        size2 = 0.0
        stretch = 0.0
        for d in range(3):
            dd = pos[d, a + 1] - pos[d, a]
            size2 += dd * dd
            stretch += dd * (vel[d, a + 1] - vel[d, a])
        e = abs(size2 - lengths[a] * lengths[a]) * inv_2l2[a]
        if not e <= err:  # also catches NaN
            err = e
        er = abs(stretch * (2.0 * lengths[a] * inv_2l2[a]) - rates[a])  # 1 / L_a without a division, as the planar step
        if er > rate_err:
            rate_err = er
    return err, rate_err


@njit(**INTERNAL_KERNEL, inline="always")
def update_directors(ws: SpatialWorkspace, cos_heading: float, sin_heading: float) -> float:
    """Set each rod's axis memory to its lateral axis at the new positions, with the sign the old memory gives;
    returns the smallest cosine of a rod's angle from the start heading (:func:`heading_cosine`, from the same
    rod directions)."""
    pos, m = ws.pos, ws.directors
    least = 1.0
    for a in range(m.shape[1]):
        rx, ry, rz = pos[0, a + 1] - pos[0, a], pos[1, a + 1] - pos[1, a], pos[2, a + 1] - pos[2, a]
        tx, ty, _, m[0, a], m[1, a], m[2, a], _, _, _, _ = rod_frame(rx, ry, rz, m[0, a], m[1, a], m[2, a])
        least = min(least, cos_heading * tx + sin_heading * ty)
    return least


@njit(**INTERNAL_KERNEL, inline="always")
def heading_cosine(pos: np.ndarray, cos_heading: float, sin_heading: float) -> float:
    """Smallest cosine of a rod's angle from the start heading (shape (3, N) positions)."""
    least = 1.0
    for a in range(pos.shape[1] - 1):
        rx, ry, rz = pos[0, a + 1] - pos[0, a], pos[1, a + 1] - pos[1, a], pos[2, a + 1] - pos[2, a]
        least = min(least, (cos_heading * rx + sin_heading * ry) / math.sqrt(rx * rx + ry * ry + rz * rz))
    return least


@njit(**INTERNAL_KERNEL)
def centre_of_mass(pos: np.ndarray, masses: np.ndarray) -> tuple[float, float]:
    """Centre-of-mass ``(x, y)``."""
    cx = 0.0
    cy = 0.0
    for p in range(masses.shape[0]):
        cx += masses[p] * pos[0, p]
        cy += masses[p] * pos[1, p]
    total = masses.sum()
    return cx / total, cy / total


@njit(**INTERNAL_KERNEL, inline="always")
def step_coefficients(h: float, bdf2: bool, const: SpatialConstants) -> StepCoefficients:
    """:class:`StepCoefficients` of an Euler (``bdf2`` False) or a BDF2 step of size ``h``."""
    c = 2.0 * h / 3.0 if bdf2 else h
    history = 1.0 / 3.0 if bdf2 else 0.0
    flag = 1.0 if bdf2 else 0.0
    return StepCoefficients(
        c,
        history,
        flag,
        flag,
        const.damping + c * const.stiffness,
        const.damping_lateral + c * const.stiffness_lateral,
        const.b_ground + c * const.k_ground,
    )


@njit(**INTERNAL_KERNEL)
def spatial_step(
    ws: SpatialWorkspace,
    masses: np.ndarray,
    inv_mass: np.ndarray,
    const: SpatialConstants,
    h: float,
    bdf2: bool,
    cos_heading: float,
    sin_heading: float,
) -> StepReport:
    """One step of size ``h`` on the workspace: from the state at ``t`` in ``ws.pos, ws.vel, ws.modes[0]`` (and
    one step back in ``ws.pos_old, ws.vel_old``) to the state at ``t + h`` in the same arrays.

    The rod lengths at ``t + h`` (``ws.rod_scalars``) and the rest angles at ``t`` and ``t + h`` (``ws.rest``)
    must be filled in by the caller.  ``bdf2`` False makes it an implicit Euler step.
    """
    coef = step_coefficients(h, bdf2, const)
    predict(ws, coef.history, coef.extrapolation)
    linearise_rods(ws, coef.c, coef.predicted)
    largest_lateral = joint_forces(ws, masses, const, coef.c * coef.predicted, coef.joint, coef.joint_lateral)
    touching = self_contact(ws, inv_mass, const, coef.c) if const.contact_radius > 0.0 else 0
    tangents_ok = body_tangents(ws)
    anisotropic = not (const.mu_forward == const.mu_backward == const.mu_lateral)
    if largest_lateral >= MAX_LATERAL_BEND or (anisotropic and not tangents_ok):
        return StepReport(STATUS_SINGULAR_CONFIGURATION, 0, True, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    unknown_directions(ws)
    for p in range(masses.shape[0]):
        m_c = masses[p] / coef.c
        for d in range(3):
            ws.momentum[d, p] += m_c * ws.vel_h[d, p]
        ws.modes[1, p] = ws.modes[0, p]
        ws.modes[2, p] = 0
    start_friction(ws, const, coef.ground)
    settled = False
    solves = 0
    for _iteration in range(2 * masses.shape[0] + 4):
        solves += 1
        node_systems(ws, masses, const, coef.c, coef.ground)
        assemble(ws, const, coef)
        if not banded_solve(ws.band, ws.inv_pivot, ws.solution, ws.band_scratch):
            return StepReport(STATUS_SINGULAR, solves, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        new_velocities(ws)
        if settle_modes(ws, const, coef):
            continue
        if touching > 0 and correct_contact(ws, const, coef.c, touching):
            continue  # the modes settled, the self-contact's pushes not yet
        settled = True
        break
    p_damp, p_ground, p_fric, power, positive = advance(ws, const, coef, bdf2)
    err, rate_err = project_rods(ws, inv_mass, const.compliance)
    rod_cos = update_directors(ws, cos_heading, sin_heading)
    status = STATUS_OK if err <= MAX_LENGTH_ERROR else STATUS_DIVERGED
    return StepReport(status, solves, settled, power, positive, p_damp, p_ground, p_fric, err, rate_err, rod_cos)


class SpatialRunSummary(NamedTuple):
    """What one fixed-step spatial run (:func:`spatial_run`) yields besides its samples."""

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


@njit(**KERNEL)
def initial_modes(ws: SpatialWorkspace, const: SpatialConstants) -> None:
    """Contact modes at the start: contact by the indicator of eq. (13); at rest under Coulomb friction, stuck."""
    for p in range(ws.pos.shape[1]):
        z, z_rate = ws.pos[2, p], ws.vel[2, p]
        if touches(z, kelvin_voigt(z, z_rate, const.k_ground, const.b_ground)):
            if const.law != SMOOTH and ws.vel[0, p] == 0.0 and ws.vel[1, p] == 0.0:
                ws.modes[0, p] = STICK
            else:
                ws.modes[0, p] = SLIP_FORWARD
                ws.lin[0, p] = ws.vel[0, p]
                ws.lin[1, p] = ws.vel[1, p]
        else:
            ws.modes[0, p] = AIR


@njit(**KERNEL)
def load_state(ws: SpatialWorkspace, y: np.ndarray) -> None:
    """``[positions, velocities, directors, works]`` (:mod:`wormsim.spatial.model`) into the workspace; the state
    one step back is the same."""
    n = ws.pos.shape[1]
    nr = n - 1
    for d in range(3):
        for p in range(n):
            ws.pos[d, p] = y[d * n + p]
            ws.vel[d, p] = y[3 * n + d * n + p]
            ws.pos_old[d, p] = ws.pos[d, p]
            ws.vel_old[d, p] = ws.vel[d, p]
        for a in range(nr):
            ws.directors[d, a] = y[6 * n + d * nr + a]
    for w in range(N_QUADRATURES):
        ws.work[w] = y[6 * n + 3 * nr + w]


@njit(**KERNEL)
def store_state(ws: SpatialWorkspace, row: np.ndarray) -> None:
    """The workspace's state into ``row`` (the layout of :func:`load_state`)."""
    n = ws.pos.shape[1]
    nr = n - 1
    for d in range(3):
        for p in range(n):
            row[d * n + p] = ws.pos[d, p]
            row[3 * n + d * n + p] = ws.vel[d, p]
        for a in range(nr):
            row[6 * n + d * nr + a] = ws.directors[d, a]
    for w in range(N_QUADRATURES):
        row[6 * n + 3 * nr + w] = ws.work[w]


@njit(**INTERNAL_KERNEL)
def set_wave_rotation(ws: SpatialWorkspace, vertical: np.ndarray, lateral: np.ndarray) -> None:
    """The rotation from joint to joint of both waves (``sin, cos`` of their ``theta``) into ``ws``, once per
    run: :func:`prescribe` reads it."""
    ws.wave_rotation[0], ws.wave_rotation[1] = math.sin(vertical[2]), math.cos(vertical[2])
    ws.wave_rotation[2], ws.wave_rotation[3] = math.sin(lateral[2]), math.cos(lateral[2])


@njit(**INTERNAL_KERNEL)
def prescribe(
    ws: SpatialWorkspace,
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
    if stretch[0] != 0.0 or not s[0, 0] > 0.0:  # constant rods: filled once (a length is never 0)
        rod_length_wave_into(t, base_lengths, stretch[0], stretch[1], stretch[2], s[0], s[1], s[2])
        for a in range(base_lengths.shape[0]):
            s[3, a] = 0.5 / (s[0, a] * s[0, a])
    r, rot = ws.rest, ws.wave_rotation
    travelling_wave_rotation_into(
        t,
        vertical[0],
        vertical[1],
        vertical[2],
        rot[0],
        rot[1],
        vertical[3],
        vertical[4],
        vertical[5],
        vertical[6:],
        r[row],
        r[row + 1],
    )
    travelling_wave_rotation_into(
        t,
        lateral[0],
        lateral[1],
        lateral[2],
        rot[2],
        rot[3],
        lateral[3],
        lateral[4],
        lateral[5],
        lateral[6:],
        r[row + 2],
        r[row + 3],
    )


@njit(**KERNEL, nogil=True)
def spatial_run(
    ws: SpatialWorkspace,
    y0: np.ndarray,
    masses: np.ndarray,
    base_lengths: np.ndarray,
    vertical: np.ndarray,
    lateral: np.ndarray,
    stretch: np.ndarray,
    const: SpatialConstants,
    dt: float,
    n_steps: int,
    order: int,
    window_start: float,
    heading: float,
    out_every: int,
    out_y: np.ndarray,
    out_mode: np.ndarray,
    y_end: np.ndarray,
    t0: float,
    resume: bool,
) -> SpatialRunSummary:
    """Integrate ``n_steps`` fixed steps of size ``dt`` from the state ``y0`` (shape (9N + 2,)) at ``t0``
    (``resume``: with the contact modes ``ws`` holds from the run before, a segment of a controlled run); the
    state where the run stopped is written into ``y_end`` (the same shape; :func:`load_state`, :func:`store_state`
    in the one call, which saves a controlled run two calls with the workspace per piece).

    Every ``out_every``-th state (from step 0, and the last) is written into ``out_y`` (shape
    (S, 9N + 2)) and its modes into ``out_mode`` (S, N); ``out_every = 0`` and empty arrays for metrics
    only.  Every figure of the
    summary is taken at every step.  ``order`` 2: BDF2 after steps without mode changes, else implicit
    Euler; 1: Euler throughout.
    """
    load_state(ws, y0)
    summary = run_steps(
        ws,
        masses,
        1.0 / masses,
        base_lengths,
        vertical,
        lateral,
        stretch,
        const,
        dt,
        n_steps,
        order,
        window_start,
        heading,
        out_every,
        out_y,
        out_mode,
        t0,
        resume,
    )
    store_state(ws, y_end)
    return summary


@njit(**INTERNAL_KERNEL)
def run_steps(
    ws: SpatialWorkspace,
    masses: np.ndarray,
    inv_mass: np.ndarray,
    base_lengths: np.ndarray,
    vertical: np.ndarray,
    lateral: np.ndarray,
    stretch: np.ndarray,
    const: SpatialConstants,
    dt: float,
    n_steps: int,
    order: int,
    window_start: float,
    heading: float,
    out_every: int,
    out_y: np.ndarray,
    out_mode: np.ndarray,
    t0: float,
    resume: bool,
) -> SpatialRunSummary:
    """The loop of :func:`spatial_run` (compiled without reference counting; ``inv_mass = 1 / masses``)."""

    n = masses.shape[0]
    work_row = 6 * n + 3 * (n - 1)
    h = dt
    cos_h, sin_h = math.cos(heading), math.sin(heading)
    if not resume:
        initial_modes(ws, const)
    set_wave_rotation(ws, vertical, lateral)
    prescribe(ws, t0, base_lengths, vertical, lateral, stretch, 0)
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
    dissipated_last = (0.0, 0.0, 0.0)
    com = com_start
    for step in range(n_steps + 1):
        if out_every > 0 and (step % out_every == 0 or step == n_steps) and i_out < out_y.shape[0]:
            store_state(ws, out_y[i_out])
            for p in range(n):
                out_mode[i_out, p] = ws.modes[0, p]
            out_y[i_out, work_row] += (t - t_power) * power_last  # actuator work up to t
            out_y[i_out, work_row + 4] += (t - t_power) * positive_last
            i_out += 1
        if step == n_steps:
            break
        t_next = t0 + (step + 1) * h
        prescribe(ws, t_next, base_lengths, vertical, lateral, stretch, 4)
        bdf2 = order == 2 and not restart
        report = spatial_step(ws, masses, inv_mass, const, h, bdf2, cos_h, sin_h)
        solves += report.solves
        if report.status == STATUS_SINGULAR or report.status == STATUS_SINGULAR_CONFIGURATION:
            status = report.status
            break
        unsettled += 0 if report.settled else 1
        t_sample = t_next if bdf2 else t
        half_span = 0.5 * (t_sample - t_demand)  # the demands, sampled with the actuator power
        record_demands(ws.demands, ws.angles[10], ws.angles[12], half_span, 0)
        record_demands(ws.demands, ws.angles[11], ws.angles[13], half_span, ws.angles.shape[1])
        t_demand = t_sample
        ws.work[0] += 0.5 * (t_sample - t_power) * (report.actuator_power + power_last)
        ws.work[4] += 0.5 * (t_sample - t_power) * (report.positive_power + positive_last)
        t_power, power_last, positive_last = t_sample, report.actuator_power, report.positive_power
        restart, c_switch, c_stick, c_slip = count_mode_changes(ws.modes[1], ws.modes[0])
        restart = restart or reversed_slides(ws, const)  # the next step is an Euler step after a jump
        contacts += c_switch
        sticks += c_stick
        slips += c_slip
        # dissipated powers at t + h: trapezoidal with those at t in BDF2 steps, times h in Euler steps
        w_new, w_old = (0.5 * h, 0.5 * h) if bdf2 else (h, 0.0)
        ws.work[1] += w_new * report.damping_power + w_old * dissipated_last[0]
        ws.work[2] += w_new * report.ground_power + w_old * dissipated_last[1]
        ws.work[3] += w_new * report.friction_power + w_old * dissipated_last[2]
        dissipated_last = (report.damping_power, report.ground_power, report.friction_power)
        for row in range(4):
            for j in range(ws.rest.shape[1]):
                ws.rest[row, j] = ws.rest[row + 4, j]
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
    ws.work[0] += (t - t_power) * power_last  # the tail after the last power sample
    ws.work[4] += (t - t_power) * positive_last
    close_demands(ws.demands, t - t_demand)
    return SpatialRunSummary(
        status,
        t,
        com_start,
        com_ws,
        com,
        max_err,
        max_rate_err,
        ws.work[0],
        ws.work[4],
        sticks,
        slips,
        contacts,
        unsettled,
        solves,
        min_cos,
    )


class SpatialOutcome(NamedTuple):
    """How a checked spatial run ended (:func:`run_fast_spatial`) and its finest run's summary."""

    status: int
    """The finest run's status, or :data:`~wormsim.solvers.fast.STATUS_INACCURATE` if its check failed."""
    run: SpatialRunSummary
    linear_solves: int
    """Linear solves of every run, the check's included."""
    n_steps: int
    dt: float
    """Step of the finest run, s."""
    speed_error_estimate: float
    """Step-doubling estimate of the error of the mean ground velocity (its norm), m/s; NaN unchecked."""
    max_rod_angle: float
    """Largest angle of a rod from the start heading over the finest run, rad."""
    demand_sums: np.ndarray
    """The actuators' raw demand sums over the finest run (:mod:`wormsim.demands`), shape (4, 2 (N-2))."""


def window_velocity(run: SpatialRunSummary, span: float) -> np.ndarray:
    """Mean centre-of-mass ground velocity ``(x, y)`` over the mean-speed window of length ``span``, m/s."""
    return (np.asarray(run.com_end) - np.asarray(run.com_window_start)) / span


def run_fast_spatial(
    model: SpatialWorm,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    settings: FastSettings,
    output_dt: float | None = None,
) -> tuple[SpatialOutcome, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run :func:`spatial_run` on ``model`` with the step-doubling check (:func:`~wormsim.solvers.fast.step_doubling`)
    on the mean ground velocity (the vector): raises nothing, the outcome's status says how it ended.

    Returns
    -------
    outcome : SpatialOutcome
    t : ndarray, shape (S,)
        Sample times (empty without ``output_dt``).
    y : ndarray, shape (S, state_size)
    mode : ndarray of int64, shape (S, N)
    y_end : ndarray, shape (state_size,)
    """
    y0 = np.asarray(y0, dtype=float)
    n = model.n_nodes
    plan = output_plan(t_end, settings, output_dt, y0.size, n)
    span = t_end - window_start

    workspaces: dict[float, SpatialWorkspace] = {}  # by step: the finest run's holds the demands

    start_torque, start_rate = model.actuator_outputs(np.zeros(1), y0[None, :])

    def run(step: float, steps: int, every: int, into_y: np.ndarray, into_mode: np.ndarray, end: np.ndarray):
        workspaces[step] = ws = make_workspace(n, model.const.contact_radius > 0.0)
        seed_demands(ws.demands, start_torque[0], start_rate[0])
        args = (model.masses, model.base_lengths, model.vertical, model.lateral, model.stretch, model.const)
        return spatial_run(
            ws,
            y0,
            *args,
            step,
            steps,
            settings.order,
            window_start,
            model.heading,
            every,
            into_y,
            into_mode,
            end,
            0.0,
            False,
        )

    velocity = lambda res: tuple(window_velocity(res, span))  # noqa: E731
    checked = step_doubling(
        run, velocity, plan.n_steps, plan.dt, plan.out_every, settings, plan.out_y, plan.out_mode, plan.y_end
    )
    res = checked.run
    angle = math.acos(max(-1.0, min(1.0, res.min_heading_cos)))
    outcome = SpatialOutcome(
        checked.status,
        res,
        checked.linear_solves,
        checked.n_steps,
        checked.dt,
        checked.speed_error_estimate,
        angle,
        workspaces[checked.dt].demands[:N_SUMS].copy(),
    )
    times = sample_times(plan.samples, plan.out_every * plan.dt, t_end)
    return outcome, times, plan.out_y, plan.out_mode, plan.y_end


def failure_cause(outcome: SpatialOutcome) -> str:
    """Why a run did not end with :data:`STATUS_OK`, in one line (without the time)."""
    return fast.failure_cause(outcome, CAUSES)


def integrate_fast_spatial(
    model: SpatialWorm,
    y0: np.ndarray,
    t_end: float,
    window_start: float,
    settings: FastSettings,
    output_dt: float | None = None,
) -> Trajectory:
    """:func:`run_fast_spatial`, packaged as a :class:`~wormsim.solvers.base.Trajectory`.

    Raises
    ------
    SimulationError
        If the run diverges, reaches a singular configuration, or (with the check) its error estimate stays
        above tolerance.
    """
    outcome, t, out_y, out_mode, y_end = run_fast_spatial(model, y0, t_end, window_start, settings, output_dt)
    run = outcome.run
    coms = (run.com_start, run.com_window_start, run.com_end)
    return fast.fast_trajectory(outcome, t, out_y, out_mode, y_end, model.quadrature_start, coms, CAUSES)
