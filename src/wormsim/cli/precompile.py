"""``wormsim compile``: compile every path of a run at once, in parallel, so that no first run waits."""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import TYPE_CHECKING

from wormsim.errors import ConfigError

if TYPE_CHECKING:
    from wormsim.compilation import PathCompile


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``compile`` command to the subcommand parsers ``sub``."""
    cmd = sub.add_parser(
        "compile",
        help="compile every path once, in parallel (after an install or an upgrade)",
        description="Compile the numba machine code of every path a run can take (the planar and the spatial "
        "model, the fast and the reference integrator, with a saved time series), one path per process, as many "
        "at once as there are cores, into numba's cache. Every later run of any path then loads it in a fraction "
        "of a second instead of compiling on its first use. Paths already cached are skipped.",
    )
    cmd.add_argument("--fast", action="store_true", help="the fast integrator's paths only")
    cmd.add_argument("--jobs", type=int, default=None, help="processes at once (default: one per core)")
    cmd.add_argument("--quiet", action="store_true", help="print nothing")
    cmd.set_defaults(handler=cmd_compile)


def cmd_compile(args: argparse.Namespace) -> int:
    """Compile the paths (bad input: a one-line error before anything starts)."""
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise ConfigError(f"--jobs {jobs}: must be at least 1")
    from wormsim.compilation import FAST_PATHS, REFERENCE_PATHS, compile_estimate, compile_paths, uncached_paths

    paths = FAST_PATHS if args.fast else FAST_PATHS + REFERENCE_PATHS
    todo = uncached_paths(paths)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    if not todo:
        say(f"every path ({len(paths)}) is cached already: nothing to compile")
        return 0
    cpu = sum(compile_estimate(path.params(), path.series) or 0.0 for path in todo)
    processes = min(jobs, len(todo))
    say(
        f"compiling {len(todo)} of {len(paths)} paths in {processes} process{'es' if processes > 1 else ''} "
        f"(about {cpu:.0f} s of compiling in all, once after an install or an upgrade) ..."
    )
    start = time.perf_counter()

    def done(result: PathCompile) -> None:
        say(f"  {result.path.name()}: {result.seconds:.1f} s")

    compile_paths(todo, jobs, done)
    say(f"compiled in {time.perf_counter() - start:.1f} s; every later run loads it from the cache")
    return 0
