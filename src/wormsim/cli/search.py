"""``wormsim scan`` and ``wormsim optimize``: the gait search of the paper's section 4, at scale."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from wormsim.cli._common import add_config_options, check_output, compile_first, config_overrides, path_exists
from wormsim.errors import ConfigError

if TYPE_CHECKING:
    from wormsim.params import Params


def _add_executor_options(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", metavar="N", type=int, help="local worker processes (default: one per core; 1: this process)"
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler, e.g. tcp://host:8786"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress report")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``scan``, ``optimize`` and ``pareto`` to the subcommand parsers ``sub``."""
    _register_scan(sub)
    _register_optimize(sub)
    _register_pareto(sub)


def _register_scan(sub: argparse._SubParsersAction) -> None:
    """Add ``scan``: a full-factorial grid into a resumable Zarr store."""
    scan = sub.add_parser(
        "scan",
        help="simulate a full-factorial grid of config values into a resumable Zarr store",
        description="Simulate every point of a grid over config keys with the fast integrator and store the "
        "metrics in a Zarr store (an xarray Dataset with one dimension per key). Results are saved as they come; "
        "the same command again resumes a killed scan and computes only the missing points.",
    )
    add_config_options(scan)
    scan.add_argument(
        "--grid",
        metavar="KEY=SPEC",
        action="append",
        required=True,
        help="a scanned key (repeatable): KEY=LO:HI:N (N linear steps), KEY=log:LO:HI:N or KEY=V1,V2,...",
    )
    scan.add_argument("--out", metavar="STORE", type=Path, required=True, help="the Zarr store, e.g. scan.zarr")
    scan.add_argument(
        "--chunk-size", metavar="POINTS", type=int, help="points per task and per store chunk (new stores only)"
    )
    scan.add_argument(
        "--force",
        action="store_true",
        help="if --out holds the store of a different scan (another grid or config), delete it and start this one; "
        "the store of the same scan is resumed as always, and a path that is not a wormsim scan store is never "
        "deleted",
    )
    _add_executor_options(scan)
    scan.set_defaults(handler=cmd_scan)


def _register_optimize(sub: argparse._SubParsersAction) -> None:
    """Add ``optimize``: bounded Nelder-Mead or CMA-ES over config values."""
    opt = sub.add_parser(
        "optimize",
        help="search for the fastest (or cheapest) gait with bounded Nelder-Mead or CMA-ES",
        description="Optimise config values with the fast integrator. Every evaluation is appended to "
        "DIR/evaluations.jsonl as it finishes; --resume continues a killed run from it. The best config so far "
        "is kept in DIR/best.toml, which `wormsim simulate --config` reads.",
    )
    add_config_options(opt)
    opt.add_argument("--method", choices=("nelder-mead", "cma"), default="nelder-mead", help="the optimiser")
    opt.add_argument(
        "--vary",
        metavar="KEY,KEY,...",
        default=None,
        help="the config keys to optimise (default: the paper's five, k, b, A, omega, theta; under "
        "drive.law = 'torque' drive.torque in place of drive.A, which then needs --bounds)",
    )
    opt.add_argument(
        "--bounds",
        metavar="KEY=LO:HI",
        action="append",
        default=[],
        help="bounds of a varied key (repeatable); the paper's five default to the validated gait ranges",
    )
    opt.add_argument(
        "--start",
        metavar="FILE|table1|SCAN.zarr",
        default=None,
        help="start point: the varied keys' values in a TOML config, Table 1, or a scan's fastest point within "
        "--max-rod-angle (default: the --config values)",
    )
    opt.add_argument(
        "--objective",
        choices=("mean_speed", "mean_ground_speed", "cost_of_transport"),
        default="mean_speed",
        help="maximise mean_speed (along x, the default) or mean_ground_speed (in the ground plane: snakes, "
        "sidewinders), or minimise cost_of_transport",
    )
    opt.add_argument("--max-evals", metavar="N", type=int, default=200, help="budget of simulations (default 200)")
    opt.add_argument("--seed", metavar="S", type=int, default=1, help="random seed of CMA-ES (default 1)")
    opt.add_argument("--popsize", metavar="N", type=int, help="CMA-ES population (default: cma's 4 + 3 ln n)")
    opt.add_argument(
        "--max-rod-angle",
        metavar="DEG",
        type=float,
        default=90.0,
        help="feasibility: gaits whose rods turn further than this from +x fail (default 90: the body must not "
        "fold back or tumble; 180 turns it off)",
    )
    opt.add_argument(
        "--constraint",
        metavar="METRIC<=VALUE",
        action="append",
        default=[],
        help="a bound the result must meet (repeatable; <= or >=, any metric of the JSON, e.g. "
        "peak_joint_torque<=40, rms_joint_torque<=15, max_rod_angle<=1.57); gaits that break one rank behind every "
        "gait that meets them all, by how far they are from them, and the log records each evaluation's distance",
    )
    opt.add_argument("--out", metavar="DIR", type=Path, required=True, help="directory for the log and the result")
    again = opt.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue the optimisation logged in --out")
    again.add_argument(
        "--force",
        action="store_true",
        help="if --out holds an optimisation (this one or another), delete its files (optimize.json, "
        "evaluations.jsonl, best.toml, summary.json) and start afresh; a directory holding other files is refused",
    )
    _add_executor_options(opt)
    opt.set_defaults(handler=cmd_optimize)


