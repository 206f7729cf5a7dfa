"""The planar fast step on its own (:func:`wormsim.solvers.fast.planar_step`, through its test shims)."""

from __future__ import annotations

import kernel_hooks
import numpy as np
import pytest

from wormsim import Params
from wormsim.contact import STICK
from wormsim.forces import joint_forces
from wormsim.kinematics import joint_angles
from wormsim.model import WormModel
from wormsim.solvers import fast


def _model(**updates: object) -> WormModel:
    return WormModel.from_params(Params().updated({"solver.integrator": "fast", **updates}))


def _loaded(model: WormModel, y: np.ndarray, h: float, t: float = 0.0) -> fast.PlanarWorkspace:
    ws = fast.make_workspace(model.n_nodes)
    fast.load_workspace(ws, y, model.masses, model.const, h)
    kernel_hooks.planar_prescribe(ws, t, model.base_lengths, model.prescribed, fast.PSI0)
    kernel_hooks.planar_prescribe(ws, t + h, model.base_lengths, model.prescribed, fast.PSI0N)
    return ws


def _state(ws: fast.PlanarWorkspace, n: int) -> np.ndarray:
    s = ws.state
    return np.concatenate([s[fast.X, :n], s[fast.Z, :n], s[fast.VX, :n], s[fast.VZ, :n]])


@pytest.mark.parametrize("bdf2", [False, True])
def test_a_worm_resting_at_its_static_sinkage_stays_at_rest(bdf2):
    """Without a drive the straight worm at z = -m g / k_g is in equilibrium: gravity on the ground spring, the
    joints straight, every node stuck; one step (either formula, the history equal to the state) keeps it."""
    model = _model(**{"drive.A": 0.0, "drive.c": 0.0})
    y = model.initial_state()
    n = model.n_nodes
    ws = _loaded(model, y, 4e-3)
    assert np.all(ws.modes[fast.MODE] == STICK)
    report = kernel_hooks.planar_step(ws, model.masses, model.const, 4e-3, bdf2)
    assert report.status == fast.STATUS_OK and report.settled and report.solves == 1
    np.testing.assert_allclose(_state(ws, n)[: 2 * n], y[: 2 * n], rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(_state(ws, n)[2 * n :], 0.0, atol=1e-13)
    assert np.all(ws.modes[fast.MODE] == STICK)
    # no net friction holds it (how the rods share the stuck nodes' horizontal forces is statically indeterminate)
    assert abs(ws.nodes[fast.FRICTION].sum()) < 1e-12
    assert report.actuator_power == 0.0 and report.length_error < 1e-15


def test_the_euler_steps_explicit_forces_are_the_reference_models_at_the_same_state(rng):
    """In an Euler step the joints are linearised about the state itself: the step's explicit forces are gravity
    and the reference model's joint forces (:func:`wormsim.forces.joint_forces`) of the spring torques
    ``k (psi(q) - psi0(t + h))``, with the reference model's angles; the damper and the ``G v+`` part are
    implicit."""
    model = _model(**{"body.N": 9, "drive.A": 0.7})
    n = model.n_nodes
    angles = np.cumsum(rng.uniform(-0.7, 0.7, n - 1))
    x = np.concatenate([[0.0], np.cumsum(0.1 * np.cos(angles))])
    z = 5.0 + np.concatenate([[0.0], np.cumsum(0.1 * np.sin(angles))])  # in the air
    y = np.concatenate([x, z, rng.normal(0, 0.2, n), rng.normal(0, 0.2, n), np.zeros(5)])
    h, t = 4e-3, 1.3
    ws = _loaded(model, y, h, t)
    kernel_hooks.planar_step(ws, model.masses, model.const, h, False)
    q = np.concatenate([x, z])
    psi0 = model.prescribed_at(t + h)[3]
    torques = model.const.stiffness * (joint_angles(q) - psi0)
    expected = joint_forces(q, torques)
    expected[n:] += model.masses * model.const.gravity[1]
    np.testing.assert_allclose(ws.nodes[fast.FX], expected[:n], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ws.nodes[fast.FZ], expected[n:], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ws.joints[fast.PSI, : n - 2], joint_angles(q), rtol=0.0, atol=1e-14)


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("friction", ["stickslip", "smooth"])
def test_the_run_is_its_steps(friction, order):
    """The run (:func:`fast.planar_run`) is its loop around the step and bookkeeping only: stepping the workspace
    by hand through the shims gives the run's states and modes (to rounding: the shim is compiled apart from the
    run, so LLVM may fuse other multiply-adds), Euler throughout (``solver.order = 1``) or BDF2 after every step
    without a mode change and Euler after one (the run's rule, replayed here from the modes)."""
    model = _model(**{"ground.friction": friction})
    n = model.n_nodes
    y0 = model.initial_state()
    h, steps = 4e-3, 300
    out_y = np.zeros((steps // 50 + 1, y0.size))
    out_mode = np.zeros((steps // 50 + 1, n), dtype=np.int64)
    summary = fast.planar_run(
        fast.make_workspace(n),
        y0,
        fast.PlanarBody(model.masses, model.base_lengths, model.prescribed),
        model.const,
        fast.RunPlan(dt=h, n_steps=steps, order=order, window_start=0.0),
        fast.Samples(50, out_y, out_mode),
        np.zeros(y0.size),
    )
    assert summary.status == fast.STATUS_OK
    ws = _loaded(model, y0, h)
    solves = 0
    restart = True
    bdf2_steps = 0
    for step in range(steps):
        t = step * h
        kernel_hooks.planar_prescribe(ws, t + h, model.base_lengths, model.prescribed, fast.PSI0N)
        bdf2 = order == 2 and not restart
        bdf2_steps += bdf2
        report = kernel_hooks.planar_step(ws, model.masses, model.const, h, bdf2)
        restart = bool(np.any(ws.modes[fast.MODE_START] != ws.modes[fast.MODE]))
        solves += report.solves
        if (step + 1) % 50 == 0:
            k = (step + 1) // 50
            np.testing.assert_allclose(_state(ws, n), out_y[k, : 4 * n], rtol=1e-10, atol=1e-13)
            np.testing.assert_array_equal(ws.modes[fast.MODE], out_mode[k])
    assert solves == summary.linear_solves
    assert (bdf2_steps > steps // 2) == (order == 2)  # most steps are BDF2 steps when the order allows them
