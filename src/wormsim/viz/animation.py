"""Animations of a run: the worm's masses and rods over the ground, contact states and ground forces.

Formats, chosen by the file's suffix:

- ``.gif``: frames drawn with matplotlib's Agg canvas, written by Pillow;
- ``.mp4``: the same frames, H.264 through the ffmpeg that the imageio-ffmpeg wheel ships;
- ``.html``: one self-contained page (inline JavaScript draws the trajectory, embedded as JSON,
  on a ``<canvas>``; no network access, no matplotlib needed);
- ``.png``: one still frame, at ``t_start``.

The view follows the centre of mass. Nodes are coloured by contact state (air / slip / stick,
colour-blind-safe), the normal ground force of each node is a bar below the ground line and the
friction force an arrow along it, both to one scale (named on the picture) and clipped at a
length of two rods. Time and the distance the centre of mass has travelled are written above.

A spatial run (:func:`wormsim.viz.spatial.is_spatial`) gets a top view (x-y, seen from above,
the ground tracks of the nodes and of the centre of mass faintly behind the body, friction as
arrows in the ground plane) beside the side view, both following the centre of mass at one
scale; its frames are ``SPATIAL_WIDTH_PX`` wide. Its HTML page adds a 3-D view that the mouse
rotates (drag) and zooms (wheel); see :mod:`wormsim.viz._html`. Planar runs look as before.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from wormsim.errors import ConfigError
from wormsim.io import atomic_path, atomic_write_bytes
from wormsim.progress import Progress
from wormsim.viz import require
from wormsim.viz.spatial import com_positions, friction_forces, is_spatial, node_positions, rod_lengths
from wormsim.viz.style import (
    FRICTION_COLOUR,
    NORMAL_FORCE_COLOUR,
    ROD_COLOUR,
    STATE_COLOURS,
    STATE_LABELS,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FORMATS = {".gif": "gif", ".mp4": "mp4", ".html": "html", ".htm": "html", ".png": "png"}
DEFAULT_FPS = 20.0
WIDTH_PX = 800
"""Frame width; the height follows the worm's extent, both multiples of 16 as H.264 wants."""
SPATIAL_WIDTH_PX = 1280
"""Frame width with the top view beside the side view (spatial runs)."""
MIN_HEIGHT_PX, MAX_HEIGHT_PX = 240, 800
_MARGIN_PX = {"left": 58, "right": 14, "bottom": 42, "top": 40}
_PANEL_GAP_PX = 66
"""Between the side view and the top view: room for the top view's y ticks and label."""
GROUND_FILL = "#EFEAE0"
GROUND_MARK = "#8C8270"
GRID_COLOUR = "#DCD3C1"
"""The top view's grid on the ground, one line every rod length, fixed to the world."""
TRACK_COLOUR = "#B9AE98"
"""Ground tracks of the nodes in the top view (the centre of mass's track in ``GROUND_MARK``)."""


def panel_width_px(top_view: bool) -> int:
    """Width of one view's axes in pixels: the side view alone, or each of the two views side by side."""
    if not top_view:
        return WIDTH_PX - _MARGIN_PX["left"] - _MARGIN_PX["right"]
    return (SPATIAL_WIDTH_PX - _MARGIN_PX["left"] - _MARGIN_PX["right"] - _PANEL_GAP_PX) // 2


