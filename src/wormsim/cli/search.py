"""``wormsim scan`` and ``wormsim optimize`` (to be written: issue 4)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the gait-search commands to the subcommand parsers ``sub``."""
