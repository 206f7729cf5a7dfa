"""The spatial state Jacobian from banded pieces: O(1) right-hand sides per Jacobian instead of O(N).

The accelerations of the spatial chain are ``q'' = h(y, lam(y))`` with, at fixed rod multipliers ``lam``
(as in the planar :mod:`wormsim.jacobians`, in 3-D),

    h(y, lam) = W (F(y) - phi_q^T lam)          (3N, banded in the nodes)
    g(y, lam) = S(q) lam - (phi_q W F - eta)(y)  (N-1, the multipliers' equation (18); g(y, lam(y)) = 0)

(``W`` the inverse masses, zero along x and y on stuck nodes; ``S = phi_q W phi_q^T`` the tridiagonal Schur
complement, with the model's relative compliance; ``eta`` the Baumgarte terms of eq. (17) as
:func:`~wormsim.rods.multiplier_rhs` writes them), so that

    d q'' / d y = h_y - h_lam S^-1 g_y,        h_lam = -W phi_q^T,  g_lam = S.

``h`` and ``g`` are not evaluated from a second copy of the force laws: one call of the model's
:func:`~wormsim.spatial.model.motion_at` at a state ``y'`` yields ``q''(y') = h(y', lam*(y'))`` and ``lam*(y')``
(``S(q') lam* = 2 phi_q W F - eta``), hence, at the multipliers ``lam`` of the unperturbed state,

    h(y', lam) = q''(y') + W phi_q(q')^T (lam*(y') - lam),     g(y', lam) = S(q') (lam - lam*(y')).

Node ``k`` of ``h`` depends on the nodes ``k-2..k+2`` (three joints, with the axis memories of their rods) and rod
``i`` of ``g`` on the nodes ``i-2..i+3``; the memory rate of rod ``a`` on the nodes ``a, a+1`` and its own memory.
So the forward differences perturb every :data:`GROUP_SPACING`-th node at once, one of its nine coordinates
(position, velocity, axis memory) at a time: ``9 * GROUP_SPACING = 54`` evaluations for any N, where the dense
forward difference took ``9N - 3``.  :func:`dense_jacobian` assembles ``d(dy/dt)/dy`` from the pieces with one
tridiagonal solve per column, O(N^2) (the dense difference was O(N^2) evaluations of O(N) each, O(N^3)).

Nothing depends on the works (the last :data:`~wormsim.spatial.model.N_QUADRATURES` entries of the state); their
own rows (the powers) are left zero, as in the planar structured Jacobian: the implicit integrator's Newton
correction of a work is then its residual over the Newton matrix's diagonal, and the works, which feed back into
nothing, converge with the rest of the state.

**Newton systems in O(N).**  :func:`factor_newton` and :func:`solve_newton` solve ``(a I - b J) x = r`` through the
banded augmented system in ``(dv, dlam)`` with the positions eliminated (:func:`assemble_newton`; per node
``[x', y', z', lam]``, bandwidths :data:`LOWER` = :data:`UPPER` = 11 for any N), as the planar
:mod:`wormsim.solvers._structured` does for the planar blocks (the assembly is one function for both layouts,
:func:`wormsim.jacobians.assemble_reduced_newton`).  The reference integrator's Radau and BDF call them through
:attr:`wormsim.spatial.worm.SpatialWorm.newton_solvers` (:func:`wormsim.solvers._structured.with_newton`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit
from scipy.linalg import lapack

from wormsim.contact import STICK
from wormsim.dynamics import ChainConstants, inverse_masses
from wormsim.jacobians import assemble_reduced_newton, reduced_newton_rhs
from wormsim.kinematics import rod_length_wave
from wormsim.rods import schur_complement, solve_tridiagonal
from wormsim.spatial.model import motion_at, unpack_state

if TYPE_CHECKING:
    from wormsim.chain import ChainBody

GROUP_SPACING = 6
"""Nodes perturbed together are this far apart: no row of ``h``, ``g`` or the memory rates sees two of them."""
COLUMNS = 9
"""State coordinates per node: position (x, y, z), velocity (x', y', z'), the axis memory of the rod to the next
node (m_x, m_y, m_z; none at the head node)."""
H_BAND = 5
"""Nodes ``k-2..k+2`` seen by node ``k``'s accelerations ``h``."""
G_BAND = 6
"""Nodes ``i-2..i+3`` seen by rod ``i``'s multiplier equation ``g``."""
RELATIVE_STEP = 1e-8
"""Forward-difference step, relative to ``max(1, |y_j|)`` (as the dense difference's)."""


@njit(cache=True)
def local_residuals(
    t: float,
    y: np.ndarray,
    lam: np.ndarray,
    body: ChainBody,
    mode: np.ndarray,
    const: ChainConstants,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``h(y, lam)``, ``g(y, lam)`` of the module docstring, the memory rates and the model's own multipliers.

    Parameters
    ----------
    t : float
    y : ndarray, shape (9N + 2,)
        The spatial state (:mod:`wormsim.spatial.model`).
    lam : ndarray, shape (N-1,)
        The multipliers at which ``h`` and ``g`` are taken.
    body, mode, const
        As :func:`~wormsim.spatial.model.spatial_derivative` takes them.

    Returns
    -------
    h : ndarray, shape (3, N)
        Accelerations at the multipliers ``lam``: ``q''(y) + W phi_q^T (lam*(y) - lam)``.
    g : ndarray, shape (N-1,)
        ``S(q) (lam - lam*(y))``; zero at ``lam = lam*(y)``.
    rates : ndarray, shape (3, N-1)
        The axis memories' rates ``m'``.
    lam_star : ndarray, shape (N-1,)
        The model's multipliers at ``y``.
    """
    n = body.masses.shape[0]
    nr = n - 1
    motion = motion_at(t, y, body, mode, const)
    pos, _, _ = unpack_state(y, n)
    inv_mass = inverse_masses(body.masses, mode, 3)
    lam_star = motion.multipliers
    dlam = lam_star - lam
    h = motion.acceleration.copy()
    for k in range(n):
        for d in range(3):
            # W phi_q^T dlam: the rod force on node k is 2 (r_{k-1} lam_{k-1} - r_k lam_k), eq. (16)
            c = 0.0
            if k > 0:
                c += 2.0 * (pos[d, k] - pos[d, k - 1]) * dlam[k - 1]
            if k < nr:
                c -= 2.0 * (pos[d, k + 1] - pos[d, k]) * dlam[k]
            h[d, k] += inv_mass[d, k] * c
    lengths = rod_length_wave(t, body.base_lengths, body.stretch[0], body.stretch[1], body.stretch[2])[0]
    lower, diag, upper = schur_complement(pos, inv_mass, lengths, const.compliance)
    g = np.empty(nr)
    for i in range(nr):
        s = -diag[i] * dlam[i]
        if i > 0:
            s -= lower[i] * dlam[i - 1]
        if i + 1 < nr:
            s -= upper[i] * dlam[i + 1]
        g[i] = s
    return h, g, motion.director_rates, lam_star


@njit(cache=True)
def _state_index(n: int, node: int, c: int) -> int:
    """Index in the state of coordinate ``c`` (0..8: x, y, z, x', y', z', m_x, m_y, m_z) of ``node``; -1 for the
    head node's (absent) memory."""
    if c < 6:
        return c * n + node
    if node >= n - 1:
        return -1
    return 6 * n + (c - 6) * (n - 1) + node


@njit(cache=True)
def banded_blocks(
    t: float,
    y: np.ndarray,
    body: ChainBody,
    mode: np.ndarray,
    const: ChainConstants,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The banded pieces of ``d(dy/dt)/dy`` at the state ``y`` (shape (9N + 2,)), by grouped forward differences.

    Returns
    -------
    h_y : ndarray, shape (N, 3, 5, 9)
        ``h_y[k, a, d, c] = d h_(a, node k) / d y_(c, node k+d-2)``: ``a`` one of x, y, z; ``c`` one of the
        :data:`COLUMNS` coordinates x, y, z, x', y', z', m_x, m_y, m_z.
    g_y : ndarray, shape (N-1, 6, 9)
        ``g_y[i, d, c] = d g_i / d y_(c, node i+d-2)``.
    m_y : ndarray, shape (N-1, 3, 2, 9)
        ``m_y[a, e, d, c] = d m'_(e, rod a) / d y_(c, node a+d)``.
    h_lam : ndarray, shape (N, 3, 2)
        ``h_lam[k, a, 0] = d h_(a, node k) / d lam_(k-1)``, ``h_lam[k, a, 1] = d h_(a, node k) / d lam_k``.
    s_lower, s_diag, s_upper : ndarray, shape (N-1,)
        ``S = g_lam`` (:func:`~wormsim.rods.schur_complement`).
    held : ndarray of bool, shape (N,)
        Stuck nodes, whose x and y are held (``dx/dt = dy/dt = 0``).
    """
    n = body.masses.shape[0]
    nr = n - 1
    lam0 = motion_at(t, y, body, mode, const).multipliers
    h0, g0, m0, _ = local_residuals(t, y, lam0, body, mode, const)
    h_y = np.zeros((n, 3, H_BAND, COLUMNS))
    g_y = np.zeros((nr, G_BAND, COLUMNS))
    m_y = np.zeros((nr, 3, 2, COLUMNS))
    steps = np.zeros(n)
    yp = y.copy()
    for c in range(COLUMNS):
        for start in range(GROUP_SPACING):
            any_node = False
            for j in range(start, n, GROUP_SPACING):
                idx = _state_index(n, j, c)
                if idx >= 0:
                    steps[j] = RELATIVE_STEP * max(1.0, abs(y[idx]))
                    yp[idx] = y[idx] + steps[j]
                    any_node = True
            if not any_node:
                continue
            h1, g1, m1, _ = local_residuals(t, yp, lam0, body, mode, const)
            for j in range(start, n, GROUP_SPACING):
                idx = _state_index(n, j, c)
                if idx < 0:
                    continue
                yp[idx] = y[idx]
                inv_h = 1.0 / steps[j]
                for k in range(max(0, j - 2), min(n, j + 3)):
                    for a in range(3):
                        h_y[k, a, j - k + 2, c] = (h1[a, k] - h0[a, k]) * inv_h
                for i in range(max(0, j - 3), min(nr, j + 3)):
                    g_y[i, j - i + 2, c] = (g1[i] - g0[i]) * inv_h
                for a in range(max(0, j - 1), min(nr, j + 1)):
                    for e in range(3):
                        m_y[a, e, j - a, c] = (m1[e, a] - m0[e, a]) * inv_h
    pos, _, _ = unpack_state(y, n)
    inv_mass = inverse_masses(body.masses, mode, 3)
    h_lam = np.zeros((n, 3, 2))
    for k in range(n):
        for a in range(3):
            if k > 0:
                h_lam[k, a, 0] = -2.0 * inv_mass[a, k] * (pos[a, k] - pos[a, k - 1])
            if k < nr:
                h_lam[k, a, 1] = 2.0 * inv_mass[a, k] * (pos[a, k + 1] - pos[a, k])
    lengths = rod_length_wave(t, body.base_lengths, body.stretch[0], body.stretch[1], body.stretch[2])[0]
    s_lower, s_diag, s_upper = schur_complement(np.ascontiguousarray(pos), inv_mass, lengths, const.compliance)
    held = np.zeros(n, dtype=np.bool_)
    for k in range(n):
        held[k] = mode[k] == STICK
    return h_y, g_y, m_y, h_lam, s_lower, s_diag, s_upper, held


@njit(cache=True)
def dense_jacobian(
    h_y: np.ndarray,
    g_y: np.ndarray,
    m_y: np.ndarray,
    h_lam: np.ndarray,
    s_lower: np.ndarray,
    s_diag: np.ndarray,
    s_upper: np.ndarray,
    held: np.ndarray,
    size: int,
) -> np.ndarray:
    """The dense ``d(dy/dt)/dy`` (shape (size, size)) of :func:`banded_blocks`' pieces, O(N^2).

    Rows: positions ``dq/dt = E v`` (``E`` the identity without the x and y of stuck nodes), accelerations
    ``h_y - h_lam S^-1 g_y`` (``S^-1 g_y`` by one Thomas solve per state column that ``g_y`` touches), memory rates
    ``m_y``; the works' rows are zero (see the module docstring).
    """
    n = held.shape[0]
    nr = n - 1
    jac = np.zeros((size, size))
    for k in range(n):
        for a in range(3):
            if a < 2 and held[k]:
                continue
            jac[a * n + k, (3 + a) * n + k] = 1.0
    # h_y
    for k in range(n):
        for d in range(H_BAND):
            node = k + d - 2
            if node < 0 or node >= n:
                continue
            for c in range(COLUMNS):
                col = _state_index(n, node, c)
                if col < 0:
                    continue
                for a in range(3):
                    jac[(3 + a) * n + k, col] += h_y[k, a, d, c]
    # - h_lam S^-1 g_y, column by column: g_y's column of node j's coordinate c is nonzero on rods j-3..j+2
    rhs = np.zeros(nr)
    for node in range(n):
        for c in range(COLUMNS):
            col = _state_index(n, node, c)
            if col < 0:
                continue
            rhs[:] = 0.0
            nonzero = False
            for i in range(max(0, node - 3), min(nr, node + 3)):
                rhs[i] = g_y[i, node - i + 2, c]
                nonzero = nonzero or rhs[i] != 0.0
            if not nonzero:
                continue
            x = solve_tridiagonal(s_lower, s_diag, s_upper, rhs)
            for k in range(n):
                for a in range(3):
                    v = 0.0
                    if k > 0:
                        v += h_lam[k, a, 0] * x[k - 1]
                    if k < nr:
                        v += h_lam[k, a, 1] * x[k]
                    jac[(3 + a) * n + k, col] -= v
    # memory rates
    for r in range(nr):
        for d in range(2):
            node = r + d
            for c in range(COLUMNS):
                col = _state_index(n, node, c)
                if col < 0:
                    continue
                for e in range(3):
                    jac[6 * n + e * nr + r, col] += m_y[r, e, d, c]
    return jac


@njit(cache=True)
def spatial_jacobian(
    t: float,
    y: np.ndarray,
    body: ChainBody,
    mode: np.ndarray,
    const: ChainConstants,
) -> np.ndarray:
    """``d(dy/dt)/dy`` of :func:`~wormsim.spatial.model.spatial_derivative`, dense, from :func:`banded_blocks`:
    54 right-hand sides and O(N^2) assembly, whatever N.  Shape (9N + 2, 9N + 2); the works' rows zero."""
    h_y, g_y, m_y, h_lam, s_lower, s_diag, s_upper, held = banded_blocks(t, y, body, mode, const)
    return dense_jacobian(h_y, g_y, m_y, h_lam, s_lower, s_diag, s_upper, held, y.shape[0])


# --- Newton systems in O(N): the banded augmented system (for a structured solver; see the module docstring) ---

PER_NODE = 4
"""Unknowns per node of the reduced Newton system: x', y', z' and the multiplier of the rod to the next node."""
LOWER = 11
"""Lower bandwidth of the reduced Newton matrix (a rod's row sees the x' of the node two before its first)."""
UPPER = 11
"""Upper bandwidth of the reduced Newton matrix."""


@njit(cache=True)
def assemble_newton(
    ab: np.ndarray,
    a: complex,
    b: float,
    h_y: np.ndarray,
    g_y: np.ndarray,
    h_lam: np.ndarray,
    s_lower: np.ndarray,
    s_diag: np.ndarray,
    s_upper: np.ndarray,
    held: np.ndarray,
) -> None:
    """Write the reduced augmented matrix of ``a I - b J`` into ``ab`` in LAPACK's ``gbtrf`` band storage.

    The positions are eliminated (``dq = (r_q + b E dv) / a``), leaving per node ``[x'_k, y'_k, z'_k, lam_k]``
    (:func:`wormsim.jacobians.assemble_reduced_newton` in three dimensions)::

        (a I - b h_v - (b^2 / a) h_q E) dv - b h_lam dlam = r_v + (b / a) h_q r_q
        (g_v + (b / a) g_q E) dv + S dlam                 = -(1 / a) g_q r_q

    The memories' columns of ``h_y`` and ``g_y`` are left out: the forces depend on a memory through the sign of
    its rod's lateral axis only (zero derivative) except at an exactly vertical rod; the memories' own corrections
    follow from ``dq`` (:func:`recover_solution`).  ``ab`` has shape ``(2 LOWER + UPPER + 1, 4N - 1)`` and is
    zeroed here; entry ``(i, j)`` sits at ``ab[LOWER + UPPER + i - j, j]``.
    """
    assemble_reduced_newton(ab, a, b, h_y, g_y, h_lam, s_lower, s_diag, s_upper, held, 3, LOWER + UPPER)


@njit(cache=True)
def reduced_rhs(out: np.ndarray, rhs: np.ndarray, a: complex, b: float, h_y: np.ndarray, g_y: np.ndarray) -> None:
    """Right-hand side ``out`` (shape (4N-1,)) of :func:`assemble_newton`'s system for the state-ordered ``rhs``
    (:func:`wormsim.jacobians.reduced_newton_rhs`)."""
    reduced_newton_rhs(out, rhs, a, b, h_y, g_y, 3)


@njit(cache=True)
def recover_solution(
    out: np.ndarray, sol: np.ndarray, rhs: np.ndarray, a: complex, b: float, m_y: np.ndarray, held: np.ndarray
) -> None:
    """State-ordered solution ``out`` from the reduced one ``sol``.

    ``dq = (r_q + b E dv) / a``; per rod, the memory's ``(a I - b M_m) dm = r_m + b M_q dq`` (a 3 x 3 solve,
    ``M`` the memory rate's derivatives ``m_y``); ``r / a`` for the works.
    """
    n = held.shape[0]
    nr = n - 1
    for k in range(n):
        for c in range(3):
            dv = sol[PER_NODE * k + c]
            out[(3 + c) * n + k] = dv
            e = 0.0 if (c < 2 and held[k]) else 1.0
            out[c * n + k] = (rhs[c * n + k] + b * e * dv) / a
    mat = np.empty((3, 3), dtype=out.dtype)
    vec = np.empty(3, dtype=out.dtype)
    for r in range(nr):
        for e in range(3):
            acc = rhs[6 * n + e * nr + r] + 0.0 * a
            for d in range(2):
                for c in range(3):
                    acc += b * m_y[r, e, d, c] * out[c * n + r + d]
            vec[e] = acc
            for f in range(3):
                mat[e, f] = (a if e == f else 0.0) - b * m_y[r, e, 0, 6 + f]
        x = np.linalg.solve(mat, vec)
        for e in range(3):
            out[6 * n + e * nr + r] = x[e]
    for j in range(6 * n + 3 * nr, rhs.shape[0]):
        out[j] = rhs[j] / a


@dataclass
class Factorisation:
    """Banded LU of the reduced system of one Newton matrix ``a I - b J`` (:func:`factor_newton`)."""

    lu: np.ndarray
    ipiv: np.ndarray
    a: complex
    b: float
    blocks: tuple[np.ndarray, ...]
    """:func:`banded_blocks`' pieces."""
    size: int
    complex_: bool


def factor_newton(a: complex, b: float, blocks: tuple[np.ndarray, ...], size: int) -> Factorisation:
    """Assemble and LU-factor (``dgbtrf``/``zgbtrf``) the reduced banded matrix of ``a I - b J``, O(N).

    ``blocks`` are :func:`banded_blocks`' pieces, ``size`` the state's length.
    """
    is_complex = isinstance(a, complex | np.complexfloating) and a.imag != 0.0
    a = complex(a) if is_complex else float(np.real(a))
    n = blocks[-1].shape[0]
    h_y, g_y, _, h_lam, s_lower, s_diag, s_upper, held = blocks
    dtype = np.complex128 if is_complex else np.float64
    ab = np.empty((2 * LOWER + UPPER + 1, PER_NODE * n - 1), dtype=dtype, order="F")
    assemble_newton(ab, a, float(b), h_y, g_y, h_lam, s_lower, s_diag, s_upper, held)
    gbtrf = lapack.zgbtrf if is_complex else lapack.dgbtrf
    lu, ipiv, info = gbtrf(ab, LOWER, UPPER, overwrite_ab=1)
    if info < 0:
        raise ValueError(f"gbtrf: illegal argument {-info}")
    # info > 0 (an exactly singular pivot) is left to the Newton iteration, which then fails to converge
    return Factorisation(lu, ipiv, a, float(b), blocks, size, is_complex)


def solve_newton(fact: Factorisation, rhs: np.ndarray) -> np.ndarray:
    """Solve ``(a I - b J) x = rhs`` (shape (size,)) with a :func:`factor_newton` result, O(N)."""
    h_y, g_y, m_y, held = fact.blocks[0], fact.blocks[1], fact.blocks[2], fact.blocks[-1]
    dtype = np.complex128 if fact.complex_ else np.float64
    reduced = np.empty(PER_NODE * held.shape[0] - 1, dtype=dtype)
    rhs = np.asarray(rhs, dtype=dtype)
    reduced_rhs(reduced, rhs, fact.a, fact.b, h_y, g_y)
    gbtrs = lapack.zgbtrs if fact.complex_ else lapack.dgbtrs
    sol, info = gbtrs(fact.lu, LOWER, UPPER, reduced, fact.ipiv, overwrite_b=1)
    out = np.empty(fact.size, dtype=dtype)
    recover_solution(out, sol, rhs, fact.a, fact.b, m_y, held)
    return out
