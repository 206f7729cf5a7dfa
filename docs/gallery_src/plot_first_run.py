"""
The paper's worm over one drive period
=======================================

The reference scenario (the paper's Table 1 worm) run for 12 s with the fast integrator, and its body
drawn at nine instants of the last drive period, as the paper's Fig. 4 does: the travelling wave runs
from head to tail while the stuck contacts (blue) move back along the body and the centre of mass
(crosses) advances.
"""

import matplotlib.pyplot as plt

import wormsim
from wormsim.viz.run_figures import snapshots_figure

params = wormsim.Params().updated({"run.t_end": 12.0})
result = wormsim.simulate(params)
print(f"mean speed {result.metrics.mean_speed:.4f} m/s over [{result.metrics.window_start:.2f}, 12] s")

ds = result.to_xarray()
fig = snapshots_figure(ds)
plt.show()
