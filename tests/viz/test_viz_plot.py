"""``wormsim plot``: run figures, Fig. 6 (``--baumgarte``), scan maps and the optimisation history."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from vizutil import run_cli, saved_short_run, synthetic_scan, write_scan

from wormsim.viz.style import DPI


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A saved 3 s run of the reference worm, shared by the tests of this module."""
    return saved_short_run(tmp_path_factory)


RUN_FIGURES = {  # file stem -> figure size in inches (the figures use no tight bounding box)
    "snapshots": None,
    "com_x": (7.5, 3.6),
    "joint_angles": (7.5, 1.2 + 3 * 1.7),
    "actuator_torques": (9.0, 0.8 + 3.2),
    "contact_timeline": (8.0, 6.0),
    "constraint_error": (7.5, 3.6),
    "energy": (7.5, 7.2),
}


def _png_size(path):
    with Image.open(path) as image:
        image.verify()
    with Image.open(path) as image:
        assert image.format == "PNG"
        return image.size


def test_run_figures_are_written_as_pngs_of_their_size(run_dir, tmp_path, capsys):
    out = tmp_path / "figures"
    status, stdout, err = run_cli(["plot", str(run_dir), "--out", str(out)], capsys)
    assert status == 0, err
    printed = stdout.split()
    assert printed == [str(out / f"{stem}.png") for stem in RUN_FIGURES]
    for stem, inches in RUN_FIGURES.items():
        width, height = _png_size(out / f"{stem}.png")
        if inches is None:
            assert width == round(7.5 * DPI) and height >= 3.5 * DPI
        else:
            assert (width, height) == (round(inches[0] * DPI), round(inches[1] * DPI))
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{stem}.png" for stem in RUN_FIGURES)  # no leftovers


def test_svg_format(run_dir, tmp_path, capsys):
    from wormsim.viz.data import open_run
    from wormsim.viz.run_figures import com_figure
    from wormsim.viz.style import save_figure

    path = save_figure(com_figure(open_run(run_dir)), tmp_path, "com_x", "svg")
    assert path.read_text(encoding="utf-8").lstrip().startswith(("<?xml", "<svg"))


def test_the_plotted_run_quantities_are_consistent(run_dir):
    from wormsim.viz.data import open_run, run_metrics
    from wormsim.viz.run_figures import drive_period, energy_terms, rod_length_error, snapshot_times

    ds = open_run(run_dir)
    e = energy_terms(ds)
    # the balance the energy figure shows closes (first-order fast integrator: to a small fraction)
    assert e["actuator"][-1] > 100.0
    assert np.abs(e["residual"]).max() < 1e-3 * e["actuator"][-1]
    assert e["dissipated"][-1] > 0.9 * e["actuator"][-1]
    # the constraint error plotted is within the run's own bound
    err = rod_length_error(ds)
    assert err.shape == (ds.sizes["time"], ds.sizes["rod"])
    assert err.max() <= run_metrics(ds)["max_constraint_error"] * (1 + 1e-9)
    # the snapshots span the last drive period, or the whole run when it is shorter (here 3 s < pi s)
    assert drive_period(ds) == pytest.approx(math.pi)  # omega = 2 rad/s
    np.testing.assert_allclose(snapshot_times(ds), np.linspace(0.0, 3.0, 9))


def test_fig6_without_baumgarte_the_rod_drifts_and_with_it_the_error_stays_bounded(tmp_path):
    from wormsim.viz.baumgarte import save_baumgarte_figure

    path, drift = save_baumgarte_figure(tmp_path, progress=False)
    assert _png_size(path) == (round(7.5 * DPI), round(4.0 * DPI))
    assert drift.settings == (0.0, 10.0)
    t = drift.time
    free, stabilised = drift.error
    early, late = (t > 0.5) & (t <= 2.0), t >= 15.0
    assert free[late].max() > 10 * free[early].max()  # grows
    assert np.all(np.diff(free[t >= 5.0][::100]) > 0)  # and keeps growing
    assert stabilised.max() < 1e-5  # bounded over all 32 revolutions
    assert stabilised[late].max() < 0.05 * free[late].max()
    assert stabilised[late].max() < 3 * stabilised[early].max()  # not growing


def test_plot_baumgarte_alone_needs_no_path(tmp_path, capsys):
    status, stdout, err = run_cli(["plot", "--baumgarte", "--out", str(tmp_path / "f")], capsys)
    assert status == 0, err
    assert stdout.split() == [str(tmp_path / "f" / "baumgarte.png")]


@pytest.mark.parametrize(
    ("keys", "stems"),
    [
        (["drive.omega"], ["scan_line"]),
        (["joints.k", "drive.omega"], ["scan_heatmap"]),
        (["joints.k", "drive.omega", "drive.A"], ["scan_slices", "scan_max"]),
    ],
)
def test_scan_figures_by_number_of_keys(tmp_path, capsys, keys, stems):
    store = tmp_path / "scan.zarr"
    write_scan(store, keys)
    status, stdout, err = run_cli(["plot", str(store), "--out", str(tmp_path / "f")], capsys)
    assert status == 0, err
    assert stdout.split() == [str(tmp_path / "f" / f"{s}.png") for s in stems]
    for stem in stems:
        width, height = _png_size(tmp_path / "f" / f"{stem}.png")
        assert width >= 6 * DPI and height >= 4 * DPI


