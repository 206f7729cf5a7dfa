"""The chain's model record: what the fast step (:mod:`wormsim.solvers.fast_step`) takes of a worm, planar or
spatial, fixed for a run.

A :class:`ChainModel` is the body (:class:`ChainBody`: masses, rod lengths, the waves' parameters, the heading)
and the constants (:class:`~wormsim.dynamics.ChainConstants`: every law's coefficients and the
environment's gravity).  The planar worm (:class:`~wormsim.model.WormModel`) is the chain of two node axes
(:data:`PLANAR_AXES`): its gravity has two components, its friction is the same in every direction, and the step
compiled for it has neither y nor the lateral angles; the spatial worm (:class:`~wormsim.spatial.worm.SpatialWorm`)
the chain of three.  The state lives in the step's workspace, not here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from wormsim.dynamics import ChainConstants
from wormsim.model import Prescribed, WormModel

if TYPE_CHECKING:
    from wormsim.spatial.worm import SpatialWorm

PLANAR_AXES = (0, 2)
"""The node axes of the planar chain (x and z; its node arrays keep a y row, always zero and never touched)."""
SPATIAL_AXES = (0, 1, 2)
"""The node axes of the spatial chain."""

WAVE_AMPLITUDE, WAVE_OMEGA, WAVE_THETA, WAVE_PHASE, WAVE_OFFSET, WAVE_SOFT_START, WAVE_SHAPE = range(7)
"""Entries of a wave's parameter array (``SpatialWorm.vertical``, ``.lateral``): amplitude, angular frequency,
phase step per joint, phase, offset, soft-start rate, then the shape's terms."""


class ChainBody(NamedTuple):
    """What a spatial run takes of the model besides its constants (:class:`~wormsim.spatial.worm.SpatialWorm`'s
    fields of the same names): the node masses (N,), kg, the rods' base lengths (N-1,), m, the vertical and the
    lateral wave's parameters (``WAVE_AMPLITUDE ..``), the peristaltic wave's ``(eps, omega, phase)``, the
    body's start heading, rad, and the inverse masses (N,), 1/kg."""

    masses: np.ndarray
    base_lengths: np.ndarray
    vertical: np.ndarray
    lateral: np.ndarray
    stretch: np.ndarray
    heading: float
    inverse_masses: np.ndarray


def planar_wave(pres: Prescribed, harmonics: np.ndarray | None = None) -> np.ndarray:
    """The planar worm's muscle wave as a chain's wave parameter array (``WAVE_AMPLITUDE ..``, no phase), with
    another shape array where given (a controlled run's held commands)."""
    head = [pres.amplitude, pres.omega, pres.theta, 0.0, pres.offset, pres.soft_start]
    return np.concatenate([head, pres.harmonics if harmonics is None else harmonics])


class ChainModel(NamedTuple):
    """What the fast step takes of a worm, planar or spatial: its body and its constants (the model's record,
    fixed for a run; the state lives in the workspace)."""

    body: ChainBody
    const: ChainConstants


def chain_model(
    model: WormModel | SpatialWorm, vertical: np.ndarray | None = None, lateral: np.ndarray | None = None
) -> ChainModel:
    """The :class:`ChainModel` of ``model``, with other wave parameter arrays where given (a controlled run's held
    commands).  The planar worm (:class:`~wormsim.model.WormModel`) is the chain of two node axes, whose states have
    the planar layout ``[x, z, x', z', works]``; it has no lateral wave and no heading."""
    if isinstance(model, WormModel):
        pres = model.prescribed
        vertical = planar_wave(pres) if vertical is None else vertical
        const = model.const
        stretch = np.array([pres.stretch, pres.stretch_omega, pres.stretch_phase])
        lateral = np.zeros_like(vertical) if lateral is None else lateral
        heading = 0.0
    else:
        vertical = model.vertical if vertical is None else vertical
        lateral = model.lateral if lateral is None else lateral
        const, stretch, heading = model.const, model.stretch, float(model.heading)
    body = ChainBody(
        masses=model.masses,
        base_lengths=model.base_lengths,
        vertical=vertical,
        lateral=lateral,
        stretch=stretch,
        heading=heading,
        inverse_masses=1.0 / model.masses,
    )
    return ChainModel(body, const)


def axes_of(const: ChainConstants) -> tuple[int, ...]:
    """The node axes of a chain of constants ``const``: :data:`PLANAR_AXES` where its gravity has two components."""
    return PLANAR_AXES if len(const.gravity) == 2 else SPATIAL_AXES