def check_animation_path(path: Path) -> str:
    """Check that an animation can be written to ``path``, before any work is done.

    Parameters
    ----------
    path : Path
        Target file; its suffix chooses the format (``.gif``, ``.mp4``, ``.html``/``.htm``, ``.png``).

    Returns
    -------
    str
        The format: ``"gif"``, ``"mp4"``, ``"html"`` or ``"png"``.

    Raises
    ------
    ConfigError
        Unknown suffix, a directory in the way, a folder that cannot be written, or a missing package.
    """
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        shown = path.suffix or "no suffix"
        raise ConfigError(f"animation {str(path)!r}: unknown format ({shown}); use .gif, .mp4, .html or .png")
    if path.is_dir():
        raise ConfigError(f"animation {str(path)!r} is a directory")
    folder = path.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise ConfigError(f"animation {str(path)!r}: {str(folder)!r} is not a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"animation {str(path)!r}: cannot write in {str(folder)!r}")
    if fmt in ("gif", "mp4", "png"):
        require("matplotlib", f"{fmt.upper()} animations")
    if fmt == "gif":
        require("PIL", "GIF animations")
    if fmt == "mp4":
        require("imageio_ffmpeg", "MP4 animations")
    return fmt


def frame_indices(
    time: np.ndarray, fps: float, speed: float = 1.0, t_start: float | None = None, t_end: float | None = None
) -> np.ndarray:
    """Sample indices of the frames: one every ``speed / fps`` simulated seconds from ``t_start`` to ``t_end``.

    Parameters
    ----------
    time : ndarray, shape (T,)
        Sample times, increasing, s.
    fps : float
        Frames per second of the animation.
    speed : float
        Simulated seconds per second of animation (1 = real time).
    t_start, t_end : float, optional
        Simulated time span (default: the whole run), s.

    Returns
    -------
    ndarray of int, shape (F,)
        ``F = floor((t_end - t_start) fps / speed) + 1``; each frame shows the sample nearest its time.
    """
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"--fps must be > 0, got {fps!r}")
    if not (math.isfinite(speed) and speed > 0):
        raise ConfigError(f"--speed must be > 0, got {speed!r}")
    t0 = float(time[0]) if t_start is None else float(t_start)
    t1 = float(time[-1]) if t_end is None else float(t_end)
    eps = 1e-9 * max(1.0, abs(float(time[-1])))
    if not (time[0] - eps <= t0 <= time[-1] + eps) or not (time[0] - eps <= t1 <= time[-1] + eps):
        raise ConfigError(f"the time span {t0:g}-{t1:g} s is outside the run ({time[0]:g}-{time[-1]:g} s)")
    if t1 < t0:
        raise ConfigError(f"--t-end ({t1:g} s) is before --t-start ({t0:g} s)")
    step = speed / fps
    count = int(math.floor((t1 - t0) / step + 1e-9)) + 1
    wanted = t0 + step * np.arange(count)
    right = np.clip(np.searchsorted(time, wanted), 1, len(time) - 1)
    nearer_left = (wanted - time[right - 1]) <= (time[right] - wanted)
    return np.where(nearer_left, right - 1, right).astype(np.int64)


