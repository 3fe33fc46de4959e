"""Float64 physics by default (README, "Float64 by default").

A user in a fresh session gets the accurate answer without touching JAX's
configuration. Importing this module turns on JAX's 64-bit mode; the physics
(`_aero.py`, which every System imports) imports it first, and
`parajax/__init__.py` calls `enable_x64` before it loads any public name, so
the switch is made before parajax builds its first array, whichever way in.
`import parajax` alone (and the command line's `--help`) does not load JAX.
"""

from __future__ import annotations

import jax


def enable_x64() -> None:
    """Turn on JAX's 64-bit mode; safe to call more than once."""
    jax.config.update("jax_enable_x64", True)


enable_x64()
