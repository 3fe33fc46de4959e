"""The equations of motion written once, over an `ops` namespace.

Every formula of the still-air model (Eqs. 5 with the kinematics of Eqs.
2-3, the canopy kinematics of Eqs. 8-9, the aero curves and the stopping
events) is written here on scalars or elementwise arrays, with the few
non-arithmetic operations taken from `ops`:

* `parajax._ops.JAX`: `jax.numpy`. `vector_field`, the aero models'
  methods and the events are these functions, traced by JAX (so they are
  differentiable and vmappable, and run on any JAX device).
* `parajax._ops.numba_ops(dtype)`: `math` and plain selects, each function
  compiled by numba; the CPU ensemble integrator inlines them into its lane
  loops (parajax/_ensemble/lanes.py).

`build(ops)` returns the functions for one namespace. The two differ only
where a formula has an exactly equal form that suits its compiler better:
`alpha_over_sin(alpha, sin_alpha)` is alpha/sin(alpha), which JAX forms
with `sinc` (whose derivative is exact at alpha = 0) and numba as the
quotient with sin(alpha) = |cross-flow|/Vc already at hand (no libm call, so
the lane loop stays vectorised).
"""

from __future__ import annotations

import functools
import math
import types
import typing

from ._atan import ATAN_POLY

__all__ = ["DIVERGED", "SMALL_ALPHA", "build", "jax_equations", "numba_equations"]

# A member whose velocities or rates exceed this (in units of V0, V0/L) has
# left any physical regime; it is stopped and flagged `diverged`.
DIVERGED = 1e3

# Below this angle C_N/sin(alpha) is replaced by its value at the threshold,
# for models without a closed form (`normal_of` in `build`). The error this
# introduces in the normal force is O(SMALL_ALPHA * C_N), far below any
# solver tolerance.
SMALL_ALPHA = 1e-8

_TAN_PI_8 = math.tan(math.pi / 8)


