"""The polynomial of the vectorisable arctan2 of the angle of attack
(`atan2_nonneg` in parajax/_equations.py).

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

import numpy as np

__all__ = ["ATAN_POLY"]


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
