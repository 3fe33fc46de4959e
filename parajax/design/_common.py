"""Small helpers shared by the modules of `parajax.design` (see docs/design.md)."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike


def as_float(x: ArrayLike | Sequence[ArrayLike]) -> Array:
    """`x` as a floating-point JAX array (float64 with parajax's configuration)."""
    return jnp.asarray(x, dtype=float)


def show_value(v) -> str:
    """repr of a user value for a one-line message, cut to 40 characters.

    An integer too long to print usefully is described by its digit count.
    """
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**20:
        return f"an integer of {len(str(abs(v)))} digits"
    try:
        s = repr(v)
    except (RecursionError, ValueError):  # a deeply nested value, a huge int
        s = f"a {type(v).__name__}"
    return s if len(s) <= 40 else s[:37] + "..."
