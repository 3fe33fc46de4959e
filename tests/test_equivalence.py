"""simulate (diffrax) and simulate_ensemble (the batched kernel) follow one solve
contract: same initial step, same controller, same stopping events, so the
same steps and result codes."""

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
    return y0


def _pair(kind, dt0, t0, ts):
    system = _system(kind)
    y0 = _y0(system)
    kw = dict(ts=ts, t0=t0, dt0=dt0, rtol=1e-8, atol=1e-10)
    return pj.simulate(system, y0, T1, **kw), pj.simulate_ensemble(system, y0, T1, **kw)


@pytest.mark.parametrize("t0", [0.0, 5.0])
@pytest.mark.parametrize("dt0", [0.01, None])
@pytest.mark.parametrize("kind", ["polynomial", "linear", "table"])
def test_same_steps_final_save(kind, dt0, t0):
    ref, out = _pair(kind, dt0, t0, np.array([T1]))
    np.testing.assert_array_equal(out.result, ref.result)
    assert int(np.sum(np.asarray(ref.result) == pj.Result.success)) >= 4
    assert int(ref.result[5]) == pj.Result.diverged
    np.testing.assert_array_equal(out.num_steps, ref.num_steps)
    np.testing.assert_allclose(out.state, ref.state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.t_end, ref.t_end)


@pytest.mark.parametrize("kind, dt0, t0", [("polynomial", 0.01, 0.0), ("table", None, 5.0)])
def test_dense_saves(kind, dt0, t0):
    """Dense save times: diffrax interpolates them, the kernel shortens the
    step that would cross one, so it takes extra (clipped) steps; result
    codes agree and the states agree to the tolerances' level."""
    ref, out = _pair(kind, dt0, t0, None)
    np.testing.assert_array_equal(out.result, ref.result)
    ok = np.asarray(ref.result) == pj.Result.success
    assert np.all(np.asarray(out.num_steps)[ok] > np.asarray(ref.num_steps)[ok])
    np.testing.assert_array_equal(np.isfinite(out.state), np.isfinite(ref.state))
    fin = np.isfinite(np.asarray(ref.state))
    np.testing.assert_allclose(np.asarray(out.state)[fin], np.asarray(ref.state)[fin], atol=1e-7)
