"""The reference worm as a MuJoCo model, for side-by-side benchmarks (needs the ``bench`` extra).

The same planar chain: N point masses (small spheres) joined by massless rods
of length L; hinges at the interior nodes with joint damping ``b`` and a
position actuator of gain ``k`` whose set-point is the muscle rest angle
``psi0_i(t)``; MuJoCo's own soft contact with the plane and friction ``mu``.
MuJoCo's contact is not the paper's Kelvin-Voigt law, so its speed differs:
the comparison is of cost at a given accuracy, each against its own converged
answer.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from wormsim import Params
from wormsim.solvers.base import window_start


def worm_xml(params: Params, radius: float = 0.01) -> str:
    """MJCF of the chain, straight along +x and resting on the plane."""
    b, j = params.body, params.joints
    mass = b.masses()[0]
    lines = []
    indent = "    "
    for node in range(b.N):
        pad = indent * (node + 2)
        pos = f"0 0 {radius:g}" if node == 0 else f"{b.L:g} 0 0"
        lines.append(f'{pad}<body name="n{node}" pos="{pos}">')
        if node == 0:
            lines.append(f'{pad}  <joint name="root_x" type="slide" axis="1 0 0"/>')
            lines.append(f'{pad}  <joint name="root_z" type="slide" axis="0 0 1"/>')
            lines.append(f'{pad}  <joint name="root_r" type="hinge" axis="0 -1 0"/>')
        elif node < b.N - 1:
            lines.append(f'{pad}  <joint name="j{node}" type="hinge" axis="0 -1 0" damping="{j.b}"/>')
        lines.append(f'{pad}  <geom type="sphere" size="{radius}" mass="{mass}"/>')
        if node < b.N - 1:
            lines.append(
                f'{pad}  <geom type="capsule" fromto="0 0 0 {b.L} 0 0" size="{radius / 4}" mass="0" '
                'contype="0" conaffinity="0"/>'
            )
    for node in range(b.N - 1, -1, -1):
        lines.append(f"{indent * (node + 2)}</body>")
    actuators = "\n".join(
        f'    <position name="m{node}" joint="j{node}" kp="{j.k}" ctrlrange="-10 10"/>' for node in range(1, b.N - 1)
    )
    return f"""<mujoco model="worm">
  <option timestep="0.001" gravity="0 0 {-params.run.g}" integrator="implicitfast"/>
  <default><geom friction="{params.ground.mu} 0.005 0.0001"/></default>
  <worldbody>
    <geom name="ground" type="plane" size="100 1 0.1"/>
{chr(10).join(lines)}
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>"""


def run_mujoco(params: Params, dt: float) -> tuple[float, float]:
    """Simulate ``params.run.t_end`` seconds at step ``dt``; return (mean speed m/s, wall time s).

    The mean speed uses wormsim's window (whole drive periods ending at ``t_end``).
    """
    import time

    model = mujoco.MjModel.from_xml_string(worm_xml(params))
    model.opt.timestep = dt
    data = mujoco.MjData(model)
    d = params.drive
    n = params.body.N
    steps = round(params.run.t_end / dt)
    ws = window_start(params.run.t_end, params.run.settling_time, d.omega)
    ws_step = round(ws / dt)
    nodes = np.arange(2, n)  # 1-based node index of each actuated joint
    body_ids = [model.body(f"n{i}").id for i in range(n)]
    com_ws = math.nan
    wall = time.perf_counter()
    for step in range(steps):
        t = step * dt
        soft = 1.0 - math.exp(-d.soft_start * t) if d.soft_start > 0 else 1.0
        data.ctrl[:] = (d.A * np.sin(d.omega * t + d.theta * nodes) + d.c) * soft
        mujoco.mj_step(model, data)
        if step + 1 == ws_step:
            com_ws = float(data.xipos[body_ids, 0].mean())
    wall = time.perf_counter() - wall
    com_end = float(data.xipos[body_ids, 0].mean())
    return (com_end - com_ws) / (params.run.t_end - ws_step * dt), wall
