"""The fast integrator's spatial step: the planar step as its special case, the reference integrator, closed
forms, symmetries and the energy balance."""

from __future__ import annotations

import math

import kernel_hooks
import numpy as np
import pytest
from conftest import SNAKE as SNAKE_GAIT
from conftest import assert_first_order_in_the_step, assert_metrics_match_samples, pushed

from wormsim import Params, chain, simulate, simulate_metrics
from wormsim.gaits import random_gaits
from wormsim.model import WormModel
from wormsim.result import Result
from wormsim.solvers.base import window_start
from wormsim.solvers.fast import FastSettings, run_fast
from wormsim.solvers.fast_step import STATUS_OK
from wormsim.spatial.worm import SpatialWorm

SHORT = {"run.t_end": 14.0, "run.t_settle": 4.0}
PLANAR_CASES = [Params(), *(p.updated(SHORT) for p in random_gaits(20, seed=2026))]
"""The reference scenario and the 20 random gaits of the planar accuracy tests (tumbling ones among them)."""


def _window(params: Params) -> float:
    return window_start(params.run.t_end, params.run.settling_time, params.drive.omega)


@pytest.mark.parametrize("friction", ["stickslip", "smooth"])
def test_planar_configs_through_the_spatial_step_give_the_planar_step_s_numbers(friction):
    """Mean speed and distance to 1e-9, the same events, and y = 0 throughout: one physics in 2-D and 3-D."""
    for case, params in enumerate(PLANAR_CASES):
        params = params.updated({"ground.friction": friction})
        ws, settings = _window(params), FastSettings.from_params(params)
        planar = WormModel.from_params(params)
        spatial = SpatialWorm.from_params(params)
        a = run_fast(planar, planar.initial_state(), params.run.t_end, ws, settings)[0]
        b, _, _, _, y_end = run_fast(spatial, spatial.initial_state(), params.run.t_end, ws, settings)
        assert (a.status, b.status) == (STATUS_OK, STATUS_OK), case
        assert b.dt == a.dt, case
        n = spatial.n_nodes
        assert np.all(y_end[n : 2 * n] == 0.0) and np.all(y_end[4 * n : 5 * n] == 0.0), case  # y, y'
        va = a.run.com_end[0] - a.run.com_window_start[0]
        vb = b.run.com_end[0] - b.run.com_window_start[0]
        assert vb == pytest.approx(va, rel=1e-9, abs=1e-12), case
        assert b.run.com_end[0] - b.run.com_start[0] == pytest.approx(a.run.com_end[0] - a.run.com_start[0], rel=1e-9)
        assert a.run.com_end[1] == 0.0, case
        assert (b.run.stick_events, b.run.slip_events, b.run.contact_switches) == (
            a.run.stick_events,
            a.run.slip_events,
            a.run.contact_switches,
        ), case
        assert b.run.actuator_work == pytest.approx(a.run.actuator_work, rel=1e-8), case


def spatial_gaits(count: int, seed: int, friction: str = "smooth") -> list[Params]:
    """Random spatial gaits on 8 nodes: lateral and vertical waves, direction-dependent friction (``smooth``, or
    ``stickslip`` with static coefficients 15/11 of the kinetic ones)."""
    rng = np.random.default_rng(seed)
    gaits = []
    for _ in range(count):
        updates = {
            "body.N": 8,
            "drive.omega": rng.uniform(math.pi / 2, 2 * math.pi),
            "drive.A": rng.uniform(0.0, 0.3),
            "drive.theta": rng.uniform(0.3, 1.2),
            "drive_lateral.A": rng.uniform(0.2, 0.7),
            "drive_lateral.theta": rng.uniform(0.4, 1.2),
            "drive_lateral.phase": rng.uniform(0.0, 2 * math.pi),
            "drive_lateral.c": rng.uniform(-0.1, 0.1),
            "joints.k_lateral": rng.uniform(300.0, 3000.0),
            "joints.b_lateral": 5.0,
            "ground.mu": 0.11,
            "ground.mu_backward": rng.uniform(0.11, 0.3),
            "ground.mu_lateral": rng.uniform(0.15, 0.4),
            "ground.v_eps": 1e-3,
            "run.t_end": 6.0,
            "run.t_settle": 2.0,
        }
        numbers = {key: float(value) for key, value in updates.items() if key != "body.N"}
        gaits.append(Params().updated({**numbers, "body.N": 8, "ground.friction": friction, "ground.mu0": 0.15}))
    return gaits