def _nice_ceil(value: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten that is >= ``value``."""
    if not (value > 0 and math.isfinite(value)):
        return 1.0
    power = 10.0 ** math.floor(math.log10(value))
    for factor in (1.0, 2.0, 5.0, 10.0):
        if factor * power >= value * (1 - 1e-12):
            return factor * power
    return 10.0 * power


@dataclass(frozen=True)
class Scene:
    """What every frame shows, with the fixed geometry of the view.

    Attributes
    ----------
    time : ndarray, shape (F,)
        Time of each frame, s.
    x, z : ndarray, shape (F, N)
        Node positions, m.
    state : ndarray, shape (F, N)
        Contact state, 0 air, 1 slip, 2 stick.
    normal_force, friction_force : ndarray, shape (F, N)
        Ground forces on the nodes (``friction_force``: its x component), N.
    com_x : ndarray, shape (F,)
        Centre of mass x, the centre of the view, m.
    distance : ndarray, shape (F,)
        ``com_x`` minus its value at the start of the run, m.
    view_width, z_min, z_max : float
        Width of the view and its vertical extent (equal scales on both axes), m.
    force_scale : float
        Drawn length per newton, m/N.
    force_reference : float
        A round force whose drawn length is ``2 L`` (named on the picture), N.
    force_clip : float
        Longest drawn force, m.
    rod_length : float
        Mean rod length at the start, m.
    height_px : int
        Frame height (a multiple of 16); the width is :attr:`width_px`.
    y, friction_y : ndarray, shape (F, N)
        Node y and the friction force's y component (zero for a planar run), m and N.
    com_y : ndarray, shape (F,)
        Centre of mass y, the centre of the top view, m.
    spatial : bool
        The run leaves the x-z plane (:func:`wormsim.viz.spatial.is_spatial`).
    top_view : bool
        The frames show the top view beside the side view.
    y_half : float
        Half the height of the top view, m (its scale is the side view's).
    distance_y : ndarray, shape (F,)
        ``com_y`` minus its value at the start of the run, m.
    """

    time: np.ndarray
    x: np.ndarray
    z: np.ndarray
    state: np.ndarray
    normal_force: np.ndarray
    friction_force: np.ndarray
    com_x: np.ndarray
    distance: np.ndarray
    view_width: float
    z_min: float
    z_max: float
    force_scale: float
    force_reference: float
    force_clip: float
    rod_length: float
    height_px: int
    y: np.ndarray
    friction_y: np.ndarray
    com_y: np.ndarray
    spatial: bool
    top_view: bool
    y_half: float
    distance_y: np.ndarray

    @property
    def n_frames(self) -> int:
        """Number of frames of the scene."""
        return int(self.time.shape[0])

    @property
    def width_px(self) -> int:
        """Frame width: ``WIDTH_PX``, or ``SPATIAL_WIDTH_PX`` with the top view."""
        return SPATIAL_WIDTH_PX if self.top_view else WIDTH_PX


def build_scene(ds: xr.Dataset, indices: np.ndarray, top_view: bool | None = None) -> Scene:
    """The frames ``indices`` of a run's Dataset and the geometry of a view that fits them.

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:meth:`wormsim.result.Result.to_xarray`), planar or spatial.
    indices : ndarray of int, shape (F,)
        Time samples to show (:func:`frame_indices`).
    top_view : bool, optional
        Lay the frames out with the top view beside the side view; default: when the run is spatial.
    """
    x, y, z = node_positions(ds)
    spatial = is_spatial(ds)
    top_view = spatial if top_view is None else bool(top_view)
    rods = rod_lengths(ds)[0]
    rod_length = float(rods.mean()) if rods.size else 0.1
    body_length = float(rods.sum())
    fx, fy, fz = x[indices], y[indices], z[indices]
    normal = np.asarray(ds["normal_force"].values, dtype=float)[indices]
    friction, friction_y = (f[indices] for f in friction_forces(ds))
    tangential = np.hypot(friction, friction_y)
    forces = np.concatenate([normal[normal > 0], tangential[tangential != 0]])
    typical = float(np.percentile(forces, 90)) if forces.size else 1.0  # robust to impact peaks
    reference = _nice_ceil(typical)
    scale = 2.0 * rod_length / reference
    clip = 2.5 * rod_length
    axes_width = panel_width_px(top_view)
    com, com_y = com_positions(ds)
    z_min = -(clip + 0.4 * rod_length)
    z_top = max(float(np.nanmax(fz)), 0.0) + 1.0 * rod_length
    needed = z_top - z_min  # the height either view needs, m
    if top_view:
        spread = float(np.nanmax(np.abs(fy - com_y[indices][:, None]), initial=0.0))
        needed = max(needed, 2.0 * (spread + 1.5 * rod_length))
    width = 1.25 * body_length + 2 * rod_length
    axes_height = axes_width * needed / width
    height = int(math.ceil((axes_height + _MARGIN_PX["top"] + _MARGIN_PX["bottom"]) / 16) * 16)
    height = min(max(height, MIN_HEIGHT_PX), MAX_HEIGHT_PX)
    axes_height = height - _MARGIN_PX["top"] - _MARGIN_PX["bottom"]
    if axes_height * width / axes_width < needed:  # capped: widen the view instead
        width = needed * axes_width / axes_height
    z_max = z_min + width * axes_height / axes_width
    return Scene(
        time=np.asarray(ds["time"].values, dtype=float)[indices],
        x=fx,
        z=fz,
        state=np.asarray(ds["contact_state"].values, dtype=np.int64)[indices],
        normal_force=normal,
        friction_force=friction,
        com_x=com[indices],
        distance=com[indices] - com[0],
        view_width=width,
        z_min=z_min,
        z_max=z_max,
        force_scale=scale,
        force_reference=reference,
        force_clip=clip,
        rod_length=rod_length,
        height_px=height,
        y=fy,
        friction_y=friction_y,
        com_y=com_y[indices],
        spatial=spatial,
        top_view=top_view,
        y_half=0.5 * width * axes_height / axes_width,
        distance_y=com_y[indices] - com_y[0],
    )


def _caption(scene: Scene, k: int) -> str:
    text = f"t = {scene.time[k]:6.2f} s     distance travelled {scene.distance[k]:+.3f} m"
    if scene.spatial:
        text += f" along x, {scene.distance_y[k]:+.3f} m along y"
    return text


def _force_segments(scene: Scene, k: int) -> tuple[list, list]:
    """Line segments of the normal-force bars and of the friction arrows (shaft and head) of frame ``k``."""
    x = scene.x[k]
    bars = []
    for xi, fn in zip(x, scene.normal_force[k], strict=True):
        if fn > 0:
            bars.append([(xi, 0.0), (xi, -min(fn * scene.force_scale, scene.force_clip))])
    arrows = []
    level = -0.5 * scene.rod_length
    head = 0.25 * scene.rod_length
    for xi, ft in zip(x, scene.friction_force[k], strict=True):
        length = min(abs(ft) * scene.force_scale, scene.force_clip)
        if length < 1e-3 * scene.rod_length:
            continue
        sign = 1.0 if ft > 0 else -1.0
        tip = xi + sign * length
        h = min(head, 0.6 * length)
        arrows.append([(xi, level), (tip, level)])
        arrows.append([(tip - sign * h, level + 0.5 * h), (tip, level), (tip - sign * h, level - 0.5 * h)])
    return bars, arrows


def _ground_arrows(scene: Scene, k: int) -> list:
    """Segments of the friction arrows (shaft and head) of frame ``k`` in the ground plane (top view)."""
    arrows = []
    head = 0.25 * scene.rod_length
    for xi, yi, fx, fy in zip(scene.x[k], scene.y[k], scene.friction_force[k], scene.friction_y[k], strict=True):
        magnitude = math.hypot(fx, fy)
        length = min(magnitude * scene.force_scale, scene.force_clip)
        if length < 1e-3 * scene.rod_length:
            continue
        ux, uy = fx / magnitude, fy / magnitude
        tip = (xi + ux * length, yi + uy * length)
        h = min(head, 0.6 * length)
        back = (tip[0] - ux * h, tip[1] - uy * h)
        arrows.append([(xi, yi), tip])
        arrows.append(
            [(back[0] - 0.5 * h * uy, back[1] + 0.5 * h * ux), tip, (back[0] + 0.5 * h * uy, back[1] - 0.5 * h * ux)]
        )
    return arrows


class FrameRenderer:
    """Draws the frames of a :class:`Scene` on one matplotlib Agg canvas, reusing its artists.

    Parameters
    ----------
    scene : Scene
    dpi : float
        Resolution; the frame is ``scene.width_px x scene.height_px`` pixels at 100 dpi.

    Attributes
    ----------
    panels : dict of str to tuple of int
        Pixel box ``(left, top, right, bottom)`` (rows counted from the top, right and bottom
        exclusive) of each view in the frame: ``"side"``, and ``"top"`` when the scene has the top view.
    """

    def __init__(self, scene: Scene, dpi: float = 100.0) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D

        self.scene = scene
        H_PX = scene.height_px  # noqa: N806
        W_PX = scene.width_px  # noqa: N806
        self.figure = Figure(figsize=(W_PX / 100, H_PX / 100), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        m = _MARGIN_PX
        panel = panel_width_px(scene.top_view)
        axes_height = H_PX - m["top"] - m["bottom"]
        lefts = {"side": m["left"]}
        if scene.top_view:
            lefts["top"] = m["left"] + panel + _PANEL_GAP_PX
        self.panels = {name: (left, m["top"], left + panel, m["top"] + axes_height) for name, left in lefts.items()}
        ax = self.figure.add_axes(
            (m["left"] / W_PX, m["bottom"] / H_PX, panel / W_PX, axes_height / H_PX)
            if scene.top_view
            else (
                m["left"] / WIDTH_PX,
                m["bottom"] / H_PX,
                1 - (m["left"] + m["right"]) / WIDTH_PX,
                1 - (m["top"] + m["bottom"]) / H_PX,
            )
        )
        self.ax = ax
        ax.set_ylim(scene.z_min, scene.z_max)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.tick_params(labelsize=8)
        # the ground, with marks every rod length fixed to the world: they slide as the view follows
        lo = float(scene.x.min()) - scene.view_width
        hi = float(scene.x.max()) + scene.view_width
        ax.axhspan(scene.z_min, 0.0, color=GROUND_FILL, zorder=0, lw=0)
        ax.axhline(0.0, color="black", lw=1.2, zorder=1)
        step = scene.rod_length
        marks = np.arange(math.floor(lo / step), math.ceil(hi / step) + 1) * step
        depth = 0.15 * scene.rod_length
        ax.add_collection(
            LineCollection([[(u, 0.0), (u - depth, -depth)] for u in marks], colors="#8C8270", linewidths=0.8, zorder=1)
        )
        self.normal = LineCollection([], colors=NORMAL_FORCE_COLOUR, linewidths=3.0, zorder=2, capstyle="butt")
        self.friction = LineCollection([], colors=FRICTION_COLOUR, linewidths=1.8, zorder=3)
        ax.add_collection(self.normal)
        ax.add_collection(self.friction)
        (self.rods,) = ax.plot([], [], color=ROD_COLOUR, lw=2.0, zorder=4, solid_capstyle="round")
        self.nodes = ax.scatter(
            scene.x[0],
            scene.z[0],
            s=34,
            c=[STATE_COLOURS[0]] * scene.x.shape[1],
            edgecolors="black",
            linewidths=0.6,
            zorder=5,
        )
        self.colours = np.array(STATE_COLOURS)
        self.top = None if not scene.top_view else self._add_top_view(lefts["top"], panel, axes_height)
        if scene.top_view:
            ax.text(0.01, 0.97, "side view", transform=ax.transAxes, ha="left", va="top", fontsize=8, color="#555555")
        self.caption = self.figure.text(
            m["left"] / W_PX, 1 - 12 / H_PX, "", ha="left", va="top", family="monospace", fontsize=10
        )
        handles = [
            Line2D([], [], ls="", marker="o", mfc=c, mec="black", mew=0.6, ms=6, label=label)
            for c, label in zip(STATE_COLOURS, STATE_LABELS, strict=True)
        ]
        handles.append(Line2D([], [], color=NORMAL_FORCE_COLOUR, lw=3, label="normal force"))
        handles.append(Line2D([], [], color=FRICTION_COLOUR, lw=1.8, label="friction"))
        self.figure.legend(
            handles=handles,
            loc="upper right",
            bbox_to_anchor=(1 - m["right"] / W_PX, 1 - 2 / H_PX),
            ncol=5,
            fontsize=8,
            frameon=False,
            handlelength=1.4,
            columnspacing=1.0,
            borderaxespad=0.2,
        )
        ax.text(
            0.995,
            0.03,
            f"force: {scene.force_reference:g} N ≙ {2 * scene.rod_length:.3g} m "
            f"(clipped at {scene.force_clip / scene.force_scale:.3g} N)",
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=7,
            color="#555555",
        )

    def _add_top_view(self, left: int, width: int, height: int) -> dict:
        """The top view's axes (x-y, ground grid fixed to the world) and its artists."""
        from matplotlib.collections import LineCollection

        s = self.scene
        W_PX, H_PX = s.width_px, s.height_px  # noqa: N806
        ax = self.figure.add_axes((left / W_PX, _MARGIN_PX["bottom"] / H_PX, width / W_PX, height / H_PX))
        ax.set_facecolor(GROUND_FILL)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)", labelpad=1)
        ax.tick_params(labelsize=8)
        step = s.rod_length
        lo_x, hi_x = float(s.x.min()) - s.view_width, float(s.x.max()) + s.view_width
        lo_y, hi_y = float(s.y.min()) - 2 * s.y_half, float(s.y.max()) + 2 * s.y_half
        us = np.arange(math.floor(lo_x / step), math.ceil(hi_x / step) + 1) * step
        vs = np.arange(math.floor(lo_y / step), math.ceil(hi_y / step) + 1) * step
        grid = [[(u, lo_y), (u, hi_y)] for u in us] + [[(lo_x, v), (hi_x, v)] for v in vs]
        ax.add_collection(LineCollection(grid, colors=GRID_COLOUR, linewidths=0.6, zorder=0))
        tracks = LineCollection([], colors=TRACK_COLOUR, linewidths=0.9, zorder=1)
        ax.add_collection(tracks)
        (com_track,) = ax.plot([], [], color=GROUND_MARK, lw=0.9, ls=(0, (3, 2)), zorder=1)
        friction = LineCollection([], colors=FRICTION_COLOUR, linewidths=1.8, zorder=3)
        ax.add_collection(friction)
        (rods,) = ax.plot([], [], color=ROD_COLOUR, lw=2.0, zorder=4, solid_capstyle="round")
        nodes = ax.scatter(
            s.x[0], s.y[0], s=34, c=[STATE_COLOURS[0]] * s.x.shape[1], edgecolors="black", linewidths=0.6, zorder=5
        )
        (com,) = ax.plot([], [], ls="", marker="x", ms=6, mew=1.2, color="black", zorder=6)
        ax.text(
            0.01,
            0.97,
            "top view (tracks: nodes, centre of mass dashed)",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=8,
            color="#555555",
            zorder=7,
        )
        return {"ax": ax, "tracks": tracks, "com_track": com_track, "friction": friction, "rods": rods, "nodes": nodes}

    def _draw_top(self, k: int) -> None:
        s, top = self.scene, self.top
        assert top is not None
        top["tracks"].set_segments([np.column_stack([s.x[: k + 1, i], s.y[: k + 1, i]]) for i in range(s.x.shape[1])])
        top["com_track"].set_data(s.com_x[: k + 1], s.com_y[: k + 1])
        top["friction"].set_segments(_ground_arrows(s, k))
        top["rods"].set_data(s.x[k], s.y[k])
        top["nodes"].set_offsets(np.column_stack([s.x[k], s.y[k]]))
        top["nodes"].set_facecolors(self.colours[np.clip(s.state[k], 0, 2)])
        centre_x, centre_y = s.com_x[k], s.com_y[k]
        top["ax"].set_xlim(centre_x - 0.5 * s.view_width, centre_x + 0.5 * s.view_width)
        top["ax"].set_ylim(centre_y - s.y_half, centre_y + s.y_half)

    def draw(self, k: int) -> np.ndarray:
        """Render frame ``k``; returns its pixels, shape (height_px, width_px, 3), uint8 RGB."""
        s = self.scene
        if self.top is not None:
            self._draw_top(k)
        self.rods.set_data(s.x[k], s.z[k])
        self.nodes.set_offsets(np.column_stack([s.x[k], s.z[k]]))
        self.nodes.set_facecolors(self.colours[np.clip(s.state[k], 0, 2)])
        bars, arrows = _force_segments(s, k)
        self.normal.set_segments(bars)
        self.friction.set_segments(arrows)
        centre = s.com_x[k]
        self.ax.set_xlim(centre - 0.5 * s.view_width, centre + 0.5 * s.view_width)
        self.caption.set_text(_caption(s, k))
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


