"""Start-up times of the command line: ``wormsim --help``, ``wormsim config``, ``import wormsim``, and a
first ``wormsim simulate`` with a cold and with a warm numba cache.

Not a test.  Every command runs pinned to one core (``taskset -c 0``, where available) and the
quick ones are interleaved, round by round, so that a noisy neighbour weighs on all of them alike;
the median and the fastest of ``--rounds`` runs (at least 7) are printed.  The cold run gets a
fresh, empty ``NUMBA_CACHE_DIR`` (so numba compiles everything the run needs); the warm run then
uses that same, now filled, directory; both are repeated ``--cold-runs`` times and reported as wall
and CPU time (user + sys: steadier than wall on a shared machine), median and fastest.

    python benchmarks/bench_startup.py [--rounds 9] [--cold-runs 3] [--src DIR]
    python benchmarks/bench_startup.py --paths [--against DIR] [--cold-runs 2]
    python benchmarks/bench_startup.py --compile [--cold-runs 2]

``--src DIR`` times another checkout (``DIR/src`` first on ``PYTHONPATH``), e.g. an earlier commit
unpacked by ``git archive COMMIT src | tar -x -C DIR``, for before/after figures (a command it
does not have shows ``nan``).

``--paths`` times instead the cold first run of each path (:data:`PATHS`: the planar and the spatial
model, fast and reference, with and without a saved series), each from a fresh empty
``NUMBA_CACHE_DIR``, as CPU time (user + sys) and wall time; the runs are short (1 s simulated), so the
figure is the compile and the start-up.  ``--against DIR`` runs the same paths with the checkout in
``DIR`` too, interleaved path by path, and prints the ratios (this tree / ``DIR``).

``--compile`` times ``wormsim compile`` from a fresh empty cache (on every core), then the first run of each path
with the cache it filled: what a first use costs after the install step.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SIMULATE = ["simulate", "--json"]
"""The reference scenario (30 s, fast integrator, checked), metrics only."""
SHORT = ["--t-end", "1", "--set", "run.t_settle=0.3"]
"""A 1 s run (with a settling time the releases without an adaptive one accept too)."""
SNAKE = ["--config", str(Path(__file__).resolve().parents[1] / "examples" / "snake.toml")]
REFERENCE = ["--set", "solver.integrator=reference"]
PATHS: dict[str, list[str]] = {
    "planar fast": ["simulate", *SHORT, "--json"],
    "planar fast, series": ["simulate", *SHORT, "--out", "{out}"],
    "spatial fast (snake)": ["simulate", *SNAKE, *SHORT, "--json"],
    "spatial fast, series": ["simulate", *SNAKE, *SHORT, "--out", "{out}"],
    "planar reference": ["simulate", *SHORT, *REFERENCE, "--json"],
    "spatial reference": ["simulate", *SNAKE, *SHORT, *REFERENCE, "--json"],
}
"""The paths a first run can take, as ``wormsim`` arguments (``{out}``: a fresh output directory)."""


def _pinned(argv: list[str]) -> list[str]:
    taskset = shutil.which("taskset")
    return [taskset, "-c", "0", *argv] if taskset else argv


def _wormsim(*args: str) -> list[str]:
    """``wormsim ARGS`` through the console script of this Python (``python -m wormsim`` without one)."""
    script = shutil.which("wormsim", path=os.path.dirname(sys.executable)) or shutil.which("wormsim")
    return [script, *args] if script else [sys.executable, "-m", "wormsim", *args]


def _time(argv: list[str], env: dict[str, str]) -> float:
    """Wall time of one run of ``argv``, s; NaN if it fails (an older checkout without the command)."""
    return _time_cpu(argv, env)[0]


def _time_cpu(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall time and CPU time (user + sys of the child) of one run of ``argv``, s; NaN if it fails.

    The CPU time is the steadier figure on a shared machine: a neighbour on the same core delays the run's wall
    time but not its own CPU time (much).
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(_pinned(argv), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return (wall, cpu) if done.returncode == 0 else (float("nan"), float("nan"))


def _cold_path(args: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU time of one run of ``wormsim ARGS`` from a fresh, empty numba cache, s."""
    cache = tempfile.mkdtemp(prefix="wormsim-numba-cache-")
    out = tempfile.mkdtemp(prefix="wormsim-out-")
    try:
        argv = _wormsim(*(a.replace("{out}", os.path.join(out, "run")) for a in args))
        return _time_cpu(argv, {**env, "NUMBA_CACHE_DIR": cache})
    finally:
        shutil.rmtree(cache, ignore_errors=True)
        shutil.rmtree(out, ignore_errors=True)


def time_paths(env: dict[str, str], against: str | None, runs: int) -> None:
    """Print the cold first run of every path of :data:`PATHS` (and of the checkout ``against``, interleaved)."""
    trees = {"this tree": env}
    if against:
        src = os.path.join(os.path.abspath(against), "src")
        trees[against] = {**env, "PYTHONPATH": src + os.pathsep + env.get("PYTHONPATH", "")}
    print(f"cold first run of each path, CPU / wall s, fastest of {runs}, each from an empty NUMBA_CACHE_DIR")
    for name, args in PATHS.items():
        figures: dict[str, list[tuple[float, float]]] = {tree: [] for tree in trees}
        for _ in range(runs):
            for tree, tree_env in trees.items():
                figures[tree].append(_cold_path(args, tree_env))
        best = {tree: (min(c for _, c in v), min(w for w, _ in v)) for tree, v in figures.items()}
        line = "  ".join(f"{tree}: {cpu:6.1f} / {wall:6.1f}" for tree, (cpu, wall) in best.items())
        if against:
            line += f"  ratio (CPU) {best['this tree'][0] / best[against][0]:.2f}"
        print(f"  {name:<22} {line}")


