"""numba options shared by the compiled functions of several modules."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

LAW_OPTIONS = {"cache": True, "fastmath": False, "error_model": "python", "_nrt": False}
"""Options of the constitutive laws both integrators call, which allocate nothing (scalars in and out, or arrays
written in place): numba's defaults for ``fastmath`` and ``error_model``, and no reference counting, set
explicitly.

numba lets a compiled callee inherit the flags its caller sets and it does not, and caches that variant under the
callee's own key: a law first compiled from the fast kernel (fastmath, and no reference counting) would then give
other last bits in the reference integrator, or take references in the kernel, depending on which ran first.  Set
explicitly, every law compiles alike whoever calls it first (inherited, ``friction_force`` moves by one unit in
the last place).  Without reference counting a law may not allocate (numba refuses to compile it), and the fast
kernels, compiled so too, call it without taking a reference on each array (which would cost a third of the spatial
step's time)."""
ARRAY_LAW_OPTIONS = {**LAW_OPTIONS, "_nrt": True}
"""Options of the laws that return new arrays (the reference model's vector forms): :data:`LAW_OPTIONS` with
reference counting."""


def interpreted(function: Callable[..., Any]) -> Callable[..., Any]:
    """The Python form of a compiled function (its ``py_func``), for a call that should not trigger a compile;
    the function itself when numba is disabled (``NUMBA_DISABLE_JIT=1``, where it has no ``py_func``)."""
    return getattr(function, "py_func", function)


def inlined(law: Callable[..., Any], **options: Any) -> Callable[..., Any]:
    """A compiled law's source compiled again to be inlined into its callers (numba's ``inline="always"``: with
    the caller's flags), for the fast kernels' hot loops, where a call of a small law compiled on its own costs more
    than the law (its error status checked at every call, nothing hoisted across it).  The law stays written once;
    ``options`` are the callers' numba options."""
    from numba import njit

    return njit(**{**options, "inline": "always"})(interpreted(law))