@typing.no_type_check  # numba compiles these: no run-time type checks inside
def build(ops) -> types.SimpleNamespace:
    """The model's functions over `ops` (see the module docstring)."""
    c, jit, where, sqrt = ops.const, ops.jit, ops.where, ops.sqrt
    minimum, maximum, fabs = ops.minimum, ops.maximum, ops.abs
    tiny, alpha_vc_over_sin, vc_over_sin, interval, cell, fetch = (
        ops.tiny,
        ops.alpha_vc_over_sin,
        ops.vc_over_sin,
        ops.interval,
        ops.cell,
        ops.fetch,
    )
    power, cos_sin_turn, node = ops.power, ops.cos_sin_turn, ops.node
    poly = tuple(c(x) for x in ATAN_POLY)
    tan_pi_8, pi, pi_2, pi_4 = c(_TAN_PI_8), c(math.pi), c(math.pi / 2), c(math.pi / 4)
    one, two, half, zero = c(1.0), c(2.0), c(0.5), c(0.0)
    small_alpha = c(SMALL_ALPHA)
    p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10 = poly

    @jit
    def atan2_nonneg(cm, w):
        """arctan2(cm, w) for cm >= 0, in [0, pi], with arithmetic and selects
        only (parajax/_atan.py: the polynomial and its accuracy)."""
        aw = fabs(w)
        a = minimum(cm, aw)
        b = maximum(cm, aw)
        # atan(a/b), a/b in [0, 1]: directly below tan(pi/8), else
        # pi/4 + atan((a - b)/(a + b)), whose argument is in [-tan(pi/8), 0].
        hi = a > tan_pi_8 * b
        num = where(hi, a - b, a)
        den = where(hi, a + b, b)
        x = num / where(den > zero, den, one)
        z = x * x
        acc = (
            (
                (((((((p0 * z + p1) * z + p2) * z + p3) * z + p4) * z + p5) * z + p6) * z + p7) * z
                + p8
            )
            * z
            + p9
        ) * z + p10
        th = x * acc + where(hi, pi_4, zero)
        th = where(cm > aw, pi_2 - th, th)
        return where(w < zero, pi - th, th)

    # arctan2 itself where the compiler's is fast and vectorised (JAX), the
    # polynomial above where it would be a scalar libm call (numba)
    atan2 = atan2_nonneg if ops.atan2 is None else ops.atan2

    @jit
    def groups(k, i, r_c, r_ch, C_T0, weight):
        """The per-member constants of Eqs. 5: (s, 1/(2k), 1/(2i(1+r_c)),
        weight term of the velocity and of the rate equations, C_T0).
        s = 1/(1+r_c) places the canopy centroid; `weight` scales the
        weight coefficient (see `vector_field`)."""
        s = one / (one + r_c)
        inv2k = half / k
        inv2i = half / (i * (one + r_c))
        C_W = C_T0 * weight
        return s, inv2k, inv2i, C_W * inv2k, C_W * r_ch * inv2i, C_T0

    @jit
    def drive(k, i, r_c, r_ch):
        """(m_ch/m, m_ch L_c/I): how the air's acceleration, applied to the
        apparent mass at the canopy centroid, enters the velocity and rate
        equations (docs/wind.md, Eqs. W5-W6), in the groups of Eq. 6:
        m_ch/m = r_ch/(1 + r_ch), m_ch L_c/I = k r_ch/((1 + r_ch) i (1 + r_c))."""
        m_frac = r_ch / (one + r_ch)
        return m_frac, k * m_frac / (i * (one + r_c))

    @jit
    def canopy(u, v, w, p, q, s):
        """Canopy-centroid kinematics (Eqs. 8-9): (u_c, v_c, |cross-flow|,
        Vc^2, Vc, alpha)."""
        u_c = u - q * s
        v_c = v + p * s
        c2 = u_c * u_c + v_c * v_c
        # |cross-flow| with the smallest normal float under the root: value
        # and gradient stay finite at zero cross-flow (vertical descent),
        # with no branch. A double-`where` here is not safe under XLA on CPU:
        # it may recompute c2 inside several fused kernels, with and without
        # FMA contraction, so the two wheres can disagree and let the
        # placeholder through.
        cm = sqrt(c2 + tiny(c2))
        V2 = w * w + c2
        Vc = sqrt(V2)
        alpha = atan2(cm, w)
        return u_c, v_c, cm, V2, Vc, alpha

    def make_rates(normal, delta_C_T):
        """d y/d t* of Eqs. 5 for one aero model, given its (C_N/sin alpha) Vc
        (alpha, (|cross-flow|, Vc^2, Vc), aero) and C_T - C_T0 (alpha, aero)."""

        @jit
        def rates(u, v, w, p, q, e0, e1, e2, e3, g, aero):
            s, inv2k, inv2i, grav, pend, C_T0 = g
            # Normalising makes the dynamics independent of any drift in |quat|.
            nrm = one / sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
            q0, q1, q2, q3 = e0 * nrm, e1 * nrm, e2 * nrm, e3 * nrm
            # Gravity direction in body axes: earth z1 resolved in body axes,
            # (-sin theta, cos theta sin phi, cos theta cos phi).
            gx = two * (q1 * q3 - q0 * q2)
            gy = two * (q2 * q3 + q0 * q1)
            gz = one - two * (q1 * q1 + q2 * q2)
            u_c, v_c, cm, V2, Vc, alpha = canopy(u, v, w, p, q, s)
            # F_(x,y) = C_N Vc^2 (u_c, v_c)/sqrt(Vc^2 - w^2) = (C_N/sin alpha) Vc (u_c, v_c)
            gV = normal(alpha, (cm, V2, Vc), aero)
            F_x = gV * u_c
            F_y = gV * v_c
            C_T = C_T0 + delta_C_T(alpha, aero)
            du = -F_x * inv2k + grav * gx - q * w
            dv = -F_y * inv2k + grav * gy + p * w
            dw = -C_T * V2 * inv2k + grav * gz - p * v + q * u
            dp = -F_y * inv2i - pend * gy
            dq = F_x * inv2i + pend * gx
            # Quaternion kinematics, omega_body = (p, q, 0).
            dq0 = half * (-q1 * p - q2 * q)
            dq1 = half * (q0 * p - q3 * q)
            dq2 = half * (q0 * q + q3 * p)
            dq3 = half * (q1 * q - q2 * p)
            # Earth-axis position rates (Eq. 3): R (u, v, w).
            dx = (
                (one - two * (q2 * q2 + q3 * q3)) * u
                + two * (q1 * q2 - q0 * q3) * v
                + two * (q1 * q3 + q0 * q2) * w
            )
            dy = (
                two * (q1 * q2 + q0 * q3) * u
                + (one - two * (q1 * q1 + q3 * q3)) * v
                + two * (q2 * q3 - q0 * q1) * w
            )
            dz = gx * u + gy * v + gz * w
            return du, dv, dw, dp, dq, dq0, dq1, dq2, dq3, dx, dy, dz

        return rates

    @jit
    def alpha_out(u, v, w, p, q, s, cos_lo, cos_hi):
        """Whether alpha (Eq. 8) lies outside [lo, hi], given cos(lo) and
        cos(hi) (cos(lo) > 1 when there is no lower bound). alpha =
        arccos(w/Vc) is monotone in w/Vc on [0, pi], so no arctan2 is needed:
        alpha > hi <=> w < cos(hi) Vc and alpha < lo <=> w > cos(lo) Vc."""
        u_c = u - q * s
        v_c = v + p * s
        Vc = sqrt(u_c * u_c + v_c * v_c + w * w)
        return (w < cos_hi * Vc) | (w > cos_lo * Vc)

    # -- aero curves, (alpha, aero) with aero = (alpha0, C_Na, C_Ta) or, for
    # a table, (alpha0, the span's start, cells per unit alpha, the 8 rows
    # of cell coefficients: C_N's, then C_T - C_T(alpha0)'s);
    # the normal-force factors (C_N/sin alpha) Vc take the canopy's flow =
    # (|cross-flow|, Vc^2, Vc), where sin(alpha) = |cross-flow|/Vc; with
    # flow = (None, None, 1) they are C_N/sin(alpha) (`AbstractAero.cn_over_sin`).

    @jit
    def poly_C_N(alpha, aero):
        a0, C_Na = aero[0], aero[1]
        x = alpha / a0
        return a0 * C_Na * x * (x - one)

    @jit
    def poly_normal(alpha, flow, aero):
        # C_N/sin = C_Na (alpha/alpha0 - 1) alpha/sin(alpha), regular at 0
        return aero[1] * (alpha / aero[0] - one) * alpha_vc_over_sin(alpha, flow)

    @jit
    def poly_delta_C_T(alpha, aero):
        a0, C_Ta = aero[0], aero[2]
        x = alpha / a0
        return half * C_Ta * a0 * (x * x - one)

    @jit
    def linear_C_N(alpha, aero):
        return aero[1] * (alpha - aero[0])

    @jit
    def normal_angle(alpha, flow):
        """(a, Vc/sin a) for a curve with no closed form for C_N/sin alpha:
        the angle it is read at (alpha held at SMALL_ALPHA below it) and
        the factor its C_N(a) is multiplied by."""
        small = alpha < small_alpha
        a = where(small, small_alpha, alpha)
        return a, vc_over_sin(a, small, flow)

    def normal_of(C_N):
        """(C_N/sin alpha) Vc of a curve with no closed form for it, alpha
        held at SMALL_ALPHA below it."""

        @jit
        def normal(alpha, flow, aero):
            a, f = normal_angle(alpha, flow)
            return C_N(a, aero) * f

        return normal

    linear_normal = normal_of(linear_C_N)

    @jit
    def linear_delta_C_T(alpha, aero):
        return aero[2] * (alpha - aero[0])

    @jit
    def spline(x, y, m, xq):
        """The natural cubic spline through (x, y) with second derivatives m,
        at xq (the end cubics extrapolate)."""
        j = interval(x, xq)
        x0, x1 = x[j], x[j + 1]
        h = x1 - x0
        a = (x1 - xq) / h
        b = (xq - x0) / h
        return (
            a * y[j]
            + b * y[j + 1]
            + ((a * a * a - a) * m[j] + (b * b * b - b) * m[j + 1]) * (h * h) / c(6.0)
        )

    @jit
    def table_x(alpha, aero):
        """alpha in cells of a table from the start of its span."""
        return (alpha - aero[1]) * aero[2]

    @jit
    def cubic_cell(alpha, aero, c0, c1, c2, c3):
        """A curve resampled onto uniform cells (parajax/_aero.py,
        `TabulatedAero`): the cubic of alpha's cell, whose coefficients are
        the rows c0..c3, in the cell's coordinate t (the end cells
        extrapolate)."""
        x = table_x(alpha, aero)
        tab = aero[3]
        j = cell(x, tab)
        t = x - j
        return ((fetch(c3, j) * t + fetch(c2, j)) * t + fetch(c1, j)) * t + fetch(c0, j)

    @jit
    def table_C_N(alpha, aero):
        tab = aero[3]
        return cubic_cell(alpha, aero, tab[0], tab[1], tab[2], tab[3])

    table_normal = normal_of(table_C_N)

    @jit
    def table_delta_C_T(alpha, aero):
        tab = aero[3]
        return cubic_cell(alpha, aero, tab[4], tab[5], tab[6], tab[7])

    # -- moving air (docs/wind.md). The library's winds are functions of the
    # depth z1 and the time: each part below gives W, dW/dz1 and dW/dt at
    # the canopy centroid's depth z_c and time t, each as 3 earth components.

    @jit
    def canopy_depth(z, e0, e1, e2, e3, s):
        """z1 of the canopy centroid, x_c = pos - s R (0, 0, 1) (s = L_c/L)."""
        nrm2 = e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3
        return z - s * (one - two * (e1 * e1 + e2 * e2) / nrm2)

    @jit
    def power_wind(z, speed, h_ref, n, cos_hd, sin_hd, altitude0):
        """`PowerLawWind`: speed (h/h_ref)^n towards the heading (cos, sin),
        h = altitude0 - z; none at and below the ground."""
        h = altitude0 - z
        # (h/h_ref)^n with its argument kept positive, so that value and
        # slope are finite at and below the ground
        above = h > zero
        ratio = where(above, h, h_ref) / h_ref
        f = where(above, power(ratio, n), zero)
        # d f/d z = -d f/d h = -n f/h
        fz = -(f * n / (ratio * h_ref))
        a, b = speed * f, speed * fz
        return a * cos_hd, a * sin_hd, zero, b * cos_hd, b * sin_hd, zero

    @jit
    def table_wind(z, height, wind_x, wind_y, altitude0):
        """`TableWind`: (W_x1, W_y1) linear in h = altitude0 - z between the
        rows, constant beyond the ends (as numpy's interp)."""
        h = altitude0 - z
        j = interval(height, h)
        x0, x1 = height[j], height[j + 1]
        inside = (h >= height[0]) & (h <= height[-1])
        below = h < height[0]
        d = (h - x0) / (x1 - x0)
        wx0, wy0 = wind_x[j], wind_y[j]
        sx = where(inside, (wind_x[j + 1] - wx0) / (x1 - x0), zero)
        sy = where(inside, (wind_y[j + 1] - wy0) / (x1 - x0), zero)
        wx = where(below, wind_x[0], where(inside, wx0 + d * (wind_x[j + 1] - wx0), wind_x[-1]))
        wy = where(below, wind_y[0], where(inside, wy0 + d * (wind_y[j + 1] - wy0), wind_y[-1]))
        # d/dz = -d/dh
        return wx, wy, zero, -sx, -sy, zero

    @jit
    def gust_shape(s_in, amplitude, length, start):
        """`Gust`: the "1 - cos" profile at s_in (depth or time) and its
        slope: (amplitude/2 (1 - cos(2 pi s/length)), d/ds_in), zero
        outside 0 <= s <= length, s = s_in - start."""
        s = s_in - start
        inside = (s >= zero) & (s <= length)
        c, sn = cos_sin_turn(s / length)
        shape = half * amplitude * (one - c)
        slope = half * amplitude * (two * pi / length) * sn
        return where(inside, shape, zero), where(inside, slope, zero)

    c3, c4, c6, c7, c8, c10 = (c(x) for x in (3.0, 4.0, 6.0, 7.0, 8.0, 10.0))
    c12, c15, c18, c28, c30, c32 = (c(x) for x in (12.0, 15.0, 18.0, 28.0, 30.0, 32.0))
    c1_5, c2_5, c4_5 = c(1.5), c(2.5), c(4.5)

    @jit
    def quintic(tab, b, basis):
        """One component of `series_wind` in its cell: (W, dW/dt) from the
        entries at b (the cell's first node) and b + 9 (its second), with
        the basis (values, slopes, second derivatives, then their rates)
        scaled to the grid's step."""
        e0, e1, s0, s1, a0, a1, de1, ds0, ds1, da0, da1 = basis
        p, m, q = tab[b], tab[b + 3], tab[b + 6]
        P, M, Q = tab[b + 9], tab[b + 12], tab[b + 15]
        w = e0 * p + e1 * P + s0 * m + s1 * M + a0 * q + a1 * Q
        d = de1 * (P - p) + ds0 * m + ds1 * M + da0 * q + da1 * Q
        return w, d

    @jit
    def series_wind(t, t_start, step, tab):
        """`TimeSeriesWind`: the quintic Hermite interpolant in time of a wind
        given on the uniform grid t_start + k step (k = 0 .. n - 1) by its
        values and first and second derivatives, tab = (W, dW/dt, d2W/dt2,
        each x1, y1, z1) node after node (9 n entries). Returns W and dW/dt
        at t (6 values), continuous in t; beyond the grid's ends the wind
        keeps its end value and its rate is zero."""
        n = tab.shape[0] // 9
        x = (t - t_start) / step
        last = c(n - 1)
        xc = minimum(maximum(x, zero), last)
        j = node(xc, n)
        u = xc - c(j)
        inside = (x >= zero) & (x <= last)
        u2 = u * u
        u3 = u2 * u
        v = one - u
        # the quintic Hermite basis on [0, 1] for the values (e0, e1), the
        # slopes (s0, s1, times step) and the second derivatives (a0, a1,
        # times step^2), and their derivatives in u (d...)
        e1 = u3 * (c10 - c15 * u + c6 * u2)
        e0 = one - e1
        s0 = u * (one + u2 * (-c6 + c8 * u - c3 * u2))
        s1 = u3 * (-c4 + c7 * u - c3 * u2)
        a0 = half * u2 * v * v * v
        a1 = half * u3 * v * v
        de1 = c30 * u2 * v * v
        ds0 = one + u2 * (-c18 + c32 * u - c15 * u2)
        ds1 = u2 * (-c12 + c28 * u - c15 * u2)
        da0 = u * (one + u * (-c4_5 + c6 * u - c2_5 * u2))
        da1 = u2 * (c1_5 - c4 * u + c2_5 * u2)
        basis = (e0, e1, step * s0, step * s1, step * step * a0, step * step * a1, de1 / step,
                 ds0, ds1, step * da0, step * da1)  # fmt: skip
        b = 9 * j
        w0, d0 = quintic(tab, b, basis)
        w1, d1 = quintic(tab, b + 1, basis)
        w2, d2 = quintic(tab, b + 2, basis)
        return w0, w1, w2, where(inside, d0, zero), where(inside, d1, zero), where(inside, d2, zero)

    @jit
    def wind_accels(W, Wz, Wt, vz):
        """(A, Wdot) of a wind of depth and time only: the air's acceleration
        A = dW/dt + W_z1 dW/dz1 and the rate met by the canopy centroid,
        Wdot = A + v_z1 dW/dz1, v_z1 the earth z1 of its velocity relative
        to the air (docs/wind.md)."""
        A0 = Wt[0] + W[2] * Wz[0]
        A1 = Wt[1] + W[2] * Wz[1]
        A2 = Wt[2] + W[2] * Wz[2]
        return (A0, A1, A2), (A0 + vz * Wz[0], A1 + vz * Wz[1], A2 + vz * Wz[2])

    @jit
    def rotation(q0, q1, q2, q3):
        """The body -> earth rotation R of a normalised quaternion, as rows."""
        return (
            (one - two * (q2 * q2 + q3 * q3), two * (q1 * q2 - q0 * q3), two * (q1 * q3 + q0 * q2)),
            (two * (q1 * q2 + q0 * q3), one - two * (q1 * q1 + q3 * q3), two * (q2 * q3 - q0 * q1)),
            (two * (q1 * q3 - q0 * q2), two * (q2 * q3 + q0 * q1), one - two * (q1 * q1 + q2 * q2)),
        )

    @jit
    def air_terms(R, A, Wdot, m_frac, mom):
        """The terms moving air adds to the rates of Eqs. 5 (docs/wind.md,
        Eqs. W5-W6), R the body -> earth rotation (R[i][j]):
        d(u, v, w) += m_frac R^T A - R^T Wdot, d(p, q) += mom (A_y, -A_x)_body."""
        Ab0 = R[0][0] * A[0] + R[1][0] * A[1] + R[2][0] * A[2]
        Ab1 = R[0][1] * A[0] + R[1][1] * A[1] + R[2][1] * A[2]
        Ab2 = R[0][2] * A[0] + R[1][2] * A[1] + R[2][2] * A[2]
        Wb0 = R[0][0] * Wdot[0] + R[1][0] * Wdot[1] + R[2][0] * Wdot[2]
        Wb1 = R[0][1] * Wdot[0] + R[1][1] * Wdot[1] + R[2][1] * Wdot[2]
        Wb2 = R[0][2] * Wdot[0] + R[1][2] * Wdot[1] + R[2][2] * Wdot[2]
        return (
            m_frac * Ab0 - Wb0,
            m_frac * Ab1 - Wb1,
            m_frac * Ab2 - Wb2,
            mom * Ab1,
            -(mom * Ab0),
        )

    def make_wind_rates(normal, delta_C_T):
        """d y/d t* in moving air for one aero model: the rates of
        `make_rates` plus the air's terms, for a wind of depth and time
        given at the canopy centroid as W, dW/dz1, dW/dt (each 3 earth
        components); drive = (m_frac, mom) of `apparent_mass_drive`."""
        still = make_rates(normal, delta_C_T)

        @jit
        def rates(u, v, w, p, q, e0, e1, e2, e3, g, aero, W, Wz, Wt, drive):
            d = still(u, v, w, p, q, e0, e1, e2, e3, g, aero)
            s = g[0]
            nrm = one / sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
            q0, q1, q2, q3 = e0 * nrm, e1 * nrm, e2 * nrm, e3 * nrm
            R = rotation(q0, q1, q2, q3)
            # earth z1 of the canopy's velocity relative to the air, R (u_c, v_c, w)
            vz = R[2][0] * (u - q * s) + R[2][1] * (v + p * s) + R[2][2] * w
            A, Wdot = wind_accels(W, Wz, Wt, vz)
            a = air_terms(R, A, Wdot, drive[0], drive[1])
            return (
                d[0] + a[0],
                d[1] + a[1],
                d[2] + a[2],
                d[3] + a[3],
                d[4] + a[4],
                d[5],
                d[6],
                d[7],
                d[8],
                d[9] + W[0],
                d[10] + W[1],
                d[11] + W[2],
            )

        return rates

    return types.SimpleNamespace(
        ops=ops,
        atan2_nonneg=atan2_nonneg,
        groups=groups,
        drive=drive,
        canopy=canopy,
        make_rates=make_rates,
        alpha_out=alpha_out,
        spline=spline,
        normal_angle=normal_angle,
        cubic_cell=cubic_cell,
        table_x=table_x,
        canopy_depth=canopy_depth,
        power_wind=power_wind,
        table_wind=table_wind,
        gust_shape=gust_shape,
        series_wind=series_wind,
        wind_accels=wind_accels,
        rotation=rotation,
        air_terms=air_terms,
        make_wind_rates=make_wind_rates,
        aero={
            "polynomial": (poly_C_N, poly_normal, poly_delta_C_T),
            "linear": (linear_C_N, linear_normal, linear_delta_C_T),
            "table": (table_C_N, table_normal, table_delta_C_T),
        },
    )


@functools.cache
def jax_equations() -> types.SimpleNamespace:
    """`build` over `jax.numpy`."""
    from ._ops import JAX

    return build(JAX)


@functools.cache
def numba_equations(dtype) -> types.SimpleNamespace:
    """`build` over numba for float dtype `dtype`."""
    from ._ops import numba_ops

    return build(numba_ops(dtype))
