"""Figures of one run (``wormsim plot RUN_DIR``).

Each ``*_figure(ds)`` takes a run's Dataset (:meth:`wormsim.result.Result.to_xarray`) and returns a
matplotlib :class:`~matplotlib.figure.Figure`; :func:`save_run_figures` writes them all. A spatial
run (:func:`wormsim.viz.spatial.is_spatial`) also gets :data:`SPATIAL_FIGURES`: the snapshots seen
from above and the ground tracks of the head and the centre of mass; its joint-angle figure adds
the lateral angles. Every quantity is read through :mod:`wormsim.viz.spatial`, so planar result
files (with no ``y``) give the figures they gave before.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from wormsim.progress import Progress
from wormsim.viz.data import run_metrics, run_params
from wormsim.viz.spatial import com_positions, ground_motion, is_spatial, lateral_angles, node_positions, rod_lengths
from wormsim.viz.style import (
    OKABE_ITO,
    ROD_COLOUR,
    STATE_COLOURS,
    STATE_LABELS,
    new_figure,
    save_figure,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


def drive_period(ds: xr.Dataset) -> float:
    """The period ``2 pi / omega`` of a run's motion (:attr:`~wormsim.params.Params.motion_omega`), s (the whole
    run if ``omega = 0``)."""
    omega = run_params(ds).motion_omega
    span = float(ds["time"][-1] - ds["time"][0])
    return 2 * math.pi / omega if omega > 0 else span


def snapshot_times(ds: xr.Dataset, count: int = 9) -> np.ndarray:
    """``count`` equally spaced times over the run's last whole drive period (ends included), s, shape (count,)."""
    t = ds["time"].values
    end = float(t[-1])
    start = max(float(t[0]), end - drive_period(ds))
    return np.linspace(start, end, count)


def _nearest(t: np.ndarray, when: np.ndarray) -> np.ndarray:
    return np.abs(t[None, :] - np.asarray(when)[:, None]).argmin(axis=1)


def _state_legend(ax: Axes, **kwargs: object) -> None:
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], ls="", marker="o", mfc=c, mec="black", mew=0.6, ms=6, label=label)
        for c, label in zip(STATE_COLOURS, STATE_LABELS, strict=True)
    ]
    ax.legend(handles=handles, **kwargs)


