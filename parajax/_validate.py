"""Construction-time validation helpers.

Checks run only on concrete values: inside `jit`/`grad`/`vmap` the fields are
tracers, and the checks are skipped (the traced path reports failures as
result codes instead, never as exceptions from deep inside JAX).
"""

from __future__ import annotations

import math

import jax
import numpy as np


def is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _values(x):
    return np.asarray(x, dtype=float)


def check_finite(name: str, x) -> None:
    if not is_concrete(x):
        return
    v = _values(x)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {_show(v[~np.isfinite(v)])}")


def check_range(
    name: str,
    x,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> None:
    """Raise ValueError naming `name` and the allowed range if any value of x is outside."""
    if not is_concrete(x):
        return
    v = _values(x)
    check_finite(name, v)
    ok = np.ones(v.shape, bool)
    ok &= (v > lo) if lo_open else (v >= lo)
    ok &= (v < hi) if hi_open else (v <= hi)
    if not np.all(ok):
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        rng = f"{lb}{_num(lo)}, {_num(hi)}{rb}"
        bad = v[~ok]
        raise ValueError(f"{name} must be in {rng}{unit}, got {_show(bad)}")


def _num(x: float) -> str:
    if x == math.inf:
        return "inf"
    if x == -math.inf:
        return "-inf"
    return f"{x:g}"


def _show(bad: np.ndarray) -> str:
    bad = np.atleast_1d(bad)
    if bad.size == 1:
        return f"{bad[0]:g}"
    return f"{bad.size} bad values, e.g. {bad[0]:g}"
