"""Peristalsis that crawls: the rods' wave on directional friction, its quasi-static limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from wormsim import ConfigError, Params
from wormsim.config import load_config
from wormsim.quasistatic import anchors, quasi_static_crawl
from wormsim.simulate import simulate_metrics

EARTHWORM = load_config("examples/earthworm.toml")


def _at(params: Params, hertz: float, periods: int = 6) -> Params:
    """``params`` with the rods' wave at ``hertz``, run for ``periods`` periods, the first two settling."""
    period = 1.0 / hertz
    return params.updated(
        {"body.peristalsis_omega": 2 * math.pi * hertz, "run.t_settle": 2 * period, "run.t_end": periods * period}
    )


def _displacement_per_period(params: Params, integrator: str) -> float:
    m = simulate_metrics(params.updated({"solver.integrator": integrator}))
    return m.mean_speed * 2 * math.pi / params.body.peristalsis_omega


def test_a_two_node_crawler_moves_by_its_stroke_twice_per_period():
    """One rod of length L (1 + eps sin Omega t): the tail holds while it lengthens, the head while it shortens
    (mu_b > mu_f), so the body moves 2 eps L per period, the whole stroke, each way once."""
    params = Params().updated(
        {
            "body.N": 2,
            "body.L": 0.05,
            "body.peristalsis_amplitude": 0.2,
            "body.peristalsis_omega": 3.0,
            "drive.A": 0.0,
            "drive.c": 0.0,
            "ground.mu": 0.3,
            "ground.mu0": 0.3,
            "ground.mu_backward": 0.9,
            "ground.mu0_backward": 0.9,
        }
    )
    crawl = quasi_static_crawl(params)
    assert crawl.displacement_per_period == pytest.approx(2 * 0.2 * 0.05, rel=1e-12)
    assert crawl.anchored_fraction == pytest.approx([0.5, 0.5], abs=1e-12)
    assert crawl.mean_speed == pytest.approx(0.02 * 3.0 / (2 * math.pi), rel=1e-12)


def _least_dissipation_velocity(params: Params, t: float) -> float:
    """Node 1's velocity that minimises the friction's dissipation sum_i w_i phi(u_1 + s_i), phi(u) = mu_f u
    forward and -mu_b u back: the variational form of the force balance (its subdifferential holds 0)."""
    body, (forward, backward, _) = params.body, params.ground.kinetic
    rods = np.arange(1, body.N)
    rates = body.L * body.peristalsis_amplitude * body.peristalsis_omega
    offsets = np.concatenate(
        [[0.0], np.cumsum(rates * np.cos(body.peristalsis_omega * t + body.peristalsis_phase * rods))]
    )
    weights = np.asarray(body.masses())

    def dissipation(u: float) -> float:
        v = u + offsets
        return float(np.sum(weights * np.where(v > 0, forward * v, -backward * v)))

    span = np.abs(offsets).max() + 1e-9
    return minimize_scalar(dissipation, bounds=(-span, span), method="bounded", options={"xatol": 1e-14}).x


def test_the_quasi_static_crawl_is_the_velocity_of_least_dissipation_integrated_over_a_period():
    """The anchored pieces summed exactly against the trapezoidal integral of the minimiser, found afresh at
    4000 instants by a scalar minimisation: the same displacement to 1e-3 (the minimiser jumps at the
    anchor changes, which the trapezoid rule resolves to its grid)."""
    crawl = quasi_static_crawl(EARTHWORM)
    t = np.linspace(0.0, crawl.period, 4001)
    u = np.array([_least_dissipation_velocity(EARTHWORM, ti) for ti in t])
    assert np.trapezoid(u, t) == pytest.approx(crawl.displacement_per_period, rel=1e-3)
    assert crawl.indeterminate_fraction == 0.0
    assert crawl.anchored_fraction.sum() == pytest.approx(1.0, abs=1e-12)
    # every node holds the body once per period, none moves back more than the setae allow
    assert np.all(crawl.anchored_fraction > 0.0)


def test_commensurate_coefficients_leave_the_slow_limit_undetermined():
    """mu_b / mu_f = 5 on 12 equal nodes: 10 sliding forward balance 2 sliding back, so no node need rest and
    inertia decides; the limit says so instead of picking an answer."""
    degenerate = EARTHWORM.updated(
        {"ground.mu": 0.2, "ground.mu0": 0.2, "ground.mu_backward": 1.0, "ground.mu0_backward": 1.0}
    )
    assert quasi_static_crawl(degenerate).indeterminate_fraction > 0.5
    t = np.linspace(0.0, 1.0, 50)
    assert np.all(anchors(EARTHWORM, t) >= 0)


