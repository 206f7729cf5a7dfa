"""Pictures of spatial runs on synthetic spatial datasets, and planar runs unchanged.

The spatial model is not there yet: a short planar run's Dataset gets a lateral wave
``y = a sin(k x - w t) + v t`` (and the variables the spatial model adds), which is enough to
check what the top views, the 3-D page and the ground tracks show.
"""

from __future__ import annotations

import html
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from PIL import Image
from vizutil import chromium_dom, run_cli

import wormsim
from wormsim.viz.animation import (
    GROUND_FILL,
    SPATIAL_WIDTH_PX,
    TRACK_COLOUR,
    WIDTH_PX,
    FrameRenderer,
    build_scene,
    frame_indices,
)
from wormsim.viz.spatial import (
    com_positions,
    friction_forces,
    ground_motion,
    is_spatial,
    lateral_angles,
    node_positions,
    node_velocities,
    rod_lengths,
)
from wormsim.viz.style import ROD_COLOUR, STATE_COLOURS

AMPLITUDE = 0.08  # m, of the lateral wave
WAVENUMBER = 2 * math.pi  # rad/m: one wave per metre of x
OMEGA = math.pi  # rad/s
DRIFT = 0.05  # m/s, the whole body's lateral drift


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(hex_colour[i : i + 2], 16) for i in (1, 3, 5))


def make_spatial(planar: xr.Dataset) -> xr.Dataset:
    """``planar`` with ``y = a sin(k x - w t) + v t`` and the other variables of the spatial model."""
    ds = planar.copy(deep=True)
    t = ds["time"].values
    x = ds["x"].values
    y = AMPLITUDE * np.sin(WAVENUMBER * x - OMEGA * t[:, None]) + DRIFT * t[:, None]
    ds["y"] = (("time", "node"), y, {"units": "m"})
    ds["vy"] = (("time", "node"), np.gradient(y, t, axis=0), {"units": "m/s"})
    sliding = ds["contact_state"].values == 1
    ds["friction_force_y"] = (("time", "node"), np.where(sliding, -4.0 * np.sign(ds["vy"].values), 0.0))
    heading = np.arctan2(np.diff(y, axis=1), np.diff(x, axis=1))
    ds["psi_lateral"] = (("time", "joint"), np.angle(np.exp(1j * np.diff(heading, axis=1))))
    ds["psi0_lateral"] = (("time", "joint"), 0.3 * np.sin(OMEGA * t[:, None] + 0.33 * ds["joint"].values[None, :]))
    ds["com_y"] = ("time", y.mean(axis=1))
    metrics = json.loads(ds.attrs["metrics_json"])
    window = (t >= metrics["window_start"] - 1e-12) & (t <= metrics["window_end"] + 1e-12)
    tw, cx, cy = t[window], ds["com_x"].values[window], y.mean(axis=1)[window]
    metrics["mean_lateral_speed"] = float((cy[-1] - cy[0]) / (tw[-1] - tw[0]))
    metrics["mean_ground_speed"] = float(math.hypot(cx[-1] - cx[0], cy[-1] - cy[0]) / (tw[-1] - tw[0]))
    ds.attrs["metrics_json"] = json.dumps(metrics)
    ds.attrs.update({k: metrics[k] for k in ("mean_lateral_speed", "mean_ground_speed")})
    return ds


@pytest.fixture(scope="module")
def planar() -> xr.Dataset:
    """A 3 s run of the reference worm (planar), as ``to_xarray`` gives it."""
    params = wormsim.Params().updated({"run.t_end": 3.0, "run.t_settle": 1.0})
    return wormsim.simulate(params).to_xarray()


@pytest.fixture(scope="module")
def spatial(planar: xr.Dataset) -> xr.Dataset:
    return make_spatial(planar)


