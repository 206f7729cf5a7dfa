"""Entry points into the fast integrator's single step, for the tests that step a workspace by hand.

The steps are compiled without Python wrappers (they are inlined into the run loops); these functions, compiled
with the kernels' own options (the same fastmath flags, so the same bits as a run), call them from Python.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wormsim.dynamics import ChainConstants
from wormsim.kinematics import project_rods
from wormsim.solvers import fast_step as fs


@njit(**fs.KERNEL)
def chain_prescribe(
    ws: fs.Workspace,
    t: float,
    base_lengths: np.ndarray,
    vertical: np.ndarray,
    lateral: np.ndarray,
    stretch: np.ndarray,
    row: int,
) -> None:
    """The step's prescribed motion at ``t`` into ``ws.rest``'s rows from ``row`` (0: at ``t``, 4: at
    ``t + h``), with the waves' rotation."""
    fs.set_wave_rotation(ws, vertical, lateral)
    fs.prescribe(ws, t, base_lengths, vertical, lateral, stretch, row)


@njit(**fs.KERNEL)
def chain_step(
    ws: fs.Workspace,
    masses: np.ndarray,
    inv_mass: np.ndarray,
    const: ChainConstants,
    h: float,
    bdf2: bool,
    cos_heading: float = 1.0,
    sin_heading: float = 0.0,
) -> fs.StepReport:
    """One fast step of ``h`` on ``ws`` (planar or spatial, by its axes)."""
    return fs.chain_step(ws, masses, inv_mass, const, h, bdf2, cos_heading, sin_heading)


@njit(**fs.KERNEL)
def chain_step_ends(ws: fs.Workspace, const: ChainConstants) -> bool:
    """What the run does between two steps: whether a slide reversed (the next step is then an Euler step, as
    after a mode change), and the commands at ``t + h`` made the next step's at ``t``."""
    reversed_slide = fs.reversed_slides(ws, const)
    fs.next_commands(ws)
    return reversed_slide


@njit(**fs.KERNEL)
def chain_banded_solve(
    band: np.ndarray,
    inv_pivot: np.ndarray,
    rhs: np.ndarray,
    solution: np.ndarray,
    axes: tuple[int, ...],
    first_group: int = 0,
) -> bool:
    """The step's banded solve of a chain moving along ``axes``, from group ``first_group`` on."""
    return fs.banded_solve(band, inv_pivot, rhs, solution, np.zeros(band.shape[1]), axes, first_group)


@njit(**fs.KERNEL)
def chain_project_rods(ws: fs.Workspace, inv_mass: np.ndarray, compliance: float) -> tuple[float, float, float]:
    """The step's projection onto the rods, the start heading +x."""
    return project_rods(fs.rods_view(ws), inv_mass, compliance, 1.0, 0.0)


@njit(**fs.KERNEL)
def chain_load(ws: fs.Workspace, y: np.ndarray, const: ChainConstants) -> None:
    """The state ``y`` and its contact modes into ``ws``, as a run starts."""
    fs.load_state(ws, y)
    fs.initial_modes(ws, const)