def test_scan_maps_hold_the_best_point_and_the_maximum_over_the_other_keys():
    import xarray as xr

    from wormsim.viz.scan_figures import best_point, pair_map, scan_keys

    keys = ["joints.k", "drive.omega", "drive.A"]
    grid, speed = synthetic_scan(keys)
    ds = xr.Dataset(
        {"mean_speed": (keys, speed)},
        coords={k: v for k, v in grid.items()},
        attrs={"wormsim_scan": json.dumps({"grid": grid})},
    )
    assert scan_keys(ds) == keys
    best = best_point(ds)
    assert best == {"joints.k": 300.0, "drive.omega": 3.0, "drive.A": 1.5}
    sliced = pair_map(ds, "joints.k", "drive.A", "best")
    assert sliced.dims == ("drive.A", "joints.k")
    np.testing.assert_array_equal(sliced.values, speed[:, 2, :].T)
    maxed = pair_map(ds, "joints.k", "drive.A", "max")
    np.testing.assert_array_equal(maxed.values, np.nanmax(speed, axis=1).T)


def test_folded_gaits_are_masked_from_the_best_point_and_the_maps(tmp_path, capsys):
    import xarray as xr

    from wormsim.viz.scan_figures import best_point, mask_folded, pair_map

    keys = ["joints.k", "drive.omega", "drive.A"]
    grid, speed = synthetic_scan(keys)
    angle = np.full(speed.shape, 1.0)
    angle[tuple(np.unravel_index(np.nanargmax(speed), speed.shape))] = 3.0  # the fastest point folds
    ds = xr.Dataset(
        {"mean_speed": (keys, speed), "max_rod_angle": (keys, angle)},
        coords={k: v for k, v in grid.items()},
        attrs={"wormsim_scan": json.dumps({"grid": grid})},
    )
    masked = mask_folded(ds, 90.0)
    unfolded = np.where(angle <= np.pi / 2, speed, np.nan)
    best = best_point(masked)
    assert masked["mean_speed"].sel(best).item() == np.nanmax(unfolded)
    np.testing.assert_array_equal(pair_map(masked, "joints.k", "drive.A", "max").values, np.nanmax(unfolded, axis=1).T)
    store = tmp_path / "scan.zarr"
    ds.to_zarr(store, consolidated=False)
    code, out, err = run_cli(["plot", str(store), "--out", str(tmp_path / "f"), "--max-rod-angle", "90"], capsys)
    assert code == 0 and len(out.split()) == 2
    code, out, err = run_cli(["plot", str(store), "--out", str(tmp_path / "g"), "--max-rod-angle", "0"], capsys)
    assert code == 2 and "must be in (0, 180] degrees" in err and not (tmp_path / "g").exists()


def _write_log(folder, values, objective="mean_speed"):
    """An optimisation log as ``wormsim optimize`` writes it: ``objective`` is the minimised score
    (minus the mean speed; 10^6 for a failure), the metric has its own column."""
    folder.mkdir()
    lines = []
    for n, v in enumerate(values):
        score = 1e6 if v is None else (-v if objective == "mean_speed" else v)
        row = {
            "eval": n,
            "params": {"drive.A": 1.0 + 0.01 * n},
            "objective": score,
            objective: v,
            "status": "ok" if v is not None else "diverged",
            "message": "",
        }
        lines.append(json.dumps(row))
    (folder / "evaluations.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (folder / "optimize.json").write_text(json.dumps({"objective": objective, "method": "nelder-mead"}))


def test_optimisation_figure_and_best_so_far(tmp_path, capsys):
    from wormsim.viz.data import read_optimisation_log
    from wormsim.viz.scan_figures import best_so_far

    _write_log(tmp_path / "opt", [0.02, None, 0.05, 0.03, 0.07, None, 0.06])
    status, stdout, err = run_cli(["plot", str(tmp_path / "opt"), "--out", str(tmp_path / "f")], capsys)
    assert status == 0, err
    assert stdout.split() == [str(tmp_path / "f" / "optimisation.png")]
    assert _png_size(tmp_path / "f" / "optimisation.png") == (round(7.5 * DPI), round(4.2 * DPI))
    log = read_optimisation_log(tmp_path / "opt")
    assert log.maximise and np.isnan(log.objective[[1, 5]]).all()
    np.testing.assert_allclose(log.objective[[0, 2, 4]], [0.02, 0.05, 0.07])  # the speed, not the score
    np.testing.assert_allclose(best_so_far(log), [0.02, 0.02, 0.05, 0.05, 0.07, 0.07, 0.07])
    _write_log(tmp_path / "cot", [5.0, 3.0, None, 4.0, 2.0], objective="cost_of_transport")
    log = read_optimisation_log(tmp_path / "cot")
    assert not log.maximise
    np.testing.assert_allclose(best_so_far(log), [5.0, 3.0, 3.0, 3.0, 2.0])
