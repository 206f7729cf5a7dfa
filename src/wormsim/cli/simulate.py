"""``wormsim simulate``: one run, its metrics, optionally saved and animated."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from wormsim.choices import FRICTION_MODELS, INTEGRATORS
from wormsim.cli._common import (
    add_config_options,
    add_force_option,
    check_lookup,
    check_new_file,
    check_output,
    compile_first,
    config_overrides,
    path_exists,
)
from wormsim.errors import ConfigError
from wormsim.units import metric_units

RUN_FILES = ("result.nc", "config.toml")
"""What ``--out DIR`` writes (``wormsim.result.RESULT_FILE``, ``CONFIG_FILE``; not imported: that pulls xarray)."""


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` command to the subcommand parsers ``sub``."""
    sim = sub.add_parser(
        "simulate",
        help="run one simulation (default: the paper's Table 1 worm)",
        description="Run one simulation and print its metrics. With no arguments: the reference scenario "
        "(Table 1 of Juhasz & Zelei, completed by the defaults in the README).",
    )
    add_config_options(sim)
    sim.add_argument("--t-end", metavar="S", type=float, help="simulated time in seconds (run.t_end)")
    sim.add_argument(
        "--t-settle",
        metavar="S",
        type=float,
        help="seconds before the mean-speed window (run.t_settle; default 10 s for --t-end >= 30, else a third of it)",
    )
    sim.add_argument("--friction", choices=FRICTION_MODELS, help="friction model (ground.friction)")
    sim.add_argument("--integrator", choices=INTEGRATORS, help="time integrator (solver.integrator)")
    sim.add_argument("--dt", metavar="S", type=float, help="step of the fast integrator (solver.dt)")
    sim.add_argument("--out", metavar="DIR", type=Path, help="save result.nc (xarray/NetCDF) and config.toml here")
    sim.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    sim.add_argument(
        "--quiet",
        action="store_true",
        help="no progress report (a long run shows one on a terminal, the reference integrator's everywhere)",
    )
    sim.add_argument(
        "--animate",
        metavar="FILE",
        type=Path,
        help="also write an animation of the run (.gif, .mp4 or .html), as `wormsim animate` does",
    )
    add_force_option(sim, "a run already in --out (its result.nc, config.toml) and an existing --animate file")
    sim.set_defaults(handler=cmd_simulate)


def _format_metrics(metrics: dict[str, object]) -> str:
    rows = [
        (
            "mean speed",
            f"{metrics['mean_speed']:.6g} m/s  (window {metrics['window_start']:.4g}-{metrics['window_end']:.4g} s)",
        ),
        ("distance", f"{metrics['distance']:.6g} m"),
    ]
    if metrics.get("mean_lateral_speed"):  # a spatial run that moved sideways
        rows += [
            ("mean ground speed", f"{metrics['mean_ground_speed']:.6g} m/s  (centre of mass in the ground plane)"),
            ("mean lateral speed", f"{metrics['mean_lateral_speed']:.6g} m/s  (along y)"),
        ]
    rows += [
        (
            "max rod angle",
            f"{math.degrees(metrics['max_rod_angle']):.4g} deg from +x"
            + ("  (above 90 deg: the body folds over or tumbles)" if metrics["max_rod_angle"] > math.pi / 2 else ""),
        ),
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
        (
            "actuator demands",
            f"peak torque {metrics['peak_joint_torque']:.4g} N m, RMS {metrics['rms_joint_torque']:.4g} N m, "
            f"peak power {metrics['peak_joint_power']:.4g} W, positive work {metrics['joint_positive_work']:.4g} J"
            "  (the largest joint's)",
        ),
        ("final kinetic energy", f"{metrics['final_kinetic_energy']:.4g} J"),
        ("contact switches", f"{metrics['contact_switches']}"),
        ("stick / slip events", f"{metrics['stick_events']} / {metrics['slip_events']}"),
        (
            "friction, integrator",
            f"{metrics['friction']}, {metrics['integrator']}"
            + (f" (dt = {metrics['dt']:.3g} s, {_error_estimate(metrics)})" if metrics["integrator"] == "fast" else ""),
        ),
        ("steps, rhs calls / solves", f"{metrics['n_steps']}, {metrics['n_rhs']}"),
        (
            "wall time",
            f"{metrics['wall_time_s']:.3g} s"
            + (f"  (loading the compiled code: {metrics['load_time_s']:.3g} s more)" if metrics["load_time_s"] else ""),
        ),
    ]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)


