"""simulate_ensemble (the fast batched path) against simulate: correctness only."""

import math
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import parajax as pj
from parajax import _ensemble as E
from parajax._equations import jax_equations

atan2_nonneg = jax_equations().atan2_nonneg


def _cases(system, n, seed=0, deg=40.0):
    rng = np.random.default_rng(seed)
    return pj.disturb(
        system,
        np.radians(rng.uniform(-deg, deg, n)),
        np.radians(rng.uniform(-deg, deg, n)),
    )


@pytest.fixture(scope="module")
def basic():
    return pj.presets.white_wolf()


def _numba_rates(system, y):
    """The numba-compiled equations (the CPU ensemble path's vector field)
    on states y (n, 12), for a PolynomialAero system."""
    import numba

    from parajax._equations import numba_equations

    eq = numba_equations(np.dtype("float64"))
    rates = eq.make_rates(*eq.aero["polynomial"][1:])
    groups = eq.groups
    a = system.aero
    g = groups(*(float(x) for x in (system.k, system.i, system.r_c, system.r_ch, system.C_T0)), 1.0)
    ap = (float(a.alpha0), float(a.C_Na), float(a.C_Ta), ())

    @numba.njit
    def f(y):
        out = np.empty_like(y)
        for n in range(y.shape[0]):
            r = rates(y[n, 0], y[n, 1], y[n, 2], y[n, 3], y[n, 4], y[n, 5], y[n, 6], y[n, 7],
                      y[n, 8], g, ap)  # fmt: skip
            for c in range(12):
                out[n, c] = r[c]
        return out

    return f(np.ascontiguousarray(y, np.float64))


def test_numba_equations_equal_vector_field(basic):
    """The equations compiled by numba (parajax/_equations.py over numba's
    ops) give `vector_field`'s rates (the same equations traced by JAX) to
    roundoff, at zero cross-flow and for a non-unit quaternion too."""
    y = np.array(_cases(basic, 32, seed=1))
    rng = np.random.default_rng(2)
    y[:, 3:5] += rng.normal(0, 0.2, (32, 2))  # rates
    y[:, 9:] = rng.normal(0, 10, (32, 3))  # positions (unused by the dynamics)
    y[0] = np.asarray(pj.glide_state(basic))
    y[1, :5] = [0.0, 0.0, 1.0, 0.0, 0.0]  # zero cross-flow: alpha = 0
    y[2, 5:9] *= 1.7  # non-unit quaternion
    ref = jax.vmap(lambda s: pj.vector_field(0.0, s, basic))(jnp.asarray(y))
    np.testing.assert_allclose(_numba_rates(basic, y), ref, rtol=1e-12, atol=1e-13)


def test_vectorised_arctan2_matches_numpy():
    """The fast vector field's arctan2 (a fitted polynomial plus an octant
    reduction) equals numpy's to roundoff over 22 decades and at the edges."""
    rng = np.random.default_rng(3)
    c = np.abs(rng.normal(size=200_000)) * 10.0 ** rng.uniform(-11, 11, 200_000)
    w = rng.normal(size=200_000) * 10.0 ** rng.uniform(-11, 11, 200_000)
    edge_c = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.0, math.tan(math.pi / 8), 1e-300])
    edge_w = np.array([1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 2.0, 1.0, -1.0])
    c, w = np.concatenate([c, edge_c]), np.concatenate([w, edge_w])
    got = np.asarray(jax.jit(atan2_nonneg)(c, w))
    import numba

    from parajax._equations import numba_equations

    f = numba_equations(np.dtype("float64")).atan2_nonneg

    @numba.njit
    def many(c, w):
        out = np.empty_like(c)
        for j in range(c.shape[0]):
            out[j] = f(c[j], w[j])
        return out

    got_numba = many(c[:2000], w[:2000])
    np.testing.assert_allclose(got_numba, got[:2000], rtol=5e-16, atol=5e-16)
    want = np.arctan2(c, w)
    assert np.all(np.isfinite(got))
    assert np.max(np.abs(got - want)) <= 4.5e-16
    assert np.max(np.abs(got - want) / np.maximum(want, 1e-300)) <= 5e-16
    # the fitted coefficients start as arctan's series: x - x^3/3 + x^5/5
    from parajax._atan import ATAN_POLY

    np.testing.assert_allclose(ATAN_POLY[-3:], [0.2, -1 / 3, 1.0], rtol=1e-9)


