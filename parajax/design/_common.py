"""Small helpers shared by the modules of `parajax.design` (see docs/design.md)."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._toml import KeyLines, TomlKeyError


def as_float(x: ArrayLike | Sequence[ArrayLike]) -> Array:
    """`x` as a floating-point JAX array (float64 with parajax's configuration)."""
    return jnp.asarray(x, dtype=float)


class DesignSpecError(TomlKeyError):
    """A design spec that cannot be used. ``str(err)`` is one line:
    ``FILE:LINE: key 'x': message`` for a spec file, ``key 'x': message`` for a
    spec given as data (`objective_from_spec`).

    `line_path`, where given, is the key path whose line the error points at,
    as the TOML text names it (``("design", "payload.mass")`` for a quoted
    key), instead of the dotted `key`."""

    def __init__(self, path, line, key, message, line_key=None, line_path=None):
        super().__init__(path, line, key, message, line_key)
        self.line_path = line_path

    def at(self, path: str, keys: KeyLines) -> DesignSpecError:
        if self.line_path is None:
            return super().at(path, keys)
        line = keys.line_of(tuple(self.line_path))
        return type(self)(path, line, self.key, self.message, self.line_key, self.line_path)


def spec_error(
    key: str | None,
    message: str,
    line_key: str | None = None,
    line_path: tuple[str, ...] | None = None,
) -> DesignSpecError:
    """An error of the spec's key `key`, not yet placed in a file (`load_spec`
    does), at the line of `line_path` where given."""
    return DesignSpecError(None, 0, key, message, line_key, line_path)
