"""Per-joint command tables from CSV files: periodic splines for either law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from wormsim import ConfigError, Params
from wormsim.cli import main
from wormsim.config import load_config
from wormsim.forces import NO_HARMONICS, travelling_wave
from wormsim.simulate import simulate, simulate_metrics
from wormsim.tables import check_table, spline_tail

SHORT = {"body.N": 10, "run.t_end": 8.0, "run.t_settle": 3.0}


def sine_table(params: Params, rows: int, lateral: bool = False, scale: float = 1.0) -> list[list[float]]:
    """The travelling sine of ``params`` (``[drive]`` or ``[drive_lateral]``) sampled at ``rows`` phases, each
    joint's own column: ``A sin(2 pi phase + theta i + phase0) + c`` for ``i = 2..N-1``, times ``scale``."""
    wave = params.drive_lateral if lateral else params.drive
    shift = params.drive_lateral.phase if lateral else 0.0
    table = []
    for k in range(rows):
        phase = k / (rows - 1)
        angle = 2 * math.pi * (phase if k < rows - 1 else 0.0)
        values = [wave.A * math.sin(angle + wave.theta * i + shift) + wave.c for i in range(2, params.body.N)]
        table.append([phase, *(scale * v for v in values)])
    return table


def test_the_table_law_is_the_periodic_spline_through_the_rows_times_the_soft_start(rng):
    """Against scipy's periodic CubicSpline evaluated directly, at random times across several periods (the
    phase wraps), with the soft start; the rate against a central difference."""
    phases = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.01, 0.99, 9)]))
    values = rng.normal(size=(phases.size, 3))
    values[-1] = values[0]
    table = check_table(np.column_stack([phases, values]).tolist(), "test")
    shape = np.concatenate([NO_HARMONICS, spline_tail(table)])
    spline = CubicSpline(phases, values, bc_type="periodic")
    omega, soft = 1.7, 0.8
    for t in rng.uniform(0.0, 20.0, 25):
        command, rate = travelling_wave(t, 5, 0.0, omega, 0.3, 0.0, 0.0, soft, shape)
        phase = (omega * t / (2 * math.pi)) % 1.0
        np.testing.assert_allclose(command, spline(phase) * (1 - math.exp(-soft * t)), rtol=1e-12, atol=1e-14)
        h = 1e-6
        ahead = travelling_wave(t + h, 5, 0.0, omega, 0.3, 0.0, 0.0, soft, shape)[0]
        behind = travelling_wave(t - h, 5, 0.0, omega, 0.3, 0.0, 0.0, soft, shape)[0]
        np.testing.assert_allclose(rate, (ahead - behind) / (2 * h), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("integrator, rel", [("fast", 1e-6), ("reference", 1e-6)])
def test_a_table_of_the_sine_drives_the_worm_as_the_sine_does(integrator, rel):
    """Table 1's sine sampled at 65 phases per joint: the mean speed of the reference worm (N = 10) within 1e-6 of
    the sine's, the same stick events; the gap falls at the spline's fourth order (17 rows: ~16x that of 33)."""
    base = Params().updated({**SHORT, "solver.integrator": integrator})
    sine = simulate_metrics(base)
    gaps = []
    for rows in (17, 33, 65) if integrator == "fast" else (65,):
        table = simulate_metrics(base.updated({"drive.table": sine_table(base, rows), "drive.A": 0.0}))
        gaps.append(abs(table.mean_speed / sine.mean_speed - 1))
        if rows == 65:
            assert table.stick_events == sine.stick_events
    assert gaps[-1] < rel
    if integrator == "fast":
        assert gaps[0] / gaps[1] > 10 and gaps[1] / gaps[2] > 10


@pytest.mark.parametrize("integrator", ["fast", "reference"])
def test_a_lateral_table_drives_the_snake_as_its_wave_does(integrator):
    """The snake's lateral wave (with an offset) as a table of 65 rows: ground speed within 1e-5 in both
    integrators (the spatial model's laws take tables too)."""
    snake = load_config("examples/snake.toml").updated(
        {"body.N": 8, "run.t_end": 6.0, "run.t_settle": 2.0, "drive_lateral.theta": 0.8, "drive_lateral.c": 0.05}
    )
    snake = snake.updated({"solver.integrator": integrator})
    wave = simulate_metrics(snake)
    table = sine_table(snake, 65, lateral=True)
    tabled = simulate_metrics(
        snake.updated({"drive_lateral.table": table, "drive_lateral.A": 0.0, "drive_lateral.c": 0.0})
    )
    assert tabled.mean_ground_speed == pytest.approx(wave.mean_ground_speed, rel=1e-5)


def test_a_vertical_table_drives_the_spatial_model_as_its_wave_does():
    """The snake with a vertical wave too (A = 0.2 rad), that wave as a table of 65 rows: the spatial model's
    vertical angles take tables as its lateral ones do (fast integrator, ground speed within 1e-5)."""
    snake = load_config("examples/snake.toml").updated(
        {"body.N": 8, "run.t_end": 6.0, "run.t_settle": 2.0, "drive.A": 0.2, "drive.theta": 0.5}
    )
    wave = simulate_metrics(snake)
    tabled = simulate_metrics(snake.updated({"drive.table": sine_table(snake, 65), "drive.A": 0.0}))
    assert tabled.mean_ground_speed == pytest.approx(wave.mean_ground_speed, rel=1e-5)
    assert tabled.max_rod_angle == pytest.approx(wave.max_rod_angle, rel=1e-4)


def test_a_table_of_torques_k_times_the_rest_angles_is_the_angle_law():
    """Under the torque law a table of k psi0 gives the angle law's table run (the same spline, scaled)."""
    base = Params().updated(SHORT)
    angles = base.updated({"drive.table": sine_table(base, 33), "drive.A": 0.0})
    torques = base.updated(
        {"drive.law": "torque", "drive.table": sine_table(base, 33, scale=base.joints.k), "drive.A": 0.0}
    )
    a, b = simulate_metrics(angles), simulate_metrics(torques)
    assert b.mean_speed == pytest.approx(a.mean_speed, rel=1e-9)
    assert (a.stick_events, a.slip_events) == (b.stick_events, b.slip_events)


def test_the_example_table_loads_beside_its_config_and_is_saved_inline(tmp_path):
    """examples/square_wave.toml names its CSV relative to itself (a header row of joint names); the run's saved
    config holds the table's numbers, so the run folder alone reproduces it."""
    params = load_config("examples/square_wave.toml").updated({"run.t_end": 4.0, "run.t_settle": 2.0})
    assert len(params.drive.table) == 49 and len(params.drive.table[0]) == params.body.N - 1
    r = simulate(params)
    r.save(tmp_path / "run")
    again = load_config(tmp_path / "run" / "config.toml")
    assert again == params
    assert simulate_metrics(again).mean_speed == r.metrics.mean_speed


def _write(path, rows) -> str:
    path.write_text("\n".join(",".join(str(v) for v in row) for row in rows) + "\n", encoding="utf-8")
    return str(path)


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda rows: [row[:5] for row in rows], "4 command columns for 8 joints"),
        (lambda rows: rows[:-1], "must run from 0 to 1"),
        (lambda rows: [*rows[:-1], [1.0, *(v + 0.1 for v in rows[-1][1:])]], "not periodic"),
        (lambda rows: [rows[0], rows[2], rows[1], *rows[3:]], "must increase strictly"),
        (lambda rows: [*rows[:3], [rows[3][0], "x", *rows[3][2:]], *rows[4:]], "row 4 holds something"),
        (lambda rows: rows[:2] + rows[-1:], "at least 4 rows"),
        (lambda rows: [*rows[:5], rows[5][:-1], *rows[6:]], "row 6 has 8 columns, row 1 has 9"),
        (
            lambda rows: [["phase", *(f"j{k}" for k in range(2, 11))], *rows],
            "the header has 10 columns, the rows below",
        ),
    ],
    ids=["columns", "phase-end", "periodic", "order", "number", "rows", "ragged", "header"],
)
def test_bad_tables_are_refused_in_one_line_before_anything_runs(tmp_path, capsys, edit, words):
    base = Params().updated(SHORT)
    csv_file = _write(tmp_path / "bad.csv", edit(sine_table(base, 9)))
    with pytest.raises(ConfigError, match=words):
        base.updated({"drive.table": csv_file, "drive.A": 0.0})
    out = tmp_path / "never"
    argv = ["simulate", "--set", "body.N=10", "--set", "drive.A=0", "--set", f"drive.table={csv_file}"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_table_with_a_wave_or_a_missing_file_is_refused(tmp_path):
    base = Params().updated(SHORT)
    with pytest.raises(ConfigError, match="drive.table replaces the wave"):
        base.updated({"drive.table": sine_table(base, 9)})  # drive.A = 1.3 still set
    with pytest.raises(ConfigError, match="the table cannot be read"):
        base.updated({"drive.table": str(tmp_path / "absent.csv"), "drive.A": 0.0})
