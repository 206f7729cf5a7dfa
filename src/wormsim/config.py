"""Reading and writing configs: TOML files and ``--set table.key=value`` overrides."""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Iterable
from os import PathLike
from pathlib import Path
from typing import Any

import tomli_w

from wormsim.errors import ConfigError
from wormsim.io import atomic_write_bytes
from wormsim.params import SECTIONS, Params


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
        for table in ("drive", "drive_lateral"):  # a command table's CSV file, relative to the config's folder
            section = data.get(table)
            if isinstance(section, dict) and isinstance(section.get("table"), str):
                section["table"] = str(p.parent / section["table"])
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


def _toml_value(value: Any) -> str:
    """``value`` as a TOML value (exactly as :func:`config_toml` writes it)."""
    line = tomli_w.dumps({"v": list(value) if isinstance(value, tuple) else value})
    return line.partition("=")[2].strip()


def _table_comment(cls: type) -> str:
    """The first line of a config table's docstring, without its ``[table]`` prefix."""
    first = (cls.__doc__ or "").strip().splitlines()[0]
    text = first.split(":", 1)[1].strip() if first.startswith("``[") and ":" in first else first
    return text[:1].upper() + text[1:]


_JOINT_RULES = {
    "ground.mu0": "and >= ground.mu",
    "ground.mu0_backward": "and >= ground.mu_backward",
    "ground.mu0_lateral": "and >= ground.mu_lateral",
    "run.t_settle": "and < run.t_end",
}
"""Rules that tie a key to another one (checked by :class:`~wormsim.params.Params`), for the comments."""


@dataclasses.dataclass(frozen=True)
class ConfigKey:
    """One key of the config as ``wormsim config`` prints it and the documentation's reference lists it."""

    table: str
    """The key's table, e.g. ``"joints"``."""
    name: str
    """The key's name within its table, e.g. ``"k"``."""
    value: str | None
    """Its value as TOML text (as :func:`config_toml` writes it); ``None`` when unset (it then follows other keys)."""
    unit: str
    """SI unit, space-separated with a slash (``"N m/rad"``); ``"-"`` for a pure number, a name or a switch."""
    rule: str
    """What a value must satisfy, e.g. ``"must be >= 0"``, with any rule that ties it to another key."""
    follows: str
    """What an unset key follows (``"equal to joints.k"``); empty for a key that always has a value."""


def config_tables() -> dict[str, str]:
    """Each config table's name -> its one-line description (the comment ``wormsim config`` prints above it)."""
    return {table: _table_comment(cls) for table, cls in SECTIONS.items()}


def config_keys(params: Params) -> list[ConfigKey]:
    """Every key of ``params``' config, table by table in the order ``wormsim config`` prints them."""
    data = params.to_dict()
    keys = []
    for table, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            rule = " ".join(filter(None, (f.metadata["rule"], _JOINT_RULES.get(f"{table}.{f.name}"))))
            value = _toml_value(data[table][f.name]) if f.name in data[table] else None
            keys.append(ConfigKey(table, f.name, value, f.metadata["unit"], rule, f.metadata["follows"]))
    return keys


def commented_config_toml(params: Params) -> str:
    """The complete config as TOML for people: a comment per table, and per key its unit and rule.

    For example ``k = 500.0  # N m/rad; must be >= 0``.  :func:`load_config` reads it back to
    ``params`` (the comments are TOML comments; the values are those of :func:`config_toml`).
    Units are SI, ``1`` for a pure number (as in the JSON and the saved runs); a name or a switch has none.
    """
    lines = [
        "# wormsim config: every key, with its unit and rule.",
        "# Read back with `wormsim simulate --config FILE`; missing keys take the defaults.",
    ]
    tables = config_tables()
    table = ""
    for key in config_keys(params):
        if key.table != table:
            table = key.table
            lines += ["", f"# {tables[table]}", f"[{table}]"]
        unit = f"{key.unit}; " if key.unit else ""  # names and switches have no unit
        if key.value is None:  # unset: follows other keys
            lines.append(f"# {key.name} =  # {unit}unset: {key.follows}; {key.rule} when set")
        else:
            lines.append(f"{key.name} = {key.value}  # {unit}{key.rule}")
    return "\n".join(lines) + "\n"


def save_config(params: Params, path: str | PathLike[str]) -> None:
    """Write the complete config as TOML, atomically."""
    atomic_write_bytes(Path(path), config_toml(params).encode("utf-8"))
