"""Gymnasium environments of wormsim's worms: ``wormsim/Worm-v0`` and ``wormsim/Snake-v0``.

``import wormsim.gym`` registers them; ``gymnasium.make("wormsim/Worm-v0")`` then makes one.  Each step holds the
action, the joints' commands, for ``control_dt`` seconds of the fast integrator (a piece of
:class:`wormsim.control.ControlSession`) and returns:

- the observation, one float vector: the node positions relative to the centre of mass (3N, x then y then z), the
  node velocities (3N), the vertical joint angles and their rates (J each), the lateral ones (J each, zero in the
  planar model) and each node's contact state (N: 0 air, 1 slip, 2 stick);
- the reward, the centre of mass's speed along the start heading over the step (m/s) less ``control_cost`` times
  the mean square command;
- ``terminated`` when the simulation diverges or reaches a singular configuration (the step's reward is then 0;
  ``info`` then holds ``"diverged": True``, the ``"cause"`` in words and the time ``"t"`` it stopped at),
  ``truncated`` after ``episode_seconds``.  A ``step()`` after the episode terminated raises, saying that
  ``reset()`` starts the next one.

Actions are clipped to the action space: ``[-action_limit, action_limit]`` per joint (rad under the angle law, N m
under the torque law), shape (N-2,) for the planar worm, (2, N-2) (vertical, lateral) for the snake.  With
``command_rate`` the commands the joints hold move towards the action by at most ``command_rate * control_dt`` per
step (a servo's slew rate; ``info["commands"]`` holds them); without it they jump to the action.  The
environment is deterministic: every episode starts from the straight body at rest at its static sinkage.

``wormsim/Snake-v0`` limits its command rate to :data:`SNAKE_COMMAND_RATE`: its lateral joints are stiff and
lightly damped (``joints.k_lateral = 5000`` N m/rad, ``b_lateral = 5`` N m s/rad: about a quarter of critical
damping for one rod), so a rest angle that jumps overshoots by about half the jump, and the jumps of up to 1.2 rad
every 0.05 s of uniformly random actions whip the body within seconds beyond the model's limits: a lateral bend of
85 deg (a singular configuration) or a rod length error beyond the step's 5 %.  A finer step does not cure it (at
``solver.dt = 1 ms`` 3 of 10 random episodes still ended so), a rate limit does: with it, uniformly random actions
run whole episodes; and 2 rad/s still allows the reference serpentine wave (0.37 rad at pi rad/s: 1.2 rad/s).  The
worm's joints (``k = 500``, ``b = 50``) take the jumps, and ``wormsim/Worm-v0`` has no rate limit.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from wormsim.compilation import announce
from wormsim.control import ControlSession, ControlState
from wormsim.params import Params
from wormsim.simulate import build_model, check_supported
from wormsim.solvers import fast
from wormsim.solvers.fast_step import CAUSES, MAX_LENGTH_ERROR, STATUS_OK

SNAKE_COMMAND_RATE = 2.0
"""The command rate limit of ``wormsim/Snake-v0``, rad/s (see the module's text)."""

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
    command_rate : float, optional
        Largest rate of the held commands, rad/s (or N m/s): each step they move towards the action by at most
        ``command_rate * control_dt``; ``None`` (the default) makes them the action itself.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        params: Params | None = None,
        control_dt: float = 0.05,
        episode_seconds: float = 30.0,
        control_cost: float = 0.0,
        action_limit: float = 1.6,
        command_rate: float | None = None,
    ) -> None:
        params = (params or Params()).updated({"solver.integrator": "fast", "solver.check": False})
        check_supported(params)
        if not (control_dt > 0 and episode_seconds >= control_dt and action_limit > 0 and control_cost >= 0):
            raise ValueError(
                "control_dt and action_limit must be > 0, episode_seconds >= control_dt, control_cost >= 0"
            )
        if command_rate is not None and not command_rate > 0:
            raise ValueError(f"command_rate = {command_rate!r}: must be > 0 (or None: no limit)")
        announce(params)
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
        self.max_change = math.inf if command_rate is None else float(command_rate) * self.control_dt
        """Largest change of the held commands per step (``command_rate * control_dt``)."""
        self._session: ControlSession | None = None
        self._ended: dict[str, Any] | None = None
        self._held = np.zeros(shape)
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
        self._ended = None
        self._held = np.zeros(self.action_space.shape)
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
            if self._ended is not None:
                raise RuntimeError(
                    f"the episode has ended (it diverged at t = {self._ended['t']:.6g} s: {self._ended['cause']}); "
                    "call reset() to start a new one"
                )
            raise RuntimeError("call reset() before step()")
        target = np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)
        if not np.isfinite(target).all():
            raise ValueError("the action holds a value that is not finite")
        commands = self._held + np.clip(target - self._held, -self.max_change, self.max_change)
        before = self._com
        piece = self._session.advance(commands, state=self._state)
        self._held = commands
        self._steps += 1
        self._state = self._session.state()
        observation = self._observe(self._state)
        if piece.summary.status != STATUS_OK:  # diverged (the loop stops at a non-finite state too)
            self._session = None
            cause = CAUSES.get(piece.summary.status, "diverged").format(MAX_LENGTH_ERROR)
            self._ended = {"t": float(piece.summary.t_stop), "diverged": True, "cause": cause}
            return np.nan_to_num(observation), 0.0, True, False, dict(self._ended)
        speed = float((self._com[:2] - before[:2]) @ self._heading) / self.control_dt
        reward = speed
        if self.control_cost:
            flat = commands.ravel()
            reward -= self.control_cost * float(flat @ flat) / flat.size
        truncated = self._steps >= self.episode_steps
        info = {"t": self._session.t, "speed": speed, "commands": commands.copy()}
        return observation, float(reward), False, truncated, info


def snake_params() -> Params:
    """The parameters of ``wormsim/Snake-v0``: :data:`SNAKE`."""
    return Params().updated(SNAKE)


def _make_snake(**kwargs: Any) -> WormEnv:
    return WormEnv(snake_params(), **kwargs)


if "wormsim/Worm-v0" not in gymnasium.registry:
    gymnasium.register(id="wormsim/Worm-v0", entry_point="wormsim.gym:WormEnv")
    gymnasium.register(
        id="wormsim/Snake-v0",
        entry_point="wormsim.gym:_make_snake",
        kwargs={"action_limit": 0.6, "command_rate": SNAKE_COMMAND_RATE},
    )