def _render_frames(scene: Scene, progress: Progress):
    renderer = FrameRenderer(scene)
    for k in range(scene.n_frames):
        yield renderer.draw(k)
        progress.update()


def _hex_rgb(colour: str) -> tuple[int, int, int]:
    return (int(colour[1:3], 16), int(colour[3:5], 16), int(colour[5:7], 16))


def _gif_palette(first: np.ndarray, extra: tuple[str, ...] = ()) -> np.ndarray:
    """One palette for every frame, shape (256, 3) uint8: the picture's exact key colours (and their
    blends with white, for anti-aliased edges), then the most common colours of the first frame."""
    from PIL import Image

    keys = [*STATE_COLOURS, NORMAL_FORCE_COLOUR, FRICTION_COLOUR, ROD_COLOUR, GROUND_FILL, "#000000", "#FFFFFF"]
    keys += list(extra)
    colours: list[tuple[int, int, int]] = []
    for key in keys:
        rgb = np.array(_hex_rgb(key), dtype=float)
        for share in (1.0, 0.75, 0.5, 0.25):
            blend = tuple(int(round(v)) for v in share * rgb + (1 - share) * 255.0)
            if blend not in colours:
                colours.append(blend)
    common = Image.fromarray(first).quantize(colors=256 - len(colours), method=Image.Quantize.MEDIANCUT)
    flat = common.getpalette() or []
    for i in range(0, len(flat) - 2, 3):
        rgb = (flat[i], flat[i + 1], flat[i + 2])
        if rgb not in colours and len(colours) < 256:
            colours.append(rgb)
    colours += [colours[-1]] * (256 - len(colours))
    return np.array(colours, dtype=np.uint8)


