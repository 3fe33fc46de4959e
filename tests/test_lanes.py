"""The numba lane integrator (`backend="numba"`, the CPU default of
`simulate_ensemble`): the same solve as `simulate` and the JAX kernel, per
member parameters, float32, threads, its err^(-1/5), its disk cache and its
argument errors. (Identical steps on every aero model and save mode:
tests/test_equivalence.py.)"""

import math
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import parajax as pj
from tests.helpers import unchecked


def _cases(system, n, seed=0, deg=40.0):
    rng = np.random.default_rng(seed)
    return pj.disturb(
        system, np.radians(rng.uniform(-deg, deg, n)), np.radians(rng.uniform(-deg, deg, n))
    )


@pytest.fixture(scope="module")
def basic():
    return pj.presets.white_wolf()


def test_per_member_parameters_take_simulates_steps(basic):
    """Every member its own k, r_c, C_T0 and curve (alpha0, C_Na, C_Ta): the
    lanes load each member's constants, so steps and codes are `simulate`'s."""
    n = 12
    rng = np.random.default_rng(4)
    aero = pj.PolynomialAero(
        np.radians(rng.uniform(20, 30, n)), rng.uniform(0.3, 0.8, n), rng.uniform(-0.2, 0.0, n)
    )
    system = pj.System(
        rng.uniform(0.5, 2.0, n), basic.i, rng.uniform(0.05, 0.2, n), basic.r_ch,
        rng.uniform(0.5, 0.9, n), aero,
    )  # fmt: skip
    y0 = pj.disturb(system, np.radians(rng.uniform(-30, 30, n)), np.radians(10.0))
    kw = dict(ts=np.array([40.0]), rtol=1e-8, atol=1e-10)
    ref = pj.simulate(system, y0, 40.0, **kw)
    out = pj.simulate_ensemble(system, y0, 40.0, backend="numba", **kw)
    np.testing.assert_array_equal(out.result, ref.result)
    np.testing.assert_array_equal(out.num_steps, ref.num_steps)
    np.testing.assert_allclose(out.state, ref.state, rtol=0, atol=1e-9)


def test_float32_lanes_agree_with_the_jax_kernel(basic):
    """In float32 the lanes and the JAX kernel solve the same equations in
    single precision. Their arctan2 differ (a polynomial against XLA's), and
    at rtol = 1e-5 float32 rounding is a visible part of the error estimate,
    so step counts differ by a few here and there; codes agree and states
    agree to float32 accuracy."""
    y0 = _cases(basic, 48, seed=6)
    kw = dict(ts=[30.0], rtol=1e-5, atol=1e-6, dtype=jnp.float32)
    a = pj.simulate_ensemble(basic, y0, 30.0, backend="numba", **kw)
    b = pj.simulate_ensemble(basic, y0, 30.0, backend="jax", **kw)
    np.testing.assert_array_equal(a.result, b.result)
    na, nb = np.asarray(a.num_steps), np.asarray(b.num_steps)
    assert abs(na.mean() - nb.mean()) <= 0.02 * nb.mean()
    assert np.max(np.abs(na - nb)) <= 0.1 * np.max(nb)
    np.testing.assert_allclose(a.state[..., :9], b.state[..., :9], rtol=0, atol=2e-4)


def test_threads_do_not_change_results(basic):
    y0 = _cases(basic, 70, seed=8)
    kw = dict(ts=[0.0, 10.0, 25.0], rtol=1e-7, atol=1e-9, backend="numba")
    one = pj.simulate_ensemble(basic, y0, 25.0, threads=1, **kw)
    two = pj.simulate_ensemble(basic, y0, 25.0, threads=2, sort=False, **kw)
    np.testing.assert_array_equal(one.state, two.state)
    np.testing.assert_array_equal(one.num_steps, two.num_steps)


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_fifth_root_as_precise_as_exp_log(dtype):
    """The controller's err^(-1/5) by Newton's iteration: within 1.5 ulp-ish
    of the exact value over [1e-8, 1e8] (exp(log(.)) is within 1), and
    clamped outside it, where the step factor is at its bounds anyway."""
    import numba

    from parajax._ensemble.lanes import fifth_root

    L = 64
    root = fifth_root(dtype, L)
    itype = np.int64 if dtype == "float64" else np.int32

    @numba.njit
    def run(x):
        out = np.empty_like(x)
        e = np.empty(L, x.dtype)
        r = np.empty(L, x.dtype)
        b = np.empty(L, itype)
        for s in range(0, x.shape[0], L):
            e[:] = x[s : s + L]
            root(e, r, b)
            out[s : s + L] = r
        return out

    rng = np.random.default_rng(0)
    x = np.exp(rng.uniform(math.log(1e-8), math.log(1e8), 64 * 400)).astype(dtype)
    x[:4] = [1e-8, 1.0, 2.0, 1e8]
    got = run(x).astype(np.float64)
    exact = x.astype(np.float64) ** -0.2
    tol = 8e-16 if dtype == "float64" else 3e-7
    assert np.max(np.abs(got / exact - 1)) < tol
    edge = run(np.array([0.0, 1e-30, np.inf, 1e30] * 16, dtype))[:4].astype(np.float64)
    np.testing.assert_allclose(edge, [1e8**0.2, 1e8**0.2, 1e-8**0.2, 1e-8**0.2], rtol=1e-6)


