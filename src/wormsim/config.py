"""Reading and writing configs: TOML files and ``--set table.key=value`` overrides."""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from os import PathLike
from pathlib import Path
from typing import Any

import tomli_w

from wormsim.errors import ConfigError
from wormsim.io import atomic_write_bytes
from wormsim.params import Params


def load_config(path: str | PathLike[str] | None = None, overrides: Iterable[str] = ()) -> Params:
    """Read a TOML config (missing keys take the reference defaults) and apply overrides.

    Parameters
    ----------
    path : path-like, optional
        TOML file with the tables ``[body] [joints] [drive] [ground] [solver] [run]``.
        ``None`` starts from the built-in reference scenario.
    overrides : iterable of str
        ``"table.key=value"`` strings; ``value`` is read as a TOML value, or as
        a bare string if it is not one (``ground.friction=smooth``).

    Raises
    ------
    ConfigError
        Unreadable file, invalid TOML, unknown table or key, wrong type or impossible value.
    """
    data: dict[str, Any] = {}
    if path is not None:
        p = Path(path)
        try:
            text = p.read_bytes().decode("utf-8")
        except FileNotFoundError:
            raise ConfigError(f"config file {str(p)!r} does not exist") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"config file {str(p)!r} cannot be read: {exc}") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"config file {str(p)!r} is not valid TOML: {exc}") from None
    params = Params.from_dict(data)
    updates = dict(parse_override(item) for item in overrides)
    return params.updated(updates) if updates else params


def parse_override(item: str) -> tuple[str, Any]:
    """Split ``"table.key=value"`` into ``("table.key", value)``."""
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or "." not in key:
        raise ConfigError(f"--set {item!r}: expected table.key=value")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def config_toml(params: Params) -> str:
    """The complete config as TOML text; :func:`load_config` reads it back to ``params``."""
    return tomli_w.dumps(params.to_dict())


def save_config(params: Params, path: str | PathLike[str]) -> None:
    """Write the complete config as TOML, atomically."""
    atomic_write_bytes(Path(path), config_toml(params).encode("utf-8"))