def _to_palette(frame: np.ndarray, palette: np.ndarray):
    """``frame`` (H, W, 3) as a PIL "P" image of ``palette`` (256, 3), each colour mapped to its nearest entry
    (exactly, unlike Pillow's cached lookup, so key colours stay exact)."""
    from PIL import Image

    code = (frame[..., 0].astype(np.int32) << 16) | (frame[..., 1].astype(np.int32) << 8) | frame[..., 2]
    unique, inverse = np.unique(code.ravel(), return_inverse=True)
    rgb = np.stack([(unique >> 16) & 255, (unique >> 8) & 255, unique & 255], axis=1).astype(np.int32)
    distance = ((rgb[:, None, :] - palette[None, :, :].astype(np.int32)) ** 2).sum(axis=2)
    index = distance.argmin(axis=1).astype(np.uint8)[inverse].reshape(frame.shape[:2])
    image = Image.frombytes("P", (frame.shape[1], frame.shape[0]), np.ascontiguousarray(index).tobytes())
    image.putpalette(palette.ravel().tolist())
    return image


def _write_gif(scene: Scene, path: Path, fps: float, progress: Progress) -> None:
    images = []
    palette = None
    for frame in _render_frames(scene, progress):
        if palette is None:
            palette = _gif_palette(frame, (GRID_COLOUR, TRACK_COLOUR, GROUND_MARK) if scene.top_view else ())
        images.append(_to_palette(frame, palette))
    duration = max(20, round(1000.0 / fps / 10) * 10)  # GIF delays are in hundredths of a second
    with atomic_path(path) as tmp:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0, optimize=False
        )


