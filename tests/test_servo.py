"""Servo limits: a stall torque and a no-load speed on every joint, in both integrators and both models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wormsim import ConfigError, Params, simulate
from wormsim.forces import ANGLE, TORQUE, joint_torque, servo_excess, servo_joint, servo_torque
from wormsim.model import WormModel
from wormsim.simulate import simulate_metrics
from wormsim.solvers.base import window_start
from wormsim.solvers.fast import FastSettings, run_fast
from wormsim.spatial.worm import SpatialWorm

STALL, NO_LOAD = 0.02, 2.0
"""The spin-up tests' servo: 0.02 N m at rest, none at 2 rad/s."""
MASS, ROD = 1.0, 0.1


def test_the_servo_line_clips_the_demand_to_a_dc_motor_s_limits():
    """Along the motion the torque falls linearly from T_s at rest to 0 at omega_0 (and brakes beyond it); against
    the motion it is T_s (the current limit), also past 2 omega_0 where the two lines cross."""
    inv = 1.0 / NO_LOAD
    assert servo_torque(1.0, 0.0, STALL, inv) == STALL
    assert servo_torque(-1.0, 0.0, STALL, inv) == -STALL
    assert servo_torque(1.0, 0.5, STALL, inv) == pytest.approx(0.75 * STALL, rel=1e-15)
    assert servo_torque(-1.0, -0.5, STALL, inv) == pytest.approx(-0.75 * STALL, rel=1e-15)
    assert servo_torque(-1.0, 0.5, STALL, inv) == -STALL  # braking
    assert servo_torque(1.0, NO_LOAD, STALL, inv) == 0.0
    assert servo_torque(0.0, 1.5 * NO_LOAD, STALL, inv) == pytest.approx(-0.5 * STALL)  # driven past omega_0
    assert servo_torque(0.0, 3.0 * NO_LOAD, STALL, inv) == -STALL
    assert servo_torque(0.01, 1.0, STALL, inv) == 0.01  # inside the limits: the demand itself
    assert servo_torque(123.0, 45.0, math.inf, 0.0) == 123.0  # no limits
    rates = np.linspace(-3 * NO_LOAD, 3 * NO_LOAD, 601)
    for demand in (-1.0, -0.01, 0.0, 0.015, 1.0):
        delivered = np.array([servo_torque(demand, w, STALL, inv) for w in rates])
        assert np.all(np.abs(delivered) <= STALL + 1e-15)
        assert np.max(np.abs(np.diff(delivered))) <= STALL * inv * (rates[1] - rates[0]) + 1e-15  # continuous


@pytest.mark.parametrize("law", [ANGLE, TORQUE])
def test_the_excess_is_the_shortfall_of_the_servo_and_its_power_follows(law):
    """Within the limits the laws themselves (excess exactly 0); beyond, the joint's torque is the passive part
    (torque law) less the delivered torque, and the drive's power the delivered torque's (torque law) or the angle
    law's less the excess times the rate."""
    k, b, stall, inv = 500.0, 50.0, 100.0, 1.0 / 3.0
    psi, rate, command, command_rate = 0.3, 1.2, (1.1 if law == ANGLE else 400.0), 0.7
    assert servo_excess(psi, rate, command, k, b, law, math.inf, 0.0) == 0.0
    tau, power, delivered_joint = servo_joint(psi, rate, command, command_rate, k, b, law, stall, inv)
    demand = -(k * (psi - command) + b * rate) if law == ANGLE else command
    delivered = servo_torque(demand, rate, stall, inv)
    assert abs(delivered) < abs(demand)  # the case clips
    assert delivered_joint == delivered
    if law == TORQUE:
        assert tau == pytest.approx(k * psi + b * rate - delivered, rel=1e-14)
        assert power == pytest.approx(delivered * rate, rel=1e-14)
    else:
        assert tau == pytest.approx(-delivered, rel=1e-14)
        spring_power = -k * (psi - command) * command_rate
        assert power == pytest.approx(spring_power - (tau - joint_torque(psi, rate, command, k, b, law)) * rate)


def _inertia(psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bending inertia of three equal masses on two equal rods with no momentum, and its derivative: T =
    I(psi) psi'^2 / 2, I = m L^2 / 3 (1 - cos(psi) / 2) (the mean rotation is cyclic and stays at rest)."""
    scale = MASS * ROD**2 / 3.0
    return scale * (1.0 - 0.5 * np.cos(psi)), scale * 0.5 * np.sin(psi)


def _spin_up(law: int, k: float, b: float, command: float, t: np.ndarray) -> np.ndarray:
    """The bending angle of the three-node chain by the one-degree-of-freedom equation I psi'' + I' psi'^2 / 2 =
    -tau(psi, psi') with the servo, to 1e-11 (scipy's DOP853)."""

    def rhs(_: float, y: np.ndarray) -> list[float]:
        psi, rate = y
        inertia, slope = _inertia(psi)
        tau = servo_joint(psi, rate, command, 0.0, k, b, law, STALL, 1.0 / NO_LOAD)[0]
        return [rate, (-tau - 0.5 * slope * rate * rate) / inertia]

    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], method="DOP853", t_eval=t, rtol=1e-11, atol=1e-13)
    return sol.y[0]


