"""
A one-key sweep from Python: speed against the wave's amplitude
===============================================================

The paper's worm with the rest-angle amplitude ``drive.A`` from 0.4 to 1.6 rad, 12 s each, one
:func:`wormsim.simulate` call per gait. Speed grows with the amplitude, and so does the actuators'
peak power: the trade-off that ``wormsim pareto`` explores. (For many gaits at once on all cores,
:func:`wormsim.simulate_batch` returns the same metrics as a table.)
"""

import matplotlib.pyplot as plt
import numpy as np

import wormsim

amplitudes = np.linspace(0.4, 1.6, 7)
base = wormsim.Params().updated({"run.t_end": 12.0})
metrics = [wormsim.simulate(base.updated({"drive.A": float(a)})).metrics for a in amplitudes]
speed = [m.mean_speed for m in metrics]
peak_power = [m.peak_joint_power for m in metrics]
for a, v, p in zip(amplitudes, speed, peak_power, strict=True):
    print(f"A = {a:.1f} rad: {v:.4f} m/s, peak joint power {p:.1f} W")

fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
ax.plot(amplitudes, speed, "o-", color="#0072B2", label="mean speed")
ax.set_xlabel("drive.A (rad)")
ax.set_ylabel("mean speed (m/s)")
power = ax.twinx()
power.plot(amplitudes, peak_power, "s--", color="#D55E00", label="peak joint power")
power.set_ylabel("peak joint power (W)")
fig.legend(loc="upper left", bbox_to_anchor=(0.12, 0.95))
plt.show()