def _register_pareto(sub: argparse._SubParsersAction) -> None:
    """Add ``pareto``: the trade-off front of two or more objectives by NSGA-II."""
    par = sub.add_parser(
        "pareto",
        help="the trade-off front of two or more objectives (speed against cost, torque, ...) by NSGA-II",
        description="Search the non-dominated set of two or more objectives with NSGA-II (pymoo) and the fast "
        "integrator: speeds are maximised, costs minimised. Every evaluation is appended to DIR/evaluations.jsonl "
        "as it finishes (--resume continues a killed run from it); after each generation the front so far is "
        "written to DIR/front.csv with a complete config per point in DIR/points/. `wormsim plot DIR` draws it.",
    )
    add_config_options(par)
    par.add_argument(
        "--objectives",
        metavar="METRIC,METRIC,...",
        required=True,
        help="two or more of: mean_speed, mean_ground_speed, distance (maximised); cost_of_transport, "
        "actuator_work, actuator_positive_work, peak_joint_torque, rms_joint_torque, peak_joint_power, "
        "joint_positive_work, max_rod_angle (minimised)",
    )
    par.add_argument(
        "--vary", metavar="KEY,KEY,...", default=None, help="the config keys searched (default: the paper's five)"
    )
    par.add_argument("--bounds", metavar="KEY=LO:HI", action="append", default=[], help="bounds of a varied key")
    par.add_argument(
        "--constraint",
        metavar="METRIC<=VALUE",
        action="append",
        default=[],
        help="a bound every front point must meet (repeatable; <= or >=), as for optimize",
    )
    par.add_argument(
        "--max-rod-angle", metavar="DEG", type=float, default=90.0, help="rods within this of +x (default 90)"
    )
    par.add_argument(
        "--start",
        metavar="FILE|table1|SCAN.zarr",
        default=None,
        help="a gait the first generation holds (e.g. an optimisation's best.toml), the others at random "
        "(default: all at random)",
    )
    par.add_argument("--max-evals", metavar="N", type=int, default=400, help="budget of simulations (default 400)")
    par.add_argument("--popsize", metavar="N", type=int, default=20, help="points per generation (even, default 20)")
    par.add_argument("--seed", metavar="S", type=int, default=1, help="random seed of NSGA-II (default 1)")
    par.add_argument("--out", metavar="DIR", type=Path, required=True, help="directory for the log and the front")
    par.add_argument("--resume", action="store_true", help="continue the Pareto search logged in --out")
    _add_executor_options(par)
    par.set_defaults(handler=cmd_pareto)


