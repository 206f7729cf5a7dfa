"""``wormsim config``: print the complete config as commented TOML."""

from __future__ import annotations

import argparse

from wormsim.cli._common import add_config_options, config_overrides


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``config`` command to the subcommand parsers ``sub``."""
    cfg = sub.add_parser(
        "config",
        help="print the complete config as TOML, with each key's unit and rule",
        description="Print the complete config (the defaults, or --config FILE with --set overrides) as TOML: a "
        "comment per table and, per key, its unit and rule. Saved to a file, it is read back by "
        "`wormsim simulate --config FILE` (and by every command that takes --config) to the same run.",
    )
    add_config_options(cfg)
    cfg.set_defaults(handler=cmd_config)


def cmd_config(args: argparse.Namespace) -> int:
    """Print the config of ``--config``/``--set`` (bad input: one-line errors, as ``simulate``)."""
    from wormsim.config import commented_config_toml, load_config  # imported late: keeps --help fast

    params = load_config(args.config, config_overrides(args))
    print(commented_config_toml(params), end="")
    return 0
