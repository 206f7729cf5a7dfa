"""Write ``release_pins.json``: the metrics of a fixed set of short runs, computed by a release.

Run it with the release's own environment (the release installed there, this script pointing at nothing of the
working tree)::

    /path/to/release-venv/bin/python tests/data/make_release_pins.py tests/data/release_pins.json

The pins guard the rewrites of the physics that must not change a result (``tests/test_release_pins.py``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

SPATIAL_GAIT = {
    "body.N": 8,
    "drive.omega": 4.0,
    "drive.A": 0.2,
    "drive.theta": 0.8,
    "drive_lateral.A": 0.5,
    "drive_lateral.theta": 0.7,
    "drive_lateral.phase": 1.0,
    "drive_lateral.c": 0.05,
    "joints.k_lateral": 1500.0,
    "joints.b_lateral": 5.0,
    "ground.mu": 0.11,
    "ground.mu_backward": 0.2,
    "ground.mu_lateral": 0.3,
}
"""A spatial gait of both waves on direction-dependent friction."""

CASES: dict[str, dict] = {
    "worm": {},
    "worm_euler": {"solver.order": 1},
    "worm_smooth": {"ground.friction": "smooth"},
    "torque_law": {"drive.law": "torque", "drive.torque": 500.0, "drive.torque_offset": 40.0},
    "servo_limits": {"joints.torque_limit": 20.0, "joints.speed_limit": 3.0, "solver.dt": 5e-4},
    "self_contact": {"body.N": 10, "drive.theta": 5.75, "body.radius": 0.02},
    "no_joints": {"body.N": 2},
    "snake": {
        "body.N": 20,
        "joints.k_lateral": 5000.0,
        "joints.b_lateral": 5.0,
        "drive.A": 0.0,
        "drive.omega": math.pi,
        "drive_lateral.A": 7.0 / 19.0,
        "drive_lateral.theta": 2 * math.pi / 19.0,
        "ground.mu": 0.11,
        "ground.mu_backward": 0.14,
        "ground.mu_lateral": 0.19,
        "ground.friction": "smooth",
        "ground.v_eps": 1e-4,
    },
    "sidewinder": {
        "body.N": 20,
        "drive.A": 0.3,
        "drive.omega": math.pi,
        "drive.theta": 2 * math.pi / 10,
        "drive.c": 0.0,
        "drive_lateral.A": 0.6,
        "drive_lateral.theta": 2 * math.pi / 10,
        "drive_lateral.phase": math.pi / 2,
    },
    "earthworm": {
        "body.N": 12,
        "body.m": 0.0004,
        "body.L": 0.01,
        "body.peristalsis_amplitude": 0.3,
        "body.peristalsis_omega": 2 * math.pi,
        "body.peristalsis_phase": math.pi / 4,
        "joints.k": 0.01,
        "joints.b": 0.0001,
        "drive.A": 0.0,
        "drive.c": 0.0,
        "ground.mu": 0.15,
        "ground.mu0": 0.15,
        "ground.mu_backward": 0.8,
        "ground.mu0_backward": 0.8,
    },
    "spatial_stickslip": {**SPATIAL_GAIT, "ground.mu0": 0.15},
    "spatial_smooth": {**SPATIAL_GAIT, "ground.friction": "smooth", "ground.v_eps": 1e-3},
}
"""The pinned configurations, as updates of the defaults (the reference scenario of the paper's Table 1)."""

SHORT = {"run.t_end": 6.0, "run.t_settle": 2.0}
"""Every pinned run is short: 6 s simulated, the mean speed over the last 4 s."""

REFERENCE = ("worm", "snake")
"""The cases pinned under the reference integrator too (as ``<case>@reference``), over a shorter run
(:data:`SHORT_REFERENCE`: the event-driven integrator takes seconds for it)."""
SHORT_REFERENCE = {"run.t_end": 2.5, "run.t_settle": 1.0, "solver.integrator": "reference"}

METRICS = (
    "mean_speed",
    "mean_lateral_speed",
    "mean_ground_speed",
    "distance",
    "actuator_work",
    "actuator_positive_work",
    "cost_of_transport",
    "final_kinetic_energy",
    "max_constraint_error",
    "max_rod_angle",
    "peak_joint_torque",
    "rms_joint_torque",
    "peak_joint_power",
    "joint_positive_work",
    "contact_switches",
    "stick_events",
    "slip_events",
    "n_steps",
)
"""The metrics pinned (those every release since the spatial model has)."""


def runs() -> dict[str, dict]:
    """Every pinned run's config updates, by name."""
    table = {name: {**updates, **SHORT} for name, updates in CASES.items()}
    for name in REFERENCE:
        table[f"{name}@reference"] = {**table[name], **SHORT_REFERENCE}
    return table


def main() -> None:
    from wormsim import Params, simulate_metrics

    out = {}
    for name, updates in runs().items():
        metrics = dataclasses.asdict(simulate_metrics(Params().updated(updates)))
        out[name] = {key: metrics[key] for key in METRICS}
        print(name, repr(metrics["mean_speed"]), file=sys.stderr)
    commit = subprocess.run(
        ["git", "-C", str(Path(__import__("wormsim").__file__).parent), "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
    ).stdout.strip()
    path = Path(sys.argv[1])
    scratch = path.with_suffix(".tmp")
    scratch.write_text(json.dumps({"release": commit, "runs": out}, indent=1) + "\n")
    scratch.replace(path)


if __name__ == "__main__":
    main()
