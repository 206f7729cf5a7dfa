"""``wormsim animate`` and ``wormsim plot``: animations and figures of runs, scans and optimisations.

Everything heavy (xarray readers, matplotlib) is imported inside the handlers, so ``wormsim --help``
and ``wormsim simulate`` neither pay for it nor need the ``plot`` extra.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from wormsim.cli._common import add_force_option, check_lookup, check_new_file, check_output, path_exists
from wormsim.errors import ConfigError

PLOT_FORMATS = ("png", "svg", "pdf")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the visualisation commands to the subcommand parsers ``sub``."""
    anim = sub.add_parser(
        "animate",
        help="animate a saved run (.gif, .mp4, .html, or a .png still)",
        description="Animate a run saved by `wormsim simulate --out RUN_DIR`: masses and rods over the ground, "
        "nodes coloured by contact state (air / slip / stick), ground forces as bars and arrows, time and "
        "distance travelled; the view follows the worm. The suffix of --out chooses the format: .gif (Pillow), "
        ".mp4 (H.264 by the ffmpeg of imageio-ffmpeg), .html (one self-contained page), .png (one frame at "
        "--t-start).",
    )
    anim.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="directory holding result.nc")
    anim.add_argument("--out", metavar="FILE", type=Path, required=True, help="worm.gif, worm.mp4, worm.html or .png")
    anim.add_argument("--fps", metavar="N", type=float, default=20.0, help="frames per second (default 20)")
    anim.add_argument(
        "--speed", metavar="X", type=float, default=1.0, help="simulated seconds per second shown (default 1)"
    )
    anim.add_argument("--t-start", metavar="S", type=float, help="first simulated time shown (default: start)")
    anim.add_argument("--t-end", metavar="S", type=float, help="last simulated time shown (default: end)")
    add_force_option(anim, "an existing --out file")
    anim.set_defaults(handler=cmd_animate)

    report = sub.add_parser(
        "report",
        help="one self-contained HTML page to build a prototype from: gait, speed, actuator demands, animation",
        description="Write a design report of a run saved by `wormsim simulate --out RUN_DIR`: the gait's "
        "parameters, its speed and cost of transport, each joint's actuator demands (peak and RMS torque, peak "
        "power, positive work) beside the servo's rating, each joint's torque against its rate with the servo's "
        "limit line, the energy balance and the animation, in one HTML file that fetches nothing.",
    )
    report.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="directory holding result.nc")
    report.add_argument("--out", metavar="FILE", type=Path, required=True, help="the page, e.g. design.html")
    report.add_argument("--title", default="wormsim design report", help="the page's title")
    add_force_option(report, "an existing --out file")
    report.set_defaults(handler=cmd_report)

    plot = sub.add_parser(
        "plot",
        help="figures of a run, a scan or an optimisation; --baumgarte for Fig. 6",
        description="Write figures into --out DIR. PATH decides which: a run directory (result.nc) gives the "
        "paper's Fig. 4 snapshots, centre of mass, joint angles, contact timeline, constraint error and energy "
        "balance; a scan store (Zarr) gives mean-speed maps over the scanned keys; an optimisation directory "
        "(evaluations.jsonl) gives the objective against evaluation number; a Pareto search (pareto.json) its "
        "front. --baumgarte adds the paper's Fig. 6.",
    )
    plot.add_argument("path", metavar="PATH", type=Path, nargs="?", help="run directory, scan store or optimisation")
    plot.add_argument("--out", metavar="DIR", type=Path, required=True, help="directory for the figures")
    plot.add_argument(
        "--baumgarte",
        action="store_true",
        help="also (or only) the paper's Fig. 6: a two-mass rod's constraint error with and without stabilisation",
    )
    plot.add_argument("--format", choices=PLOT_FORMATS, default="png", help="file format (default png)")
    plot.add_argument(
        "--max-rod-angle",
        metavar="DEG",
        type=float,
        help="scan maps: grey out gaits whose rods turn further than this from +x (90: folded or tumbling bodies)",
    )
    add_force_option(plot, "figures of the same names already in --out")
    plot.set_defaults(handler=cmd_plot)


