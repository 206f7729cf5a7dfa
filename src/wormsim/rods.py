"""The rods' constraints ``|P_{i+1} - P_i|^2 = L_i(t)^2`` (eq. 4) and their multipliers (eqs. 16-18), in any
dimension: the tridiagonal Schur complement ``S = phi_q W phi_q^T`` of the multipliers' equation, its right-hand side
with Baumgarte's stabilisation (eq. 17), and its solve.

The chain's equations of motion (:func:`wormsim.dynamics.chain_motion`) and the reference integrator's Jacobians
call these on node arrays (dim, N): the planar chain's (x, z), the spatial one's (x, y, z).  The last axis is the
ground's normal, which the relative compliance of a statically indeterminate chain (rods redundant with stuck
nodes) scales with.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:
    from wormsim.dynamics import ChainConstants, ChainInputs


@njit(cache=True)
def solve_tridiagonal(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a tridiagonal system by the Thomas algorithm, O(n).

    ``lower[i]`` multiplies ``x[i-1]`` in row ``i`` (``lower[0]`` unused);
    ``upper[i]`` multiplies ``x[i+1]`` (``upper[-1]`` unused).  No pivoting:
    meant for the symmetric positive definite Schur complement.
    """
    n = diag.shape[0]
    cp = np.empty(n)
    dp = np.empty(n)
    cp[0] = upper[0] / diag[0]
    dp[0] = rhs[0] / diag[0]
    for i in range(1, n):
        den = diag[i] - lower[i] * cp[i - 1]
        cp[i] = upper[i] / den
        dp[i] = (rhs[i] - lower[i] * dp[i - 1]) / den
    x = np.empty(n)
    x[n - 1] = dp[n - 1]
    for i in range(n - 2, -1, -1):
        x[i] = dp[i] - cp[i] * x[i + 1]
    return x


@njit(cache=True)
def schur_complement(
    pos: np.ndarray, inv_mass: np.ndarray, lengths: np.ndarray, compliance: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tridiagonal ``S = phi_q W phi_q^T`` of the multipliers' equation (18): ``S_ii = 4 sum_d r_i,d^2 (W_d,i +
    W_d,i+1)`` plus the relative compliance, ``S_i,i+1 = -4 sum_d r_i,d W_d,i+1 r_i+1,d`` (``r_i = P_{i+1} - P_i``,
    eq. 4).

    Parameters
    ----------
    pos, inv_mass : ndarray, shape (dim, N)
        Positions and inverse masses per axis (a zero holds that coordinate); the last axis is the vertical.
    lengths : ndarray, shape (N-1,)
        Prescribed rod lengths ``L_i(t)`` (the compliance is relative to ``4 L_i^2 (W_z,i + W_z,i+1)``).
    compliance : float

    Returns
    -------
    lower, diag, upper : ndarray, shape (N-1,)
        ``lower[i]`` multiplies ``lam[i-1]`` in row ``i``, ``upper[i]`` multiplies ``lam[i+1]``.
    """
    dim, n = pos.shape
    nr = n - 1
    up = dim - 1
    lower = np.zeros(nr)
    diag = np.empty(nr)
    upper = np.zeros(nr)
    for i in range(nr):
        d_ii = 0.0
        off = 0.0
        for d in range(dim):
            r = pos[d, i + 1] - pos[d, i]
            d_ii += r * r * (inv_mass[d, i] + inv_mass[d, i + 1])
            if i + 1 < nr:
                off += r * (pos[d, i + 2] - pos[d, i + 1]) * inv_mass[d, i + 1]
        diag[i] = 4.0 * d_ii + compliance * 4.0 * lengths[i] ** 2 * (inv_mass[up, i] + inv_mass[up, i + 1])
        if i + 1 < nr:
            upper[i] = -4.0 * off
            lower[i + 1] = -4.0 * off
    return lower, diag, upper


@njit(cache=True)
def multiplier_rhs(
    pos: np.ndarray,
    vel: np.ndarray,
    force: np.ndarray,
    inv_mass: np.ndarray,
    inputs: ChainInputs,
    const: ChainConstants,
) -> np.ndarray:
    """Right-hand side ``phi_q W F + eta`` of the multipliers' equation ``S lam = phi_q W F + eta`` (eq. 18 with
    the accelerations eliminated; ``eta = bias + 2 alpha phi' + beta^2 phi``, eq. 17, with ``phi_i = |r_i|^2 -
    L_i^2``, ``phi_i' = 2 r_i . r_i' - 2 L_i L_i'`` and the bias ``2 |r_i'|^2 - 2 (L_i'^2 + L_i L_i'')``).

    Parameters
    ----------
    pos, vel, force, inv_mass : ndarray, shape (dim, N)
        Positions, velocities, applied forces and inverse masses per axis (a zero holds that coordinate).
    inputs : ChainInputs
        The rods' lengths ``L_i`` and their rates (the joints' commands are not read).
    const : ChainConstants
        Baumgarte's ``alpha`` and ``beta`` (eq. 17).

    Returns
    -------
    ndarray, shape (N-1,)
    """
    dim, n = pos.shape
    nr = n - 1
    lengths, length_rates, length_accels = inputs.lengths, inputs.length_rates, inputs.length_accels
    alpha, beta = const.alpha, const.beta
    rhs = np.empty(nr)
    for i in range(nr):
        jwf = 0.0
        phi = -(lengths[i] ** 2)
        phid = -2.0 * lengths[i] * length_rates[i]
        bias = -2.0 * (length_rates[i] ** 2 + lengths[i] * length_accels[i])
        for d in range(dim):
            r = pos[d, i + 1] - pos[d, i]
            rd = vel[d, i + 1] - vel[d, i]
            jwf += r * (inv_mass[d, i + 1] * force[d, i + 1] - inv_mass[d, i] * force[d, i])
            phi += r * r
            phid += 2.0 * r * rd
            bias += 2.0 * rd * rd
        eta = -bias - 2.0 * alpha * phid - beta * beta * phi
        rhs[i] = 2.0 * jwf - eta
    return rhs


@njit(cache=True)
def rod_multipliers(
    pos: np.ndarray,
    vel: np.ndarray,
    force: np.ndarray,
    inv_mass: np.ndarray,
    inputs: ChainInputs,
    const: ChainConstants,
) -> np.ndarray:
    """Rod multipliers of eq. (18) for the applied forces ``force``, by the tridiagonal Schur complement
    (:func:`schur_complement` with the constants' relative ``compliance``, :func:`multiplier_rhs`: arrays as it
    takes them).

    Returns
    -------
    ndarray, shape (N-1,)
        ``lam``; the constraint force on node ``k`` is ``2 (r_{k-1} lam_{k-1} - r_k lam_k)``.
    """
    lower, diag, upper = schur_complement(pos, inv_mass, inputs.lengths, const.compliance)
    rhs = multiplier_rhs(pos, vel, force, inv_mass, inputs, const)
    return solve_tridiagonal(lower, diag, upper, rhs)