REFERENCE = {"solver.integrator": "reference", "solver.rtol": 1e-5, "solver.atol": 1e-8}


@pytest.mark.parametrize("friction", ["smooth", "stickslip"])
@pytest.mark.parametrize("case", range(6))
def test_fast_and_reference_agree_on_random_spatial_gaits(case, friction):
    """The ground speed within 1 % of the event-driven reference's (measured: up to 0.45 %), and the mean speeds
    along x and across within 3 % of that ground speed (measured: up to 2.1 %, the x speed of a gait that drifts
    mostly sideways): on the scale of the motion, so that a speed of either sign that is small beside it cannot
    pass with the wrong sign, as it did within the step check's own bar (1 % or 1e-3 m/s of each)."""
    params = spatial_gaits(6, seed=11, friction=friction)[case]
    ref = simulate_metrics(params.updated(REFERENCE))
    fast = simulate_metrics(params.updated({"solver.integrator": "fast"}))
    scale = ref.mean_ground_speed
    assert scale > 0.02  # they do move
    assert fast.mean_ground_speed == pytest.approx(scale, rel=1e-2)
    for name in ("mean_speed", "mean_lateral_speed"):
        assert abs(getattr(fast, name) - getattr(ref, name)) <= 3e-2 * scale, name
    assert fast.max_constraint_error < 1e-6


SNAKE = {**SNAKE_GAIT, "solver.integrator": "fast"}


@pytest.mark.parametrize("friction", ["stickslip", "smooth"])
def test_a_rotated_start_heading_rotates_the_fast_motion_and_nothing_else(friction):
    base = Params().updated({**SNAKE, "ground.friction": friction})
    heading = 0.7
    straight = simulate(base)
    turned = simulate(base.updated({"body.heading": heading}))
    m0, m1 = straight.metrics, turned.metrics
    assert m0.mean_ground_speed > 0.01
    assert m1.mean_ground_speed == pytest.approx(m0.mean_ground_speed, rel=1e-8)
    assert m1.actuator_work == pytest.approx(m0.actuator_work, rel=1e-8)
    assert (m1.stick_events, m1.contact_switches) == (m0.stick_events, m0.contact_switches)
    c, s = math.cos(heading), math.sin(heading)
    x0, y0 = straight.x[-1], straight.lateral.y[-1]
    np.testing.assert_allclose(turned.x[-1], c * x0 - s * y0, atol=1e-9)
    np.testing.assert_allclose(turned.lateral.y[-1], s * x0 + c * y0, atol=1e-9)
    np.testing.assert_allclose(turned.z, straight.z, atol=1e-10)


@pytest.mark.parametrize("friction", ["stickslip", "smooth"])
def test_a_mirrored_lateral_wave_mirrors_the_fast_motion_in_y(friction):
    base = Params().updated({**SNAKE, "ground.friction": friction})
    right = simulate(base)
    left = simulate(base.updated({"drive_lateral.A": -SNAKE["drive_lateral.A"]}))
    assert abs(right.metrics.mean_lateral_speed) > 1e-4  # it does drift sideways
    assert left.metrics.mean_lateral_speed == pytest.approx(-right.metrics.mean_lateral_speed, rel=1e-8)
    assert left.metrics.mean_speed == pytest.approx(right.metrics.mean_speed, rel=1e-8)
    np.testing.assert_allclose(left.lateral.y, -right.lateral.y, atol=1e-10)
    np.testing.assert_allclose(left.lateral.psi_lateral, -right.lateral.psi_lateral, atol=1e-9)


def _balance_residual(params: Params) -> tuple[float, float, Result]:
    """Largest residual of the energy balance over the run, the largest work, J, and the run (sampled at every
    step)."""
    r = simulate(params.updated({"run.output_dt": params.solver.dt}))
    mech = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    residual = (mech - mech[0]) - r.work.sum(axis=1)
    assert np.abs(r.lateral.y).max() > 0.01
    return float(np.abs(residual).max()), float(np.abs(r.work).max()), r


