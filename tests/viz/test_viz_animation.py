"""``wormsim animate`` and ``wormsim simulate --animate``: GIF, MP4, HTML (in headless Chromium), PNG."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from vizutil import run_cli, saved_short_run

from wormsim.errors import ConfigError
from wormsim.viz.animation import WIDTH_PX, check_animation_path, frame_indices
from wormsim.viz.style import STATE_COLOURS


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A saved 3 s run of the reference worm, shared by the tests of this module."""
    return saved_short_run(tmp_path_factory)


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(hex_colour[i : i + 2], 16) for i in (1, 3, 5))


def test_frames_are_taken_every_speed_over_fps_seconds_at_the_nearest_sample():
    time = np.round(np.arange(3001) * 0.01, 10)
    assert frame_indices(time, 20.0).size == 601  # 30 s at 20 fps, both ends
    assert frame_indices(time, 20.0, speed=2.0).size == 301
    idx = frame_indices(time, 10.0, t_start=1.0, t_end=2.0)
    np.testing.assert_array_equal(idx, np.arange(100, 201, 10))
    assert frame_indices(time, 7.0, t_start=5.0, t_end=5.0).tolist() == [500]
    with pytest.raises(ConfigError, match="outside the run"):
        frame_indices(time, 20.0, t_start=40.0)
    with pytest.raises(ConfigError, match="before"):
        frame_indices(time, 20.0, t_start=2.0, t_end=1.0)
    with pytest.raises(ConfigError, match="fps"):
        frame_indices(time, 0.0)


def test_gif_has_one_frame_per_step_and_shows_the_contact_colours(run_dir, tmp_path, capsys):
    out = tmp_path / "worm.gif"
    status, stdout, err = run_cli(
        ["animate", str(run_dir), "--out", str(out), "--fps", "10", "--t-start", "1", "--t-end", "2"], capsys
    )
    assert status == 0, err
    assert stdout.strip() == str(out)
    assert "11 frames" in err
    with Image.open(out) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == 11
        width, height = gif.size
        assert width == WIDTH_PX and height % 16 == 0 and 240 <= height <= 800
        assert gif.info["duration"] == 100  # ms per frame at 10 fps
        seen = set()
        first = None
        for k in range(gif.n_frames):
            gif.seek(k)
            frame = np.asarray(gif.convert("RGB")).reshape(-1, 3)
            if first is None:
                first = frame.copy()
            seen |= {
                name
                for name, hexc in zip(("air", "slip", "stick"), STATE_COLOURS, strict=True)
                if (frame == _rgb(hexc)).all(axis=1).any()
            }
        assert not np.array_equal(first, frame)  # the worm moved
    import xarray as xr

    with xr.open_dataset(run_dir / "result.nc") as ds:
        states = np.unique(ds["contact_state"].values[100:201:10])
    expected = {("air", "slip", "stick")[s] for s in states}
    assert len(expected) >= 2
    assert seen == expected  # the nodes are drawn in the colours of the states they are in


def test_mp4_decodes_to_the_expected_frame_count_and_size(run_dir, tmp_path, capsys):
    import imageio_ffmpeg

    out = tmp_path / "worm.mp4"
    status, _, err = run_cli(
        ["animate", str(run_dir), "--out", str(out), "--fps", "10", "--t-start", "0.5", "--t-end", "1.4"], capsys
    )
    assert status == 0, err
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    width, height = meta["size"]
    assert width == WIDTH_PX and height % 16 == 0
    assert meta["fps"] == pytest.approx(10.0)
    frames = [np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader]
    assert len(frames) == 10
    assert frames[0].mean() > 150  # a mostly white picture, not a black one
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).max() > 50


def test_png_still_is_one_frame(run_dir, tmp_path, capsys):
    out = tmp_path / "still.png"
    status, _, err = run_cli(["animate", str(run_dir), "--out", str(out), "--t-start", "2"], capsys)
    assert status == 0, err
    with Image.open(out) as png:
        assert png.format == "PNG" and png.size[0] == WIDTH_PX and png.size[1] % 16 == 0


def _html_data(path: Path) -> dict:
    text = path.read_text(encoding="utf-8")
    match = re.search(r'<script id="worm-data" type="application/json">(.*?)</script>', text, re.S)
    assert match
    return json.loads(match.group(1))


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_html_is_self_contained_and_headless_chromium_draws_frames_without_errors(run_dir, tmp_path, capsys):
    out = tmp_path / "worm.html"
    status, _, err = run_cli(["animate", str(run_dir), "--out", str(out), "--t-end", "2"], capsys)
    assert status == 0, err
    text = out.read_text(encoding="utf-8")
    assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:|//)", text)  # nothing fetched from elsewhere
    data = _html_data(out)
    assert len(data["t"]) == 41 and len(data["x"][0]) == 20  # 2 s at 20 fps, 20 nodes
    browser = _chromium()
    if browser is None:
        pytest.skip("Chromium is not installed (Debian package 'chromium'; .ci/run installs it where it can)")
    profile = tmp_path / "profile"
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=3000",
    ]
    proc = subprocess.run(
        [browser, *flags, "--dump-dom", out.resolve().as_uri()], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    body = re.search(r"<body[^>]*>", proc.stdout)
    assert body, proc.stdout[:500]
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(0)))
    assert "data-errors" not in attrs, attrs
    assert "Uncaught" not in proc.stderr
    assert attrs["data-frame-count"] == "41"
    assert int(attrs["data-frames-shown"]) >= 10  # 3 s of virtual time at 20 fps
    assert re.search(r"<title>wormsim animation \(\d+ frames shown\)</title>", proc.stdout)


def test_simulate_animate_writes_the_animation_of_the_run(tmp_path, capsys):
    out = tmp_path / "worm.html"
    status, _, err = run_cli(
        ["simulate", "--set", "run.t_end=1", "--set", "run.t_settle=0.5", "--json", "--animate", str(out)], capsys
    )
    assert status == 0, err
    assert len(_html_data(out)["t"]) == 21  # 1 s at 20 fps


def test_animation_paths_are_checked_before_any_work(tmp_path):
    assert check_animation_path(tmp_path / "new" / "worm.GIF") == "gif"
    assert check_animation_path(tmp_path / "worm.htm") == "html"
    for bad, message in [
        (tmp_path / "worm.avi", "unknown format"),
        (tmp_path / "worm", "unknown format"),
        (tmp_path, "unknown format"),
    ]:
        with pytest.raises(ConfigError, match=message):
            check_animation_path(bad)
    (tmp_path / "dir.gif").mkdir()
    with pytest.raises(ConfigError, match="is a directory"):
        check_animation_path(tmp_path / "dir.gif")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="not a directory"):
        check_animation_path(tmp_path / "file" / "worm.gif")
