"""numba options shared by the compiled functions of several modules."""

from __future__ import annotations

LAW_OPTIONS = {"cache": True, "fastmath": False, "error_model": "python"}
"""Options of the constitutive laws both integrators call (numba's defaults, set explicitly).

numba lets a compiled callee inherit the ``fastmath`` and ``error_model`` flags its caller sets and it does not,
and caches that variant under the callee's own key: a law first compiled from the fast kernel (fastmath) would
then give other last bits in the reference integrator, depending on which ran first.  Set explicitly, every law
compiles alike whoever calls it first (measured: ``friction_force`` moved by one unit in the last place)."""
