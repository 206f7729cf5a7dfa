"""Command-line interface: ``wormsim simulate | config | compile | scan | optimize | pareto | animate | plot |
report``.

Each subcommand lives in its own module with a ``register(subparsers)`` function that adds its
parser and sets ``handler``; :func:`main` dispatches and turns the library's errors into exit
statuses (2: bad input, 1: a simulation failed).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from wormsim import __version__
from wormsim.cli import precompile, search, show_config, simulate, viz
from wormsim.cli._common import EXIT_BAD_INPUT, EXIT_FAILED, Parser
from wormsim.errors import ConfigError, SimulationError

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``wormsim`` parser with every subcommand."""
    parser = Parser(prog="wormsim", description="Simulate, visualise and optimise worm-like locomotion.")
    parser.add_argument("--version", action="version", version=f"wormsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    simulate.register(sub)
    show_config.register(sub)
    precompile.register(sub)
    search.register(sub)
    viz.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``) and return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except ConfigError as exc:
        print(f"wormsim: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SimulationError as exc:
        print(f"wormsim: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except BrokenPipeError:  # the reader of our output went away (`| head`): nothing more to say
        try:  # and Python's flush at exit must not complain either
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return EXIT_FAILED
    except OSError as exc:  # a write that failed during the run (disk full, say): one line, never a traceback
        print(f"wormsim: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("wormsim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