def _finite(value: object) -> object:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def cmd_scan(args: argparse.Namespace) -> int:
    """Run (or resume) a scan and print where its best point is."""
    from wormsim.config import load_config  # imported late: keeps --help fast
    from wormsim.search import Grid, make_executor, open_scan, parse_axis, run_scan
    from wormsim.search._store import holds_other_scan

    base = load_config(args.config, config_overrides(args))
    grid = Grid([parse_axis(spec) for spec in args.grid], base)
    _check_read_keys(base, list(grid.keys), "--grid")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise ConfigError(f"--chunk-size {args.chunk_size}: must be >= 1")
    check_output("--out", args.out, directory=True, what="cannot create the store there")
    replace = args.force and holds_other_scan(args.out, Grid(grid.axes, base.updated({"solver.integrator": "fast"})))
    if replace:
        Grid(grid.axes, base.updated({"solver.integrator": "fast"})).check()  # every point valid before deleting
    if not args.quiet and not args.json:
        print(f"scan of {grid.size} points over {', '.join(grid.keys)} into {args.out}", file=sys.stderr)
    if args.scheduler is None:  # local workers: they load what this process compiles
        compile_first(base.updated({"solver.integrator": "fast"}), quiet=args.quiet or args.json)
    with make_executor(args.workers, args.scheduler) as executor:  # an unreachable scheduler: before deleting
        if replace:
            import shutil

            if not args.quiet and not args.json:
                print(f"--force: deleting the store of another scan at {args.out}", file=sys.stderr)
            shutil.rmtree(args.out)
        report = run_scan(grid, args.out, executor=executor, chunk_points=args.chunk_size, progress=not args.quiet)
    ds = open_scan(report.path)
    summary: dict[str, object] = {
        "store": str(report.path),
        "points": report.total,
        "done_before": report.done_before,
        "computed": report.computed,
        "not_ok": report.not_ok,
        "wall_time_s": report.wall_time_s,
    }
    for label, limit in (("best", None), ("best_unfolded", math.pi / 2)):
        found = _best_point(ds, limit)
        if found is not None:
            summary[f"{label}_mean_speed"], summary[f"{label}_point"] = found
    if args.json:
        print(json.dumps({k: _finite(v) for k, v in summary.items()}))
        return 0
    print(f"points            {report.total} ({report.done_before} done before, {report.computed} computed now)")
    print(f"not ok            {report.not_ok}")
    for label, name in (("best", "best mean speed"), ("best_unfolded", "  rods <= 90 deg")):
        if f"{label}_point" in summary:
            point = summary[f"{label}_point"]
            where = ", ".join(f"{k} = {v:.6g}" for k, v in point.items())  # type: ignore[union-attr]
            print(f"{name:<18}{summary[f'{label}_mean_speed']:.6g} m/s at {where}")
    print(f"wall time         {report.wall_time_s:.3g} s")
    return 0


def _best_point(ds: object, max_rod_angle: float | None) -> tuple[float, dict[str, float]] | None:
    """Mean speed and coordinates of a scan's fastest ok point (with rods within ``max_rod_angle``)."""
    speed = ds["mean_speed"].load()  # type: ignore[index]
    if max_rod_angle is not None and "max_rod_angle" in ds:  # type: ignore[operator]
        speed = speed.where(ds["max_rod_angle"].load() <= max_rod_angle)  # type: ignore[index]
    if not bool(speed.notnull().any()):
        return None
    best = speed.argmax(...)
    return float(speed.isel(best)), {key: ds[key][int(i)].item() for key, i in best.items()}  # type: ignore[index]


def _start_values(start: str | None, keys: list[str], max_rod_angle: float | None) -> dict[str, float] | None:
    """The start point of ``--start``: None (the config's values), table1, a TOML config or a scan store."""
    from wormsim.params import Params, key_value

    if start is None:
        return None
    if start == "table1":
        return {k: float(key_value(Params(), k)) for k in keys}
    path = Path(start)
    if path.is_dir():
        import tomllib

        from wormsim.search import open_scan

        ds = open_scan(path)
        found = _best_point(ds, max_rod_angle)
        if found is None:
            raise ConfigError(f"--start {start!r}: the scan has no successful (and feasible) point")
        point = found[1]
        scan_base = Params.from_dict(tomllib.loads(ds.attrs["base_config"]))
        values = scan_base.updated(point)
        return {k: float(key_value(values, k)) for k in keys}
    from wormsim.config import load_config

    params = load_config(path)
    return {k: float(key_value(params, k)) for k in keys}


def _check_real_keys(keys: list[str]) -> None:
    """``--vary`` takes real-valued keys only (said here in words: ``body.N takes an integer value``)."""
    from wormsim.params import key_kind
    from wormsim.search._grid import kind_words

    for key in keys:
        if key and (kind := key_kind(key)) != "float":
            raise ConfigError(f"--vary: {key} takes {kind_words(kind)} value; only real-valued keys can be optimised")


PAPER_KEYS = ("joints.k", "joints.b", "drive.A", "drive.omega", "drive.theta")
"""The paper's five gait parameters: what ``optimize`` varies by default."""


