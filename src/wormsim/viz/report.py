"""``wormsim report RUN_DIR --out design.html``: one self-contained page to build a prototype from.

The page holds, in order: the gait's parameters (every key a builder sets: body, joints and servos, drives,
ground), what it achieves (speeds, distance, cost of transport, works, the rods' largest angle), the per-joint
actuator demands with the servos' rating beside them (:mod:`wormsim.demands`), each joint's torque against its
rate with the servo's limit line (:func:`~wormsim.viz.run_figures.actuator_torques_figure`), the energy balance
(:func:`~wormsim.viz.run_figures.energy_figure`), and the animation (the page of ``wormsim animate
--out worm.html``, in a frame of its own).  Figures are inline PNG, the animation inline HTML: nothing is
fetched from elsewhere.  When the animation has drawn frames the page sets ``data-animation-frames`` (their
count) on its ``<body>``; script errors go to ``data-errors``, as on the animation's page.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from wormsim.errors import ConfigError
from wormsim.io import atomic_write_bytes
from wormsim.params import Params
from wormsim.viz.data import run_metrics, run_params

DEMANDS = ("peak_torque", "rms_torque", "peak_power", "positive_work")
DEMAND_HEADS = ("peak |τ| (N·m)", "RMS τ (N·m)", "peak |τψ̇| (W)", "positive work (J)")
NEAR_LIMIT = 0.95
"""A peak torque at this fraction of the stall torque or above is flagged: the servo works at its limit."""
ANIMATION_FPS = 15.0

STYLE = """
body { font-family: system-ui, sans-serif; margin: 24px auto; max-width: 980px; color: #222; line-height: 1.4; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 8px 0; font-size: 14px; }
th, td { border: 1px solid #ddd; padding: 3px 8px; text-align: right; }
th { background: #f4f4f4; } td.key, th.key { text-align: left; font-family: monospace; }
tr.largest td { font-weight: 600; } td.flag { color: #b3261e; font-weight: 600; }
.note { color: #555; font-size: 13px; } img { max-width: 100%; }
iframe { border: 1px solid #ccc; width: 840px; height: 420px; }
"""

WATCH_ANIMATION = """
<script>
  window.addEventListener("error", function (e) {
    document.body.setAttribute("data-errors", (document.body.getAttribute("data-errors") || "") + e.message + "; ");
  });
  (function () {
    var frame = document.getElementById("animation");
    function watch() {
      try {
        var inner = frame.contentDocument && frame.contentDocument.body;
        if (inner) {
          var shown = inner.getAttribute("data-frames-shown"), errors = inner.getAttribute("data-errors");
          if (shown) document.body.setAttribute("data-animation-frames", shown);
          if (errors) document.body.setAttribute("data-errors", "animation: " + errors);
        }
      } catch (e) { document.body.setAttribute("data-errors", String(e)); }
    }
    setInterval(watch, 200);
  })();
</script>
"""


def _png(fig: Any) -> str:
    """A figure as an inline ``<img>``."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    data = base64.b64encode(buffer.getvalue()).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{data}">'


def _number(value: Any, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return html.escape(str(value))
    if isinstance(value, float) and not math.isfinite(value):
        return "∞" if value > 0 else ("−∞" if value < 0 else "–")
    return f"{value:.{digits}g}"


def _rows(pairs: list[tuple[str, Any, str]]) -> str:
    return "".join(
        f'<tr><td class="key">{html.escape(k)}</td><td>{_number(v)}</td><td class="key">{html.escape(u)}</td></tr>'
        for k, v, u in pairs
    )


def gait_table(params: Params) -> str:
    """The keys a builder sets, with their values and units."""
    from wormsim.params import key_meta, key_value

    keys = [
        "body.N",
        "body.m",
        "body.L",
        "body.radius",
        "joints.k",
        "joints.b",
        "joints.torque_limit",
        "joints.speed_limit",
        "drive.law",
        "drive.torque" if params.drive.law == "torque" else "drive.A",
        "drive.omega",
        "drive.theta",
        "drive.torque_offset" if params.drive.law == "torque" else "drive.c",
        "drive.soft_start",
        "ground.friction",
        "ground.mu",
        "ground.mu0",
        "ground.k_g",
        "ground.b_g",
        "run.t_end",
    ]
    if params.body.radius > 0.0:
        keys[4:4] = ["body.contact_stiffness", "body.contact_damping"]
    if params.is_spatial:
        lateral = ["joints.k_lateral", "joints.b_lateral", "joints.torque_limit_lateral"]
        lateral += ["drive_lateral.A", "drive_lateral.theta", "drive_lateral.phase", "drive_lateral.c"]
        lateral += ["ground.mu_backward", "ground.mu_lateral", "body.heading"]
        keys[keys.index("drive.law") : keys.index("drive.law")] = lateral
    rows = []
    for key in keys:
        try:
            value = key_value(params, key)
        except ConfigError:
            continue
        unit = key_meta(key, "unit") or ""
        if value is None:
            value = "unset: " + (key_meta(key, "follows") or "default")
        rows.append((key, value, unit))
    return '<table><tr><th class="key">key</th><th>value</th><th class="key">unit</th></tr>' + _rows(rows) + "</table>"


def clearance_note(ds: xr.Dataset, radius: float) -> str:
    """How close the modules came to each other: the smallest distance between rods that share no node over the
    saved states (:func:`~wormsim.selfcontact.smallest_distance`), against the capsules' ``2 r``."""
    from wormsim.selfcontact import smallest_distance

    x = np.asarray(ds["x"].values, dtype=float)
    y = np.asarray(ds["y"].values, dtype=float) if "y" in ds else np.zeros_like(x)
    z = np.asarray(ds["z"].values, dtype=float)
    closest, where = smallest_distance(np.ascontiguousarray(np.stack([x, y, z], axis=1)))
    if where < 0:
        return "The body has fewer than four nodes: no two of its rods can meet."
    at = float(ds["time"].values[where])
    text = (
        f"The smallest distance between two rods that share no node, over the saved states: {closest * 1e3:.1f} mm "
        f"(at t = {at:.2f} s)"
    )
    if radius <= 0.0:
        return text + f": modules up to {closest * 500:.1f} mm in radius would not touch (body.radius = 0)."
    if closest >= 2.0 * radius:
        return text + f", against 2 r = {radius * 2e3:.1f} mm: the modules never touched."
    return text + f", against 2 r = {radius * 2e3:.1f} mm: they touched, {(2 * radius - closest) * 1e3:.1f} mm deep."


def performance_table(metrics: dict[str, Any], spatial: bool) -> str:
    """The HTML table of what a gait achieves: speeds, distance, cost of transport, works, the rods' largest angle."""
    rows = [
        ("mean_speed", metrics.get("mean_speed"), "m/s"),
        ("distance", metrics.get("distance"), "m"),
        ("cost_of_transport", metrics.get("cost_of_transport"), "–"),
        ("actuator_work", metrics.get("actuator_work"), "J"),
        ("actuator_positive_work", metrics.get("actuator_positive_work"), "J"),
        ("max_rod_angle", math.degrees(metrics.get("max_rod_angle", math.nan)), "deg"),
        ("integrator", metrics.get("integrator"), ""),
    ]
    if spatial:
        rows[1:1] = [
            ("mean_ground_speed", metrics.get("mean_ground_speed"), "m/s"),
            ("mean_lateral_speed", metrics.get("mean_lateral_speed"), "m/s"),
        ]
    head = '<tr><th class="key">metric</th><th>value</th><th class="key">unit</th></tr>'
    return f"<table>{head}{_rows(rows)}</table>"


def demand_table(ds: xr.Dataset, suffix: str, stall: float) -> str:
    """Per joint: the four demands of its actuator (``suffix`` ``""`` or ``"_lateral"``), the largest joint's row
    marked, and the peak torque's share of the stall torque where the servo has one."""
    joints = ds["joint"].values
    columns = [np.asarray(ds[f"joint_{name}{suffix}"].values, dtype=float) for name in DEMANDS]
    limited = math.isfinite(stall)
    head = "".join(f"<th>{h}</th>" for h in DEMAND_HEADS) + ("<th>peak / stall</th>" if limited else "")
    largest = int(np.argmax(columns[0])) if joints.size else -1
    body = []
    for j, node in enumerate(joints):
        cells = "".join(f"<td>{_number(float(c[j]))}</td>" for c in columns)
        if limited:
            share = columns[0][j] / stall
            cells += f'<td class="{"flag" if share >= NEAR_LIMIT else ""}">{share:.0%}</td>'
        mark = ' class="largest"' if j == largest else ""
        body.append(f'<tr{mark}><td class="key">{int(node)}</td>{cells}</tr>')
    return f'<table><tr><th class="key">joint (node)</th>{head}</tr>' + "".join(body) + "</table>"


def check_report_run(ds: xr.Dataset) -> None:
    """Refuse a run the report cannot describe (before anything is written).

    Raises
    ------
    ConfigError
    """
    for name in ("joint_peak_torque", "actuator_torque", "work", "kinetic_energy"):
        if name not in ds:
            raise ConfigError(
                f"the run has no {name!r}: it was saved before wormsim kept the actuators' demands; simulate it again"
            )
    if ds["time"].size < 2:
        raise ConfigError("the run has fewer than two samples")


def design_report(ds: xr.Dataset, title: str = "wormsim design report") -> str:
    """The report's page for the run ``ds`` (a saved run's Dataset)."""
    from wormsim.viz.animation import build_scene, frame_indices, html_page
    from wormsim.viz.run_figures import actuator_torques_figure, energy_figure

    check_report_run(ds)
    params = run_params(ds)
    metrics = run_metrics(ds)
    spatial = "joint_peak_torque_lateral" in ds
    stall, inv_no_load = params.joints.servo
    servo = "no servo limits (joints.torque_limit unset)"
    if math.isfinite(stall):
        servo = f"servos of {stall:g} N·m stall torque" + (
            f" and {1.0 / inv_no_load:g} rad/s no-load speed" if inv_no_load > 0 else ""
        )
    m = {name: _number(metrics.get(name)) for name in metrics}
    summary = (
        f"{params.body.N} modules, {params.body.total_mass:g} kg in all, mean speed {m['mean_speed']} m/s, "
        f"cost of transport {m['cost_of_transport']}; the largest joint needs {m['peak_joint_torque']} N·m at its "
        f"peak and {m['rms_joint_torque']} N·m RMS, {m['peak_joint_power']} W at its peak; {servo}."
    )
    demands = "<h3>vertical bending</h3>" if spatial else ""
    demands += demand_table(ds, "", stall)
    if spatial:
        demands += "<h3>lateral bending</h3>" + demand_table(ds, "_lateral", params.joints.servo_lateral[0])
    time = np.asarray(ds["time"].values, dtype=float)
    scene = build_scene(ds, frame_indices(time, ANIMATION_FPS, 1.0, None, None), top_view=False)
    animation = html_page(scene, ANIMATION_FPS, title="the gait")
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{STYLE}</style></head>",
        '<body data-animation-frames="0">',
        f"<h1>{html.escape(title)}</h1>",
        f'<p class="note">{html.escape(summary)}</p>',
        "<h2>Gait</h2>",
        gait_table(params),
        f'<p class="note" id="clearance">{html.escape(clearance_note(ds, params.body.radius))}</p>',
        "<h2>Performance</h2>",
        performance_table(metrics, spatial),
        "<h2>Actuator demands</h2>",
        '<p class="note">Per joint, over the whole run, soft start included, taken by the integrator at every step: '
        "the servo at the joint delivers τ and turns at the joint's rate ψ̇ (wormsim.demands). The largest "
        f"joint's row is bold; a peak at {NEAR_LIMIT:.0%} of the stall torque or more is red.</p>",
        demands,
        "<h2>Torque against speed</h2>",
        '<p class="note">Each joint actuator\'s torque against its rate over the last two periods, with the '
        "servo's limits (its motor's line along the motion, its stall torque against it).</p>",
        _png(actuator_torques_figure(ds)),
        "<h2>Energy balance</h2>",
        _png(energy_figure(ds)),
        "<h2>Animation</h2>",
        f'<iframe id="animation" title="animation of the gait" srcdoc="{html.escape(animation, quote=True)}"></iframe>',
        f'<p class="note">Config: <code>{html.escape(json.dumps(metrics.get("integrator", "")))}</code> integrator; '
        "the complete config is the run's config.toml.</p>",
        WATCH_ANIMATION,
        "</body></html>",
    ]
    return "\n".join(parts)


def write_report(ds: xr.Dataset, path: Path, title: str = "wormsim design report") -> Path:
    """:func:`design_report` written to ``path`` atomically."""
    atomic_write_bytes(Path(path), design_report(ds, title).encode("utf-8"))
    return Path(path)
