"""Broadcasting helpers for pytrees with leading batch axes.

A leaf may have trailing "core" axes that are not batch axes (the rows of a
tabulated aero model). `core_ndims(tree)` gives, for every array leaf, how
many trailing axes are core; a Module that has core axes subclasses
`AbstractBatched` and returns a pytree of ints of its own structure from
`core_ndims()`.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


class AbstractBatched(eqx.Module):
    """A Module whose array leaves may carry trailing core (non-batch) axes."""

    @abc.abstractmethod
    def core_ndims(self):
        """Pytree of ints, one per array leaf in leaf order: its trailing core axes."""


def core_ndims(tree):
    """Pytree of ints (one per array leaf): trailing non-batch axes."""
    if isinstance(tree, AbstractBatched):
        return tree.core_ndims()
    return jax.tree_util.tree_map(lambda x: 0, eqx.filter(tree, eqx.is_array))


def _pairs(tree):
    arrays, _ = eqx.partition(tree, eqx.is_array)
    leaves = jax.tree_util.tree_leaves(arrays)
    cores = jax.tree_util.tree_leaves(core_ndims(tree))
    if len(cores) != len(leaves):  # defensive: fall back to scalars
        cores = [0] * len(leaves)
    return leaves, cores


def tree_batch_shape(tree) -> tuple[int, ...]:
    """Broadcast shape of the leading (batch) axes of every array leaf."""
    leaves, cores = _pairs(tree)
    shapes = [tuple(x.shape[: x.ndim - c]) for x, c in zip(leaves, cores)]
    return tuple(np.broadcast_shapes(*shapes)) if shapes else ()


def _map_with_core(fn, tree):
    arrays, static = eqx.partition(tree, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(arrays)
    _, cores = _pairs(tree)
    new = [fn(x, c) for x, c in zip(leaves, cores)]
    return eqx.combine(jax.tree_util.tree_unflatten(treedef, new), static)


def flatten_batch(tree, shape):
    """Broadcast to `shape`, then merge those axes into one of size prod(shape)."""
    shape = tuple(shape)
    n = int(np.prod(shape)) if shape else 1

    def fl(x, c):
        core = tuple(x.shape[x.ndim - c :])
        return jnp.broadcast_to(x, shape + core).reshape((n,) + core)

    return _map_with_core(fl, tree)


def unflatten_batch(tree, shape):
    """Split the leading axis of every array leaf into `shape`."""

    def un(x):
        return x.reshape(tuple(shape) + x.shape[1:]) if eqx.is_array(x) else x

    return jax.tree_util.tree_map(un, tree)
