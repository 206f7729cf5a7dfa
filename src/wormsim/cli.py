"""Command-line interface: ``wormsim simulate``."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from wormsim import __version__
from wormsim.config import load_config
from wormsim.errors import ConfigError, SimulationError
from wormsim.params import FRICTION_MODELS, INTEGRATORS

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="wormsim", description="Simulate worm-like locomotion of lumped-mass chains.")
    parser.add_argument("--version", action="version", version=f"wormsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sim = sub.add_parser(
        "simulate",
        help="run one simulation (default: the paper's Table 1 worm)",
        description="Run one simulation and print its metrics. With no arguments: the reference scenario "
        "(Table 1 of Juhasz & Zelei, completed by the defaults in the README).",
    )
    sim.add_argument("--config", metavar="FILE", type=Path, help="TOML config; missing keys take the defaults")
    sim.add_argument(
        "--set",
        metavar="TABLE.KEY=VALUE",
        action="append",
        default=[],
        dest="overrides",
        help="override one config value (repeatable), e.g. --set drive.A=1.0",
    )
    sim.add_argument("--t-end", metavar="S", type=float, help="simulated time in seconds (run.t_end)")
    sim.add_argument("--friction", choices=FRICTION_MODELS, help="friction model (ground.friction)")
    sim.add_argument("--integrator", choices=INTEGRATORS, help="time integrator (solver.integrator)")
    sim.add_argument("--dt", metavar="S", type=float, help="step of the fast integrator (solver.dt)")
    sim.add_argument("--out", metavar="DIR", type=Path, help="save result.nc (xarray/NetCDF) and config.toml here")
    sim.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    return parser


def _format_metrics(metrics: dict[str, object]) -> str:
    rows = [
        (
            "mean speed",
            f"{metrics['mean_speed']:.6g} m/s  (window {metrics['window_start']:.4g}-{metrics['window_end']:.4g} s)",
        ),
        ("distance", f"{metrics['distance']:.6g} m"),
        (
            "max constraint error",
            f"{metrics['max_constraint_error']:.3g} (relative rod length), "
            f"{metrics['max_constraint_rate_error']:.3g} m/s (rate)",
        ),
        (
            "actuator work",
            f"{metrics['actuator_work']:.6g} J  (positive part {metrics['actuator_positive_work']:.6g} J)",
        ),
        ("cost of transport", f"{metrics['cost_of_transport']:.6g}"),
        ("final kinetic energy", f"{metrics['final_kinetic_energy']:.4g} J"),
        ("contact switches", f"{metrics['contact_switches']}"),
        ("stick / slip events", f"{metrics['stick_events']} / {metrics['slip_events']}"),
        (
            "friction, integrator",
            f"{metrics['friction']}, {metrics['integrator']}"
            + (
                f" (dt = {metrics['dt']:.3g} s, speed error estimate {metrics['speed_error_estimate']:.2g} m/s)"
                if metrics["integrator"] == "fast"
                else ""
            ),
        ),
        ("steps, rhs calls / solves", f"{metrics['n_steps']}, {metrics['n_rhs']}"),
        ("wall time", f"{metrics['wall_time_s']:.3g} s"),
    ]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)


def _json_safe(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def cmd_simulate(args: argparse.Namespace) -> int:
    from wormsim.simulate import simulate  # imported late: keeps --help fast

    overrides = list(args.overrides)
    if args.t_end is not None:
        overrides.append(f"run.t_end={args.t_end!r}")
    if args.friction is not None:
        overrides.append(f"ground.friction={args.friction}")
    if args.integrator is not None:
        overrides.append(f"solver.integrator={args.integrator}")
    if args.dt is not None:
        overrides.append(f"solver.dt={args.dt!r}")
    params = load_config(args.config, overrides)
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise ConfigError(f"--out {str(args.out)!r} exists and is not a directory")
    if not args.json:
        print(
            f"simulating {params.run.t_end:g} s of a {params.body.N}-node worm "
            f"({params.ground.friction} friction, {params.solver.integrator} integrator) ...",
            file=sys.stderr,
        )
    result = simulate(params)
    metrics = result.metrics.to_dict()
    if args.out is not None:
        nc, toml = result.save(args.out)
        metrics["output"] = str(args.out)
        if not args.json:
            print(f"saved {nc} and {toml}", file=sys.stderr)
    if args.json:
        print(json.dumps({k: _json_safe(v) for k, v in metrics.items()}))
    else:
        print(_format_metrics(metrics))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "simulate":
            return cmd_simulate(args)
    except ConfigError as exc:
        print(f"wormsim: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SimulationError as exc:
        print(f"wormsim: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    parser.error(f"unknown command {args.command}")
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
