"""The quasi-static limit of peristaltic crawling: a slow rod-length wave on directional Coulomb friction.

A straight worm lies on flat ground along its heading ``t`` (tail, node 1, to head, node N) and no wave bends
its joints; its rods change length by the wave of eq. 10, ``L_j(t) = L (1 + eps sin(Omega t + kappa j))``.
For a slow wave the inertia forces (``~ m L eps Omega^2``) are negligible against friction (``~ mu m g``),
the rods stay collinear and each node carries its own weight, ``F_n,i = m_i g``.  The node velocities along
``t`` are then fixed, at each instant, by the rods and the force balance alone (Gidoni, Noselli & DeSimone
2014, *Crawling on directional surfaces*, Int. J. Non-Linear Mech. 61:65-73):

- the rods fix every velocity but one: ``u_i = u_1 + s_i`` with ``s_i = sum_{j < i} L_j'(t)``;
- no net force acts on the body: ``0 in sum_i F_i(u_i)``, with the set-valued Coulomb law
  ``F_i = -mu_f F_n,i`` for ``u_i > 0`` (forward), ``+mu_b F_n,i`` for ``u_i < 0``, and any value in
  ``[-mu_f F_n,i, mu_b F_n,i]`` at rest.

The sum is a decreasing set-valued function of ``u_1`` (from ``sum mu_b F_n`` to ``-sum mu_f F_n``), so its zero
is generically one of the values ``u_1 = -s_k`` at which node ``k`` is at rest: node ``k`` anchors the body
while its interval holds the balance.  While node ``k`` is anchored, node 1 sits at
``x_1 = x_k - sum_{j < k} L_j(t)``, so over each anchored piece ``[t_a, t_b]`` the body moves by
``-[sum_{j < k} L_j]_{t_a}^{t_b}``, exactly; :func:`quasi_static_crawl` finds the pieces and their ends
(by bisection) and adds them up over a period.  Where the kinetic forces alone balance (``mu_f`` times the mass
moving forward equal to ``mu_b`` times the mass moving back, possible only for commensurate coefficients) the
balance leaves ``u_1`` undetermined on an interval and inertia decides: such instants are counted in
:attr:`QuasiStaticCrawl.indeterminate_fraction` and take the interval's middle.

The limit takes the set-valued law with the kinetic coefficients at rest too (the static coefficients equal to
the kinetic ones, as in Gidoni et al.): with larger static coefficients the slow limit keeps a memory of which
node was anchored and is not one function of the instant, so :func:`quasi_static_crawl` refuses them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wormsim.errors import ConfigError
from wormsim.params import Params

SAMPLES_PER_PERIOD = 2048
"""Instants per period at which the anchored node is found; each change between two is then bisected."""
BISECTIONS = 60
"""Bisections of each change of the anchored node: the switching instant to ``period / 2^60`` (double precision)."""
INDETERMINATE = -1
"""The anchor of an instant whose force balance leaves ``u_1`` undetermined (see the module's text)."""


@dataclass(frozen=True)
class QuasiStaticCrawl:
    """The quasi-static limit of a peristaltic gait (:func:`quasi_static_crawl`)."""

    displacement_per_period: float
    """How far the body moves along its heading in one period of the rods' wave, m."""
    period: float
    """``2 pi / |Omega|``, s."""
    anchored_fraction: np.ndarray
    """Share of the period each node spends at rest, shape (N,)."""
    indeterminate_fraction: float
    """Share of the period at which the force balance leaves the body's velocity undetermined."""

    @property
    def mean_speed(self) -> float:
        """The displacement per period over the period, m/s."""
        return self.displacement_per_period / self.period


def _check_crawler(params: Params) -> None:
    """Raise :class:`ConfigError` unless ``params`` is a straight worm crawling by its rods alone."""
    body, ground = params.body, params.ground
    if body.peristalsis_amplitude == 0.0 or body.peristalsis_omega == 0.0:
        raise ConfigError(
            "the quasi-static crawl needs a rod-length wave: body.peristalsis_amplitude and "
            "body.peristalsis_omega must not be 0"
        )
    if params.bending_driven:
        raise ConfigError(
            "the quasi-static crawl is that of a straight worm: no wave may bend its joints "
            "(drive.A, drive.c, drive_lateral.A, drive_lateral.c, their torques and harmonics must be 0)"
        )
    forward, backward, _ = ground.kinetic
    static_forward, static_backward, _ = ground.static
    if not (math.isclose(static_forward, forward) and math.isclose(static_backward, backward)):
        raise ConfigError(
            f"the quasi-static crawl is unique only with static friction equal to kinetic friction: ground.mu0 = "
            f"{static_forward!r} and ground.mu0_backward = {static_backward!r} must equal ground.mu = {forward!r} "
            f"and ground.mu_backward = {backward!r}"
        )
    if forward + backward == 0.0:
        raise ConfigError("the quasi-static crawl needs friction: ground.mu and ground.mu_backward are both 0")


def _rod_offsets(params: Params, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``s_i(t) = sum_{j<i} L_j'(t)`` and ``sum_{j<i} L_j(t)``, each of shape (len(t), N)."""
    body = params.body
    rods = np.arange(1, body.N)
    arg = body.peristalsis_omega * t[:, None] + body.peristalsis_phase * rods[None, :]
    eps, omega = body.peristalsis_amplitude, body.peristalsis_omega
    rates = body.L * eps * omega * np.cos(arg)
    lengths = body.L * (1.0 + eps * np.sin(arg))
    zero = np.zeros((t.size, 1))
    return np.hstack([zero, np.cumsum(rates, axis=1)]), np.hstack([zero, np.cumsum(lengths, axis=1)])


def anchors(params: Params, t: np.ndarray) -> np.ndarray:
    """The node at rest at each instant of ``t`` in the quasi-static limit (0-based), or :data:`INDETERMINATE`.

    Parameters
    ----------
    params : Params
        A crawler (see :func:`quasi_static_crawl`); not checked here.
    t : ndarray, shape (T,)

    Returns
    -------
    ndarray of int, shape (T,)
    """
    weights = np.asarray(params.body.masses(), dtype=float)
    forward, backward, _ = params.ground.kinetic
    offsets, _ = _rod_offsets(params, np.asarray(t, dtype=float))
    order = np.argsort(-offsets, axis=1, kind="stable")  # fastest first: those ahead of node order[:, k] move on
    sorted_weights = weights[order]
    ahead = np.cumsum(sorted_weights, axis=1) - sorted_weights  # weight moving forward when order[:, k] rests
    behind = weights.sum() - ahead - sorted_weights
    # the balance at rest of node order[:, k]: -mu_f ahead + mu_b behind + [-mu_f, mu_b] weight contains 0
    low = -forward * (ahead + sorted_weights) + backward * behind
    high = -forward * ahead + backward * (behind + sorted_weights)
    slack = 1e-12 * (forward + backward) * weights.sum()  # rounding: an exact balance must count as one
    holds = (low <= slack) & (high >= -slack)
    k = np.argmax(holds, axis=1)
    # two nodes at different speeds that could each rest: the kinetic forces between them balance
    first = np.take_along_axis(offsets, np.take_along_axis(order, k[:, None], axis=1), axis=1)[:, 0]
    last_k = holds.shape[1] - 1 - np.argmax(holds[:, ::-1], axis=1)
    last = np.take_along_axis(offsets, np.take_along_axis(order, last_k[:, None], axis=1), axis=1)[:, 0]
    determined = holds.any(axis=1) & (first == last)
    out = np.take_along_axis(order, k[:, None], axis=1)[:, 0]
    return np.where(determined, out, INDETERMINATE)


def quasi_static_crawl(params: Params) -> QuasiStaticCrawl:
    """The displacement per period of a peristaltic worm in the limit of a slow wave (see the module's text).

    Parameters
    ----------
    params : Params
        A straight worm (no bending drive) with a rod-length wave (``body.peristalsis_*``) on ground whose
        static friction equals its kinetic friction in each direction; the friction law (``ground.friction``)
        is not used: this is the Coulomb limit, which ``smooth`` friction approaches only while the nodes'
        speeds stay well above ``ground.v_eps``.

    Returns
    -------
    QuasiStaticCrawl

    Raises
    ------
    ConfigError
        ``params`` is not such a worm.
    """
    _check_crawler(params)
    body = params.body
    period = 2.0 * math.pi / abs(body.peristalsis_omega)
    t = np.linspace(0.0, period, SAMPLES_PER_PERIOD + 1)
    anchor = anchors(params, t)
    edges = [0.0]
    for a in np.flatnonzero(anchor[1:] != anchor[:-1]):
        lo, hi = t[a], t[a + 1]
        left = anchor[a]
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            if anchors(params, np.array([mid]))[0] == left:
                lo = mid
            else:
                hi = mid
        edges.append(0.5 * (lo + hi))
    edges.append(period)
    bounds = np.array(edges)
    middles = 0.5 * (bounds[1:] + bounds[:-1])
    pieces = anchors(params, middles)
    _, behind = _rod_offsets(params, bounds)
    displacement = 0.0
    anchored = np.zeros(body.N)
    indeterminate = 0.0
    for p, k in enumerate(pieces):
        span = bounds[p + 1] - bounds[p]
        if k == INDETERMINATE:
            indeterminate += span
            displacement += span * _undetermined_velocity(params, middles[p])
            continue
        anchored[k] += span
        displacement -= behind[p + 1, k] - behind[p, k]
    return QuasiStaticCrawl(
        displacement_per_period=float(displacement),
        period=period,
        anchored_fraction=anchored / period,
        indeterminate_fraction=indeterminate / period,
    )


def _undetermined_velocity(params: Params, t: float) -> float:
    """Middle of the interval of node 1's velocities that balance the kinetic forces at ``t``."""
    offsets, _ = _rod_offsets(params, np.array([t]))
    weights = np.asarray(params.body.masses(), dtype=float)
    forward, backward, _ = params.ground.kinetic
    candidates = np.sort(-offsets[0])
    for lo, hi in zip(candidates[:-1], candidates[1:], strict=True):
        u = offsets[0] + 0.5 * (lo + hi)
        if math.isclose(forward * weights[u > 0].sum(), backward * weights[u < 0].sum()):
            return 0.5 * (lo + hi)
    return 0.5 * (candidates[0] + candidates[-1])
