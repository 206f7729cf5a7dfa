"""scipy's Radau and BDF with the worm's structured Jacobian: Newton systems solved in O(N).

scipy (read in 1.17: ``scipy/integrate/_ivp/radau.py`` and ``bdf.py``) touches the Jacobian in
three places only: ``_validate_jac`` (evaluation, wrapped into ``self.jac``), the Newton matrices
``MU / h * self.I - J`` (Radau) and ``self.I - c * J`` (BDF), factored by ``self.lu``, and
``self.solve_lu(LU, b)`` with a vector ``b``; ``__init__`` only asks whether ``J`` is sparse.  The
subclasses here make ``J`` a
:class:`StructuredJacobian` (the banded pieces of :mod:`wormsim.jacobians`), ``self.I`` an
:class:`Identity` whose arithmetic with ``J`` yields a :class:`NewtonMatrix` ``a I - b J``, and
``lu``/``solve_lu`` the banded LAPACK factorisation (``dgbtrf``/``zgbtrf``) of the augmented system
and its solve.  Everything else (steps, error control, dense output) is scipy's own code.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import BDF, Radau
from scipy.linalg import lapack
from scipy.sparse import csc_matrix

from wormsim.jacobians import LOWER, PER_NODE, UPPER, assemble_newton, recover_solution, reduced_rhs


@dataclass(frozen=True)
class StructuredJacobian:
    """The state Jacobian ``d(dy/dt)/dy`` as banded pieces (see :func:`wormsim.jacobians.banded_blocks`)."""

    blocks: tuple[np.ndarray, ...]
    """``(h_y, g_y, h_lam, s_lower, s_diag, s_upper, held)``."""
    size: int
    """Length of the state, 4N + quadratures."""

    __array_ufunc__ = None  # numpy scalars defer to the methods below

    @property
    def n_nodes(self) -> int:
        return int(self.blocks[-1].shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        return (self.size, self.size)

    def __rmul__(self, b: float) -> _ScaledJacobian:
        return _ScaledJacobian(float(b), self)


@dataclass(frozen=True)
class _ScaledJacobian:
    b: float
    jac: StructuredJacobian
    __array_ufunc__ = None


@dataclass(frozen=True)
class NewtonMatrix:
    """``a I - b J``, not formed."""

    a: complex
    b: float
    jac: StructuredJacobian


@dataclass(frozen=True)
class _ScaledIdentity:
    a: complex
    __array_ufunc__ = None

    def __sub__(self, other: StructuredJacobian | _ScaledJacobian) -> NewtonMatrix:
        if isinstance(other, _ScaledJacobian):
            return NewtonMatrix(self.a, other.b, other.jac)
        return NewtonMatrix(self.a, 1.0, other)


class Identity(_ScaledIdentity):
    """The identity of the Newton matrices: ``a * I - J`` and ``I - b * J`` are :class:`NewtonMatrix`."""

    def __init__(self) -> None:
        super().__init__(1.0)

    def __rmul__(self, a: complex) -> _ScaledIdentity:
        return _ScaledIdentity(a)


@dataclass
class Factorisation:
    """Banded LU of the augmented system of one :class:`NewtonMatrix`."""

    lu: np.ndarray
    ipiv: np.ndarray
    a: complex
    b: float
    jac: StructuredJacobian
    complex_: bool


def factor(matrix: NewtonMatrix) -> Factorisation:
    """Assemble and LU-factor the reduced banded matrix of ``a I - b J``, O(N)."""
    jac = matrix.jac
    n = jac.n_nodes
    is_complex = isinstance(matrix.a, complex | np.complexfloating) and matrix.a.imag != 0.0
    dtype = np.complex128 if is_complex else np.float64
    a = complex(matrix.a) if is_complex else float(np.real(matrix.a))
    ab = np.empty((2 * LOWER + UPPER + 1, PER_NODE * n - 1), dtype=dtype, order="F")
    assemble_newton(ab, a, float(matrix.b), *jac.blocks)
    gbtrf = lapack.zgbtrf if is_complex else lapack.dgbtrf
    lu, ipiv, info = gbtrf(ab, LOWER, UPPER, overwrite_ab=1)
    if info < 0:
        raise ValueError(f"gbtrf: illegal argument {-info}")
    # info > 0 (an exactly singular pivot) is left to scipy's Newton iteration, which then fails to converge
    return Factorisation(lu, ipiv, a, float(matrix.b), jac, is_complex)


def solve(fact: Factorisation, rhs: np.ndarray) -> np.ndarray:
    """Solve ``(a I - b J) x = rhs`` (shape (size,)) with a :func:`factor` result."""
    jac = fact.jac
    h_y, g_y, held = jac.blocks[0], jac.blocks[1], jac.blocks[-1]
    dtype = np.complex128 if fact.complex_ else np.float64
    reduced = np.empty(PER_NODE * jac.n_nodes - 1, dtype=dtype)
    rhs = np.asarray(rhs, dtype=dtype)
    reduced_rhs(reduced, rhs, fact.a, fact.b, h_y, g_y)
    gbtrs = lapack.zgbtrs if fact.complex_ else lapack.dgbtrs
    sol, info = gbtrs(fact.lu, LOWER, UPPER, reduced, fact.ipiv, overwrite_b=1)
    out = np.empty(jac.size, dtype=dtype)
    recover_solution(out, sol, rhs, fact.a, fact.b, held)
    return out


JacobianFunction = Callable[[float, np.ndarray], StructuredJacobian]


NewtonFactor = Callable[[NewtonMatrix], object]
"""Factors ``a I - b J`` (a :class:`NewtonMatrix`); what it returns, :data:`NewtonSolve` takes."""
NewtonSolve = Callable[[object, np.ndarray], np.ndarray]


class _StructuredMixin:
    """Replaces scipy's Jacobian handling; ``jac`` must return a :class:`StructuredJacobian`.

    ``newton_factor`` and ``newton_solve`` factor and solve the Newton systems: the planar layout's
    :func:`factor` and :func:`solve` here; a model with other blocks supplies its own (:func:`with_newton`).
    """

    newton_factor: NewtonFactor = staticmethod(factor)
    newton_solve: NewtonSolve = staticmethod(solve)

    def _install_structured(self) -> None:
        def lu(matrix: NewtonMatrix) -> object:
            self.nlu += 1
            return self.newton_factor(matrix)

        self.lu = lu
        self.solve_lu = self.newton_solve
        self.I = Identity()
        self.J = self._first_jacobian

    def _validate_jac(self, jac: JacobianFunction, sparsity: object) -> tuple[Callable, csc_matrix]:
        """Wrap ``jac``; the first Jacobian is kept for :meth:`_install_structured`.

        What goes back to scipy's ``__init__`` is an empty sparse matrix: there it only selects the
        sparse branch, whose identity is O(N) (the dense branch allocates an n x n identity at every
        restart, 5 MB at N = 200); ``_install_structured`` then replaces ``J``, ``I``, ``lu``, ``solve_lu``.
        """
        if not callable(jac):
            raise TypeError("the structured solvers need a callable jac returning a StructuredJacobian")

        def jac_wrapped(t: float, y: np.ndarray, _: object = None) -> StructuredJacobian:
            self.njev += 1
            return jac(t, y)

        self.njev = 0
        self._first_jacobian = jac_wrapped(self.t, self.y)
        return jac_wrapped, csc_matrix((self.n, self.n))


class StructuredRadau(_StructuredMixin, Radau):
    """:class:`scipy.integrate.Radau` whose Newton systems are solved through the banded augmented system."""

    def __init__(self, fun: Callable, t0: float, y0: np.ndarray, t_bound: float, **options: object) -> None:
        super().__init__(fun, t0, y0, t_bound, **options)
        self._install_structured()


class StructuredBDF(_StructuredMixin, BDF):
    """:class:`scipy.integrate.BDF` whose Newton systems are solved through the banded augmented system."""

    def __init__(self, fun: Callable, t0: float, y0: np.ndarray, t_bound: float, **options: object) -> None:
        super().__init__(fun, t0, y0, t_bound, **options)
        self._install_structured()


def with_newton(solver: type, newton_factor: NewtonFactor, newton_solve: NewtonSolve) -> type:
    """``solver`` (:class:`StructuredRadau` or :class:`StructuredBDF`) with another model's Newton solves."""
    return type(
        solver.__name__,
        (solver,),
        {"newton_factor": staticmethod(newton_factor), "newton_solve": staticmethod(newton_solve)},
    )
