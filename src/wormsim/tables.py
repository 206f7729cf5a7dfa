"""Per-joint command tables: one period of each joint's rest angle (or torque), read from a CSV file.

A table's rows are ``phase, command_2, ..., command_{N-1}``: the phase runs from 0 to 1 over one period of the
drive (``2 pi / drive.omega``), strictly increasing, and the last row repeats the first's commands (the table is
one period of a periodic motion); each further column is one joint's command, in the wave's unit (rad under the
angle law, N m under the torque law), joints in node order.  Between the rows each column is a periodic cubic
spline (:class:`scipy.interpolate.CubicSpline` with ``bc_type="periodic"``: continuous commands, rates and
accelerations across the period), and the soft start multiplies it as it does the sine.

In the compiled laws a table travels as a tail of the wave's shape array
(:func:`wormsim.forces.travelling_wave_rotation_into`): ``[K, J, breaks (K+1), coefficients (4 K J)]``, the
coefficients in :class:`scipy.interpolate.PPoly` order (``c[m, k, j]`` multiplies ``(phase - break_k)^(3-m)``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from wormsim.errors import ConfigError

PERIODIC_TOLERANCE = 1e-9
"""How far (relative to the table's largest command) the last row may differ from the first."""
MIN_ROWS = 4
"""Rows a table needs at least (three intervals of the period)."""

Table = tuple[tuple[float, ...], ...]
"""A command table as :class:`~wormsim.params.Params` holds it: its rows, phase first."""


def read_table(path: str | Path, name: str) -> Table:
    """The rows of the CSV file ``path`` (a header row of names is skipped), for the config key ``name``.

    Raises
    ------
    ConfigError
        The file cannot be read, or a cell is not a number.
    """
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [row for row in csv.reader(fh) if row and any(cell.strip() for cell in row)]
    except OSError as exc:
        raise ConfigError(f"{name} = {str(path)!r}: the table cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{name} = {str(path)!r}: the table is not UTF-8 text") from None
    if rows and not _numeric(rows[0]):
        header, rows = rows[0], rows[1:]
        if rows and len(header) != len(rows[0]):
            raise ConfigError(
                f"{name} = {str(path)!r}: the header has {len(header)} columns, the rows below it {len(rows[0])}"
            )
    table = []
    for number, row in enumerate(rows, start=1):
        try:
            table.append(tuple(float(cell) for cell in row))
        except ValueError:
            raise ConfigError(f"{name} = {str(path)!r}: row {number} holds something that is not a number") from None
    return check_table(table, name)


def _numeric(row: Sequence[str]) -> bool:
    try:
        [float(cell) for cell in row]
    except ValueError:
        return False
    return True


def check_table(rows: Sequence[Sequence[float]], name: str) -> Table:
    """``rows`` as a :data:`Table`, checked: at least :data:`MIN_ROWS` rows of equal length (a phase and one
    command at least), finite numbers, phases strictly increasing from 0 to 1, the last row's commands equal to
    the first's (within :data:`PERIODIC_TOLERANCE`).

    Raises
    ------
    ConfigError
        Naming what is wrong.
    """
    table = tuple(tuple(float(v) for v in row) for row in rows)
    if len(table) < MIN_ROWS:
        raise ConfigError(f"{name}: a table needs at least {MIN_ROWS} rows (phase, commands), got {len(table)}")
    width = len(table[0])
    if width < 2:
        raise ConfigError(f"{name}: every row needs a phase and at least one command, row 1 has {width} column")
    for number, row in enumerate(table, start=1):
        if len(row) != width:
            raise ConfigError(
                f"{name}: row {number} has {len(row)} columns, row 1 has {width}: every row needs the same number"
            )
    values = np.array(table)
    if not np.all(np.isfinite(values)):
        raise ConfigError(f"{name}: the table holds a number that is not finite")
    phase = values[:, 0]
    if phase[0] != 0.0 or phase[-1] != 1.0:
        raise ConfigError(f"{name}: the phases (first column) must run from 0 to 1, got {phase[0]:g} to {phase[-1]:g}")
    if np.any(np.diff(phase) <= 0.0):
        raise ConfigError(f"{name}: the phases (first column) must increase strictly")
    scale = max(float(np.abs(values[:, 1:]).max()), math.ulp(1.0))
    gap = float(np.abs(values[-1, 1:] - values[0, 1:]).max())
    if gap > PERIODIC_TOLERANCE * scale:
        raise ConfigError(
            f"{name}: the table is not periodic: its last row (phase 1) differs from its first (phase 0) by {gap:g}"
        )
    return table


def table_joints(table: Table | None) -> int:
    """The number of joints a table drives (its command columns); 0 without a table."""
    return 0 if not table else len(table[0]) - 1


def spline_tail(table: Table | None) -> np.ndarray:
    """The table as the compiled laws take it (see the module's text); empty without a table."""
    if not table:
        return np.zeros(0)
    from scipy.interpolate import CubicSpline

    values = np.array(table)
    commands = values[:, 1:].copy()
    commands[-1] = commands[0]  # exactly periodic, as the spline requires
    spline = CubicSpline(values[:, 0], commands, bc_type="periodic")
    breaks, coefficients = spline.x, spline.c  # (K + 1,), (4, K, J)
    k, joints = coefficients.shape[1], coefficients.shape[2]
    return np.concatenate([[k, joints], breaks, coefficients.ravel()])
