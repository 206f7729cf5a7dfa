"""Full-factorial grids over config keys: parsing ``KEY=SPEC`` and enumerating the points."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from wormsim.errors import ConfigError
from wormsim.params import Params, key_kind

NUMERIC_KINDS = ("float", "int", "mass")
COUPLED_KEYS = frozenset(
    {
        "ground.mu",
        "ground.mu0",
        "ground.mu_backward",
        "ground.mu0_backward",
        "ground.mu_lateral",
        "ground.mu0_lateral",
        "run.t_end",
        "run.t_settle",
        "body.N",
        "body.m",
        "joints.torque_limit",
        "joints.speed_limit",
        "joints.torque_limit_lateral",
        "joints.speed_limit_lateral",
    }
)
"""Keys that enter a check together with another key; only grids over two of them need every point built."""

_KIND_WORDS = {"float": "a real", "int": "an integer", "bool": "a true/false", "str": "a string", "mass": "a mass"}


def kind_words(kind: str) -> str:
    """The kind of a config key's value in words, with its article: ``"int"`` -> ``"an integer"``."""
    return _KIND_WORDS.get(kind, f"a {kind}")


@dataclass(frozen=True)
class Axis:
    """One scanned config key and its values, in scan order.

    Attributes
    ----------
    key : str
        ``table.key``, e.g. ``"joints.k"``; also the name of the dataset dimension.
    values : tuple of float or int
        The values; ints for integer keys such as ``body.N``.
    """

    key: str
    values: tuple[float, ...]

    def __len__(self) -> int:
        return len(self.values)