@pytest.mark.parametrize("friction, order, bar", [("smooth", 2, 2e-5), ("stickslip", 1, 1e-4)])
def test_the_fast_energy_balance_closes_in_three_dimensions_at_the_step_s_order(friction, order, bar):
    """Change of T + V_gravity + V_springs (both bending planes) = work of muscles, dampers, ground and friction.

    Each power is integrated by the step's own rule, so the residual falls with the step at its order: second
    under smooth friction, first where nodes stick and slip (each stick or release is a kink that an Euler step
    follows).  The snake stays on the ground throughout: landings add a first-order residual of their own, the
    planar step's (whose numbers the spatial step reproduces, see above).

    The run's metrics against its samples at every step: the window's speeds to rounding; the actuators' net and
    positive works, taken at each step, within 3e-4 of the sampled powers' trapezoidal integrals (measured: 9.6e-5,
    the step's linearisation), and the negative work they leave (0.02 J of 149: the snake's drives seldom brake)
    within 2 % of its integral (measured: 0.5 %).
    """
    base = Params().updated({**SNAKE, "ground.friction": friction, "solver.check": False})
    coarse, work, r = _balance_residual(base.updated({"solver.dt": 4e-3}))
    fine, _, _ = _balance_residual(base.updated({"solver.dt": 1e-3}))
    assert work > 100.0
    assert coarse / fine > 0.75 * 4**order
    assert fine < bar * work
    assert_metrics_match_samples(r, work_rtol=3e-4, negative_rtol=2e-2, negative_floor=1e-2)


SLIDE = {
    "body.N": 6,
    "drive.A": 0.0,
    "ground.mu": 0.3,
    "ground.mu0": 0.4,
    "ground.mu_backward": 0.5,
    "ground.mu_lateral": 0.6,
    "ground.friction": "stickslip",
    "run.t_end": 1.0,
    "run.t_settle": 0.0,
    "solver.check": False,
}


@pytest.mark.parametrize(
    "direction, kinetic, static",
    [((1.0, 0.0), 0.3, 0.4), ((-1.0, 0.0), 0.5, 0.5 * 0.4 / 0.3), ((0.0, 1.0), 0.6, 0.6 * 0.4 / 0.3)],
    ids=["forward", "backward", "across"],
)
def test_a_pushed_body_sticks_below_its_static_threshold_and_slides_as_the_closed_form_above(
    direction, kinetic, static
):
    """A uniform force F on every node: held exactly below mu0 M g; above, T = t^2 / (2M) (|F| - mu_k M g)^2
    (a constant acceleration, which BDF2 and implicit Euler integrate exactly)."""
    params = Params().updated(SLIDE)
    n, m, g = 6, 2.0, 9.81
    for share, moves in ((0.97 * static, False), (1.03 * static, True)):
        push = (share * m * g * direction[0], share * m * g * direction[1])
        worm = pushed(SpatialWorm.from_params(params), push)
        outcome, t, y, _, _ = run_fast(worm, worm.initial_state(), 1.0, 0.0, FastSettings(check=False), 0.1)
        assert outcome.status == STATUS_OK
        v = y[:, 3 * n : 5 * n]
        kinetic_energy = 0.5 * m * np.sum(v**2, axis=1)
        if not moves:
            assert np.all(v == 0.0)  # held exactly
            assert outcome.run.stick_events == 0 and outcome.run.slip_events == 0
            continue
        total_mass, force = n * m, share * m * g * n
        expected = t**2 / (2 * total_mass) * (force - kinetic * total_mass * g) ** 2
        np.testing.assert_allclose(kinetic_energy, expected, rtol=1e-9, atol=1e-12)
        assert outcome.run.slip_events == n  # every node released once, none stuck again
        # it slides straight along the push, in its plane
        assert np.all(np.abs(y[-1, 2 * n : 3 * n] - y[0, 2 * n : 3 * n]) < 1e-9)


