"""Entry points into the fast integrators' single steps, for the tests that step a workspace by hand.

The steps are compiled without Python wrappers (they are inlined into the run loops); these functions, compiled
with the kernels' own options (the same fastmath flags, so the same bits as a run), call them from Python.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wormsim.dynamics import ModelConstants
from wormsim.model import Prescribed
from wormsim.solvers import fast
from wormsim.solvers import fast_spatial as fs
from wormsim.spatial.model import SpatialConstants


@njit(**fast.KERNEL)
def planar_prescribe(ws: fast.PlanarWorkspace, t: float, base_lengths: np.ndarray, pres: Prescribed, row: int) -> None:
    """The planar step's prescribed motion at ``t`` into ``row`` (``fast.PSI0`` or ``fast.PSI0N``)."""
    fast.prescribe(ws, t, base_lengths, pres, fast.wave_arguments(pres), row)


@njit(**fast.KERNEL)
def planar_step(
    ws: fast.PlanarWorkspace, masses: np.ndarray, const: ModelConstants, h: float, bdf2: bool
) -> fast.StepReport:
    """One planar fast step of ``h`` (implicit Euler, or BDF2 with ``bdf2``) on ``ws``."""
    return fast.planar_step(ws, masses, const, h, bdf2)


@njit(**fs.KERNEL)
def spatial_prescribe(
    ws: fs.SpatialWorkspace,
    t: float,
    base_lengths: np.ndarray,
    vertical: np.ndarray,
    lateral: np.ndarray,
    stretch: np.ndarray,
    row: int,
) -> None:
    """The spatial step's prescribed motion at ``t`` into ``ws.rest``'s rows from ``row`` (0: at ``t``, 4: at
    ``t + h``), with the waves' rotation."""
    fs.set_wave_rotation(ws, vertical, lateral)
    fs.prescribe(ws, t, base_lengths, vertical, lateral, stretch, row)


@njit(**fs.KERNEL)
def spatial_step(
    ws: fs.SpatialWorkspace,
    masses: np.ndarray,
    inv_mass: np.ndarray,
    const: SpatialConstants,
    h: float,
    bdf2: bool,
    cos_heading: float = 1.0,
    sin_heading: float = 0.0,
) -> fast.StepReport:
    """One spatial fast step of ``h`` on ``ws``."""
    return fs.spatial_step(ws, masses, inv_mass, const, h, bdf2, cos_heading, sin_heading)