def _figure_stems(kind: str, data: object) -> list[str]:
    """File stems of the figures ``wormsim plot`` writes for an input of ``kind``."""
    if kind == "run":
        from wormsim.viz.run_figures import run_figures

        return list(run_figures(data))  # type: ignore[arg-type]  # spatial runs add their top views
    if kind == "scan":
        from wormsim.viz.scan_figures import scan_keys

        count = len(scan_keys(data))  # type: ignore[arg-type]
        return {1: ["scan_line"], 2: ["scan_heatmap"]}.get(count, ["scan_slices", "scan_max"])
    if kind == "pareto":
        return ["pareto_front"]
    return ["optimisation"]


def _check_no_overwrite(out: Path, stems: list[str], fmt: str, force: bool) -> None:
    existing = [name for name in (f"{stem}.{fmt}" for stem in stems) if path_exists("--out", out / name)]
    if existing and not force:
        raise ConfigError(
            f"--out {str(out)!r} already holds {', '.join(existing)}; use --force to replace, or another --out"
        )


def cmd_animate(args: argparse.Namespace) -> int:
    from wormsim.viz.animation import animate, check_animation_path, frame_indices
    from wormsim.viz.data import open_run

    check_lookup("--out", args.out)  # a name too long: before the format check looks it up
    check_animation_path(args.out)  # the format first: --force would not help there
    check_new_file("--out", args.out, args.force)
    ds = open_run(args.run_dir)
    frame_indices(ds["time"].values, args.fps, args.speed, args.t_start, args.t_end)  # bad options: before writing
    count = animate(ds, args.out, fps=args.fps, speed=args.speed, t_start=args.t_start, t_end=args.t_end)
    print(f"saved {args.out} ({count} frame{'s' if count != 1 else ''})", file=sys.stderr)
    print(args.out)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from wormsim.viz import require

    check_lookup("--out", args.out)
    if args.out.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(f"--out {str(args.out)!r}: the report is an HTML page; give a name ending in .html")
    check_new_file("--out", args.out, args.force)
    require("matplotlib", "reports")
    from wormsim.viz.data import open_run
    from wormsim.viz.report import check_report_run, write_report

    ds = open_run(args.run_dir)
    check_report_run(ds)  # before anything is written
    write_report(ds, args.out, args.title)
    print(f"saved {args.out}", file=sys.stderr)
    print(args.out)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from wormsim.viz import require

    if args.path is None and not args.baumgarte:
        raise ConfigError("give a PATH (run directory, scan store or optimisation log), or --baumgarte")
    check_output("--out", args.out, directory=True)
    require("matplotlib", "plots")
    from wormsim.viz.data import classify, open_run, open_scan, read_optimisation_log

    job = None
    if args.path is not None:  # read (and so check) the input before anything is written
        kind = classify(args.path)
        if kind == "run":
            job = ("run", open_run(args.path))
        elif kind == "scan":
            job = ("scan", open_scan(args.path))
            if args.max_rod_angle is not None:
                from wormsim.viz.scan_figures import mask_folded

                if not 0.0 < args.max_rod_angle <= 180.0:
                    raise ConfigError(f"--max-rod-angle {args.max_rod_angle:g}: must be in (0, 180] degrees")
                job = ("scan", mask_folded(job[1], args.max_rod_angle))
        elif kind == "pareto":
            from wormsim.viz.data import read_pareto_log

            job = ("pareto", read_pareto_log(args.path))
        else:
            job = ("optimisation", read_optimisation_log(args.path))
    stems = [] if job is None else _figure_stems(*job)
    _check_no_overwrite(args.out, stems + (["baumgarte"] if args.baumgarte else []), args.format, args.force)
    paths: list[Path] = []
    if job is not None:
        kind, data = job
        if kind == "run":
            from wormsim.viz.run_figures import save_run_figures

            paths += save_run_figures(data, args.out, args.format)
        elif kind == "scan":
            from wormsim.viz.scan_figures import save_scan_figures

            paths += save_scan_figures(data, args.out, args.format)
        elif kind == "pareto":
            from wormsim.viz.scan_figures import save_pareto_figure

            paths += save_pareto_figure(data, args.out, args.format)
        else:
            from wormsim.viz.scan_figures import save_optimisation_figure

            paths += save_optimisation_figure(data, args.out, args.format)
    if args.baumgarte:
        from wormsim.viz.baumgarte import save_baumgarte_figure

        paths.append(save_baumgarte_figure(args.out, args.format)[0])
    for path in paths:
        print(path)
    return 0