def _random_state(worm: SpatialWorm, rng: np.random.Generator, stuck: tuple[int, ...]) -> np.ndarray:
    """A consistent random state: rods of their lengths, node velocities that keep them (``v_{i+1} = v_i +
    w_i x r_i``), some nodes below the ground (in contact), ``stuck`` nodes at rest in the ground plane."""
    n = worm.n_nodes
    y = worm.initial_state()
    pos = np.zeros((3, n))
    vel = np.zeros((3, n))
    heading, pitch = 0.3, 0.0
    vel[:, 0] = rng.normal(0.0, 0.05, 3)
    for a in range(n - 1):
        heading += rng.normal(0.0, 0.3)
        pitch = rng.normal(0.0, 0.02)
        r = worm.base_lengths[a] * np.array(
            [np.cos(pitch) * np.cos(heading), np.cos(pitch) * np.sin(heading), np.sin(pitch)]
        )
        pos[:, a + 1] = pos[:, a] + r
        vel[:, a + 1] = vel[:, a] + np.cross(rng.normal(0.0, 0.5, 3), r)
    pos[2] += -2e-4 - pos[2].mean()  # about the static sinkage: most nodes in contact
    # the stuck nodes at rest in the ground plane, and the least change of the others that keeps the rods
    free = np.ones((3, n), dtype=bool)
    for p in stuck:
        vel[:2, p] = 0.0
        free[:2, p] = False
    jac = np.zeros((n - 1, 3, n))  # d (r_a . (v_{a+1} - v_a)) / dv
    for a in range(n - 1):
        r = pos[:, a + 1] - pos[:, a]
        jac[a, :, a + 1] = r
        jac[a, :, a] = -r
    jac = jac.reshape(n - 1, 3 * n)
    mask = free.ravel()
    fix = np.linalg.lstsq(jac[:, mask], -jac @ vel.ravel(), rcond=None)[0]
    flat = vel.ravel()
    flat[mask] += fix
    vel = flat.reshape(3, n)
    y[: 3 * n] = pos.ravel()
    y[3 * n : 6 * n] = vel.ravel()
    return y


