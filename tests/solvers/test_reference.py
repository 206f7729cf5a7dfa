"""The reference integrator against closed forms and conservation laws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wormsim import Params, SimulationError, simulate
from wormsim.contact import AIR
from wormsim.kinematics import constraint_jacobian, joint_angles
from wormsim.solvers.base import window_start


def _reference(updates: dict[str, object]) -> Params:
    return Params().updated({"solver.integrator": "reference", **updates})


def _flight(n: int, **updates: object) -> Params:
    base = {"solver.integrator": "reference", "body.N": n, "run.t_settle": 0.0}
    base.update(updates)
    return Params().updated(base)


def _consistent_velocity(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Project v onto the rods' velocity constraints phi_q v = 0."""
    jac = constraint_jacobian(q)
    return v - jac.T @ np.linalg.solve(jac @ jac.T, jac @ v)


def _bent_chain(n: int, rng: np.random.Generator, height: float) -> tuple[np.ndarray, np.ndarray]:
    angles = np.cumsum(rng.uniform(-0.7, 0.7, n - 1))
    x = np.concatenate([[0.0], np.cumsum(0.1 * np.cos(angles))])
    z = height + np.concatenate([[0.0], np.cumsum(0.1 * np.sin(angles))])
    q = np.concatenate([x, z])
    return q, _consistent_velocity(q, rng.normal(0, 0.5, 2 * n))


def test_energy_is_conserved_for_an_undamped_unactuated_bent_chain_in_flight(rng):
    n = 6
    q, v = _bent_chain(n, rng, height=20.0)
    # the drift (3.8e-8 of the energy, 4.8e-7 of the internal) is the same to four digits at rtol 1e-8, 1e-9 and
    # 1e-10: not the integration's error (rtol 1e-10 took three to four times as long)
    p = _flight(n, **{"joints.b": 0.0, "drive.A": 0.0, "run.t_end": 1.0, "solver.rtol": 1e-8, "solver.atol": 1e-11})
    r = simulate(p, y0=np.concatenate([q, v]))
    assert np.all(r.state == 0)  # never touched the ground
    energy = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    internal = r.kinetic_energy[0] + r.spring_energy[0]
    assert r.spring_energy[0] > 0.1 and internal > 1.0  # a real exchange of energy takes place
    drift = np.max(np.abs(energy - energy[0])) / (internal + abs(r.gravitational_energy[0]))
    assert drift < 1e-6
    # stricter still: against the energy that moves between kinetic, spring and gravity
    assert np.max(np.abs(energy - energy[0])) / internal < 1e-5


def test_fig6_constraint_drift_grows_without_baumgarte_and_stays_bounded_with_it():
    """Two masses on a rigid rod spinning freely (Fig. 6 of the paper).

    Without stabilisation the length drifts (integration error, and the tiny regularising
    compliance of the Schur complement); Baumgarte's terms hold it.
    """
    L, w = 0.1, 10.0
    y0 = np.array([0.0, L, 1.0, 1.0, 0.0, 0.0, -w * L / 2, w * L / 2])
    errors = {}
    for ab in (0.0, 10.0):
        p = _flight(
            2,
            **{
                "run.g": 0.0,
                "drive.A": 0.0,
                "run.t_end": 20.0,
                "solver.alpha": ab,
                "solver.beta": ab,
                "solver.rtol": 1e-5,
                "solver.atol": 1e-8,
            },
        )
        r = simulate(p, y0=y0)
        errors[ab] = np.abs(np.hypot(r.x[:, 1] - r.x[:, 0], r.z[:, 1] - r.z[:, 0]) - L) / L
        t = r.t
    late = t >= 15.0
    early = (t > 0.5) & (t <= 2.0)
    free, stabilised = errors[0.0], errors[10.0]
    assert free[late].max() > 10 * free[early].max()  # grows
    assert stabilised[late].max() < 0.1 * free[late].max()
    assert stabilised.max() < 1e-5  # bounded over all 32 revolutions


def test_centre_of_mass_is_ballistic_in_flight_whatever_the_muscles_do(rng):
    n = 8
    masses = rng.uniform(0.5, 3.0, n)  # per-node masses
    q, v = _bent_chain(n, rng, height=30.0)
    p = _flight(
        n,
        **{
            "body.m": list(masses),
            "run.t_end": 2.0,
            "drive.A": 1.3,
            "drive.omega": 6.0,
            "drive.soft_start": 0.0,
            "solver.rtol": 1e-9,
            "solver.atol": 1e-12,
        },
    )
    r = simulate(p, y0=np.concatenate([q, v]))
    assert np.all(r.state == 0)
    assert np.ptp(joint_angles(r.q[-1]) - joint_angles(r.q[0])) > 0.1  # the body did bend
    total = masses.sum()
    x0, z0 = q[:n] @ masses / total, q[n:] @ masses / total
    vx0, vz0 = v[:n] @ masses / total, v[n:] @ masses / total
    np.testing.assert_allclose(r.com_x, x0 + vx0 * r.t, rtol=0, atol=1e-8)
    np.testing.assert_allclose(r.z @ masses / total, z0 + vz0 * r.t - 0.5 * 9.81 * r.t**2, rtol=0, atol=1e-8)


