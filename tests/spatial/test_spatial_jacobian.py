"""The spatial state Jacobian from banded pieces (wormsim.spatial.jacobian) against plain differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wormsim import Params
from wormsim.contact import AIR, SLIP_FORWARD, STICK
from wormsim.dynamics import inverse_masses
from wormsim.rods import schur_complement, solve_tridiagonal
from wormsim.spatial.jacobian import (
    COLUMNS,
    GROUP_SPACING,
    banded_blocks,
    factor_newton,
    solve_newton,
)
from wormsim.spatial.model import motion_at, spatial_derivative
from wormsim.spatial.worm import SpatialWorm, difference_jacobian

N_NODES = 13  # more than two groups of GROUP_SPACING nodes, so that grouped columns are really shared
MODES = {"stickslip": [AIR, SLIP_FORWARD, STICK], "smooth": [AIR, SLIP_FORWARD]}
SNAKE = {
    "body.N": N_NODES,
    "body.L": 0.1,
    "body.m": 2.0,
    "drive.A": 0.3,  # a vertical wave too: both bending planes loaded
    "drive.omega": math.pi,
    "drive_lateral.A": 0.4,
    "drive_lateral.theta": 2 * math.pi / 12,
    "joints.k_lateral": 5000.0,
    "joints.b_lateral": 5.0,
    "ground.mu": 0.11,
    "ground.mu_backward": 0.14,
    "ground.mu_lateral": 0.19,
    "ground.v_eps": 1e-2,  # smooth friction's tanh resolved by the differences' steps
}


def _worm(friction: str, **updates: object) -> SpatialWorm:
    return SpatialWorm.from_params(Params().updated({**SNAKE, "ground.friction": friction, **updates}))


def _random_state(worm: SpatialWorm, mode: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A chain bent in both planes on its rods, airborne nodes a few mm up, nodes in contact 0.1 mm down, random
    velocities (the stuck nodes at rest in the ground plane) and axis memories off the axes they give the sign of."""
    n = worm.n_nodes
    yaw = 0.7 + np.cumsum(rng.uniform(-0.3, 0.3, n - 1))
    pitch = rng.uniform(-0.15, 0.15, n - 1)
    rods = worm.base_lengths * np.stack([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), np.sin(pitch)])
    pos = np.concatenate([np.zeros((3, 1)), np.cumsum(rods, axis=1)], axis=1)
    pos[2] = np.where(mode == AIR, 3e-3, -1e-4) + rng.uniform(0.0, 1e-5, n)  # heights set per node: rods stretch
    vel = rng.normal(0.0, 0.3, (3, n))
    vel[2][mode != AIR] = rng.uniform(-1e-2, 0.0, np.count_nonzero(mode != AIR))  # sinking: F_n > 0
    vel[:2, mode == STICK] = 0.0
    memory = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros(n - 1)]) + rng.normal(0.0, 0.2, (3, n - 1))
    y = np.zeros(worm.state_size)
    y[: 3 * n], y[3 * n : 6 * n] = pos.ravel(), vel.ravel()
    y[6 * n : worm.quadrature_start] = memory.ravel()
    return y