def _one_fast_step(worm: SpatialWorm, y: np.ndarray, t: float, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The velocity change per time of one fast Euler step of ``h`` from ``y`` at ``t``, and the modes before
    and after it."""
    from wormsim.solvers import fast_step as fs

    n = worm.n_nodes
    ws = fs.make_workspace(n)
    kernel_hooks.chain_load(ws, y, worm.const)
    mode = ws.modes[0].copy()
    kernel_hooks.chain_prescribe(ws, t, worm.base_lengths, worm.vertical, worm.lateral, worm.stretch, 0)
    kernel_hooks.chain_prescribe(ws, t + h, worm.base_lengths, worm.vertical, worm.lateral, worm.stretch, 4)
    report = kernel_hooks.chain_step(ws, worm.masses, 1.0 / worm.masses, worm.const, h, False)
    assert report.status == fs.STATUS_OK
    return (ws.vel - y[3 * n : 6 * n].reshape(3, n)) / h, mode, ws.modes[0].copy()


@pytest.mark.parametrize("friction", ["smooth", "stickslip"])
def test_the_fast_step_and_the_reference_model_assemble_the_same_forces(friction, rng):
    """One physics: from the same states, one fast Euler step changes the velocities by the reference model's
    accelerations (joint springs and dampers in both planes, ground, anisotropic friction, stuck nodes, rods)
    to first order in the step: the difference falls tenfold from 1e-7 s to 1e-8 s."""
    # static friction high enough that the stuck nodes of these strongly bent states hold (as in the reference
    # model, whose mode is given here)
    params = Params().updated(
        {**SNAKE, "ground.friction": friction, "ground.mu0": 2000.0, "drive.A": 0.2, "drive.theta": 1.0}
    )
    worm = SpatialWorm.from_params(params)
    stuck = (2, 5) if friction == "stickslip" else ()
    states = [(_random_state(worm, rng, stuck), 1.3 + 0.1 * trial) for trial in range(6)]
    step = lambda y, t, h: _one_fast_step(worm, y, t, h)  # noqa: E731
    assert_first_order_in_the_step(step, lambda t, y, mode: worm.motion(t, y, mode).acceleration, states)


@pytest.mark.parametrize("friction", ["smooth", "stickslip"])
def test_a_lateral_bend_near_90_degrees_stops_the_fast_run_with_its_time_and_cause(friction):
    """A constant lateral rest angle of 1.6 rad (past 85 deg): the run stops there, as the reference one does."""
    from wormsim.errors import SimulationError

    p = Params().updated(
        {
            **SNAKE,
            "ground.friction": friction,
            "drive_lateral.A": 0.0,
            "drive_lateral.c": 1.6,
            "drive.soft_start": 3.0,
            "run.t_end": 2.0,
            "run.t_settle": 0.0,
        }
    )
    with pytest.raises(SimulationError, match="singular configuration: a lateral bend of 85 deg") as caught:
        simulate_metrics(p)
    assert 0.0 < caught.value.time < 2.0
    if friction == "smooth":  # at the instant the reference integrator stops (to the fast step, 4 ms)
        with pytest.raises(SimulationError) as ref:
            simulate_metrics(p.updated({"solver.integrator": "reference"}))
        assert caught.value.time == pytest.approx(ref.value.time, abs=0.02)


def test_fast_and_reference_agree_on_a_driven_stick_slip_snake():
    """The short snake of the symmetry tests under stick-slip friction (static 0.15, kinetic 0.11 / 0.14 /
    0.19), against the reference integrator, which sticks exactly too: the mean and ground speeds within 0.1 %
    (measured: 0.035 %), and its slow sideways drift (-3.6e-4 m/s, 2.7 % of the ground speed) within 0.1 % of the
    ground speed (measured: 0.036 %), so that a drift of the wrong sign, or none, fails."""
    params = Params().updated({**SNAKE, "ground.friction": "stickslip"})
    ref = simulate_metrics(params.updated(REFERENCE))
    fast = simulate_metrics(params)
    assert ref.stick_events > 0 and fast.stick_events > 0
    scale = ref.mean_ground_speed
    assert scale > 0.01
    assert fast.mean_speed == pytest.approx(ref.mean_speed, rel=1e-3)
    assert fast.mean_ground_speed == pytest.approx(scale, rel=1e-3)
    assert abs(ref.mean_lateral_speed) > 0.02 * scale  # it drifts
    assert abs(fast.mean_lateral_speed - ref.mean_lateral_speed) <= 1e-3 * scale


def test_the_vectorised_smooth_friction_is_the_law_node_by_node():
    """linearise_smooth_friction (every node by the saturated law, tanh taken as 1, then the slow nodes by the full
    law) gives friction_linearised's smooth law to the last bit on every node: at rest, below, at and above the
    saturation |v| = 20 v_eps, in the air (no normal force), for isotropic and Hu's anisotropic coefficients."""
    from numba import njit

    from wormsim.contact import SMOOTH
    from wormsim.spatial.friction import SATURATION, friction_linearised, linearise_smooth_friction

    @njit(cache=False)
    def linearise(lin, velocity, tangent, normal, const):
        linearise_smooth_friction(lin, velocity, tangent, normal, const)

    rng = np.random.default_rng(7)
    v_eps = 1e-4
    speeds = np.concatenate(
        [
            [0.0, SATURATION * v_eps, SATURATION * v_eps * (1 - 1e-15), SATURATION * v_eps * (1 + 1e-15)],
            10.0 ** rng.uniform(-7, 0, 60),
        ]
    )
    n = speeds.size
    angle, heading = rng.uniform(-math.pi, math.pi, (2, n))
    velocity = np.zeros((3, n))
    velocity[0], velocity[1], velocity[2] = speeds * np.cos(angle), speeds * np.sin(angle), rng.normal(size=n)
    tangent = np.array([np.cos(heading), np.sin(heading)])
    normal = rng.uniform(0.0, 20.0, n)
    normal[::5] = 0.0  # in the air
    for mus in ((0.3, 0.3, 0.3), (0.11, 0.14, 0.19)):
        keys = {"ground.mu": mus[0], "ground.mu_backward": mus[1], "ground.mu_lateral": mus[2]}
        params = Params().updated({**keys, "body.N": n, "ground.friction": "smooth", "ground.v_eps": v_eps})
        const = SpatialWorm.from_params(params).const
        lin = np.full((9, n), np.nan)
        linearise(lin, velocity, tangent, normal, const)
        for p in range(n):
            expected = friction_linearised(
                velocity[0, p], velocity[1, p], tangent[0, p], tangent[1, p], normal[p], *mus, SMOOTH, v_eps
            )
            assert tuple(lin[2:7, p]) == expected, (mus, p, speeds[p])
            assert (lin[0, p], lin[1, p]) == (velocity[0, p], velocity[1, p])


@pytest.mark.parametrize("axes", ["planar", "spatial"])
@pytest.mark.parametrize("n", [2, 3, 8])
def test_the_gathered_system_is_the_dense_sum_of_the_node_blocks(rng, n, axes):
    """The assembly writes each band entry once, gathered from the nodes whose unknowns meet there; against the
    definition, ``A = sum_p E_p^T U_p^T W_p U_p E_p + C`` and ``rhs = sum_p E_p^T U_p^T W_p b_p - e`` built densely
    node by node (with ``K`` angles per joint, node p's unknown a is row ``(K + 1) p + K + a``; rod ``a``'s row is
    ``(K + 1) a + 3K + 1``, its joint's angles the rows after it), with random SPD weights, directions and
    right-hand sides, a stuck node, joint angles without an implicit part and identity rows where there is no
    unknown: in the plane (K = 1, the y entries zero) and in space (K = 2)."""
    from numba import njit

    from wormsim.solvers import fast_step as fs

    @njit
    def assemble(ws, const, h):
        fs.assemble(ws, const, 0)

    k = 1 if axes == "planar" else 2
    worm = SpatialWorm.from_params(Params().updated({"body.N": n, "drive_lateral.A": 0.3}))
    ws = fs.make_workspace(n, axes=chain.PLANAR_AXES if k == 1 else chain.SPATIAL_AXES)
    size = ws.system_rhs.shape[0]
    assert size == (k + 1) * n + 3 * k + 1
    nj = n - 2
    implicit = rng.uniform(0.5, 2.0, (2, max(nj, 1)))
    if nj >= 2:
        implicit[0, 1] = implicit[1, 0] = 0.0  # a vertical and a lateral angle without an implicit part
    if k == 1:
        implicit[1] = 0.0  # no lateral angles
    ws.angles[fs.INV_JOINT_C_V : fs.INV_JOINT_C_L + 1] = implicit[:, : ws.angles.shape[1]]
    ws.rod_scalars[fs.LENGTH] = rng.uniform(0.05, 0.15, n - 1)
    ws.rod_scalars[fs.TARGET] = rng.normal(size=n - 1)
    ws.rhs[:] = rng.normal(size=(3, n))
    if k == 1:
        ws.rhs[fs.Y] = 0.0
    weights = []
    for p in range(n):
        half = rng.normal(size=(2, 2))
        plane = half @ half.T + 0.1 * np.eye(2) if p != 1 else np.zeros((2, 2))  # node 1 stuck
        ws.weight[:, p] = plane[0, 0], plane[0, 1], plane[1, 1], rng.uniform(0.1, 2.0)
        weights.append(np.block([[plane, np.zeros((2, 1))], [np.zeros((1, 2)), ws.weight[3, p]]]))

    def exists(p: int, a: int) -> bool:
        group, angle = divmod(a, k + 1)
        if angle == k:  # a rod: the one ending at p (group 0), the one starting there (group 1)
            return p >= 1 if group == 0 else p <= n - 2
        joint = p - 2 + group  # joint p - 2's angles, p - 1's, p's
        return 0 <= joint < nj and implicit[angle, joint] > 0.0

    dense = np.zeros((size, size))
    rhs = np.zeros(size)
    width = 3 * k + 1
    for p in range(n):
        u = np.array([rng.normal(size=3) if exists(p, a) else np.zeros(3) for a in range(width + 1)])
        if k == 1:
            u[:, fs.Y] = 0.0
        ws.directions[p] = u
        rows = slice((k + 1) * p + k, (k + 1) * p + k + width + 1)
        dense[rows, rows] += u @ weights[p] @ u.T
        rhs[rows] += u @ weights[p] @ ws.rhs[:, p]
    unknowns = {(k + 1) * a + width for a in range(n - 1)}
    for j in range(nj):
        for s in range(k):
            if implicit[s, j] > 0.0:
                row = (k + 1) * j + width + 1 + s
                unknowns.add(row)
                dense[row, row] += implicit[s, j]
    for a in range(n - 1):
        row = (k + 1) * a + width
        dense[row, row] += (
            worm.const.compliance * 4.0 * ws.rod_scalars[0, a] ** 2 * (ws.weight[3, a] + ws.weight[3, a + 1])
        )
        rhs[row] -= ws.rod_scalars[fs.TARGET, a]
    for i in set(range(size)) - unknowns:
        assert not dense[i].any()  # nothing couples to a row without an unknown
        dense[i, i], rhs[i] = 1.0, 0.0
    ws.band[:] = np.nan  # every entry must be written
    assemble(ws, worm.const, 4e-3)
    lower = np.array([[dense[i, i - d] if i - d >= 0 else 0.0 for d in range(width + 1)] for i in range(size)])
    np.testing.assert_allclose(ws.band, lower, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(ws.system_rhs, rhs, rtol=1e-14, atol=1e-15)
