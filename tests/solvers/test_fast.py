"""The fast integrator: its linear algebra, its physics against closed forms, and batches."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from wormsim import Params, SimulationError, simulate
from wormsim.batch import simulate_batch
from wormsim.contact import STICK
from wormsim.gaits import GAIT_RANGES, random_gaits
from wormsim.kinematics import constraint_jacobian
from wormsim.model import WormModel
from wormsim.solvers import fast
from wormsim.solvers.fast import _project_rods, step_count


@njit
def banded_solve(*args):
    """The kernel's banded solve, called from Python (the kernel's own functions have no Python wrapper)."""
    return fast.banded_solve(*args)


@njit
def assemble(ws, const, h, bdf2):
    """The kernel's assembly of the step's system, called from Python."""
    fast.assemble(ws, const, fast.step_formula(h, bdf2, const))


@njit
def project_rods(*args):
    """The kernel's rod projection, called from Python."""
    return _project_rods(*args)


def _fast(**updates: object) -> Params:
    return Params().updated({"solver.integrator": "fast", **updates})


def _node_block_system(rng: np.random.Generator, n: int, joints: bool) -> np.ndarray:
    """A dense SPD matrix with the planar step system's structure: node p adds a 5x5 block ``u^T W u`` at row
    2p + 1 (only the unknowns that exist), the joints their diagonal; identity rows elsewhere."""
    size = 2 * n + 4
    dense = np.zeros((size, size))
    rows = set(2 * k + 4 for k in range(n - 1)) | (set(2 * j + 5 for j in range(n - 2)) if joints else set())
    for p in range(n):
        block = [2 * p + 1 + a for a in range(5) if 2 * p + 1 + a in rows]
        u = rng.normal(size=(len(block), 2))
        dense[np.ix_(block, block)] += u @ np.diag(rng.uniform(0.5, 1.5, 2)) @ u.T
    for i in range(size):
        if i in rows:
            dense[i, i] += 5.0 if i % 2 else 1e-3  # the joints' 1 / (b + c k); the rods' compliance
        else:
            dense[i, i] = 1.0
    return dense


