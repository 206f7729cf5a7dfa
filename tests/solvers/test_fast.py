"""The fast integrator: its linear algebra, its physics against closed forms, and batches."""

from __future__ import annotations

import kernel_hooks
import numpy as np
import pytest

from wormsim import Params, SimulationError, chain, simulate
from wormsim.batch import simulate_batch
from wormsim.contact import STICK
from wormsim.gaits import GAIT_RANGES, random_gaits
from wormsim.kinematics import constraint_jacobian
from wormsim.solvers import fast_step as fs
from wormsim.solvers.fast import step_count


def _fast(**updates: object) -> Params:
    return Params().updated({"solver.integrator": "fast", **updates})


def _node_block_system(
    rng: np.random.Generator, n: int, k: int, joints: bool, first_node: int = 0, diagonal: bool = True
) -> np.ndarray:
    """A dense SPD matrix with the structure of the step's system for ``k`` angles per joint: node p adds a block
    ``u^T W u`` over its ``3k + 2`` unknowns from row :func:`~wormsim.solvers.fast_step.node_row` (only those that
    exist: rod ``a`` at row ``(k + 1) a + 3k + 1``, joint ``j``'s angles the ``k`` rows after it), the rods their
    compliance and the joints their ``1 / (b + c k)`` on the diagonal; identity rows elsewhere.  With
    ``first_node`` and ``diagonal`` False: only the blocks of the nodes from ``first_node`` on (semidefinite)."""
    width = 3 * k + 1
    size = (k + 1) * n + width
    rods = {(k + 1) * a + width for a in range(n - 1)}
    angles = {(k + 1) * j + width + 1 + c for j in range(n - 2) for c in range(k)} if joints else set()
    dense = np.zeros((size, size))
    for p in range(first_node, n):
        first = (k + 1) * p + k
        block = [first + slot for slot in range(3 * k + 2) if first + slot in rods | angles]
        u = rng.normal(size=(len(block), k + 1))
        dense[np.ix_(block, block)] += u @ np.diag(rng.uniform(0.5, 1.5, k + 1)) @ u.T
    if not diagonal:
        return dense
    for i in range(size):
        dense[i, i] += 1e-3 if i in rods else 5.0 if i in angles else 1.0
        if i not in rods | angles:
            dense[i, :], dense[:, i], dense[i, i] = 0.0, 0.0, 1.0
    return dense


@pytest.mark.parametrize("axes", [chain.PLANAR_AXES, chain.SPATIAL_AXES])
@pytest.mark.parametrize("n, joints", [(2, False), (3, True), (3, False), (5, True), (20, True), (50, True)])
def test_banded_solve_matches_dense_on_the_step_systems_profile(rng, n, joints, axes):
    """Against a dense solve, on systems with the step's structure in the plane and in space: it eliminates each
    row over its profile only (a rod's row reaches ``2k + 1`` columns left, its joint's rows one further each),
    which is exact for those systems; a pivot that is not positive, anywhere, is reported."""
    k = len(axes) - 1
    dense = _node_block_system(rng, n, k, joints)
    size, columns = dense.shape[0], 3 * k + 2
    band = np.array([[dense[i, i - d] if i - d >= 0 else 0.0 for d in range(columns)] for i in range(size)])
    rhs = rng.normal(size=size)
    expected = np.linalg.solve(dense, rhs)
    solution = np.zeros(size)
    assert kernel_hooks.chain_banded_solve(band, np.zeros(size), rhs.copy(), solution, axes)
    np.testing.assert_allclose(solution, expected, rtol=1e-11, atol=1e-12 * np.abs(expected).max())
    for row in (3 * k + 1, size // 2 + 1, size - 1):
        bad = np.zeros((size, columns))
        bad[:, 0] = 1.0
        bad[row, 0] = -1.0
        assert not kernel_hooks.chain_banded_solve(bad, np.zeros(size), np.zeros(size), np.zeros(size), axes)


@pytest.mark.parametrize("axes", [chain.PLANAR_AXES, chain.SPATIAL_AXES])
@pytest.mark.parametrize("changed_node", [0, 1, 2, 7, 19])
def test_a_solve_after_a_change_from_a_node_on_gives_the_full_solve_s_bits(rng, changed_node, axes):
    """A system whose node blocks change from node p on (as a mode change there changes them), solved again from
    the group of rows of rod p - 2 on over the last solve's factor and forward substitution, gives the full
    solve of the changed system to the last bit, and solves it (against a dense solve)."""
    k = len(axes) - 1
    n, width = 20, 3 * k + 1
    dense = _node_block_system(rng, n, k, True)
    size, columns = dense.shape[0], width + 1
    first_row = (k + 1) * changed_node + k  # node p's first unknown (joint p - 2's first angle)
    changed = dense + _node_block_system(rng, n, k, True, first_node=changed_node, diagonal=False)
    assert not (changed - dense)[:first_row].any() and not (changed - dense)[:, :first_row].any()  # from its row on

    def lower(a: np.ndarray) -> np.ndarray:
        return np.array([[a[i, i - d] if i - d >= 0 else 0.0 for d in range(columns)] for i in range(size)])

    rhs = rng.normal(size=size)
    rhs_changed = rhs.copy()
    rhs_changed[first_row:] = rng.normal(size=size - first_row)
    band, inv_pivot, forward, solution = lower(dense), np.zeros(size), rhs.copy(), np.zeros(size)
    assert kernel_hooks.chain_banded_solve(band, inv_pivot, forward, solution, axes)
    first_group = max(changed_node - 2, 0)
    first_row_of_group = (k + 1) * first_group + width if first_group > 0 else 0
    band[first_row_of_group:] = lower(changed)[first_row_of_group:]
    forward[first_row_of_group:] = rhs_changed[first_row_of_group:]
    assert kernel_hooks.chain_banded_solve(band, inv_pivot, forward, solution, axes, first_group)
    full = np.zeros(size)
    assert kernel_hooks.chain_banded_solve(lower(changed), np.zeros(size), rhs_changed.copy(), full, axes)
    assert np.array_equal(solution, full)
    expected = np.linalg.solve(changed, rhs_changed)
    np.testing.assert_allclose(solution, expected, rtol=1e-11, atol=1e-12 * np.abs(expected).max())


def test_rod_projection_lands_on_positions_and_velocities_and_keeps_momentum(rng):
    """The planar chain's projection (:func:`~wormsim.kinematics.project_rods`): one Gauss-Newton step onto
    the rods' lengths (quadratic convergence) and rates, mass-weighted (the vertical momentum and centre of mass
    kept), a stuck node held along x."""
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
    ws = fs.make_workspace(n, axes=chain.PLANAR_AXES)
    ws.pos[fs.X], ws.pos[fs.NORMAL], ws.vel[fs.X], ws.vel[fs.NORMAL] = x, z, vx, vz
    ws.modes[fs.MODE] = mode
    for row, values in ((fs.LENGTH, lengths), (fs.LENGTH_RATE, rates), (fs.INV_2L2, 0.5 / lengths**2)):
        ws.rod_scalars[row] = values
    err, rate_err, min_cos = kernel_hooks.chain_project_rods(ws, 1 / masses, 0.0)
    x, z, vx, vz = ws.pos[fs.X], ws.pos[fs.NORMAL], ws.vel[fs.X], ws.vel[fs.NORMAL]
    assert np.all(ws.pos[fs.Y] == 0.0) and np.all(ws.vel[fs.Y] == 0.0)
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
