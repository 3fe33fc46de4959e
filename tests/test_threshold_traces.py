"""The threshold search's solves compile once per padded (power-of-two) batch
size class: checked with `eqx.debug.assert_max_traces` on the padding and
with a trace counter (JAX's tracing events) on the library's own solves."""

import equinox as eqx
import jax
import jax.monitoring
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import traces

import parajax as pj
from parajax._threshold import make_solvers
from parajax._threshold.functional import flat_system, padded


@pytest.fixture(scope="module")
def basic():
    return pj.presets.white_wolf()


def batch(system, n, s=0.2):
    return flat_system(system, n), np.full(n, s), np.tile([-1.0, 0.0, 0.0, 0.0], (n, 1))


def test_padding_traces_once_per_power_of_two_and_keeps_values(basic):
    def fn(system, s, d):
        return s * d[:, 0] + system.k

    counted = eqx.filter_jit(eqx.debug.assert_max_traces(fn, max_traces=2))
    wrapped = padded(counted)
    for n in (3, 4, 3, 5, 8, 6, 7):  # size classes 4 and 8
        sys_n, s, d = batch(basic, n, s=0.1 * np.arange(1, n + 1))
        out = wrapped(sys_n, s, d)
        assert out.shape == (n,)
        np.testing.assert_allclose(out, fn(sys_n, jnp.asarray(s), jnp.asarray(d)))
    assert eqx.debug.get_num_traces(counted) == 2


def test_functional_solve_compiles_once_per_size_class(basic):
    solvers = make_solvers()
    args = (1, 21, 1e-8, 1e-10, 10_000)  # mode, n_late, rtol, atol, max_steps
    for sizes in ((3, 4, 3), (5, 8, 6)):
        with traces() as seen:
            for i, n in enumerate(sizes):
                sys_n, s, d = batch(basic, n)
                T = jnp.asarray(5.0 + i)  # a new horizon is a new value, not a new trace
                f, dfs, _ = solvers.functional_jvp(sys_n, s, d, None, T, *args)
                assert f.shape == dfs.shape == (n,)
                assert np.all(np.isfinite(dfs))
        assert seen["functional_jvp_batch"] == 1, (sizes, dict(seen))


def test_jacobian_solve_compiles_once_per_size_class(basic):
    solvers = make_solvers()
    with traces() as seen:
        for n in (1, 2):  # one size class
            sys_n, s, d = batch(basic, n)
            D = np.zeros((n, 4, 1))
            D[:, 1, 0] = 1.0
            T = jnp.full(n, 5.0)
            _, dfs, dth, dc = solvers.functional_jacobian(
                sys_n, s, d, D, T, 1, 21, 1e-8, 1e-10, 10_000, True
            )
            assert dc.shape == (n, 1) and np.all(np.isfinite(dfs))
            assert jax.tree_util.tree_leaves(dth)
    assert seen["functional_jacobian_batch"] == 1, dict(seen)


def test_classification_compiles_once_per_size_class(basic):
    solvers = make_solvers(fast=True)
    for sizes in ((3, 4), (6, 5)):
        with traces() as seen:
            for n in sizes:
                sys_n, s, d = batch(basic, n)
                motion = solvers.classify(sys_n, s, d, 10.0, 21, 1e-8, 1e-10, 10_000)
                assert np.shape(motion) == (n,)
        assert seen["disturbed_state"] == 1 and seen["classify"] == 1, (sizes, dict(seen))
