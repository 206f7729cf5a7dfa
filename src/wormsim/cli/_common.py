"""Pieces shared by the subcommands: the one-line-error parser and the config options."""

from __future__ import annotations

import argparse
from pathlib import Path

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


def config_overrides(args: argparse.Namespace) -> list[str]:
    """The ``--set`` overrides of ``args``, as a new list."""
    return list(args.overrides)