SPIN = {
    "body.N": 3,
    "body.m": MASS,
    "body.L": ROD,
    "run.g": 0.0,
    "run.t_end": 0.75,
    "run.t_settle": 0.0,
    "run.output_dt": 0.01,
    "drive.soft_start": 0.0,
    "drive.A": 0.0,
    "joints.torque_limit": STALL,
    "joints.speed_limit": NO_LOAD,
}
CASES = {
    # law, k, b, command: a torque drive 5x the stall torque on a free joint; a stiff position servo asked to 1 rad
    "torque": ("torque", 0.0, 0.0, 5 * STALL),
    "angle": ("angle", 5.0, 0.5, 1.0),
}


def _spin_params(plane: str, case: str, integrator: str) -> Params:
    law, k, b, command = CASES[case]
    updates = {**SPIN, "drive.law": law, "solver.integrator": integrator}
    table = "drive" if plane == "vertical" else "drive_lateral"
    updates[f"{table}.{'torque_offset' if law == 'torque' else 'c'}"] = command
    if plane == "vertical":
        updates.update({"joints.k": k, "joints.b": b})
    else:  # the vertical joint stays straight, passive and unlimited along z
        updates.update({"joints.k_lateral": k, "joints.b_lateral": b, "joints.torque_limit_lateral": STALL})
    return Params().updated(updates)


def _lifted_start(params: Params) -> np.ndarray:
    """The straight chain 1 m above the ground at rest (it never lands: no gravity)."""
    n = params.body.N
    if params.is_spatial:
        y = SpatialWorm.from_params(params).initial_state()
        y[2 * n : 3 * n] = 1.0
        return y[: 6 * n + 3 * (n - 1)]
    return np.concatenate([np.arange(n) * ROD, np.ones(n), np.zeros(2 * n)])


@pytest.mark.parametrize("integrator, rel", [("fast", 1e-3), ("reference", 2e-7)])
@pytest.mark.parametrize("plane", ["vertical", "lateral"])
@pytest.mark.parametrize("case", list(CASES))
def test_a_servo_spins_a_free_joint_up_along_its_line_as_the_one_degree_of_freedom_equation(
    case, plane, integrator, rel
):
    """Three masses in free flight (planar: the vertical angle; spatial: the lateral one) driven by a servo of
    0.02 N m and 2 rad/s: the torque drive spins the joint up towards the no-load speed (time constant ~0.17 s),
    the position servo runs to its target at the speed its line allows, then holds; the angle against time
    follows the reduced equation of motion, integrated independently (largest gap over the run, relative to the
    angle swept)."""
    params = _spin_params(plane, case, integrator)
    assert params.is_spatial == (plane == "lateral")
    r = simulate(params, y0=_lifted_start(params))
    assert np.all(r.state == 0)
    psi = r.psi[:, 0] if plane == "vertical" else r.lateral.psi_lateral[:, 0]
    expected = _spin_up(*(ANGLE if CASES[case][0] == "angle" else TORQUE, *CASES[case][1:]), r.t)
    assert np.abs(expected).max() > 0.5  # a real swing
    rate = np.gradient(expected, r.t)
    assert rate.max() > 0.7 * NO_LOAD and rate.max() < NO_LOAD  # the line, not the command, set the pace
    assert np.abs(psi - expected).max() <= rel * np.abs(expected).max()
    if case == "torque":  # no other force works on the body: its kinetic energy is the actuator's work
        m = r.metrics
        assert r.work[-1, 0] == pytest.approx(r.kinetic_energy[-1] - r.kinetic_energy[0], rel=10 * rel)
        assert m.actuator_positive_work == pytest.approx(m.actuator_work, rel=1e-9)


