"""Numba compilation around a run: whether it is needed, saying so, timing it, and doing it on a tiny problem.

The compiled functions are cached on disk (``cache=True``; numba's cache lives in ``__pycache__`` beside the
sources, or in ``NUMBA_CACHE_DIR``).  The first run of each path (planar or spatial, fast or reference, with or
without a time series) after an install or an upgrade compiles that path's functions once; every later process
loads them from the cache, which still takes a fraction of a second on its first run.

- :func:`announce` says once per process and path, as a :class:`CompilationWarning` with an estimate, that a run
  is about to compile (:func:`~wormsim.simulate.simulate` and :func:`~wormsim.simulate.simulate_metrics` call it);
  the command line prints :func:`compile_notice` itself instead.
- :func:`loading_time` measures the time numba spends loading and compiling machine code within a block, which the
  runs report apart from their own wall time (``Metrics.load_time_s``).
- :func:`is_cached` tells whether a path is cached; :func:`warm_up` compiles (or loads) it on a tiny problem.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, NamedTuple

from wormsim.params import Params


class CompilationWarning(UserWarning):
    """A run is about to compile numba's machine code (once per path after an install or an upgrade).

    Silence it with ``warnings.filterwarnings("ignore", category=wormsim.compilation.CompilationWarning)``.
    """


COMPILE_SECONDS: dict[str, float] = {
    "planar fast": 30.0,
    "planar series": 20.0,
    "spatial fast": 30.0,
    "spatial series": 25.0,
    "planar reference": 35.0,
    "spatial reference": 50.0,
}
"""About how long each piece of a path takes to compile, s, on one core of a current laptop (measured on the
development machine; others differ by a factor of two either way).  A path's estimate is the sum of its pieces
that are not cached yet (:func:`compile_estimate`)."""

WARM_UP_OVERRIDES = {"body.N": 4, "run.t_end": 0.02, "run.t_settle": 0.0, "run.output_dt": 0.01}
"""The tiny run that compiles (or loads) an integrator's functions: every argument has the types a real run's has."""


class Compiled(NamedTuple):
    """A compiled function a run needs (the outermost of its call tree), and which of its variants."""

    function: Any
    """A numba dispatcher."""
    dimension: int | None = None
    """The node axes of the chain its first argument's workspace moves (the compiled step's variants, planar and
    spatial, of the one function :func:`~wormsim.solvers.fast_step.chain_run`); ``None``: any variant."""


def _key_pieces(params: Params, series: bool) -> dict[str, list[Compiled]]:
    """The compiled functions a run of ``params`` needs, by piece of :data:`COMPILE_SECONDS`."""
    pieces: dict[str, list[Compiled]] = {}
    if params.solver.integrator == "fast":
        from wormsim.solvers.fast_step import chain_run

        dimension = 3 if params.is_spatial else 2
        pieces[f"{'spatial' if params.is_spatial else 'planar'} fast"] = [Compiled(chain_run, dimension)]
    if params.is_spatial:
        from wormsim.spatial import model as spatial_model
        from wormsim.spatial.jacobian import banded_blocks

        if params.solver.integrator != "fast":
            functions = [spatial_model.spatial_derivative, spatial_model.motion_at, banded_blocks]
            pieces["spatial reference"] = [Compiled(f) for f in functions]
        if series:
            pieces["spatial series"] = [Compiled(spatial_model.spatial_sample_series)]
        return pieces
    from wormsim import model

    if params.solver.integrator != "fast":
        from wormsim import jacobians

        functions = [model.state_derivative, model.motion_at, jacobians.banded_blocks]
        pieces["planar reference"] = [Compiled(f) for f in functions]
    if series:
        pieces["planar series"] = [Compiled(model.sample_series), Compiled(model.prescribed_series)]
    return pieces


def _key_functions(params: Params, series: bool) -> list[Compiled]:
    """The compiled functions a run of ``params`` needs."""
    return [f for functions in _key_pieces(params, series).values() for f in functions]


def _dimension(signature: tuple) -> int:
    """The node axes of the workspace that is the first argument of a compiled ``signature`` (its ``axes``, a
    tuple of that length)."""
    return len(signature[0].types[0])


def _ready(compiled: Compiled) -> bool:
    """Whether ``compiled`` has machine code in this process already, or an up-to-date entry in the disk cache
    (an index whose source has changed since it was written, after an upgrade, counts as not cached, as numba
    counts it)."""
    function = compiled.function
    signatures = [*function.overloads, *(key[0] for key in function._cache._cache_file._load_index())]
    if compiled.dimension is None:
        return bool(signatures)
    return any(_dimension(signature) == compiled.dimension for signature in signatures)


def is_cached(params: Params, series: bool = False) -> bool | None:
    """Whether numba's on-disk cache (or this process) holds up-to-date compiled functions for a run of ``params``.

    ``series``: whether the run saves its time series (which compiles their post-processing too).
    ``None`` where it cannot tell (numba's cache layout is not public; a change of it makes this unknown).
    """
    try:
        return all(_ready(f) for f in _key_functions(params, series))
    except (AttributeError, ImportError, OSError, ValueError, EOFError):
        return None


def compile_estimate(params: Params, series: bool = False) -> float | None:
    """About how long a run of ``params`` will compile before it starts, s (:data:`COMPILE_SECONDS` of the pieces
    not cached); 0 where everything is cached, ``None`` where that cannot be told (see :func:`is_cached`)."""
    try:
        pieces = _key_pieces(params, series)
        return sum(COMPILE_SECONDS[name] for name, functions in pieces.items() if not all(map(_ready, functions)))
    except (AttributeError, ImportError, OSError, ValueError, EOFError):
        return None


def path_name(params: Params, series: bool = False) -> str:
    """The path a run of ``params`` takes, in words: ``"the fast integrator (spatial) with its time series"``."""
    kind = "spatial" if params.is_spatial else "planar"
    return f"the {params.solver.integrator} integrator ({kind}){' with its time series' if series else ''}"


def compile_notice(params: Params, series: bool = False) -> str | None:
    """The sentence that says a run of ``params`` compiles first, with an estimate; ``None`` where nothing needs
    compiling (or that cannot be told)."""
    seconds = compile_estimate(params, series)
    if not seconds:
        return None
    return (
        f"compiling {path_name(params, series)} (about {seconds:.0f} s; once after an install or an upgrade, "
        "then cached for every later run; `wormsim compile` compiles every path at once) ..."
    )


_ANNOUNCED: set[tuple[bool, str, bool]] = set()
"""The paths announced (or warmed up) in this process: (spatial, integrator, series)."""
_LOADED: set[tuple[bool, str, bool]] = set()
"""The paths warmed up in this process (:func:`ensure_loaded`)."""


def _path(params: Params, series: bool) -> tuple[bool, str, bool]:
    return (params.is_spatial, params.solver.integrator, series)


def announce(params: Params, series: bool = False) -> None:
    """Warn (:class:`CompilationWarning`), once per process and path, that a run of ``params`` compiles first."""
    key = _path(params, series)
    if key in _ANNOUNCED:
        return
    _ANNOUNCED.add(key)
    notice = compile_notice(params, series)
    if notice is not None:
        warnings.warn(notice, CompilationWarning, stacklevel=3)


class LoadingTime:
    """The seconds numba spent within its compiler's lock (loading cached machine code, or compiling) while
    :func:`loading_time` listened, summed over the outermost holds."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._depth = 0
        self._start = 0.0

    def on_start(self, event: Any) -> None:
        """numba took its compiler lock (``event``, a ``numba.core.event.Event``): the clock starts at the
        outermost hold."""
        if self._depth == 0:
            self._start = time.perf_counter()
        self._depth += 1

    def on_end(self, event: Any) -> None:
        """numba released its compiler lock: the outermost hold's seconds are added to :attr:`seconds`."""
        self._depth -= 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._start


@contextmanager
def loading_time() -> Iterator[LoadingTime]:
    """Within the block, measure the wall time numba spends loading cached machine code and compiling, s (the
    yielded :class:`LoadingTime`'s ``seconds``, read at any time).

    It is the time spent in numba's compiler lock (its ``numba:compiler_lock`` events), in any thread; calls of
    machine code already loaded never take the lock.  Where numba's event API is missing, it stays 0.
    """
    try:
        from numba.core import event
    except ImportError:  # pragma: no cover - a numba without its event API
        yield LoadingTime()
        return

    class Listener(LoadingTime, event.Listener):
        pass

    timer = Listener()
    event.register("numba:compiler_lock", timer)
    try:
        yield timer
    finally:
        event.unregister("numba:compiler_lock", timer)


def warm_up(params: Params, series: bool = False) -> float:
    """Compile (or load from the cache) what a run of ``params`` needs, by a tiny run; returns its wall time, s.

    Only ``params``'s integrator, friction law and kind (planar or spatial) matter; its sizes are replaced by
    :data:`WARM_UP_OVERRIDES` (a command table keeps the columns of the tiny body's joints).  ``series`` compiles
    the time series' post-processing too.
    """
    from wormsim.errors import SimulationError
    from wormsim.simulate import simulate, simulate_metrics

    _ANNOUNCED.add(_path(params, series))  # the caller says it compiles, if it wants to
    _LOADED.add(_path(params, series))
    updates: dict[str, Any] = {**WARM_UP_OVERRIDES, "body.m": float(params.body.masses()[0])}
    columns = WARM_UP_OVERRIDES["body.N"] - 1  # the phase and one command per joint
    for table in ("drive", "drive_lateral"):
        rows = getattr(params, table).table
        if rows:
            updates[f"{table}.table"] = [list(row[:columns]) for row in rows]
    tiny = params.updated(updates)
    start = time.perf_counter()
    try:
        (simulate if series else simulate_metrics)(tiny)
    except SimulationError:  # a tiny run that fails has compiled all the same
        pass
    return time.perf_counter() - start


def ensure_loaded(params: Params, series: bool = False) -> float:
    """Load (or compile) what a run of ``params`` needs by :func:`warm_up`, once per process and path; returns the
    seconds that took (0 after the first time).

    A run that calls it before starting its clock keeps out of its own wall time what only its process's first run
    of that path pays: loading the machine code from the cache (or compiling it) and numba's first dispatch on the
    arguments' types.  Parameters the tiny run cannot take (a command table for another number of joints) skip it.
    """
    from wormsim.errors import ConfigError

    if _path(params, series) in _LOADED:
        return 0.0
    try:
        return warm_up(params, series)
    except ConfigError:
        _LOADED.add(_path(params, series))
        return 0.0


class RunPath(NamedTuple):
    """One path of a run: the model, the integrator, and whether it saves its time series."""

    spatial: bool
    integrator: str
    """``"fast"`` or ``"reference"``."""
    series: bool

    def params(self) -> Params:
        """Parameters of a run that takes this path (the reference scenario, made spatial by a lateral wave)."""
        updates: dict[str, Any] = {"solver.integrator": self.integrator}
        if self.spatial:
            updates["drive_lateral.A"] = 0.5
        return Params().updated(updates)

    def name(self) -> str:
        """The path in words (:func:`path_name`)."""
        return path_name(self.params(), self.series)


FAST_PATHS = (RunPath(False, "fast", True), RunPath(True, "fast", True))
"""The fast integrator's paths, planar and spatial, with a time series: their warm-ups compile everything the same
paths without a series take too (scans, optimisation, the Gymnasium environments and most runs)."""
REFERENCE_PATHS = (RunPath(False, "reference", False), RunPath(True, "reference", False))
"""The reference integrator's paths (their time series are the fast paths')."""


class PathCompile(NamedTuple):
    """What :func:`compile_paths` did for one path."""

    path: RunPath
    seconds: float
    """Wall time of its warm-up in its worker process, s."""


def _warm_up_path(path: RunPath) -> float:
    """:func:`warm_up` of ``path``, in a worker process of :func:`compile_paths`."""
    return warm_up(path.params(), path.series)


def uncached_paths(paths: Sequence[RunPath]) -> list[RunPath]:
    """The paths of ``paths`` that a run would compile (:func:`is_cached`), the longest first
    (:data:`COMPILE_SECONDS`)."""
    todo = [path for path in paths if not is_cached(path.params(), path.series)]
    return sorted(todo, key=lambda path: -(compile_estimate(path.params(), path.series) or 0.0))


def compile_paths(
    paths: Sequence[RunPath], jobs: int, on_done: Callable[[PathCompile], None] | None = None
) -> list[PathCompile]:
    """Compile every path of ``paths`` (:func:`uncached_paths` gives those not cached, the longest first), in up to
    ``jobs`` processes at once; ``on_done(result)`` is called with each :class:`PathCompile` as it completes.

    Each path compiles in a process of its own, in the order given, so that two cores compile two paths at once:
    numba compiles in one thread per process.  The processes write numba's on-disk cache, which every later process
    loads.  Two processes that save entries of the same function's cache at the same moment could lose one (numba
    reads its index, adds the entry and writes it back), so every path is looked up again afterwards and one found
    missing is compiled once more, in this process.
    """
    import concurrent.futures
    import multiprocessing

    results: list[PathCompile] = []
    if not paths:
        return results
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max(1, min(jobs, len(paths))), mp_context=context) as pool:
        futures = {pool.submit(_warm_up_path, path): path for path in paths}
        for future in concurrent.futures.as_completed(futures):
            result = PathCompile(futures[future], future.result())
            results.append(result)
            if on_done is not None:
                on_done(result)
    for path in uncached_paths(paths):
        warm_up(path.params(), path.series)
    return results
