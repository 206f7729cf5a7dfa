"""The state Jacobian in structured (banded) form, and the Newton matrices of implicit integrators.

The accelerations are ``q'' = h(y, lam(y))`` with, at fixed rod multipliers ``lam``,

    h(y, lam) = W (F(y) - phi_q^T lam)          (2N, banded in the nodes)
    g(y, lam) = S(q) lam - (phi_q W F + eta)(y)  (N-1, the multipliers' equation; g(y, lam(y)) = 0)

(``W`` the inverse masses, zero along x on stuck nodes; ``S = phi_q W phi_q^T`` plus the relative
compliance, tridiagonal; ``eta`` the Baumgarte right-hand side), so that

    d q'' / d y = h_y - h_lam S^-1 g_y.

The ODE Jacobian is dense (``S^-1``), but ``h_y``, ``g_y`` and ``h_lam = -W phi_q^T`` are banded.  A
Newton matrix ``a I - b J`` is therefore solved in O(N) through an augmented banded system in
``(dq, dv, dlam)``::

    a dq - b E dv                        = r_q     (E: identity, zero on the x of stuck nodes)
    a dv - b (h_y dy + h_lam dlam)       = r_v
    g_y dy + S dlam                      = 0

with ``dq = (r_q + b E dv) / a`` eliminated (:func:`assemble_newton`), the unknowns interleaved per node
as ``[x'_k, z'_k, lam_k]``: bandwidths :data:`LOWER` and :data:`UPPER` whatever ``N`` (with ``dq`` kept,
five unknowns per node, they were 14 and 14 and the factorisation 5x the work).  ``h_lam`` and ``S`` are
analytic; ``h_y`` and ``g_y`` come from forward differences of the compiled ``(h, g)`` at fixed ``lam``
with the columns grouped (perturbing every sixth node at once), 24 evaluations whatever ``N``.  Nothing
depends on the work quadratures, and their own rows (the powers) are left out of the Newton matrix:
their Newton corrections are ``r_w / a``.

Node ``k`` of ``h`` depends on the nodes ``k-2..k+2`` (three joints) and rod ``i`` of ``g`` on the
nodes ``i-2..i+3``.
``F`` is :func:`wormsim.dynamics.applied_forces` without the self-contact's forces: the Newton matrix leaves
their derivatives out (an approximation of the Jacobian, which changes how fast the iterations converge where
capsules touch, not what they converge to).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wormsim.contact import STICK
from wormsim.dynamics import (
    NO_DIRECTORS,
    ChainConstants,
    ChainInputs,
    applied_forces,
    inverse_masses,
    node_accelerations,
)
from wormsim.kinematics import rod_vectors
from wormsim.rods import multiplier_rhs, schur_complement

GROUP_SPACING = 6
"""Nodes perturbed together are this far apart: no row of ``h`` or ``g`` sees two of them."""
PER_NODE = 3
"""Unknowns per node of the reduced Newton system: x', z' and the multiplier of the rod to the next node."""
LOWER = 8
"""Lower bandwidth of the reduced Newton matrix."""
UPPER = 8
"""Upper bandwidth of the reduced Newton matrix."""


@njit(cache=True)
def local_residuals(
    q: np.ndarray,
    v: np.ndarray,
    lam: np.ndarray,
    masses: np.ndarray,
    inputs: ChainInputs,
    mode: np.ndarray,
    const: ChainConstants,
) -> tuple[np.ndarray, np.ndarray]:
    """``h(y, lam)`` (shape (2, N): x'' and z'') and ``g(y, lam)`` (shape (N-1,)) of the module docstring.

    At the multipliers of :func:`wormsim.dynamics.chain_motion`, ``h`` is ``q''`` and ``g`` vanishes (to
    rounding).  ``q`` and ``v`` (2N,) are C-contiguous.
    """
    n = masses.shape[0]
    pos = q.reshape((2, n))
    vel = v.reshape((2, n))
    applied = applied_forces(pos, vel, NO_DIRECTORS, masses, inputs, mode, const, False)
    force, inv_mass = applied.force, applied.ground.inv_mass
    h = node_accelerations(pos, force, inv_mass, lam, mode, np.zeros((1, n)))
    lower, diag, upper = schur_complement(pos, inv_mass, inputs.lengths, const.compliance)
    rhs = multiplier_rhs(pos, vel, force, inv_mass, inputs, const)
    nr = n - 1
    g = np.empty(nr)
    for i in range(nr):
        s_lam = diag[i] * lam[i]
        if i > 0:
            s_lam += lower[i] * lam[i - 1]
        if i + 1 < nr:
            s_lam += upper[i] * lam[i + 1]
        g[i] = s_lam - rhs[i]
    return h, g


@njit(cache=True)
def banded_blocks(
    y: np.ndarray, lam: np.ndarray, masses: np.ndarray, inputs: ChainInputs, mode: np.ndarray, const: ChainConstants
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The banded pieces of ``d q''/d y`` at state ``y`` (shape (4N+5,)) and multipliers ``lam``.

    Returns
    -------
    h_y : ndarray, shape (N, 2, 5, 4)
        ``h_y[k, a, d, c] = d h_(a, node k) / d y_(c, node k+d-2)``; ``a`` is x or z, ``c`` one of
        x, z, x', z'.
    g_y : ndarray, shape (N-1, 6, 4)
        ``g_y[i, d, c] = d g_i / d y_(c, node i+d-2)``.
    h_lam : ndarray, shape (N, 2, 2)
        ``h_lam[k, a, 0] = d h_(a, node k) / d lam_(k-1)``, ``h_lam[k, a, 1] = d h_(a, node k) / d lam_k``.
    s_lower, s_diag, s_upper : ndarray, shape (N-1,)
        ``S = g_lam``.
    held : ndarray of bool, shape (N,)
        Stuck nodes, whose ``x`` is held (``d x / d t = 0``).
    """
    n = masses.shape[0]
    nr = n - 1
    q0 = y[: 2 * n].copy()
    v0 = y[2 * n : 4 * n].copy()
    h0, g0 = local_residuals(q0, v0, lam, masses, inputs, mode, const)
    h_y = np.zeros((n, 2, 5, 4))
    g_y = np.zeros((nr, 6, 4))
    steps = np.zeros(n)
    for c in range(4):
        base = q0 if c < 2 else v0
        off = (c % 2) * n
        for start in range(GROUP_SPACING):
            q = q0.copy()
            v = v0.copy()
            pert = q if c < 2 else v
            for j in range(start, n, GROUP_SPACING):
                steps[j] = 1e-8 * max(1.0, abs(base[off + j]))
                pert[off + j] = base[off + j] + steps[j]
            h1, g1 = local_residuals(q, v, lam, masses, inputs, mode, const)
            for j in range(start, n, GROUP_SPACING):
                for k in range(max(0, j - 2), min(n, j + 3)):
                    for a in range(2):
                        h_y[k, a, j - k + 2, c] = (h1[a, k] - h0[a, k]) / steps[j]
                for i in range(max(0, j - 3), min(nr, j + 3)):
                    g_y[i, j - i + 2, c] = (g1[i] - g0[i]) / steps[j]
    inv_mass = inverse_masses(masses, mode, 2)
    r = rod_vectors(q0)
    h_lam = np.zeros((n, 2, 2))
    for k in range(n):
        for a in range(2):
            if k > 0:
                h_lam[k, a, 0] = -2.0 * inv_mass[a, k] * r[k - 1, a]
            if k < nr:
                h_lam[k, a, 1] = 2.0 * inv_mass[a, k] * r[k, a]
    s_lower, s_diag, s_upper = schur_complement(q0.reshape((2, n)), inv_mass, inputs.lengths, const.compliance)
    held = np.zeros(n, dtype=np.bool_)
    for k in range(n):
        held[k] = mode[k] == STICK
    return h_y, g_y, h_lam, s_lower, s_diag, s_upper, held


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

    The positions are eliminated (``dq = (r_q + b E dv) / a``), leaving per node ``[x'_k, z'_k, lam_k]``::

        (a I - b h_v - (b^2 / a) h_q E) dv - b h_lam dlam = r_v + (b / a) h_q r_q
        (g_v + (b / a) g_q E) dv + S dlam                 = -(1 / a) g_q r_q

    ``ab`` has shape ``(2 LOWER + UPPER + 1, 3N - 1)`` and is zeroed here; entry ``(i, j)`` of the
    matrix sits at ``ab[LOWER + UPPER + i - j, j]``.  Real or complex ``a`` (with ``ab`` of that type).
    """
    assemble_reduced_newton(ab, a, b, h_y, g_y, h_lam, s_lower, s_diag, s_upper, held, 2, LOWER + UPPER)


@njit(cache=True)
def assemble_reduced_newton(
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
    dim: int,
    diagonal: int,
) -> None:
    """:func:`assemble_newton` for ``dim`` velocity components per node: 2, the planar ``[x'_k, z'_k, lam_k]``, or 3,
    the spatial ``[x'_k, y'_k, z'_k, lam_k]`` (:func:`wormsim.spatial.jacobian.assemble_newton`).

    ``h_y`` (N, dim, 5, C) and ``g_y`` (N-1, 6, C) hold the derivatives by the ``dim`` positions, then the ``dim``
    velocities of the nodes ``k-2..k+2`` and ``i-2..i+3`` (further columns are not read); a held node's ground-plane
    velocity (every component but the last) is fixed.  ``diagonal`` is ``LOWER + UPPER`` of the layout: entry
    ``(i, j)`` sits at ``ab[diagonal + i - j, j]``.
    """
    per_node = dim + 1
    n = held.shape[0]
    nr = n - 1
    ab[:, :] = 0.0
    d0 = diagonal
    ba = b / a
    for k in range(n):
        for comp in range(dim):
            row = per_node * k + comp
            ab[d0, row] += a
            for d in range(5):
                node = k + d - 2
                if node < 0 or node >= n:
                    continue
                for c in range(dim):
                    col = per_node * node + c
                    e = 0.0 if (c < dim - 1 and held[node]) else 1.0
                    ab[d0 + row - col, col] -= b * (h_y[k, comp, d, dim + c] + ba * e * h_y[k, comp, d, c])
            if k > 0:
                col = per_node * (k - 1) + dim
                ab[d0 + row - col, col] -= b * h_lam[k, comp, 0]
            if k < nr:
                col = per_node * k + dim
                ab[d0 + row - col, col] -= b * h_lam[k, comp, 1]
    for i in range(nr):
        row = per_node * i + dim
        for d in range(6):
            node = i + d - 2
            if node < 0 or node >= n:
                continue
            for c in range(dim):
                col = per_node * node + c
                e = 0.0 if (c < dim - 1 and held[node]) else 1.0
                ab[d0 + row - col, col] += g_y[i, d, dim + c] + ba * e * g_y[i, d, c]
        ab[d0, row] += s_diag[i]
        if i > 0:
            ab[d0 + per_node, row - per_node] += s_lower[i]
        if i + 1 < nr:
            ab[d0 - per_node, row + per_node] += s_upper[i]


@njit(cache=True)
def reduced_rhs(out: np.ndarray, rhs: np.ndarray, a: complex, b: float, h_y: np.ndarray, g_y: np.ndarray) -> None:
    """Right-hand side ``out`` (shape (3N-1,)) of :func:`assemble_newton`'s system for the state-ordered ``rhs``."""
    reduced_newton_rhs(out, rhs, a, b, h_y, g_y, 2)


@njit(cache=True)
def reduced_newton_rhs(
    out: np.ndarray, rhs: np.ndarray, a: complex, b: float, h_y: np.ndarray, g_y: np.ndarray, dim: int
) -> None:
    """:func:`reduced_rhs` for ``dim`` velocity components per node (the layouts of :func:`assemble_reduced_newton`):
    ``out`` has shape ((dim + 1) N - 1,); ``rhs`` is state-ordered, the ``dim`` position rows then the ``dim``
    velocity rows of N entries each first."""
    per_node = dim + 1
    n = h_y.shape[0]
    nr = n - 1
    ba = b / a
    for k in range(n):
        for comp in range(dim):
            acc = rhs[(dim + comp) * n + k] + 0.0 * a
            for d in range(5):
                node = k + d - 2
                if 0 <= node < n:
                    for c in range(dim):
                        acc += ba * h_y[k, comp, d, c] * rhs[c * n + node]
            out[per_node * k + comp] = acc
    for i in range(nr):
        acc = 0.0 * a
        for d in range(6):
            node = i + d - 2
            if 0 <= node < n:
                for c in range(dim):
                    acc -= g_y[i, d, c] * rhs[c * n + node]
        out[per_node * i + dim] = acc / a


@njit(cache=True)
def recover_solution(out: np.ndarray, sol: np.ndarray, rhs: np.ndarray, a: complex, b: float, held: np.ndarray) -> None:
    """State-ordered solution ``out`` from the reduced one ``sol``: ``dq = (r_q + b E dv) / a``, and
    ``r / a`` for the quadratures."""
    n = held.shape[0]
    for k in range(n):
        for c in range(2):
            dv = sol[PER_NODE * k + c]
            out[(2 + c) * n + k] = dv
            e = 0.0 if (c == 0 and held[k]) else 1.0
            out[c * n + k] = (rhs[c * n + k] + b * e * dv) / a
    for j in range(4 * n, rhs.shape[0]):
        out[j] = rhs[j] / a


def dense_state_jacobian(
    h_y: np.ndarray,
    g_y: np.ndarray,
    h_lam: np.ndarray,
    s_lower: np.ndarray,
    s_diag: np.ndarray,
    s_upper: np.ndarray,
    held: np.ndarray,
    size: int,
) -> np.ndarray:
    """The dense ``d(dy/dt)/dy`` (shape (size, size), zero rows for the quadratures) from the banded pieces.

    O(N^3): for tests and for inspection only.
    """
    n = held.shape[0]
    nr = n - 1
    col = np.array([[c * n + k for c in range(4)] for k in range(n)])
    hy = np.zeros((2 * n, 4 * n))
    gy = np.zeros((nr, 4 * n))
    hl = np.zeros((2 * n, nr))
    for k in range(n):
        for d in range(5):
            if 0 <= k + d - 2 < n:
                for a in range(2):
                    hy[a * n + k, col[k + d - 2]] = h_y[k, a, d]
        for a in range(2):
            if k > 0:
                hl[a * n + k, k - 1] = h_lam[k, a, 0]
            if k < nr:
                hl[a * n + k, k] = h_lam[k, a, 1]
    for i in range(nr):
        for d in range(6):
            if 0 <= i + d - 2 < n:
                gy[i, col[i + d - 2]] = g_y[i, d]
    schur = np.diag(s_diag) + np.diag(s_lower[1:], -1) + np.diag(s_upper[:-1], 1)
    jac = np.zeros((size, size))
    jac[: 2 * n, 2 * n : 4 * n] = np.eye(2 * n)
    jac[np.flatnonzero(held), :] = 0.0
    jac[2 * n : 4 * n, : 4 * n] = hy - hl @ np.linalg.solve(schur, gy)
    return jac
