"""numba's cache kept in step with the sources (wormsim._cache): a law edited in one module reaches the
compiled functions of another that were cached before the edit."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / "src" / "wormsim"

PROBE = (
    "from wormsim.model import WormModel, prescribed_motion\n"
    "from wormsim import Params\n"
    "m = WormModel.from_params(Params().updated({'body.N': 4, 'drive.soft_start': 0.0}))\n"
    "print(repr(float(prescribed_motion(0.3, m.base_lengths, m.prescribed)[3][0])))\n"
)
"""A cached function of model.py whose value comes from a law in forces.py."""


def _probe(tree: Path, cache: Path) -> float:
    env = {"PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(cache), "PATH": "/usr/bin:/bin"}
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return float(done.stdout.strip())


def test_an_edited_law_in_another_module_is_not_run_stale_from_the_cache(tmp_path):
    tree, cache = tmp_path / "src", tmp_path / "cache"
    shutil.copytree(SOURCE, tree / "wormsim", ignore=shutil.ignore_patterns("__pycache__"))
    before = _probe(tree, cache)
    assert list(cache.rglob("*.nbi"))  # cached
    assert _probe(tree, cache) == before  # loaded from the cache, the same
    forces = tree / "wormsim" / "forces.py"
    text = forces.read_text()
    edited = text.replace("wave = amplitude * s + offset\n", "wave = 2.0 * (amplitude * s + offset)\n", 1)
    assert edited != text
    forces.write_text(edited)
    assert _probe(tree, cache) == 2.0 * before  # model.py's cached function sees forces.py's new law