def test_sliding_rod_stops_after_coulomb_distance_and_stays_put():
    v0, mu, g = 0.5, 0.5, 9.81
    p = _reference(
        {
            "body.N": 2,
            "run.t_end": 0.5,
            "run.t_settle": 0.0,
            "ground.mu": mu,
            "ground.mu0": 0.6,
            "solver.rtol": 1e-9,
            "solver.atol": 1e-12,
        }
    )
    sink = -2.0 * g / 1e5
    y0 = np.array([0.0, 0.1, sink, sink, v0, v0, 0.0, 0.0])
    r = simulate(p, y0=y0)
    stop_time = v0 / (mu * g)
    distance = v0**2 / (2 * mu * g)
    np.testing.assert_allclose(r.com_x[-1] - 0.05, distance, rtol=1e-7)
    after = r.t > stop_time + 1e-6
    assert np.all(r.state[after] == 2)  # stuck ...
    assert np.all(r.qd[after, :2] == 0.0)  # ... exactly, no creep
    assert np.ptp(r.com_x[after]) == 0.0
    before = r.t < stop_time - 1e-6
    assert np.all(r.state[before] == 1)
    np.testing.assert_allclose(r.qd[before, 0], v0 - mu * g * r.t[before], rtol=0, atol=1e-9)
    assert r.metrics.stick_events == 2 and r.metrics.slip_events == 0


def restitution_linear_dashpot(mass: float, k: float, c: float) -> float:
    """Coefficient of restitution of m x'' + c x' + k x = 0 released where the force vanishes.

    The contact ends at ``k x + c x' = 0`` (no adhesion), not at ``x = 0``
    (Schwager & Poeschel 2007).  Then ``e = exp(-beta t_c)`` with
    ``beta = c / 2m`` and ``t_c`` the contact duration.
    """
    beta = c / (2 * mass)
    w0 = math.sqrt(k / mass)
    if beta < w0:
        w = math.sqrt(w0**2 - beta**2)
        t_c = (math.pi - 2 * math.atan(beta / w)) / w
    elif beta > w0:
        big = math.sqrt(beta**2 - w0**2)
        t_c = math.log((beta + big) / (beta - big)) / big
    else:
        t_c = 2 / beta
    return math.exp(-beta * t_c)


@pytest.mark.parametrize("b_g", [100.0, 600.0, 1e3, 3e3])  # under-damped to over-damped (1e3: the default)
def test_dropped_rod_rebounds_with_the_linear_dashpot_restitution(b_g):
    v_impact, k_g, m = 1.0, 1e5, 2.0
    p = _reference(
        {
            "body.N": 2,
            "run.g": 0.0,
            "run.t_end": 0.1,
            "run.t_settle": 0.0,
            "ground.b_g": b_g,
            "ground.k_g": k_g,
            "solver.rtol": 1e-10,
            "solver.atol": 1e-13,
        }
    )
    y0 = np.array([0.0, 0.1, 0.01, 0.01, 0.0, 0.0, -v_impact, -v_impact])
    r = simulate(p, y0=y0)
    assert r.metrics.contact_switches == 4  # each node lands once and leaves once
    assert np.all(r.state[-1] == AIR)
    e = r.qd[-1, 2:] / v_impact
    np.testing.assert_allclose(e, restitution_linear_dashpot(m, k_g, b_g), rtol=1e-6)


def test_a_diverging_run_stops_with_time_and_cause():
    def control(t: float, i: np.ndarray) -> np.ndarray:
        return np.where(t > 0.05, np.nan, 0.1 * np.sin(t + i))

    p = _reference({"body.N": 5, "run.t_end": 0.2, "run.t_settle": 0.0})
    with pytest.raises(SimulationError) as info:
        simulate(p, control=control)
    assert 0.05 <= info.value.time < 0.2
    assert "non-finite" in info.value.cause or "failed" in info.value.cause