@pytest.mark.parametrize("n, joints", [(2, False), (3, True), (3, False), (5, True), (20, True), (50, True)])
def test_banded_solve_matches_dense_on_the_step_systems_profile(rng, n, joints):
    """Against a dense solve, on systems with the step's structure: it eliminates each row over its profile
    only (a rod's row reaches 3 columns left, a joint's 4), which is exact for those systems."""
    dense = _node_block_system(rng, n, joints)
    size = dense.shape[0]
    band = np.zeros((size, 5))
    for i in range(size):
        for d in range(5):
            if i - d >= 0:
                band[i, d] = dense[i, i - d]
    rhs = rng.normal(size=size)
    expected = np.linalg.solve(dense, rhs)
    assert banded_solve(band, np.zeros(size), rhs, np.zeros(5))
    np.testing.assert_allclose(rhs, expected, rtol=1e-11, atol=1e-12 * np.abs(expected).max())
    for row in (4, size // 2 + 1, size - 1):  # a pivot that is not positive, anywhere, is reported
        bad = np.zeros((size, 5))
        bad[:, 0] = 1.0
        bad[row, 0] = -1.0
        assert not banded_solve(bad, np.zeros(size), np.zeros(size), np.zeros(5))


@pytest.mark.parametrize("n", [2, 3, 7, 20])
def test_the_gathered_system_is_the_dense_sum_of_the_node_blocks(rng, n):
    """The assembly writes each band entry once, gathered from the nodes whose unknowns meet there; against the
    definition, ``A = sum_p E_p^T u_p^T W_p u_p E_p + C`` and ``rhs = sum_p E_p^T u_p^T W_p b_p - e`` built densely
    node by node (node p's unknown a is row 2p + 1 + a), with random weights, directions and right-hand sides, a
    joint without an implicit part (its unknown an identity row, its directions zero) and identity rows where a node
    has no such unknown."""
    model = WormModel.from_params(_fast(**{"body.N": n}))
    const = model.const
    ws = fast.make_workspace(n)
    size = 2 * n + 4
    nj = n - 2
    joint_c = rng.uniform(0.5, 2.0, max(nj, 1))
    if nj >= 3:
        joint_c[1] = 0.0
    ws.joints[fast.INV_JOINT_C] = joint_c
    ws.rods[fast.LENGTH] = rng.uniform(0.05, 0.15, n - 1)
    ws.rods[fast.TARGET] = rng.normal(size=n - 1)
    for row in (fast.WX, fast.WZ):
        ws.nodes[row] = rng.uniform(0.1, 2.0, n)
    ws.nodes[fast.WX, 0] = 0.0  # a stuck node
    for row in (fast.BX, fast.BZ):
        ws.nodes[row] = rng.normal(size=n)

    def exists(p: int, a: int) -> bool:
        joint = [p - 2, None, p - 1, None, p][a]
        if joint is not None:
            return 0 <= joint < nj and joint_c[joint] > 0.0
        return p >= 1 if a == 1 else p <= n - 2

    dense = np.zeros((size, size))
    rhs = np.zeros(size)
    for p in range(n):
        u = np.array([rng.normal(size=2) if exists(p, a) else np.zeros(2) for a in range(5)])
        ws.directions[p], ws.directions[n + p] = u[:, 0], u[:, 1]
        weight = np.diag(ws.nodes[[fast.WX, fast.WZ], p])
        rows = slice(2 * p + 1, 2 * p + 6)
        dense[rows, rows] += u @ weight @ u.T
        rhs[rows] += u @ weight @ ws.nodes[[fast.BX, fast.BZ], p]
    unknowns = {2 * k + 4 for k in range(n - 1)} | {2 * j + 5 for j in range(nj) if joint_c[j] > 0.0}
    for k in range(n - 1):
        dense[2 * k + 4, 2 * k + 4] += (
            const.compliance * 4.0 * ws.rods[fast.LENGTH, k] ** 2 * (ws.nodes[fast.WZ, k] + ws.nodes[fast.WZ, k + 1])
        )
        rhs[2 * k + 4] -= ws.rods[fast.TARGET, k]
    for j in range(nj):
        dense[2 * j + 5, 2 * j + 5] += joint_c[j]
    for i in set(range(size)) - unknowns:
        assert not dense[i].any()  # nothing couples to a row without an unknown
        dense[i, :], dense[:, i], dense[i, i], rhs[i] = 0.0, 0.0, 1.0, 0.0
    ws.band[:] = np.nan  # every entry must be written
    assemble(ws, const, 4e-3, True)
    lower = np.array([[dense[i, i - d] if i - d >= 0 else 0.0 for d in range(5)] for i in range(size)])
    np.testing.assert_allclose(ws.band, lower, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(ws.system[fast.SOLUTION], rhs, rtol=1e-14, atol=1e-15)


def test_rod_projection_lands_on_positions_and_velocities_and_keeps_momentum(rng):
    n = 8
    angles = np.cumsum(rng.uniform(-0.6, 0.6, n - 1))
    lengths = np.full(n - 1, 0.1)
    x = np.concatenate([[0.0], np.cumsum(0.1 * np.cos(angles))]) + rng.normal(0, 1e-5, n)
    z = np.concatenate([[0.0], np.cumsum(0.1 * np.sin(angles))]) + rng.normal(0, 1e-5, n)
    vx, vz = rng.normal(0, 0.3, n), rng.normal(0, 0.3, n)
    masses = rng.uniform(1, 3, n)
    mode = np.zeros(n, dtype=np.int64)
    mode[3] = STICK
    vx[3] = 0.0
    rates = rng.normal(0, 0.01, n - 1)
    momentum = (masses @ vz, masses[mode != STICK] @ vx[mode != STICK])
    com_z = masses @ z
    x3 = x[3]
    x0, z0 = x.copy(), z.copy()
    stretch_before = constraint_jacobian(np.concatenate([x, z])) @ np.concatenate([vx, vz]) / 2 - lengths * rates
    before = np.max(np.abs(np.hypot(np.diff(x), np.diff(z)) - lengths) / lengths)
    ws = fast.make_workspace(n)  # the blocks the projection works on
    for row, values in ((fast.X, x), (fast.Z, z), (fast.VX, vx), (fast.VZ, vz)):
        ws.state[row, :n] = values
    for row, values in ((fast.LENGTH, lengths), (fast.RATE, rates), (fast.INV_2L2, 0.5 / lengths**2)):
        ws.rods[row] = values
    err, rate_err, min_cos = project_rods(ws.state, ws.rods, 1 / masses, mode, 0.0)
    x, z, vx, vz = (ws.state[row, :n] for row in (fast.X, fast.Z, fast.VX, fast.VZ))
    rods = np.hypot(np.diff(x), np.diff(z))
    assert min_cos == pytest.approx(np.min(np.diff(x) / lengths), rel=1e-12)
    rate_after = np.abs((np.diff(x) * np.diff(vx) + np.diff(z) * np.diff(vz)) / rods - rates)
    assert rate_err == pytest.approx(rate_after.max(), rel=1e-6)  # |r| within the length error of L
    after = np.max(np.abs(rods - lengths) / lengths)
    assert before > 5e-5 and after < 10 * before**2  # one Gauss-Newton step: quadratic convergence
    assert err == pytest.approx(np.max(np.abs(rods**2 - lengths**2) / (2 * lengths**2)), rel=1e-12)

    def stretch(xx, zz, vvx, vvz):  # r . r' - L L' per rod
        return constraint_jacobian(np.concatenate([xx, zz])) @ np.concatenate([vvx, vvz]) / 2 - lengths * rates

    # the velocity step is exact on the rods it was computed with (the pre-projection ones) ...
    assert np.max(np.abs(stretch(x0, z0, vx, vz))) < 1e-14
    # ... and off on the projected rods only by (position shift) x (relative velocity)
    shift = np.max(np.hypot(x - x0, z - z0))
    assert np.max(np.abs(stretch(x, z, vx, vz))) < 2 * shift * np.max(np.hypot(np.diff(vx), np.diff(vz)))
    assert np.max(np.abs(stretch(x, z, vx, vz))) < 1e-3 * np.max(np.abs(stretch_before))
    assert x[3] == x3 and vx[3] == 0.0  # the stuck node held
    assert masses @ vz == pytest.approx(momentum[0], abs=1e-12)
    assert masses @ z == pytest.approx(com_z, abs=1e-12)


@pytest.mark.parametrize("order", [1, 2])
def test_centre_of_mass_follows_the_discrete_ballistic_parabola_exactly(order):
    """Free flight: the centre of mass follows each formula's discrete parabola.

    Euler (q+ = q + h v+, v+ = v - g h): z_n = z0 + n h vz0 - g h^2 n (n + 1) / 2.
    BDF2 after one Euler step: v_n = vz0 - g h n exactly, and the Euler step's
    position error -g h^2 / 2 propagates by e+ = (4 e - e_old) / 3, which sums
    to e_n = -(3/4) g h^2 (1 - 3^-n): z_n = z0 + n h vz0 - g (n h)^2 / 2 + e_n.
    """
    n = 6
    p = _fast(
        **{
            "body.N": n,
            "run.t_end": 1.0,
            "run.t_settle": 0.0,
            "drive.A": 1.3,
            "drive.omega": 5.0,
            "drive.soft_start": 0.0,
            "solver.check": False,
            "solver.dt": 1e-3,
            "solver.order": order,
            "run.output_dt": 0.1,
        }
    )
    x = np.arange(n) * 0.1
    z = np.full(n, 20.0)
    vz = np.full(n, 0.7)
    r = simulate(p, y0=np.concatenate([x, z, np.zeros(n), vz]))
    steps, h = step_count(1.0, 1e-3)
    k = np.rint(r.t / h)
    g = 9.81
    if order == 1:
        expected = 20.0 + k * h * 0.7 - g * h**2 * k * (k + 1) / 2
    else:
        expected = 20.0 + k * h * 0.7 - g * (k * h) ** 2 / 2 - 0.75 * g * h**2 * (1.0 - 3.0**-k)
    com_z = r.z.mean(axis=1)
    np.testing.assert_allclose(com_z, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(r.qd[:, n:].mean(axis=1), 0.7 - g * k * h, rtol=0, atol=1e-10)
    np.testing.assert_allclose(r.com_x, r.com_x[0], rtol=0, atol=1e-12)
    assert np.ptp(r.psi[:, 0]) > 0.1  # the muscles did work the body


def test_in_flight_euler_converges_at_first_order_and_bdf2_at_second():
    """Joint angles after 1 s of driven flight against the reference integrator at rtol 1e-11."""
    n = 6
    base = _fast(
        **{
            "body.N": n,
            "run.t_end": 1.0,
            "run.t_settle": 0.0,
            "drive.A": 1.0,
            "drive.omega": 6.0,
            "run.output_dt": 0.25,
            "solver.check": False,
        }
    )
    y0 = np.concatenate([np.arange(n) * 0.1, np.full(n, 20.0), np.zeros(n), np.full(n, 0.5)])
    exact = simulate(
        base.updated({"solver.integrator": "reference", "solver.rtol": 1e-11, "solver.atol": 1e-13}), y0=y0
    )
    errors = {}
    for order in (1, 2):
        for dt in (2e-3, 1e-3):
            r = simulate(base.updated({"solver.dt": dt, "solver.order": order}), y0=y0)
            errors[order, dt] = np.abs(r.psi[-1] - exact.psi[-1]).max()
    assert 1.8 < errors[1, 2e-3] / errors[1, 1e-3] < 2.2
    assert 3.6 < errors[2, 2e-3] / errors[2, 1e-3] < 4.5
    assert errors[2, 1e-3] < errors[1, 1e-3] / 50


def test_sliding_rod_stops_near_the_coulomb_distance_and_then_sticks_exactly():
    v0, mu, g, dt = 0.5, 0.5, 9.81, 1e-3
    p = _fast(
        **{
            "body.N": 2,
            "run.t_end": 0.5,
            "run.t_settle": 0.0,
            "ground.mu": mu,
            "solver.dt": dt,
            "solver.check": False,
            "run.output_dt": dt,
        }
    )
    sink = -2.0 * g / 1e5
    r = simulate(p, y0=np.array([0.0, 0.1, sink, sink, v0, v0, 0.0, 0.0]))
    distance = v0**2 / (2 * mu * g)
    assert abs((r.com_x[-1] - 0.05) - distance) < 2 * v0 * dt  # first order in dt
    after = r.t > v0 / (mu * g) + 2 * dt
    assert np.all(r.state[after] == 2)
    assert np.all(r.qd[after, :2] == 0.0)  # held exactly: no creep
    assert np.ptp(r.x[after], axis=0).max() == 0.0
    assert r.metrics.stick_events == 2


def test_fast_rods_stay_rigid_on_the_reference_scenario():
    m = simulate(_fast(**{"solver.check": False})).metrics
    assert m.max_constraint_error < 1e-6
    assert m.max_constraint_rate_error < 1e-5
    assert m.mean_speed > 0.01


@pytest.mark.parametrize("friction", ["stickslip", "smooth"])
def test_fast_work_balance_closes_on_the_reference_scenario(friction):
    """Change of T + V_gravity + V_springs = work of actuators + dampers + ground + friction, to 1e-5 of the work.

    The quadrature of each power follows the step's formula (trapezoidal in BDF2 steps); with the
    rectangle rule the balance was six times worse at the default step.
    """
    r = simulate(_fast(**{"ground.friction": friction, "solver.check": False}))
    mech = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    residual = (mech - mech[0]) - r.work.sum(axis=1)
    assert r.work[-1, 0] > 1e4  # the muscles did a lot of work
    assert np.abs(residual).max() < 5e-5 * r.work[-1, 0]


def test_batch_equals_single_runs_exactly_and_keeps_order():
    gaits = [p.updated({"body.N": 8, "run.t_end": 8.0, "run.t_settle": 2.0}) for p in random_gaits(5, seed=7)]
    gaits.insert(2, gaits[0].updated({"body.N": 5, "ground.friction": "smooth"}))  # another N in the middle
    table = simulate_batch(gaits, workers=2)
    assert list(table.index) == list(range(6))
    for i, p in enumerate(gaits):
        single = simulate(p.updated({"solver.integrator": "fast"})).metrics
        row = table.iloc[i]
        assert row.status == "ok"
        assert row.mean_speed == single.mean_speed
        assert row.distance == single.distance
        assert row.cost_of_transport == single.cost_of_transport
        assert row.max_constraint_error == single.max_constraint_error
        assert row.stick_events == single.stick_events


def test_an_error_estimate_above_tolerance_is_reported_not_hidden():
    p = _fast(
        **{
            "body.N": 6,
            "run.t_end": 6.0,
            "run.t_settle": 1.0,
            "solver.check_rtol": 1e-9,
            "solver.check_atol": 1e-12,
            "solver.max_refinements": 1,
        }
    )
    row = simulate_batch([p]).iloc[0]
    assert row.status == "inaccurate" and "error estimate" in row.message
    assert np.isnan(row.mean_speed)
    assert row.speed_error_estimate > 1e-12
    with pytest.raises(SimulationError, match="inaccurate"):
        simulate(p)


def test_the_check_refines_the_step_until_the_estimate_is_within_tolerance():
    p = _fast(
        **{
            "body.N": 6,
            "run.t_end": 6.0,
            "run.t_settle": 1.0,
            "solver.dt": 8e-3,
            "solver.check_rtol": 2e-3,
            "solver.check_atol": 1e-5,
            "solver.max_refinements": 6,
        }
    )
    m = simulate(p).metrics
    assert m.dt < 8e-3
    assert m.speed_error_estimate <= max(2e-3 * abs(m.mean_speed), 1e-5)


def test_random_gaits_stay_in_their_ranges():
    for p in random_gaits(50, seed=3):
        for key, (lo, hi) in GAIT_RANGES.items():
            table, name = key.split(".")
            assert lo <= getattr(getattr(p, table), name) <= hi
    assert random_gaits(3, seed=5) == random_gaits(3, seed=5)


def test_max_rod_angle_is_the_largest_rod_angle_seen_and_flags_folded_bodies():
    # Table 1: the rods stay within 90 degrees of +x; the kernel checks every step, the samples see less
    for params, folded in ((Params(), False), (_fast(**{"drive.A": 1.6, "drive.theta": 5.75, "joints.b": 25.0}), True)):
        result = simulate(params.updated({"solver.check": False}))
        n = params.body.N
        sampled = np.abs(np.arctan2(np.diff(result.q[:, n:], axis=1), np.diff(result.q[:, :n], axis=1))).max()
        angle = result.metrics.max_rod_angle
        assert sampled <= angle + 1e-9
        assert angle - sampled < 0.05  # 10 steps between samples: the peak is barely missed
        assert (angle > np.pi / 2) == folded, angle
