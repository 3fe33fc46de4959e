"""Dryden turbulence (docs/wind.md): the generated air has the Dryden spectrum,
the same seed gives the same air, and flights through it are converged and
reproducible SDE solves (their pathwise gradient is checked through the
design objective, tests/test_design_turbulence.py)."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import unchecked
from scipy.signal import welch

import parajax as pj

SIGMA, SCALE, DT = 0.1, 1.0, 0.05


def test_generated_turbulence_has_the_dryden_spectrum():
    """Welch estimate of the PSD of each component against the analytic
    Dryden PSD, band by band over two decades of frequency (0.02 to 2 per
    unit t*, around the corner V/(2 pi L) = 0.16), within 4 standard errors
    of the estimate."""
    T = 2048.0
    ts = np.arange(0.0, T, DT)
    turb = pj.DrydenTurbulence([SIGMA] * 3, [SCALE] * 3, seed=jnp.array([11, 12]))
    W = np.asarray(pj.sample_turbulence(turb, T, ts=ts, dt=DT))  # (2, n, 3)
    f, P = welch(W, fs=1.0 / DT, nperseg=2048, axis=1)
    P = P.mean(axis=0)  # the two independent seeds
    n_seg = 2 * (2 * len(ts) // 2048 - 1)
    edges = np.geomspace(0.02, 2.0, 9)
    for j, form in enumerate(["transverse", "transverse", "longitudinal"]):
        # per unit frequency f: Phi_f(f) = 2 pi Phi_omega(2 pi f)
        exact = 2 * math.pi * np.asarray(pj.dryden_psd(2 * math.pi * f, SIGMA, SCALE, 1.0, form))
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
    t = pj.DrydenTurbulence.isotropic(0.2, 40.0)
    np.testing.assert_allclose(t.intensity, [0.2, 0.2, 0.2])
    np.testing.assert_allclose(t.scale, [20.0, 20.0, 40.0])
    # each component's variance is sigma^2 (the filter gains' normalisation)
    F, G, H = t.filters()
    n = F.shape[0]
    M = jnp.kron(jnp.eye(n), F) + jnp.kron(F, jnp.eye(n))
    Pxx = jnp.linalg.solve(M, -(G @ G.T).reshape(-1)).reshape(n, n)
    np.testing.assert_allclose(jnp.diag(H @ Pxx @ H.T), 0.04, rtol=1e-12)


def test_low_altitude_model_of_the_standard():
    """MIL-F-8785C's low-altitude model is built so that at 1000 ft it meets the
    medium-altitude one: equal intensities and L_u = L_v = L_w = 1000 ft."""
    V0, L = 6.0, 9.0
    top = pj.DrydenTurbulence.low_altitude(304.8, 15.0, V0, L)
    np.testing.assert_allclose(top.intensity * V0, [1.5, 1.5, 1.5], rtol=1e-12)
    # carried onto a vertical path: L_u/2, L_v, 2 L_w (docs/wind.md)
    np.testing.assert_allclose(top.scale * L, [152.4, 304.8, 609.6], rtol=1e-12)
    low = pj.DrydenTurbulence.low_altitude(30.48, 15.0, V0, L)  # 100 ft
    c = 0.177 + 0.0823
    np.testing.assert_allclose(low.intensity[:2] * V0, 1.5 / c**0.4, rtol=1e-12)
    np.testing.assert_allclose(low.scale[2] * L, 2 * 30.48, rtol=1e-12)
    assert low.intensity[0] > low.intensity[2]  # near the ground the horizontal gusts dominate
    with pytest.raises(ValueError, match=r"altitude must be in \[3.048, 304.8\] m"):
        pj.DrydenTurbulence.low_altitude(500.0, 15.0, V0, L)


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
