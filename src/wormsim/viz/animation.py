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
MIN_HEIGHT_PX, MAX_HEIGHT_PX = 240, 800
_MARGIN_PX = {"left": 58, "right": 14, "bottom": 42, "top": 40}
GROUND_FILL = "#EFEAE0"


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
        Ground forces on the nodes, N.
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
        Frame height (a multiple of 16); the width is ``WIDTH_PX``.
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

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])


def build_scene(ds: xr.Dataset, indices: np.ndarray) -> Scene:
    """The frames ``indices`` of a run's Dataset and the geometry of a view that fits them.

    Parameters
    ----------
    ds : xarray.Dataset
        A run (:meth:`wormsim.result.Result.to_xarray`).
    indices : ndarray of int, shape (F,)
        Time samples to show (:func:`frame_indices`).
    """
    x = np.asarray(ds["x"].values, dtype=float)
    z = np.asarray(ds["z"].values, dtype=float)
    rods = np.hypot(np.diff(x[0]), np.diff(z[0]))
    rod_length = float(rods.mean()) if rods.size else 0.1
    body_length = float(rods.sum())
    fx, fz = x[indices], z[indices]
    normal = np.asarray(ds["normal_force"].values, dtype=float)[indices]
    friction = np.asarray(ds["friction_force"].values, dtype=float)[indices]
    forces = np.concatenate([normal[normal > 0], np.abs(friction[friction != 0])])
    typical = float(np.percentile(forces, 90)) if forces.size else 1.0  # robust to impact peaks
    reference = _nice_ceil(typical)
    scale = 2.0 * rod_length / reference
    clip = 2.5 * rod_length
    axes_width = WIDTH_PX - _MARGIN_PX["left"] - _MARGIN_PX["right"]
    z_min = -(clip + 0.4 * rod_length)
    z_top = max(float(np.nanmax(fz)), 0.0) + 1.0 * rod_length
    width = 1.25 * body_length + 2 * rod_length
    axes_height = axes_width * (z_top - z_min) / width
    height = int(math.ceil((axes_height + _MARGIN_PX["top"] + _MARGIN_PX["bottom"]) / 16) * 16)
    height = min(max(height, MIN_HEIGHT_PX), MAX_HEIGHT_PX)
    axes_height = height - _MARGIN_PX["top"] - _MARGIN_PX["bottom"]
    if axes_height * width / axes_width < z_top - z_min:  # capped: widen the view instead
        width = (z_top - z_min) * axes_width / axes_height
    z_max = z_min + width * axes_height / axes_width
    com = np.asarray(ds["com_x"].values, dtype=float)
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
    )


def _caption(scene: Scene, k: int) -> str:
    return f"t = {scene.time[k]:6.2f} s     distance travelled {scene.distance[k]:+.3f} m"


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


class FrameRenderer:
    """Draws the frames of a :class:`Scene` on one matplotlib Agg canvas, reusing its artists.

    Parameters
    ----------
    scene : Scene
    dpi : float
        Resolution; the frame is ``WIDTH_PX x scene.height_px`` pixels at 100 dpi.
    """

    def __init__(self, scene: Scene, dpi: float = 100.0) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D

        self.scene = scene
        H_PX = scene.height_px  # noqa: N806
        self.figure = Figure(figsize=(WIDTH_PX / 100, H_PX / 100), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        m = _MARGIN_PX
        ax = self.figure.add_axes(
            (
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
        self.caption = self.figure.text(
            m["left"] / WIDTH_PX, 1 - 12 / H_PX, "", ha="left", va="top", family="monospace", fontsize=10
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
            bbox_to_anchor=(1 - m["right"] / WIDTH_PX, 1 - 2 / H_PX),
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

    def draw(self, k: int) -> np.ndarray:
        """Render frame ``k``; returns its pixels, shape (HEIGHT, WIDTH, 3), uint8 RGB."""
        s = self.scene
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


def _gif_palette(first: np.ndarray) -> np.ndarray:
    """One palette for every frame, shape (256, 3) uint8: the picture's exact key colours (and their
    blends with white, for anti-aliased edges), then the most common colours of the first frame."""
    from PIL import Image

    keys = [*STATE_COLOURS, NORMAL_FORCE_COLOUR, FRICTION_COLOUR, ROD_COLOUR, GROUND_FILL, "#000000", "#FFFFFF"]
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
            palette = _gif_palette(frame)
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
            (WIDTH_PX, scene.height_px),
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


def html_page(scene: Scene, fps: float, title: str = "wormsim animation") -> str:
    """One self-contained HTML page that plays ``scene`` on a canvas (inline script, data as JSON).

    When it has drawn frames, the page sets ``data-frames-shown`` (the count) on ``<body>`` and
    names the count in its title; script errors are recorded in ``data-errors``.
    """
    from wormsim.viz._html import TEMPLATE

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
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return TEMPLATE.replace("__TITLE__", title).replace("__HEIGHT__", str(scene.height_px)).replace("__DATA__", payload)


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
    scene = build_scene(ds, indices)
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
    """The animation's frame nearest time ``t`` as a matplotlib Figure (800 px wide at 100 dpi)."""
    time = np.asarray(ds["time"].values, dtype=float)
    indices = frame_indices(time, DEFAULT_FPS, 1.0, t, t)
    renderer = FrameRenderer(build_scene(ds, indices))
    renderer.draw(0)
    return renderer.figure