def _central_jacobian(worm: SpatialWorm, t: float, y: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """Dense ``d(dy/dt)/dy``: central differences of the compiled right-hand side, Richardson-extrapolated."""

    def central(step: float) -> np.ndarray:
        jac = np.zeros((y.size, y.size))
        for j in range(worm.quadrature_start):
            h = step * max(1.0, abs(y[j]))
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            jac[:, j] = (worm.derivative(t, yp, mode) - worm.derivative(t, ym, mode)) / (2 * h)
        return jac

    return (4.0 * central(5e-6) - central(1e-5)) / 3.0


def _cases() -> list[tuple[str, int]]:
    return [(friction, seed) for friction in MODES for seed in range(3)]


def _mode(friction: str, seed: int) -> np.ndarray:
    """Every mode present, no two stuck nodes side by side (a rod between two stuck nodes lying flat is held along
    z only: the statically indeterminate case, whose multipliers the compliance alone determines)."""
    modes = MODES[friction]
    mode = np.array([modes[(k + seed) % len(modes)] for k in range(N_NODES)], dtype=np.int64)
    assert set(mode) == set(modes)
    return mode


@pytest.mark.parametrize(("friction", "seed"), _cases())
def test_banded_jacobian_matches_the_dense_differences_in_every_contact_mode(friction, seed):
    """The Jacobian of 54 grouped differences and the Schur structure equals the plain dense forward difference
    (one right-hand side per coordinate) and central differences, on bent, moving chains with airborne,
    sliding and (Coulomb) stuck nodes; on rheonomic rods for one seed."""
    rng = np.random.default_rng(seed)
    updates = {"body.peristalsis_amplitude": 0.1, "body.peristalsis_omega": 3.0} if seed == 2 else {}
    worm = _worm(friction, **updates)
    mode = _mode(friction, seed)
    t = 2.7
    y = _random_state(worm, mode, rng)
    got = worm.jacobian(t, y, mode)
    dense = difference_jacobian(t, y, worm.body, mode, worm.const)
    central = _central_jacobian(worm, t, y, mode)
    k = worm.quadrature_start  # the works' rows are left zero (nothing depends on the works)
    assert np.all(got[k:] == 0.0) and np.all(got[:, k:] == 0.0)
    scale = np.abs(central[:k, :k]).max(axis=1, keepdims=True) + 1.0  # per row: entries span 1 to 1e6
    assert np.abs(central[:k, :k]).max() > 1e4  # the ground's and joints' stiff entries are there
    # forward differences of step 1e-8: truncation and rounding ~1e-7 of the row's scale, for both
    dense_error = np.abs(dense[:k, :k] - central[:k, :k]) / scale
    got_error = np.abs(got[:k, :k] - central[:k, :k]) / scale
    assert got_error.max() <= 1e-5
    assert got_error.max() <= 3.0 * dense_error.max() + 1e-9
    assert np.all(np.abs(got[:k, :k] - dense[:k, :k]) <= 1e-5 * scale)
    # the coupling through S^-1 is there: accelerations depend on positions beyond the band of h (4+ nodes away)
    n = worm.n_nodes
    node = np.arange(k) % n
    far = np.abs(node[3 * n : 6 * n, None] - node[None, : 3 * n]) >= 4
    assert (np.abs(got[3 * n : 6 * n, : 3 * n]) / scale[3 * n : 6 * n])[far].max() > 1e-3


@pytest.mark.parametrize("friction", list(MODES))
def test_the_pieces_reproduce_the_model_s_multipliers_and_accelerations(friction):
    """S and h_lam of the pieces solve the model's multipliers: at the unperturbed state, the Schur complement
    applied to the model's multipliers gives the right-hand side that the accelerations of a zero-multiplier
    state imply (eq. 18), and the accelerations are h at those multipliers."""
    rng = np.random.default_rng(7)
    worm = _worm(friction)
    mode = _mode(friction, 1)
    t = 1.3
    y = _random_state(worm, mode, rng)
    args = (worm.body, mode, worm.const)
    motion = motion_at(t, y, *args)
    n = worm.n_nodes
    pos = y[: 3 * n].reshape(3, n)
    inv_mass = inverse_masses(worm.masses, mode, 3)
    lengths = worm.prescribed_at(t)[0]
    lower, diag, upper = schur_complement(pos, inv_mass, lengths, worm.const.compliance)
    # the model's rod_multipliers solves S lam = rhs; recompute rhs from S and lam, and lam back from it
    s_lam = diag * motion.multipliers
    s_lam[1:] += lower[1:] * motion.multipliers[:-1]
    s_lam[:-1] += upper[:-1] * motion.multipliers[1:]
    np.testing.assert_allclose(solve_tridiagonal(lower, diag, upper, s_lam), motion.multipliers, rtol=1e-10)
    blocks = banded_blocks(t, y, *args)
    h_lam, s_diag = blocks[3], blocks[5]
    np.testing.assert_array_equal(s_diag, diag)
    # h_lam is -W phi_q^T: zero along x, y of stuck nodes; the constraint force 2 (r_{k-1} lam_{k-1} - r_k lam_k)
    rods = np.diff(pos, axis=1)
    k = int(np.flatnonzero(mode != STICK)[1])
    np.testing.assert_allclose(h_lam[k, :, 0], -2.0 * inv_mass[:, k] * rods[:, k - 1], rtol=1e-14)
    for k in np.flatnonzero(mode == STICK):
        assert np.all(h_lam[k, :2] == 0.0)
    # accelerations of the derivative are the model's
    np.testing.assert_array_equal(spatial_derivative(t, y, *args)[3 * n : 6 * n], motion.acceleration.ravel())


def test_the_jacobian_takes_a_fixed_number_of_right_hand_sides(monkeypatch):
    """9 coordinates per node times GROUP_SPACING groups, whatever N (the dense difference took 9N - 3): the
    residuals evaluated 1 + 54 times (the unperturbed state, then the grouped differences) for N = 8 and 40 alike,
    counted in banded_blocks' Python form (the compiled one's pieces to rounding), and the Jacobian the dense
    difference's."""
    from wormsim.spatial import jacobian as module

    compiled = module.local_residuals
    calls = []

    def counted(*args):
        calls.append(args[0])
        return compiled(*args)

    for n in (8, 40):
        worm = SpatialWorm.from_params(Params().updated({**SNAKE, "body.N": n, "ground.friction": "smooth"}))
        rng = np.random.default_rng(n)
        mode = np.full(n, SLIP_FORWARD, dtype=np.int64)
        y = _random_state(worm, mode, rng)
        jac = worm.jacobian(0.5, y, mode)
        dense = difference_jacobian(0.5, y, worm.body, mode, worm.const)
        k = worm.quadrature_start
        scale = np.abs(dense[:k, :k]).max(axis=1, keepdims=True) + 1.0
        assert np.all(np.abs(jac[:k, :k] - dense[:k, :k]) <= 1e-5 * scale)
        blocks = banded_blocks(0.5, y, worm.body, mode, worm.const)
        calls.clear()
        with monkeypatch.context() as patch:  # only around the Python call: nothing compiles against the wrapper
            patch.setattr(module, "local_residuals", counted)
            counted_blocks = banded_blocks.py_func(0.5, y, worm.body, mode, worm.const)
        assert len(calls) == 1 + COLUMNS * GROUP_SPACING == 55, n
        for got, expected in zip(counted_blocks, blocks, strict=True):
            np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize(("friction", "seed"), _cases())
def test_banded_newton_solves_equal_dense_solves(friction, seed):
    """``(a I - b J) x = r`` through the reduced banded system (positions eliminated, per node x', y', z' and the
    rod's multiplier; memories and works recovered) equals numpy's dense solve with the dense Jacobian, for a
    Radau-like real shift, a complex one and a BDF-like ``I - c J``."""
    rng = np.random.default_rng(seed)
    worm = _worm(friction)
    mode = _mode(friction, seed)
    t = 0.4
    y = _random_state(worm, mode, rng)
    blocks = worm.jacobian_blocks(t, y, mode)
    jac = worm.jacobian(t, y, mode)
    assert np.all(blocks[0][..., 6:] == 0.0)  # no rod vertical: the forces do not depend on the memories
    for a, b in ((3.6e3, 1.0), (2.6e3 + 1.7e3j, 1.0), (1.0, 2e-4)):
        rhs = rng.normal(size=y.size)
        got = solve_newton(factor_newton(a, b, blocks, y.size), rhs)
        expected = np.linalg.solve(a * np.eye(y.size) - b * jac, rhs)
        assert np.abs(got - expected).max() <= 1e-10 * np.abs(expected).max()