def test_a_second_process_loads_the_compiled_kernel_from_disk(basic):
    """The kernel compiled here is cached on disk: a fresh process finds it
    (numba's cache hits) and compiles nothing."""
    pj.simulate_ensemble(basic, _cases(basic, 4), 2.0, ts=[2.0], backend="numba")
    script = (
        "import parajax as pj\n"
        "from parajax._ensemble.lanes import lane_kernel, LANES\n"
        "s = pj.presets.white_wolf()\n"
        "pj.simulate_ensemble(s, pj.glide_state(s)[None], 2.0, ts=[2.0], backend='numba')\n"
        "k = lane_kernel('polynomial', 'float64', LANES['float64'])\n"
        "print(sum(k.stats.cache_hits.values()), sum(k.stats.cache_misses.values()))\n"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    hits, misses = (int(x) for x in r.stdout.split())
    assert hits == 1 and misses == 0


def test_backend_choice_and_errors(basic):
    y0 = _cases(basic, 3)
    with pytest.raises(ValueError, match="backend must be"):
        pj.simulate_ensemble(basic, y0, 1.0, backend="cuda")
    for bad in (0, -2, 1.5):
        with pytest.raises(ValueError, match="threads must be a positive integer"), unchecked():
            pj.simulate_ensemble(basic, y0, 1.0, threads=bad)

    class Custom(pj.PolynomialAero):
        """A user's subclass: its curves may be its own, so it runs on JAX."""

    a = basic.aero
    custom = pj.System(basic.k, basic.i, basic.r_c, basic.r_ch, basic.C_T0,
                       Custom(a.alpha0, a.C_Na, a.C_Ta))  # fmt: skip
    with pytest.raises(ValueError, match="Custom needs backend='jax'"):
        pj.simulate_ensemble(custom, y0, 1.0, backend="numba")
    a = pj.simulate_ensemble(custom, y0, 5.0, ts=[5.0])  # auto: the JAX kernel
    b = pj.simulate_ensemble(basic, y0, 5.0, ts=[5.0])
    np.testing.assert_array_equal(a.num_steps, b.num_steps)


def test_per_member_tables_take_simulates_steps():
    """A TabulatedAero whose tables differ per member runs in the lanes (each
    lane reads its member's row) and takes simulate's steps member by
    member; the JAX kernel too."""
    a = np.radians(np.linspace(0.0, 90.0, 31))
    poly = [pj.PolynomialAero(math.radians(a0), 0.552, -0.1) for a0 in (22.0, 28.0)]
    rows = [
        pj.TabulatedAero(a, np.asarray(p.C_N(a)), 0.7 + np.asarray(p.delta_C_T(a))) for p in poly
    ]
    tables = jax.tree_util.tree_map(lambda x, y: jnp.stack([x, y]), rows[0], rows[1])
    system = pj.System(1.0, 1.0, 0.1, 0.1, 0.7, tables)
    y0 = pj.disturb(system, np.radians(-15.0), np.radians(10.0))
    kw = dict(ts=np.array([5.0, 10.0]), rtol=1e-8, atol=1e-10)
    ref = pj.simulate(system, y0, 10.0, **kw)
    for backend in ("numba", "jax"):
        out = pj.simulate_ensemble(system, y0, 10.0, backend=backend, **kw)
        np.testing.assert_array_equal(out.num_steps, ref.num_steps)
        np.testing.assert_allclose(out.state, ref.state, rtol=1e-9, atol=1e-9)
    # the two members differ (their tables do), so each lane read its own row
    assert not np.allclose(ref.state[0], ref.state[1])
