from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

TESTS = Path(__file__).resolve().parent


def clear_stale_hook_caches() -> bool:
    """Delete the test hooks' cached compiled code (``kernel_hooks``' functions, cached in the tests' folders) when
    wormsim's sources or the tests' have changed since it was written (:func:`wormsim._cache.clear_stale_caches`):
    numba keys it on the hook's own file, and the hooks compile wormsim's kernels into it, whose classes a change
    may move (an index that names a class no longer there fails to load)."""
    import wormsim
    from wormsim._cache import clear_stale_caches

    return clear_stale_caches(TESTS, depends_on=(Path(wormsim.__file__).resolve().parent,))


def pytest_configure(config: pytest.Config) -> None:
    """The test hooks' stale caches go first (:func:`clear_stale_hook_caches`, in the controller only: the workers
    start after it).  Before the whole suite runs on several workers, compile every path once, a path per core
    (:func:`wormsim.compilation.compile_paths`, what ``wormsim compile`` does): the workers then load the machine
    code from the cache instead of each compiling the paths their first tests take.  A run of named tests, or of
    one worker, compiles only what its tests use, as they use it."""
    if hasattr(config, "workerinput"):
        return
    clear_stale_hook_caches()
    if not config.pluginmanager.hasplugin("xdist"):
        return
    if config.getoption("numprocesses", None) in (None, 0, "0"):
        return
    if any(not arg.startswith("-") for arg in config.invocation_params.args):
        return
    from wormsim.compilation import FAST_PATHS, REFERENCE_PATHS, compile_paths, uncached_paths

    compile_paths(uncached_paths(FAST_PATHS + REFERENCE_PATHS), os.cpu_count() or 1)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_chain(rng: np.random.Generator, n: int, length: float = 0.1, bend: float = 0.6) -> np.ndarray:
    """Coordinates of a randomly bent chain with rods of length ``length``, shape (2N,)."""
    angles = np.cumsum(rng.uniform(-bend, bend, n - 1))
    x = np.concatenate([[0.0], np.cumsum(length * np.cos(angles))])
    z = np.concatenate([[0.0], np.cumsum(length * np.sin(angles))])
    return np.concatenate([x, z])


SNAKE = {
    "body.N": 8,
    "drive.A": 0.0,
    "drive.omega": math.pi,
    "drive_lateral.A": 0.6,
    "drive_lateral.theta": 2 * math.pi / 7,
    "joints.k_lateral": 800.0,
    "joints.b_lateral": 5.0,
    "ground.mu": 0.11,
    "ground.mu0": 0.15,
    "ground.mu_backward": 0.14,
    "ground.mu_lateral": 0.19,
    "run.t_end": 4.0,
    "run.t_settle": 1.0,
}
"""The spatial tests' snake: 8 nodes, a lateral wave alone, direction-dependent stick-slip friction, 4 s."""


def pushed(worm, push: tuple[float, float]):
    """``worm`` (a :class:`~wormsim.spatial.worm.SpatialWorm` of equal node masses) with a uniform horizontal force
    ``push`` (N) on every node, as a horizontal part of gravity's acceleration (``push / m``)."""
    import dataclasses

    m = float(worm.masses[0])
    assert np.all(worm.masses == m)
    gravity = (push[0] / m, push[1] / m, worm.const.gravity[2])
    return dataclasses.replace(worm, const=worm.const._replace(gravity=gravity))