def test_the_simulated_crawl_converges_to_the_quasi_static_limit_as_the_wave_slows():
    """Displacement per period of the example earthworm at 1, 1/2 and 1/4 Hz in the fast integrator: the gap
    to the limit falls at each halving (inertia ~ Omega^2) to within 2e-5; the reference integrator, which
    sticks each node exactly, agrees at 1/2 Hz to 2e-5."""
    limit = quasi_static_crawl(EARTHWORM).displacement_per_period
    gaps = [abs(_displacement_per_period(_at(EARTHWORM, hz), "fast") / limit - 1) for hz in (1.0, 0.5, 0.25)]
    assert gaps[0] > 1e-3  # a real dynamic effect at 1 Hz, not a copy of the limit
    assert gaps[1] < gaps[0] / 10 and gaps[2] < gaps[1] / 2
    assert gaps[2] < 2e-5
    reference = _displacement_per_period(_at(EARTHWORM, 0.5), "reference")
    assert reference == pytest.approx(limit, rel=2e-5)


@pytest.mark.parametrize("static", [1.0, 4.0], ids=["static=kinetic", "static=4kinetic"])
def test_fast_and_reference_agree_on_the_crawling_earthworm(static):
    """The example at 1 Hz, its static coefficients ``static`` times the kinetic ones: the fast integrator at a
    fine step within 1e-4 of the reference integrator, which rests every node at least once per period.  (A
    node whose slide reversed within one step used to slip through unseen: 12 % slow at 4x.)  The mean
    speed is taken over whole periods of the rods' wave."""
    params = EARTHWORM.updated({"ground.mu0": 0.15 * static, "ground.mu0_backward": 0.8 * static})
    ref = simulate_metrics(params.updated({"solver.integrator": "reference"}))
    fast = simulate_metrics(params.updated({"solver.dt": 2.5e-4}))
    assert fast.mean_speed == pytest.approx(ref.mean_speed, rel=1e-4)
    periods = (ref.window_end - ref.window_start) * EARTHWORM.body.peristalsis_omega / (2 * math.pi)
    assert periods == pytest.approx(round(periods), abs=1e-9) and round(periods) == 8
    assert ref.stick_events >= EARTHWORM.body.N * (EARTHWORM.run.t_end - 1.0)
    assert ref.contact_switches == 0 and 0.015 < ref.mean_speed < 0.03


@pytest.mark.parametrize(
    "updates, words",
    [
        ({"drive.A": 0.1}, "no wave may bend its joints"),
        ({"drive_lateral.A": 0.1}, "no wave may bend its joints"),
        ({"ground.mu0": 0.3}, "static friction equal to kinetic friction"),
        ({"body.peristalsis_amplitude": 0.0}, "needs a rod-length wave"),
    ],
)
def test_the_quasi_static_crawl_refuses_what_it_does_not_describe(updates, words):
    with pytest.raises(ConfigError, match=words):
        quasi_static_crawl(EARTHWORM.updated(updates))


def test_the_window_spans_whole_periods_of_the_motion():
    """Peristalsis alone: the rods' period; both waves: their common period; the joints alone: the drive's."""
    assert EARTHWORM.motion_omega == pytest.approx(2 * math.pi)
    both = EARTHWORM.updated({"drive.A": 0.1, "drive.omega": 3 * math.pi})
    assert both.motion_omega == pytest.approx(math.pi)  # 1.5 Hz and 1 Hz repeat every 2 s
    assert Params().motion_omega == Params().drive.omega
    odd = EARTHWORM.updated({"drive.A": 0.1, "drive.omega": math.e})
    assert odd.motion_omega == math.e


def test_the_node_tracks_figure_draws_each_node_in_its_state_and_the_limit():
    """A crawler's run gets node_tracks after com_x: one line collection per node whose segments are thick
    exactly where the saved state is stuck, and a dashed line of the quasi-static limit's slope; a worm whose
    rods keep their length gets no such figure."""
    pytest.importorskip("matplotlib")
    from matplotlib.collections import LineCollection

    from wormsim import simulate
    from wormsim.viz.run_figures import node_tracks_figure, run_figures

    params = EARTHWORM.updated({"run.t_end": 4.0, "run.t_settle": 2.0})
    ds = simulate(params).to_xarray()
    stems = list(run_figures(ds))
    assert stems[stems.index("com_x") + 1] == "node_tracks"
    assert "node_tracks" not in run_figures(
        simulate(Params().updated({"run.t_end": 2.0, "run.t_settle": 1.0})).to_xarray()
    )
    ax = node_tracks_figure(ds).axes[0]
    tracks = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(tracks) == params.body.N
    t = ds["time"].values
    shown = t >= t[-1] - 2.0 - 1e-12
    stuck = ds["contact_state"].values[shown][:-1, 0] == 2
    assert np.array_equal(np.asarray(tracks[0].get_linewidths()) > 2.0, stuck) and stuck.any()
    (dashed,) = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    (t0, t1), (x0, x1) = dashed.get_xdata(), dashed.get_ydata()
    assert (x1 - x0) / (t1 - t0) == pytest.approx(quasi_static_crawl(params).mean_speed, rel=1e-12)
