"""Gymnasium environments of wormsim's worms: ``wormsim/Worm-v0`` and ``wormsim/Snake-v0``.

``import wormsim.gym`` registers them; ``gymnasium.make("wormsim/Worm-v0")`` then makes one.  Each step holds the
action, the joints' commands, for ``control_dt`` seconds of the fast integrator (a piece of
:class:`wormsim.control.ControlSession`) and returns:

- the observation, one float vector: the node positions relative to the centre of mass (3N, x then y then z), the
  node velocities (3N), the vertical joint angles and their rates (J each), the lateral ones (J each, zero in the
  planar model) and each node's contact state (N: 0 air, 1 slip, 2 stick);
- the reward, the centre of mass's speed along the start heading over the step (m/s) less ``control_cost`` times
  the mean square command;
- ``terminated`` when the simulation diverges or reaches a singular configuration (the step's reward is then 0),
  ``truncated`` after ``episode_seconds``.

Actions are clipped to the action space: ``[-action_limit, action_limit]`` per joint (rad under the angle law, N m
under the torque law), shape (N-2,) for the planar worm, (2, N-2) (vertical, lateral) for the snake.  The
environment is deterministic: every episode starts from the straight body at rest at its static sinkage.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from wormsim.control import ControlSession, ControlState
from wormsim.params import Params
from wormsim.simulate import build_model, check_supported
from wormsim.solvers import fast

SNAKE = {
    "body.N": 20,
    "joints.k": 500.0,
    "joints.b": 50.0,
    "joints.k_lateral": 5000.0,
    "joints.b_lateral": 5.0,
    "drive.A": 0.0,
    "drive.omega": math.pi,
    "ground.mu": 0.11,
    "ground.mu_backward": 0.14,
    "ground.mu_lateral": 0.19,
    "ground.friction": "smooth",
    "ground.v_eps": 1e-4,
}
"""The reference snake of ``examples/snake.toml`` without its wave (the policy drives the lateral joints)."""


class WormEnv(gymnasium.Env):
    """A worm (or snake) of ``params`` driven by its joints' commands (see the module's text).

    Parameters
    ----------
    params : Params, optional
        The body, joints, law and ground (the waves are not used); default Table 1's worm.  The fast integrator
        runs it, whatever ``solver.integrator`` says.
    control_dt : float
        Seconds each action is held.
    episode_seconds : float
        Simulated seconds per episode.
    control_cost : float
        Weight of the mean square command in the reward, m/s per command unit squared.
    action_limit : float
        Largest command (rad, or N m under the torque law).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        params: Params | None = None,
        control_dt: float = 0.05,
        episode_seconds: float = 30.0,
        control_cost: float = 0.0,
        action_limit: float = 1.6,
    ) -> None:
        params = (params or Params()).updated({"solver.integrator": "fast", "solver.check": False})
        check_supported(params)
        if not (control_dt > 0 and episode_seconds >= control_dt and action_limit > 0 and control_cost >= 0):
            raise ValueError(
                "control_dt and action_limit must be > 0, episode_seconds >= control_dt, control_cost >= 0"
            )
        self.params = params
        self.control_dt = float(control_dt)
        self.episode_steps = max(1, round(episode_seconds / control_dt))
        self.control_cost = float(control_cost)
        self.spatial = params.is_spatial
        self.model = build_model(params)
        self.settings = fast.FastSettings.from_params(params)
        n = params.body.N
        joints = n - 2
        shape = (2, joints) if self.spatial else (joints,)
        self.action_space = spaces.Box(-action_limit, action_limit, shape=shape, dtype=np.float64)
        size = 6 * n + 4 * joints + n
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        heading = params.body.heading
        self._heading = np.array([math.cos(heading), math.sin(heading)])
        masses = np.asarray(params.body.masses(), dtype=float)
        self._weights = masses / masses.sum()
        self._com = np.zeros(3)
        self._session: ControlSession | None = None
        self._steps = 0

    def _observe(self, state: ControlState) -> np.ndarray:
        """The observation of ``state``; keeps its centre of mass in ``self._com``."""
        com = state.positions @ self._weights
        self._com = com
        return np.concatenate(
            [
                (state.positions - com[:, None]).ravel(),
                state.velocities.ravel(),
                state.psi,
                state.psi_rate,
                state.psi_lateral,
                state.psi_rate_lateral,
                state.contact.astype(np.float64),
            ]
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode: the straight body at rest at its static sinkage (the same for every seed).

        Parameters
        ----------
        seed : int, optional
            Seeds the environment's random generator (Gymnasium's contract; the episode does not depend on it).
        options : dict, optional
            Not used.

        Returns
        -------
        observation : ndarray, shape (6N + 4(N-2) + N,)
            The first observation (see the module's description).
        info : dict
            ``{"t": 0.0}``, the simulated time, s.
        """
        super().reset(seed=seed)
        y0 = self.model.initial_state()
        self._session = ControlSession(self.model, self.spatial, y0, self.settings, self.control_dt)
        self._steps = 0
        self._state = self._session.state()
        return self._observe(self._state), {"t": 0.0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Hold ``action``, the joints' commands, for ``control_dt`` seconds and return what follows.

        Parameters
        ----------
        action : array_like, shape (N-2,) or (2, N-2)
            One command per joint (rad under the angle law, N m under the torque law; vertical then lateral for
            the snake), clipped to the action space.

        Returns
        -------
        observation : ndarray, shape (6N + 4(N-2) + N,)
            The state after the step.
        reward : float
            The centre of mass's speed along the start heading over the step, m/s, less ``control_cost`` times
            the mean square command; 0 when the run diverged.
        terminated : bool
            Whether the simulation diverged or reached a singular configuration.
        truncated : bool
            Whether the episode reached ``episode_seconds``.
        info : dict
            ``t``, the simulated time (s), and ``speed`` (m/s) or ``diverged``.

        Raises
        ------
        RuntimeError
            Before :meth:`reset`, or after an episode that diverged.
        ValueError
            An action that holds a value that is not finite.
        """
        if self._session is None:
            raise RuntimeError("call reset() before step()")
        commands = np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)
        if not np.isfinite(commands).all():
            raise ValueError("the action holds a value that is not finite")
        before = self._com
        piece = self._session.advance(commands, state=self._state)
        self._steps += 1
        self._state = self._session.state()
        observation = self._observe(self._state)
        if piece.summary.status != fast.STATUS_OK:  # diverged (the loop stops at a non-finite state too)
            self._session = None
            return np.nan_to_num(observation), 0.0, True, False, {"t": piece.summary.t_stop, "diverged": True}
        speed = float((self._com[:2] - before[:2]) @ self._heading) / self.control_dt
        reward = speed
        if self.control_cost:
            flat = commands.ravel()
            reward -= self.control_cost * float(flat @ flat) / flat.size
        truncated = self._steps >= self.episode_steps
        return observation, float(reward), False, truncated, {"t": self._session.t, "speed": speed}


def snake_params() -> Params:
    """The parameters of ``wormsim/Snake-v0``: :data:`SNAKE`."""
    return Params().updated(SNAKE)


def _make_snake(**kwargs: Any) -> WormEnv:
    return WormEnv(snake_params(), **kwargs)


if "wormsim/Worm-v0" not in gymnasium.registry:
    gymnasium.register(id="wormsim/Worm-v0", entry_point="wormsim.gym:WormEnv")
    gymnasium.register(id="wormsim/Snake-v0", entry_point="wormsim.gym:_make_snake", kwargs={"action_limit": 0.6})
