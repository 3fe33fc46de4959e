"""simulate (diffrax) and simulate_ensemble (the batched kernel) follow one solve
contract: same initial step, same controller, same stopping events, so the
same steps and result codes."""

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import parajax as pj

T1 = 30.0


def _system(kind):
    base = pj.presets.white_wolf()
    a = base.aero
    if kind == "polynomial":
        return base
    if kind == "linear":
        aero = pj.LinearAero(float(a.alpha0), float(a.C_Na), float(a.C_Ta))
    else:
        al = np.radians(np.arange(0.0, 91.0, 1.0))
        C_N = np.asarray(a.C_N(jnp.asarray(al)))
        C_T = float(base.C_T0) + np.asarray(a.delta_C_T(jnp.asarray(al)))
        aero = pj.TabulatedAero(al, C_N, C_T)
    return eqx.tree_at(lambda s: s.aero, base, aero)


def _y0(system):
    rng = np.random.default_rng(3)
    y0 = np.array(
        pj.disturb(
            system,
            np.radians(rng.uniform(-35.0, 35.0, 6)),
            np.radians(rng.uniform(-35.0, 35.0, 6)),
            p=rng.normal(0.0, 0.05, 6),
        )
    )
    y0[5] = 0.0  # a zero quaternion: stopped at t0, diverged
    # a violent one: leaves the alpha range of the linear and tabulated
    # models (0.03 < t* - t0 < 0.06), so its later saves are +inf
    big = np.array(pj.disturb(system, np.radians(89.0), np.radians(80.0), p=2.0))
    return np.concatenate([y0, big[None]])


def _dense_ts(t0):
    """Save times at t0 and t1, several inside one step (a few 1e-7 after t0,
    and every 0.005 up to the violent member's event, where its steps are
    ~0.01) and several steps apart (every ~2.5 units). The same count for
    every t0: one compiled solve."""
    return t0 + np.concatenate(
        [
            [0.0, 1e-7, 2e-7, 3e-7],
            np.arange(1, 13) * 0.005,
            np.linspace(1.0, T1 - t0 - 1.0, 10),
            [T1 - t0],
        ]
    )


_KW = dict(rtol=1e-8, atol=1e-10)


@functools.lru_cache(maxsize=None)
def _reference(kind, dt0, t0):
    """`simulate` with the dense save times (diffrax's steps do not depend on
    them; its last save is at t1)."""
    system = _system(kind)
    return pj.simulate(system, _y0(system), T1, ts=_dense_ts(t0), t0=t0, dt0=dt0, **_KW)


# Every combination on the CPU default (the numba lanes); the JAX kernel (the
# GPU path) with the fixed first step, the initial-step rule being the same
# `_solve.initial_step` call in it as in `simulate`.
_CASES = [
    (backend, kind, dt0, t0, save)
    for backend in ("numba", "jax")
    for kind in ("polynomial", "linear", "table")
    for dt0 in (0.01, None)
    for t0 in (0.0, 5.0)
    for save in ("final", "dense")
    if backend == "numba" or dt0 is not None
]


@pytest.mark.parametrize("backend, kind, dt0, t0, save", _CASES)
def test_same_steps(backend, kind, dt0, t0, save):
    """Final or dense save times: the kernel fills dense ones from Tsit5's
    interpolant, as diffrax does, without shortening a step; so the same
    steps, codes and states."""
    ref = _reference(kind, dt0, t0)
    system = _system(kind)
    y0 = _y0(system)
    dense = save == "dense"
    ts = _dense_ts(t0) if dense else np.array([T1])
    out = pj.simulate_ensemble(system, y0, T1, ts=ts, t0=t0, dt0=dt0, backend=backend, **_KW)
    np.testing.assert_array_equal(out.result, ref.result)
    ok = np.asarray(ref.result) == pj.Result.success
    assert int(np.sum(ok)) >= 4
    assert int(ref.result[5]) == pj.Result.diverged
    if kind != "polynomial":  # its alpha range holds the violent member
        assert int(ref.result[6]) == pj.Result.left_alpha_range
        assert t0 + 0.03 < float(ref.t_end[6]) < t0 + 0.06
    np.testing.assert_array_equal(out.num_steps, ref.num_steps)
    r = np.asarray(ref.state) if dense else np.asarray(ref.state)[:, -1:]
    o = np.asarray(out.state)
    np.testing.assert_array_equal(np.isfinite(o), np.isfinite(r))
    fin = np.isfinite(r)
    np.testing.assert_allclose(o[fin], r[fin], rtol=0, atol=1e-9)
    if dense:  # the save at t0 is the initial state
        np.testing.assert_array_equal(o[:, 0], y0)
    # t_end is t1 on success. An event ends at a step's end, and step sizes
    # agree to ~1e-7 of a step only: the embedded error estimate is a sum that
    # cancels to ~1e-12 of its terms here, so the stages' rounding moves
    # err^(-1/5) at that level (3e-7 on the violent member's second step
    # with the JAX kernel, 1.05e-6 with the numba lanes).
    np.testing.assert_array_equal(np.asarray(out.t_end)[ok], T1)
    np.testing.assert_allclose(
        np.asarray(out.t_end) - t0, np.asarray(ref.t_end) - t0, rtol=3e-6, atol=0
    )
