"""The actuators' demands (wormsim.demands): closed forms under the torque law, the servo's limits, the two
integrators against each other and against the saved samples, the planar model through the spatial one, and
the mirror symmetry of a snake."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SNAKE as SNAKE_GAIT
from scipy.integrate import trapezoid

from wormsim import Params, simulate, simulate_metrics
from wormsim.batch import simulate_batch
from wormsim.demands import METRIC_NAMES, ActuatorDemands, DemandMeter, close_demands, merge_sums, record_demands

SHORT = {"run.t_end": 12.0, "run.t_settle": 4.0}
PERIOD = 3.0
TORQUE_WAVE = {
    "drive.law": "torque",
    "drive.torque": 8.0,
    "drive.torque_offset": 2.0,
    "drive.soft_start": 0.0,
    "drive.omega": 2 * math.pi / PERIOD,
    "run.t_end": 2 * PERIOD,
    "run.t_settle": 0.0,
}
"""A torque wave without soft start over two whole periods: each actuator delivers ``T sin(.) + T_c`` exactly."""
SNAKE = {**SNAKE_GAIT, "run.t_settle": 2.0}


def test_the_trapezoidal_record_integrates_a_sampled_sine_and_keeps_its_peaks():
    """``record_demands`` / ``close_demands`` against the trapezoidal rule of numpy on the same samples."""
    t = np.linspace(0.0, 2.0, 401)
    torque = np.stack([3.0 * np.sin(5.0 * t), -2.0 + np.cos(3.0 * t)], axis=1)
    power = torque * np.array([0.5, -1.5])
    block = np.zeros((6, 2))
    last = t[0]
    for k in range(t.size):
        record_demands(block, torque[k], power[k], 0.5 * (t[k] - last), 0)
        last = t[k]
    close_demands(block, 0.0)
    demands = ActuatorDemands.from_sums(block, t[-1])
    np.testing.assert_allclose(demands.peak_torque, np.abs(torque).max(axis=0), rtol=1e-15)
    np.testing.assert_allclose(demands.peak_power, np.abs(power).max(axis=0), rtol=1e-15)
    np.testing.assert_allclose(demands.rms_torque, np.sqrt(trapezoid(torque**2, t, axis=0) / t[-1]), rtol=1e-13)
    np.testing.assert_allclose(demands.positive_work, trapezoid(np.maximum(power, 0.0), t, axis=0), rtol=1e-13)


def test_the_gauss_meter_integrates_a_quintic_exactly():
    """Three Gauss-Legendre nodes per step: exact for ``tau^2`` of degree 4 whatever the steps."""
    meter = DemandMeter(1, lambda times, states: (states[:, :1], np.ones((times.size, 1))))
    state_at = lambda times: np.atleast_2d(1.0 + times**2)  # noqa: E731  (states as columns, as scipy's)
    edges = [0.0, 0.3, 0.35, 1.1, 2.0]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        meter.interval(state_at, a, b)
    exact = 2.0 + 2 * 2.0**3 / 3 + 2.0**5 / 5  # int_0^2 (1 + t^2)^2 dt
    assert meter.sums[1, 0] == pytest.approx(exact, rel=1e-14)
    assert meter.sums[0, 0] == pytest.approx(5.0, rel=1e-15)  # the peak at the end
    assert meter.sums[3, 0] == pytest.approx(2.0 + 2.0**3 / 3, rel=1e-14)  # positive work, P = tau > 0


def test_merged_pieces_take_the_larger_peak_and_the_summed_integrals():
    a = np.array([[1.0, 4.0], [2.0, 2.0], [3.0, 1.0], [5.0, 0.5]])
    b = np.array([[2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [1.0, 1.0]])
    np.testing.assert_array_equal(merge_sums(a, b), [[2.0, 4.0], [3.0, 3.0], [3.0, 2.0], [6.0, 1.5]])


@pytest.mark.parametrize("integrator, peak_rtol, rms_rtol", [("fast", 5e-5, 5e-6), ("reference", 1e-5, 1e-9)])
def test_under_the_torque_law_each_actuator_delivers_its_command(integrator, peak_rtol, rms_rtol):
    """``tau = T sin(omega t + theta i) + T_c``: peak ``T + |T_c|``, RMS ``sqrt(T^2 / 2 + T_c^2)`` over whole
    periods, whatever the body does; the positive works add up to the run's ``actuator_positive_work`` (the same
    power ``tau_act psi'``)."""
    r = simulate(Params().updated({**TORQUE_WAVE, "solver.integrator": integrator}))
    d = r.demands
    amplitude, offset = TORQUE_WAVE["drive.torque"], TORQUE_WAVE["drive.torque_offset"]
    np.testing.assert_allclose(d.peak_torque, amplitude + offset, rtol=peak_rtol)
    np.testing.assert_allclose(d.rms_torque, math.sqrt(amplitude**2 / 2 + offset**2), rtol=rms_rtol)
    total = r.metrics.actuator_positive_work
    assert d.positive_work.sum() == pytest.approx(total, rel=1e-12 if integrator == "fast" else 1e-5)
    assert r.metrics.peak_joint_torque == d.peak_torque.max()
    assert r.metrics.joint_positive_work == d.positive_work.max()
    assert np.all(d.peak_power >= np.abs(r.actuator_power).max(axis=0) * (1 - 1e-9))


