"""The JAX kernel's vector field on a structure-of-arrays state (12, lanes):
the library's `vector_field`, vmapped over lanes."""

from __future__ import annotations

import jax

from .._dynamics import vector_field

__all__ = ["lane_vector_field"]


def lane_vector_field(system, axes):
    """`vector_field` over lanes; `axes` gives the system leaves' lane axes."""
    f = jax.vmap(vector_field, in_axes=(None, 1, axes), out_axes=1)
    return lambda y: f(0.0, y, system)