@pytest.mark.parametrize("kind", ["worm", "snake"])
def test_fast_and_reference_agree_on_gaits_held_to_their_servos(kind):
    """The reference worm (N = 8, 8 s) and a snake held to servos of half their peak torques (and no-load speeds
    near their peak rates):
    mean speeds within 1 % of the reference integrator's, and the limits change the gait (not a no-op)."""
    if kind == "worm":
        base = Params().updated({"body.N": 8, "run.t_end": 8.0, "run.t_settle": 3.0})
        servo = {"joints.torque_limit": 8.0, "joints.speed_limit": 3.0}  # unlimited: 15 N m, 2.6 rad/s at peak
    else:
        base = Params().updated(
            {
                "body.N": 8,
                "drive.A": 0.0,
                "drive.omega": math.pi,
                "drive_lateral.A": 0.5,
                "drive_lateral.theta": 0.8,
                "joints.k_lateral": 1000.0,
                "joints.b_lateral": 5.0,
                "ground.mu": 0.11,
                "ground.mu_backward": 0.14,
                "ground.mu_lateral": 0.19,
                "ground.friction": "smooth",
                "ground.v_eps": 1e-3,
                "run.t_end": 6.0,
                "run.t_settle": 2.0,
            }
        )
        servo = {"joints.torque_limit_lateral": 1.2, "joints.speed_limit_lateral": 2.0}  # unlimited: 2.4, 1.6
    free = simulate_metrics(base)
    fast = simulate_metrics(base.updated(servo))
    ref = simulate_metrics(base.updated({**servo, "solver.integrator": "reference"}))
    name = "mean_speed" if kind == "worm" else "mean_ground_speed"
    assert abs(getattr(fast, name) / getattr(ref, name) - 1) < 0.01
    assert abs(getattr(fast, name) / getattr(free, name) - 1) > 0.02


def test_the_check_refuses_the_chaotic_coarse_steps_of_a_worm_held_to_tight_servos():
    """The reference worm held to servos of 20 N m and 3 rad/s for 6 s.  At twice the default step the fast run is
    chaotic: starts a femtometre apart end at mean speeds that spread over more than 0.02 m/s, so step doubling at
    the default step compares with a coarse run that rounding decides.  The checked run refines the step until two
    runs agree, and its mean speed is the reference integrator's within 1 %."""
    base = Params().updated(
        {"joints.torque_limit": 20.0, "joints.speed_limit": 3.0, "run.t_end": 6.0, "run.t_settle": 2.0}
    )
    model = WormModel.from_params(base)
    ws = window_start(base.run.t_end, base.run.settling_time, base.motion_omega)
    coarse = FastSettings(dt=8e-3, check=False)
    speeds = []
    for shift in (0.0, 1e-15, 2e-15, 3e-15):
        y0 = model.initial_state()
        y0[3] += shift
        run = run_fast(model, y0, base.run.t_end, ws, coarse)[0].run
        speeds.append((run.com_end[0] - run.com_window_start[0]) / (base.run.t_end - ws))
    assert max(speeds) - min(speeds) > 0.02
    checked = simulate_metrics(base)
    reference = simulate_metrics(base.updated({"solver.integrator": "reference"}))
    assert checked.dt < 4e-3  # refined
    assert checked.mean_speed == pytest.approx(reference.mean_speed, rel=0.01)
    assert checked.max_rod_angle < 2.0 and reference.max_rod_angle < 2.0  # neither folds over


def test_the_reference_energy_balance_closes_with_clipped_servos():
    """The reference worm with servos that clip: the change of the mechanical energy equals the works (actuator
    with the servos' shortfall, dampers, ground, friction) to 1e-5 of the actuator work."""
    params = Params().updated(
        {
            "body.N": 6,
            "run.t_end": 3.0,
            "run.t_settle": 1.0,
            "joints.torque_limit": 8.0,
            "joints.speed_limit": 3.0,
            "solver.integrator": "reference",
            "solver.rtol": 1e-8,
        }
    )
    r = simulate(params)
    mech = r.kinetic_energy + r.gravitational_energy + r.spring_energy
    residual = (mech - mech[0]) - r.work.sum(axis=1)
    assert np.abs(residual).max() < 1e-5 * np.abs(r.work[:, 0]).max()


@pytest.mark.parametrize(
    "updates, words",
    [
        ({"joints.torque_limit": -1.0}, "joints.torque_limit = -1.0: must be > 0"),
        ({"joints.speed_limit": 0.0, "joints.torque_limit": 1.0}, "joints.speed_limit = 0.0: must be > 0"),
        ({"joints.speed_limit": 2.0}, "a no-load speed needs a stall torque, joints.torque_limit"),
        ({"joints.speed_limit_lateral": 2.0}, "joints.speed_limit_lateral = 2.0: a no-load speed needs"),
    ],
)
def test_bad_servo_limits_are_refused(updates, words):
    with pytest.raises(ConfigError, match=words):
        Params().updated(updates)