def _check_read_keys(params: Params, keys: list[str], flag: str) -> None:
    """Every key searched over must be one the run reads: under the torque law a wave's ``A`` and ``c`` are not."""
    for key in keys:
        table, _, name = key.partition(".")
        law = {"drive": params.drive.law, "drive_lateral": params.lateral_law}.get(table)
        if law == "torque" and name in ("A", "c"):
            wave = f"{table}.torque" if name == "A" else f"{table}.torque_offset"
            raise ConfigError(f"{flag}: {key} is not read under {table}.law = 'torque'; its wave is {wave}")


def _varied_keys(vary: str | None, base: Params) -> list[str]:
    """``--vary``'s keys (default: the paper's five, ``drive.torque`` for ``drive.A`` under the torque law), each
    real-valued and read by the run."""
    vary = vary or ",".join(PAPER_KEYS).replace("drive.A", "drive.torque" if base.drive.law == "torque" else "drive.A")
    keys = [k.strip() for k in vary.split(",")]
    _check_real_keys(keys)
    _check_read_keys(base, keys, "--vary")
    return keys


def _optimisation_files(out: Path) -> list[Path]:
    """The files of an optimisation in ``out`` that ``--force`` deletes; refuses a directory with others too."""
    from wormsim.search._optimize import BEST_NAME, LOG_NAME, SPEC_NAME, SUMMARY_NAME

    if not path_exists("--out", out / SPEC_NAME, file=True):
        return []
    names = (SPEC_NAME, LOG_NAME, BEST_NAME, SUMMARY_NAME)
    others = sorted(p.name for p in out.iterdir() if p.name not in names)
    if others:
        raise ConfigError(
            f"--out {str(out)!r} holds other files than an optimisation's ({', '.join(others[:3])}"
            f"{', ...' if len(others) > 3 else ''}); --force replaces only an optimisation, choose another --out"
        )
    return [out / name for name in names if path_exists("--out", out / name)]


def cmd_optimize(args: argparse.Namespace) -> int:
    """Run (or resume) an optimisation and print its best point."""
    from wormsim.config import load_config
    from wormsim.search import make_executor, make_problem, parse_bounds, run_optimization
    from wormsim.search._constraints import parse_constraints

    base = load_config(args.config, config_overrides(args)).updated({"solver.integrator": "fast"})
    check_output("--out", args.out, directory=True)
    if args.max_evals < 1:
        raise ConfigError(f"--max-evals {args.max_evals}: must be >= 1")
    keys = _varied_keys(args.vary, base)
    if not args.resume and not args.force and path_exists("--out", args.out / "optimize.json", file=True):
        raise ConfigError(
            f"--out {str(args.out)!r} already holds an optimisation; add --resume to continue it, "
            "--force to start afresh, or choose another --out"
        )
    max_rod_angle = None if args.max_rod_angle == 180.0 else math.radians(args.max_rod_angle)
    problem = make_problem(
        base,
        keys,
        bounds=parse_bounds(args.bounds),
        start=_start_values(args.start, keys, max_rod_angle),
        objective=args.objective,
        method=args.method,
        seed=args.seed,
        popsize=args.popsize,
        max_rod_angle=max_rod_angle,
        constraints=parse_constraints(args.constraint),
    )
    workers = args.workers
    if workers is None and args.scheduler is None:
        workers = 1 if args.method == "nelder-mead" else None  # Nelder-Mead asks for one point at a time
    if not args.quiet and not args.json:
        print(
            f"optimize {args.objective} over {', '.join(problem.keys)} with {args.method}, "
            f"at most {args.max_evals} evaluations, rods within {args.max_rod_angle:g} deg of +x"
            + "".join(f", {c.text}" for c in problem.constraints)
            + f", log in {args.out}",
            file=sys.stderr,
        )
    old_files = _optimisation_files(args.out) if args.force else []
    if args.scheduler is None:  # local workers: they load what this process compiles
        compile_first(base, quiet=args.quiet or args.json)
    with make_executor(workers, args.scheduler) as executor:
        for path in old_files:  # after every check, before the first evaluation
            path.unlink()
        report = run_optimization(
            problem, args.out, max_evals=args.max_evals, resume=args.resume, executor=executor, progress=not args.quiet
        )
    summary = {"out": str(args.out), **report.to_dict()}
    if args.json:
        print(json.dumps({k: _finite(v) for k, v in summary.items()}))
        return 0 if report.best_params is not None else 1
    unit = "m/s" if args.objective.endswith("speed") else ""
    print(f"evaluations       {report.evaluations} ({report.computed} computed now)")
    print(f"outcome           {report.message}")
    if report.best_params is not None:
        where = ", ".join(f"{k} = {v:.6g}" for k, v in report.best_params.items())
        print(f"best {args.objective:<13}{report.best_objective:.6g} {unit} at evaluation {report.best_eval}")
        print(f"best point        {where}")
        for text, entry in (report.best_constraints or {}).items():
            print(f"constraint        {text}: {entry['value']:.6g} at the best point")
        print(f"best config       {args.out / 'best.toml'}")
    elif report.closest is not None:
        closest = report.closest
        print("no evaluation met every constraint; the closest:")
        print(f"  evaluation      {closest['eval']}, relative violation {closest['violation']:.3g}")
        for text, entry in closest["constraints"].items():
            value, off = entry["value"], entry["violation"]
            print(f"  {text:<16}" + ("no value" if value is None else f"{value:.6g} (off by {off:.3g})"))
    else:
        print("no evaluation succeeded")
    print(f"wall time         {report.wall_time_s:.3g} s")
    return 0 if report.best_params is not None else 1


