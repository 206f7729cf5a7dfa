"""Figures of a parameter scan (``wormsim plot SCAN.zarr``) and of an optimisation (``wormsim plot OPTDIR``).

A scan is an :class:`xarray.Dataset` with one dimension per scanned config key, named as the key
(``"joints.k"``), and ``mean_speed`` (m/s, NaN where a point failed or is not computed) over them.
With one key the figure is a line, with two a heat map, with three or more a matrix of heat maps
(the paper's "5 dimensional parameter diagrams"): one panel per pair of keys, the other keys held
at the best point (``scan_slices``) or maximised over (``scan_max``), the best point marked.
"""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import xarray as xr

from wormsim.errors import ConfigError
from wormsim.progress import Progress
from wormsim.viz.data import SCAN_ATTR, OptimisationLog, ParetoLog
from wormsim.viz.style import MAP_CMAP, OKABE_ITO, key_label, new_figure, save_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

Reduce = Literal["best", "max"]
FOLD_ATTR = "masked_rod_angle_deg"
"""Attribute set by :func:`mask_folded`: the rod-angle limit beyond which points were masked."""
MISSING_COLOUR = "#D9D9D9"
VALUE = "mean_speed"
VALUE_LABEL = "mean speed (m/s)"
OBJECTIVE_LABELS = {
    "mean_speed": "mean speed (m/s)",
    "mean_ground_speed": "mean ground speed (m/s)",
    "cost_of_transport": "cost of transport (–)",
    "distance": "distance (m)",
    "actuator_work": "actuator work (J)",
    "actuator_positive_work": "actuator positive work (J)",
    "peak_joint_torque": "peak joint torque (N m)",
    "rms_joint_torque": "RMS joint torque (N m)",
    "peak_joint_power": "peak joint power (W)",
    "joint_positive_work": "joint positive work (J)",
    "max_rod_angle": "max rod angle (rad)",
}


def scan_keys(ds: xr.Dataset) -> list[str]:
    """The scanned keys, in the order of the scan's grid (or of ``mean_speed``'s dimensions)."""
    dims = list(ds[VALUE].dims)
    try:
        grid = json.loads(ds.attrs.get(SCAN_ATTR, "{}")).get("grid", {})
    except (TypeError, ValueError):
        grid = {}
    ordered = [key for key in grid if key in dims]
    return ordered + [d for d in dims if d not in ordered]


def best_point(ds: xr.Dataset) -> dict[str, float]:
    """The scanned values at the largest mean speed.

    Raises
    ------
    ConfigError
        No point of the scan has a mean speed.
    """
    values = ds[VALUE].transpose(*scan_keys(ds))
    data = np.asarray(values.values, dtype=float)
    if not np.isfinite(data).any():
        raise ConfigError("the scan has no computed point with a mean speed yet")
    where = np.unravel_index(np.nanargmax(data), data.shape)
    return {key: float(values[key].values[i]) for key, i in zip(values.dims, where, strict=True)}


def pair_map(ds: xr.Dataset, x_key: str, y_key: str, reduce: Reduce = "best") -> xr.DataArray:
    """Mean speed over two keys, dims ``(y_key, x_key)``, the other keys at the best point or maximised over."""
    speed = ds[VALUE]
    others = [k for k in scan_keys(ds) if k not in (x_key, y_key)]
    if reduce == "best":
        best = best_point(ds)
        speed = speed.sel({k: best[k] for k in others})
    elif others:
        speed = speed.max(dim=others, skipna=True)
    return speed.transpose(y_key, x_key)


def profile(ds: xr.Dataset, key: str, reduce: Reduce = "best") -> xr.DataArray:
    """Mean speed along one key, the others at the best point or maximised over; dims ``(key,)``."""
    speed = ds[VALUE]
    others = [k for k in scan_keys(ds) if k != key]
    if reduce == "best":
        best = best_point(ds)
        return speed.sel({k: best[k] for k in others})
    return speed.max(dim=others, skipna=True) if others else speed


