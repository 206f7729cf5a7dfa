"""Numba compilation ahead of a run: whether it is needed, and doing it on a tiny problem.

The compiled functions are cached on disk (``cache=True``; numba's cache lives in ``__pycache__`` beside the
sources, or in ``NUMBA_CACHE_DIR``).  The first run after an install or an upgrade compiles them once; a caller
that wants to say so, and to keep the compile out of the run's own wall time, asks :func:`is_cached` and calls
:func:`warm_up` first.
"""

from __future__ import annotations

import time
from typing import Any

from wormsim.params import Params

WARM_UP_OVERRIDES = {"body.N": 4, "run.t_end": 0.02, "run.t_settle": 0.0, "run.output_dt": 0.01}
"""The tiny run that compiles (or loads) an integrator's functions: every argument has the types a real run's has."""


def _key_functions(params: Params, series: bool) -> list[Any]:
    """The compiled functions (the outermost of each call tree) a run of ``params`` needs."""
    functions: list[Any] = []
    if params.is_spatial:
        from wormsim.spatial import model as spatial_model
        from wormsim.spatial.worm import spatial_jacobian

        if params.solver.integrator == "fast":
            from wormsim.solvers.fast_spatial import spatial_run

            functions.append(spatial_run)
        else:
            functions += [spatial_model.spatial_derivative, spatial_model.motion_at, spatial_jacobian]
        if series:
            functions.append(spatial_model.spatial_sample_series)
        return functions
    from wormsim import model

    if params.solver.integrator == "fast":
        from wormsim.solvers.fast import planar_run

        functions.append(planar_run)
    else:
        from wormsim import jacobians

        functions += [model.state_derivative, model.motion_at, jacobians.banded_blocks]
    if series:
        functions += [model.sample_series, model.prescribed_series]
    return functions


def is_cached(params: Params, series: bool = False) -> bool | None:
    """Whether numba's on-disk cache holds up-to-date compiled functions for a run of ``params``.

    ``series``: whether the run saves its time series (which compiles their post-processing too).  An index
    whose source has changed since it was written (an upgrade) counts as not cached, as numba counts it.
    ``None`` where it cannot tell (numba's cache layout is not public; a change of it makes this unknown).
    """
    try:
        return all(bool(f._cache._cache_file._load_index()) for f in _key_functions(params, series))
    except (AttributeError, ImportError, OSError, ValueError, EOFError):
        return None


def warm_up(params: Params, series: bool = False) -> float:
    """Compile (or load from the cache) what a run of ``params`` needs, by a tiny run; returns its wall time, s.

    Only ``params``'s integrator, friction law and kind (planar or spatial) matter; its sizes are replaced by
    :data:`WARM_UP_OVERRIDES`.  ``series`` compiles the time series' post-processing too.
    """
    from wormsim.errors import SimulationError
    from wormsim.simulate import simulate, simulate_metrics

    tiny = params.updated({**WARM_UP_OVERRIDES, "body.m": float(params.body.masses()[0])})
    start = time.perf_counter()
    try:
        (simulate if series else simulate_metrics)(tiny)
    except SimulationError:  # a tiny run that fails has compiled all the same
        pass
    return time.perf_counter() - start