def cmd_pareto(args: argparse.Namespace) -> int:
    """Run (or resume) a Pareto search and print its front's extremes."""
    from wormsim.config import load_config
    from wormsim.search import make_executor, parse_bounds
    from wormsim.search._pareto import make_pareto_problem, parse_objectives, run_pareto
    from wormsim.viz import require

    base = load_config(args.config, config_overrides(args)).updated({"solver.integrator": "fast"})
    check_output("--out", args.out, directory=True)
    objectives = parse_objectives(args.objectives)
    if args.max_evals < 1:
        raise ConfigError(f"--max-evals {args.max_evals}: must be >= 1")
    keys = _varied_keys(args.vary, base)
    if not 0.0 < args.max_rod_angle <= 180.0:
        raise ConfigError(f"--max-rod-angle {args.max_rod_angle:g}: must be in (0, 180] degrees")
    max_rod_angle = None if args.max_rod_angle == 180.0 else math.radians(args.max_rod_angle)
    problem = make_pareto_problem(
        base,
        keys,
        objectives,
        bounds=parse_bounds(args.bounds),
        constraints=args.constraint,
        max_rod_angle=max_rod_angle,
        seed=args.seed,
        popsize=args.popsize,
        start=_start_values(args.start, keys, max_rod_angle),
    )
    if args.max_evals < problem.popsize:
        raise ConfigError(f"--max-evals {args.max_evals}: must be at least one generation (--popsize {args.popsize})")
    require("pymoo", "Pareto searches", extra="pareto")
    if not args.resume and path_exists("--out", args.out / "pareto.json", file=True):
        raise ConfigError(
            f"--out {str(args.out)!r} already holds a Pareto search; add --resume to continue it or choose another "
            "--out"
        )
    if not args.quiet and not args.json:
        print(
            f"pareto {', '.join(objectives)} over {', '.join(problem.keys)} with NSGA-II "
            f"({args.popsize} a generation), at most {args.max_evals} evaluations, "
            f"rods within {args.max_rod_angle:g} deg of +x"
            + "".join(f", {c.text}" for c in problem.constraints)
            + f", log in {args.out}",
            file=sys.stderr,
        )
    if args.scheduler is None:  # local workers: they load what this process compiles
        compile_first(base, quiet=args.quiet or args.json)
    with make_executor(args.workers, args.scheduler) as executor:
        report = run_pareto(
            problem, args.out, max_evals=args.max_evals, resume=args.resume, executor=executor, progress=not args.quiet
        )
    summary = {"out": str(args.out), **report.to_dict()}
    if args.json:
        print(json.dumps(summary))
        return 0 if report.front else 1
    print(f"evaluations       {report.evaluations} ({report.computed} computed now), {report.generations} generations")
    print(f"outcome           {report.message}")
    if not report.front:
        print("no evaluation met every constraint")
        return 1
    print(f"front             {len(report.front)} points in {args.out / 'front.csv'}, configs in {args.out / 'points'}")
    for name, point in report.extremes().items():
        values = ", ".join(f"{k} = {v:.4g}" for k, v in point["objectives"].items())
        where = ", ".join(f"{k} = {v:.4g}" for k, v in point["params"].items())
        print(f"best in {name}: {values} at {where} (evaluation {point['eval']})")
    print(f"wall time         {report.wall_time_s:.3g} s")
    return 0
