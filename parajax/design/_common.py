"""Small helpers shared by the modules of `parajax.design` (see docs/design.md)."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._toml import TomlKeyError


def as_float(x: ArrayLike | Sequence[ArrayLike]) -> Array:
    """`x` as a floating-point JAX array (float64 with parajax's configuration)."""
    return jnp.asarray(x, dtype=float)


class DesignSpecError(TomlKeyError):
    """A design spec that cannot be used. ``str(err)`` is one line:
    ``FILE:LINE: key 'x': message`` for a spec file, ``key 'x': message`` for a
    spec given as data (`objective_from_spec`)."""


def spec_error(key: str | None, message: str, line_key: str | None = None) -> DesignSpecError:
    """An error of the spec's key `key`, not yet placed in a file (`load_spec` does)."""
    return DesignSpecError(None, 0, key, message, line_key)