def test_final_state_matches_simulate(basic):
    y0 = _cases(basic, 24)
    kw = dict(ts=jnp.array([60.0]), rtol=1e-7, atol=1e-9)
    ref = pj.simulate(basic, y0, 60.0, **kw)
    out = pj.simulate_ensemble(basic, y0, 60.0, **kw)
    assert isinstance(out, pj.Trajectory)
    assert out.state.shape == ref.state.shape == (24, 1, 12)
    # same algorithm (Tsit5, the PID controller's default rule): same steps
    np.testing.assert_array_equal(out.num_steps, ref.num_steps)
    np.testing.assert_array_equal(out.result, ref.result)
    np.testing.assert_allclose(out.state, ref.state, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(out.t_end, ref.t_end)


def test_dense_save_times_match_simulate(basic):
    y0 = _cases(basic, 6, seed=3)
    ts = jnp.array([0.0, 0.7, 5.0, 5.0, 12.25, 30.0])  # includes t0 and a repeat
    ref = pj.simulate(basic, y0, 30.0, ts=ts, rtol=1e-9, atol=1e-11)
    out = pj.simulate_ensemble(basic, y0, 30.0, ts=ts, rtol=1e-9, atol=1e-11)
    np.testing.assert_array_equal(out.ts, ts)
    np.testing.assert_array_equal(out.state[:, 0], y0)
    # both interpolate the save times with Tsit5's dense output: same steps
    np.testing.assert_array_equal(out.num_steps, ref.num_steps)
    np.testing.assert_allclose(out.state, ref.state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.theta, ref.theta, rtol=0, atol=1e-9)


def test_broadcasting_and_batched_system(basic):
    sys_b = basic.replace(C_Na=jnp.array([[0.4], [0.552], [0.7]]))  # (3, 1)
    y0 = _cases(basic, 4, seed=4)[None]  # (1, 4, 12)
    ref = pj.simulate(sys_b, y0, 20.0, ts=jnp.array([10.0, 20.0]), rtol=1e-7, atol=1e-9)
    out = pj.simulate_ensemble(sys_b, y0, 20.0, ts=[10.0, 20.0], rtol=1e-7, atol=1e-9)
    assert out.result.shape == (3, 4) and out.state.shape == (3, 4, 2, 12)
    np.testing.assert_allclose(out.state, ref.state, atol=1e-7)
    np.testing.assert_allclose(out.system.aero.C_Na, ref.system.aero.C_Na)


def test_jax_and_numba_backends_agree(basic):
    """The JAX kernel (`backend="jax"`, the GPU path) and the numba lanes
    (the CPU default) take the same steps to the same states."""
    y0 = _cases(basic, 20, seed=7)
    kw = dict(ts=[60.0], rtol=1e-7, atol=1e-9)
    a = pj.simulate_ensemble(basic, y0, 60.0, backend="jax", **kw)
    b = pj.simulate_ensemble(basic, y0, 60.0, backend="numba", **kw)
    np.testing.assert_array_equal(a.result, b.result)
    np.testing.assert_array_equal(a.num_steps, b.num_steps)
    np.testing.assert_allclose(a.state, b.state, rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("chunk", [64, 4096])
def test_padding_and_chunking_do_not_change_results(basic, chunk):
    y0 = _cases(basic, 100, seed=5)
    kw = dict(ts=[40.0], rtol=1e-6, atol=1e-8)
    kw["backend"] = "jax"  # the chunked, padded kernel
    whole = pj.simulate_ensemble(basic, y0, 40.0, chunk_size=4096, sort=False, **kw)
    part = pj.simulate_ensemble(basic, y0, 40.0, chunk_size=chunk, sort=True, **kw)
    alone = pj.simulate_ensemble(basic, y0[7:8], 40.0, **kw)  # one member, 64-lane bucket
    np.testing.assert_allclose(part.state, whole.state, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(part.num_steps, whole.num_steps)
    np.testing.assert_allclose(alone.state[0], whole.state[7], rtol=1e-12, atol=1e-12)


def test_bucket_sizes():
    assert E.bucket_size(1) == 64
    assert E.bucket_size(65) == 128
    assert E.bucket_size(4096) == 4096
    assert E.bucket_size(5000, chunk_size=4096) == 4096
    assert E.bucket_size(100, n_devices=2) == 128
    assert E.bucket_size(3, n_devices=2) == 128
    sizes = {E.bucket_size(m) for m in range(1, 4097)}
    assert sizes == {64, 128, 256, 512, 1024, 2048, 4096}


def test_stopping_events_match_simulate():
    # a narrow validity range: the large disturbances leave it (tumbling code)
    aero = pj.PolynomialAero(math.radians(25), 0.552, -0.1, alpha_range=(0.0, math.radians(50)))
    s = pj.System(1.0, 1.0, 0.1, 0.1, 0.7, aero)
    y0 = pj.disturb(s, np.radians([-20.0, -24.0, 5.0, 10.0]), np.radians([0.0, 20.0, 5.0, 0.0]))
    ts = jnp.linspace(0.0, 40.0, 81)
    ref = pj.simulate(s, y0, 40.0, ts=ts, rtol=1e-8, atol=1e-10)
    out = pj.simulate_ensemble(s, y0, 40.0, ts=ts, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(out.result, ref.result)
    assert int(pj.Result.left_alpha_range) in np.asarray(out.result).tolist()
    assert int(pj.Result.success) in np.asarray(out.result).tolist()
    # a member outside the range at t0 takes no step; it saves its initial state only
    assert int(out.num_steps[1]) == 0 and float(out.t_end[1]) == 0.0
    np.testing.assert_array_equal(out.state[1, 0], y0[1])
    assert np.all(np.isinf(np.asarray(out.state[1, 1:])))
    np.testing.assert_allclose(out.t_end, ref.t_end)
    np.testing.assert_array_equal(np.isinf(out.state), np.isinf(ref.state))
    # step budget
    out = pj.simulate_ensemble(s, y0, 40.0, ts=ts, max_steps=30)
    expect = np.where(np.arange(4) == 1, int(pj.Result.left_alpha_range), int(pj.Result.max_steps))
    np.testing.assert_array_equal(out.result, expect)
    np.testing.assert_array_equal(out.num_steps, np.where(np.arange(4) == 1, 0, 30))


def _non_finite_members(basic):
    """A glide, a zero quaternion (finite state, NaN vector field), a NaN
    rate, an infinite position, a NaN system parameter (set past the
    constructor's check, as a traced value would be) and a +-179 deg pitch
    (outside the aero model's alpha range at t0)."""
    import equinox as eqx

    pitch = np.radians([0.0, -20.0, -20.0, -20.0, -20.0, 179.0, -179.0])
    y0 = np.array(pj.disturb(basic, pitch, 0.0))
    y0[1, 5:9] = 0.0
    y0[2, 3] = np.nan
    y0[3, 9] = np.inf
    k = np.full(7, float(basic.k))
    k[4] = np.nan
    system = eqx.tree_at(lambda s: s.k, basic, jnp.asarray(k))
    return system, jnp.asarray(y0)


def test_non_finite_members_get_the_same_code_on_both_paths(basic):
    """A non-finite state or vector field is `diverged` (classified
    `tumbling`) on both paths, at t0, without spending the step budget."""
    system, y0 = _non_finite_members(basic)
    ts = jnp.linspace(0.0, 20.0, 41)
    R, M = pj.Result, pj.Motion
    expect_r = [R.success] + [R.diverged] * 4 + [R.left_alpha_range] * 2
    expect_m = [M.glide] + [M.tumbling] * 6
    runs = [f(system, y0, 20.0, ts=ts, max_steps=500) for f in (pj.simulate, pj.simulate_ensemble)]
    for traj in runs:
        assert [R(int(c)) for c in traj.result] == expect_r
        assert [M(int(m)) for m in pj.classify(traj).motion] == expect_m
        np.testing.assert_array_equal(traj.num_steps[1:], 0)
        np.testing.assert_array_equal(traj.t_end[1:], 0.0)
    a, b = runs
    np.testing.assert_array_equal(np.isinf(a.state), np.isinf(b.state))
    np.testing.assert_array_equal(a.valid, b.valid)


def test_float32_error_bounded(basic):
    # t* = 30: before the neutrally stable lateral motion (Eq. 30) has had
    # time to amplify roundoff into a heading difference.
    y0 = _cases(basic, 64, seed=6)
    r64 = pj.simulate_ensemble(basic, y0, 30.0, ts=[30.0], rtol=1e-6, atol=1e-8)
    r32 = pj.simulate_ensemble(basic, y0, 30.0, ts=[30.0], rtol=1e-6, atol=1e-8, dtype=jnp.float32)
    assert np.all(np.asarray(r32.result) == 0)
    assert r32.state.dtype == jnp.float64  # returned in the library's precision
    err = np.abs(np.asarray(r32.state - r64.state))[:, 0]
    assert err[:, :9].max() < 1e-4  # velocities, rates, quaternion (measured 6e-6)
    assert err[:, 9:].max() < 1e-3  # positions, ~30 by t* = 30 (measured 4e-5)
    assert err[:, :9].max() > 1e-9  # really a different precision


def test_bad_input(basic):
    y0 = pj.glide_state(basic)
    with pytest.raises(ValueError, match="t1"):
        pj.simulate_ensemble(basic, y0, -1.0)
    with pytest.raises(ValueError, match="chunk_size"):
        pj.simulate_ensemble(basic, y0, 1.0, chunk_size=0)
    with pytest.raises(ValueError, match="dtype"):
        pj.simulate_ensemble(basic, y0, 1.0, dtype=jnp.int32)
    with pytest.raises(ValueError, match="devices"):
        pj.simulate_ensemble(basic, y0, 1.0, devices=99)
    with pytest.raises(ValueError, match="ts"):
        pj.simulate_ensemble(basic, y0, 1.0, ts=[0.5, 0.2])
    with pytest.raises(ValueError, match="trailing axis"):
        pj.simulate_ensemble(basic, jnp.zeros(5), 1.0)


_TWO_DEVICE_SCRIPT = """
import numpy as np, jax, parajax as pj
assert len(jax.devices()) == 2
s = pj.presets.white_wolf()
rng = np.random.default_rng(0)
y0 = pj.disturb(s, np.radians(rng.uniform(-40, 40, 100)), np.radians(rng.uniform(-40, 40, 100)))
a = pj.simulate_ensemble(s, y0, 20.0, ts=[10.0, 20.0], devices=2, chunk_size=64, backend="jax")
b = pj.simulate_ensemble(s, y0, 20.0, ts=[10.0, 20.0], devices=1, backend="jax")
np.testing.assert_allclose(a.state, b.state, rtol=1e-12, atol=1e-12)
np.testing.assert_array_equal(a.num_steps, b.num_steps)
print("ok")
"""


def test_two_host_devices_shard_map():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    out = subprocess.run(
        [sys.executable, "-c", _TWO_DEVICE_SCRIPT], env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("ok")


def test_alpha_arctan2_and_its_derivatives_match_numpy():
    """The numba path's polynomial arctan2 (parajax/_equations.py): its value
    and both partial derivatives equal arctan2's to roundoff, in every octant
    and at zero cross-flow (c = 0, where d alpha/dc = 1/w)."""
    rng = np.random.default_rng(5)
    c = np.abs(rng.normal(size=2000)) * 10.0 ** rng.uniform(-3, 2, 2000)
    w = rng.normal(size=2000) * 10.0 ** rng.uniform(-3, 2, 2000)
    c[:4], w[:4] = 0.0, [1.0, 0.3, 2.0, 7.0]  # vertical descent, w > 0
    f = jax.jit(jax.vmap(jax.value_and_grad(atan2_nonneg, argnums=(0, 1))))
    val, (dc, dw) = f(jnp.asarray(c), jnp.asarray(w))
    r2 = c**2 + w**2
    np.testing.assert_allclose(val, np.arctan2(c, w), rtol=5e-16, atol=5e-16)
    np.testing.assert_allclose(dc, w / r2, rtol=2e-14)
    np.testing.assert_allclose(dw, -c / r2, rtol=2e-14, atol=1e-300)


def test_vector_fields_at_vertical_descent(basic):
    """Zero cross-flow reached through u = q/(1+r_c) (so c2 is 0 or ~1e-38
    depending on FMA contraction), perturbed as a finite difference would:
    inside one jitted program `vector_field` is smooth there, and the numba
    path's equations equal it. This is where a double-where on c2 let its
    placeholder through (alpha = pi/4, see `canopy` in parajax/_equations.py)."""
    q = 0.05
    y = np.array([q / (1 + basic.r_c), 0.0, 1.0, 0.0, q, 1.0, 0.0, 0.0, 0.0, 0, 0, 0])
    h = 1e-7 * np.eye(12)[:5]
    Y = np.concatenate([y + h, y - h, y[None]])
    ref = np.asarray(jax.jit(jax.vmap(lambda s: pj.vector_field(0.0, s, basic)))(jnp.asarray(Y)))
    np.testing.assert_allclose(_numba_rates(basic, Y), ref, rtol=1e-10, atol=1e-13)
    fd = (ref[:5] - ref[5:10]).T / 2e-7  # d f / d (u, v, w, p, q)
    assert np.all(np.abs(fd) < 10.0)


def test_dense_output_weights_are_diffraxs():
    """The kernel's Tsit5 interpolant weights equal diffrax's `_Tsit5Interpolation`
    (evaluated on unit increments) to rounding, and at theta = 1 they are the
    tableau's b (the interpolant ends at the step's end)."""
    import diffrax

    from parajax._ensemble.kernel import _dense_weights

    theta = np.concatenate([[0.0, 1.0], np.random.default_rng(0).uniform(0.0, 1.0, 500)])
    ours = np.asarray(_dense_weights(jnp.asarray(theta)))

    def ref(th):
        interp = diffrax.Tsit5.interpolation_cls(
            t0=0.0, t1=1.0, y0=jnp.zeros(7), y1=None, k=jnp.eye(7)
        )
        return interp.evaluate(th)

    theirs = np.asarray(jax.vmap(ref, out_axes=1)(jnp.asarray(theta)))
    assert ours.shape == (7, theta.size)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=5e-14)
    np.testing.assert_array_equal(ours[:, 0], 0.0)
    np.testing.assert_allclose(ours[:, 1], diffrax.Tsit5.tableau.b_sol, rtol=0, atol=5e-14)