def _write_mp4(scene: Scene, path: Path, fps: float, progress: Progress) -> None:
    import imageio_ffmpeg

    with atomic_path(path) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp),
            (scene.width_px, scene.height_px),
            fps=fps,
            codec="libx264",
            quality=7,
            macro_block_size=16,
            output_params=["-f", "mp4", "-movflags", "+faststart"],
            ffmpeg_log_level="error",
        )
        writer.send(None)
        try:
            for frame in _render_frames(scene, progress):
                writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()


def _write_png(scene: Scene, path: Path) -> None:
    frame = FrameRenderer(scene)
    frame.draw(0)
    with atomic_path(path) as tmp:
        frame.figure.savefig(tmp, format="png", dpi=frame.figure.dpi)


HEIGHT_3D_PX = 480
"""Height of the HTML page's 3-D view (its width is ``WIDTH_PX``)."""
HOME_VIEW_3D = (-math.pi / 2 + 0.55, 0.5)
"""Azimuth and elevation (rad) of the 3-D view at the start: from behind the right side (-y), 29 deg up."""


def html_page(scene: Scene, fps: float, title: str = "wormsim animation") -> str:
    """One self-contained HTML page that plays ``scene`` on a canvas (inline script, data as JSON).

    When it has drawn frames, the page sets ``data-frames-shown`` (the count) on ``<body>`` and
    names the count in its title; script errors are recorded in ``data-errors``. A spatial scene
    adds the 3-D view (:mod:`wormsim.viz._html`) above the side view; give it a scene built with
    ``top_view=False`` (the side view of the page is ``WIDTH_PX`` wide).
    """
    from wormsim.viz._html import TEMPLATE, VIEW3D_CANVAS, VIEW3D_SCRIPT

    data = {
        "t": np.round(scene.time, 4).tolist(),
        "x": np.round(scene.x, 4).tolist(),
        "z": np.round(scene.z, 4).tolist(),
        "s": scene.state.astype(int).tolist(),
        "fn": np.round(scene.normal_force, 1).tolist(),
        "ft": np.round(scene.friction_force, 1).tolist(),
        "com": np.round(scene.com_x, 4).tolist(),
        "dist": np.round(scene.distance, 4).tolist(),
        "view": {
            "width": scene.view_width,
            "zmin": scene.z_min,
            "zmax": scene.z_max,
            "px": [WIDTH_PX, scene.height_px],
            "margin": _MARGIN_PX,
        },
        "force": {"scale": scene.force_scale, "reference": scene.force_reference, "clip": scene.force_clip},
        "rod": scene.rod_length,
        "fps": fps,
        "colours": {
            "states": list(STATE_COLOURS),
            "labels": list(STATE_LABELS),
            "normal": NORMAL_FORCE_COLOUR,
            "friction": FRICTION_COLOUR,
            "rod": ROD_COLOUR,
            "ground": GROUND_FILL,
        },
    }
    page = TEMPLATE.replace("__VIEW3D_CANVAS__", "").replace("__VIEW3D_SCRIPT__", "")
    if scene.spatial:
        data["y"] = np.round(scene.y, 4).tolist()
        data["fty"] = np.round(scene.friction_y, 1).tolist()
        data["comy"] = np.round(scene.com_y, 4).tolist()
        data["disty"] = np.round(scene.distance_y, 4).tolist()
        data["view3d"] = {
            "px": [WIDTH_PX, HEIGHT_3D_PX],
            "span": scene.view_width,
            "home": list(HOME_VIEW_3D),
        }
        data["colours"].update(grid=GRID_COLOUR, track=TRACK_COLOUR, mark=GROUND_MARK, shadow="#CFC6B4")
        page = TEMPLATE.replace("__VIEW3D_CANVAS__", VIEW3D_CANVAS.replace("__HEIGHT3D__", str(HEIGHT_3D_PX)))
        page = page.replace("__VIEW3D_SCRIPT__", VIEW3D_SCRIPT)
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return page.replace("__TITLE__", title).replace("__HEIGHT__", str(scene.height_px)).replace("__DATA__", payload)


