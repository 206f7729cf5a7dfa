"""The spatial worm built from :class:`~wormsim.params.Params`: arrays, constants and the integrator contract.

:class:`SpatialWorm` keeps the contract of :class:`wormsim.solvers.base.EventModel` (as the planar
:class:`~wormsim.model.WormModel` does), so the event-driven reference integrator runs it unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from numba import njit

from wormsim.chain import ChainBody
from wormsim.contact import FRICTION_LAWS, SLIP_FORWARD, SMOOTH, contact_indicator
from wormsim.dynamics import ChainConstants, ChainMotion, hold_excess, spatial_body_tangents
from wormsim.forces import DRIVE_LAWS
from wormsim.gravity import flat_ground_gravity
from wormsim.jit import interpreted
from wormsim.kinematics import rod_length_wave
from wormsim.model import DEFAULT_COMPLIANCE
from wormsim.params import Params
from wormsim.selfcontact import WITH_SELF_CONTACT
from wormsim.spatial.friction import slip_direction
from wormsim.spatial.geometry import MAX_LATERAL_BEND, start_director
from wormsim.spatial.jacobian import banded_blocks, spatial_jacobian
from wormsim.spatial.model import (
    N_QUADRATURES,
    STOP_SPEED,
    actuator_outputs_at,
    motion_at,
    slide_events,
    spatial_derivative,
    unpack_state,
    wave_commands,
)
from wormsim.switching import settle_contact

VERTICAL_TOLERANCE = 1e-3
"""A rod whose ground-plane direction is shorter than this fraction of it counts as vertical."""


@njit(cache=True)
def difference_jacobian(
    t: float,
    y: np.ndarray,
    body: ChainBody,
    mode: np.ndarray,
    const: ChainConstants,
) -> np.ndarray:
    """Forward-difference Jacobian of :func:`~wormsim.spatial.model.spatial_derivative`, dense: one right-hand
    side per state coordinate, O(N^2) work.

    The integrator uses :func:`~wormsim.spatial.jacobian.spatial_jacobian` (54 right-hand sides); this is the
    plain difference it is tested against, the works' rows included.
    """
    f0 = spatial_derivative(t, y, body, mode, const)
    size = y.shape[0]
    jac = np.zeros((size, size))
    yp = y.copy()
    for j in range(size - N_QUADRATURES):  # nothing depends on the works
        h = 1e-8 * max(1.0, abs(y[j]))
        yp[j] = y[j] + h
        f1 = spatial_derivative(t, yp, body, mode, const)
        yp[j] = y[j]
        for i in range(size):
            jac[i, j] = (f1[i] - f0[i]) / h
    return jac


@dataclass(frozen=True)
class SpatialWorm:
    """Arrays and constants of one spatial worm; build it with :meth:`from_params`."""

    masses: np.ndarray
    base_lengths: np.ndarray
    vertical: np.ndarray
    """The vertical wave ``[A, omega, theta, phase = 0, c, soft_start]`` and its shape (the harmonics,
    :data:`wormsim.forces.HARMONIC_KEYS`, then a command table if any, :mod:`wormsim.tables`), shape (13,) or more:
    the arguments of :func:`wormsim.forces.travelling_wave`."""
    lateral: np.ndarray
    """The lateral wave ``[A, omega, theta, phase, c, soft_start]`` and its shape, shape (13,) or more."""
    stretch: np.ndarray
    """The rod-length wave ``[eps, Omega, kappa]``."""
    const: ChainConstants
    heading: float
    slide_axes: np.ndarray
    """Each node's unit ground-plane velocity at the last :meth:`settle`, shape (2, N), along which
    :meth:`motion` watches its slide run out (:func:`~wormsim.spatial.model.slide_events`).  The one thing the
    worm keeps between calls: the reference integrator settles the modes before every piece it integrates."""

    structured_jacobian: ClassVar[bool] = True
    """:meth:`jacobian_blocks` exists: the reference integrator solves its Newton systems in O(N), through
    :attr:`newton_solvers` (the spatial blocks, not the planar layout)."""

    @property
    def newton_solvers(self) -> tuple[Callable, Callable]:
        """Factor and solve of the Newton systems ``a I - b J`` (:func:`~wormsim.spatial.jacobian.factor_newton`,
        :func:`~wormsim.spatial.jacobian.solve_newton`), for :func:`wormsim.solvers._structured.with_newton`."""
        from wormsim.spatial.jacobian import factor_newton, solve_newton

        def factor(matrix: Any) -> Any:
            return factor_newton(matrix.a, matrix.b, matrix.jac.blocks, matrix.jac.size)

        return factor, solve_newton

    @classmethod
    def from_params(cls, params: Params, compliance: float | None = None) -> SpatialWorm:
        """The worm of ``params``."""
        b, j, d, lat = params.body, params.joints, params.drive, params.drive_lateral
        g, s = params.ground, params.solver
        mu, static = g.kinetic, g.static
        const = ChainConstants(
            stiffness=j.k,
            damping=j.b,
            stiffness_lateral=j.stiffness_lateral,
            damping_lateral=j.damping_lateral,
            gravity=flat_ground_gravity(params.run.g, 3),
            k_ground=g.k_g,
            b_ground=g.b_g,
            mu_forward=mu[0],
            mu_backward=mu[1],
            mu_lateral=mu[2],
            mu0_forward=static[0],
            mu0_backward=static[1],
            mu0_lateral=static[2],
            v_eps=g.v_eps,
            law=FRICTION_LAWS[g.friction],
            alpha=s.alpha,
            beta=s.beta,
            compliance=DEFAULT_COMPLIANCE if compliance is None else compliance,
            drive_law=DRIVE_LAWS[d.law],
            drive_law_lateral=DRIVE_LAWS[params.lateral_law],
            torque_limit=j.servo[0],
            inv_speed_limit=j.servo[1],
            torque_limit_lateral=j.servo_lateral[0],
            inv_speed_limit_lateral=j.servo_lateral[1],
            contact_radius=b.contact_law(g)[0],
            contact_stiffness=b.contact_law(g)[1],
            contact_damping=b.contact_law(g)[2],
            self_contact=WITH_SELF_CONTACT if b.contact_law(g)[0] > 0.0 else (),
        )
        lateral_amplitude, lateral_offset = params.lateral_wave
        return cls(
            masses=np.asarray(b.masses(), dtype=float),
            base_lengths=np.full(b.N - 1, b.L),
            vertical=np.concatenate(
                [[d.wave_amplitude, d.omega, d.theta, 0.0, d.wave_offset, d.soft_start], d.shape_array()]
            ),
            lateral=np.concatenate(
                [[lateral_amplitude, d.omega, lat.theta, lat.phase, lateral_offset, d.soft_start], lat.shape_array()]
            ),
            stretch=np.array([b.peristalsis_amplitude, b.peristalsis_omega, b.peristalsis_phase]),
            const=const,
            heading=b.heading,
            slide_axes=np.zeros((2, b.N)),
        )

    @property
    def n_nodes(self) -> int:
        return int(self.masses.shape[0])

    @property
    def quadrature_start(self) -> int:
        """Index of the first work in the state (after positions, velocities and directors)."""
        n = self.n_nodes
        return 6 * n + 3 * (n - 1)

    @property
    def state_size(self) -> int:
        return self.quadrature_start + N_QUADRATURES

    @property
    def n_actuators(self) -> int:
        """Actuators of the body: two per joint (its vertical and its lateral bending), ``2 (N - 2)``."""
        return 2 * max(self.n_nodes - 2, 0)

    def actuator_outputs(self, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each actuator's torque (N m) and rate (rad/s) at the times ``times`` (K,) and states ``states``
        (K, state_size), the vertical angles' then the lateral's, shapes (K, 2 (N-2)) each
        (:func:`~wormsim.spatial.model.actuator_outputs_at`)."""
        return actuator_outputs_at(
            np.asarray(times, dtype=float),
            np.ascontiguousarray(states),
            self.n_nodes,
            self.vertical,
            self.lateral,
            self.const,
        )

    @cached_property
    def body(self) -> ChainBody:
        """The worm's arrays as the compiled model takes them: masses, rod lengths, the waves, the heading."""
        return ChainBody(
            masses=self.masses,
            base_lengths=self.base_lengths,
            vertical=self.vertical,
            lateral=self.lateral,
            stretch=self.stretch,
            heading=float(self.heading),
            inverse_masses=1.0 / self.masses,
        )

    def prescribed_at(self, t: float) -> tuple[np.ndarray, ...]:
        """``(L, L', L'', psi0, psi0', lat0, lat0')`` at time ``t``."""
        n = self.n_nodes
        lengths, rates, accels = rod_length_wave(t, self.base_lengths, *self.stretch)
        psi0, psi0_rate = wave_commands(t, n, self.vertical)
        lat0, lat0_rate = wave_commands(t, n, self.lateral)
        return lengths, rates, accels, psi0, psi0_rate, lat0, lat0_rate

    def initial_state(self) -> np.ndarray:
        """Straight along the heading from ``P_1 = 0``, each node at its static sinkage, every director ``z x h``.

        At rest, unless the rods change length at ``t = 0``: then the nodes move along the body with the
        smallest kinetic energy that satisfies the rheonomic rods (no net momentum).
        """
        n = self.n_nodes
        lengths, rates, _ = interpreted(rod_length_wave)(0.0, self.base_lengths, *self.stretch)
        along = np.concatenate([[0.0], np.cumsum(lengths)])
        speed = np.concatenate([[0.0], np.cumsum(rates)])
        speed -= speed @ self.masses / self.masses.sum()
        c, s = math.cos(self.heading), math.sin(self.heading)
        y = np.zeros(self.state_size)
        pos, vel, directors = (a.copy() for a in interpreted(unpack_state)(y, n))
        pos[0], pos[1] = c * along, s * along
        pos[2] = self.masses * self.const.gravity[2] / self.const.k_ground
        vel[0], vel[1] = c * speed, s * speed
        directors[:] = interpreted(start_director)(self.heading)[:, None]
        y[: 3 * n] = pos.ravel()
        y[3 * n : 6 * n] = vel.ravel()
        y[6 * n : self.quadrature_start] = directors.ravel()
        return y

    def motion(self, t: float, y: np.ndarray, mode: np.ndarray) -> ChainMotion:
        """:func:`~wormsim.spatial.model.motion_at`, with the sliding nodes' events along :attr:`slide_axes`."""
        y = np.ascontiguousarray(y)
        motion = motion_at(t, y, self.body, mode, self.const)
        n = self.n_nodes
        slide_events(y[3 * n : 6 * n].reshape(3, n), self.slide_axes, mode, self.const.law, motion.events)
        return motion

    def derivative(self, t: float, y: np.ndarray, mode: np.ndarray) -> np.ndarray:
        return spatial_derivative(t, np.ascontiguousarray(y), self.body, mode, self.const)

    def jacobian(self, t: float, y: np.ndarray, mode: np.ndarray) -> np.ndarray:
        """Dense ``d(dy/dt)/dy`` from the banded pieces (:func:`~wormsim.spatial.jacobian.spatial_jacobian`):
        54 right-hand sides for any N; the works' rows zero."""
        return spatial_jacobian(t, np.ascontiguousarray(y), self.body, mode, self.const)

    def jacobian_blocks(self, t: float, y: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, ...]:
        """The banded pieces of ``d(dy/dt)/dy`` (:func:`~wormsim.spatial.jacobian.banded_blocks`), O(N).

        Not the planar layout of :mod:`wormsim.jacobians`: :attr:`newton_solvers` factors them.
        """
        return banded_blocks(t, np.ascontiguousarray(y), self.body, mode, self.const)

    def settle(self, t: float, y: np.ndarray, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Consistent contact modes at a switching state, and the state with stuck nodes held.

        The rules of :func:`wormsim.switching.settle_contact`: contact follows the sign of the contact indicator.
        Under smooth friction every contact slides.  Under Coulomb friction a node landing with a ground-plane
        speed slides; one landing at rest, a stuck one and one whose slide ran out (speed at most
        :data:`~wormsim.spatial.model.STOP_SPEED`) are tried as stuck; then, while any stuck node's holding force
        lies outside its static ellipse, the worst one is released in its slip direction
        (:func:`~wormsim.spatial.friction.slip_direction`) with the speed ``STOP_SPEED``, and the others are
        checked again.  Each node's ground-plane direction of motion is kept in :attr:`slide_axes`.

        Returns
        -------
        mode : ndarray of int, shape (N,)
        y : ndarray, shape (state_size,)
        """
        n = self.n_nodes
        c = self.const
        y = y.copy()
        pos, vel, _ = interpreted(unpack_state)(y, n)  # views of y: the settled velocities write through
        tangents = interpreted(spatial_body_tangents)(c, pos)[0]

        def static_excess_of(motion: ChainMotion, i: int) -> float:
            return hold_excess(c, motion.friction, tangents, i, motion.normal[i])

        def release(motion: ChainMotion, j: int) -> int:
            # the demand is the opposite of the force that held it
            fx, fy = -motion.friction[0, j], -motion.friction[1, j]
            ux, uy = slip_direction(fx, fy, tangents[0, j], tangents[1, j], c.mu_forward, c.mu_backward, c.mu_lateral)
            vel[0, j] = STOP_SPEED * ux
            vel[1, j] = STOP_SPEED * uy
            return SLIP_FORWARD

        new = settle_contact(
            contact_indicator(pos[2], vel[2], c.k_ground, c.b_ground),
            mode,
            c.law,
            ground_velocity=vel[:2],
            slide_ended=np.hypot(vel[0], vel[1]) <= STOP_SPEED,
            slide_mode=SLIP_FORWARD,
            motion_of=lambda trial: self.motion(t, y, trial),
            static_excess_of=static_excess_of,
            release=release,
        )
        if c.law == SMOOTH:
            return new, y
        speed = np.hypot(vel[0], vel[1])
        moving = speed > 0.0
        self.slide_axes[:] = 0.0
        self.slide_axes[0, moving] = vel[0, moving] / speed[moving]
        self.slide_axes[1, moving] = vel[1, moving] / speed[moving]
        return new, y

    def constraint_errors(self, t: float, y: np.ndarray) -> tuple[float, float]:
        """Largest relative rod-length error and largest stretching-rate error (m/s) at ``y``."""
        n = self.n_nodes
        pos, vel, _ = interpreted(unpack_state)(y, n)
        lengths, rates = rod_length_wave(t, self.base_lengths, *self.stretch)[:2]
        r = np.diff(pos, axis=1)
        rd = np.diff(vel, axis=1)
        norm = np.sqrt(np.sum(r * r, axis=0))
        stretch = np.sum(r * rd, axis=0) / norm
        return float(np.max(np.abs(norm - lengths) / lengths)), float(np.max(np.abs(stretch - rates)))

    def check_state(self, t: float, y: np.ndarray) -> None:
        """Stop at a configuration where the spatial model's angles or friction are singular.

        Raises
        ------
        SimulationError
            A joint bent laterally by :data:`MAX_LATERAL_BEND` or more (the bending angles are singular at
            90 deg); a rod within :data:`VERTICAL_TOLERANCE` of the vertical while the body is off its vertical
            plane (its lateral axis is undefined there); a node in contact whose body tangent is vertical under
            direction-dependent friction.
        """
        from wormsim.errors import SimulationError
        from wormsim.spatial.geometry import bending_angles

        n = self.n_nodes
        pos, _, memory = interpreted(unpack_state)(np.ascontiguousarray(y), n)
        r = np.diff(pos, axis=1)
        for j in range(n - 2):
            lateral = bending_angles(r[:, j].copy(), r[:, j + 1].copy(), memory[:, j].copy())[1]
            if abs(lateral) >= MAX_LATERAL_BEND:
                raise SimulationError(
                    t,
                    f"joint at node {j + 2} bends {math.degrees(lateral):.0f} deg laterally: the bending angles "
                    "are singular at 90 deg (singular configuration)",
                )
        # a rod near the vertical whose horizontal normal has turned away from its memory: off the body's plane
        h = np.hypot(r[0], r[1])
        flat = h / np.sqrt(np.sum(r * r, axis=0))
        with np.errstate(invalid="ignore", divide="ignore"):
            agree = np.abs(-r[1] * memory[0] + r[0] * memory[1]) / h  # |(z x t)/|z x t| . m|
        swinging = (flat < VERTICAL_TOLERANCE) & (h > 0.0) & (agree < 0.99)
        if np.any(swinging):
            a = int(np.flatnonzero(swinging)[0])
            raise SimulationError(
                t,
                f"rod {a + 1} stands vertical off the body's vertical plane: its lateral axis is undefined "
                "(singular configuration)",
            )
        c = self.const
        if not (c.mu_forward == c.mu_backward == c.mu_lateral):
            z = pos[2]
            in_contact = -self.const.k_ground * z > 0.0
            if not interpreted(spatial_body_tangents)(c, np.ascontiguousarray(pos))[1] and np.any(in_contact):
                raise SimulationError(
                    t, "a node's body tangent is vertical under direction-dependent friction (singular configuration)"
                )

    def max_rod_angle(self, y: np.ndarray) -> float:
        """Largest angle of a rod from the start heading (``+x`` rotated by ``body.heading``), rad."""
        n = self.n_nodes
        pos = y[: 3 * n].reshape(3, n)
        r = np.diff(pos, axis=1)
        along = (math.cos(self.heading) * r[0] + math.sin(self.heading) * r[1]) / np.sqrt(np.sum(r * r, axis=0))
        return float(np.arccos(np.clip(np.min(along), -1.0, 1.0)))

    def velocities(self, y: np.ndarray) -> np.ndarray:
        """Node velocities of the state ``y``, shape (3, N)."""
        n = self.n_nodes
        return y[3 * n : 6 * n].reshape(3, n)

    def com_lateral(self, rows: np.ndarray) -> np.ndarray:
        """Centre-of-mass y of each state row of ``rows`` (shape (K, state_size)), shape (K,)."""
        n = self.n_nodes
        return rows[:, n : 2 * n] @ self.masses / self.masses.sum()
