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

# The fast step's options (:mod:`wormsim.solvers.fast_step`), also taken by the laws compiled into it.
FASTMATH = {"contract", "arcp", "nsz"}
"""LLVM may fuse multiply-adds, use reciprocals and ignore the sign of zero (4-5 % off the step on
the reference worm, side by side; results move in the last bits).  NaN and infinity keep their meaning, so the
divergence and positive-definiteness checks still hold."""
KERNEL = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}
"""numba options of the function Python calls (the run, :func:`~wormsim.solvers.fast_step.chain_run`)."""
INTERNAL_KERNEL = {**KERNEL, "no_cpython_wrapper": True, "no_cfunc_wrapper": True, "_nrt": False}
"""Options of the functions only compiled code calls: without Python and C wrappers (which would lengthen the cold
compile by a fifth) and without reference counting (``_nrt=False``: they may not allocate; atomic reference counts
on the workspace's arrays at every access and call would cost a third of the step's time)."""
NO_FASTMATH_INTERNAL_KERNEL = {**INTERNAL_KERNEL, "fastmath": False}
""":data:`INTERNAL_KERNEL` without fastmath, for a loop LLVM vectorises
(:func:`~wormsim.spatial.friction.linearise_smooth_friction`).  Inlined into the step with the step's fastmath,
that loop gave results 1e-12 apart in a process that had just compiled it and in one that loaded it from numba's
cache, from the first step on (the gym snake's random episode then diverged at 0.9 s in the second only); the rest
of the step, and this loop compiled without fastmath, give the same bits both ways.  Why is not known."""
PHASE = {**INTERNAL_KERNEL, "cache": False, "forceinline": True}
"""Options of the step's phases (:func:`~wormsim.solvers.fast_step.joint_forces`,
:func:`~wormsim.solvers.fast_step.settle_modes`, ...): each compiled on its own, not
cached on its own (the cached run carries their code), and marked for LLVM to inline into the step.  numba's
type inference costs more than linearly in a function's length: the phases inlined by numba itself
(``inline="always"``) into one step made the cold compile of a run 1.7-1.8 times as long, for a step 0-3 % faster.
The few-line helpers (:func:`~wormsim.solvers.fast_step.bends`,
:func:`~wormsim.solvers.fast_step.node_row`, ...) are inlined by numba, so that their results are
constants where the phases use them."""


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


def is_planar_type(const: Any) -> bool:
    """Whether ``const`` (numba's type of a :class:`~wormsim.dynamics.ChainConstants`) is a planar chain's, whose
    gravity has two components (x and z): a fact of the type, known when the code compiles."""
    return len(const.types[const.fields.index("gravity")]) == 2


def by_dimension(planar: Callable[..., Any], spatial: Callable[..., Any], **options: Any) -> Callable[..., Any]:
    """One law of the chain in two forms, the planar chain's and the spatial one's, chosen by the chain's constants
    (the first argument, a :class:`~wormsim.dynamics.ChainConstants`: planar where its gravity has two components).

    ``planar`` and ``spatial`` are plain Python functions of the same arguments; each is compiled with ``options``.
    Called from Python the right one runs compiled; compiled, the call compiles only the form of its chain's
    dimension (the other, typed for nothing, would lengthen the first run's compile).
    """
    from numba import njit
    from numba.extending import overload

    compiled_planar = njit(**options)(planar)
    compiled_spatial = njit(**options)(spatial)

    def chosen(const: Any, *args: Any) -> Any:
        law = compiled_planar if len(const.gravity) == 2 else compiled_spatial
        return law(const, *args)

    @overload(chosen)
    def _compiled(const, *args):  # noqa: ANN001, ANN002, ANN202 - numba's types
        law = compiled_planar if is_planar_type(const) else compiled_spatial
        return lambda const, *args: law(const, *args)

    chosen.__name__ = chosen.__qualname__ = planar.__name__.removeprefix("planar_")
    chosen.__doc__ = spatial.__doc__
    return chosen
