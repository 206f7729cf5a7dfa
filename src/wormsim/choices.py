"""The names some config keys choose among, in a module without heavy imports: the command line's parser offers
them as choices before it imports numpy (``wormsim --help`` stays fast); :mod:`wormsim.params` checks them."""

from __future__ import annotations

FRICTION_MODELS = ("stickslip", "smooth")
"""``ground.friction``."""
DRIVE_LAW_NAMES = ("angle", "torque")
"""``drive.law``: the muscles set the springs' rest angles (eq. 12), or actuators add a torque to passive joints."""
INTEGRATORS = ("reference", "fast")
"""``solver.integrator``."""
METHODS = ("Radau", "BDF", "LSODA")
"""``solver.method``: the reference integrator's scipy method."""
