"""The planar worm as the fast step's special case of two node axes (``fast_spatial.PLANAR_AXES``) against the
planar fast kernel: the same formulas reached by another assembly (the unknowns of a node ordered differently, the
system's rows gathered rather than scattered), so the runs agree to rounding, event by event."""

from __future__ import annotations

import numpy as np
import pytest

from wormsim import Params, simulate_metrics
from wormsim.gaits import random_gaits
from wormsim.model import WormModel
from wormsim.solvers import fast_spatial as fs
from wormsim.solvers.base import window_start
from wormsim.solvers.fast import RunPlan, Samples

SHORT = {"run.t_end": 6.0, "run.t_settle": 2.0, "solver.check": False}
CASES = {
    "worm": {},
    "smooth": {"ground.friction": "smooth"},
    "self-contact": {"body.N": 10, "drive.theta": 5.75, "body.radius": 0.02},
    "no joints": {"body.N": 2},
}


def planar_chain_run(params: Params) -> fs.SpatialRunSummary:
    """``params`` run unchecked through the generic step on a planar chain, from the planar model's start."""
    chain = fs.planar_chain(params)
    y0 = WormModel.from_params(params).initial_state()
    n = chain.n_nodes
    ws = fs.make_workspace(n, chain.const.contact_radius > 0.0, fs.axes_of(chain.const))
    assert fs.axes_of(chain.const) == fs.PLANAR_AXES
    start = window_start(params.run.t_end, params.run.settling_time, params.motion_omega)
    steps = int(round(params.run.t_end / params.solver.dt))
    plan = RunPlan(dt=params.solver.dt, n_steps=steps, order=params.solver.order, window_start=start)
    samples = Samples(0, np.zeros((1, y0.size)), np.zeros((1, n), dtype=np.int64))
    return fs.spatial_run(ws, y0, fs.spatial_body(chain), chain.const, plan, samples, np.zeros_like(y0))


@pytest.mark.parametrize("name", ["worm", "smooth", "self-contact", "no joints"])
def test_the_planar_chain_runs_as_the_planar_kernel(name):
    params = Params().updated({**SHORT, **CASES[name]})
    planar = simulate_metrics(params)
    run = planar_chain_run(params)
    span = params.run.t_end - window_start(params.run.t_end, params.run.settling_time, params.motion_omega)
    speed = (run.com_end[0] - run.com_window_start[0]) / span
    assert (run.stick_events, run.slip_events, run.contact_switches) == (
        planar.stick_events,
        planar.slip_events,
        planar.contact_switches,
    )
    assert speed == pytest.approx(planar.mean_speed, rel=1e-11, abs=1e-15)
    assert run.actuator_work == pytest.approx(planar.actuator_work, rel=1e-11, abs=1e-12)
    assert run.com_end[1] == 0.0  # nothing moves along y


def test_a_random_planar_gait_runs_as_the_planar_kernel():
    params = random_gaits(1, seed=2026)[0].updated(SHORT)
    planar = simulate_metrics(params)
    run = planar_chain_run(params)
    assert (run.stick_events, run.slip_events, run.contact_switches) == (
        planar.stick_events,
        planar.slip_events,
        planar.contact_switches,
    )
    span = params.run.t_end - window_start(params.run.t_end, params.run.settling_time, params.motion_omega)
    speed = (run.com_end[0] - run.com_window_start[0]) / span
    assert speed == pytest.approx(planar.mean_speed, rel=1e-11, abs=1e-15)
    assert run.actuator_work == pytest.approx(planar.actuator_work, rel=1e-11)
