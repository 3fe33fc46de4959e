"""Every "compiles once" claim of the library, counted: the ensemble's
power-of-two buckets, the linearisation's one compile per batch shape and the
jitted classification (the threshold size classes are in
tests/test_threshold_traces.py, the design grid and optimiser in
tests/test_design.py)."""

import functools

import jax
import jax.monitoring
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import traces

import parajax as pj
from parajax import _linear
from parajax._ensemble import bucket_size, driver


def compiled(fn):
    """Entries in the compilation cache of an `eqx.filter_jit` function (the
    size of its underlying `jax.jit` cache); fails if `fn` is not jitted."""
    return fn._cached._cache_size()


@pytest.fixture(scope="module")
def basic():
    return pj.presets.white_wolf()


def disturbed(system, n, seed):
    """n initial states, each pitched by its own angle (so members differ)."""
    theta = np.random.default_rng(seed).uniform(0.05, 0.3, n)
    return np.asarray(pj.disturb(system, pitch=jnp.asarray(theta)))


def test_ensemble_sizes_in_one_bucket_compile_once(basic, monkeypatch):
    """3, 5, 7 and 8 members share the 64-lane bucket: one compile of the
    JAX kernel; 65 members fall in the 128-lane bucket: exactly one more.
    (The numba lanes compile once per aero model and dtype, whatever the
    size: tests/test_lanes.py checks their disk cache.)"""
    assert {bucket_size(m) for m in (3, 5, 7, 8)} == {64} and bucket_size(65) == 128
    # a fresh cache of compiled kernels, so the count starts from zero whatever
    # ran before in this process
    fresh = functools.lru_cache(maxsize=None)(driver._compiled.__wrapped__)
    monkeypatch.setattr(driver, "_compiled", fresh)
    ts = np.linspace(0.0, 2.0, 5)
    kw = dict(ts=ts, rtol=1e-6, atol=1e-8, backend="jax")
    with traces() as seen:
        for seed, n in enumerate((3, 5, 7, 8)):
            traj = pj.simulate_ensemble(basic, disturbed(basic, n, seed), 2.0, **kw)
            assert traj.state.shape == (n, 5, 12)
            assert np.all(np.asarray(traj.result) == 0)
    assert seen["run"] == 1, dict(seen)
    assert fresh.cache_info().currsize == 1
    with traces() as seen:
        traj = pj.simulate_ensemble(basic, disturbed(basic, 65, 9), 2.0, **kw)
        assert traj.state.shape == (65, 5, 12)
        pj.simulate_ensemble(basic, disturbed(basic, 100, 10), 2.0, **kw)  # same bucket
    assert seen["run"] == 1, dict(seen)


def test_linearize_compiles_once_per_batch_shape(basic):
    """Systems that differ only in their numbers share one compile per batch
    shape (every physical value is an array leaf, none is static); a (3,)
    batch and a (3, 1) batch flatten to the same three members."""

    def batch(scale):
        return jax.tree_util.tree_map(lambda x: x * jnp.asarray(scale), basic)

    before = compiled(_linear._linearize_vmap)
    with traces() as seen:
        first = pj.linearize(batch(np.array([1.0, 1.01, 1.02])))
    assert seen["_linearize_one"] <= 1, dict(seen)  # 0 if this shape was compiled before
    after = compiled(_linear._linearize_vmap)
    assert after - before <= 1 and after >= 1
    with traces() as seen:
        second = pj.linearize(batch(np.array([0.97, 1.03, 1.05])))
        column = pj.linearize(batch(np.array([[1.07], [1.1], [0.93]])))
    assert seen["_linearize_one"] == 0, dict(seen)
    assert compiled(_linear._linearize_vmap) == after
    assert column.longitudinal_eigenvalues.shape == (3, 1, 4)
    assert not np.allclose(first.longitudinal_eigenvalues, second.longitudinal_eigenvalues)


def test_classify_compiles_once_for_trajectories_of_one_shape(basic):
    """The jitted classification traces once for trajectories that differ only
    in their values."""
    ts = np.linspace(0.0, 3.0, 7)
    trajs = [
        pj.simulate_ensemble(basic, disturbed(basic, 3, seed), 3.0, ts=ts, rtol=1e-6, atol=1e-8)
        for seed in (0, 1, 2)
    ]
    with traces() as seen:
        pj.classify(trajs[0])
    assert seen["classify"] <= 1, dict(seen)  # 0 if this shape was compiled before
    size = compiled(pj.classify)
    assert size >= 1
    with traces() as seen:
        motions = [np.asarray(pj.classify(t).motion) for t in trajs[1:]]
    assert seen["classify"] == 0, dict(seen)
    assert compiled(pj.classify) == size
    assert all(m.shape == (3,) for m in motions)