def time_compile_step(env: dict[str, str], runs: int) -> None:
    """Print ``wormsim compile`` from an empty numba cache (on every core: its processes are not pinned), then
    the first run of every path of :data:`PATHS` with the cache it filled (pinned): what a first use costs after
    the install step."""
    print(f"wormsim compile from an empty NUMBA_CACHE_DIR, then each path's first run, fastest of {runs}")
    compiles: list[tuple[float, float]] = []
    firsts: dict[str, list[tuple[float, float]]] = {name: [] for name in PATHS}
    for _ in range(runs):
        cache = tempfile.mkdtemp(prefix="wormsim-numba-cache-")
        out = tempfile.mkdtemp(prefix="wormsim-out-")
        try:
            cache_env = {**env, "NUMBA_CACHE_DIR": cache}
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            subprocess.run(_wormsim("compile", "--quiet"), env=cache_env, check=True)
            wall = time.perf_counter() - start
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            compiles.append((wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime))
            for name, args in PATHS.items():
                argv = _wormsim(*(a.replace("{out}", os.path.join(out, name.replace(" ", "_"))) for a in args))
                firsts[name].append(_time_cpu(argv, cache_env))
        finally:
            shutil.rmtree(cache, ignore_errors=True)
            shutil.rmtree(out, ignore_errors=True)
    print(
        f"  {'wormsim compile':<22} wall {min(w for w, _ in compiles):6.1f} s, CPU {min(c for _, c in compiles):6.1f} s"
    )
    for name, values in firsts.items():
        cpu, wall = min(c for _, c in values), min(w for w, _ in values)
        print(f"  {name:<22} first run after it: CPU {cpu:5.2f} s, wall {wall:5.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=9, help="runs of each quick command (at least 7)")
    parser.add_argument("--src", metavar="DIR", help="time the checkout in DIR instead of the installed wormsim")
    parser.add_argument("--no-simulate", action="store_true", help="skip the cold and warm simulate runs")
    parser.add_argument("--cold-runs", type=int, default=3, help="cold (then warm) simulate runs, each its own cache")
    parser.add_argument("--paths", action="store_true", help="the cold first run of every path instead")
    parser.add_argument("--against", metavar="DIR", help="with --paths: the checkout in DIR too, interleaved")
    parser.add_argument("--compile", action="store_true", help="wormsim compile, then each path's first run")
    args = parser.parse_args()
    rounds = max(7, args.rounds)
    env = dict(os.environ)
    if args.src:
        env["PYTHONPATH"] = os.path.join(os.path.abspath(args.src), "src") + os.pathsep + env.get("PYTHONPATH", "")
    if args.paths:
        time_paths(env, args.against, args.cold_runs)
        return
    if args.compile:
        time_compile_step(env, args.cold_runs)
        return
    quick = {
        "wormsim --help": _wormsim("--help"),
        "wormsim config": _wormsim("config"),
        'python -c "import wormsim"': [sys.executable, "-c", "import wormsim"],
    }
    for argv in quick.values():  # one untimed run each: the page cache, .pyc files
        subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    times: dict[str, list[float]] = {name: [] for name in quick}
    for _ in range(rounds):
        for name, argv in quick.items():
            times[name].append(_time(argv, env))
    print(f"start-up, {rounds} runs each, interleaved, {'pinned to core 0' if shutil.which('taskset') else 'unpinned'}")
    if args.src:
        print(f"checkout: {os.path.abspath(args.src)}")
    for name, values in times.items():
        print(f"  {name:<28} median {statistics.median(values):6.3f} s   fastest {min(values):6.3f} s")
    if args.no_simulate:
        return
    colds: list[tuple[float, float]] = []
    warms: list[tuple[float, float]] = []
    for _ in range(args.cold_runs):
        cache = tempfile.mkdtemp(prefix="wormsim-numba-cache-")
        try:
            cold_env = {**env, "NUMBA_CACHE_DIR": cache}
            colds.append(_time_cpu(_wormsim(*SIMULATE), cold_env))
            warms.append(_time_cpu(_wormsim(*SIMULATE), cold_env))
        finally:
            shutil.rmtree(cache, ignore_errors=True)
    runs = f"{args.cold_runs} run{'s' if args.cold_runs > 1 else ''}"
    for name, values, note in (
        ("wormsim simulate, cold cache", colds, f"a fresh empty NUMBA_CACHE_DIR each; {runs}"),
        ("wormsim simulate, warm cache", warms, f"the same cache, filled; {runs}"),
    ):
        wall, cpu = [w for w, _ in values], [c for _, c in values]
        print(
            f"  {name:<28} wall median {statistics.median(wall):6.2f} s fastest {min(wall):6.2f} s;"
            f" CPU median {statistics.median(cpu):6.2f} s fastest {min(cpu):6.2f} s   ({note})"
        )


if __name__ == "__main__":
    main()