def animate(
    ds: xr.Dataset,
    path: Path,
    *,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    t_start: float | None = None,
    t_end: float | None = None,
    progress: bool = True,
) -> int:
    """Write an animation of a run to ``path``; its suffix chooses the format (see the module).

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:meth:`wormsim.result.Result.to_xarray`, or ``result.nc`` of a run directory).
    path : Path
        ``.gif``, ``.mp4``, ``.html`` (or ``.htm``), or ``.png`` for one still frame at ``t_start``.
    fps : float
        Frames per second of the animation.
    speed : float
        Simulated seconds per second of animation (1 = real time, 2 = twice as fast).
    t_start, t_end : float, optional
        Simulated time span to show (default: the whole run), s.
    progress : bool
        Report the frames drawn on standard error.

    Returns
    -------
    int
        Number of frames written (1 for ``.png``).

    Raises
    ------
    ConfigError
        Bad file name, options or Dataset (checked before anything is written).
    """
    path = Path(path)
    fmt = check_animation_path(path)
    for name in ("x", "z", "contact_state", "normal_force", "friction_force", "com_x"):
        if name not in ds:
            raise ConfigError(f"the Dataset is not a wormsim run: no variable {name!r}")
    time = np.asarray(ds["time"].values, dtype=float)
    if time.size < 1:
        raise ConfigError("the run has no samples")
    indices = frame_indices(time, fps, speed, t_start, t_end)
    if fmt == "png":
        indices = indices[:1]
    scene = build_scene(ds, indices, top_view=False if fmt == "html" else None)
    if fmt == "png":
        _write_png(scene, path)
        return 1
    if fmt == "html":
        atomic_write_bytes(path, html_page(scene, fps).encode("utf-8"))
        return scene.n_frames
    with Progress(scene.n_frames, f"animate {path.name}", "frame", enabled=progress) as bar:
        if fmt == "gif":
            _write_gif(scene, path, fps, bar)
        else:
            _write_mp4(scene, path, fps, bar)
    return scene.n_frames


def still(ds: xr.Dataset, t: float) -> Figure:
    """The animation frame nearest time ``t`` as a Figure (800 px wide at 100 dpi, 1280 with a top view)."""
    time = np.asarray(ds["time"].values, dtype=float)
    indices = frame_indices(time, DEFAULT_FPS, 1.0, t, t)
    renderer = FrameRenderer(build_scene(ds, indices))
    renderer.draw(0)
    return renderer.figure
