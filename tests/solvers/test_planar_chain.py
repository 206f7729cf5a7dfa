"""The planar worm as the fast step's special case of two node axes (``chain.PLANAR_AXES``): compiled without
y and the lateral angles, it runs as the step of three axes does on the same planar gait, whose lateral
quantities stay zero.  The same formulas reached by two assemblies (the system of one angle per joint, or of two
with the lateral ones idle), so the runs agree to rounding, event by event, for every law the planar worm has."""

from __future__ import annotations

import numpy as np
import pytest

from wormsim import Params
from wormsim.chain import PLANAR_AXES, chain_model
from wormsim.gaits import random_gaits
from wormsim.model import WormModel
from wormsim.solvers.base import window_start
from wormsim.solvers.fast import FastSettings, run_fast
from wormsim.solvers.fast_step import STATUS_OK, chain_workspace
from wormsim.spatial.worm import SpatialWorm

SHORT = {"run.t_end": 6.0, "run.t_settle": 2.0, "solver.check": False}
CASES = {
    "smooth": {"ground.friction": "smooth"},
    "self-contact": {"body.N": 10, "drive.theta": 5.75, "body.radius": 0.02},
    "no joints": {"body.N": 2},
    "torque law": {"drive.law": "torque", "drive.torque": 2.0, "joints.k": 500.0},
    "servo limits": {"joints.torque_limit": 20.0, "joints.speed_limit": 3.0, "solver.dt": 5e-4},  # chaotic at 4 ms
    "peristalsis": {"body.peristalsis_amplitude": 0.3, "body.peristalsis_omega": 6.283185307179586, "drive.A": 0.0},
}


def _both(params: Params) -> tuple:
    """The fast run of ``params`` on the planar chain and on the spatial one, unchecked."""
    run = params.run
    ws = window_start(run.t_end, run.settling_time, params.motion_omega)
    settings = FastSettings.from_params(params)
    planar, spatial = WormModel.from_params(params), SpatialWorm.from_params(params)
    assert chain_workspace(chain_model(planar)).axes == PLANAR_AXES
    a = run_fast(planar, planar.initial_state(), run.t_end, ws, settings)
    b = run_fast(spatial, spatial.initial_state(), run.t_end, ws, settings)
    return a, b, spatial.n_nodes


@pytest.mark.parametrize("name", list(CASES))
def test_the_planar_chain_runs_as_the_spatial_chain_of_a_planar_gait(name):
    params = Params().updated({**SHORT, **CASES[name]})
    (a, _, _, _, end_a), (b, _, _, _, end_b), n = _both(params)
    assert (a.status, b.status) == (STATUS_OK, STATUS_OK)
    events = lambda o: (o.run.stick_events, o.run.slip_events, o.run.contact_switches)  # noqa: E731
    assert events(a) == events(b)
    for k in (0, 1):
        assert a.run.com_end[k] - a.run.com_window_start[k] == pytest.approx(
            b.run.com_end[k] - b.run.com_window_start[k], rel=1e-9, abs=1e-13
        )
    assert a.run.actuator_work == pytest.approx(b.run.actuator_work, rel=1e-9, abs=1e-12)
    assert a.linear_solves == b.linear_solves
    np.testing.assert_allclose(end_a[: 2 * n], np.concatenate([end_b[:n], end_b[2 * n : 3 * n]]), atol=1e-9)
    assert np.all(end_b[n : 2 * n] == 0.0)  # the spatial chain's y stays zero


def test_a_random_planar_gait_runs_as_the_spatial_chain():
    params = random_gaits(1, seed=2026)[0].updated(SHORT)
    (a, *_), (b, *_), _ = _both(params)
    events = lambda o: (o.run.stick_events, o.run.slip_events, o.run.contact_switches)  # noqa: E731
    assert events(a) == events(b)
    speed = lambda o: o.run.com_end[0] - o.run.com_window_start[0]  # noqa: E731
    assert speed(a) == pytest.approx(speed(b), rel=1e-9, abs=1e-13)
    assert a.run.actuator_work == pytest.approx(b.run.actuator_work, rel=1e-9)
