"""The exact coning solution (Eqs. 33-38): exactness, simulation, gradients, roots."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import unchecked
from scipy.optimize import brentq

import parajax as pj
from parajax import _coning
from parajax._coning import coning, coning_state
from parajax._paper import coning as paper_coning
from parajax._paper import sand as paper_sand
from parajax._paper import verdict as V
from parajax._state import canopy_kinematics, quat_to_dcm, quat_to_euler


def random_systems(n, seed=0):
    rng = np.random.default_rng(seed)
    u = lambda lo, hi: rng.uniform(lo, hi, n)  # noqa: E731
    return pj.System(
        k=u(0.5, 5.0),
        i=u(0.3, 3.0),
        r_c=u(0.02, 0.5),
        r_ch=u(0.0, 0.2),
        C_T0=u(0.4, 1.2),
        aero=pj.PolynomialAero(np.radians(u(5.0, 35.0)), u(0.05, 1.0), u(-0.4, 0.0)),
    )


def member(system, j):
    return jax.tree_util.tree_map(lambda x: x[j] if eqx.is_array(x) else x, system)


def residual(system, sol, t, sense=1):
    """vector_field(state(t)) - d state/dt on the orbit, all 12 components."""
    y = coning_state(sol, t, sense=sense)
    dy = jax.jacfwd(lambda tt: coning_state(sol, tt, sense=sense))(t)
    return pj.vector_field(t, y, system) - dy


max_residual = jax.jit(lambda system, sol, t: jnp.max(jnp.abs(residual(system, sol, t))))


def gamma_dot_of(traj):
    """Azimuth rate of the symmetry axis about the vertical (Fig. 10)."""
    R = quat_to_dcm(traj.quat)
    e = R[..., :, 2]
    rate = jnp.stack([traj.q, -traj.p, jnp.zeros_like(traj.p)], -1)
    de = jnp.einsum("...ij,...j->...i", R, rate)
    return (e[..., 0] * de[..., 1] - e[..., 1] * de[..., 0]) / (e[..., 0] ** 2 + e[..., 1] ** 2)


# ---------------------------------------------------------------------------
# 1. exactness
# ---------------------------------------------------------------------------


@jax.jit
def _all_residuals(systems, sol, ts):
    """(member, time, sense, 12) residuals and (member, time) beta and alpha."""

    def one(s, so):
        r = jax.vmap(lambda t: jnp.stack([residual(s, so, t, 1), residual(s, so, t, -1)]))(ts)
        ys = coning_state(so, ts)
        beta = jnp.arccos(jnp.clip(quat_to_dcm(ys[:, 5:9])[:, 2, 2], -1.0, 1.0))
        alpha = canopy_kinematics(ys, so.r_c)[4]
        return r, beta, alpha

    return jax.vmap(one)(systems, sol)


def test_orbit_satisfies_eqs5_for_random_systems():
    systems = random_systems(64)
    sol = coning(systems)
    valid = np.asarray(sol.valid)
    assert valid.sum() >= 50
    ts = jnp.linspace(0.0, 40.0, 9)
    r, beta, alpha = (np.asarray(x)[valid] for x in _all_residuals(systems, sol, ts))
    worst = np.abs(r).max()
    assert worst <= 1e-10, worst
    # beta (from the attitude) and alpha (Eq. 8) stay equal to the solution's
    b = np.asarray(sol.beta)[valid][:, None]
    np.testing.assert_allclose(beta, np.broadcast_to(b, beta.shape), atol=1e-12)
    np.testing.assert_allclose(alpha, np.broadcast_to(b, alpha.shape), atol=1e-12)


def test_invalid_members_are_nan_and_valid_ones_finite():
    sol = coning(random_systems(64))
    v = np.asarray(sol.valid)
    for name in ("beta", "Vc", "gamma_dot", "omega", "sigma", "u0", "p0"):
        x = np.asarray(getattr(sol, name))
        assert np.all(np.isfinite(x[v])), name
        assert np.all(np.isnan(x[~v])), name
    assert np.all(np.asarray(sol.index)[~v] == -1)


def test_state_obeys_eq33():
    system = pj.presets.white_wolf()
    sol = coning(system)
    t = jnp.linspace(0.0, 30.0, 13)
    y = coning_state(sol, t, gamma0=0.4)
    psi, theta, phi = quat_to_euler(y[:, 5:9])
    beta = float(sol.beta)
    np.testing.assert_allclose(np.cos(theta) * np.cos(phi), math.cos(beta), atol=1e-13)
    gamma = 0.4 + float(sol.gamma_dot) * t
    cosg = (np.cos(phi) * np.sin(theta) * np.cos(psi) + np.sin(phi) * np.sin(psi)) / math.sin(beta)
    np.testing.assert_allclose(cosg, np.cos(gamma), atol=1e-12)
    # Eq. 34 amplitudes and Eq. 38
    np.testing.assert_allclose(np.hypot(y[:, 0], y[:, 1]), float(sol.u0), rtol=1e-13)
    np.testing.assert_allclose(np.hypot(y[:, 3], y[:, 4]), float(sol.p0), rtol=1e-13)
    np.testing.assert_allclose(float(sol.omega), float(sol.gamma_dot) * math.cos(beta), rtol=1e-14)
    tan_sigma = float(sol.gamma_dot) / ((1 + float(system.r_c)) * float(sol.Vc))
    np.testing.assert_allclose(math.tan(float(sol.sigma)), tan_sigma, rtol=1e-13)


def scipy_coning(C_Na, alpha0_deg, k=1.0, i=1.0, r_c=0.1, r_ch=0.1, C_T0=0.7, C_Ta=-0.1):
    """Independent NumPy/SciPy solution of Eqs. 35-37 (explicit tan/cot form)."""
    a0 = math.radians(alpha0_deg)
    D = i * (1 + r_c) ** 2 - k * r_ch
    b = (i * (1 + r_c) ** 2 + k) / D
    a = b - 1.0

    def CN(x):
        return a0 * C_Na * (x / a0) * (x / a0 - 1)

    def CT(x):
        return C_T0 + 0.5 * C_Ta * a0 * ((x / a0) ** 2 - 1)

    def f(x):
        return CT(x) / CN(x) - a * math.tan(x) - b / math.tan(x)

    beta = brentq(f, a0 + 1e-9, math.pi / 2 - 1e-9, xtol=1e-15)
    Vc = math.sqrt(C_T0 * math.sin(beta) / (b * CN(beta)))
    gd2 = (1 + r_c) / (2 * k) * (CT(beta) * Vc**2 - C_T0 * math.cos(beta))
    return a, b, beta, Vc, math.sqrt(gd2) / math.sin(beta)


def test_eq35_eq36_eq37_against_scipy_reference():
    for C_Na, alpha0 in ((0.552, 25.0), (0.152, 25.0), (0.3, 12.0), (0.9, 33.0)):
        sol = coning(pj.presets.white_wolf(C_Na=C_Na, alpha0_deg=alpha0))
        a, b, beta, Vc, gd = scipy_coning(C_Na, alpha0)
        np.testing.assert_allclose(float(sol.beta), beta, rtol=1e-12)
        np.testing.assert_allclose(float(sol.Vc), Vc, rtol=1e-12)
        np.testing.assert_allclose(float(sol.gamma_dot), gd, rtol=1e-12)
        np.testing.assert_allclose([float(sol.a), float(sol.b)], [a, b], rtol=1e-14)


def test_printed_coefficients_equal_derived_only_when_k_equals_i():
    s = pj.presets.white_wolf()
    np.testing.assert_allclose(paper_coning.printed_coefficients(s), _coning.coning_coefficients(s))
    s2 = s.replace(k=3.0, i=0.7)
    a, b = _coning.coning_coefficients(s2)
    pa, pb = paper_coning.printed_coefficients(s2)
    assert abs(float(pa) - float(a)) > 0.1 and abs(float(pb) - float(b)) > 0.1
    # only the derived pair gives an exact orbit
    sol = coning(s2)
    assert bool(sol.valid)
    assert float(max_residual(s2, sol, 1.3)) < 1e-12


# ---------------------------------------------------------------------------
# 2-3. simulation
# ---------------------------------------------------------------------------


# A system from the benchmark's random draw whose coning orbit is linearly
# unstable (coning_stability: max real part +0.0138): k, i, r_c, r_ch, C_T0,
# alpha0 (deg), C_Na, C_Ta.
UNSTABLE_CONE = (3.05882927, 1.27741985, 0.28941025, 0.1533983, 0.93386633, 33.65047085,
                 0.06509302, -0.02625451)  # fmt: skip


@pytest.fixture(scope="module")
def runs():
    """One batched simulation (one compile) for the orbit, lateral and stability checks.

    Members (t* = 500, rtol = atol = 1e-10):
        0, 1: Eq. 31 systems with C_Na = 0.552 and 0.152, started on their orbits;
        2, 3: the same, from the paper's 40 deg and 1 deg lateral disturbances (Figs. 8-9);
        4, 5: the same, started on the orbit with w disturbed by 1e-3;
        6: UNSTABLE_CONE, started on its orbit with w disturbed by 1e-6.
    """
    ww = (1.0, 1.0, 0.1, 0.1, 0.7, 25.0, None, -0.1)
    rows = [ww[:6] + (c,) + ww[7:] for c in (0.552, 0.152) * 3] + [UNSTABLE_CONE]
    k, i, r_c, r_ch, C_T0, a0, C_Na, C_Ta = (jnp.array(col) for col in zip(*rows))
    systems = pj.System(k, i, r_c, r_ch, C_T0, pj.PolynomialAero(jnp.radians(a0), C_Na, C_Ta))
    sol = coning(systems)
    lateral = pj.disturb(systems, 0.0, jnp.radians(jnp.array([0.0, 0.0, 40.0, 1.0, 0, 0, 0])))
    kick = jnp.zeros((7, 12)).at[4:6, 2].set(1e-3).at[6, 2].set(1e-6)
    orbit = coning_state(sol, 0.0)
    y0 = jnp.concatenate([orbit[:2], lateral[2:4], orbit[4:] + kick[4:]])
    ts = jnp.linspace(0.0, 500.0, 501)
    traj = pj.simulate(systems, y0, 500.0, ts=ts, rtol=1e-10, atol=1e-10)
    return systems, sol, traj


def test_simulation_stays_on_orbit(runs):
    _, sol, traj = runs
    assert np.all(np.asarray(traj.result)[:6] == 0)
    beta = np.asarray(sol.beta)[:2, None]
    gd = np.asarray(sol.gamma_dot)[:2, None]
    dbeta = np.abs(np.asarray(traj.coning_angle)[:2] - beta)
    dgd = np.abs(np.asarray(gamma_dot_of(traj))[:2] - gd)
    assert dbeta.max() < 1e-6, dbeta.max()
    assert dgd.max() < 1e-6, dgd.max()
    # the whole state follows Eq. 34 (not just beta and gamma-dot)
    ref = jax.vmap(lambda t: coning_state(sol, t))(traj.ts)  # (n, 4, 12)
    np.testing.assert_allclose(
        np.asarray(traj.state)[:2, :, :5], np.moveaxis(np.asarray(ref), 0, 1)[:2, :, :5], atol=1e-6
    )


def test_lateral_disturbances_converge_to_algebraic_solution(runs):
    """Paper: basic system 40 deg lateral (Fig. 8), unstable 1 deg lateral (Fig. 9)."""
    _, sol, traj = runs
    s = pj.classify(traj[2:4])
    assert np.all(np.asarray(s.motion) == int(pj.Motion.coning))
    dbeta = np.degrees(np.abs(np.asarray(s.coning_angle) - np.asarray(sol.beta)[2:4]))
    dgd = np.abs(np.abs(np.asarray(s.coning_rate)) - np.asarray(sol.gamma_dot)[2:4])
    assert np.all(dbeta < 0.05), dbeta
    assert np.all(dgd < 1e-3), dgd


def test_stability_eigenvalues_match_simulation(runs):
    systems, sol, traj = runs
    st = _coning.coning_stability(systems, sol)
    max_real = np.asarray(st.max_real)
    # the paper's two coning orbits are stable ("a stable rotation")
    assert np.all(np.asarray(st.stable)[:6]) and not bool(st.stable[6])
    np.testing.assert_allclose(max_real[:2], [-0.1597794, -0.1128687], rtol=1e-6)
    err = np.abs(np.asarray(traj.coning_angle) - np.asarray(sol.beta)[:, None])
    t = np.asarray(traj.ts)

    def envelope(j, t0, t1):
        return err[j, (t >= t0) & (t < t1)].max()

    # a 1e-3 disturbance decays at the slowest eigenvalue's rate
    for j in (4, 5):
        rate = math.log(envelope(j, 100, 120) / envelope(j, 20, 40)) / 80.0
        assert abs(rate - max_real[j]) < 0.15 * abs(max_real[j]), (j, rate, max_real[j])
    # and a 1e-6 disturbance of the unstable orbit grows
    assert max_real[6] > 0
    assert envelope(6, 480, 500) > 100 * envelope(6, 20, 40)
    rate6 = math.log(envelope(6, 400, 420) / envelope(6, 200, 220)) / 200.0
    assert abs(rate6 - max_real[6]) < 0.3 * max_real[6], (rate6, max_real[6])


def test_stability_batch_equals_single():
    systems = random_systems(8, seed=5)
    sol = coning(systems)
    st = _coning.coning_stability(systems, sol)
    one = _coning.coning_stability(member(systems, 1), member(sol, 1))
    np.testing.assert_allclose(np.asarray(st.eigenvalues)[1], one.eigenvalues, rtol=1e-10)
    v = np.asarray(sol.valid)
    assert np.all(np.isnan(np.asarray(st.max_real)[~v]))
    with unchecked(), pytest.raises(ValueError, match="ConingSolution"):
        _coning.coning_stability(systems, "x")


# ---------------------------------------------------------------------------
# 5. gradients by implicit differentiation
# ---------------------------------------------------------------------------

BASE = dict(k=1.3, i=0.9, r_c=0.12, r_ch=0.08, C_T0=0.75, alpha0=0.4, C_Na=0.4, C_Ta=-0.15)


def _from(params):
    return pj.System(
        params["k"],
        params["i"],
        params["r_c"],
        params["r_ch"],
        params["C_T0"],
        pj.PolynomialAero(params["alpha0"], params["C_Na"], params["C_Ta"]),
    )


@pytest.mark.parametrize("out", ["beta", "Vc", "gamma_dot"])
def test_gradients_match_central_differences(out):
    params = {k: jnp.asarray(v) for k, v in BASE.items()}

    def f(p):
        return getattr(coning(_from(p)), out)

    grads = jax.jit(jax.grad(f))(params)
    for name in BASE:
        h = 1e-5 * max(abs(BASE[name]), 1.0)
        up = dict(params, **{name: params[name] + h})
        dn = dict(params, **{name: params[name] - h})
        fd = (float(f(up)) - float(f(dn))) / (2 * h)
        g = float(grads[name])
        assert abs(g - fd) <= 1e-6 * abs(fd) + 1e-12, (name, g, fd)


def test_gradient_is_implicit_not_unrolled():
    """The derivative is the implicit-function-theorem one: -g_theta/g_beta."""
    system = pj.presets.white_wolf()
    beta = coning(system).beta

    def g(b, C_Na):
        return _coning._residual(b, system.replace(C_Na=C_Na))

    expected = -jax.grad(g, 1)(beta, 0.552) / jax.grad(g, 0)(beta, 0.552)
    got = jax.grad(lambda c: coning(system.replace(C_Na=c)).beta)(0.552)
    np.testing.assert_allclose(got, expected, rtol=1e-12)

    # the derivative pass contains no copy of the bisection loop
    def loops(fn):
        text = str(jax.make_jaxpr(fn)(0.552))
        return text.count("while[") + text.count("scan[")

    forward = loops(lambda c: coning(system.replace(C_Na=c)).beta)
    assert forward >= 1
    assert loops(jax.grad(lambda c: coning(system.replace(C_Na=c)).beta)) == forward


# ---------------------------------------------------------------------------
# roots: several, none, tabulated curves
# ---------------------------------------------------------------------------


class ThreeRootAero(pj.AbstractAero):
    """C_N built so that Eq. 35 has its roots exactly at r1 < r2 < r3."""

    alpha0: jax.Array
    a: jax.Array
    b: jax.Array
    C_T0: jax.Array
    r1: jax.Array
    r2: jax.Array
    r3: jax.Array
    alpha_range: tuple = eqx.field(static=True)
    kappa: float = eqx.field(static=True)

    def C_N(self, alpha):
        h = (
            self.kappa
            * (self.r1 - alpha)
            * (self.r2 - alpha)
            * (self.r3 - alpha)
            / (alpha - self.alpha0)
        )
        return self.C_T0 / (self.a * jnp.tan(alpha) + self.b / jnp.tan(alpha) + h)

    def delta_C_T(self, alpha):
        return jnp.zeros_like(alpha)

    @property
    def C_Na(self):
        return jax.grad(self.C_N)(self.alpha0 + 1e-6)

    @property
    def C_Ta(self):
        return jnp.zeros(())


def test_all_roots_found_and_lowest_returned():
    base = pj.presets.white_wolf()
    a, b = _coning.coning_coefficients(base)
    r = jnp.radians(jnp.array([35.0, 50.0, 62.0]))
    aero = ThreeRootAero(
        alpha0=jnp.radians(20.0),
        a=a,
        b=b,
        C_T0=jnp.asarray(0.7),
        r1=r[0],
        r2=r[1],
        r3=r[2],
        alpha_range=(0.0, math.radians(80.0)),
        kappa=0.02,
    )
    system = pj.System(1.0, 1.0, 0.1, 0.1, 0.7, aero)
    sol = coning(system)
    assert int(sol.n_roots) == 3
    np.testing.assert_allclose(np.asarray(sol.roots)[:3], r, atol=1e-12)
    assert np.asarray(sol.root_mask).tolist() == [True, True, True, False]
    assert np.isnan(np.asarray(sol.roots)[3])
    assert np.all(np.asarray(sol.root_physical)[:3])
    assert int(sol.index) == 0 and float(sol.beta) == float(sol.roots[0])
    # each root is an exact orbit
    for j in range(3):
        sj = _rebuild(system, sol.roots[j])
        assert float(max_residual(system, sj, 0.7)) < 1e-10
    # fewer slots than roots: the count is still reported
    sol2 = coning(system, max_roots=2)
    assert int(sol2.n_roots) == 3 and np.asarray(sol2.root_mask).all()


def _rebuild(system, beta):
    """A ConingSolution at a given root (Eqs. 36-38), for the multi-root check."""
    a, b = _coning.coning_coefficients(system)
    CN = system.aero.C_N(beta)
    CT = system.C_T0 + system.aero.delta_C_T(beta)
    Vc = jnp.sqrt(system.C_T0 * jnp.sin(beta) / (b * CN))
    gd = jnp.sqrt((1 + system.r_c) / (2 * system.k) * (CT * Vc**2 - system.C_T0 * jnp.cos(beta)))
    gd = gd / jnp.sin(beta)
    s = 1 / (1 + system.r_c)
    one = coning(system)
    return eqx.tree_at(
        lambda x: (x.beta, x.Vc, x.gamma_dot, x.omega, x.sigma, x.u0, x.p0),
        one,
        (
            beta,
            Vc,
            gd,
            gd * jnp.cos(beta),
            jnp.arctan2(s * gd, Vc),
            jnp.sin(beta) * jnp.hypot(Vc, s * gd),
            gd * jnp.sin(beta),
        ),
    )


def test_linear_aero():
    system = pj.System(1.0, 1.0, 0.1, 0.1, 0.7, pj.LinearAero(math.radians(25), 0.552, -0.1))
    sol = coning(system)
    assert bool(sol.valid) and int(sol.n_roots) == 1
    assert math.radians(25) < float(sol.beta) < math.pi / 2
    assert float(max_residual(system, sol, 0.9)) < 1e-12


def test_no_root_is_flagged_not_nan_silently():
    # i (1 + r_c)^2 < k r_ch: b < 0, Eq. 35 has no root with C_N > 0
    bad = pj.presets.white_wolf().replace(k=5.0, i=0.5, r_ch=0.2)
    good = pj.presets.white_wolf()
    both = jax.tree_util.tree_map(lambda x, y: jnp.stack([x, y]), bad, good)
    sol = coning(both)
    assert np.asarray(sol.valid).tolist() == [False, True]
    assert np.isnan(float(sol.beta[0])) and int(sol.index[0]) == -1
    np.testing.assert_allclose(float(sol.beta[1]), float(coning(good).beta), rtol=0, atol=0)


def test_tabulated_aero():
    poly = pj.presets.white_wolf()
    al = np.radians(np.arange(0.0, 91.0, 1.0))
    CN = np.asarray(poly.aero.C_N(jnp.asarray(al)))
    CT = 0.7 + np.asarray(poly.aero.delta_C_T(jnp.asarray(al)))

    def f(cn):
        system = pj.System(1.0, 1.0, 0.1, 0.1, 0.7, pj.TabulatedAero(al, cn, CT))
        sol = coning(system)
        return sol.beta, (sol.valid, jnp.max(jnp.abs(residual(system, sol, 2.0))))

    vg = jax.jit(jax.value_and_grad(f, has_aux=True))
    (beta, (valid, res)), g = vg(jnp.asarray(CN))
    assert bool(valid)
    # the spline through a quadratic is (away from the ends) the quadratic
    assert abs(float(beta) - float(coning(poly).beta)) < 1e-8
    # exact orbit of the tabulated model itself
    assert float(res) < 1e-12
    # differentiable with respect to the table values
    j, h = 40, 1e-6
    e = h * (np.arange(al.size) == j)
    fd = (float(vg(CN + e)[0][0]) - float(vg(CN - e)[0][0])) / (2 * h)
    np.testing.assert_allclose(float(g[j]), fd, rtol=1e-5)


# ---------------------------------------------------------------------------
# batching, jit, errors
# ---------------------------------------------------------------------------


def test_vmap_equals_loop_and_jit():
    systems = random_systems(4, seed=3)
    grid = jax.tree_util.tree_map(lambda x: x.reshape(2, 2), systems)
    batch = coning(grid)
    assert batch.beta.shape == (2, 2) and batch.roots.shape == (2, 2, 4)
    jitted = jax.jit(coning)(systems)
    for j in range(4):
        one = coning(member(systems, j))
        for name in ("beta", "Vc", "gamma_dot", "sigma", "a", "b"):
            np.testing.assert_array_equal(
                np.asarray(getattr(batch, name)).ravel()[j], getattr(one, name)
            )
            np.testing.assert_allclose(
                np.asarray(getattr(jitted, name))[j], getattr(one, name), rtol=1e-15
            )


def test_errors():
    system = pj.presets.white_wolf()
    with pytest.raises(ValueError, match="n_grid"):
        coning(system, n_grid=3)
    with pytest.raises(ValueError, match="max_roots"):
        coning(system, max_roots=0)
    with unchecked(), pytest.raises(ValueError, match="System"):
        coning("white-wolf")
    with pytest.raises(ValueError, match="sense"):
        coning_state(coning(system), sense=0)
    with pytest.raises(ValueError, match="altitude_ft"):
        pj.presets.sand(100000)
    with pytest.raises(ValueError, match="altitude"):
        paper_sand.standard_atmosphere_density(-5.0)


# ---------------------------------------------------------------------------
# reproduction helpers
# ---------------------------------------------------------------------------


def test_standard_atmosphere_against_1976_tables():
    # U.S. Standard Atmosphere 1976 tabulated densities (kg/m^3)
    # at geometric altitude
    table = (
        (0.0, 1.2250),
        (11000.0, 0.36480),
        (20000.0, 0.088910),
        (30000.0, 0.018410),
        (40000.0, 3.9957e-3),
        (50000.0, 1.0269e-3),
        (60000.0, 3.0968e-4),
        (70000.0, 8.2829e-5),
    )
    for z, rho in table:
        np.testing.assert_allclose(paper_sand.standard_atmosphere_density(z), rho, rtol=2e-3)


def test_sand_presets_and_table2():
    for alt in (180600, 143300, 121800):
        s = pj.presets.get(f"sand-{alt}")
        assert float(s.C_T0) == 0.8 and abs(float(s.alpha0) - math.radians(19)) < 1e-15
        assert float(s.aero.C_Ta) == pj.presets.SAND_C_TA
    rows = paper_sand.sand_table2()
    assert [r["altitude_ft"] for r in rows] == [180600, 143300, 121800]
    for r in rows:
        assert r["valid"]
        # one physical system: the line length from Eq. 6 is the same within 10 %
        assert 45.0 < r["L_ft"] < 56.0
        np.testing.assert_allclose(r["rps"], r["gamma_dot"] * r["V0_over_L"] / (2 * math.pi))
    # C_Ta is a visible, working knob
    assert paper_sand.sand_table2(C_Ta=-0.4)[0]["beta_deg"] != rows[0]["beta_deg"]


def test_paper_comparison_rows():
    rows = paper_coning.paper_comparison()
    names = [r["name"] for r in rows]
    assert "coning angle β, C_Nα = 0.552" in names and len(rows) == 7
    assert len(set(names)) == len(names)  # a and b listed once
    for r in rows:
        assert r["verdict"] in (V.REPRODUCED, V.CLOSE)  # every printed Eq. 31 number within 1 %
        assert r["rel_diff"] < 0.01 and r["unit"]
    by = {r["name"]: r["verdict"] for r in rows}
    assert by["coning angle β, C_Nα = 0.552"] == V.REPRODUCED
    assert by["coning rate γ̇, C_Nα = 0.552"] == V.CLOSE


def test_sand_table2_printed_coefficient_columns():
    """The printed a/b at the paper's beta (no curve needed) are closer to
    the paper's gamma-dot than the derived ones; the printed a, b with the
    presets' curves give a root of Eq. 35 (checked here)."""
    for r in paper_sand.sand_table2():
        paper = r["paper_gamma_dot"]
        assert abs(r["gamma_dot_at_paper_beta_printed"] - paper) < 0.1 * paper
        assert abs(r["gamma_dot_at_paper_beta_derived"] - paper) > 0.25 * paper
        s = pj.presets.sand(r["altitude_ft"])
        b = math.radians(r["beta_printed_deg"])
        ratio = float((s.C_T0 + s.aero.delta_C_T(b)) / s.aero.C_N(b))
        rhs = r["a_printed"] * math.tan(b) + r["b_printed"] / math.tan(b)
        assert ratio == pytest.approx(rhs, rel=1e-9)
        np.testing.assert_allclose(
            r["rps_at_paper_beta_printed"],
            r["gamma_dot_at_paper_beta_printed"] * r["V0_over_L"] / (2 * math.pi),
        )


