"""Time integrators: the accurate event-driven reference and the fast fixed-step one.

Both return a :class:`Trajectory`; :func:`wormsim.simulate` picks one by
``solver.integrator``.
"""

from wormsim.solvers.base import Switch, Trajectory, run_metrics, window_start
from wormsim.solvers.fast import fast_simulation, integrate_fast
from wormsim.solvers.reference import integrate, settle_modes

__all__ = [
    "Switch",
    "Trajectory",
    "fast_simulation",
    "integrate",
    "integrate_fast",
    "run_metrics",
    "settle_modes",
    "window_start",
]