def test_python_control_and_rod_length_functions_reproduce_the_builtin_waves():
    p = _reference(
        {
            "body.N": 6,
            "run.t_end": 1.5,
            "run.t_settle": 0.0,
            "body.peristalsis_amplitude": 0.05,
            "body.peristalsis_omega": 3.0,
            "body.peristalsis_phase": 0.4,
            "solver.rtol": 1e-8,
            "solver.atol": 1e-11,
        }
    )
    d, b = p.drive, p.body

    def control(t: float, i: np.ndarray) -> np.ndarray:
        return (d.A * np.sin(d.omega * t + d.theta * i) + d.c) * (1 - np.exp(-d.soft_start * t))

    def lengths(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = np.arange(1, b.N)
        arg = b.peristalsis_omega * t + b.peristalsis_phase * i
        eps, om = b.peristalsis_amplitude, b.peristalsis_omega
        return b.L * (1 + eps * np.sin(arg)), b.L * eps * om * np.cos(arg), -b.L * eps * om**2 * np.sin(arg)

    builtin = simulate(p)
    custom = simulate(p, control=control, rod_lengths=lengths)
    np.testing.assert_allclose(custom.q, builtin.q, rtol=0, atol=1e-7)
    # the rods followed the prescribed lengths
    rods = np.hypot(np.diff(builtin.x, axis=1), np.diff(builtin.z, axis=1))
    expected = np.array([lengths(t)[0] for t in builtin.t])
    np.testing.assert_allclose(rods, expected, rtol=1e-5)
    assert np.ptp(rods[:, 0]) > 0.009  # they did stretch by about 2 eps L


def test_work_balance_closes_on_a_short_reference_run():
    """Change of mechanical energy = work of actuators + dampers + ground + friction (+ tiny constraint work)."""
    p = _reference({"body.N": 8, "run.t_end": 4.0, "run.t_settle": 0.0, "solver.rtol": 1e-9, "solver.atol": 1e-12})
    r = simulate(p)
    mech = r.kinetic_energy + r.gravitational_energy + r.spring_energy + r.ground_energy
    works = r.work.sum(axis=1)
    # the ground's elastic energy is lost whenever a node leaves with z < 0; count it via the ground work,
    # which already includes it, so compare T + V_g + V_s with all works instead
    mech_no_ground = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    np.testing.assert_allclose(mech_no_ground - mech_no_ground[0], works, rtol=0, atol=1e-6 * np.abs(r.work).max())
    assert r.work[-1, 0] > 0 and r.work[-1, 1] < 0  # muscles feed, dampers take
    assert np.all(np.isfinite(mech))


def test_mean_speed_window_is_the_largest_whole_number_of_periods_ending_at_t_end():
    period = 2 * math.pi / 2.0
    ws = window_start(30.0, 10.0, 2.0)
    assert ws == pytest.approx(30.0 - 6 * period)  # 6 periods of 3.14 s fit into 20 s
    assert window_start(30.0, 30.0 - 2 * period, 2.0) == pytest.approx(30.0 - 2 * period)
    assert window_start(12.0, 10.0, 2.0) == 10.0  # no whole period fits: from t_settle


def test_a_run_whose_rods_drift_beyond_the_bound_stops_with_the_time(monkeypatch):
    """Without Baumgarte and with a loose tolerance the spinning rod of Fig. 6 drifts; past the bound it stops."""
    import wormsim.solvers.reference as reference

    monkeypatch.setattr(reference, "MAX_LENGTH_ERROR", 1e-3)
    L, w = 0.1, 10.0
    y0 = np.array([0.0, L, 1.0, 1.0, 0.0, 0.0, -w * L / 2, w * L / 2])
    p = _flight(
        2,
        **{
            "run.g": 0.0,
            "drive.A": 0.0,
            "run.t_end": 20.0,
            "solver.alpha": 0.0,
            "solver.beta": 0.0,
            "solver.rtol": 1e-3,
            "solver.atol": 1e-6,
        },
    )
    with pytest.raises(SimulationError, match="rod length error") as info:
        simulate(p, y0=y0)
    assert 0.5 < info.value.time < 20.0


def test_event_location_finds_the_earliest_of_many_simultaneous_crossings():
    """One root search on the minimum of the crossed validity functions gives the earliest of their roots."""
    from types import SimpleNamespace

    from wormsim.solvers.reference import _locate

    roots = np.array([0.37, 0.52, 0.3101, 0.9, 0.45])
    slopes = np.array([1.0, 3.0, 0.2, 1.0, 40.0])
    calls = []

    def motion(tt: float, y: np.ndarray, mode: np.ndarray) -> SimpleNamespace:
        calls.append(tt)
        return SimpleNamespace(events=slopes * (roots - y[0]))  # each valid (>= 0) until its root

    model = SimpleNamespace(motion=motion)
    sol = lambda tt: np.array([tt])  # noqa: E731
    ks = np.array([0, 1, 2, 4])  # the step [0.2, 0.6] crossed these (not 3)
    te = _locate(model, sol, np.zeros(5), ks, np.zeros(4), 0.2, 0.6)
    assert 0.3101 < te < 0.3101 + 1e-14  # just past the earliest root, where its mode no longer holds
    singles = [_locate(model, sol, np.zeros(5), ks[[j]], np.zeros(1), 0.2, 0.6) for j in range(4)]
    assert te == min(singles)
    calls.clear()
    _locate(model, sol, np.zeros(5), ks, np.zeros(4), 0.2, 0.6)
    assert len(calls) < 60  # one search, not one per crossed function
    assert _locate(model, sol, np.zeros(5), ks, np.full(4, -1.0), 0.2, 0.6) == 0.2  # already invalid at t_old
