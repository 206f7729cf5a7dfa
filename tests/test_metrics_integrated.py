"""Metrics come from the integrators (every step, or integrated with the state), never from the saved samples."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from wormsim import ConfigError, Params, SimulationError, simulate
from wormsim.batch import simulate_batch
from wormsim.forces import NO_HARMONICS, drive_angles
from wormsim.simulate import check_series_memory, series_samples, simulate_metrics
from wormsim.solvers.base import window_start
from wormsim.solvers.fast import FastSettings, run_fast, sample_steps, speed_tolerance

SHORT = {"run.t_end": 3.0, "run.t_settle": 1.0}
TIMING = {"wall_time_s", "load_time_s"}


def _numbers(metrics) -> dict:
    return {k: v for k, v in dataclasses.asdict(metrics).items() if k not in TIMING}


@pytest.mark.parametrize("integrator", ["fast", "reference"])
def test_metrics_do_not_depend_on_the_output_spacing(integrator):
    """The same metrics at output_dt 0.02 and 100 (one sample at each end), and without any series."""
    base = Params().updated({**SHORT, "solver.integrator": integrator, "body.N": 8})
    fine = simulate(base.updated({"run.output_dt": 0.02}))
    coarse = simulate(base.updated({"run.output_dt": 100.0}))
    bare = simulate_metrics(base)
    assert fine.t.size > 100 and coarse.t.size == 2
    assert _numbers(fine.metrics) == _numbers(coarse.metrics) == _numbers(bare)
    m = fine.metrics
    # the positive part of the actuator work can never be below the net work (it was, from sparse samples)
    assert m.actuator_positive_work >= m.actuator_work > 0
    # what the samples say agrees with what the integrator took at every step
    assert m.final_kinetic_energy == pytest.approx(fine.kinetic_energy[-1], rel=1e-12)
    rods = np.arccos(
        np.clip(np.diff(fine.x, axis=1) / np.hypot(np.diff(fine.x, axis=1), np.diff(fine.z, axis=1)), -1, 1)
    )
    assert rods.max() <= m.max_rod_angle + 1e-12
    assert m.max_rod_angle < rods.max() + 0.02  # 0.02 s samples miss little of a rod's turning


def test_positive_actuator_work_matches_a_fine_quadrature_of_the_sampled_powers():
    """The integrated W+ against the trapezoidal rule over 1 ms samples of sum_j max(-k (psi_j - psi0_j) psi0_j', 0)."""
    p = Params().updated({**SHORT, "solver.integrator": "reference", "body.N": 6, "run.output_dt": 1e-3})
    r = simulate(p)
    d = p.drive
    rates = np.array(
        [drive_angles(t, p.body.N, d.A, d.omega, d.theta, d.c, d.soft_start, NO_HARMONICS)[1] for t in r.t]
    )
    power = -p.joints.k * (r.psi - r.psi0) * rates
    positive = np.trapezoid(np.maximum(power, 0.0).sum(axis=1), r.t)
    net = np.trapezoid(power.sum(axis=1), r.t)
    assert r.metrics.actuator_work == pytest.approx(net, rel=1e-4)
    assert r.metrics.actuator_positive_work == pytest.approx(positive, rel=1e-4)
    assert positive > 1.001 * net  # the joints do feed energy back: the two works differ


def test_fast_positive_work_agrees_with_the_reference():
    base = Params().updated({**SHORT, "body.N": 8})
    fast = simulate_metrics(base)
    ref = simulate_metrics(base.updated({"solver.integrator": "reference"}))
    assert fast.actuator_positive_work == pytest.approx(ref.actuator_positive_work, rel=5e-3)
    assert fast.max_rod_angle == pytest.approx(ref.max_rod_angle, abs=5e-3)


def test_batch_rows_carry_the_positive_work_of_simulate():
    params = [Params().updated({**SHORT, "drive.A": a}) for a in (0.9, 1.3)]
    table = simulate_batch(params, workers=1)
    for row, p in zip(table.itertuples(), params, strict=True):
        assert row.actuator_positive_work == simulate_metrics(p).actuator_positive_work


def test_the_check_never_accepts_an_estimate_above_half_the_speed():
    assert speed_tolerance(0.1, 0.01, 1e-3) == pytest.approx(1e-3)
    assert speed_tolerance(2e-4, 0.01, 1e-3) == pytest.approx(1e-4)  # was 1e-3: five times the speed
    assert speed_tolerance(0.0, 0.01, 1e-3) == 1e-9  # zero to the integrator's resolution
    # the N = 5 gait that reported 0.000201 m/s with an estimate of 0.00088 m/s as ok
    p = Params().updated({"body.N": 5})
    try:
        m = simulate_metrics(p)
    except SimulationError as exc:
        assert "inaccurate" in exc.cause and exc.time == pytest.approx(p.run.t_end)
        assert str(exc).startswith("simulation finished (t = 30 s), but inaccurate")
    else:
        assert m.speed_error_estimate <= 0.5 * abs(m.mean_speed)


def test_an_inaccurate_batch_row_says_the_run_finished():
    p = Params().updated(
        {"body.N": 5, "solver.max_refinements": 0, "solver.check_rtol": 1e-9, "solver.check_atol": 1e-12}
    )
    row = simulate_batch([p], workers=1).iloc[0]
    assert row.status == "inaccurate"
    assert row.message.startswith("finished, but inaccurate") and "stopped" not in row.message
    assert math.isnan(row.mean_speed)


def test_the_sample_count_is_known_before_the_run():
    for output_dt in (0.02, 0.05, 0.3, 100.0):
        p = Params().updated({**SHORT, "run.output_dt": output_dt})
        assert simulate(p).t.size == series_samples(p)
        ref = p.updated({"solver.integrator": "reference", "body.N": 4, "run.t_end": 0.5, "run.t_settle": 0.0})
        assert simulate(ref).t.size == series_samples(ref)
    n_steps, h, stride, samples = sample_steps(3.0, FastSettings(), 0.02)
    assert (n_steps, stride, samples) == (750, 5, 151) and h == pytest.approx(4e-3)


def test_metrics_only_runs_allocate_no_series():
    p = Params().updated(SHORT)
    from wormsim.model import WormModel

    model = WormModel.from_params(p)
    ws = window_start(p.run.t_end, p.run.t_settle, p.drive.omega)
    outcome, t, y, mode, y_end = run_fast(model, model.initial_state(), p.run.t_end, ws, FastSettings())
    assert t.size == 0 and y.shape == (0, model.state_size) and mode.shape == (0, 20)
    assert np.all(np.isfinite(y_end)) and outcome.status == 0


def test_a_series_beyond_the_memory_budget_is_refused_before_the_run(monkeypatch):
    huge = Params().updated({"run.t_end": 1e9})
    with pytest.raises(ConfigError, match=r"run\.output_dt = 0\.02: .* GiB, more than the memory budget"):
        check_series_memory(huge)
    monkeypatch.setenv("WORMSIM_MEMORY_BUDGET", "2e5")  # the body fits (80 kB), its 151 samples (0.5 MB) do not
    with pytest.raises(ConfigError, match="memory budget"):
        simulate(Params().updated(SHORT))  # refused at once, before any integration
    assert simulate_metrics(Params().updated(SHORT)).mean_speed > 0  # metrics only: no series, no limit
    for bad in ("lots", "inf", "-5", "0"):
        monkeypatch.setenv("WORMSIM_MEMORY_BUDGET", bad)
        with pytest.raises(ConfigError, match=r"WORMSIM_MEMORY_BUDGET = .*: must be a number of bytes > 0"):
            simulate(Params().updated(SHORT))
    monkeypatch.setenv("WORMSIM_MEMORY_BUDGET", "3e5")
    with pytest.raises(ConfigError, match=r"memory budget of .* GiB \(WORMSIM_MEMORY_BUDGET\)"):
        simulate(Params().updated(SHORT))


def test_a_body_too_large_for_memory_is_refused_before_anything_is_allocated():
    huge = Params().updated({**SHORT, "body.N": 10**12})
    for run in (simulate, simulate_metrics):
        with pytest.raises(ConfigError, match=r"body\.N = 1000000000000: .* more than the memory budget"):
            run(huge)


def _wormsim(*args: str, env: dict | None = None, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", "import sys; from wormsim.cli import main; sys.exit(main(sys.argv[1:]))", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=300,
    )


def test_cli_refuses_a_series_too_large_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    done = _wormsim("simulate", "--t-end", "1e9", "--out", str(out))
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith("wormsim: error: run.output_dt = 0.02:")
    assert "Traceback" not in done.stderr and not out.exists()


TWO_RUNS = """
import json
from wormsim import Params, simulate_metrics
p = Params().updated({"run.t_end": 20.0, "run.t_settle": 0.0, "solver.check": False})
print(json.dumps([simulate_metrics(p).to_dict() for _ in range(2)]))
"""


def test_first_run_says_it_compiles_and_reports_its_loading_apart_from_its_wall_time(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    args = ("simulate", "--t-end", "0.2", "--set", "run.t_settle=0")
    first = _wormsim(*args, env=env)
    assert first.returncode == 0, first.stderr
    assert "compiling the fast integrator (planar) (about " in first.stderr and "compiled in" in first.stderr
    assert "(loading the compiled code: " in first.stdout  # the compile is reported, apart from the wall time
    second = _wormsim(*args, "--json", env=env)
    assert second.returncode == 0 and "compiling" not in second.stderr
    record = json.loads(second.stdout)
    assert record["load_time_s"] > 0.0 and record["units"]["load_time_s"] == "s"  # loaded from the cache
    # two runs in one process: the first loads the machine code (apart), then both run alike
    done = subprocess.run([sys.executable, "-c", TWO_RUNS], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    once, again = json.loads(done.stdout)
    assert once["load_time_s"] > 0.0 and again["load_time_s"] == 0.0
    assert _numbers_of(once) == _numbers_of(again)
    assert once["wall_time_s"] < 5 * again["wall_time_s"]  # not the load time of the first (10 times the run, before)


def _numbers_of(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in TIMING}


@pytest.mark.parametrize(
    "updates",
    [{"drive_lateral.A": 0.3}, {"body.heading": 0.5}, {"ground.mu_backward": 0.7, "ground.mu0_backward": 0.8}],
    ids=["lateral drive", "heading", "direction-dependent friction"],
)
def test_spatial_runs_batch_as_single_runs_do(updates):
    """Whatever makes a run spatial, a batch row (as scans and optimisations get them) has the single run's
    metrics exactly; Python control functions, which only the planar model takes, are refused."""
    p = Params().updated({**SHORT, **updates, "body.N": 6})
    from wormsim.batch import run_fast_metrics

    row = run_fast_metrics(p)
    single = simulate_metrics(p.updated({"solver.integrator": "fast"}))
    assert row["status"] == "ok"
    for name in ("mean_speed", "mean_ground_speed", "mean_lateral_speed", "actuator_work", "stick_events"):
        assert row[name] == getattr(single, name), name
    with pytest.raises(ConfigError, match="planar model only"):
        simulate_metrics(p, control=lambda t, i: 0.0 * i)


def test_a_worm_that_does_not_move_is_ok_with_a_zero_speed():
    """No wave, a constant bend: the speed and its estimate are zero to the integrator's resolution."""
    m = simulate_metrics(Params().updated({"drive.A": 0.0, "drive.c": 0.3, "run.t_end": 2.0, "run.t_settle": 0.0}))
    assert abs(m.mean_speed) < 1e-9 and m.speed_error_estimate < 1e-9


def test_an_inaccurate_run_says_it_finished():
    from wormsim.errors import InaccurateError

    strict = {"solver.max_refinements": 0, "solver.check_atol": 1e-9, "solver.check_rtol": 1e-6}
    with pytest.raises(InaccurateError, match=r"^simulation finished \(t = 2 s\), but inaccurate"):
        simulate(Params().updated({"run.t_end": 2.0, "run.t_settle": 0.0, **strict}))


def test_a_python_run_that_compiles_says_so_once_per_path(monkeypatch):
    """simulate() and simulate_metrics() warn (CompilationWarning) with the estimate before a path compiles, once
    per process and path (the estimate is faked here: this process has the machine code already)."""
    import warnings

    from wormsim import compilation

    monkeypatch.setattr(compilation, "_ANNOUNCED", set())
    monkeypatch.setattr(compilation, "compile_estimate", lambda params, series=False: 30.0 + 25.0 * series)
    p = Params().updated({"body.N": 4, "run.t_end": 0.1, "run.t_settle": 0.0})
    with pytest.warns(compilation.CompilationWarning, match=r"fast integrator \(planar\) \(about 30 s"):
        simulate_metrics(p)
    with pytest.warns(compilation.CompilationWarning, match=r"with its time series \(about 55 s"):
        simulate(p)
    with warnings.catch_warnings():
        warnings.simplefilter("error", compilation.CompilationWarning)
        simulate_metrics(p)
        simulate(p)


def test_a_table_config_warms_up_and_searches_compile_first_saying_so(monkeypatch, capsys, tmp_path):
    """The tiny warm-up run takes a command table (its columns cut to the tiny body's joints); a scan or an
    optimisation compiles before its workers start, saying so (the notice is faked: this process has the code)."""
    from wormsim import compilation, load_config
    from wormsim.cli import main

    assert compilation.warm_up(load_config("examples/square_wave.toml")) > 0.0
    monkeypatch.setattr(compilation, "compile_notice", lambda params, series=False: "compiling the test path ...")
    grid = ["scan", "--grid", "joints.k=400,500", "--set", "body.N=4", "--set", "run.t_end=0.5", "--workers", "1"]
    assert main([*grid, "--out", str(tmp_path / "scan"), "--quiet"]) == 0
    assert "compiling" not in capsys.readouterr().err  # --quiet
    assert main([*grid, "--out", str(tmp_path / "again")]) == 0
    err = capsys.readouterr().err
    assert "compiling the test path ..." in err and "compiled in" in err