@pytest.mark.parametrize("integrator, rtol", [("fast", 1e-3), ("reference", 1e-9)])
def test_a_servo_held_to_its_stall_torque_demands_that_torque_and_no_more(integrator, rtol):
    """Table 1 asks up to 29 N m of its joints; a servo of 20 N m stall torque delivers at most 20 N m, and its
    positive power stays under the motor's ``T_s omega_0 / 4`` at every sample."""
    stall, no_load = 20.0, 3.0
    params = Params().updated({**SHORT, "joints.torque_limit": stall, "joints.speed_limit": no_load})
    r = simulate(params.updated({"solver.integrator": integrator}))
    assert r.metrics.peak_joint_torque == pytest.approx(stall, rel=rtol)
    assert np.max(r.actuator_power) <= stall * no_load / 4 * (1 + 1e-9)


def test_an_unchecked_coarse_step_never_reports_more_than_the_stall_torque():
    """At 4 ms without the check the servo-limited gait is inaccurate (its joints spin up to 50 rad/s in places),
    but what the kernel reports is the clipped law at its own states: never past the stall torque (a linearised
    report gave 125 N m for a 20 N m servo)."""
    params = Params().updated(
        {"run.t_end": 6.0, "run.t_settle": 2.0, "joints.torque_limit": 20.0, "joints.speed_limit": 3.0}
    )
    m = simulate_metrics(params.updated({"solver.check": False, "solver.dt": 0.004}))
    assert m.peak_joint_torque <= 20.0 * (1 + 1e-12)


def test_the_fast_and_the_reference_integrator_agree_on_the_demands():
    """Table 1 over 30 s: the metrics (the largest joint's) within 0.5 %.  Per joint the fast step's default
    (4 ms, chosen by the mean speed's check alone) gives the RMS torques within 1.5 % and the positive works
    within 4 % (the tail's joints, whose transients it resolves to first order); at 1 ms within 0.5 and 1 %."""
    ref = simulate(Params().updated({"solver.integrator": "reference", "run.output_dt": 1.0}))
    fast = simulate(Params())
    for name in METRIC_NAMES:
        assert getattr(fast.metrics, name) == pytest.approx(getattr(ref.metrics, name), rel=5e-3), name
    np.testing.assert_allclose(fast.demands.rms_torque, ref.demands.rms_torque, rtol=1.5e-2)
    np.testing.assert_allclose(fast.demands.positive_work, ref.demands.positive_work, rtol=4e-2)
    fine = simulate(Params().updated({"solver.dt": 0.001, "solver.check": False, "run.output_dt": 1.0}))
    np.testing.assert_allclose(fine.demands.rms_torque, ref.demands.rms_torque, rtol=5e-3)
    np.testing.assert_allclose(fine.demands.positive_work, ref.demands.positive_work, rtol=1e-2)


def test_a_touchdown_s_torque_peak_converges_to_the_reference_as_the_fast_step_falls():
    """The tail lands at 0.65 s; the fast step resolves the landing to first order: 4 ms overstates the second
    node's peak torque by a quarter, 0.1 ms gives the reference's to 0.1 %.  The reference's peak, taken by its
    meter on its steps, is the largest torque of its dense output sampled every 0.1 ms, to 3e-4 (measured:
    7e-5, the samples falling between the meter's nodes)."""
    params = Params().updated({"run.t_end": 0.8, "run.t_settle": 0.1, "solver.check": False})
    coarse = simulate(params.updated({"solver.dt": 0.004})).demands.peak_torque[0]
    fine = simulate(params.updated({"solver.dt": 0.0001})).demands.peak_torque[0]
    ref = simulate(params.updated({"solver.integrator": "reference", "run.output_dt": 1e-4}))
    reference = ref.demands.peak_torque[0]
    sampled = np.abs(ref.actuator_torque[:, 0]).max()
    assert sampled == pytest.approx(reference, rel=3e-4)
    assert ref.t[np.argmax(np.abs(ref.actuator_torque[:, 0]))] == pytest.approx(0.65, abs=0.01)  # at the landing
    assert coarse > 1.2 * reference
    assert fine == pytest.approx(reference, rel=1e-3)


