"""A vectorisable arctan2 for the angle of attack.

XLA on CPU lowers `arctan2` to a scalar libm call: 22 ns per element, against
about 1 ns for a multiply or a square root (one 2^20-element op, single
thread; benchmarks/README.md). The angle of attack alpha = arctan2(c, w),
c = |cross-flow| >= 0, is evaluated in every vector-field call, so it was a
quarter of a lane-iteration of the fast ensemble integrator.

Here arctan on |x| <= tan(pi/8) is x times a degree-10 polynomial in x^2,
fitted at import time by least squares on Chebyshev nodes (relative error
<= 5e-16 against numpy's arctan, checked in tests/test_ensemble.py), and the
reduction to that interval is exact arithmetic plus selects. It is smooth
inside each branch, so autodiff through it gives arctan2's derivatives to
roundoff (also tested).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

__all__ = ["atan2_nonneg"]


def _fit_atan_poly(deg: int = 10, nodes: int = 2000) -> tuple[float, ...]:
    zmax = math.tan(math.pi / 8) ** 2
    s = np.cos(np.pi * (np.arange(nodes) + 0.5) / nodes)
    z = 0.5 * (s + 1.0) * zmax
    x = np.sqrt(z)
    g = np.arctan(x) / x  # z > 0 at every Chebyshev node
    cheb = np.polynomial.Chebyshev.fit(s, g, deg, domain=[-1.0, 1.0])
    # as a power series in z (s = 2 z / zmax - 1); highest power first
    in_z = cheb.convert(kind=np.polynomial.Polynomial)(np.polynomial.Polynomial([-1.0, 2.0 / zmax]))
    return tuple(float(c) for c in in_z.coef[::-1])


ATAN_POLY = _fit_atan_poly()
_TAN_PI_8 = math.tan(math.pi / 8)


def atan2_nonneg(c, w):
    """arctan2(c, w) for c >= 0, in [0, pi], with vector arithmetic only."""
    aw = jnp.abs(w)
    a = jnp.minimum(c, aw)
    b = jnp.maximum(c, aw)
    # atan(a/b), a/b in [0, 1]: directly below tan(pi/8), else
    # pi/4 + atan((a - b)/(a + b)), whose argument is in [-tan(pi/8), 0].
    hi = a > _TAN_PI_8 * b
    num = jnp.where(hi, a - b, a)
    den = jnp.where(hi, a + b, b)
    x = num / jnp.where(den > 0, den, 1.0)
    z = x * x
    acc = ATAN_POLY[0]
    for coef in ATAN_POLY[1:]:
        acc = acc * z + coef
    th = x * acc + jnp.where(hi, math.pi / 4, 0.0)
    th = jnp.where(c > aw, math.pi / 2 - th, th)
    return jnp.where(w < 0, math.pi - th, th)
