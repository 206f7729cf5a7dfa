"""Colours, units and figure output shared by the figures and the animation."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from wormsim.io import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# Okabe & Ito (2008), safe for the common colour-vision deficiencies
OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "bluish_green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish_purple": "#CC79A7",
}

STATE_COLOURS = ("#BBBBBB", OKABE_ITO["orange"], OKABE_ITO["blue"])
"""Fill colours of the contact states 0 air (grey), 1 slip (orange), 2 stick (blue)."""
STATE_LABELS = ("air", "slip", "stick")
NORMAL_FORCE_COLOUR = "#333333"
FRICTION_COLOUR = OKABE_ITO["reddish_purple"]
ROD_COLOUR = "#444444"
MAP_CMAP = "viridis"
"""Sequential colour map of the heat maps (perceptually uniform, colour-blind safe)."""

FORMATS = ("png", "svg", "pdf")
DPI = 120

KEY_UNITS = {
    "body.N": "",
    "body.m": "kg",
    "body.L": "m",
    "body.peristalsis_amplitude": "",
    "body.peristalsis_omega": "rad/s",
    "body.peristalsis_phase": "rad",
    "joints.k": "N·m/rad",
    "joints.b": "N·m·s/rad",
    "drive.A": "rad",
    "drive.omega": "rad/s",
    "drive.theta": "rad",
    "drive.c": "rad",
    "drive.soft_start": "1/s",
    "drive.torque": "N·m",
    "drive.torque_offset": "N·m",
    **{f"drive.{key}": "rad" for key in ("cos1", "sin2", "cos2", "sin3", "cos3", "sin4", "cos4")},
    "drive_lateral.A": "rad",
    "drive_lateral.theta": "rad",
    "drive_lateral.c": "rad",
    "drive_lateral.phase": "rad",
    "drive_lateral.torque": "N·m",
    "drive_lateral.torque_offset": "N·m",
    "ground.k_g": "N/m",
    "ground.b_g": "N·s/m",
    "ground.mu": "",
    "ground.mu0": "",
    "ground.v_eps": "m/s",
    "run.g": "m/s²",
}

KEY_SYMBOLS = {
    "joints.k": "k",
    "joints.b": "b",
    "drive.A": "A",
    "drive.omega": "ω",
    "drive.theta": "ϑ",
    "drive.c": "c",
    "drive.soft_start": "a",
    "ground.mu": "μ",
    "ground.mu0": "μ₀",
    "ground.k_g": "k_g",
    "ground.b_g": "b_g",
    "body.m": "m",
    "body.N": "N",
    "body.L": "L",
}


def key_label(key: str) -> str:
    """Axis label of a config key with its symbol and unit, e.g. ``"joints.k: k (N·m/rad)"``."""
    symbol = KEY_SYMBOLS.get(key)
    unit = KEY_UNITS.get(key, "")
    text = f"{key} ({symbol})" if symbol else key
    return f"{text} [{unit}]" if unit else f"{text} [–]"


def new_figure(width: float, height: float, **kwargs: object) -> Figure:
    """A matplotlib :class:`~matplotlib.figure.Figure` (no pyplot, no global state), constrained layout.

    Parameters
    ----------
    width, height : float
        Size in inches.
    """
    from matplotlib.figure import Figure

    kwargs.setdefault("layout", "constrained")
    return Figure(figsize=(width, height), **kwargs)


def save_figure(fig: Figure, directory: Path, stem: str, fmt: str = "png") -> Path:
    """Write ``fig`` to ``directory/stem.fmt`` atomically and return the path."""
    path = Path(directory) / f"{stem}.{fmt}"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=DPI)
    return path
