"""Anisotropic Coulomb friction (Hu et al. 2009, eq. 8) against its closed forms and the planar law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wormsim.contact import COULOMB, SLIP_FORWARD, SMOOTH, ground_forces
from wormsim.spatial.friction import (
    SATURATION,
    body_tangent,
    friction_damping,
    friction_force,
    friction_linearised,
    sliding_friction,
    slip_direction,
    static_excess,
)

MU = (0.11, 0.14, 0.19)  # forward, backward, lateral: Hu et al.'s cloth


def test_isotropic_law_along_x_is_the_planar_law_exactly():
    normal = np.array([30.0, 12.5, 3.0])
    for vx in (1e-5, -3e-4, 0.2, -1.7):
        for law in (SMOOTH, COULOMB):
            mode = np.full(3, SLIP_FORWARD if vx > 0 else -1)
            planar = ground_forces(np.full(3, vx), normal, mode, 0.5, 1e-3, law)
            for i in range(3):
                fx, fy = friction_force(vx, 0.0, 0.3, 0.95, normal[i], 0.5, 0.5, 0.5, law, 1e-3)
                assert fx == planar[i] and fy == 0.0


def test_the_smooth_law_saturates_at_twenty_slip_scales_where_tanh_is_one_to_the_last_bit():
    """The smooth law takes tanh as 1 above |v| = 20 v_eps (SATURATION), exact since tanh(20) rounds to 1; the
    planar law, the coefficients' isotropic case along x, agrees to the last bit on both sides of it."""
    normal, mu, v_eps = 7.0, 0.3, 2e-3
    assert SATURATION == 20.0 and math.tanh(SATURATION) == 1.0
    for u in (19.0, 19.9, 20.0, 20.0 + 1e-12, 25.0):
        for sign in (1.0, -1.0):
            v = sign * u * v_eps
            fx, fy = friction_force(v, 0.0, 1.0, 0.0, normal, mu, mu, mu, SMOOTH, v_eps)
            assert fx == -mu * normal * math.tanh(v / v_eps) and fy == 0.0
            assert fx == sliding_friction(v, normal, mu, SMOOTH, v_eps, 1)


@pytest.mark.parametrize("angle", [0.0, 0.6, 1.9, -2.7])
def test_the_force_has_each_direction_s_coefficient(angle):
    """Sliding along +t, -t and across the body: |F| = mu F_n with that direction's coefficient, opposing v."""
    tx, ty = math.cos(angle), math.sin(angle)
    normal = 20.0
    cases = ((tx, ty, MU[0]), (-tx, -ty, MU[1]), (-ty, tx, MU[2]), (ty, -tx, MU[2]))
    for ux, uy, mu in cases:
        fx, fy = friction_force(0.3 * ux, 0.3 * uy, tx, ty, normal, *MU, COULOMB, 1e-3)
        assert (fx, fy) == pytest.approx((-mu * normal * ux, -mu * normal * uy), abs=1e-13)


def test_an_oblique_slide_follows_eq_8_and_lies_on_the_kinetic_ellipse(rng):
    for _ in range(50):
        angle = rng.uniform(-math.pi, math.pi)
        tx, ty = math.cos(angle), math.sin(angle)
        v = rng.normal(size=2)
        normal = rng.uniform(1, 50)
        fx, fy = friction_force(v[0], v[1], tx, ty, normal, *MU, COULOMB, 1e-3)
        t, n = np.array([tx, ty]), np.array([-ty, tx])
        mu_dir = MU[0] if v @ t >= 0 else MU[1]
        expected = -normal * (mu_dir * (v @ t) * t + MU[2] * (v @ n) * n) / np.linalg.norm(v)
        assert (fx, fy) == pytest.approx(tuple(expected), rel=1e-12)
        f = np.array([fx, fy])
        assert ((f @ t) / (mu_dir * normal)) ** 2 + ((f @ n) / (MU[2] * normal)) ** 2 == pytest.approx(1.0)
        assert f @ v < 0  # friction always dissipates
        # smooth: the same direction, scaled by tanh(|v| / v_eps)
        sx, sy = friction_force(v[0], v[1], tx, ty, normal, *MU, SMOOTH, 0.7)
        scale = math.tanh(np.linalg.norm(v) / 0.7)
        assert (sx, sy) == pytest.approx((scale * fx, scale * fy), rel=1e-12)


def test_a_node_at_rest_feels_no_kinetic_force():
    assert friction_force(0.0, 0.0, 1.0, 0.0, 10.0, *MU, COULOMB, 1e-3) == (0.0, 0.0)
    assert friction_force(0.0, 0.0, 1.0, 0.0, 10.0, *MU, SMOOTH, 1e-3) == (0.0, 0.0)


