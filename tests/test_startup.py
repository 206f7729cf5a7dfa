"""Start-up: `import wormsim`, `wormsim --help` and `wormsim config` load no heavy library (timed in
benchmarks/bench_startup.py, never here); the public names still resolve as before."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("numba", "scipy", "pandas", "xarray", "zarr", "matplotlib", "netCDF4", "dask")


def _loaded_after(code: str) -> list[str]:
    probe = code + f"\nimport sys\nprint(sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    return eval(out.strip().splitlines()[-1])  # a list of names printed by the probe


@pytest.mark.parametrize(
    "code",
    [
        "import wormsim",
        "import wormsim.cli",
        "from wormsim.cli import build_parser\nbuild_parser()",
        "from wormsim.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass",
        "from wormsim.cli import main\ntry:\n    main(['simulate', '--help'])\nexcept SystemExit:\n    pass",
        "from wormsim.cli import main\nmain(['config'])",
    ],
    ids=["import wormsim", "import wormsim.cli", "build_parser", "--help", "simulate --help", "config"],
)
def test_start_up_loads_no_heavy_library(code):
    assert _loaded_after(code) == []


@pytest.mark.parametrize("command", ["", "simulate", "config", "scan", "optimize", "pareto", "animate", "plot"])
def test_help_imports_not_even_numpy(command):
    """``wormsim --help`` and each command's ``--help`` need the parser only: numpy is not imported."""
    argv = [*([command] if command else []), "--help"]
    probe = (
        f"from wormsim.cli import main\ntry:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        "import sys\nprint('numpy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "False"


def test_public_names_resolve_lazily_to_the_same_objects():
    import wormsim
    import wormsim.batch
    import wormsim.params
    import wormsim.result
    import wormsim.simulate  # the submodule: must not replace the function wormsim.simulate

    assert wormsim.simulate is sys.modules["wormsim.simulate"].simulate
    assert callable(wormsim.simulate)
    assert wormsim.simulate_batch is wormsim.batch.simulate_batch
    assert wormsim.Params is wormsim.params.Params
    assert wormsim.Metrics is wormsim.result.Metrics
    assert set(wormsim.__all__) <= set(dir(wormsim))
    for name in wormsim.__all__:
        assert getattr(wormsim, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        wormsim.nope  # noqa: B018


def test_star_import_gives_every_public_name():
    namespace: dict[str, object] = {}
    exec("from wormsim import *", namespace)
    import wormsim

    assert set(wormsim.__all__) <= set(namespace)
    assert namespace["simulate"] is wormsim.simulate
