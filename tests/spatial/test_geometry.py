"""The spatial chain's bending angles and lateral director, against closed forms and finite differences."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from numba import njit

from wormsim.jit import KERNEL
from wormsim.kinematics import joint_angles
from wormsim.spatial.geometry import (
    FRAME_ROWS,
    bend_joints,
    bending_angles,
    bending_gradients,
    joint_bending,
    lateral_axis,
    memory_rate,
    polynomial_atan2,
    start_director,
)

Y = np.array([0.0, 1.0, 0.0])


def _rod(angle: float, length: float = 0.1) -> np.ndarray:
    """A rod in the vertical (x, z) plane at ``angle`` from +x towards +z."""
    return np.array([length * math.cos(angle), 0.0, length * math.sin(angle)])


@pytest.mark.parametrize("phi_a", [0.0, 0.7, 1.5707963267948966, 2.4, 3.1, -2.0])
@pytest.mark.parametrize("bend", [0.0, 0.3, -1.2, 2.9, -3.0])
def test_a_body_in_the_vertical_plane_has_the_papers_angle_and_no_lateral_one(phi_a, bend):
    """Vertical rods and folds included (where a heading-based lateral angle breaks)."""
    ra, rb = _rod(phi_a), _rod(phi_a + bend, 0.13)
    psi, lat = bending_angles(ra, rb, Y)
    q = np.array([0.0, ra[0], ra[0] + rb[0], 0.0, ra[2], ra[2] + rb[2]])
    assert psi == pytest.approx(joint_angles(q)[0], abs=1e-14)
    assert psi == pytest.approx(math.remainder(bend, 2 * math.pi), abs=1e-14)
    assert lat == 0.0
    _, _, dpa, dpb, dla, dlb = bending_gradients(ra, rb, Y)
    assert dpa[1] == 0.0 and dpb[1] == 0.0  # the vertical torque pushes nothing out of the plane


def test_a_flat_body_has_the_ground_plane_angle_counter_clockwise_from_above():
    n = start_director(0.0)
    ra = np.array([0.1, 0.0, 0.0])
    for turn in (0.4, -0.9, 1.4):
        rb = 0.1 * np.array([math.cos(turn), math.sin(turn), 0.0])
        psi, lat = bending_angles(ra, rb, n)
        assert psi == pytest.approx(0.0, abs=1e-15) and lat == pytest.approx(turn, abs=1e-14)
    # a body heading elsewhere: the same angle (rotation about z)
    heading = 2.2
    c, s = math.cos(heading), math.sin(heading)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    rb = 0.1 * np.array([math.cos(0.4), math.sin(0.4), 0.0])
    assert bending_angles(rot @ ra, rot @ rb, start_director(heading))[1] == pytest.approx(0.4, abs=1e-14)


def test_bend_in_both_planes_at_once_decomposes_into_its_spherical_angles():
    ra = np.array([0.2, 0.0, 0.0])
    psi_v, psi_l = 0.5, -0.3
    rb = 0.1 * np.array([math.cos(psi_l) * math.cos(psi_v), math.sin(psi_l), math.cos(psi_l) * math.sin(psi_v)])
    psi, lat = bending_angles(ra, rb, Y)
    assert (psi, lat) == pytest.approx((psi_v, psi_l), abs=1e-14)


def test_gradients_match_central_differences(rng):
    for _ in range(40):
        ra = rng.normal(size=3) * 0.1
        rb = rng.normal(size=3) * 0.1
        n = rng.normal(size=3)  # the memory: it sets the axis's sign only
        psi, lat, dpa, dpb, dla, dlb = bending_gradients(ra, rb, n)
        assert (psi, lat) == pytest.approx(bending_angles(ra, rb, n), abs=1e-15)
        h = 1e-7
        for which, grads in ((0, (dpa, dla)), (1, (dpb, dlb))):
            for k in range(3):
                e = np.zeros(3)
                e[k] = h
                args_p = (ra + e, rb, n) if which == 0 else (ra, rb + e, n)
                args_m = (ra - e, rb, n) if which == 0 else (ra, rb - e, n)
                p_plus, l_plus = bending_angles(*args_p)
                p_minus, l_minus = bending_angles(*args_m)
                assert grads[0][k] == pytest.approx((p_plus - p_minus) / (2 * h), rel=1e-5, abs=1e-6)
                assert grads[1][k] == pytest.approx((l_plus - l_minus) / (2 * h), rel=1e-5, abs=1e-6)


def test_the_lateral_axis_is_horizontal_normal_to_its_rod_and_keeps_its_sign_by_memory(rng):
    for _ in range(20):
        t = rng.normal(size=3)
        t /= np.linalg.norm(t)
        memory = rng.normal(size=3)
        n, h, s = lateral_axis(t, memory)
        assert n[2] == 0.0 and abs(n @ t) < 1e-15 and np.linalg.norm(n) == pytest.approx(1.0)
        assert h == pytest.approx(math.hypot(t[0], t[1])) and n @ memory >= 0.0
        assert np.allclose(np.cross([0.0, 0.0, 1.0], t) / h, s * n)


def test_a_rod_turning_in_the_vertical_plane_keeps_its_axis_exactly():
    """Through the vertical and over the top: +y throughout (a heading-based axis would flip by pi)."""
    memory = Y.copy()
    for angle in np.linspace(0.0, 2 * math.pi, 97):
        t = np.array([math.cos(angle), 0.0, math.sin(angle)])
        n, _, _ = lateral_axis(t, memory)
        assert np.array_equal(n, Y)
        assert np.array_equal(memory_rate(memory, 0.1 * t), np.zeros(3))
    vertical = np.array([0.0, 0.0, 1.0])
    assert np.array_equal(lateral_axis(vertical, Y)[0], Y)  # a vertical rod in the plane: the memory


@njit(**KERNEL)
def _atan2_all(y: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """:func:`polynomial_atan2` in a loop compiled as the fast step compiles it."""
    for i in range(y.shape[0]):
        out[i] = polynomial_atan2(y[i], x[i])


def test_the_polynomial_atan2_is_within_a_few_units_in_the_last_place_of_the_exact_value(rng):
    """Against mpmath's atan2 at 50 digits: every quadrant and octant, both sides of the reduction at tan(pi/8),
    the axes and 16 decades of scale; and the values a run meets at the axes exactly."""
    mpmath.mp.dps = 50
    n = 3000
    angle = rng.uniform(-math.pi, math.pi, n)
    radius = 10.0 ** rng.uniform(-8, 8, n)
    near = np.array([math.atan(math.tan(math.pi / 8) * (1 + e)) for e in (-1e-15, 0.0, 1e-15)])  # the reduction
    angle = np.concatenate([angle, near, near + math.pi / 2, -near, math.pi - near, [0.0, math.pi / 2, math.pi]])
    radius = np.concatenate([radius, np.ones(angle.size - n)])
    y, x = radius * np.sin(angle), radius * np.cos(angle)
    out = np.empty_like(y)
    _atan2_all(y, x, out)
    exact = np.array([float(mpmath.atan2(mpmath.mpf(a), mpmath.mpf(b))) for a, b in zip(y, x, strict=True)])
    ulps = np.abs(out - exact) / np.spacing(np.abs(exact))
    assert ulps.max() <= 2.5
    assert np.mean(out == exact) > 0.7  # mostly the correctly rounded value
    axes = np.array([0.0, 1.0, 0.0, -1.0, 1.0]), np.array([1.0, 0.0, -1.0, 0.0, 1.0])
    _atan2_all(axes[0], axes[1], out[:5])
    assert out[:5].tolist() == [0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4]


def test_every_joint_at_once_gives_each_joints_angles_and_gradients(rng):
    """:func:`bend_joints` (the fast step's) against :func:`joint_bending` joint by joint, on a random 3-D chain
    with memories of either sign."""
    n = 12
    rods = rng.normal(size=(3, n - 1)) * np.array([[0.1], [0.05], [0.03]]) + np.array([[0.1], [0.0], [0.0]])
    memories = np.zeros((3, n - 1))
    memories[1] = rng.choice([-1.0, 1.0], n - 1)
    grad = np.empty((n - 2, 4, 3))
    angles = np.empty((2, n - 2))
    _bend_all(rods, memories, np.empty((FRAME_ROWS, n - 1)), grad, angles)
    one = np.empty((4, 3))
    for j in range(n - 2):
        psi, lat = joint_bending(rods, memories, j, one)
        assert angles[:, j] == pytest.approx([psi, lat], abs=1e-15)
        np.testing.assert_allclose(grad[j], one, rtol=1e-13, atol=1e-13)


@njit(**KERNEL)
def _bend_all(rods: np.ndarray, memories: np.ndarray, frames: np.ndarray, grad: np.ndarray, angles: np.ndarray) -> None:
    """:func:`bend_joints` compiled as the fast step compiles it."""
    bend_joints(rods, memories, frames, grad, angles)
