"""The vector field against the independent reference, point by point.

Eqs. 5 (forces and moments) and Eq. 3 (earth-axis position) are compared
directly; the quaternion kinematics are compared with Eq. 2 by mapping the
reference's Euler-angle rates through the (parajax-independent) chain rule
d quat/dt = d quat/d(psi, theta, phi) . (psi', theta', phi').
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from helpers import random_cases, ref_system

import parajax as pj
from parajax._state import quat_to_dcm


def _pj_state(u, v, w, p, q, theta, phi, psi, x=0.0, y=0.0, z=0.0):
    quat = pj.euler_to_quat(psi, theta, phi)
    return jnp.concatenate([jnp.array([u, v, w, p, q]), quat, jnp.array([x, y, z])])


def _random_states(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        u, v = rng.uniform(-0.7, 0.7, 2)
        w = rng.uniform(0.3, 1.2)
        p, q = rng.uniform(-0.5, 0.5, 2)
        theta = rng.uniform(-1.3, 1.3)
        phi = rng.uniform(-1.3, 1.3)
        psi = rng.uniform(-math.pi, math.pi)
        out.append((u, v, w, p, q, theta, phi, psi))
    return out


def test_rotation_matches_eq3_direction_cosines():
    rng = np.random.default_rng(3)
    psi, theta, phi = rng.uniform(-3, 3, 20), rng.uniform(-1.5, 1.5, 20), rng.uniform(-3, 3, 20)
    quat = pj.euler_to_quat(psi, theta, phi)
    R = np.asarray(quat_to_dcm(quat))
    for j in range(20):
        np.testing.assert_allclose(R[j], ref.dcm(theta[j], phi[j], psi[j]), atol=1e-14)
    back = np.asarray(pj.quat_to_euler(quat))
    np.testing.assert_allclose(back, np.stack([psi, theta, phi]), atol=1e-12)


@pytest.fixture(scope="module")
def random_systems():
    return random_cases(10, seed=11)


def test_vector_field_matches_reference_pointwise(random_systems):
    """Eqs. 5, 2 and 3 at 30 random states of 10 random systems."""
    system, _, refs, _ = random_systems
    states = np.array(_random_states(30, seed=12))
    members = np.arange(30) % 10
    sys_m = jax.tree_util.tree_map(lambda a: a[members], system)

    @jax.jit
    def field_and_chain(st, sys_m, euler_rates):
        u, v, w, p, q, th, ph, ps = st.T
        quat = pj.euler_to_quat(ps, th, ph)
        y = jnp.concatenate([st[:, :5], quat, jnp.zeros((st.shape[0], 3))], axis=1)
        dy = jax.vmap(pj.vector_field, in_axes=(None, 0, 0))(0.0, y, sys_m)
        # d quat/dt from the reference's Euler rates (Eq. 2 and psi of Eq. 3)
        dpsi, dth, dph = euler_rates.T
        _, dquat = jax.jvp(pj.euler_to_quat, (ps, th, ph), (dpsi, dth, dph))
        return dy, dquat

    dr = np.array([ref.rhs(0.0, [*st, 0.0, 0.0, 0.0], refs[m]) for st, m in zip(states, members)])
    dy, dquat = field_and_chain(jnp.asarray(states), sys_m, jnp.asarray(dr[:, [7, 5, 6]]))
    dy, dquat = np.asarray(dy), np.asarray(dquat)
    # Eqs. 5: du, dv, dw, dp, dq
    np.testing.assert_allclose(dy[:, :5], dr[:, :5], rtol=1e-12, atol=1e-13)
    # Eq. 3: earth-axis position rates
    np.testing.assert_allclose(dy[:, 9:], dr[:, 8:], rtol=1e-12, atol=1e-13)
    # Eq. 2: quaternion rates equal the chain rule of the Euler rates
    np.testing.assert_allclose(dy[:, 5:9], dquat, rtol=1e-11, atol=1e-13)


def test_disturb_matches_reference_initial_state():
    system, y0, refs, ref_y0 = random_cases(12, seed=5)
    for j in range(12):
        yj = np.asarray(y0[j])
        rj = ref_y0[j]
        np.testing.assert_allclose(yj[:5], rj[:5], atol=1e-14)
        R = np.asarray(quat_to_dcm(jnp.asarray(yj[5:9])))
        np.testing.assert_allclose(R, ref.dcm(rj[5], rj[6], rj[7]), atol=1e-14)
        # the earth-axis velocity is the glide velocity of Eq. 10
        a0 = refs[j].alpha0
        np.testing.assert_allclose(R @ yj[:3], [math.sin(a0), 0.0, math.cos(a0)], atol=1e-14)


def test_disturb_sign_convention_alpha():
    """alpha = alpha0 - pitch at t* = 0 (documented in `disturb`)."""
    system = pj.presets.white_wolf()
    for pitch_deg in (-20.0, -10.0, 10.0, 20.0):
        y0 = pj.disturb(system, math.radians(pitch_deg))
        alpha = pj._state.canopy_kinematics(y0, system.r_c)[4]
        assert math.degrees(float(alpha)) == pytest.approx(25.0 - pitch_deg, abs=1e-10)


def test_glide_is_an_equilibrium_of_every_random_system(random_systems):
    system = random_systems[0]
    y = pj.glide_state(system)
    dy = jax.jit(jax.vmap(pj.vector_field, in_axes=(None, 0, 0)))(0.0, y, system)
    np.testing.assert_allclose(dy[:, :9], 0.0, atol=1e-14)


def test_theta_90_vector_field_finite_and_matches_eqs5():
    """At theta = 90 deg (phi != 0), Eq. 2 is singular but Eqs. 5 are not:
    parajax's field must be finite and agree with the reference's Eqs. 5."""
    system = pj.presets.white_wolf_unstable()
    s = ref_system(system)
    st = (0.3, -0.1, 0.8, 0.2, 0.4, math.pi / 2, 0.3, 0.7)
    dy = np.asarray(pj.vector_field(0.0, _pj_state(*st), system))
    assert np.all(np.isfinite(dy))
    # The reference's Eqs. 5 only need sin/cos of theta; evaluate them just
    # off 90 deg (its Eq. 2 divides by cos theta) and compare the limit.
    dr = np.array(ref.rhs(0.0, [*st[:5], math.pi / 2 - 1e-9, *st[6:], 0, 0, 0], s))
    np.testing.assert_allclose(dy[:5], dr[:5], atol=1e-8)
    np.testing.assert_allclose(dy[9:], dr[8:], atol=1e-8)
    # |quat| is preserved by the kinematics: d|quat|^2/dt = 0
    quat = np.asarray(_pj_state(*st)[5:9])
    assert abs(2 * quat @ dy[5:9]) < 1e-14


def _vertical_state(u_c=0.0, q=0.05, r_c=0.1):
    """Zero cross-flow (alpha = 0) with a non-zero pitch rate: u = q/(1+r_c)."""
    return jnp.array([q / (1 + r_c) + u_c, 0.0, 1.0, 0.0, q, 1.0, 0.0, 0.0, 0.0, 0, 0, 0])


def test_zero_crossflow_values_and_gradients_finite():
    """At alpha = 0 (vertical descent) the field, its state Jacobian and its
    gradient with respect to the aero parameters are finite, and the Jacobian
    matches central finite differences (the field is C^1 there)."""
    system = pj.presets.white_wolf()
    h = 1e-7

    def f(yy):
        return pj.vector_field(0.0, yy, system)

    def g(c, yy):
        return jnp.sum(pj.vector_field(0.0, yy, system.replace(C_Na=c, C_Ta=-c))[:5] ** 2)

    @jax.jit
    def everything(yy):
        fd = jax.vmap(lambda e: (f(yy + e) - f(yy - e)) / (2 * h))(h * jnp.eye(12)[:5]).T
        fd_g = (g(0.552 + 1e-6, yy) - g(0.552 - 1e-6, yy)) / 2e-6
        return f(yy), jax.jacfwd(f)(yy), jax.jacrev(f)(yy), fd, jax.grad(g)(0.552, yy), fd_g

    for y in (_vertical_state(), jnp.array([0, 0, 1.0, 0, 0, 1, 0, 0, 0, 0, 0, 0])):
        alpha = pj._state.canopy_kinematics(y, system.r_c)[4]
        assert 0.0 <= float(alpha) < 1e-150  # zero cross-flow (cmag = sqrt(tiny))
        val, J, Jr, fd, dg, fd_g = (np.asarray(x) for x in everything(y))
        assert np.all(np.isfinite(val))
        assert np.all(np.isfinite(J)) and np.all(np.isfinite(Jr))
        np.testing.assert_allclose(J, Jr, atol=1e-13)
        np.testing.assert_allclose(J[:, :5], fd, atol=1e-6)
        assert np.isfinite(dg)
        assert float(dg) == pytest.approx(float(fd_g), rel=1e-6, abs=1e-12)
