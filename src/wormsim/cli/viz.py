"""``wormsim animate`` and ``wormsim plot`` (to be written: issue 5)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the visualisation commands to the subcommand parsers ``sub``."""
