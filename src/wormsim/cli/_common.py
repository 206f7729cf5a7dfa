"""Pieces shared by the subcommands: the one-line-error parser, the config options, output checks."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from wormsim.errors import ConfigError

if TYPE_CHECKING:
    from wormsim.params import Params

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line with exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """``--config FILE`` and repeatable ``--set TABLE.KEY=VALUE``."""
    parser.add_argument("--config", metavar="FILE", type=Path, help="TOML config; missing keys take the defaults")
    parser.add_argument(
        "--set",
        metavar="TABLE.KEY=VALUE",
        action="append",
        default=[],
        dest="overrides",
        help="override one config value (repeatable), e.g. --set drive.A=1.0",
    )


def add_force_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--force``: replace ``what`` (an existing output) instead of refusing."""
    parser.add_argument("--force", action="store_true", help=f"replace {what} instead of refusing")


def config_overrides(args: argparse.Namespace) -> list[str]:
    """The ``--set`` overrides of ``args``, as a new list."""
    return list(args.overrides)


def check_output(option: str, path: Path, *, directory: bool, what: str | None = None) -> None:
    """Refuse an output location that cannot be created or written, before any work is done.

    Parameters
    ----------
    option : str
        The option that gave it, for the message, e.g. ``"--out"``.
    path : Path
        The output directory (``directory=True``) or file.
    what : str, optional
        What cannot be done there, put before the reason (e.g. ``"cannot create the store there"``).

    Raises
    ------
    ConfigError
        ``"--out '/proc/x': cannot write in '/proc' (...)"`` and the like; nothing is left on disk.
    """
    from wormsim.io import output_problem

    problem = output_problem(path, directory=directory)
    if problem is not None:
        raise ConfigError(f"{option} {str(path)!r}: {f'{what} ({problem})' if what else problem}")


def check_lookup(option: str, path: Path) -> None:
    """Refuse a path that cannot even be looked up (a name too long, say), before anything else touches it.

    For checks that call ``Path.exists()`` or ``Path.is_dir()`` before :func:`check_output` (the
    animation's format check): those raise :class:`OSError` on such a path.
    """
    from wormsim.io import lookup_problem

    problem = lookup_problem(Path(path))
    if problem is not None:
        raise ConfigError(f"{option} {str(path)!r}: {problem}")


def path_exists(option: str, path: Path, *, file: bool = False) -> bool:
    """``path.exists()`` (``path.is_file()`` with ``file``), but a path that cannot be looked up is a
    one-line :class:`ConfigError` (given as ``option``), not an :class:`OSError`."""
    try:
        return path.is_file() if file else path.exists()
    except OSError as exc:
        raise ConfigError(f"{option} {str(path)!r}: cannot look it up ({exc.strerror or exc})") from None


def check_new_file(option: str, path: Path, force: bool) -> None:
    """Refuse to replace the existing file ``path`` unless ``force``; and check it can be written."""
    check_output(option, path, directory=False)
    if path_exists(option, path) and not force:
        raise ConfigError(f"{option} {str(path)!r} exists; use --force to replace it")


def compile_first(params: Params, series: bool = False, quiet: bool = False) -> float:
    """Compile the path a run of ``params`` takes where it is not cached yet, saying so (unless ``quiet``) with an
    estimate, before the work starts: a run then keeps the compile out of its wall time, and a search's worker
    processes load the machine code from the cache instead of each compiling it.  Returns the seconds it took
    (0 where everything was cached)."""
    from wormsim.compilation import compile_notice, warm_up

    notice = compile_notice(params, series)
    if notice is None:
        return 0.0
    if not quiet:
        print(notice, file=sys.stderr)
    try:
        seconds = warm_up(params, series)
    except ConfigError:  # a body the tiny warm-up run cannot take (a command table): the run compiles it itself
        return 0.0
    if not quiet:
        print(f"compiled in {seconds:.1f} s", file=sys.stderr)
    return seconds
