"""The paper's Table 1 worm, 30 s: it crawls forward, and the two friction models agree in the limit."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from wormsim import Params, simulate

pytestmark = pytest.mark.slow


def test_cli_default_runs_the_reference_scenario_and_the_worm_moves_forward():
    proc = subprocess.run([sys.executable, "-m", "wormsim", "simulate", "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["friction"] == "stickslip" and data["integrator"] == "fast"  # the default since the fast solver
    assert data["mean_speed"] > 0.01  # m/s, along +x
    assert data["distance"] > 0.3 * data["mean_speed"] * 30.0
    assert data["max_constraint_error"] < 1e-6
    assert data["stick_events"] > 50 and data["slip_events"] > 50  # a real stick-slip gait
    assert data["cost_of_transport"] > 0
    assert data["window_end"] - data["window_start"] == pytest.approx(6 * 3.141592653589793, rel=1e-12)


def test_smooth_friction_converges_to_stickslip_with_equal_static_and_kinetic_coefficients():
    """tanh(v / v_eps) -> sgn(v) as v_eps -> 0, and with mu0 = mu that is the Coulomb law exactly.

    At rtol 1e-4, atol 1e-7 (a third of the cost of the default 1e-6, 1e-9) the three speeds are within 1.3e-7 of
    the default's, relative, against a gap from Coulomb's of 1.2e-4 at v_eps = 1e-4 (its ratio to the gap at 1e-3:
    0.1190 against 0.1188)."""
    reference = Params().updated({"solver.integrator": "reference", "solver.rtol": 1e-4, "solver.atol": 1e-7})
    coulomb = simulate(reference.updated({"ground.mu0": 0.5})).metrics.mean_speed
    smooth = {
        v_eps: simulate(reference.updated({"ground.friction": "smooth", "ground.v_eps": v_eps})).metrics.mean_speed
        for v_eps in (1e-3, 1e-4)
    }
    assert coulomb > 0.01
    assert abs(smooth[1e-4] - coulomb) < 5e-4 * coulomb
    assert abs(smooth[1e-4] - coulomb) < 0.3 * abs(smooth[1e-3] - coulomb)  # converging with v_eps
