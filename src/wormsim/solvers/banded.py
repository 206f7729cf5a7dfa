"""Banded ``L D L^T`` solves of the fast integrators' SPD step systems, one row at a time, without allocating.

The fast step (:mod:`wormsim.solvers.fast_step`) eliminates the node velocities and solves an SPD system in the
rod multipliers and the joints' torque increments, interleaved along the body so that it is banded: half-bandwidth
4 in the plane, 7 in space.  The system is given by its
lower band, ``band[i, d] = A[i, i - d]``; its first ``width`` rows are identity rows (padding), so that every
other row has the full band.  Rows of different kinds reach different distances left of the diagonal (the
system's profile, from which node touches which unknowns); the factor ``L`` stays within the profile, so each
kind of row is eliminated over its own reach only.

A row is bound by the latency of its chains of dependent multiply-adds, not by their number, so every sum takes
the term that was computed last at its end (the others are summed while that one is computed), and the pivot's
and the right-hand side's sums run in two halves: a row then waits for the row before it by about one
multiply-add per entry, not by all of them.  Measured against sums in index order, this halves the solve.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wormsim.jit import LAW_OPTIONS

ROW_OPTIONS = {**LAW_OPTIONS, "inline": "always"}
"""Inlined into the caller by numba (``inline="always"``: compiled with the caller's flags), so that the reach and
the width the caller passes as literals are constants there: loops of constant bounds run in half the time of loops
of run-time bounds."""


@njit(**ROW_OPTIONS)
def factor_row(band: np.ndarray, inv_pivot: np.ndarray, rhs: np.ndarray, tmp: np.ndarray, i: int, reach: int) -> bool:
    """Row ``i`` of the ``L D L^T`` factorisation, in place, and of the forward substitution ``rhs <- L^-1 rhs``.

    Parameters
    ----------
    band : ndarray, shape (S, width + 1)
        ``A[i, i - d]`` in ``band[i, d]`` on entry; the unit ``L[i, i - d]`` on exit (rows before ``i`` factored).
    inv_pivot : ndarray, shape (S,)
        ``1 / D`` of the rows before ``i``; row ``i``'s is written.
    rhs : ndarray, shape (S,)
        Right-hand side; ``(L^-1 rhs)[i]`` is written.
    tmp : ndarray, shape (width + 1,)
        Scratch.
    i : int
        The row; at least ``reach``.
    reach : int
        How far left of the diagonal row ``i`` reaches (its first nonzero is ``A[i, i - reach]``).

    Returns
    -------
    bool
        Whether the pivot ``D[i]`` is positive (else the factorisation has failed: ``A`` is not positive definite).
    """
    # t_e = L[i, i-e] D[i-e] = A[i, i-e] - sum_{f > e} t_f L[i-e, i-f], for e = reach .. 1, t_{e+1} last
    for e in range(reach, 0, -1):
        t = band[i, e]
        for f in range(reach, e, -1):
            t -= tmp[f] * band[i - e, f - e]
        tmp[e] = t
    d_odd = 0.0  # D[i] = A[i, i] - sum_e t_e L[i, i-e], in the halves of odd and even e
    d_even = band[i, 0]
    r_odd = 0.0
    r_even = rhs[i]
    for e in range(reach, 0, -2):
        ell = tmp[e] * inv_pivot[i - e]
        band[i, e] = ell
        d_odd += tmp[e] * ell
        r_odd += ell * rhs[i - e]
    for e in range(reach - 1, 0, -2):
        ell = tmp[e] * inv_pivot[i - e]
        band[i, e] = ell
        d_even -= tmp[e] * ell
        r_even -= ell * rhs[i - e]
    d = d_even - d_odd
    inv_pivot[i] = 1.0 / d
    rhs[i] = r_even - r_odd
    return d > 0.0


@njit(**ROW_OPTIONS)
def identity_row(band: np.ndarray, rhs: np.ndarray, i: int) -> None:
    """Row ``i`` of a system an identity row, for an unknown that does not exist: 1 on the diagonal, 0 left of it
    (``band``, shape (S, width + 1)) and in the right-hand side ``rhs`` (S,)."""
    band[i, 0] = 1.0
    for d in range(1, band.shape[1]):
        band[i, d] = 0.0
    rhs[i] = 0.0


@njit(**ROW_OPTIONS)
def back_substitute(band: np.ndarray, inv_pivot: np.ndarray, rhs: np.ndarray, size: int, width: int) -> None:
    """``rhs <- L^-T D^-1 rhs`` for the first ``size`` rows, after :func:`factor_row` on every row (the identity
    rows in front included, with ``inv_pivot = 1`` there); ``width`` is the half-bandwidth (``band`` has
    ``width + 1`` columns), ``rhs[i + 1]``'s term last in every row."""
    for i in range(size - 1, max(size - 1 - width, -1), -1):
        r = rhs[i] * inv_pivot[i]
        for e in range(width, 0, -1):
            if i + e < size:
                r -= band[i + e, e] * rhs[i + e]
        rhs[i] = r
    for i in range(size - 1 - width, -1, -1):
        r = rhs[i] * inv_pivot[i]
        for e in range(width, 0, -1):
            r -= band[i + e, e] * rhs[i + e]
        rhs[i] = r
