"""The planar worm's fast step on its own: the compiled step (:func:`wormsim.solvers.fast_step.chain_step`) of a
chain of two node axes, through its test shims (``kernel_hooks``), against the planar reference model and the run
loop around it."""

from __future__ import annotations

import kernel_hooks
import numpy as np
import pytest
from conftest import assert_first_order_in_the_step

from wormsim import Params
from wormsim.chain import PLANAR_AXES, ChainModel, chain_model
from wormsim.contact import SLIP_BACKWARD, SLIP_FORWARD, STICK
from wormsim.model import WormModel
from wormsim.solvers import fast_step as fs


def _model(**updates: object) -> WormModel:
    return WormModel.from_params(Params().updated({"solver.integrator": "fast", **updates}))


def _loaded(model: WormModel, y: np.ndarray, h: float, t: float = 0.0) -> tuple[fs.Workspace, ChainModel]:
    """A planar chain's workspace at the state ``y`` at ``t``, with its modes and the prescribed motion at ``t`` and
    ``t + h``."""
    chain = chain_model(model)
    ws = fs.chain_workspace(chain)
    assert ws.axes == PLANAR_AXES
    kernel_hooks.chain_load(ws, y, chain.const)
    body = chain.body
    for time, row in ((t, fs.REST_NOW), (t + h, fs.REST_NEXT)):
        kernel_hooks.chain_prescribe(ws, time, body.base_lengths, body.vertical, body.lateral, body.stretch, row)
    return ws, chain


def _step(ws: fs.Workspace, chain: ChainModel, h: float, bdf2: bool) -> fs.StepReport:
    body = chain.body
    return kernel_hooks.chain_step(ws, body.masses, body.inverse_masses, chain.const, h, bdf2)


def _state(ws: fs.Workspace) -> np.ndarray:
    """``[x, z, x', z']`` of the workspace (the planar layout without the works)."""
    return np.concatenate([ws.pos[fs.X], ws.pos[fs.NORMAL], ws.vel[fs.X], ws.vel[fs.NORMAL]])


