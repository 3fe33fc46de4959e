"""Glide-point linear stability: closed forms against the autodiff Jacobian."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import parajax as pj
from parajax import _linear as L
from parajax.presets import white_wolf


def _random_systems(n, seed):
    """n random, physically plausible systems as one batched System."""
    rng = np.random.default_rng(seed)
    return pj.System(
        k=rng.uniform(0.3, 20.0, n),
        i=rng.uniform(0.1, 10.0, n),
        r_c=rng.uniform(0.0, 1.0, n),
        r_ch=rng.uniform(0.0, 0.5, n),
        C_T0=rng.uniform(0.3, 1.2, n),
        aero=pj.PolynomialAero(
            np.radians(rng.uniform(5.0, 40.0, n)), rng.uniform(0.05, 1.0, n), rng.uniform(-0.4, 0.2, n)
        ),
    )


# ---------------------------------------------------------------------------
# Closed forms == Jacobian
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("C_Na", [0.552, 0.152])
def test_quartic_equals_jacobian_basic(C_Na):
    s = white_wolf(C_Na)
    lin = pj.linearize(s)
    # The characteristic polynomial of the autodiff block is Eq. 18.
    charpoly = np.poly(np.asarray(lin.longitudinal))
    np.testing.assert_allclose(charpoly[0], 1.0)
    np.testing.assert_allclose(charpoly[1:], np.asarray(pj.quartic_coefficients(s)), rtol=1e-12)
    np.testing.assert_allclose(
        np.asarray(L.quartic_roots(s)), np.asarray(lin.longitudinal_eigenvalues), atol=1e-12
    )
    # Longitudinal and lateral motions decouple exactly (after Eq. 17).
    assert float(lin.coupling) < 1e-14


def test_quartic_equals_jacobian_random():
    s = _random_systems(64, 0)
    lin = pj.linearize(s)
    A = np.asarray(lin.longitudinal)
    C = np.asarray(pj.quartic_coefficients(s))
    for j in range(A.shape[0]):
        np.testing.assert_allclose(np.poly(A[j])[1:], C[j], rtol=1e-10, atol=1e-13)
    assert float(jnp.max(lin.coupling)) < 1e-13


def test_full_quaternion_jacobian_has_same_modes():
    s = white_wolf(0.552)
    lin = pj.linearize(s)
    full = np.sort_complex(np.linalg.eigvals(np.asarray(lin.jacobian_full)))
    red = np.sort_complex(
        np.concatenate(
            [np.asarray(lin.longitudinal_eigenvalues), np.asarray(lin.lateral_eigenvalues)]
        )
    )
    nonzero = full[np.abs(full) > 1e-12]
    np.testing.assert_allclose(np.sort_complex(nonzero), red[np.abs(red) > 1e-12], atol=1e-12)


def test_lateral_eq30():
    s = _random_systems(16, 1)
    lin = pj.linearize(s)
    lam = np.asarray(lin.lateral_eigenvalues)
    np.testing.assert_allclose(lam.real, 0.0, atol=1e-14)
    omega = np.sqrt(np.asarray(s.C_T0 * s.r_ch / (2 * s.i * (1 + s.r_c))))
    np.testing.assert_allclose(np.sort(np.abs(lam.imag), axis=-1)[:, -1], omega, rtol=1e-12)
    np.testing.assert_allclose(lin.lateral_period, L.lateral_period(s), rtol=1e-12)


def test_cubic_is_quartic_at_zero_alpha0_and_CTa():
    """Eq. 28: with C_Ta = 0 and alpha0 -> 0 the quartic = (lambda + C_T0/k) * cubic."""
    s = _random_systems(8, 2)
    s0 = s.replace(alpha0=jnp.full(8, 1e-9), C_Ta=jnp.zeros(8))
    quart = np.asarray(pj.quartic_coefficients(s0))
    cub = np.asarray(pj.cubic_coefficients(s))
    for j in range(8):
        prod = np.polymul([1.0, float(s.C_T0[j] / s.k[j])], np.concatenate([[1.0], cub[j]]))
        np.testing.assert_allclose(prod[1:], quart[j], rtol=1e-8, atol=1e-12)


def test_routh_margin_sign_is_stability():
    s = _random_systems(200, 3)
    lin = pj.linearize(s)
    H = np.asarray(pj.routh_margin(s))
    stable = np.asarray(lin.stable)
    far = np.abs(H) > 1e-10
    assert np.array_equal((H > 0)[far], stable[far])
    assert stable.any() and (~stable).any()


def test_k_constants_factor_eq22():
    s = _random_systems(32, 4)
    K1, K2, K3 = L.k_constants(s)
    a = s.aero.C_Na
    np.testing.assert_allclose(pj.routh_margin(s), a * (K1 * a**2 + K2 * a + K3), rtol=1e-10)
    assert bool(jnp.all(K1 > 0))  # proven in cna_min's docstring


# ---------------------------------------------------------------------------
# C_Na(min) against bisection on the Jacobian eigenvalues (Must show 2)
# ---------------------------------------------------------------------------


@jax.jit
def _max_re(system, C_Na):
    lin = pj.linearize(system.replace(C_Na=C_Na))
    return jnp.max(lin.longitudinal_eigenvalues.real, axis=-1)


def _bisect_boundary(system, lo=1e-7, hi=20.0, iters=60):
    n = system.batch_shape[0]
    lo = jnp.full(n, lo)
    hi = jnp.full(n, hi)
    stable_lo = _max_re(system, lo) < 0
    assert bool(jnp.all(_max_re(system, hi) < 0))
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        st = _max_re(system, mid) < 0
        hi = jnp.where(st, mid, hi)
        lo = jnp.where(st, lo, mid)
    return jnp.where(stable_lo, 0.0, 0.5 * (lo + hi))


def test_cna_min_matches_bisection():
    s = _random_systems(80, 5)
    ref = np.asarray(_bisect_boundary(s))
    got = np.asarray(pj.cna_min(s))
    assert (ref > 0).sum() >= 50  # at least 50 systems with a real boundary
    np.testing.assert_allclose(got, ref, atol=1e-6)


def test_cna_min_unusual_bounds():
    """C_Ta > 2 C_T0 cot(alpha0) makes C1, C3 < 0 for small C_Na: those bounds bind."""
    s = pj.System(1.0, 1.0, 0.1, 0.1, 0.3, pj.PolynomialAero(math.radians(40.0), 0.5, 1.5))
    E1, E2, *_ = L.e_constants(s)
    assert float(E2) < 0
    sb = jax.tree_util.tree_map(lambda x: jnp.atleast_1d(x), s)
    ref = float(_bisect_boundary(sb)[0])
    assert ref > 0
    np.testing.assert_allclose(float(pj.cna_min(s)), ref, atol=1e-6)


def test_cna_min_basic_and_printed_forms():
    s = white_wolf(0.552)
    assert float(pj.cna_min(s)) == pytest.approx(0.35295, abs=1e-5)
    assert float(pj.cna_min_conservative(s)) == pytest.approx(0.7 * 1.11 / 2.21, rel=1e-14)
    # The printed E3/K2 put the boundary far from the paper's own 0.352.
    _, _, printed = L._paper_quartic_printed(s)
    assert float(printed) > 0.5


def test_conservative_equals_cna_min_at_zero_CTa():
    s = _random_systems(100, 6).replace(C_Ta=jnp.zeros(100))
    np.testing.assert_allclose(pj.cna_min(s), pj.cna_min_conservative(s), rtol=1e-10, atol=1e-13)


def test_conservative_is_not_always_conservative():
    """Eq. 29 bounds Eq. 24 from above for the basic system and for most
    negative C_Ta, but not for all systems (docs/errata.md, erratum 4)."""
    base = white_wolf(0.552)
    assert float(pj.cna_min(base)) <= float(pj.cna_min_conservative(base)) + 0.002
    s = _random_systems(100, 7)
    s = s.replace(C_Ta=-jnp.abs(s.aero.C_Ta))
    excess = np.asarray(pj.cna_min(s) - pj.cna_min_conservative(s))
    assert (excess < 0).sum() > 50
    assert (excess > 1e-4).any()


def test_jit_vmap_consistent():
    s = _random_systems(10, 8)
    batched = np.asarray(jax.jit(pj.cna_min)(s))
    single = [
        float(pj.cna_min(jax.tree_util.tree_map(lambda x: x[j], s))) for j in range(10)
    ]
    np.testing.assert_allclose(batched, single, rtol=1e-14)
    vm = jax.vmap(pj.cna_min)(s)
    np.testing.assert_allclose(vm, batched, rtol=1e-14)