def _is_geometric(values: np.ndarray) -> bool:
    if values.size < 3 or np.any(values <= 0):
        return False
    ratios = values[1:] / values[:-1]
    return bool(ratios.min() > 1.5 and np.allclose(ratios, ratios[0], rtol=1e-3))


def _edges(values: np.ndarray, geometric: bool) -> np.ndarray:
    """Cell edges around sorted centres, shape (n + 1,)."""
    v = np.log(values) if geometric else values.astype(float)
    if v.size == 1:
        half = 0.5 * abs(v[0]) if v[0] != 0 else 0.5
        e = np.array([v[0] - half, v[0] + half])
    else:
        mid = 0.5 * (v[1:] + v[:-1])
        e = np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])
    return np.exp(e) if geometric else e


def _value_ticks(axis, values: np.ndarray, geometric: bool) -> None:
    """Ticks at the scanned values (when there are few), plain numbers also on a log axis."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator

    if values.size <= 8:
        axis.set_major_locator(FixedLocator(values))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.4g}"))
        axis.set_minor_locator(NullLocator())
    elif geometric:
        axis.set_minor_formatter(NullFormatter())


def _heat(ax: Axes, field: xr.DataArray, norm: Normalize, best: dict[str, float]):
    y_key, x_key = field.dims
    xv, yv = field[x_key].values.astype(float), field[y_key].values.astype(float)
    gx, gy = _is_geometric(xv), _is_geometric(yv)
    mesh = ax.pcolormesh(
        _edges(xv, gx),
        _edges(yv, gy),
        np.ma.masked_invalid(field.values.astype(float)),
        cmap=MAP_CMAP,
        norm=norm,
        shading="flat",
    )
    if gx:
        ax.set_xscale("log")
    if gy:
        ax.set_yscale("log")
    _value_ticks(ax.xaxis, xv, gx)
    _value_ticks(ax.yaxis, yv, gy)
    ax.set_facecolor(MISSING_COLOUR)
    ax.plot(best[x_key], best[y_key], marker="*", ms=12, mfc="white", mec="black", mew=0.9, ls="")
    return mesh


def _norm(ds: xr.Dataset) -> Normalize:
    from matplotlib.colors import Normalize

    data = np.asarray(ds[VALUE].values, dtype=float)
    lo, hi = float(np.nanmin(data)), float(np.nanmax(data))
    if lo == hi:
        lo, hi = lo - 0.5 * abs(lo or 1.0), hi + 0.5 * abs(hi or 1.0)
    return Normalize(lo, hi)


def _best_text(best: dict[str, float], speed: float) -> str:
    return f"best: {speed:.4g} m/s at " + ", ".join(f"{k} = {v:.4g}" for k, v in best.items())


def _failed(ds: xr.Dataset) -> str:
    """What grey cells and crosses stand for: failed or not computed, and folded if masked."""
    limit = ds.attrs.get(FOLD_ATTR)
    return "failed, not computed" + (f" or rods beyond {limit:g} deg" if limit is not None else "")


def mask_folded(ds: xr.Dataset, max_rod_angle_deg: float) -> xr.Dataset:
    """A copy of a scan with ``mean_speed`` NaN where a rod turned beyond ``max_rod_angle_deg`` from +x.

    Such gaits fold the body over itself or tumble (see the README, Metrics).  Stores written before
    the ``max_rod_angle`` variable existed are returned unmasked.
    """
    if "max_rod_angle" not in ds:
        return ds
    out = ds.copy()
    out[VALUE] = ds[VALUE].where(ds["max_rod_angle"] <= math.radians(max_rod_angle_deg))
    out.attrs[FOLD_ATTR] = float(max_rod_angle_deg)
    return out


def scan_line_figure(ds: xr.Dataset) -> Figure:
    """One scanned key: mean speed against it, the best point marked."""
    (key,) = scan_keys(ds)
    speed = ds[VALUE]
    values = speed[key].values.astype(float)
    best = best_point(ds)
    fig = new_figure(6.5, 4.0)
    ax = fig.add_subplot()
    ax.plot(values, speed.values, color="black", marker="o", ms=4, lw=1.2)
    bad = ~np.isfinite(speed.values.astype(float))
    if bad.any():
        ax.plot(
            values[bad],
            np.zeros(bad.sum()),
            ls="",
            marker="x",
            color=OKABE_ITO["vermillion"],
            transform=ax.get_xaxis_transform(),
            clip_on=False,
            label=_failed(ds),
        )
        ax.legend(loc="best", fontsize=8)
    top = float(speed.sel({key: best[key]}))
    ax.plot(best[key], top, marker="*", ms=14, mfc="white", mec="black", ls="")
    if _is_geometric(values):
        ax.set_xscale("log")
    _value_ticks(ax.xaxis, values, _is_geometric(values))
    ax.set_xlabel(key_label(key))
    ax.set_ylabel(VALUE_LABEL)
    ax.grid(alpha=0.3)
    ax.set_title(_best_text(best, top), fontsize=9)
    return fig


def scan_heatmap_figure(ds: xr.Dataset) -> Figure:
    """Two scanned keys: one heat map of mean speed, the best point marked."""
    x_key, y_key = scan_keys(ds)
    best = best_point(ds)
    fig = new_figure(6.5, 5.0)
    ax = fig.add_subplot()
    mesh = _heat(ax, pair_map(ds, x_key, y_key), _norm(ds), best)
    ax.set_xlabel(key_label(x_key))
    ax.set_ylabel(key_label(y_key))
    fig.colorbar(mesh, ax=ax, label=VALUE_LABEL)
    top = float(ds[VALUE].sel(best))
    ax.set_title(_best_text(best, top) + f"\n(grey: {_failed(ds)})", fontsize=9)
    return fig


def scan_matrix_figure(ds: xr.Dataset, reduce: Reduce = "best") -> Figure:
    """Three or more keys: a matrix with a heat map per pair of keys below the diagonal and the
    one-key profile on it; the other keys at the best point (``reduce="best"``) or maximised over (``"max"``).
    """
    keys = scan_keys(ds)
    k = len(keys)
    best = best_point(ds)
    norm = _norm(ds)
    size = min(2.2 * k + 1.5, 14.0)
    fig = new_figure(size + 1.0, size)
    axes = fig.subplots(k, k, squeeze=False)
    mesh = None
    for i, y_key in enumerate(keys):
        for j, x_key in enumerate(keys):
            ax = axes[i, j]
            if j > i:
                ax.set_axis_off()
                continue
            if i == j:
                line = profile(ds, x_key, reduce)
                xv = line[x_key].values.astype(float)
                ax.plot(xv, line.values, color="black", marker="o", ms=3, lw=1.0)
                missing = ~np.isfinite(line.values.astype(float))
                if missing.any():  # failed points: crosses on the axis
                    ax.plot(
                        xv[missing],
                        np.full(missing.sum(), 0.03),
                        ls="",
                        marker="x",
                        ms=5,
                        color=OKABE_ITO["vermillion"],
                        transform=ax.get_xaxis_transform(),
                        clip_on=False,
                    )
                ax.plot(
                    best[x_key],
                    float(line.sel({x_key: best[x_key]})),
                    marker="*",
                    ms=10,
                    mfc="white",
                    mec="black",
                    ls="",
                )
                geometric = _is_geometric(xv)
                if geometric:
                    ax.set_xscale("log")
                _value_ticks(ax.xaxis, xv, geometric)
                edges = _edges(np.sort(xv), geometric)
                ax.set_xlim(edges[0], edges[-1])  # as the heat maps below
                ax.set_ylim(norm.vmin, norm.vmax + 0.05 * (norm.vmax - norm.vmin))
                ax.yaxis.tick_right()
                ax.yaxis.set_label_position("right")
                ax.set_ylabel("m/s", fontsize=7)
                ax.grid(alpha=0.3)
            else:
                mesh = _heat(ax, pair_map(ds, x_key, y_key, reduce), norm, best)
                if j == 0:
                    ax.set_ylabel(key_label(y_key), fontsize=8)
                else:
                    ax.tick_params(labelleft=False)
            if i == k - 1:
                ax.set_xlabel(key_label(x_key), fontsize=8)
            else:
                ax.tick_params(labelbottom=False)
            ax.tick_params(labelsize=7)
    if mesh is not None:  # in the empty upper right corner
        cax = axes[0, k - 1].inset_axes((0.0, 0.0, 0.1, 1.0))
        fig.colorbar(mesh, cax=cax, label=VALUE_LABEL)
    top = float(ds[VALUE].sel(best))
    how = "other keys at the best point" if reduce == "best" else "maximised over the other keys"
    fig.suptitle(
        f"Mean speed over each pair of scanned keys ({how})\n"
        f"star: best point; grey cells, crosses: {_failed(ds)}\n" + _best_text(best, top),
        fontsize=10,
    )
    return fig


def scan_figures(ds: xr.Dataset) -> dict[str, Figure]:
    """The figures of a scan by file stem: ``scan_line``, ``scan_heatmap``, or ``scan_slices`` and ``scan_max``."""
    keys = scan_keys(ds)
    if len(keys) == 1:
        return {"scan_line": scan_line_figure(ds)}
    if len(keys) == 2:
        return {"scan_heatmap": scan_heatmap_figure(ds)}
    return {"scan_slices": scan_matrix_figure(ds, "best"), "scan_max": scan_matrix_figure(ds, "max")}


def save_scan_figures(ds: xr.Dataset, out: Path, fmt: str = "png", progress: bool = True) -> list[Path]:
    """Write the figures of :func:`scan_figures` to ``out``; returns their paths."""
    best_point(ds)  # fails early on a scan with nothing computed
    count = {1: 1, 2: 1}.get(len(scan_keys(ds)), 2)
    paths = []
    with Progress(count, "plot", "figure", enabled=progress) as bar:
        for stem, fig in scan_figures(ds).items():
            paths.append(save_figure(fig, out, stem, fmt))
            bar.update()
    return paths


def best_so_far(log: OptimisationLog) -> np.ndarray:
    """The best objective up to each evaluation (NaN before the first that succeeded), shape (E,)."""
    out = np.full(log.objective.shape, np.nan)
    best = math.nan
    for n, value in enumerate(log.objective):
        if math.isfinite(value) and (math.isnan(best) or (value > best if log.maximise else value < best)):
            best = float(value)
        out[n] = best
    return out


def optimisation_figure(log: OptimisationLog) -> Figure:
    """Objective against evaluation number, with the best-so-far line; failed evaluations marked below."""
    fig = new_figure(7.5, 4.2)
    ax = fig.add_subplot()
    ok = np.isfinite(log.objective)
    ax.plot(
        log.evaluation[ok],
        log.objective[ok],
        ls="",
        marker="o",
        ms=3.5,
        color=OKABE_ITO["blue"],
        alpha=0.7,
        label="evaluation",
    )
    running = best_so_far(log)
    ax.step(log.evaluation, running, where="post", color=OKABE_ITO["vermillion"], lw=1.6, label="best so far")
    if (~ok).any():
        ax.plot(
            log.evaluation[~ok],
            np.full((~ok).sum(), 0.02),
            ls="",
            marker="x",
            ms=5,
            color="#555555",
            transform=ax.get_xaxis_transform(),
            label=f"failed ({(~ok).sum()})",
        )
    if ok.any():
        n = int(np.nanargmax(log.objective) if log.maximise else np.nanargmin(log.objective))
        ax.plot(log.evaluation[n], log.objective[n], marker="*", ms=14, mfc="white", mec="black", ls="")
        params = ", ".join(f"{k} = {v:.4g}" for k, v in log.params[n].items() if isinstance(v, (int, float)))
        unit = {"mean_speed": " m/s", "distance": " m"}.get(log.objective_name, "")
        title = f"best {log.objective[n]:.4g}{unit} at evaluation {log.evaluation[n]}" + (
            f": {params}" if params else ""
        )
        title = "\n".join(textwrap.wrap(title, 110))
    else:
        title = "no evaluation succeeded"
    ax.set_xlabel("evaluation number (–)")
    ax.set_ylabel(OBJECTIVE_LABELS.get(log.objective_name, log.objective_name))
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right" if log.maximise else "upper right", fontsize=8)
    method = f"{log.method}, " if log.method else ""
    aim = "maximised" if log.maximise else "minimised"
    ax.set_title(f"Optimisation ({method}{log.objective_name} {aim})\n{title}", fontsize=9)
    return fig


def save_optimisation_figure(log: OptimisationLog, out: Path, fmt: str = "png") -> list[Path]:
    """Write ``out/optimisation.<fmt>``; returns its path in a list."""
    return [save_figure(optimisation_figure(log), out, "optimisation", fmt)]


def pareto_figure(log: ParetoLog) -> Figure:
    """Each pair of objectives: every feasible evaluation, the infeasible ones, and the front (the non-dominated
    feasible set) joined in the order of the first objective; the better direction of each axis marked."""
    k = len(log.objectives)
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
    columns = min(3, len(pairs))
    rows = math.ceil(len(pairs) / columns)
    fig = new_figure(4.6 * columns + 0.6, 4.0 * rows)
    ok = np.all(np.isfinite(log.values), axis=1)
    for panel, (i, j) in enumerate(pairs, start=1):
        ax = fig.add_subplot(rows, columns, panel)
        x, y = log.values[:, i], log.values[:, j]
        bad = ok & ~log.feasible
        if bad.any():
            ax.plot(x[bad], y[bad], ls="", marker="x", ms=4, color="#AAAAAA", label=f"infeasible ({bad.sum()})")
        good = ok & log.feasible
        ax.plot(x[good], y[good], ls="", marker="o", ms=3.5, color=OKABE_ITO["blue"], alpha=0.5, label="feasible")
        front = log.front
        order = front[np.argsort(x[front])] if k > 2 else front
        ax.plot(
            x[order],
            y[order],
            ls="-" if k == 2 else "",
            marker="o",
            ms=6,
            mfc="white",
            color=OKABE_ITO["vermillion"],
            lw=1.4,
            label=f"front ({front.size})",
        )
        for index, setter, scale in ((i, ax.set_xlabel, ax.set_xscale), (j, ax.set_ylabel, ax.set_yscale)):
            better = "higher" if log.senses[index] == "max" else "lower"
            setter(f"{OBJECTIVE_LABELS.get(log.objectives[index], log.objectives[index])}, {better} is better")
            values = log.values[ok, index]
            if values.size and values.min() > 0 and values.max() > 100 * values.min():
                scale("log")  # costs spanning decades: the front sits at the bottom of a linear axis
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    subject = " against ".join(log.objectives)
    limits = ("; " + ", ".join(log.constraints)) if log.constraints else ""
    title = "\n".join(textwrap.wrap(f"Pareto front (NSGA-II): {subject}{limits}", 48 * columns + 20))
    fig.suptitle(title, fontsize=10)
    return fig


def save_pareto_figure(log: ParetoLog, out: Path, fmt: str = "png") -> list[Path]:
    """Write ``out/pareto_front.<fmt>``; returns its path in a list."""
    return [save_figure(pareto_figure(log), out, "pareto_front", fmt)]
