"""The fast integrator against earlier releases, each installed in an environment of its own: the planar
reference scenario checked and unchecked, the reference snake per step, the snake against the planar worm, and
the cost per step against N.  Not a test.

Each release is checked out into a git worktree and installed (``pip install -e``) into a virtual environment of
its own under ``--envs`` (made once, kept for the next run: about two minutes each); this tree runs from its own
``src`` in the environment that runs this script.  Every measurement is a subprocess pinned to one core
(``taskset``), which loads or compiles its kernels, runs each case once to warm up, then times ``--runs`` runs in
CPU time (on a loaded machine wall time also counts the time slices given to others) and reports the fastest.
The trees are interleaved round by round, so that a noisy neighbour weighs on all alike; the fastest and the
median over the rounds are printed, with the ratios against each release, as a Markdown table::

    python benchmarks/bench_physics.py [--releases 0.2.0=d4a8ab6 0.9.0=4b58db3] [--rounds 5] [--runs 5] [--core 0]
                                       [--nodes 20 50 100 200 500] [--envs ~/.cache/wormsim-bench]

A release without the spatial model runs the planar cases only.  The metrics-only path is the one timed
(``wormsim.simulate_metrics``, or ``wormsim.batch.run_fast_metrics`` in releases without it), so a case's time is
what a scan pays per gait.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RELEASES = ("0.2.0=d4a8ab6", "0.9.0=4b58db3")
"""``LABEL=COMMIT`` of the releases compared against: the first release with scans and optimisation (planar only)
and the last before the one-physics work."""

TIMER = r"""
import json, math, sys, time
sys.path.insert(0, {src!r})
from wormsim import Params
try:
    from wormsim import simulate_metrics

    def run(p):
        m = simulate_metrics(p)
        return m.mean_speed, m.n_steps
except ImportError:
    from wormsim.batch import run_fast_metrics

    def run(p):
        row = run_fast_metrics(p)
        return row["mean_speed"], row["n_steps"]

cases = json.loads({cases!r})
out = {{}}
for name, updates in cases.items():
    try:
        params = Params().updated(updates)
    except Exception as error:  # a key this release does not know (the spatial model's)
        out[name] = None
        continue
    speed, steps = run(params)  # compiles or loads, and warms up
    best = math.inf
    for _ in range({runs}):
        start = time.process_time()
        run(params)
        best = min(best, time.process_time() - start)
    out[name] = [best, steps, speed]
