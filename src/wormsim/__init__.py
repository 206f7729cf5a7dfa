"""wormsim: simulate, visualise and optimise worm-like locomotion of lumped-mass chains.

The model is that of Juhasz & Zelei: point masses joined by rigid rods in a
vertical plane, torsional spring-dampers driven by a travelling wave, and a
Kelvin-Voigt ground with Coulomb stick-slip friction.
"""

from __future__ import annotations

__version__ = "0.1.0"

from wormsim.batch import simulate_batch
from wormsim.config import load_config, save_config
from wormsim.errors import ConfigError, SimulationError, WormsimError
from wormsim.params import Body, Drive, Ground, Joints, Params, Run, Solver
from wormsim.result import Metrics, Result
from wormsim.simulate import simulate

__all__ = [
    "Body",
    "ConfigError",
    "Drive",
    "Ground",
    "Joints",
    "Metrics",
    "Params",
    "Result",
    "Run",
    "SimulationError",
    "Solver",
    "WormsimError",
    "__version__",
    "load_config",
    "save_config",
    "simulate",
    "simulate_batch",
]