def test_the_saved_actuator_torques_and_rates_are_the_joints():
    """The series a run saves: planar joint rates equal the kinematic G v of the saved state, and without limits
    the actuator torque is -(k (psi - psi0) + b psi'); in the spatial spin-up the lateral rates are the
    derivative of the lateral angle and the torque sits on the servo's line while it accelerates."""
    from wormsim.kinematics import joint_angle_rates

    params = Params().updated({"body.N": 6, "run.t_end": 2.0, "run.t_settle": 1.0})
    r = simulate(params)
    rates = np.array([joint_angle_rates(q, v) for q, v in zip(r.q, r.qd, strict=True)])
    np.testing.assert_allclose(r.psi_rate, rates, rtol=1e-12, atol=1e-12)
    k, b = params.joints.k, params.joints.b
    np.testing.assert_allclose(r.actuator_torque, -(k * (r.psi - r.psi0) + b * rates), rtol=1e-12, atol=1e-9)

    spin = _spin_params("lateral", "torque", "reference").updated({"run.output_dt": 0.001})
    s = simulate(spin, y0=_lifted_start(spin))
    lat = s.lateral
    inner = slice(5, -5)
    derivative = np.gradient(lat.psi_lateral[:, 0], s.t)
    np.testing.assert_allclose(lat.psi_rate_lateral[inner, 0], derivative[inner], rtol=1e-3, atol=1e-6)
    line = STALL * (1.0 - lat.psi_rate_lateral[:, 0] / NO_LOAD)
    np.testing.assert_allclose(lat.actuator_torque_lateral[:, 0], line, rtol=1e-12)
    ds = s.to_xarray()
    assert ds["actuator_torque_lateral"].attrs["units"] == "N m" and ds["psi_rate"].attrs["units"] == "rad/s"


def test_the_actuator_figure_draws_the_servo_s_line():
    """The run figure of the actuators: one row per working bending plane; with limits, the servo's region in the
    torque-rate panel runs from the stall torque at rest to zero torque at the no-load speed."""
    pytest.importorskip("matplotlib")
    from wormsim.viz.run_figures import actuator_torques_figure, run_figures

    params = Params().updated(
        {
            "body.N": 6,
            "run.t_end": 2.0,
            "run.t_settle": 1.0,
            "joints.torque_limit": 8.0,
            "joints.speed_limit": 3.0,
        }
    )
    ds = simulate(params).to_xarray()
    assert "actuator_torques" in run_figures(ds)
    fig = actuator_torques_figure(ds)
    over_rate = fig.axes[1]
    (hi, lo) = [line for line in over_rate.get_lines() if line.get_color() == over_rate.get_lines()[-1].get_color()][
        -2:
    ]
    rates, upper = hi.get_xdata(), hi.get_ydata()
    assert np.interp(0.0, rates, upper) == pytest.approx(8.0)
    assert np.interp(3.0, rates, upper) == pytest.approx(0.0, abs=0.1)
    assert np.interp(-3.0, lo.get_xdata(), lo.get_ydata()) == pytest.approx(0.0, abs=0.1)


def test_scans_and_optimisations_vary_the_servo_limits(tmp_path, capsys):
    """A grid over both limits is checked point by point (a no-load speed with the stall torque the grid sets
    is valid), the optimiser starts an unset limit mid-range, and each gives the numbers simulate() gives."""
    import json

    from wormsim.cli import main

    short = ["--set", "run.t_end=3", "--set", "run.t_settle=1", "--set", "body.N=6"]
    grid = ["--grid", "joints.torque_limit=4,40", "--grid", "joints.speed_limit=2,4"]
    assert main(["scan", *grid, *short, "--out", str(tmp_path / "s.zarr"), "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["computed"] == 4
    point = summary["best_point"]
    params = Params().updated({"run.t_end": 3.0, "run.t_settle": 1.0, "body.N": 6, **point})
    assert summary["best_mean_speed"] == pytest.approx(simulate_metrics(params).mean_speed, rel=1e-12)
    argv = ["optimize", "--vary", "joints.torque_limit", "--bounds", "joints.torque_limit=2:30", "--max-evals", "3"]
    argv += ["--max-rod-angle", "180"]  # this short body folds: without the limit its evaluations succeed (exit 0)
    assert main([*argv, *short, "--out", str(tmp_path / "opt"), "--quiet"]) == 0
    first = json.loads((tmp_path / "opt" / "evaluations.jsonl").read_text().splitlines()[0])
    assert first["params"]["joints.torque_limit"] == pytest.approx(16.0)  # the middle of 2..30
    start = params.updated({"joints.speed_limit": None, "joints.torque_limit": 16.0})
    assert first["mean_speed"] == pytest.approx(simulate_metrics(start).mean_speed, rel=1e-12)
