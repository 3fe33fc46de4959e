"""Float64 physics by default (README, "Float64 by default").

A user in a fresh session gets the accurate answer without touching JAX's
configuration. `parajax/__init__.py` calls `enable_x64` before it loads any
public name, so the switch is made before parajax builds its first array.
"""

from __future__ import annotations


def enable_x64() -> None:
    """Turn on JAX's 64-bit mode; safe to call more than once."""
    import jax

    jax.config.update("jax_enable_x64", True)