@pytest.mark.parametrize("bdf2", [False, True])
def test_a_worm_resting_at_its_static_sinkage_stays_at_rest(bdf2):
    """Without a drive the straight worm at z = -m g / k_g is in equilibrium: gravity on the ground spring, the
    joints straight, every node stuck; one step (either formula, the history equal to the state) keeps it."""
    model = _model(**{"drive.A": 0.0, "drive.c": 0.0})
    y = model.initial_state()
    n = model.n_nodes
    ws, chain = _loaded(model, y, 4e-3)
    assert np.all(ws.modes[fs.MODE] == STICK)
    report = _step(ws, chain, 4e-3, bdf2)
    assert report.status == fs.STATUS_OK and report.settled and report.solves == 1
    np.testing.assert_allclose(_state(ws)[: 2 * n], y[: 2 * n], rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(_state(ws)[2 * n :], 0.0, atol=1e-13)
    assert np.all(ws.modes[fs.MODE] == STICK)
    assert np.all(ws.pos[fs.Y] == 0.0) and np.all(ws.vel[fs.Y] == 0.0)
    # no net friction holds it (how the rods share the stuck nodes' horizontal forces is statically indeterminate)
    assert abs(ws.holding[0].sum()) < 1e-12
    assert report.actuator_power == 0.0 and report.length_error < 1e-15


def _random_planar_state(model: WormModel, rng: np.random.Generator, stuck: tuple[int, ...]) -> np.ndarray:
    """A consistent random planar state: rods of their lengths, velocities that keep them (``v_{i+1} = v_i + w_i
    (-r_z, r_x)``, then the least change that holds ``stuck`` nodes at rest along x), most nodes about the static
    sinkage (in contact)."""
    n = model.n_nodes
    y = model.initial_state()
    angles = np.cumsum(rng.normal(0.0, 0.02, n - 1))
    r = model.base_lengths * np.array([np.cos(angles), np.sin(angles)])
    x = np.concatenate([[0.0], np.cumsum(r[0])])
    z = np.concatenate([[0.0], np.cumsum(r[1])])
    z += -2e-4 - z.mean()
    vel = np.zeros((2, n))
    vel[:, 0] = rng.normal(0.0, 0.05, 2)
    for a in range(n - 1):
        vel[:, a + 1] = vel[:, a] + rng.normal(0.0, 0.5) * np.array([-r[1, a], r[0, a]])
    free = np.ones((2, n), dtype=bool)
    for p in stuck:
        vel[0, p] = 0.0
        free[0, p] = False
    jac = np.zeros((n - 1, 2, n))  # d (r_a . (v_{a+1} - v_a)) / dv
    for a in range(n - 1):
        jac[a, :, a + 1] = r[:, a]
        jac[a, :, a] = -r[:, a]
    jac = jac.reshape(n - 1, 2 * n)
    mask = free.ravel()
    flat = vel.ravel()
    flat[mask] += np.linalg.lstsq(jac[:, mask], -jac @ flat, rcond=None)[0]
    y[: 2 * n] = np.concatenate([x, z])
    y[2 * n : 4 * n] = flat
    return y


def _velocity_change(model: WormModel, y: np.ndarray, t: float, h: float) -> tuple[np.ndarray, ...]:
    """The velocity change per time ``[x'', z'']`` of one fast Euler step of ``h`` from ``y`` at ``t``, and the
    modes before and after it."""
    n = model.n_nodes
    ws, chain = _loaded(model, y, h, t)
    mode = ws.modes[fs.MODE].copy()
    assert _step(ws, chain, h, False).status == fs.STATUS_OK
    change = (np.concatenate([ws.vel[fs.X], ws.vel[fs.NORMAL]]) - y[2 * n : 4 * n]) / h
    return change, mode, ws.modes[fs.MODE].copy()


@pytest.mark.parametrize("friction", ["smooth", "stickslip"])
def test_the_planar_step_and_the_reference_model_assemble_the_same_forces(friction, rng):
    """One physics in the plane: from the same states, one fast Euler step changes the velocities by the planar
    reference model's accelerations (:meth:`~wormsim.model.WormModel.motion`: the joints' springs and dampers
    driven by the wave, the ground, friction, stuck nodes, the rods) to first order in the step: the difference
    falls tenfold from 1e-7 s to 1e-8 s."""
    model = _model(**{"ground.friction": friction, "ground.mu0": 2000.0, "drive.A": 0.7, "body.N": 9})
    n = model.n_nodes
    stuck = (2, 5) if friction == "stickslip" else ()
    states = [(_random_planar_state(model, rng, stuck), 1.3 + 0.1 * trial) for trial in range(6)]

    def acceleration(t: float, y: np.ndarray, mode: np.ndarray) -> np.ndarray:
        # the planar model's slip modes carry the direction of sliding (the chain's carry it in its linearisation)
        mode = np.where(mode == SLIP_FORWARD, np.where(y[2 * n : 3 * n] < 0.0, SLIP_BACKWARD, SLIP_FORWARD), mode)
        return model.motion(t, y, mode).acceleration.ravel()

    assert_first_order_in_the_step(lambda y, t, h: _velocity_change(model, y, t, h), acceleration, states)


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("friction", ["stickslip", "smooth"])
def test_the_run_is_its_steps(friction, order):
    """The run (:func:`~wormsim.solvers.fast_step.chain_run`) is its loop around the step and bookkeeping only:
    stepping the workspace by hand through the shims gives the run's states and modes (to rounding: the shim is
    compiled apart from the run, so LLVM may fuse other multiply-adds), Euler throughout (``solver.order = 1``) or
    BDF2 after every step without a mode change and Euler after one (the run's rule, replayed here from the
    modes and the slides that reversed)."""
    model = _model(**{"ground.friction": friction})
    n = model.n_nodes
    y0 = model.initial_state()
    h, steps = 4e-3, 300
    out_y = np.zeros((steps // 50 + 1, y0.size))
    out_mode = np.zeros((steps // 50 + 1, n), dtype=np.int64)
    chain = chain_model(model)
    summary = fs.chain_run(
        fs.chain_workspace(chain),
        y0,
        chain.body,
        chain.const,
        fs.RunPlan(dt=h, n_steps=steps, order=order, window_start=0.0),
        fs.Samples(50, out_y, out_mode),
        np.zeros(y0.size),
    )
    assert summary.status == fs.STATUS_OK
    ws, chain = _loaded(model, y0, h)
    body = chain.body
    solves = 0
    restart = True
    bdf2_steps = 0
    for step in range(steps):
        t = step * h
        kernel_hooks.chain_prescribe(ws, t + h, body.base_lengths, body.vertical, body.lateral, body.stretch, 4)
        bdf2 = order == 2 and not restart
        bdf2_steps += bdf2
        report = _step(ws, chain, h, bdf2)
        changed = bool(np.any(ws.modes[fs.MODE_START] != ws.modes[fs.MODE]))
        restart = kernel_hooks.chain_step_ends(ws, chain.const) or changed
        solves += report.solves
        if (step + 1) % 50 == 0:
            k = (step + 1) // 50
            np.testing.assert_allclose(_state(ws), out_y[k, : 4 * n], rtol=1e-10, atol=1e-13)
            np.testing.assert_array_equal(ws.modes[fs.MODE], out_mode[k])
    assert solves == summary.linear_solves
    assert (bdf2_steps > steps // 2) == (order == 2)  # most steps are BDF2 steps when the order allows them
