"""Glide-point linear stability: closed forms against the autodiff Jacobian."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import parajax as pj
from parajax import _linear as L
from parajax._paper import stability as paper_stability
from parajax._paper import verdict as V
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
            np.radians(rng.uniform(5.0, 40.0, n)),
            rng.uniform(0.05, 1.0, n),
            rng.uniform(-0.4, 0.2, n),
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
    s = _random_systems(64, 1)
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
    s = _random_systems(64, 3)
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
    _, _, printed = paper_stability.printed_quartic(s)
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
    single = [float(pj.cna_min(jax.tree_util.tree_map(lambda x, j=j: x[j], s))) for j in range(10)]
    np.testing.assert_allclose(batched, single, rtol=1e-14)
    vm = jax.vmap(pj.cna_min)(s)
    np.testing.assert_allclose(vm, batched, rtol=1e-14)


# ---------------------------------------------------------------------------
# Three sources: closed form, Jacobian, simulated 1 deg pitch response (Must show 1)
# ---------------------------------------------------------------------------


def _fit_dominant(ts, theta, t_start):
    """Least-squares fit of A e^(g t) cos(w t + c) + B e^(-r t) to theta(t >= t_start).

    Returns (growth rate g, angular frequency w). Start values are generic
    (no linear-theory input)."""
    from scipy.optimize import least_squares

    m = ts >= t_start
    t, y = ts[m] - t_start, theta[m] / np.max(np.abs(theta[m]))

    def res(p):
        return p[0] * np.exp(p[1] * t) * np.cos(p[2] * t + p[3]) + p[4] * np.exp(-p[5] * t) - y

    with np.errstate(over="ignore"):  # trial steps may overflow exp; rejected by the solver
        fit = least_squares(
            res, [1.0, 0.0, 0.4, 0.0, 0.0, 0.3], x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15
        )
    return fit.x[1], abs(fit.x[2])


def test_three_sources_agree_basic_system():
    """Quartic roots == Jacobian eigenvalues == fit of a simulated pitch response.

    C_Na = 0.552 (stable) and 0.152 (unstable), 1 deg pitch each. The unstable
    1 deg response grows out of the linear range within two periods
    (theta ~ 3 deg by t* = 25), so it is also run at 0.01 deg, where the fit
    is tight; the 1 deg fit gets a tolerance that reflects its nonlinearity.
    """
    stable, unstable = white_wolf(0.552), white_wolf(0.152)
    both = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b, b]), stable, unstable)
    y0 = pj.disturb(both, jnp.radians(jnp.array([1.0, 1.0, 0.01])))
    ts = np.linspace(0.0, 120.0, 1201)
    traj = pj.simulate(both, y0, 120.0, ts=ts)
    theta = np.asarray(traj.theta)
    assert np.all(np.asarray(traj.result)[[0, 2]] == 0)
    # (member, fit window) -> (rtol growth, rtol period)
    cases = [
        (0, stable, (15.0, 120.0), 2e-3, 5e-4),
        (1, unstable, (8.0, 25.0), 5e-2, 3e-2),
        (2, unstable, (10.0, 60.0), 1e-3, 1e-3),
    ]
    for j, s, (a, b), tol_g, tol_T in cases:
        quartic = np.asarray(L.quartic_roots(s))
        lin = pj.linearize(s)
        np.testing.assert_allclose(np.asarray(lin.longitudinal_eigenvalues), quartic, atol=1e-12)
        m = ts <= b
        g, w = _fit_dominant(ts[m], theta[j][m], a)
        lam = quartic[0]  # least-damped root, +imaginary member of the pair
        assert g == pytest.approx(lam.real, rel=tol_g)
        assert 2 * np.pi / w == pytest.approx(float(lin.dominant_period), rel=tol_T)
        assert float(lin.dominant_damping) == pytest.approx(-lam.real, rel=1e-12)


# ---------------------------------------------------------------------------
# Sensitivities (Must show 4)
# ---------------------------------------------------------------------------


def _central_fd(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("C_Ta", [-0.1, -0.4])
def test_grad_through_system_matches_fd(C_Ta):
    s = white_wolf(0.552, C_Ta=C_Ta)
    g = L.sensitivities(s)
    base = dict(k=1.0, i=1.0, r_c=0.1, r_ch=0.1, C_T0=0.7, alpha0=math.radians(25.0), C_Ta=C_Ta)
    for name, val in base.items():

        def f(x, name=name):
            return float(pj.cna_min(s.replace(**{name: x})))

        fd = _central_fd(f, val, 1e-5 * max(abs(val), 1.0))
        assert float(g[name]) == pytest.approx(fd, rel=1e-6), name
    # and jax.grad of cna_min on the System pytree itself
    gs = jax.grad(pj.cna_min)(s)
    assert float(gs.k) == pytest.approx(float(g["k"]), rel=1e-12)
    assert float(gs.aero.alpha0) == pytest.approx(float(g["alpha0"]), rel=1e-12)
    assert float(gs.aero.C_Na) == 0.0


def test_grad_through_from_practical_matches_fd():
    aero = pj.PolynomialAero(math.radians(25.0), 0.3, -0.4)
    x0 = dict(froude=1.0, slenderness=1.0, mass_ratio=0.3, C_T0=0.7, porosity=0.1)

    def crit(froude, slenderness, mass_ratio, C_T0, porosity):
        B_m, B_i = pj.apparent_mass(porosity)
        s = pj.System.from_practical(froude, slenderness, mass_ratio, C_T0, B_m, B_i, aero)
        return pj.cna_min(s)

    names = list(x0)
    grads = jax.grad(crit, argnums=tuple(range(5)))(*x0.values())
    for j, name in enumerate(names):

        def f(x, name=name):
            return float(crit(**{**x0, name: x}))

        fd = _central_fd(f, x0[name], 1e-5 * max(abs(x0[name]), 0.1))
        assert float(grads[j]) == pytest.approx(fd, rel=1e-6), name
    # line length: froude ~ 1/L and slenderness ~ 1/L, d/dlogL = -(Fr d/dFr + s d/ds)
    assert float(grads[0]) < 0 < float(grads[1])  # Fig. 4 trends


def test_sensitivities_batched():
    s = _random_systems(6, 9)
    g = L.sensitivities(s)
    for j in range(6):
        sj = jax.tree_util.tree_map(lambda x, j=j: x[j], s)
        gj = L.sensitivities(sj)
        for name in L.SENSITIVITY_PARAMS:
            assert float(g[name][j]) == pytest.approx(float(gj[name]), rel=1e-12, abs=1e-15)


def test_paper_comparison_rows():
    rows = paper_stability.paper_comparison()
    assert len(rows) == 10
    for r in rows:
        assert r["verdict"] in V.VERDICTS and r["unit"]
        assert r["rel_diff"] == pytest.approx(
            abs(r["parajax"] - r["paper_value"]) / r["paper_value"]
        )
        assert r["paper_value"] == float(r["paper"])
    by = {r["name"]: r["verdict"] for r in rows}
    # 0.35295 does not round to the printed 0.352, but is within 1 %
    assert by["minimum normal-force slope C_Nα(min), basic system, Eq. 24"] == V.CLOSE
    assert by["minimum normal-force slope C_Nα(min), basic system, Eq. 29"] == V.REPRODUCED
    assert by["damping rate of the pitching mode, cubic Eq. 28 (C_Nα = 0.552)"] == V.REPRODUCED
    assert by["damping rate of the pitching mode, quartic Eq. 18 (C_Nα = 0.552)"] == V.UNEXPLAINED


def test_tabulated_aero_same_as_polynomial():
    """A table sampled from Eq. 32 gives the same linear results as the polynomial."""
    a = np.radians(np.linspace(0.0, 90.0, 91))
    poly = pj.PolynomialAero(math.radians(25.0), 0.552, -0.1)
    tab = pj.TabulatedAero(a, np.asarray(poly.C_N(a)), 0.7 + np.asarray(poly.delta_C_T(a)))
    s_tab = pj.System(1.0, 1.0, 0.1, 0.1, 0.7, tab)
    s_poly = white_wolf(0.552)
    assert float(pj.cna_min(s_tab)) == pytest.approx(float(pj.cna_min(s_poly)), rel=1e-9)
    np.testing.assert_allclose(
        np.asarray(pj.linearize(s_tab).longitudinal_eigenvalues),
        np.asarray(pj.quartic_roots(s_poly)),
        atol=1e-9,
    )
    g = pj.cna_min_sensitivities(s_tab)
    assert set(g) == {"k", "i", "r_c", "r_ch", "C_T0"}  # table: alpha0, C_Ta are not fields
    assert float(g["k"]) == pytest.approx(float(pj.cna_min_sensitivities(s_poly)["k"]), rel=1e-9)


def test_lateral_period_no_pendulum():
    s = white_wolf(0.552).replace(r_ch=0.0)
    assert math.isinf(float(pj.lateral_period(s)))
    assert float(pj.cna_min(s)) >= 0.0


def test_grad_through_from_physical_line_length():
    """d C_Na(min)/d L through System.from_physical (SI units) matches FD."""
    aero = pj.PolynomialAero(math.radians(20.0), 0.3, -0.2)

    def crit(L):
        s = pj.System.from_physical(
            canopy_mass=5.0, payload_mass=50.0, diameter=8.0, line_length=L, V0=7.0, aero=aero
        )
        return pj.cna_min(s)

    fd = (float(crit(10.0 + 1e-4)) - float(crit(10.0 - 1e-4))) / 2e-4
    assert float(jax.grad(crit)(10.0)) == pytest.approx(fd, rel=1e-6)


def test_linearize_is_differentiable():
    s = white_wolf(0.552)

    def damping(k):
        return pj.linearize(s.replace(k=k)).dominant_damping

    fd = (float(damping(1.0 + 1e-5)) - float(damping(1.0 - 1e-5))) / 2e-5
    assert float(jax.grad(damping)(1.0)) == pytest.approx(fd, rel=1e-6)