print(json.dumps(out))
"""

SNAKE = {
    "body.N": 20,
    "body.m": 2.0,
    "body.L": 0.1,
    "joints.k": 500.0,
    "joints.b": 50.0,
    "joints.k_lateral": 5000.0,
    "joints.b_lateral": 5.0,
    "drive.A": 0.0,
    "drive.omega": 3.141592653589793,
    "drive_lateral.A": 7.0 / 19.0,
    "drive_lateral.theta": 0.3306939635357677,
    "ground.mu": 0.11,
    "ground.mu_backward": 0.14,
    "ground.mu_lateral": 0.19,
    "ground.friction": "smooth",
    "ground.v_eps": 1e-4,
}
"""The reference snake (``examples/snake.toml``)."""


def cases(nodes: list[int]) -> dict[str, dict]:
    """The cases by name: their config updates."""
    unchecked = {"solver.check": False}
    table = {
        "planar worm, checked": {},
        "planar worm, unchecked": unchecked,
        "smooth planar worm, checked": {"ground.friction": "smooth"},
        "reference snake, unchecked": {**SNAKE, **unchecked},
    }
    for n in nodes:
        short = {"body.N": n, "run.t_end": 10.0, "run.t_settle": 2.0, **unchecked}
        table[f"planar worm N={n}, unchecked"] = short
        if n != 20:
            rod = 1.9 / (n - 1)
            scale = 0.1 / rod  # the snake's continuous bending stiffness and damping k L, b L
            table[f"snake N={n}, unchecked"] = {
                **SNAKE,
                **short,
                "body.m": 40.0 / n,
                "body.L": rod,
                "drive_lateral.A": 7.0 / (n - 1),
                "drive_lateral.theta": 2 * 3.141592653589793 / (n - 1),
                "joints.k": 500.0 * scale,
                "joints.b": 50.0 * scale,
                "joints.k_lateral": 5000.0 * scale,
                "joints.b_lateral": 5.0 * scale,
            }
        else:
            table[f"snake N={n}, unchecked"] = {**SNAKE, **short}
    return table


def release_python(commit: str, envs: Path) -> tuple[Path, Path]:
    """The Python of ``commit``'s own environment and its source folder, made if missing."""
    tree, venv = envs / commit, envs / f"venv-{commit}"
    python = venv / "bin" / "python"
    if not (tree / "src" / "wormsim").is_dir():
        envs.mkdir(parents=True, exist_ok=True)
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit], check=True)
    if not python.exists():
        print(f"installing {commit} into {venv} (once)", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", "-e", str(tree)], check=True)
    return python, tree / "src"


def timed(python: Path, src: Path, table: dict[str, dict], runs: int, core: int) -> dict[str, list | None]:
    """The fastest CPU time of ``runs`` runs of every case, in one pinned process of ``python`` on ``src``."""
    script = TIMER.format(src=str(src), cases=json.dumps(table), runs=runs)
    out = subprocess.run(
        ["taskset", "-c", str(core), str(python), "-c", script], check=True, capture_output=True, text=True
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--releases", nargs="*", default=list(RELEASES), help="LABEL=COMMIT (or COMMIT) of each release to compare with"
    )
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--runs", type=int, default=5, help="timed runs of each case per process (default 5)")
    parser.add_argument("--core", type=int, default=0)
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 50, 100, 200, 500])
    parser.add_argument("--envs", type=Path, default=Path.home() / ".cache" / "wormsim-bench")
    args = parser.parse_args()
    table = cases(args.nodes)
    releases = dict(r.split("=", 1) if "=" in r else (r, r) for r in args.releases)  # label: commit
    trees = {label: release_python(commit, args.envs) for label, commit in releases.items()}
    trees["this tree"] = (Path(sys.executable), ROOT / "src")
    for python, src in trees.values():  # compile everything first
        timed(python, src, table, 1, args.core)
    times: dict[str, dict[str, list[float]]] = {tree: {case: [] for case in table} for tree in trees}
    steps: dict[str, dict[str, int]] = {tree: {} for tree in trees}
    for _ in range(args.rounds):
        for tree, (python, src) in trees.items():
            for case, value in timed(python, src, table, args.runs, args.core).items():
                if value is not None:
                    times[tree][case].append(value[0])
                    steps[tree][case] = value[1]
    rounds = f"{args.rounds} rounds (each the fastest of {args.runs} runs)"
    print(f"CPU time, fastest / median of {rounds}, core {args.core}")
    print()
    print("| case | " + " | ".join(trees) + " | " + " | ".join(f"this / {label}" for label in releases) + " |")
    print("|---" * (1 + len(trees) + len(releases)) + "|")
    mine = times["this tree"]
    for case in table:
        cells = []
        for tree in trees:
            values = times[tree][case]
            if not values:
                cells.append("-")
                continue
            per_step = "per step" if "N=" in case or "unchecked" in case else ""
            scale = 1e6 / steps[tree][case] if per_step else 1e3
            unit = "us/step" if per_step else "ms"
            cells.append(f"{min(values) * scale:.3g} / {statistics.median(values) * scale:.3g} {unit}")
        ratios = []
        for label in releases:
            base = times[label][case]
            if not base or not mine[case]:
                ratios.append("-")
                continue
            rb = [v / steps[label][case] for v in base]
            rm = [v / steps["this tree"][case] for v in mine[case]]
            ratios.append(f"{min(rm) / min(rb):.3f} / {statistics.median(rm) / statistics.median(rb):.3f}")
        print(f"| {case} | " + " | ".join(cells) + " | " + " | ".join(ratios) + " |")
    print()
    for tree in trees:
        snake, planar = times[tree]["reference snake, unchecked"], times[tree]["planar worm N=20, unchecked"]
        if snake and planar:
            ratio = (min(snake) / steps[tree]["reference snake, unchecked"]) / (
                min(planar) / steps[tree]["planar worm N=20, unchecked"]
            )
            print(f"{tree}: snake / planar worm per step at N = 20 (fastest): {ratio:.2f}")
        per_n = [
            (n, min(times[tree][f"planar worm N={n}, unchecked"]) / steps[tree][f"planar worm N={n}, unchecked"] / n)
            for n in args.nodes
            if times[tree][f"planar worm N={n}, unchecked"]
        ]
        if per_n:
            print(f"{tree}: planar worm, ns per node-step: " + ", ".join(f"N={n} {v * 1e9:.0f}" for n, v in per_n))


if __name__ == "__main__":
    main()
