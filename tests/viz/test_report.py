"""``wormsim report``: one self-contained page with the run's numbers as saved, its demand table beside the
servo's rating, its figures and an animation that headless Chromium plays; bad input refused before writing."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from vizutil import chromium_dom, run_cli

SERVO_RUN = ["--set", "run.t_end=4", "--set", "run.t_settle=1", "--set", "joints.torque_limit=22"]
SERVO_RUN += ["--set", "joints.speed_limit=3"]
SNAKE = Path(__file__).resolve().parents[2] / "examples" / "snake.toml"


@pytest.fixture(scope="module")
def servo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run") / "servo"
    from wormsim.cli import main

    assert main(["simulate", *SERVO_RUN, "--json", "--out", str(out)]) == 0
    return out


def _chromium_body(page: Path, tmp_path: Path) -> dict[str, str]:
    dom = chromium_dom(page, tmp_path, 4000)
    body = re.search(r"<body[^>]*>", dom)
    assert body, dom[:500]
    return dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(0)))


def _table_rows(text: str, after: str) -> list[list[str]]:
    """The cells of the first table after the heading ``after``."""
    table = re.search(re.escape(after) + r".*?<table>(.*?)</table>", text, re.S)
    assert table, after
    return [re.findall(r"<td[^>]*>(.*?)</td>", row) for row in re.findall(r"<tr[^>]*>(.*?)</tr>", table.group(1))]


def test_the_report_holds_the_run_s_demands_and_chromium_plays_its_animation(servo_run, tmp_path, capsys):
    page = tmp_path / "design.html"
    status, out, err = run_cli(["report", str(servo_run), "--out", str(page)], capsys)
    assert status == 0, err
    assert out.strip() == str(page)
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:|//)", text)  # nothing fetched from elsewhere
    assert text.count('src="data:image/png;base64,') == 2  # torque against speed, energy balance
    ds = xr.open_dataset(servo_run / "result.nc")
    rows = [r for r in _table_rows(text, "Actuator demands</h2>") if r]
    assert [int(r[0]) for r in rows] == ds["joint"].values.tolist()
    peaks = np.array([float(r[1]) for r in rows])
    np.testing.assert_allclose(peaks, ds["joint_peak_torque"].values, rtol=5e-4)  # printed to 4 digits
    np.testing.assert_allclose([float(r[4]) for r in rows], ds["joint_positive_work"].values, rtol=5e-4)
    shares = [int(r[5].rstrip("%")) for r in rows]
    np.testing.assert_allclose(shares, 100 * ds["joint_peak_torque"].values / 22.0, atol=0.51)
    assert ('class="flag"' in text) == any(s >= 95 for s in shares)
    gait = {r[0]: r[1] for r in _table_rows(text, "Gait</h2>") if r}
    assert gait["joints.torque_limit"] == "22" and gait["body.N"] == "20"
    body = _chromium_body(page, tmp_path)
    assert "data-errors" not in body, body
    assert int(body["data-animation-frames"]) >= 10


def test_a_spatial_run_s_report_has_the_lateral_actuators_table(tmp_path, capsys):
    run = tmp_path / "snake"
    args = ["simulate", "--config", str(SNAKE), "--set", "run.t_end=3", "--set", "run.t_settle=1", "--set", "body.N=8"]
    status, _, err = run_cli([*args, "--json", "--out", str(run)], capsys)
    assert status == 0, err
    page = tmp_path / "snake.html"
    assert run_cli(["report", str(run), "--out", str(page), "--title", "snake"], capsys)[0] == 0
    text = page.read_text(encoding="utf-8")
    assert "<h3>lateral bending</h3>" in text and "<title>snake</title>" in text
    ds = xr.open_dataset(run / "result.nc")
    lateral = [r for r in _table_rows(text, "<h3>lateral bending</h3>") if r]
    np.testing.assert_allclose([float(r[2]) for r in lateral], ds["joint_rms_torque_lateral"].values, rtol=5e-4)


def test_bad_report_input_exits_2_and_writes_nothing(servo_run, tmp_path, capsys):
    page = tmp_path / "design.html"
    for argv, message in [
        (["report", str(tmp_path / "nowhere"), "--out", str(page)], "does not exist"),
        (["report", str(servo_run), "--out", str(tmp_path / "design.pdf")], "give a name ending in .html"),
    ]:
        status, _, err = run_cli(argv, capsys)
        assert status == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not page.exists()
    old = tmp_path / "old"
    old.mkdir()
    ds = xr.open_dataset(servo_run / "result.nc").load()
    ds.drop_vars([v for v in ds.data_vars if str(v).startswith("joint_")]).to_netcdf(old / "result.nc")
    shutil.copy(servo_run / "config.toml", old / "config.toml")
    status, _, err = run_cli(["report", str(old), "--out", str(page)], capsys)
    assert status == 2 and "saved before wormsim kept the actuators' demands" in err
    assert not page.exists()
    page.write_text("mine")
    status, _, err = run_cli(["report", str(servo_run), "--out", str(page)], capsys)
    assert status == 2 and "--force" in err and page.read_text() == "mine"


def _smallest_distance_mm(ds: xr.Dataset) -> float:
    """All pairs of rods that share no node at every saved state, by the closest points of each pair."""
    from wormsim.selfcontact import segment_closest_points

    x, z = ds["x"].values, ds["z"].values
    y = ds["y"].values if "y" in ds else np.zeros_like(x)
    n = x.shape[1]
    best = np.inf
    for k in range(x.shape[0]):
        pos = np.stack([x[k], y[k], z[k]])
        for a in range(n - 3):
            for b in range(a + 2, n - 1):
                best = min(best, segment_closest_points(pos[:, a], pos[:, a + 1], pos[:, b], pos[:, b + 1])[2])
    return 1e3 * best


def _clearance(text: str) -> float:
    note = re.search(r'<p class="note" id="clearance">(.*?)</p>', text, re.S)
    assert note, "no clearance note"
    return float(re.search(r"over the saved states: ([\d.]+) mm", note.group(1)).group(1))


def test_the_report_gives_the_modules_clearance_and_a_thick_body_s_contact(servo_run, tmp_path, capsys):
    """The point chain's report says how thick its modules could be (half the smallest distance between rods that
    share no node); a folding worm at 2 cm says how deep its capsules met, with the radius and the contact's keys
    in its gait table."""
    page = tmp_path / "point.html"
    assert run_cli(["report", str(servo_run), "--out", str(page)], capsys)[0] == 0
    text = page.read_text(encoding="utf-8")
    closest = _smallest_distance_mm(xr.open_dataset(servo_run / "result.nc"))
    assert _clearance(text) == pytest.approx(closest, abs=0.051)
    assert f"modules up to {closest / 2:.1f} mm in radius would not touch" in text
    run = tmp_path / "thick"
    fold = ["--set", "body.N=10", "--set", "drive.theta=5.75", "--set", "run.t_end=6", "--set", "run.t_settle=2"]
    status, _, err = run_cli(["simulate", *fold, "--set", "body.radius=0.02", "--out", str(run)], capsys)
    assert status == 0, err
    page = tmp_path / "thick.html"
    assert run_cli(["report", str(run), "--out", str(page)], capsys)[0] == 0
    text = page.read_text(encoding="utf-8")
    closest = _smallest_distance_mm(xr.open_dataset(run / "result.nc"))
    assert 0.8 * 40 < closest < 40  # they met, the Kelvin-Voigt contact yielding a few mm
    assert _clearance(text) == pytest.approx(closest, abs=0.051)
    assert f"against 2 r = 40.0 mm: they touched, {40 - closest:.1f} mm deep" in text
    gait = {r[0]: r[1] for r in _table_rows(text, "Gait</h2>") if r}
    assert gait["body.radius"] == "0.02" and gait["body.contact_stiffness"] == "unset: equal to ground.k_g"