def snapshots_figure(ds: xr.Dataset, count: int = 9) -> Figure:
    """The paper's Fig. 4: the body at ``count`` instants of the last drive period, offset downwards in time.

    Each snapshot is drawn at its true x and height above its own ground line, nodes coloured by
    contact state; a cross marks the centre of mass, so the forward progress over the period shows.
    """
    t = ds["time"].values
    idx = _nearest(t, snapshot_times(ds, count))
    x_all, _, z_all = node_positions(ds)
    x, z, state = x_all[idx], z_all[idx], ds["contact_state"].values[idx]
    com = ds["com_x"].values[idx]
    rod = float(rod_lengths(ds)[0].mean())
    offset = max(float(z.max()), rod) + 1.2 * rod
    xmin, xmax = float(x.min()) - rod, float(x.max()) + rod
    width = xmax - xmin
    height = offset * count
    fig = new_figure(7.5, min(max(2.0 + 6.5 * height / width, 3.5), 11.0))
    ax = fig.add_subplot()
    levels = -offset * np.arange(count)
    for k in range(count):
        base = levels[k]
        ax.axhline(base, color="#8C8270", lw=0.8, zorder=1)
        ax.plot(x[k], z[k] + base, color=ROD_COLOUR, lw=1.6, zorder=2)
        ax.scatter(
            x[k],
            z[k] + base,
            s=18,
            c=np.array(STATE_COLOURS)[np.clip(state[k], 0, 2)],
            edgecolors="black",
            linewidths=0.5,
            zorder=3,
        )
    ax.plot(com, levels + 0.5 * rod, color="black", lw=0.8, ls=":", marker="x", ms=5, zorder=4, label="centre of mass")
    ax.axvline(com[0], color="#999999", lw=0.6, ls="--", zorder=0)
    ax.set_yticks(levels, [f"{t[i]:.2f}" for i in idx])
    ax.set_ylabel("time of the snapshot (s); each body drawn above its ground line")
    ax.set_xlabel("x (m)")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(levels[-1] - 0.3 * offset, offset * 0.9)
    ax.set_aspect("equal")
    advance = com[-1] - com[0]
    ax.set_title(
        f"Body over one drive period ({t[idx[-1]] - t[idx[0]]:.3g} s); the centre of mass advances {advance:+.3f} m",
        fontsize=10,
    )
    _state_legend(ax, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    ax.legend_.set_title("contact", prop={"size": 8})
    from matplotlib.lines import Line2D

    ax.add_artist(ax.legend_)
    ax.legend(
        handles=[Line2D([], [], color="black", ls=":", marker="x", lw=0.8, label="centre of mass")],
        loc="lower left",
        bbox_to_anchor=(1.0, 0.0),
        fontsize=8,
        frameon=False,
    )
    return fig


def com_figure(ds: xr.Dataset) -> Figure:
    """Centre-of-mass x against time, with the mean-speed window shaded and its mean-speed line."""
    metrics = run_metrics(ds)
    t, com = ds["time"].values, ds["com_x"].values
    ws, we, v = float(metrics["window_start"]), float(metrics["window_end"]), float(metrics["mean_speed"])
    fig = new_figure(7.5, 3.6)
    ax = fig.add_subplot()
    ax.axvspan(ws, we, color=OKABE_ITO["sky_blue"], alpha=0.18, lw=0, label="mean-speed window")
    ax.plot(t, com, color="black", lw=1.3, label="centre of mass $x_c(t)$")
    c0 = float(np.interp(ws, t, com))
    ax.plot(
        [ws, we],
        [c0, c0 + v * (we - ws)],
        color=OKABE_ITO["vermillion"],
        lw=1.4,
        ls="--",
        label=f"mean speed {v:.4g} m/s",
    )
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("centre of mass x (m)")
    ax.set_xlim(t[0], t[-1])
    ax.set_title(f"Window {ws:.3g}–{we:.3g} s; distance over the run {metrics['distance']:+.4g} m", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def joint_angles_figure(ds: xr.Dataset, joints: tuple[int, ...] | None = None) -> Figure:
    """psi and psi0 (eq. 12 with the soft start) of a few joints against time.

    Parameters
    ----------
    joints : tuple of int, optional
        Node indices of the joints (2..N-1); default the first, middle and last joint.
    """
    available = ds["joint"].values
    if available.size == 0:  # a two-node chain has no joints
        fig = new_figure(7.5, 2.0)
        ax = fig.add_subplot()
        ax.set_axis_off()
        ax.text(0.5, 0.5, "this body has no joints (N = 2)", ha="center", va="center")
        return fig
    if joints is None:
        joints = tuple(sorted({int(available[0]), int(available[len(available) // 2]), int(available[-1])}))
    t = ds["time"].values
    spatial = is_spatial(ds)
    lateral, lateral_drive = lateral_angles(ds)
    column = {int(j): c for c, j in enumerate(available)}
    fig = new_figure(7.5, 1.2 + 1.7 * len(joints))
    axes = fig.subplots(len(joints), 1, sharex=True, squeeze=False)[:, 0]
    torque_axes = []  # the twin axes of the torque law's commands, if any
    for ax, j in zip(axes, joints, strict=True):
        ax.plot(
            t,
            ds["psi"].sel(joint=j).values,
            color=OKABE_ITO["blue"],
            lw=1.1,
            label="ψ (vertical joint angle)" if spatial else "ψ (joint angle)",
        )
        if ds["psi0"].attrs.get("units") == "N m":  # the torque law: the commands are torques, on an axis of their own
            torque_axis = ax.twinx()
            torque_axis.plot(
                t, ds["psi0"].sel(joint=j).values, color=OKABE_ITO["orange"], lw=1.1, ls="--", label="τ_act (actuator)"
            )
            torque_axis.set_ylabel("τ_act (N m)")
            torque_axes.append(torque_axis)
        else:
            ax.plot(
                t,
                ds["psi0"].sel(joint=j).values,
                color=OKABE_ITO["orange"],
                lw=1.1,
                ls="--",
                label="ψ⁰ (muscle rest angle)",
            )
        if spatial:
            c = column[int(j)]
            ax.plot(t, lateral[:, c], color=OKABE_ITO["bluish_green"], lw=1.1, label="ψ_lat (lateral angle)")
            if ds["psi0_lateral"].attrs.get("units") != "N m":  # (lateral torques are not angles: not drawn here)
                ax.plot(
                    t,
                    lateral_drive[:, c],
                    color=OKABE_ITO["vermillion"],
                    lw=1.1,
                    ls="--",
                    label="ψ⁰_lat (its rest angle)",
                )
        ax.set_ylabel(f"joint {j}\nangle (rad)")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    if torque_axes:
        more = torque_axes[0].get_legend_handles_labels()
        handles, labels = handles + more[0], labels + more[1]
    axes[0].legend(handles, labels, loc="upper right", ncol=4 if spatial else 2, fontsize=8)
    axes[-1].set_xlabel("time t (s)")
    axes[-1].set_xlim(t[0], t[-1])
    axes[0].set_title("Joint angles and their drive (joints named by node index)", fontsize=10)
    return fig


def _servo_limits(rates: np.ndarray, stall: float, inv_no_load: float) -> tuple[np.ndarray, np.ndarray]:
    """The servo's torque limits ``(lo, hi)`` at each rate (:func:`wormsim.forces.servo_torque`)."""
    from wormsim.forces import servo_torque

    hi = np.array([servo_torque(math.inf, w, stall, inv_no_load) for w in rates])
    lo = np.array([servo_torque(-math.inf, w, stall, inv_no_load) for w in rates])
    return lo, hi


def actuator_torques_figure(ds: xr.Dataset) -> Figure:
    """What the joints' actuators deliver: the torque of the first, middle and last joint against time over the
    last two periods, with the servo's stall torque; and every joint's torque against its rate over the same
    time, with the servo's line (torque along the motion falling to 0 at the no-load speed) where the run has
    limits (``joints.torque_limit``, ``speed_limit``).  A spatial run gets a row for each bending plane whose
    actuators work."""
    params = run_params(ds)
    t = ds["time"].values
    start = max(float(t[0]), float(t[-1]) - 2 * drive_period(ds))
    sel = t >= start - 1e-12
    planes = [("vertical" if is_spatial(ds) else "", "actuator_torque", "psi_rate", params.joints.servo)]
    if "actuator_torque_lateral" in ds and np.abs(ds["actuator_torque_lateral"].values).max() > 0.0:
        planes.append(("lateral", "actuator_torque_lateral", "psi_rate_lateral", params.joints.servo_lateral))
    if len(planes) == 2 and np.abs(ds["actuator_torque"].values).max() == 0.0:
        planes = planes[1:]
    joints = ds["joint"].values
    fig = new_figure(9.0, 0.8 + 3.2 * len(planes))
    axes = fig.subplots(len(planes), 2, squeeze=False, gridspec_kw={"width_ratios": [1.6, 1.0]})
    if joints.size == 0:
        for ax in axes.ravel():
            ax.set_axis_off()
        axes[0, 0].text(0.5, 0.5, "this body has no joints (N = 2)", ha="center", va="center")
        return fig
    shown = sorted({0, joints.size // 2, joints.size - 1})
    colours = (OKABE_ITO["blue"], OKABE_ITO["orange"], OKABE_ITO["bluish_green"])
    for row, (name, torque_key, rate_key, (stall, inv)) in zip(axes, planes, strict=True):
        torque = ds[torque_key].values[sel]
        rate = ds[rate_key].values[sel]
        over_time, over_rate = row
        for colour, c in zip(colours, shown, strict=False):
            over_time.plot(t[sel], torque[:, c], color=colour, lw=1.1, label=f"joint {joints[c]}")
            over_rate.plot(rate[:, c], torque[:, c], color=colour, lw=0.0, marker=".", ms=1.5, alpha=0.5)
        others = [c for c in range(joints.size) if c not in shown]
        if others:
            over_rate.plot(
                rate[:, others].ravel(),
                torque[:, others].ravel(),
                color="#999999",
                lw=0.0,
                marker=".",
                ms=1.0,
                alpha=0.3,
                zorder=0,
            )
        limited = math.isfinite(stall)
        if limited:
            for level in (stall, -stall):
                over_time.axhline(level, color=OKABE_ITO["vermillion"], lw=1.0, ls="--")
            span = max(float(np.abs(rate).max()), 2.0 / inv if inv > 0 else 0.0, 1e-9) * 1.05
            rates = np.linspace(-span, span, 401)
            lo, hi = _servo_limits(rates, stall, inv)
            over_rate.plot(rates, hi, color=OKABE_ITO["vermillion"], lw=1.2, label="servo's limits")
            over_rate.plot(rates, lo, color=OKABE_ITO["vermillion"], lw=1.2)
            over_rate.legend(loc="upper right", fontsize=8)
        plane = f" ({name} bending)" if name else ""
        peak = float(np.abs(ds[torque_key].values).max())
        limit = f"; stall torque {stall:.3g} N m" if limited else "; no servo limits"
        if limited and inv > 0:
            limit += f", no-load speed {1.0 / inv:.3g} rad/s"
        over_time.set_title(f"Actuator torque{plane}: peak {peak:.3g} N m{limit}", fontsize=9)
        over_time.set_xlabel("time t (s)")
        over_time.set_ylabel("torque along +ψ (N m)")
        over_time.set_xlim(t[sel][0], t[sel][-1])
        over_time.legend(loc="upper right", fontsize=8, ncol=3)
        over_time.grid(alpha=0.3)
        over_rate.set_title("against the joint's rate (all joints)", fontsize=9)
        over_rate.set_xlabel("joint rate ψ' (rad/s)")
        over_rate.grid(alpha=0.3)
    return fig


def _contact_raster(ax: Axes, ds: xr.Dataset, t0: float, t1: float):
    from matplotlib.colors import BoundaryNorm, ListedColormap

    t = ds["time"].values
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    state = ds["contact_state"].values[sel].T  # (N, T)
    nodes = ds["node"].values
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    cmap = ListedColormap(list(STATE_COLOURS))
    norm = BoundaryNorm([-0.5, 0.5, 1.5, 2.5], cmap.N)
    image = ax.imshow(
        state,
        aspect="auto",
        origin="lower",
        interpolation="nearest",
        cmap=cmap,
        norm=norm,
        extent=(t[sel][0] - dt / 2, t[sel][-1] + dt / 2, nodes[0] - 0.5, nodes[-1] + 0.5),
    )
    from matplotlib.ticker import MaxNLocator

    ax.set_ylabel("node (1 = tail at start)")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("time t (s)")
    return image


def contact_timeline_figure(ds: xr.Dataset) -> Figure:
    """Node x time raster of the contact state (air / slip / stick): the whole run, and its last two periods."""
    t = ds["time"].values
    period = drive_period(ds)
    zoom0 = max(float(t[0]), float(t[-1]) - 2 * period)
    fig = new_figure(8.0, 6.0)
    top, bottom = fig.subplots(2, 1)
    image = _contact_raster(top, ds, float(t[0]), float(t[-1]))
    top.axvspan(zoom0, t[-1], ymin=0, ymax=0.03, color="black")
    top.set_title("Contact state of every node: the whole run (bar: the part shown below)", fontsize=10)
    _contact_raster(bottom, ds, zoom0, float(t[-1]))
    bottom.set_title(f"The last two drive periods ({2 * period:.3g} s)", fontsize=10)
    bar = fig.colorbar(image, ax=[top, bottom], ticks=[0, 1, 2], shrink=0.5, aspect=15)
    bar.ax.set_yticklabels(list(STATE_LABELS))
    bar.set_label("contact state")
    return fig


def rod_length_error(ds: xr.Dataset) -> np.ndarray:
    """Relative rod-length error ``| |r_i| - L_i(t) | / L_i(t)`` at every sample, shape (T, N-1)."""
    from wormsim.kinematics import rod_length_wave

    params = run_params(ds)
    body = params.body
    t = ds["time"].values
    length = rod_lengths(ds)
    base = np.full(length.shape[1], float(body.L))
    if body.peristalsis_amplitude == 0:
        target = np.broadcast_to(base, length.shape)
    else:
        target = np.array(
            [
                rod_length_wave(
                    float(ti), base, body.peristalsis_amplitude, body.peristalsis_omega, body.peristalsis_phase
                )[0]
                for ti in t
            ]
        )
    return np.abs(length - target) / target


def constraint_error_figure(ds: xr.Dataset) -> Figure:
    """The rods' relative length error (largest and median over the rods) against time, log scale."""
    t = ds["time"].values
    err = rod_length_error(ds)
    floor = 1e-17
    fig = new_figure(7.5, 3.6)
    ax = fig.add_subplot()
    ax.semilogy(t, np.maximum(err.max(axis=1), floor), color="black", lw=1.0, label="largest over the rods")
    ax.semilogy(
        t,
        np.maximum(np.median(err, axis=1), floor),
        color=OKABE_ITO["bluish_green"],
        lw=1.0,
        label="median over the rods",
    )
    reported = run_metrics(ds).get("max_constraint_error")
    if isinstance(reported, (int, float)) and reported > 0:
        ax.axhline(
            reported, color=OKABE_ITO["vermillion"], lw=0.9, ls="--", label=f"largest over all steps {reported:.3g}"
        )
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("relative rod-length error | |r| − L | / L  (–)")
    ax.set_xlim(t[0], t[-1])
    ax.legend(loc="center right", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    integrator = run_metrics(ds).get("integrator", "")
    ax.set_title(f"Constraint error of the rods ({integrator} integrator, saved samples)", fontsize=10)
    return fig


def energy_terms(ds: xr.Dataset) -> dict[str, np.ndarray]:
    """The energy balance of a run, each term shape (T,), J.

    Returns
    -------
    dict
        ``actuator`` (work of the muscles so far), ``dissipated`` (minus the work of joint damping,
        ground normal forces and friction; the ground's stored elastic energy is inside the ground
        term), ``joint_damping``, ``ground_normal``, ``friction`` (each dissipated so far),
        ``mechanical`` (kinetic + gravitational + joint-spring energy minus its initial value) and
        ``residual`` = actuator − dissipated − mechanical, which is zero for an exact integration.
    """
    work = ds["work"]
    actuator = work.sel(force="actuator").values
    terms = {name: -work.sel(force=name).values for name in ("joint_damping", "ground_normal", "friction")}
    dissipated = sum(terms.values())
    energy = (ds["kinetic_energy"] + ds["gravitational_energy"] + ds["spring_energy"]).values
    mechanical = energy - energy[0]
    return {
        "actuator": actuator,
        "dissipated": dissipated,
        **terms,
        "mechanical": mechanical,
        "residual": actuator - dissipated - mechanical,
    }


def energy_figure(ds: xr.Dataset) -> Figure:
    """Actuator work against dissipation and mechanical energy; the dissipation by source; the balance's residual."""
    t = ds["time"].values
    e = energy_terms(ds)
    fig = new_figure(7.5, 7.2)
    top, middle, bottom = fig.subplots(3, 1, sharex=True, height_ratios=[2.2, 1.6, 1.2])
    top.plot(t, e["actuator"], color=OKABE_ITO["vermillion"], lw=1.5, label="actuator work")
    top.plot(t, e["dissipated"], color=OKABE_ITO["blue"], lw=1.5, ls="--", label="dissipated")
    top.plot(
        t,
        e["mechanical"],
        color=OKABE_ITO["bluish_green"],
        lw=1.2,
        label="mechanical energy − initial (kinetic + gravity + springs)",
    )
    top.set_ylabel("energy (J)")
    top.legend(loc="upper left", fontsize=8)
    top.set_title("Energy balance: actuator work = dissipated + change of mechanical energy", fontsize=10)
    labels = {"joint_damping": "joint dampers", "ground_normal": "ground (normal)", "friction": "friction"}
    colours = {
        "joint_damping": OKABE_ITO["blue"],
        "ground_normal": OKABE_ITO["black"],
        "friction": OKABE_ITO["reddish_purple"],
    }
    for name, label in labels.items():
        values = np.where(e[name] > 0, e[name], np.nan)
        middle.semilogy(t, values, color=colours[name], lw=1.2, label=label)
    largest = max(float(np.max(e[name], initial=0.0)) for name in labels)
    if largest > 0:
        middle.set_ylim(1e-6 * largest, 3 * largest)
    middle.set_ylabel("dissipated so far (J)")
    middle.legend(loc="lower right", fontsize=8, ncol=3)
    middle.grid(alpha=0.3, which="both")
    scale = max(float(np.abs(e["actuator"]).max()), 1e-300)
    bottom.plot(t, e["residual"], color="black", lw=1.0)
    bottom.set_ylabel("residual (J)")
    bottom.set_xlabel("time t (s)")
    bottom.set_xlim(t[0], t[-1])
    bottom.grid(alpha=0.3)
    worst = float(np.abs(e["residual"]).max())
    bottom.set_title(
        f"Residual of the balance: largest {worst:.3g} J = {worst / scale:.2g} of the actuator work", fontsize=9
    )
    top.grid(alpha=0.3)
    return fig


def top_view_snapshots_figure(ds: xr.Dataset, count: int = 9) -> Figure:
    """The snapshots of Fig. 4 seen from above: the body in the x-y plane at ``count`` instants of the last
    drive period, offset downwards in time.

    Each snapshot is drawn at its true x and at its y about the common middle ``y_m`` of all the
    snapshots (the thin line of its row), nodes coloured by contact state; a cross marks the
    centre of mass, so the progress over the period, forward and sideways, shows.
    """
    t = ds["time"].values
    idx = _nearest(t, snapshot_times(ds, count))
    x_all, y_all, _ = node_positions(ds)
    com_x, com_y = (c[idx] for c in com_positions(ds))
    x, y, state = x_all[idx], y_all[idx], ds["contact_state"].values[idx]
    rod = float(rod_lengths(ds)[0].mean())
    low, high = min(float(y.min()), float(com_y.min())), max(float(y.max()), float(com_y.max()))
    middle = 0.5 * (low + high)
    offset = (high - low) + 1.2 * rod
    xmin, xmax = float(x.min()) - rod, float(x.max()) + rod
    width = xmax - xmin
    fig = new_figure(7.5, min(max(2.0 + 6.5 * offset * count / width, 3.5), 11.0))
    ax = fig.add_subplot()
    levels = -offset * np.arange(count)
    colours = np.array(STATE_COLOURS)
    for k in range(count):
        base = levels[k] - middle
        ax.axhline(levels[k], color="#8C8270", lw=0.6, ls=(0, (4, 3)), zorder=1)
        ax.plot(x[k], y[k] + base, color=ROD_COLOUR, lw=1.6, zorder=2)
        ax.scatter(
            x[k], y[k] + base, s=18, c=colours[np.clip(state[k], 0, 2)], edgecolors="black", linewidths=0.5, zorder=3
        )
        ax.plot(x[k, -1], y[k, -1] + base, ls="", marker="o", ms=7, mfc="none", mec="black", mew=0.8, zorder=4)
    ax.plot(com_x, com_y - middle + levels, color="black", lw=0.8, ls=":", marker="x", ms=5, zorder=5)
    ax.axvline(com_x[0], color="#999999", lw=0.6, ls="--", zorder=0)
    ax.set_yticks(levels, [f"{t[i]:.2f}" for i in idx])
    ax.set_ylabel(f"time of the snapshot (s); each body at y − {middle:.3g} m about its row's line")
    ax.set_xlabel("x (m)")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(levels[-1] - 0.6 * offset, 0.6 * offset)
    ax.set_aspect("equal")
    ax.set_title(
        f"Top view over one drive period ({t[idx[-1]] - t[idx[0]]:.3g} s);\nthe centre of mass moves "
        f"{com_x[-1] - com_x[0]:+.3f} m along x, {com_y[-1] - com_y[0]:+.3f} m along y",
        fontsize=10,
    )
    from matplotlib.lines import Line2D

    _state_legend(ax, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    ax.legend_.set_title("contact", prop={"size": 8})
    ax.add_artist(ax.legend_)
    ax.legend(
        handles=[
            Line2D([], [], color="black", ls=":", marker="x", lw=0.8, label="centre of mass"),
            Line2D(
                [], [], ls="", marker="o", mfc="none", mec="black", mew=0.8, ms=7, label=f"head (node {x.shape[1]})"
            ),
        ],
        loc="lower left",
        bbox_to_anchor=(1.0, 0.0),
        fontsize=8,
        frameon=False,
    )
    return fig


def ground_tracks_figure(ds: xr.Dataset) -> Figure:
    """The ground tracks (x-y) of the head (node N) and of the centre of mass over the run, the body at its
    start and end, and the mean ground velocity over the mean-speed window as an arrow.

    The arrow starts at the centre of mass at the window's start and is the mean ground velocity
    times the window's length: its direction is that of the mean ground speed, and it ends where a
    steady motion at that velocity would.
    """
    t = ds["time"].values
    x, y, _ = node_positions(ds)
    com_x, com_y = com_positions(ds)
    motion = ground_motion(ds)
    rod = float(rod_lengths(ds)[0].mean())
    fig = new_figure(7.5, 5.0)
    ax = fig.add_subplot()
    for k, colour, label in ((0, "#BBBBBB", f"body at {t[0]:.3g} s"), (-1, ROD_COLOUR, f"body at {t[-1]:.3g} s")):
        ax.plot(x[k], y[k], color=colour, lw=1.6, marker="o", ms=3, zorder=2, label=label)
    ax.plot(x[:, -1], y[:, -1], color=OKABE_ITO["blue"], lw=1.1, zorder=3, label=f"head (node {x.shape[1]})")
    ax.plot(com_x, com_y, color="black", lw=1.3, zorder=4, label="centre of mass")
    inside = (t >= motion.window_start - 1e-12) & (t <= motion.window_end + 1e-12)
    ax.plot(
        com_x[inside],
        com_y[inside],
        color=OKABE_ITO["orange"],
        lw=3.0,
        alpha=0.6,
        zorder=3.5,
        label="mean-speed window",
    )
    x0, y0 = float(np.interp(motion.window_start, t, com_x)), float(np.interp(motion.window_start, t, com_y))
    span = motion.window_end - motion.window_start
    dx = motion.ground * math.cos(motion.heading) * span
    dy = motion.ground * math.sin(motion.heading) * span
    if math.hypot(dx, dy) > 1e-9 * rod:
        ax.annotate(
            "",
            xy=(x0 + dx, y0 + dy),
            xytext=(x0, y0),
            arrowprops={"arrowstyle": "-|>", "color": OKABE_ITO["vermillion"], "lw": 1.6, "shrinkA": 0, "shrinkB": 0},
            zorder=5,
        )
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    handles.append(
        Line2D(
            [],
            [],
            color=OKABE_ITO["vermillion"],
            lw=1.6,
            marker=">",
            ms=5,
            label=f"mean ground velocity × window ({motion.ground:.4g} m/s)",
        )
    )
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.set_title(
        f"Ground tracks; mean ground speed {motion.ground:.4g} m/s at {math.degrees(motion.heading):+.1f}° from +x\n"
        f"(x {motion.forward:+.4g}, y {motion.lateral:+.4g} m/s; window {motion.window_start:.3g}–"
        f"{motion.window_end:.3g} s)",
        fontsize=9,
    )
    return fig


def node_tracks_figure(ds: xr.Dataset) -> Figure:
    """Each node's position along the start heading against time over the last two periods, drawn in its
    contact state (thin orange sliding, thick blue stuck): a crawler's nodes step forward in turn.  Where the
    quasi-static limit applies (:func:`wormsim.quasistatic.quasi_static_crawl`), its mean speed is drawn as a
    line from the centre of mass and given in the title beside the run's."""
    from matplotlib.collections import LineCollection

    from wormsim.errors import ConfigError
    from wormsim.quasistatic import quasi_static_crawl

    params = run_params(ds)
    t = ds["time"].values
    x, y, _ = node_positions(ds)
    heading = params.body.heading
    along = x * math.cos(heading) + y * math.sin(heading)
    com_x, com_y = com_positions(ds)
    com = com_x * math.cos(heading) + com_y * math.sin(heading)
    state = ds["contact_state"].values
    start = max(float(t[0]), float(t[-1]) - 2 * drive_period(ds))
    sel = t >= start - 1e-12
    fig = new_figure(7.5, 5.0)
    ax = fig.add_subplot()
    ts, states = t[sel], state[sel]
    for i in range(along.shape[1]):
        points = np.column_stack([ts, along[sel, i]])
        segments = np.stack([points[:-1], points[1:]], axis=1)
        code = states[:-1, i].astype(int)
        widths = np.where(code == 2, 2.6, 0.9)
        colours = [STATE_COLOURS[c] for c in code]
        ax.add_collection(LineCollection(segments, colors=colours, linewidths=widths, capstyle="butt"))
    ax.plot(ts, com[sel], color="black", lw=1.0, ls=":", label="centre of mass")
    motion = ground_motion(ds)
    title = f"Node positions along the heading; mean speed {motion.forward:.4g} m/s"
    try:
        limit = quasi_static_crawl(params).mean_speed
    except ConfigError:
        limit = None
    if limit is not None:
        c0 = float(com[sel][0])
        ax.plot(
            [ts[0], ts[-1]],
            [c0, c0 + limit * (ts[-1] - ts[0])],
            color=OKABE_ITO["vermillion"],
            lw=1.2,
            ls="--",
            label=f"quasi-static limit {limit:.4g} m/s",
        )
        title += f" (quasi-static limit {limit:.4g} m/s)"
    ax.autoscale_view()
    ax.set_xlim(ts[0], ts[-1])
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("position along the heading (m)")
    ax.grid(alpha=0.3)
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Line2D([], [], color=STATE_COLOURS[1], lw=0.9, label="node sliding"),
        Line2D([], [], color=STATE_COLOURS[2], lw=2.6, label="node stuck"),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.set_title(title, fontsize=10)
    return fig


RUN_FIGURES: dict[str, Callable[[xr.Dataset], Figure]] = {
    "snapshots": snapshots_figure,
    "com_x": com_figure,
    "joint_angles": joint_angles_figure,
    "actuator_torques": actuator_torques_figure,
    "contact_timeline": contact_timeline_figure,
    "constraint_error": constraint_error_figure,
    "energy": energy_figure,
}
"""File stem -> figure function of :func:`save_run_figures`, every run."""

SPATIAL_FIGURES: dict[str, Callable[[xr.Dataset], Figure]] = {
    "top_view": top_view_snapshots_figure,
    "ground_tracks": ground_tracks_figure,
}
"""File stem -> figure function of :func:`save_run_figures`, spatial runs only (written after ``snapshots``)."""

PERISTALSIS_FIGURES: dict[str, Callable[[xr.Dataset], Figure]] = {"node_tracks": node_tracks_figure}
"""File stem -> figure function of :func:`save_run_figures`, runs whose rods change length (written after
``com_x``)."""


def run_figures(ds: xr.Dataset) -> dict[str, Callable[[xr.Dataset], Figure]]:
    """The figures of a run, in the order written: :data:`RUN_FIGURES`, with :data:`SPATIAL_FIGURES` after
    ``snapshots`` when the run is spatial and :data:`PERISTALSIS_FIGURES` after ``com_x`` when its rods change
    length."""
    spatial = is_spatial(ds)
    peristaltic = run_params(ds).body.peristalsis_amplitude > 0.0
    figures: dict[str, Callable[[xr.Dataset], Figure]] = {}
    for stem, make in RUN_FIGURES.items():
        figures[stem] = make
        if stem == "snapshots" and spatial:
            figures.update(SPATIAL_FIGURES)
        if stem == "com_x" and peristaltic:
            figures.update(PERISTALSIS_FIGURES)
    return figures


def save_run_figures(ds: xr.Dataset, out: Path, fmt: str = "png", progress: bool = True) -> list[Path]:
    """Write every figure of :func:`run_figures` to ``out/<name>.<fmt>``; returns the paths in that order."""
    figures = run_figures(ds)
    paths = []
    with Progress(len(figures), "plot", "figure", enabled=progress) as bar:
        for stem, make in figures.items():
            paths.append(save_figure(make(ds), out, stem, fmt))
            bar.update()
    return paths