def test_the_demands_are_taken_at_every_step_not_from_the_samples():
    """Identical at output spacings of one step and of 100 s, in batches too; and the saved samples at every
    step (the step's own states) give the same figures to the step's linearisation: per joint the RMS torques
    within 1.2 % (measured: 0.84 %) and the positive works within 2 % (measured: 1.5 %, the head's and the tail's
    joints, whose works are the smallest; the others' within 0.26 %)."""
    params = Params().updated(SHORT)
    dense = simulate(params.updated({"run.output_dt": 0.004}))
    assert dense.metrics.dt == 0.004
    sparse = simulate(params.updated({"run.output_dt": 100.0}))
    metrics_only = simulate_metrics(params)
    row = simulate_batch([params], workers=1).iloc[0]
    for name in METRIC_NAMES:
        value = getattr(dense.metrics, name)
        assert getattr(sparse.metrics, name) == value == getattr(metrics_only, name) == row[name], name
    t, tau, power = dense.t, dense.actuator_torque, dense.actuator_power
    rms = np.sqrt(trapezoid(tau**2, t, axis=0) / t[-1])
    np.testing.assert_allclose(dense.demands.rms_torque, rms, rtol=1.2e-2)
    positive = trapezoid(np.maximum(power, 0.0), t, axis=0)
    np.testing.assert_allclose(dense.demands.positive_work, positive, rtol=2e-2)


@pytest.mark.parametrize(
    "integrator, peak_rtol, rtol, torques, powers",
    [("fast", 1e-8, 1e-8, 1e-9, 1e-9), ("reference", 1e-4, 2e-5, 1e-4, 1e-8)],
)
def test_a_planar_gait_through_the_spatial_model_demands_the_planar_model_s_and_nothing_laterally(
    integrator, peak_rtol, rtol, torques, powers
):
    """A start heading of 0.5 rad makes the run spatial; the body's torques do not turn with it.  (The reference
    integrator takes other steps in the larger state: its solution moves within its tolerance, its peaks, sampled
    on those steps, by up to 1e-4.)  The lateral actuators' figures, relative to the vertical ones' largest: the
    torques' (peak, RMS) below ``torques``, the powers' (peak power, positive work: the products of two deviations)
    below ``powers``; measured, fast: 1.3e-10 at most, reference: torques 6.2e-5, powers 1.5e-9."""
    params = Params().updated({"run.t_end": 6.0, "run.t_settle": 2.0, "solver.integrator": integrator})
    planar = simulate(params)
    turned = simulate(params.updated({"body.heading": 0.5}))
    assert turned.lateral is not None and planar.lateral is None
    for name in ActuatorDemands._fields:
        tolerance = peak_rtol if name.startswith("peak") else rtol
        np.testing.assert_allclose(getattr(turned.demands, name), getattr(planar.demands, name), rtol=tolerance)
        # the lateral angles stay zero to the integrator's tolerance (the reference's rtol 1e-6: 1e-4 of the peak)
        largest = getattr(planar.demands, name).max()
        bound = torques if name in ("peak_torque", "rms_torque") else powers
        assert np.all(getattr(turned.lateral.demands, name) <= bound * largest), name


def test_a_mirrored_snake_demands_the_same_of_its_lateral_actuators():
    right = simulate(Params().updated(SNAKE))
    left = simulate(Params().updated({**SNAKE, "drive_lateral.A": -SNAKE["drive_lateral.A"]}))
    assert right.metrics.peak_joint_torque > 1.0
    for name in ActuatorDemands._fields:
        np.testing.assert_allclose(getattr(left.lateral.demands, name), getattr(right.lateral.demands, name), rtol=1e-7)
    saved = right.to_xarray()
    np.testing.assert_array_equal(saved["joint_peak_torque_lateral"].values, right.lateral.demands.peak_torque)
    assert saved["joint_rms_torque"].attrs["units"] == "N m"
    assert saved["actuator_power_lateral"].attrs["units"] == "W"