def test_fig11_png(tmp_path):
    path = paper_coning.plot_fig11(str(tmp_path / "fig11.png"))
    with open(path, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------
# gradients where no coning solution exists
# ---------------------------------------------------------------------------

_FIELDS = ("beta", "Vc", "gamma_dot", "omega", "sigma", "u0", "p0")


def _no_solution_systems():
    ww = pj.presets.white_wolf()
    D0 = float(ww.i * (1 + ww.r_c) ** 2 / ww.r_ch)  # i (1 + r_c)^2 = k r_ch: b = inf
    return {
        "b_infinite": ww.replace(k=D0),
        "C_Na_tiny": ww.replace(C_Na=1e-300),  # Vc*^2 overflows
        "b_negative": ww.replace(k=5.0, i=0.5, r_ch=0.2),
    }


@pytest.mark.parametrize("case", ["b_infinite", "C_Na_tiny", "b_negative"])
def test_gradients_are_zero_where_no_solution(case):
    system = _no_solution_systems()[case]
    assert not bool(coning(system).valid)
    for name in _FIELDS:
        g = jax.grad(lambda s, name=name: getattr(coning(s), name))(system)
        leaves = np.array([float(x) for x in jax.tree_util.tree_leaves(g)])
        assert np.all(leaves == 0.0), (name, leaves)


def test_gradient_of_a_batch_with_an_invalid_member_matches_finite_differences():
    """d gamma_dot / d(k, C_Na) of a batch whose middle member has no
    solution: the invalid member contributes zero and does not spoil the
    others, which match central differences."""
    ww = pj.presets.white_wolf()
    D0 = float(ww.i * (1 + ww.r_c) ** 2 / ww.r_ch)
    k = jnp.array([float(ww.k), D0, 1.7])
    C_Na = jnp.array([0.552, 0.552, 0.8])

    def f(k, C_Na):
        sol = coning(ww.replace(k=k, C_Na=C_Na))
        return jnp.where(sol.valid, sol.gamma_dot, 0.0)

    assert np.asarray(coning(ww.replace(k=k, C_Na=C_Na)).valid).tolist() == [True, False, True]
    jk, jc = jax.jacrev(f, argnums=(0, 1))(k, C_Na)
    jk, jc = np.diag(np.asarray(jk)), np.diag(np.asarray(jc))
    assert np.all(np.isfinite(jk)) and np.all(np.isfinite(jc))
    assert jk[1] == 0.0 and jc[1] == 0.0
    h = 1e-6
    for j in (0, 2):
        e = h * (np.arange(3) == j)
        fd_k = (float(f(k + e, C_Na)[j]) - float(f(k - e, C_Na)[j])) / (2 * h)
        fd_c = (float(f(k, C_Na + e)[j]) - float(f(k, C_Na - e)[j])) / (2 * h)
        np.testing.assert_allclose(jk[j], fd_k, rtol=1e-6)
        np.testing.assert_allclose(jc[j], fd_c, rtol=1e-6)