def test_the_static_ellipse_holds_each_direction_up_to_its_own_coefficient():
    mu0 = (0.2, 0.3, 0.4)
    normal = 10.0
    tx, ty = math.cos(0.8), math.sin(0.8)
    # the holding force opposes the push: a forward push is held by a backward force, up to mu0_forward F_n
    for hold, mu in (((-tx, -ty), mu0[0]), ((tx, ty), mu0[1]), ((-ty, tx), mu0[2])):
        inside = static_excess(0.99 * mu * normal * hold[0], 0.99 * mu * normal * hold[1], tx, ty, normal, *mu0)
        outside = static_excess(1.01 * mu * normal * hold[0], 1.01 * mu * normal * hold[1], tx, ty, normal, *mu0)
        assert inside == pytest.approx(-0.01 * normal) and outside == pytest.approx(0.01 * normal)
    # isotropic: the planar rule |F| <= mu0 F_n
    assert static_excess(3.0, 4.0, tx, ty, 10.0, 0.5, 0.5, 0.5) == pytest.approx(0.0)


def test_a_released_node_slides_where_its_kinetic_force_opposes_the_demand(rng):
    for _ in range(20):
        angle = rng.uniform(-math.pi, math.pi)
        tx, ty = math.cos(angle), math.sin(angle)
        f = rng.normal(size=2)
        ux, uy = slip_direction(f[0], f[1], tx, ty, *MU)
        assert math.hypot(ux, uy) == pytest.approx(1.0)
        kx, ky = friction_force(ux, uy, tx, ty, 1.0, *MU, COULOMB, 1e-3)
        k = np.array([kx, ky])
        assert abs(k[0] * f[1] - k[1] * f[0]) < 1e-12 * np.linalg.norm(f)  # antiparallel to the demand
        assert k @ f < 0
    assert slip_direction(3.0, 4.0, 1.0, 0.0, 0.5, 0.5, 0.5) == pytest.approx((0.6, 0.8))


def test_body_tangent_points_from_tail_to_head_and_reports_a_vertical_chord():
    assert body_tangent(0.0, 0.0, 3.0, 4.0) == pytest.approx((0.6, 0.8, True))
    assert body_tangent(1.0, 2.0, 1.0, 2.0)[2] is False


@pytest.mark.parametrize("law", [SMOOTH, COULOMB])
@pytest.mark.parametrize("mus", [(0.3, 0.3, 0.3), MU])
def test_the_linearisation_is_the_force_and_the_clipped_symmetric_part_of_its_jacobian(law, mus):
    """friction_linearised against friction_force and a central-difference Jacobian J = dF/dv: its damping D is
    -J exactly for isotropic coefficients, and otherwise symmetric, positive semi-definite and equal to the
    symmetric part of -J wherever that part is itself semi-definite; friction_damping gives the same D."""
    rng = np.random.default_rng(11)
    v_eps = 1e-3
    for _ in range(40):
        speed = 10.0 ** rng.uniform(-3.5, -0.5)  # below and above the smooth law's v_eps
        angle, heading = rng.uniform(-math.pi, math.pi, 2)
        vx, vy, tx, ty = speed * math.cos(angle), speed * math.sin(angle), math.cos(heading), math.sin(heading)
        args = (tx, ty, 20.0, *mus, law, v_eps)
        fx, fy, dxx, dxy, dyy = friction_linearised(vx, vy, *args)
        assert (fx, fy) == friction_force(vx, vy, *args)
        assert (dxx, dxy, dyy) == pytest.approx(friction_damping(vx, vy, *args), rel=1e-13, abs=1e-9)
        step = 1e-6 * speed
        jac = np.empty((2, 2))
        for k, (ex, ey) in enumerate(((step, 0.0), (0.0, step))):
            plus = friction_force(vx + ex, vy + ey, *args)
            minus = friction_force(vx - ex, vy - ey, *args)
            jac[:, k] = (np.array(plus) - np.array(minus)) / (2 * step)
        damping = np.array([[dxx, dxy], [dxy, dyy]])
        scale = np.abs(jac).max()
        if len(set(mus)) == 1:
            np.testing.assert_allclose(damping, -jac, atol=1e-6 * scale)
        else:
            assert np.linalg.eigvalsh(damping).min() >= -1e-9 * scale
            sym = -0.5 * (jac + jac.T)
            if np.linalg.eigvalsh(sym).min() >= 1e-6 * scale:
                np.testing.assert_allclose(damping, sym, atol=1e-6 * scale)
