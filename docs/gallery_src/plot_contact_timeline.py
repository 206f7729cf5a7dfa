"""
Contact states: the gait made visible
=====================================

A node-by-time raster of each node's contact state (in the air, slipping, stuck) for the paper's worm:
the diagonal stripes are contacts travelling from head to tail once per drive period, each touchdown
mostly sticking after a short slip. Below it, the stick and slip events the integrator counted.
"""

import matplotlib.pyplot as plt

import wormsim
from wormsim.viz.run_figures import contact_timeline_figure

params = wormsim.Params().updated({"run.t_end": 12.0})
result = wormsim.simulate(params)
m = result.metrics
print(f"{m.stick_events} stick events, {m.slip_events} slip events, {m.contact_switches} contact switches")

fig = contact_timeline_figure(result.to_xarray())
plt.show()
