"""The paper's Fig. 6: a two-mass rod's constraint error with and without Baumgarte stabilisation.

Two 2 kg masses joined by one rigid 0.1 m rod spin freely (no gravity, no ground contact, no
joints) at 10 rad/s, integrated by the reference integrator (eq. 16 / eq. 18) with a moderate
tolerance. Without stabilisation (alpha = beta = 0) nothing pulls the rod back to its length and
the integration error accumulates; with Baumgarte's terms (eq. 17) the error is held at the level
of one step's error.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from wormsim.progress import Progress
from wormsim.viz.style import OKABE_ITO, new_figure, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

ROD_LENGTH = 0.1
SPIN = 10.0
"""Angular velocity of the rod, rad/s."""


@dataclass(frozen=True)
class RodDrift:
    """Relative length error of the spinning rod for several Baumgarte settings.

    Attributes
    ----------
    time : ndarray, shape (T,)
        Sample times, s.
    settings : tuple of float
        The values used for both alpha and beta, 1/s; 0 is no stabilisation.
    error : ndarray, shape (len(settings), T)
        ``| |r| - L | / L`` at each sample.
    rtol : float
        Relative tolerance of the integration.
    """

    time: np.ndarray
    settings: tuple[float, ...]
    error: np.ndarray
    rtol: float


def two_mass_rod_drift(
    settings: tuple[float, ...] = (0.0, 10.0), t_end: float = 20.0, rtol: float = 1e-5, atol: float = 1e-8
) -> RodDrift:
    """Integrate the spinning two-mass rod once per Baumgarte setting (``alpha = beta = setting``).

    Parameters
    ----------
    settings : tuple of float
        Values of alpha = beta, 1/s.
    t_end : float
        Simulated time, s (20 s is about 32 revolutions).
    rtol, atol : float
        Tolerances of the reference integrator.
    """
    from wormsim.params import Params
    from wormsim.simulate import simulate

    length, w = ROD_LENGTH, SPIN
    # P1 at (0, 1), P2 at (L, 1), spinning about their midpoint (velocities perpendicular to the rod)
    y0 = np.array([0.0, length, 1.0, 1.0, 0.0, 0.0, -w * length / 2, w * length / 2])
    errors = []
    time = np.empty(0)
    for value in settings:
        params = Params().updated(
            {
                "body.N": 2,
                "body.L": length,
                "run.g": 0.0,
                "run.t_settle": 0.0,
                "run.t_end": float(t_end),
                "drive.A": 0.0,
                "solver.integrator": "reference",
                "solver.alpha": float(value),
                "solver.beta": float(value),
                "solver.rtol": float(rtol),
                "solver.atol": float(atol),
            }
        )
        result = simulate(params, y0=y0)
        time = result.t
        rod = np.hypot(result.x[:, 1] - result.x[:, 0], result.z[:, 1] - result.z[:, 0])
        errors.append(np.abs(rod - length) / length)
    return RodDrift(time=time, settings=tuple(float(v) for v in settings), error=np.array(errors), rtol=float(rtol))


def baumgarte_figure(drift: RodDrift) -> Figure:
    """The error of each setting against time (log scale), the paper's Fig. 6c."""
    fig = new_figure(7.5, 4.0)
    ax = fig.add_subplot()
    colours = [OKABE_ITO["vermillion"], OKABE_ITO["blue"], OKABE_ITO["bluish_green"], OKABE_ITO["orange"]]
    floor = 1e-12
    for k, value in enumerate(drift.settings):
        label = "no stabilisation (eq. 16)" if value == 0 else f"Baumgarte α = β = {value:g} 1/s (eq. 18)"
        ax.semilogy(drift.time, np.maximum(drift.error[k], floor), color=colours[k % len(colours)], lw=1.2, label=label)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("relative rod-length error | |r| − L | / L  (–)")
    ax.set_xlim(drift.time[0], drift.time[-1])
    ax.set_ylim(bottom=max(floor, 0.5 * float(drift.error[:, 1:].min(initial=1.0))))
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(
        f"Two masses on a rigid rod spinning at {SPIN:g} rad/s (reference integrator, rtol = {drift.rtol:g})",
        fontsize=10,
    )
    return fig


def save_baumgarte_figure(out: Path, fmt: str = "png", progress: bool = True) -> tuple[Path, RodDrift]:
    """Compute :func:`two_mass_rod_drift` and write ``out/baumgarte.<fmt>``; returns the path and the data."""
    with Progress(2, "plot --baumgarte", "step", enabled=progress) as bar:
        drift = two_mass_rod_drift()
        bar.update()
        path = save_figure(baumgarte_figure(drift), out, "baumgarte", fmt)
        bar.update()
    return path, drift