def _error_estimate(metrics: dict[str, object]) -> str:
    estimate = metrics["speed_error_estimate"]
    if not isinstance(estimate, (int, float)) or not math.isfinite(estimate):
        return "speed error estimate not checked"
    return f"speed error estimate {estimate:.2g} m/s"


def check_run_dir(out: Path, force: bool) -> None:
    """Refuse ``--out DIR`` that cannot be written, or that holds a run, unless ``force``."""
    check_output("--out", out, directory=True)
    held = [name for name in RUN_FILES if path_exists("--out", out / name)]
    if held and not force:
        raise ConfigError(f"--out {str(out)!r} already holds a run ({', '.join(held)}); use --force to replace it")


def _json_safe(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def cmd_simulate(args: argparse.Namespace) -> int:
    from wormsim.config import load_config
    from wormsim.simulate import check_run_memory, check_series_memory, check_supported, simulate, simulate_metrics

    overrides = config_overrides(args)
    if args.t_end is not None:
        overrides.append(f"run.t_end={args.t_end!r}")
    if args.t_settle is not None:
        overrides.append(f"run.t_settle={args.t_settle!r}")
    if args.friction is not None:
        overrides.append(f"ground.friction={args.friction}")
    if args.integrator is not None:
        overrides.append(f"solver.integrator={args.integrator}")
    if args.dt is not None:
        overrides.append(f"solver.dt={args.dt!r}")
    params = load_config(args.config, overrides)
    if args.out is not None:  # every output is checked before the run
        check_run_dir(args.out, args.force)
    if args.animate is not None:
        from wormsim.viz.animation import check_animation_path

        check_lookup("--animate", args.animate)  # a name too long: before the format check looks it up
        check_animation_path(args.animate)  # a bad name fails before the run
        check_new_file("--animate", args.animate, args.force)
    series = args.out is not None or args.animate is not None
    check_supported(params)  # before compiling or running anything
    check_run_memory(params)
    if series:
        check_series_memory(params)
    if not args.json:
        print(
            f"simulating {params.run.t_end:g} s of a {params.body.N}-node worm "
            f"({params.ground.friction} friction, {params.solver.integrator} integrator) ...",
            file=sys.stderr,
        )
    integrator = params.solver.integrator
    compiled = compile_first(params, series, quiet=args.json)  # the first run of this path: say so, apart
    # progress: the reference integrator's (lines in a log), a long fast run's on a terminal only
    progress = not (args.json or args.quiet) and (integrator == "reference" or sys.stderr.isatty())
    if not series:  # metrics only: no time series is made
        metrics = simulate_metrics(params, progress=progress).to_dict()
        result = None
    else:
        result = simulate(params, progress=progress)
        metrics = result.metrics.to_dict()
    metrics["load_time_s"] += compiled  # the compile before the run is its loading too
    if args.out is not None:
        nc, toml = result.save(args.out)
        metrics["output"] = str(args.out)
        if not args.json:
            print(f"saved {nc} and {toml}", file=sys.stderr)
    if args.animate is not None:
        from wormsim.viz.animation import animate

        animate(result.to_xarray(), args.animate)
        metrics["animation"] = str(args.animate)
        if not args.json:
            print(f"saved {args.animate}", file=sys.stderr)
    if args.json:
        record = {k: _json_safe(v) for k, v in metrics.items()}
        record["units"] = metric_units(metrics)
        print(json.dumps(record))
    else:
        print(_format_metrics(metrics))
    return 0
