"""
Where the actuators' work goes
==============================

The energy balance of the paper's worm: the actuators' work against the energy dissipated in the joint
dampers, the ground and friction, and the change of mechanical energy (kinetic, gravitational, joint
springs). Almost all the work is lost in the joint dampers; the bottom panel shows how well the fast
integrator's quadrature closes the balance.
"""

import matplotlib.pyplot as plt

import wormsim
from wormsim.viz.run_figures import energy_figure

params = wormsim.Params().updated({"run.t_end": 12.0})
result = wormsim.simulate(params)
print(f"actuator work {result.metrics.actuator_work:.0f} J over 12 s")

fig = energy_figure(result.to_xarray())
plt.show()
