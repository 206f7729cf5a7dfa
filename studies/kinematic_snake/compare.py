"""wormsim's spatial snake against kinematic-snake: mean ground speeds at N = 20, 40, 80, as a Markdown table.

Run with wormsim's own python (the system one, where wormsim is installed), from the repository root, after
``run_kinematic_snake.py`` has written ``kinematic_snake_speeds.json`` (it is committed, so this is not needed
unless the mapping changes)::

    python studies/kinematic_snake/compare.py                  # N = 20, 40, 80; fast and reference integrators
    python studies/kinematic_snake/compare.py --nodes 20 --integrators fast
    python studies/kinematic_snake/compare.py --integrators reference --k-factor 10   # stiffer joints
    python studies/kinematic_snake/compare.py --stiffness joint   # the same k per joint at every N (see README)

An integrator that refuses the config (e.g. one without the spatial model yet) is skipped with its one-line
reason, in the table and on stderr; a run that fails is reported the same way, and the others still run.

Every body has the reference snake's length 1.9 m, total mass 40 kg and continuous curvature wave
κ(s, t) = (A/L) sin(ω t + θ s/L + θ) with A/L = 7/1.9 per metre and θ/L = 2π/1.9 per metre, on N nodes
(L = 1.9/(N − 1), m = 40/N, A = 7/(N − 1), θ = 2π/(N − 1)); Hu et al.'s cloth coefficients, smooth friction
with v_eps = 1e-4 m/s, no vertical wave; t_end = 30 s, t_settle = 10 s. The joints keep the continuous bending
stiffness and damping k·L, b·L of the reference snake (k_lateral = 5000 N·m/rad at L = 0.1 m) by default.

It uses only ``wormsim.Params().updated({...})`` and ``wormsim.simulate_metrics(params)`` (``.mean_ground_speed``,
``.mean_speed``). A wormsim without the spatial model (issue 10) refuses the lateral keys; this script then
says so and exits with status 2.
The reference integrator runs as wormsim ships it: it solves the spatial Newton systems in O(N) itself
(``SpatialWorm.newton_solvers``), so nothing here patches it.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
BODY_LENGTH_M = 1.9
TOTAL_MASS_KG = 40.0
REFERENCE_L_M = 0.1  # the reference snake's rod length (N = 20)
REFERENCE_JOINTS = {"joints.k": 500.0, "joints.b": 50.0, "joints.k_lateral": 5000.0, "joints.b_lateral": 5.0}
INTEGRATORS = ("fast", "reference")
"""wormsim's integrators, in the order of the table's columns."""


def snake_overrides(n: int, stiffness: str = "bending", k_factor: float = 1.0) -> dict[str, Any]:
    """wormsim config overrides for the reference snake's body and wave on ``n`` nodes.

    ``stiffness="bending"`` keeps k·L and b·L (the continuous bending stiffness and internal damping) of the
    reference snake, so k, b grow as (N − 1)/19; ``"joint"`` keeps k, b per joint. ``k_factor`` multiplies
    every joint's k and b (e.g. 10 for a stiffer-joint limit).
    """
    rod = BODY_LENGTH_M / (n - 1)
    scale = (REFERENCE_L_M / rod if stiffness == "bending" else 1.0) * k_factor
    overrides: dict[str, Any] = {
        "body.N": n,
        "body.m": TOTAL_MASS_KG / n,
        "body.L": rod,
        "drive.A": 0.0,
        "drive.omega": math.pi,
        "drive_lateral.A": 7.0 / (n - 1),
        "drive_lateral.theta": 2.0 * math.pi / (n - 1),
        "drive_lateral.c": 0.0,
        "drive_lateral.phase": 0.0,
        "ground.mu": 0.11,
        "ground.mu_backward": 0.14,
        "ground.mu_lateral": 0.19,
        "ground.friction": "smooth",
        "ground.v_eps": 1e-4,
        "run.t_end": 30.0,
        "run.t_settle": 10.0,
    }
    overrides.update({key: value * scale for key, value in REFERENCE_JOINTS.items()})
    return overrides


def _not_ready(message: str) -> None:
    print(
        "compare.py: this wormsim does not have the spatial snake model yet (issue 10: lateral bending, "
        f"anisotropic friction, mean_ground_speed): {message}\n"
        "The comparison runs once that model lands; kinematic-snake's side is in kinematic_snake_speeds.json.",
        file=sys.stderr,
    )
    sys.exit(2)


def load_wormsim() -> tuple[Any, Callable[[Any], Any]]:
    """wormsim and its ``simulate_metrics``."""
    import wormsim

    simulate_metrics = getattr(wormsim, "simulate_metrics", None)
    if simulate_metrics is None:  # older releases export it from wormsim.simulate only
        simulate_metrics = getattr(importlib.import_module("wormsim.simulate"), "simulate_metrics", None)
    if simulate_metrics is None:
        _not_ready("wormsim.simulate_metrics is missing")
    return wormsim, simulate_metrics


def make_params(wormsim: Any, overrides: dict[str, Any]) -> Any:
    """``wormsim.Params().updated(overrides)``, or a clear exit where wormsim refuses a key."""
    try:
        return wormsim.Params().updated(overrides)
    except (ValueError, KeyError, TypeError) as exc:  # wormsim.errors.ConfigError is a ValueError
        _not_ready(f"wormsim refused the config ({exc})")
        raise  # unreachable: _not_ready exits


def run_one(simulate_metrics: Callable[[Any], Any], params: Any) -> dict[str, Any]:
    """One run's ground speed and speed along x; ``{"skipped": reason}`` where the integrator refuses the config
    (a ``ValueError`` before anything runs: wormsim's ``ConfigError``), ``{"error": ...}`` where the run fails."""
    start = time.perf_counter()
    try:
        metrics = simulate_metrics(params)
    except ValueError as exc:  # wormsim.errors.ConfigError: refused before running, with a one-line reason
        return {"skipped": str(exc).splitlines()[0] if str(exc) else type(exc).__name__}
    except Exception as exc:  # a diverged or inaccurate run is reported in the table, not raised
        return {"error": f"{type(exc).__name__}: {exc}", "wall_s": time.perf_counter() - start}
    if not hasattr(metrics, "mean_ground_speed"):
        _not_ready("simulate_metrics returned no mean_ground_speed")
    return {
        "mean_ground_speed": float(metrics.mean_ground_speed),
        "mean_speed": float(metrics.mean_speed),
        "mean_lateral_speed": float(getattr(metrics, "mean_lateral_speed", float("nan"))),
        "n_steps": getattr(metrics, "n_steps", None),
        "dt": getattr(metrics, "dt", None),
        "speed_error_estimate": getattr(metrics, "speed_error_estimate", None),
        "wall_s": time.perf_counter() - start,
    }


def _speed_cell(run: dict[str, Any] | None) -> str:
    if run is None:
        return "–"
    if "skipped" in run:
        return "refused"
    if "error" in run:
        return f"failed ({run['error'][:60]})"
    return f"{run['mean_ground_speed']:.4f}"


def _diff_cell(run: dict[str, Any] | None, ks: float) -> str:
    if run is None or "mean_ground_speed" not in run:
        return "–"
    return f"{(run['mean_ground_speed'] - ks) / ks:+.2%}"


def _status(run: dict[str, Any]) -> str:
    if "skipped" in run:
        return f"skipped: {run['skipped']}"
    if "error" in run:
        return f"failed after {run['wall_s']:.1f} s: {run['error']}"
    return f"{run['mean_ground_speed']:.5f} m/s ground speed ({run['wall_s']:.1f} s wall)"


def markdown_table(rows: list[dict[str, Any]], integrators: Sequence[str] = INTEGRATORS) -> str:
    """The rows as a Markdown table: one speed column and one difference column per integrator."""
    header = (
        "| N | L (m) | k_lateral (N·m/rad) | "
        + " | ".join(f"wormsim, {name} (m/s)" for name in integrators)
        + " | kinematic-snake (m/s) | "
        + " | ".join(f"difference, {name}" for name in integrators)
        + " |"
    )
    lines = [header, "|" + "---|" * (4 + 2 * len(integrators))]
    for row in rows:
        ks = row["kinematic_snake"]
        runs = [row["runs"].get(name) for name in integrators]
        lines.append(
            f"| {row['N']} | {row['L']:.5f} | {row['k_lateral']:.0f} | "
            + " | ".join(_speed_cell(run) for run in runs)
            + f" | {ks:.4f} | "
            + " | ".join(_diff_cell(run, ks) for run in runs)
            + " |"
        )
    refused = {name: run["skipped"] for row in rows for name, run in row["runs"].items() if run and "skipped" in run}
    for name, reason in refused.items():
        lines.append(f"\n{name} integrator refused the config: {reason}")
    return "\n".join(lines)


def parse_integrators(text: str) -> list[str]:
    """``"fast,reference"`` -> ``["fast", "reference"]``, checked against :data:`INTEGRATORS`."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in INTEGRATORS]
    if unknown or not names:
        bad = f" (not {unknown[0]!r})" if unknown else ""
        raise argparse.ArgumentTypeError(f"{text!r}: a comma-separated list of {', '.join(INTEGRATORS)}{bad}")
    return names


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 40, 80], help="node counts N (default 20 40 80)")
    parser.add_argument(
        "--integrators",
        type=parse_integrators,
        default=list(INTEGRATORS),
        help="comma-separated wormsim integrators to run at every N (default fast,reference); one that refuses the "
        "config is skipped with its reason",
    )
    parser.add_argument("--stiffness", choices=["bending", "joint"], default="bending")
    parser.add_argument("--k-factor", type=float, default=1.0, help="multiply every joint's k and b")
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="TABLE.KEY=VALUE",
        help="a further wormsim config override for every run (repeatable), e.g. run.t_settle=30",
    )
    parser.add_argument("--ks-json", type=Path, default=HERE / "kinematic_snake_speeds.json")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows as JSON here")
    args = parser.parse_args(argv)
    if any(n < 3 for n in args.nodes):
        parser.error("--nodes: every N must be at least 3")
    extra: dict[str, Any] = {}
    for item in args.sets:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--set {item!r}: expected TABLE.KEY=VALUE")
        try:
            extra[key.strip()] = json.loads(value)
        except ValueError:
            extra[key.strip()] = value

    try:
        ks_data = json.loads(args.ks_json.read_text())
    except (OSError, ValueError) as exc:
        print(f"compare.py: cannot read {args.ks_json} ({exc}); run run_kinematic_snake.py first", file=sys.stderr)
        return 2

    wormsim, simulate_metrics = load_wormsim()
    rows: list[dict[str, Any]] = []
    for n in args.nodes:
        overrides = {**snake_overrides(n, args.stiffness, args.k_factor), **extra}
        params = make_params(wormsim, overrides)
        body = ks_data["bodies"].get(str(n))
        ks_speed = body["result"]["mean_ground_speed_m_s"] if body else ks_data["speed_m_s"]
        runs: dict[str, dict[str, Any]] = {}
        for name in args.integrators:
            runs[name] = run_one(simulate_metrics, params.updated({"solver.integrator": name}))
            print(f"N = {n}, {name}: {_status(runs[name])}", file=sys.stderr, flush=True)
        rows.append(
            {
                "N": n,
                "L": overrides["body.L"],
                "k_lateral": overrides["joints.k_lateral"],
                "overrides": overrides,
                "runs": runs,
                "kinematic_snake": ks_speed,
            }
        )
        if args.json is not None:  # after every N: a long study keeps what it has
            args.json.write_text(json.dumps(rows, indent=2, default=str) + "\n")

    print(markdown_table(rows, args.integrators))
    print(
        f"\nkinematic-snake {ks_data['versions']['kinematic-snake']}: |net COM (x, y) displacement| / time over "
        f"[{ks_data['window_s'][0]:g}, {ks_data['window_s'][1]:g}] s from its impulsive start; wormsim: "
        f"mean_ground_speed over its mean-speed window; joint stiffness scaling: {args.stiffness}"
        + (f" x {args.k_factor:g}" if args.k_factor != 1.0 else "")
        + (f"; overrides {', '.join(args.sets)}" if args.sets else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