def _number(text: str, what: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"--grid {spec!r}: {what} {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"--grid {spec!r}: {what} {text.strip()!r} is not finite")
    return value


def _count(text: str, spec: str) -> int:
    try:
        count = int(text)
    except ValueError:
        raise ConfigError(f"--grid {spec!r}: the number of steps {text.strip()!r} is not an integer") from None
    if count < 1:
        raise ConfigError(f"--grid {spec!r}: the number of steps must be >= 1, got {count} (empty range)")
    return count


def parse_axis(spec: str) -> Axis:
    """Parse one ``--grid`` argument.

    Forms: ``KEY=LO:HI:N`` (N values spaced linearly from LO to HI, both included),
    ``KEY=log:LO:HI:N`` (spaced logarithmically; LO, HI > 0) and ``KEY=V1,V2,...`` (the values
    as given; one value is allowed).  LO must be below HI (equal only with N = 1).

    Raises
    ------
    ConfigError
        An unknown or non-numeric key, a non-numeric bound or step count, an empty or inverted
        range, repeated values, or non-integer values for an integer key.
    """
    key, sep, body = spec.partition("=")
    key = key.strip()
    if not sep or not body.strip():
        raise ConfigError(f"--grid {spec!r}: expected KEY=LO:HI:N, KEY=log:LO:HI:N or KEY=V1,V2,...")
    kind = key_kind(key)
    if kind not in NUMERIC_KINDS:
        raise ConfigError(f"--grid {spec!r}: {key} takes {kind_words(kind)} value; only numeric keys can be scanned")
    body = body.strip()
    log = body.startswith("log:")
    if log:
        body = body[4:]
    if ":" in body:
        parts = body.split(":")
        if len(parts) != 3:
            raise ConfigError(f"--grid {spec!r}: a range is LO:HI:N (three fields), got {len(parts)}")
        lo = _number(parts[0], "LO", spec)
        hi = _number(parts[1], "HI", spec)
        count = _count(parts[2], spec)
        if lo > hi:
            raise ConfigError(f"--grid {spec!r}: inverted range, LO = {lo:g} > HI = {hi:g}")
        if lo == hi and count > 1:
            raise ConfigError(f"--grid {spec!r}: empty range, LO = HI = {lo:g} with {count} steps")
        if lo != hi and count == 1:
            raise ConfigError(f"--grid {spec!r}: one step needs LO = HI; give N >= 2 or the value alone")
        if log and lo <= 0:
            raise ConfigError(f"--grid {spec!r}: a logarithmic range needs LO > 0, got {lo:g}")
        if count == 1:
            values = np.array([lo])
        else:
            values = np.geomspace(lo, hi, count) if log else np.linspace(lo, hi, count)
        values[0], values[-1] = lo, hi  # exactly the bounds given
    else:
        if log:
            raise ConfigError(f"--grid {spec!r}: log: needs a range LO:HI:N")
        items = [item for item in body.split(",")]
        if any(not item.strip() for item in items):
            raise ConfigError(f"--grid {spec!r}: empty entry in the list of values")
        values = np.array([_number(item, "value", spec) for item in items])
        if len(set(values.tolist())) != len(values):
            raise ConfigError(f"--grid {spec!r}: repeated values")
    out: tuple[float, ...]
    if kind == "int":
        rounded = np.round(values)
        close = np.abs(values - rounded) <= 1e-9 * np.maximum(1.0, np.abs(rounded))  # geomspace round-off
        values = np.where(close, rounded, values)
        if not np.all(values == rounded):
            raise ConfigError(f"--grid {spec!r}: {key} takes integers; the grid gives {values.tolist()}")
        ints = [int(v) for v in values]
        if len(set(ints)) != len(ints):
            raise ConfigError(f"--grid {spec!r}: repeated values")
        out = tuple(ints)
    else:
        out = tuple(float(v) for v in values)
    return Axis(key, out)


class Grid:
    """The full factorial of several axes over a base config.

    Points are numbered in C order (the last axis varies fastest).

    Parameters
    ----------
    axes : sequence of Axis
        Distinct keys.
    base : Params
        The config every point starts from.
    """

    def __init__(self, axes: Sequence[Axis], base: Params) -> None:
        if not axes:
            raise ConfigError("a scan needs at least one --grid KEY=SPEC")
        keys = [a.key for a in axes]
        for key in keys:
            if keys.count(key) > 1:
                raise ConfigError(f"--grid: {key} is given more than once")
        self.axes = tuple(axes)
        self.base = base

    @property
    def keys(self) -> tuple[str, ...]:
        """The scanned config keys, in the grid's axis order."""
        return tuple(a.key for a in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values along each axis."""
        return tuple(len(a) for a in self.axes)

    @property
    def size(self) -> int:
        """Number of points of the grid."""
        return math.prod(self.shape)

    def point(self, index: Sequence[int]) -> dict[str, float]:
        """``{key: value}`` at the multi-index ``index``."""
        return {a.key: a.values[i] for a, i in zip(self.axes, index, strict=True)}

    def params(self, index: Sequence[int]) -> Params:
        """The config at the multi-index ``index``."""
        return self.base.updated(self.point(index))

    def indices(self) -> Iterator[tuple[int, ...]]:
        """Every multi-index, in C order."""
        return iter(np.ndindex(*self.shape))

    def check(self) -> None:
        """Build the config of every point, so that an impossible combination fails before any run.

        Raises
        ------
        ConfigError
            Naming the first point whose config is invalid.
        """
        # Each key is checked alone against the base; keys that enter a check together (mu and
        # mu0, say) are checked on every combination of their values.
        coupled = [a for a in self.axes if a.key in COUPLED_KEYS]
        for axis in self.axes:
            if axis.key in COUPLED_KEYS and len(coupled) > 1:
                continue
            for value in axis.values:
                try:
                    self.base.updated({axis.key: value})
                except ConfigError as exc:
                    raise ConfigError(f"--grid {axis.key}: {exc}") from None
        if len(coupled) < 2:
            return
        for index in np.ndindex(*(len(a) for a in coupled)):
            point = {a.key: a.values[i] for a, i in zip(coupled, index, strict=True)}
            try:
                self.base.updated(point)
            except ConfigError as exc:
                where = ", ".join(f"{k}={v!r}" for k, v in point.items())
                raise ConfigError(f"grid point {where}: {exc}") from None
