"""The Zarr store of a scan: created whole, filled chunk by chunk, resumable.

Layout: an xarray Dataset with one dimension per scanned key (named as the key, its values as
the coordinate) and one variable per metric.  The store is chunked so that one chunk of every
variable is one unit of work; a finished unit writes its chunk of each variable, ``status``
last.  Zarr's local store writes each chunk file atomically, so after a crash a unit is either
complete (its ``status`` chunk is non-empty) or recomputed; a unit written twice gets the same
numbers.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from wormsim.config import config_toml
from wormsim.errors import ConfigError
from wormsim.search._grid import Grid
from wormsim.units import METRIC_UNITS

SCAN_ATTR = "wormsim_scan"
FORMAT_VERSION = 3
"""Part of a scan's identity: 2 added ``actuator_positive_work`` (integrated by the kernel at every step) and the
ground-plane speeds, 3 the actuators' demands (:mod:`wormsim.demands`); a store
of an earlier format is another scan (refused, or replaced with ``--force``), not resumed with other numbers."""
PENDING = ""
"""``status`` of a point not computed yet."""

VARIABLES: dict[str, tuple[str, dict[str, str]]] = {
    "mean_speed": ("float64", {"long_name": "mean speed of the centre of mass along x"}),
    "mean_ground_speed": ("float64", {"long_name": "mean speed of the centre of mass in the ground plane"}),
    "mean_lateral_speed": ("float64", {"long_name": "mean speed of the centre of mass along y"}),
    "distance": ("float64", {"long_name": "centre-of-mass x displacement over the run"}),
    "cost_of_transport": ("float64", {"long_name": "actuator work / (total weight x |distance|)"}),
    "max_constraint_error": ("float64", {"long_name": "largest relative rod-length error"}),
    "max_rod_angle": ("float64", {"long_name": "largest angle of a rod from +x (> pi/2: folded)"}),
    "actuator_work": ("float64", {"long_name": "net work of the muscles"}),
    "actuator_positive_work": ("float64", {"long_name": "work of the muscles, each joint's positive power only"}),
    "peak_joint_torque": ("float64", {"long_name": "largest |torque| of any joint's actuator"}),
    "rms_joint_torque": ("float64", {"long_name": "largest RMS torque of a joint's actuator"}),
    "peak_joint_power": ("float64", {"long_name": "largest |torque x rate| of any joint's actuator"}),
    "joint_positive_work": ("float64", {"long_name": "largest positive work of a joint's actuator"}),
    "stick_events": ("int64", {"long_name": "nodes that started sticking"}),
    "slip_events": ("int64", {"long_name": "stuck nodes that started slipping"}),
    "contact_switches": ("int64", {"long_name": "touchdowns plus lift-offs"}),
    "dt": ("float64", {"long_name": "final step of the fast integrator"}),
    "speed_error_estimate": ("float64", {"long_name": "step-doubling error estimate"}),
    "n_steps": ("int64", {"long_name": "integrator steps"}),
    "message": ("str", {"long_name": "why a point is not ok (empty when ok)"}),
    "status": ("str", {"long_name": "ok, diverged or inaccurate; empty: not computed yet"}),
}
"""Stored per point, in writing order (``status`` last: it marks a unit as done)."""

for _name, (_, _attrs) in VARIABLES.items():
    if _name in METRIC_UNITS:
        _attrs["units"] = METRIC_UNITS[_name]  # the one unit table of wormsim.units

_FIRST = ("mean_speed", "distance", "cost_of_transport", "max_constraint_error", "status", "message")
ORDER = _FIRST + tuple(name for name in VARIABLES if name not in _FIRST)
"""Order of the variables in the opened Dataset: the five main metrics first."""

FILL = {"float64": math.nan, "int64": -1, "str": PENDING}


def scan_spec(grid: Grid) -> dict[str, Any]:
    """What identifies a scan: its grid (keys and values, in order) and its base config."""
    return {
        "format": FORMAT_VERSION,
        "grid": {a.key: list(a.values) for a in grid.axes},
        "base_config": config_toml(grid.base),
    }


def chunk_shape(shape: tuple[int, ...], points: int) -> tuple[int, ...]:
    """A block of about ``points`` grid points: whole trailing axes, then part of the next one.

    Parameters
    ----------
    shape : tuple of int
        The grid's shape.
    points : int
        Target points per chunk (at least 1).
    """
    chunks = [1] * len(shape)
    room = max(1, int(points))
    for axis in range(len(shape) - 1, -1, -1):
        take = min(shape[axis], room)
        chunks[axis] = take
        room //= take
        if take < shape[axis] or room <= 1:
            break
    return tuple(chunks)


@dataclass(frozen=True)
class Unit:
    """One chunk of the grid: a unit of work.

    Attributes
    ----------
    region : tuple of slice
        Its block of the grid, one slice per axis.
    """

    region: tuple[slice, ...]

    def indices(self) -> list[tuple[int, ...]]:
        """The multi-indices of its points, in C order."""
        return [
            tuple(s.start + j for s, j in zip(self.region, local, strict=True)) for local in np.ndindex(*self.shape)
        ]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(s.stop - s.start for s in self.region)

    @property
    def size(self) -> int:
        return math.prod(self.shape)


def units(shape: tuple[int, ...], chunks: tuple[int, ...]) -> Iterator[Unit]:
    """Every chunk of a grid of ``shape`` cut into blocks of ``chunks``, in C order."""
    counts = [math.ceil(n / c) for n, c in zip(shape, chunks, strict=True)]
    for block in np.ndindex(*counts):
        yield Unit(tuple(slice(b * c, min((b + 1) * c, n)) for b, c, n in zip(block, chunks, shape, strict=True)))


def _key_unit(key: str) -> str:
    """The unit of config key ``table.key`` (``"1"`` for a pure number, as everywhere)."""
    from wormsim.params import key_meta

    return str(key_meta(key, "unit"))


def _template(grid: Grid, spec: Mapping[str, Any]) -> xr.Dataset:
    shape = grid.shape
    data_vars = {}
    for name, (dtype, attrs) in VARIABLES.items():
        fill = np.full(shape, FILL[dtype], dtype=object if dtype == "str" else dtype)
        data_vars[name] = (grid.keys, fill, dict(attrs))
    coords = {
        a.key: (a.key, np.asarray(a.values), {"long_name": f"config key {a.key}", "units": _key_unit(a.key)})
        for a in grid.axes
    }
    attrs = {
        "title": "wormsim scan",
        SCAN_ATTR: json.dumps(dict(spec)),
        "base_config": spec["base_config"],
        "scanned_keys": json.dumps(list(grid.keys)),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def read_spec(path: Path) -> dict[str, Any] | None:
    """The scan spec stored at ``path``, or None if ``path`` is not a wormsim scan store."""
    meta = path / "zarr.json"
    if not meta.is_file():
        return None
    try:
        attrs = json.loads(meta.read_text("utf-8")).get("attributes", {})
        return json.loads(attrs[SCAN_ATTR])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _same_scan(old: Mapping[str, Any], new: Mapping[str, Any]) -> bool:
    """Same format, grid (keys, order and values) and base config (compared as parsed TOML)."""
    import tomllib

    if old.get("format") != new["format"] or old.get("grid") != new["grid"]:
        return False
    try:
        return tomllib.loads(old["base_config"]) == tomllib.loads(new["base_config"])
    except (KeyError, TypeError, tomllib.TOMLDecodeError):
        return False


def holds_other_scan(path: str | PathLike[str], grid: Grid) -> bool:
    """Whether ``path`` is a wormsim scan store of another scan than ``grid`` (which :func:`open_or_create` refuses).

    ``grid`` is compared as :func:`open_or_create` sees it (the scan runs take ``solver.integrator = "fast"``).
    """
    old = read_spec(Path(path))
    return old is not None and not _same_scan(old, scan_spec(grid))


def _differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    if old.get("format") != new["format"]:
        return f"it has store format {old.get('format')}, this wormsim writes {new['format']}"
    if list(old["grid"]) != list(new["grid"]):
        return f"it scans {', '.join(old['grid'])}, not {', '.join(new['grid'])}"
    for key, values in new["grid"].items():
        if old["grid"][key] != values:
            return f"its {key} values are {old['grid'][key]}, not {values}"
    return "its base config differs"


def open_or_create(path: str | PathLike[str], grid: Grid, chunk_points: int) -> tuple[Path, tuple[int, ...]]:
    """Create the store of ``grid`` at ``path``, or check that the store there belongs to it.

    A new store is written whole under a temporary name and renamed, so a crash never leaves
    half a store.  Returns the path and the store's chunk shape (an existing store keeps its own).

    Raises
    ------
    ConfigError
        ``path`` exists and is not a wormsim scan store, or is the store of a different scan.
    """
    path = Path(path)
    spec = scan_spec(grid)
    if path.is_dir() and not any(path.iterdir()):
        path.rmdir()  # an empty directory (from mktemp -d, say) becomes the store
    if path.exists():
        old = read_spec(path)
        if old is None:
            raise ConfigError(f"--out {str(path)!r} exists and is not a wormsim scan store; choose another path")
        if not _same_scan(old, spec):
            raise ConfigError(
                f"--out {str(path)!r} holds another scan ({_differences(old, spec)}); "
                "use the same grid and config to resume it, --force to replace it, or another --out"
            )
        import zarr

        return path, tuple(zarr.open_array(path / "status", mode="r").chunks)
    chunks = chunk_shape(grid.shape, chunk_points)
    ds = _template(grid, spec)
    encoding = {name: {"chunks": chunks} for name in VARIABLES}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    except OSError as exc:
        raise ConfigError(f"--out {str(path)!r}: cannot create the store there ({exc.strerror})") from None
    try:
        store = tmp / "store.zarr"
        ds.to_zarr(store, mode="w-", encoding=encoding, consolidated=False, zarr_format=3)
        try:
            os.replace(store, path)
        except OSError:
            raise ConfigError(
                f"--out {str(path)!r} was created by another process meanwhile; run the command again to resume it"
            ) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path, chunks


def done_mask(path: Path) -> np.ndarray:
    """Boolean array over the grid: True where a point has been computed."""
    import zarr

    status = zarr.open_array(path / "status", mode="r")[...]
    return np.asarray(status != PENDING)


class UnitWriter:
    """Writes finished units into an existing store; keeps its arrays open between units."""

    def __init__(self, path: Path) -> None:
        import zarr

        group = zarr.open_group(path, mode="r+")
        self._arrays = {name: group[name] for name in VARIABLES}

    def write(self, unit: Unit, rows: list[dict[str, Any]]) -> None:
        """Write the results of ``unit`` (one row per point, C order), ``status`` last."""
        for name, (dtype, _) in VARIABLES.items():
            values = [row[name] for row in rows]
            array = np.array(values, dtype=object if dtype == "str" else dtype).reshape(unit.shape)
            self._arrays[name][unit.region] = array


def open_scan(path: str | PathLike[str]) -> xr.Dataset:
    """Open a scan store as an xarray Dataset (lazily, as Zarr does).

    Raises
    ------
    ConfigError
        ``path`` does not exist or is not a wormsim scan store.
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"scan store {str(path)!r} does not exist")
    if read_spec(path) is None:
        raise ConfigError(f"{str(path)!r} is not a wormsim scan store (no {SCAN_ATTR} attribute)")
    ds = xr.open_zarr(path, consolidated=False)
    return ds[[name for name in ORDER if name in ds]]
