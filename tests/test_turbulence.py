"""Dryden turbulence (docs/wind.md): the generated air has the Dryden spectrum
and, for `isotropic`, the correlations of isotropic turbulence; the same seed
gives the same air, and flights through it are converged and reproducible SDE
solves (their pathwise gradient is checked through the design objective,
tests/test_design_turbulence.py)."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import unchecked
from scipy.linalg import expm
from scipy.signal import welch

import parajax as pj

SIGMA, SCALE, DT = 0.1, 1.0, 0.05


def long_corr(r, scale):
    """Correlation of the longitudinal Dryden form over a separation r."""
    return np.exp(-r / scale)


def trans_corr(r, scale):
    """Correlation of the transverse Dryden form (MIL-F-8785C's, with the same
    scale): f + (r/2) f' of the longitudinal one, the isotropy relation."""
    return (1.0 - r / (2.0 * scale)) * np.exp(-r / scale)


def test_generated_turbulence_has_the_dryden_spectrum():
    """Welch estimate of the PSD of each component of `isotropic` air against
    the analytic Dryden PSD with that component's scale (transverse x1, y1,
    longitudinal z1, all with the one scale L), band by band over two decades
    of frequency (0.02 to 2 per unit t*, around the corner V/(2 pi L) =
    0.16), within 4 standard errors of the estimate."""
    T = 2048.0
    ts = np.arange(0.0, T, DT)
    turb = pj.DrydenTurbulence.isotropic(SIGMA, SCALE, seed=jnp.array([11, 12]))
    np.testing.assert_array_equal(turb.scale, [SCALE] * 3)
    W = np.asarray(pj.sample_turbulence(turb, T, ts=ts, dt=DT))  # (2, n, 3)
    f, P = welch(W, fs=1.0 / DT, nperseg=2048, axis=1)
    P = P.mean(axis=0)  # the two independent seeds
    n_seg = 2 * (2 * len(ts) // 2048 - 1)
    edges = np.geomspace(0.02, 2.0, 9)
    for j, form in enumerate(["transverse", "transverse", "longitudinal"]):
        # per unit frequency f: Phi_f(f) = 2 pi Phi_omega(2 pi f)
        L_j = float(turb.scale[j])
        exact = 2 * math.pi * np.asarray(pj.dryden_psd(2 * math.pi * f, SIGMA, L_j, 1.0, form))
        for a, b in zip(edges[:-1], edges[1:]):
            sel = (f >= a) & (f < b)
            ratio = P[sel, j] / exact[sel]
            # Welch with a Hann window and 50 % overlap: each bin's estimate
            # has a relative standard error of about 1/sqrt(n_seg / 1.9);
            # neighbouring bins are correlated, so count half of them.
            se = 1.0 / math.sqrt(n_seg / 1.9 * max(1, sel.sum() / 2))
            assert abs(ratio.mean() - 1.0) < 4 * se + 0.01, (form, a, b, ratio.mean(), se)


def test_the_same_seed_gives_the_same_air():
    turb = pj.DrydenTurbulence([0.1, 0.1, 0.2], [20.0, 20.0, 40.0], seed=jnp.array([3, 3, 4]))
    ts = np.linspace(0.0, 50.0, 201)
    W = np.asarray(pj.sample_turbulence(turb, 50.0, ts=ts))
    np.testing.assert_array_equal(W[0], W[1])
    assert np.max(np.abs(W[0] - W[2])) > 1e-2
    # the air a flight meets is the sampled air
    s = pj.presets.white_wolf()
    flight = pj.simulate_turbulence(s, pj.glide_state(s), 50.0, turb, ts=ts)
    np.testing.assert_allclose(flight.turbulence_wind, W, rtol=0, atol=1e-12)
    # stationary start: already turbulent at t0; calm start: zero wind at t0
    assert np.all(np.abs(W[:, 0]).sum(axis=-1) > 0)
    calm = pj.sample_turbulence(turb, 50.0, ts=ts, stationary=False)
    np.testing.assert_array_equal(np.asarray(calm)[:, 0], 0.0)


def test_isotropic_form_of_the_standards():
    """Equal intensities and equal scales (MIL-F-8785C above 2000 ft), and each
    component's variance is sigma^2 (the filter gains' normalisation)."""
    t = pj.DrydenTurbulence.isotropic(0.2, 40.0)
    np.testing.assert_allclose(t.intensity, [0.2, 0.2, 0.2])
    np.testing.assert_allclose(t.scale, [40.0, 40.0, 40.0])
    F, G, H = t.filters()
    n = F.shape[0]
    M = jnp.kron(jnp.eye(n), F) + jnp.kron(F, jnp.eye(n))
    Pxx = jnp.linalg.solve(M, -(G @ G.T).reshape(-1)).reshape(n, n)
    np.testing.assert_allclose(jnp.diag(H @ Pxx @ H.T), 0.04, rtol=1e-12)


def test_low_altitude_model_of_the_standard():
    """MIL-F-8785C's low-altitude model on the vertical path: x1 and y1 alike
    (transverse form, L_u = L_v, sigma_u = sigma_v), z1 with L_w and
    sigma_w; at 1000 ft, where the standard meets its medium-altitude model
    (equal intensities, L_u = L_v = L_w = 1000 ft), it is `isotropic`."""
    V0, L = 6.0, 9.0
    top = pj.DrydenTurbulence.low_altitude(304.8, 15.0, V0, L)
    np.testing.assert_allclose(top.intensity * V0, [1.5, 1.5, 1.5], rtol=1e-12)
    np.testing.assert_allclose(top.scale * L, [304.8, 304.8, 304.8], rtol=1e-12)
    iso = pj.DrydenTurbulence.isotropic(1.5 / V0, 304.8 / L)
    np.testing.assert_allclose(top.intensity, iso.intensity, rtol=1e-12)
    np.testing.assert_allclose(top.scale, iso.scale, rtol=1e-12)
    for h_ft in (10.0, 100.0, 500.0):
        low = pj.DrydenTurbulence.low_altitude(h_ft * 0.3048, 15.0, V0, L)
        c = 0.177 + 0.000823 * h_ft
        assert float(low.intensity[0]) == float(low.intensity[1])
        assert float(low.scale[0]) == float(low.scale[1])
        np.testing.assert_allclose(low.intensity * V0, [1.5 / c**0.4] * 2 + [1.5], rtol=1e-12)
        L_uv = h_ft / c**1.2 * 0.3048
        np.testing.assert_allclose(low.scale * L, [L_uv, L_uv, h_ft * 0.3048], rtol=1e-12)
        # near the ground the horizontal gusts are stronger and longer
        assert low.intensity[0] > low.intensity[2] and low.scale[0] > low.scale[2]
    with pytest.raises(ValueError, match=r"altitude must be in \[3.048, 304.8\] m"):
        pj.DrydenTurbulence.low_altitude(500.0, 15.0, V0, L)


def filter_correlations(turb, r):
    """Each component's correlation function at separations r, exactly from
    the shaping filters: cov(W(t + tau), W(t)) = H exp(F tau) P H^T with
    tau = r / V and P the stationary covariance (scipy's expm, independent
    of the library's solves)."""
    F, G, H = (np.asarray(a) for a in turb.filters())
    n = F.shape[0]
    M = np.kron(np.eye(n), F) + np.kron(F, np.eye(n))
    P = np.linalg.solve(M, -(G @ G.T).reshape(-1)).reshape(n, n)
    V = float(turb.airspeed)
    C = np.stack([np.diag(H @ expm(F * (x / V)) @ P @ H.T) for x in r])
    return C / np.diag(H @ P @ H.T)


@pytest.mark.parametrize(
    "make",
    [
        lambda: pj.DrydenTurbulence.isotropic(0.1, 4.0, airspeed=0.8),
        lambda: pj.DrydenTurbulence.low_altitude(30.48, 15.0, 6.0, 9.0),  # 100 ft
    ],
    ids=["isotropic", "low_altitude"],
)
def test_filters_have_the_dryden_correlations(make):
    """The filters' correlation functions are the Fourier pairs of the forms:
    exp(-r/L) along the path (z1) and (1 - r/(2L)) exp(-r/L) across it
    (x1, y1), each with its own component's scale."""
    turb = make()
    Ls = np.asarray(turb.scale)
    r = np.linspace(0.0, 3.0 * Ls.max(), 31)
    C = filter_correlations(turb, r)
    np.testing.assert_allclose(C[:, 0], trans_corr(r, Ls[0]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(C[:, 1], trans_corr(r, Ls[1]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(C[:, 2], long_corr(r, Ls[2]), rtol=0, atol=1e-10)


def test_isotropic_filters_satisfy_the_isotropy_relation():
    """Isotropic turbulence has g(r) = f(r) + (r/2) f'(r) between its
    transverse and longitudinal correlations. `isotropic`'s filters satisfy
    it (f' by central differences of the filters' own f); with transverse
    scales half the longitudinal one, in these forms, they do not."""
    r = np.array([1.0, 2.0, 4.0])
    h = 1e-4

    def relation_error(turb):
        C = filter_correlations(turb, np.concatenate([r, r - h, r + h]))
        f, fm, fp = C[0:3, 2], C[3:6, 2], C[6:9, 2]
        relation = f + r * (fp - fm) / (2 * h) / 2
        return np.abs(C[0:3, :2] - relation[:, None]).max()

    assert relation_error(pj.DrydenTurbulence.isotropic(0.1, 4.0)) < 1e-7
    assert relation_error(pj.DrydenTurbulence([0.1] * 3, [2.0, 2.0, 4.0])) > 0.2


def test_sampled_isotropic_air_has_isotropic_correlations():
    """On a long record of sampled `isotropic` air (16 seeds, each crossed at
    V = 1.25 over a distance of 8192: 32768 scale lengths in all; separation
    r = V tau along the path, Taylor's hypothesis), the measured transverse
    correlation of x1 and of y1 at r = L/4, L/2, L is within 0.05 of
    f + (r/2) f' computed from the measured longitudinal correlation f of z1
    (f' by central differences of the measured f), and the measured f and g
    are within 0.03 of the analytic ones (the standard error of each is
    about sqrt(L / record) = 0.006). With transverse scales L/2, g(L/2)
    would be 0.19 and g(L) zero, against f + (r/2) f' = 0.46 and 0.19."""
    sig, L, V, dt, h = 0.1, 4.0, 1.25, 0.1, 0.2
    T = 8192.0 / V
    seeds = jnp.arange(16, dtype=jnp.uint32)
    turb = pj.DrydenTurbulence.isotropic(sig, L, seed=seeds, airspeed=V)
    ts = np.arange(0.0, T, h)
    W = np.asarray(pj.sample_turbulence(turb, T, ts=ts, dt=dt, noise="steps"))  # (16, n, 3)
    lags = np.arange(int(round(L / (V * h))) + 2)  # lag k is the separation r = V h k

    def corr(x):
        m = x.shape[1]
        c = np.array([np.mean(x[:, : m - k] * x[:, k:]) for k in lags])
        return c / c[0]

    f = corr(W[..., 2])
    g = np.stack([corr(W[..., 0]), corr(W[..., 1])], -1)
    for frac in (0.25, 0.5, 1.0):
        k = int(round(frac * L / (V * h)))
        r = V * h * k
        relation = f[k] + r * (f[k + 1] - f[k - 1]) / (2 * V * h) / 2
        assert abs(f[k] - long_corr(r, L)) < 0.03, (r, f[k])
        assert np.all(np.abs(g[k] - relation) < 0.05), (r, g[k], relation)
        assert np.all(np.abs(g[k] - trans_corr(r, L)) < 0.03), (r, g[k])


def test_flight_converges_with_the_step():
    """Strong convergence on one Brownian path (the air depends on the seed
    alone, not on the step): a 4x smaller step shrinks the error against a
    fine reference by more than 2x, and leaves it far below how much the
    turbulence moves the canopy."""
    s = pj.presets.white_wolf()
    turb = pj.DrydenTurbulence.isotropic(0.1, 30.0, seed=5)
    ts = np.linspace(0.0, 30.0, 31)
    y0 = pj.glide_state(s)

    def run(dt):
        out = pj.simulate_turbulence(s, y0, 30.0, turb, ts=ts, dt=dt).trajectory
        assert int(out.result) == pj.Result.success
        return np.asarray(out.state[:, :5])

    fine = run(0.00625)
    err_coarse = np.abs(run(0.1) - fine).max()
    err_mid = np.abs(run(0.025) - fine).max()
    moved = np.abs(fine - np.asarray(pj.simulate(s, y0, 30.0, ts=ts).state[:, :5])).max()
    assert moved > 0.05, moved
    assert err_mid < 0.5 * err_coarse and err_mid < 0.02 * moved, (err_coarse, err_mid, moved)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: pj.DrydenTurbulence([0.1, -0.1, 0.1], [1.0, 1.0, 1.0]), "intensity"),
        (lambda: pj.DrydenTurbulence([0.1, 0.1, 0.1], [1.0, 0.0, 1.0]), "scale"),
        (lambda: pj.DrydenTurbulence([0.1, 0.1], [1.0, 1.0, 1.0]), "intensity"),
        (lambda: pj.DrydenTurbulence([0.1] * 3, [1.0] * 3, airspeed=0.0), "airspeed"),
    ],
)
def test_bad_turbulence_parameters_name_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_bad_solve_arguments_name_the_argument():
    s = pj.presets.white_wolf()
    turb = pj.DrydenTurbulence.isotropic(0.1, 30.0)
    with pytest.raises(ValueError, match="dt must be in"):
        pj.simulate_turbulence(s, pj.glide_state(s), 10.0, turb, dt=0.0)
    with unchecked(), pytest.raises(ValueError, match="turbulence must be a DrydenTurbulence"):
        pj.simulate_turbulence(s, pj.glide_state(s), 10.0, 0.1)
    with pytest.raises(ValueError, match="ts must be"):
        pj.sample_turbulence(turb, 10.0, ts=[0.0, 20.0])