def sampled_motion_and_work(r) -> dict[str, float]:
    """A spatial run's window speeds and its actuators' works from its saved samples alone (a second computation of
    what its metrics take from the integrator's running sums): the centre of mass's x and y at the window's ends,
    m/s, and the drives' powers ``P_j = -k (psi_j - psi0_j) psi0_j'`` of both bending planes (the angle law's, its
    rest angles and their rates from the waves) integrated by the trapezoidal rule over the samples: net
    ``sum_j P_j``, positive ``sum_j max(P_j, 0)`` and negative ``sum_j max(-P_j, 0)``, J.

    ``r`` is a :class:`wormsim.result.Result` of an open-loop spatial run without servo limits, whose samples
    include the window's start.
    """
    from scipy.integrate import trapezoid

    from wormsim.forces import NO_HARMONICS, travelling_wave

    p, m, t = r.params, r.metrics, r.t
    n = p.body.N
    masses = np.asarray(p.body.masses(), dtype=float)
    start = int(np.argmin(np.abs(t - m.window_start)))
    assert abs(t[start] - m.window_start) < 1e-9 and t[-1] == m.window_end  # the window's ends are samples
    span = t[-1] - t[start]
    cx, cy = r.x @ masses / masses.sum(), r.lateral.y @ masses / masses.sum()
    d, lat = p.drive, p.drive_lateral
    powers = []
    for psi, stiffness, wave in (
        (r.psi, p.joints.k, (d.A, d.omega, d.theta, 0.0, d.c)),
        (r.lateral.psi_lateral, p.joints.k_lateral, (lat.A, d.omega, lat.theta, lat.phase, lat.c)),
    ):
        rest = np.array([travelling_wave(s, n, *wave, d.soft_start, NO_HARMONICS) for s in t])
        powers.append(-stiffness * (psi - rest[:, 0]) * rest[:, 1])
    power = np.concatenate(powers, axis=1)
    return {
        "mean_speed": (cx[-1] - cx[start]) / span,
        "mean_lateral_speed": (cy[-1] - cy[start]) / span,
        "net_work": float(trapezoid(power.sum(axis=1), t)),
        "positive_work": float(trapezoid(np.maximum(power, 0.0).sum(axis=1), t)),
        "negative_work": float(trapezoid(np.maximum(-power, 0.0).sum(axis=1), t)),
    }


def assert_metrics_match_samples(r, work_rtol: float, negative_rtol: float, negative_floor: float) -> None:
    """``r``'s metrics against :func:`sampled_motion_and_work`: the window's speeds to rounding, the actuators' net
    and positive works to ``work_rtol`` and the negative work they leave (at least ``negative_floor`` J in the
    samples) to ``negative_rtol``, relative."""
    m, sampled = r.metrics, sampled_motion_and_work(r)
    assert m.mean_speed == pytest.approx(sampled["mean_speed"], rel=1e-9)
    assert m.mean_lateral_speed == pytest.approx(sampled["mean_lateral_speed"], rel=1e-9)
    assert m.mean_ground_speed == pytest.approx(math.hypot(sampled["mean_speed"], sampled["mean_lateral_speed"]))
    assert m.actuator_work == pytest.approx(sampled["net_work"], rel=work_rtol)
    assert m.actuator_positive_work == pytest.approx(sampled["positive_work"], rel=work_rtol)
    assert sampled["negative_work"] > negative_floor
    assert m.actuator_positive_work - m.actuator_work == pytest.approx(sampled["negative_work"], rel=negative_rtol)


def assert_first_order_in_the_step(step, acceleration, states) -> None:
    """One fast Euler step against a reference model's equations of motion, at the states ``states`` (pairs
    ``(y, t)``): ``step(y, t, h)`` gives the step's velocity change per time and the contact modes before and after
    it, ``acceleration(t, y, mode)`` the model's accelerations in those modes.  Where no mode changes within steps
    of 1e-7 s and 1e-8 s (else the step meets another law than the model's), the difference is below 3e-4 of the
    accelerations at 1e-8 s and falls at least eightfold from 1e-7 s (first order in the step); at least four
    states are checked."""
    checked = 0
    for y, t in states:
        coarse, mode, after_coarse = step(y, t, 1e-7)
        fine, _, after_fine = step(y, t, 1e-8)
        if not (np.array_equal(after_coarse, mode) and np.array_equal(after_fine, mode)):
            continue
        reference = acceleration(t, y, mode)
        scale = np.abs(reference).max()
        assert scale > 1.0
        error_coarse = np.abs(coarse - reference).max() / scale
        error_fine = np.abs(fine - reference).max() / scale
        assert error_fine < 3e-4
        assert error_coarse / error_fine > 8.0
        checked += 1
    assert checked >= 4