@pytest.fixture(scope="module")
def spatial_dir(spatial: xr.Dataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic spatial run saved as a run directory (``result.nc``)."""
    out = tmp_path_factory.mktemp("spatial") / "run"
    out.mkdir()
    spatial.to_netcdf(out / "result.nc", engine="netcdf4")
    return out


# --- the accessors ---------------------------------------------------------------------------


def test_planar_runs_read_as_spatial_ones_with_zero_lateral_values(planar):
    x, y, z = node_positions(planar)
    np.testing.assert_array_equal(x, planar["x"].values)
    np.testing.assert_array_equal(z, planar["z"].values)
    assert y.shape == x.shape and not y.any()
    assert not node_velocities(planar)[1].any()
    fx, fy = friction_forces(planar)
    np.testing.assert_array_equal(fx, planar["friction_force"].values)
    assert not fy.any()
    lateral, drive = lateral_angles(planar)
    assert lateral.shape == planar["psi"].shape and not lateral.any() and not drive.any()
    assert not com_positions(planar)[1].any()
    assert not is_spatial(planar)
    np.testing.assert_allclose(rod_lengths(planar), np.hypot(np.diff(x, axis=1), np.diff(z, axis=1)))
    motion = ground_motion(planar)
    metrics = json.loads(planar.attrs["metrics_json"])
    assert motion.forward == metrics["mean_speed"] and motion.lateral == 0.0
    assert motion.ground == pytest.approx(abs(metrics["mean_speed"])) and motion.heading == 0.0
    # a spatial-format file of a planar run (y and the lateral angles all zero) is planar too
    zeros = planar.assign(y=planar["x"] * 0.0, psi_lateral=planar["psi"] * 0.0)
    assert not is_spatial(zeros)


def test_spatial_runs_are_recognised_by_y_or_by_a_lateral_angle(planar, spatial):
    assert is_spatial(spatial)
    np.testing.assert_array_equal(node_positions(spatial)[1], spatial["y"].values)
    np.testing.assert_array_equal(friction_forces(spatial)[1], spatial["friction_force_y"].values)
    np.testing.assert_array_equal(lateral_angles(spatial)[0], spatial["psi_lateral"].values)
    bent_in_plane = planar.assign(psi_lateral=planar["psi"] * 0.0 + 1e-3)  # no y, but a lateral angle
    assert is_spatial(bent_in_plane)
    # com_y falls back to the nodes' mean y when it is not stored
    np.testing.assert_allclose(com_positions(spatial.drop_vars("com_y"))[1], spatial["y"].values.mean(axis=1))
    rods = rod_lengths(spatial)
    x, y, z = (spatial[n].values for n in ("x", "y", "z"))
    np.testing.assert_allclose(
        rods[:, 3], np.sqrt((x[:, 4] - x[:, 3]) ** 2 + (y[:, 4] - y[:, 3]) ** 2 + (z[:, 4] - z[:, 3]) ** 2)
    )


def test_ground_motion_uses_the_metrics_and_falls_back_to_the_centre_of_mass(spatial):
    metrics = json.loads(spatial.attrs["metrics_json"])
    motion = ground_motion(spatial)
    assert motion.lateral == metrics["mean_lateral_speed"] and motion.ground == metrics["mean_ground_speed"]
    assert motion.lateral == pytest.approx(DRIFT, abs=0.01)  # the drift, and a little of the wave
    assert motion.heading == pytest.approx(math.atan2(motion.lateral, motion.forward))
    stripped = spatial.copy()
    stripped.attrs["metrics_json"] = json.dumps(
        {k: v for k, v in metrics.items() if k not in ("mean_lateral_speed", "mean_ground_speed")}
    )
    computed = ground_motion(stripped)
    assert computed.lateral == pytest.approx(motion.lateral, rel=1e-9)
    assert computed.ground == pytest.approx(math.hypot(metrics["mean_speed"], motion.lateral), rel=1e-9)


# --- the animation frames --------------------------------------------------------------------


def _panel(frame: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    left, top, right, bottom = box
    return frame[top:bottom, left:right]


def _has(pixels: np.ndarray, hex_colour: str) -> int:
    return int((pixels.reshape(-1, 3) == _rgb(hex_colour)).all(axis=1).sum())


def test_a_planar_frame_keeps_its_size_and_single_side_view(planar):
    indices = frame_indices(planar["time"].values, 10.0, 1.0, 1.0, 2.0)
    scene = build_scene(planar, indices)
    assert not scene.spatial and not scene.top_view and scene.width_px == WIDTH_PX
    renderer = FrameRenderer(scene)
    frame = renderer.draw(4)
    assert frame.shape == (scene.height_px, WIDTH_PX, 3) and scene.height_px % 16 == 0
    assert len(renderer.figure.axes) == 1 and list(renderer.panels) == ["side"]
    left, top, right, bottom = renderer.panels["side"]
    assert (left, top, WIDTH_PX - right, scene.height_px - bottom) == (58, 40, 14, 42)  # the release's margins
    # a planar run written in the spatial format (y, friction_force_y, psi_lateral, com_y all zero)
    # draws exactly the same pixels
    zero = planar.assign(
        y=planar["x"] * 0.0,
        vy=planar["x"] * 0.0,
        friction_force_y=planar["x"] * 0.0,
        psi_lateral=planar["psi"] * 0.0,
        psi0_lateral=planar["psi"] * 0.0,
        com_y=planar["com_x"] * 0.0,
    )
    np.testing.assert_array_equal(FrameRenderer(build_scene(zero, indices)).draw(4), frame)


def test_a_spatial_frame_has_the_top_view_beside_the_side_view(spatial):
    indices = frame_indices(spatial["time"].values, 10.0, 1.0, 1.0, 2.0)
    scene = build_scene(spatial, indices)
    assert scene.spatial and scene.top_view and scene.width_px == SPATIAL_WIDTH_PX
    renderer = FrameRenderer(scene)
    k = 8
    frame = renderer.draw(k)
    assert frame.shape == (scene.height_px, SPATIAL_WIDTH_PX, 3) and scene.height_px % 16 == 0
    side, top = (_panel(frame, renderer.panels[name]) for name in ("side", "top"))
    assert renderer.panels["side"][2] < renderer.panels["top"][0]  # side by side, not overlapping
    assert side.shape == top.shape
    states = {int(s) for s in np.unique(scene.state[k])}
    for view in (side, top):  # the body, in its contact colours, is in both views
        assert _has(view, ROD_COLOUR) > 100
        for state in states:
            assert _has(view, STATE_COLOURS[state]) > 5, state
        assert _has(view, GROUND_FILL) > 1000
    # the top view draws y at the side view's scale: the rods' pixels span the nodes' y range
    left, top_px, right, bottom = renderer.panels["top"]
    px_per_m = (right - left) / scene.view_width
    rows = np.nonzero((top == _rgb(ROD_COLOUR)).all(axis=2).any(axis=1))[0]
    spread_px = rows.max() - rows.min()
    expected = (scene.y[k].max() - scene.y[k].min()) * px_per_m
    assert expected > 20  # the wave is visible
    assert abs(spread_px - expected) < 8  # within the rods' line width and the markers
    # the side view shows z, not y: its rods span the (much smaller) height of the body
    rows = np.nonzero((side == _rgb(ROD_COLOUR)).all(axis=2).any(axis=1))[0]
    assert abs((rows.max() - rows.min()) - (scene.z[k].max() - scene.z[k].min()) * px_per_m) < 8
    # the ground tracks appear behind the body as it moves

    assert _has(_panel(renderer.draw(0), renderer.panels["top"]), TRACK_COLOUR) == 0
    assert _has(_panel(renderer.draw(k), renderer.panels["top"]), TRACK_COLOUR) > 50


def test_animate_writes_spatial_gif_png_and_mp4_with_both_views(spatial_dir, tmp_path, capsys):
    gif = tmp_path / "snake.gif"
    status, _, err = run_cli(
        ["animate", str(spatial_dir), "--out", str(gif), "--fps", "5", "--t-start", "1", "--t-end", "2"], capsys
    )
    assert status == 0, err
    middle = SPATIAL_WIDTH_PX // 2
    with Image.open(gif) as image:
        assert image.n_frames == 6 and image.size[0] == SPATIAL_WIDTH_PX
        image.seek(3)
        frame = np.asarray(image.convert("RGB"))
    for half in (frame[40:-42, :middle], frame[40:-42, middle:]):  # below the legend, above the x labels
        assert _has(half, ROD_COLOUR) > 100
        assert any(_has(half, STATE_COLOURS[s]) > 5 for s in range(3))
    png = tmp_path / "snake.png"
    status, _, err = run_cli(["animate", str(spatial_dir), "--out", str(png), "--t-start", "2"], capsys)
    assert status == 0, err
    with Image.open(png) as image:
        assert image.size[0] == SPATIAL_WIDTH_PX and image.size[1] % 16 == 0
    import imageio_ffmpeg

    mp4 = tmp_path / "snake.mp4"
    status, _, err = run_cli(
        ["animate", str(spatial_dir), "--out", str(mp4), "--fps", "5", "--t-start", "1", "--t-end", "1.6"], capsys
    )
    assert status == 0, err
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    assert meta["size"][0] == SPATIAL_WIDTH_PX
    assert len(list(reader)) == 4


# --- the HTML page's 3-D view ----------------------------------------------------------------

_HARNESS = r"""<script>
window.addEventListener("load", function () {
  var out = {};
  try {
    var v = window.wormsimView, c = document.getElementById("worm3d");
    var slider = document.getElementById("slider");
    slider.value = "0"; slider.dispatchEvent(new Event("input"));  // pauses and shows the first frame
    var before = c.toDataURL(), rot0 = v.rotation, r = c.getBoundingClientRect();
    var px = r.left + r.width / 2, py = r.top + r.height / 2;
    c.dispatchEvent(new MouseEvent("mousedown", {clientX: px, clientY: py, bubbles: true}));
    for (var i = 1; i <= 5; i++) {
      window.dispatchEvent(new MouseEvent("mousemove", {clientX: px + 16 * i, clientY: py + 6 * i, bubbles: true}));
    }
    window.dispatchEvent(new MouseEvent("mouseup", {clientX: px + 80, clientY: py + 30, bubbles: true}));
    var dragged = c.toDataURL(), rot1 = v.rotation;
    c.dispatchEvent(new WheelEvent("wheel", {deltaY: -300, clientX: px, clientY: py, bubbles: true, cancelable: true}));
    var zoomed = c.toDataURL(), zoom = v.zoom;
    var data = c.getContext("2d").getImageData(0, 0, c.width, c.height).data, colours = {};
    var wanted = JSON.parse(document.getElementById("worm-data").textContent).colours.states;
    wanted.forEach(function (h) { colours[h] = 0; });
    for (var p = 0; p < data.length; p += 4) {
      var h = "#" + [data[p], data[p + 1], data[p + 2]].map(function (b) { return ("0" + b.toString(16)).slice(-2); })
        .join("").toUpperCase();
      if (h in colours) colours[h] += 1;
    }
    slider.value = slider.max; slider.dispatchEvent(new Event("input"));
    var later = c.toDataURL();
    c.dispatchEvent(new MouseEvent("dblclick", {bubbles: true}));
    out = {
      rot0: rot0, rot1: rot1, zoom: zoom, frame: v.frame, changedByDrag: dragged !== before,
      changedByWheel: zoomed !== dragged, changedByTime: later !== zoomed, colours: colours,
      reset: v.rotation, draws: v.draws
    };
  } catch (e) {
    out = {error: String(e)};
  }
  document.body.setAttribute("data-test", JSON.stringify(out));
});
</script>
"""


def _chromium_dom(page: Path, tmp_path: Path) -> str:
    return chromium_dom(page, tmp_path, 2000)


def _html_data(path: Path) -> dict:
    match = re.search(r'<script id="worm-data" type="application/json">(.*?)</script>', path.read_text("utf-8"), re.S)
    assert match
    return json.loads(match.group(1))


def test_html_of_a_planar_run_has_no_3d_view(planar, tmp_path):
    from wormsim.viz.animation import animate

    out = tmp_path / "worm.html"
    animate(planar, out, t_end=1.0, progress=False)
    text = out.read_text("utf-8")
    assert "worm3d" not in text and "wormsimView =" not in text
    assert "y" not in _html_data(out) and "view3d" not in _html_data(out)


def test_html_3d_view_rotates_with_the_mouse_zooms_and_plays_in_headless_chromium(spatial_dir, tmp_path, capsys):
    out = tmp_path / "snake.html"
    status, _, err = run_cli(["animate", str(spatial_dir), "--out", str(out), "--t-end", "2"], capsys)
    assert status == 0, err
    text = out.read_text("utf-8")
    assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:|//)", text)  # nothing fetched from elsewhere
    data = _html_data(out)
    assert len(data["y"]) == 41 and len(data["y"][0]) == 20 and len(data["comy"]) == 41
    assert data["view"]["px"][0] == WIDTH_PX  # the page's side view keeps its width
    harnessed = tmp_path / "harnessed.html"
    harnessed.write_text(text.replace("</body>", _HARNESS + "</body>"), encoding="utf-8")
    dom = _chromium_dom(harnessed, tmp_path)
    body = re.search(r"<body[^>]*>", dom)
    assert body, dom[:500]
    attrs = {k: html.unescape(v) for k, v in re.findall(r'([\w-]+)="([^"]*)"', body.group(0))}
    assert "data-errors" not in attrs, attrs
    result = json.loads(attrs["data-test"])
    assert "error" not in result, result
    assert result["changedByDrag"] and result["changedByWheel"] and result["changedByTime"]
    assert result["rot1"]["azimuth"] == pytest.approx(result["rot0"]["azimuth"] - 0.8)  # 80 px right
    assert result["rot1"]["elevation"] == pytest.approx(result["rot0"]["elevation"] + 0.3)  # 30 px down
    assert result["zoom"] == pytest.approx(math.exp(0.45))
    assert result["frame"] == 40
    assert result["reset"] == result["rot0"]  # a double click brings the first view back
    shown = {h for h, count in result["colours"].items() if count > 5}
    expected = {STATE_COLOURS[s] for s in np.unique(xr.open_dataset(spatial_dir / "result.nc")["contact_state"][0])}
    assert expected <= shown  # the first frame's nodes, in their contact colours
    assert int(attrs["data-frames-shown"]) >= 2


# --- the figures of `wormsim plot` -----------------------------------------------------------


def _figure_pixels(fig) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3]


def test_planar_runs_get_the_figures_they_got_before(planar):
    from wormsim.viz.run_figures import RUN_FIGURES, joint_angles_figure, rod_length_error, run_figures

    assert list(run_figures(planar)) == list(RUN_FIGURES)
    x, z = planar["x"].values, planar["z"].values
    np.testing.assert_allclose(
        rod_length_error(planar), np.abs(np.hypot(np.diff(x), np.diff(z)) - 0.1) / 0.1, atol=1e-15
    )
    assert all(len(ax.lines) == 2 for ax in joint_angles_figure(planar).axes)  # psi and psi0 only


def test_a_torque_drives_commands_are_saved_and_drawn_as_torques():
    """Under the torque law the saved commands are actuator torques (N m), drawn on an axis of their own, not as
    rest angles on the joint-angle axis."""
    from wormsim.viz.run_figures import joint_angles_figure

    params = wormsim.Params().updated(
        {"run.t_end": 3.0, "run.t_settle": 1.0, "drive.law": "torque", "drive.torque": 650.0}
    )
    ds = wormsim.simulate(params).to_xarray()
    assert ds["psi0"].attrs == {"units": "N m", "long_name": "actuator torque"}
    assert np.abs(ds["psi0"].values).max() > 100.0  # torques, not angles
    fig = joint_angles_figure(ds)
    angle_axes = [ax for ax in fig.axes if ax.get_ylabel().endswith("angle (rad)")]
    torque_axes = [ax for ax in fig.axes if ax.get_ylabel() == "τ_act (N m)"]
    assert len(angle_axes) == len(torque_axes) == 3
    assert all(len(ax.lines) == 1 for ax in angle_axes + torque_axes)
    assert "τ_act (actuator)" in [t.get_text() for t in angle_axes[0].get_legend().get_texts()]


def test_plot_of_a_spatial_run_adds_the_top_view_and_the_ground_tracks(spatial_dir, tmp_path, capsys):
    from wormsim.viz.style import DPI

    out = tmp_path / "figures"
    status, stdout, err = run_cli(["plot", str(spatial_dir), "--out", str(out)], capsys)
    assert status == 0, err
    stems = ["snapshots", "top_view", "ground_tracks", "com_x", "joint_angles", "actuator_torques", "contact_timeline"]
    stems += ["constraint_error", "energy"]
    assert stdout.split() == [str(out / f"{stem}.png") for stem in stems]
    with Image.open(out / "top_view.png") as image:
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.shape[1] == round(7.5 * DPI)
    assert _has(pixels, ROD_COLOUR) > 500 and sum(_has(pixels, c) > 20 for c in STATE_COLOURS) >= 2
    with Image.open(out / "ground_tracks.png") as image:
        assert image.size == (round(7.5 * DPI), round(5.0 * DPI))


def test_top_view_snapshots_draw_each_body_at_its_x_and_y_over_the_last_period(spatial):
    from wormsim.viz.run_figures import snapshot_times, top_view_snapshots_figure

    fig = top_view_snapshots_figure(spatial, count=5)
    ax = fig.axes[0]
    t = spatial["time"].values
    idx = np.abs(t[None, :] - snapshot_times(spatial, 5)[:, None]).argmin(axis=1)
    bodies = [c.get_offsets() for c in ax.collections]  # one scatter of nodes per snapshot
    assert len(bodies) == 5
    levels = ax.get_yticks()
    assert [lab.get_text() for lab in ax.get_yticklabels()] == [f"{t[i]:.2f}" for i in idx]
    shift = None
    for k, i in enumerate(idx):
        np.testing.assert_allclose(bodies[k][:, 0], spatial["x"].values[i])  # true x
        offset = bodies[k][:, 1] - spatial["y"].values[i]  # true y, shifted by its row's level
        np.testing.assert_allclose(offset, offset[0], atol=1e-12)
        shift = offset[0] - levels[k] if shift is None else shift
        assert offset[0] - levels[k] == pytest.approx(shift)  # the same middle line in every row
    assert _has(_figure_pixels(fig), STATE_COLOURS[0]) > 20


def test_ground_tracks_show_the_head_the_centre_of_mass_and_the_mean_ground_velocity(spatial):
    from wormsim.viz.run_figures import ground_tracks_figure
    from wormsim.viz.style import OKABE_ITO

    fig = ground_tracks_figure(spatial)
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.lines}
    np.testing.assert_array_equal(lines["head (node 20)"].get_xdata(), spatial["x"].values[:, -1])
    np.testing.assert_array_equal(lines["head (node 20)"].get_ydata(), spatial["y"].values[:, -1])
    np.testing.assert_array_equal(lines["centre of mass"].get_ydata(), spatial["com_y"].values)
    motion = ground_motion(spatial)
    (arrow,) = [child for child in ax.texts if hasattr(child, "xy")]
    (x1, y1), (x0, y0) = arrow.xy, arrow.xyann
    t = spatial["time"].values
    assert x0 == pytest.approx(np.interp(motion.window_start, t, spatial["com_x"].values))
    assert y0 == pytest.approx(np.interp(motion.window_start, t, spatial["com_y"].values))
    assert math.atan2(y1 - y0, x1 - x0) == pytest.approx(motion.heading)
    assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(motion.ground * (motion.window_end - motion.window_start))
    assert motion.heading > 0.5  # the drift makes this synthetic snake move at a large angle to +x
    pixels = _figure_pixels(fig)
    assert _has(pixels, OKABE_ITO["vermillion"]) > 20 and _has(pixels, OKABE_ITO["blue"]) > 20


def test_joint_angles_of_a_spatial_run_add_the_lateral_angles(spatial):
    from wormsim.viz.run_figures import joint_angles_figure

    fig = joint_angles_figure(spatial)
    first = fig.axes[0]
    lines = {line.get_label(): line for line in first.lines}
    assert len(first.lines) == 4
    np.testing.assert_array_equal(lines["ψ_lat (lateral angle)"].get_ydata(), spatial["psi_lateral"].values[:, 0])
    np.testing.assert_array_equal(lines["ψ⁰_lat (its rest angle)"].get_ydata(), spatial["psi0_lateral"].values[:, 0])
