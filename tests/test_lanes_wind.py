"""simulate_ensemble in moving air takes simulate's steps: every library wind
(one kernel per aero model serves them all) on both backends, each aero
model, final and dense save times."""

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import parajax as pj

T1 = 6.0
_KW = dict(rtol=1e-8, atol=1e-10)


def _system(kind):
    base = pj.presets.white_wolf()
    a = base.aero
    if kind == "polynomial":
        return base
    if kind == "linear":
        aero = pj.LinearAero(float(a.alpha0), float(a.C_Na), float(a.C_Ta))
    else:
        al = np.radians(np.arange(0.0, 91.0, 3.0))
        C_N = np.asarray(a.C_N(jnp.asarray(al)))
        C_T = float(base.C_T0) + np.asarray(a.delta_C_T(jnp.asarray(al)))
        aero = pj.TabulatedAero(al, C_N, C_T)
    return eqx.tree_at(lambda s: s.aero, base, aero)


def _winds():
    """Each library wind, a combination, and one batched per member (3
    members). The flights stay clear of the winds' kinks (a table's rows, a
    gust's ends): there the vector field's derivative jumps, and the error
    estimates of steps across it are so sensitive that two integrators'
    rounding parts their step sequences (diffrax's own steps change when a
    gust's start moves by 1e-12), though not their states beyond the
    tolerances."""
    return {
        "uniform": pj.UniformWind([0.3, -0.1, 0.05]),
        "power": pj.PowerLawWind(0.4, 20.0, 1 / 7, 60.0, heading=0.3),
        "table": pj.TableWind([0.0, 30.0, 80.0], [0.0, 0.2, 0.5], [0.1, 0.0, -0.2], 60.0),
        "gust": pj.Gust(0.3, 20.0, start=-4.0, direction=(1.0, 0.5, -0.3)),
        "gust_time": pj.Gust(0.2, 12.0, start=-1.0, direction=(0.0, 1.0, -0.5), along="time"),
        "combined": pj.CombinedWind(
            pj.PowerLawWind(0.3, 20.0, 0.2, 40.0), pj.Gust(0.3, 20.0, start=-4.0)
        ),
        "per_member": pj.Gust(np.array([0.1, 0.3, -0.2]), 20.0, start=np.array([-4.0, -3.0, -5.0])),
    }


def _y0(system):
    rng = np.random.default_rng(5)
    return pj.disturb(
        system, np.radians(rng.uniform(-30.0, 30.0, 3)), np.radians(rng.uniform(-30.0, 30.0, 3))
    )


_DENSE = np.array([0.0, 1e-7, 0.004, 0.7, 2.5, 4.0, T1])


@functools.lru_cache(maxsize=None)
def _reference(kind, wind, dense):
    system = _system(kind)
    ts = _DENSE if dense else np.array([T1])
    return pj.simulate(system, _y0(system), T1, ts=ts, wind=_winds()[wind], **_KW)


_CASES = [
    (backend, kind, wind, dense)
    for backend in ("numba", "jax")
    for kind in ("polynomial", "linear", "table")
    for wind in _winds()
    for dense in (False, True)
    # the JAX kernel: every wind on the polynomial model, dense saves
    if backend == "numba" or (kind == "polynomial" and dense)
]


@pytest.mark.parametrize("backend, kind, wind, dense", _CASES)
def test_same_steps_in_wind(backend, kind, wind, dense):
    ref = _reference(kind, wind, dense)
    system = _system(kind)
    ts = _DENSE if dense else np.array([T1])
    out = pj.simulate_ensemble(
        system, _y0(system), T1, ts=ts, wind=_winds()[wind], backend=backend, **_KW
    )
    np.testing.assert_array_equal(out.result, ref.result)
    assert np.all(np.asarray(ref.result) == pj.Result.success)
    np.testing.assert_array_equal(out.num_steps, ref.num_steps)
    np.testing.assert_allclose(out.state, ref.state, rtol=0, atol=1e-9)


def test_wind_moves_the_members():
    """The comparison above is not of still air: each wind changes the
    trajectory, and the per-member gusts give each member its own."""
    system = _system("polynomial")
    y0 = _y0(system)
    still = pj.simulate_ensemble(system, y0, T1, ts=[T1], **_KW)
    for name, wind in _winds().items():
        out = pj.simulate_ensemble(system, y0, T1, ts=[T1], wind=wind, **_KW)
        assert float(np.max(np.abs(out.state[..., 9:] - still.state[..., 9:]))) > 1e-3, name


def test_a_users_wind_runs_on_jax_only():
    class Swirl(pj.UniformWind):
        """A user's subclass: its velocity may be its own."""

    system = _system("polynomial")
    y0 = _y0(system)
    with pytest.raises(ValueError, match="Swirl with its parts needs backend='jax'"):
        pj.simulate_ensemble(system, y0, 1.0, wind=Swirl([0.1, 0.0, 0.0]), backend="numba")
    a = pj.simulate_ensemble(
        system, y0, 2.0, ts=np.array([2.0]), wind=Swirl([0.1, 0.0, 0.0]), **_KW
    )
    b = pj.simulate(system, y0, 2.0, ts=np.array([2.0]), wind=Swirl([0.1, 0.0, 0.0]), **_KW)
    np.testing.assert_array_equal(a.num_steps, b.num_steps)
    np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-9)


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_lane_power_is_exp_n_log(dtype):
    """The lanes' x^n (the power law's), exp(n log x) in arithmetic so that
    its lane loop vectorises: within 4 ulp of NumPy's exp(n log x) in
    float64, within (|n log x| + 4) float32 ulp of 1 of x^n in float32
    (where n log x itself is rounded), and right at 0, inf, NaN and
    subnormal x."""
    import numba

    from parajax._ops import numba_ops

    power = numba_ops(np.dtype(dtype)).power

    @numba.njit(error_model="numpy")
    def run(x, n):
        out = np.empty_like(x)
        for i in range(x.shape[0]):
            out[i] = power(x[i], n[i])
        return out

    rng = np.random.default_rng(0)
    lo, hi = (-740.0, 700.0) if dtype == "float64" else (-7.0, 7.0)
    x = np.exp(rng.uniform(lo, hi, 20000))
    n = rng.uniform(0.0, 4.0, x.size)
    if dtype == "float64":
        ref = np.exp(n * np.log(x))
        ok = (ref > np.finfo(np.float64).tiny) & np.isfinite(ref)
        ulp = np.abs(run(x, n) - ref)[ok] / np.spacing(ref[ok])
        assert ulp.max() <= 4
    else:
        x, n = x.astype(np.float32), n.astype(np.float32)
        ref = np.power(x.astype(np.float64), n.astype(np.float64))
        bound = (np.abs(np.log(ref)) + 4) * np.finfo(np.float32).eps
        assert np.all(np.abs(run(x, n) / ref - 1) <= bound)
    sub = 5e-324 if dtype == "float64" else 1e-45
    special = np.array([0.0, np.inf, np.nan, 1.0, 2.0, sub, 1e300], dtype)
    got = run(special, np.array([0.5, 0.5, 0.5, 1 / 7, 3.0, 0.25, 2.0], dtype))
    want = np.array([0.0, np.inf, np.nan, 1.0, 8.0, float(special[5]) ** 0.25, np.inf])
    np.testing.assert_allclose(got.astype(np.float64), want, rtol=1e-6)
