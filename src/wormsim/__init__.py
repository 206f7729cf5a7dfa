"""wormsim: simulate, visualise and optimise worm-like locomotion of lumped-mass chains.

The model is that of Juhasz & Zelei: point masses joined by rigid rods in a
vertical plane, torsional spring-dampers driven by a travelling wave, and a
Kelvin-Voigt ground with Coulomb stick-slip friction.

The public names are imported lazily (PEP 562): ``import wormsim`` is cheap, and the first use of
``wormsim.simulate`` (say) imports numba, scipy and the rest.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

__version__ = "0.9.0"

from wormsim._cache import clear_stale_caches  # noqa: E402  (before any compiled function loads its cache)

clear_stale_caches()

_LAZY: dict[str, str] = {
    "Body": "wormsim.params",
    "ConfigError": "wormsim.errors",
    "Drive": "wormsim.params",
    "DriveLateral": "wormsim.params",
    "Ground": "wormsim.params",
    "Joints": "wormsim.params",
    "Metrics": "wormsim.result",
    "Params": "wormsim.params",
    "Result": "wormsim.result",
    "Run": "wormsim.params",
    "SimulationError": "wormsim.errors",
    "Solver": "wormsim.params",
    "WormsimError": "wormsim.errors",
    "load_config": "wormsim.config",
    "save_config": "wormsim.config",
    "simulate": "wormsim.simulate",
    "simulate_batch": "wormsim.batch",
    "simulate_metrics": "wormsim.simulate",
}
"""Public name -> the module that defines it."""

__all__ = [
    "Body",
    "ConfigError",
    "Drive",
    "DriveLateral",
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
    "simulate_metrics",
]

if TYPE_CHECKING:
    from wormsim.batch import simulate_batch
    from wormsim.config import load_config, save_config
    from wormsim.errors import ConfigError, SimulationError, WormsimError
    from wormsim.params import Body, Drive, DriveLateral, Ground, Joints, Params, Run, Solver
    from wormsim.result import Metrics, Result
    from wormsim.simulate import simulate, simulate_metrics


def __getattr__(name: str) -> Any:
    """Import a public name on first use and keep it in the module's namespace."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'wormsim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """The package's module type: importing the submodule ``wormsim.simulate`` must not hide the function.

    The import system binds a submodule as an attribute of its package; for ``simulate`` that
    would replace the function :func:`wormsim.simulate.simulate` (which the eager imports of
    earlier versions bound there) by the module.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "simulate" and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
