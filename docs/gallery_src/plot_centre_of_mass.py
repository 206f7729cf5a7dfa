"""
Mean speed and the centre of mass
=================================

How wormsim measures a gait's speed: the centre of mass's x against time, the mean-speed window (the
whole drive periods after ``run.t_settle``) shaded, and the line of the mean speed over it. The soft
start (eq. 19) lets the gait build up over the first seconds.
"""

import matplotlib.pyplot as plt

import wormsim
from wormsim.viz.run_figures import com_figure

params = wormsim.Params().updated({"run.t_end": 12.0})
result = wormsim.simulate(params)
m = result.metrics
print(f"distance {m.distance:.3f} m, mean speed {m.mean_speed:.4f} m/s, cost of transport {m.cost_of_transport:.1f}")

fig = com_figure(result.to_xarray())
plt.show()
