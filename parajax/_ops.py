"""The two `ops` namespaces over which `parajax._equations` is written.

`JAX` is `jax.numpy` (the library's differentiable path). `numba_ops(dtype)`
is `math` and plain selects, every function compiled by numba for one float
dtype, its constants of that dtype (so a float32 kernel stays float32).
numba is imported only when that namespace is first asked for.
"""

from __future__ import annotations

import functools
import types
import typing

import jax.numpy as jnp
import numpy as np

__all__ = ["JAX", "numba_ops"]


def _interval_jax(x, xq):
    return jnp.clip(jnp.searchsorted(x, xq, side="right") - 1, 0, x.shape[0] - 2)


def _cell_jax(x, tab):
    return jnp.clip(jnp.floor(x), 0, tab[0].shape[-1] - 1).astype(jnp.int32)


def _node_jax(x, n):
    return jnp.clip(jnp.floor(x), 0, n - 2).astype(jnp.int32)


JAX = types.SimpleNamespace(
    name="jax",
    const=lambda x: x,  # a Python float: weakly typed, takes the state's dtype
    jit=lambda f: f,
    where=jnp.where,
    sqrt=jnp.sqrt,
    minimum=jnp.minimum,
    maximum=jnp.maximum,
    abs=jnp.abs,
    atan2=jnp.arctan2,
    tiny=lambda x: jnp.finfo(jnp.result_type(x)).tiny,
    # alpha Vc/sin(alpha) and Vc/sin(alpha) from alpha (sinc's derivative is
    # exact at 0); flow = (|cross-flow|, Vc^2, Vc), of which numba uses the first two
    alpha_vc_over_sin=lambda alpha, flow: flow[2] / jnp.sinc(alpha / jnp.pi),
    vc_over_sin=lambda alpha, small, flow: flow[2] / jnp.sin(alpha),
    interval=_interval_jax,
    # the cell holding x (cells of unit width from 0) of a table's rows
    # `tab`, clamped to its cells, and a row's entry in that cell
    cell=_cell_jax,
    fetch=lambda row, j: row[j],
    # the interval [j, j + 1] of a uniform grid of n nodes (0 .. n - 1) that
    # holds x (x clamped to the grid first), as an integer
    node=_node_jax,
    # x^n for x > 0 as exp(n log x): its gradient in x and n is finite
    power=lambda x, n: jnp.exp(n * jnp.log(x)),
    # (cos, sin) of 2 pi u, a turn's fraction u (numba: for u in [0, 1])
    cos_sin_turn=lambda u: (jnp.cos(2 * jnp.pi * u), jnp.sin(2 * jnp.pi * u)),
)


@functools.cache
@typing.no_type_check  # numba compiles these: no run-time type checks inside
def numba_ops(dtype) -> types.SimpleNamespace:
    """The numba namespace for float dtype `dtype` (numpy float32 or float64)."""
    import math

    import numba

    ftype = np.dtype(dtype).type
    tiny = ftype(np.finfo(ftype).tiny)
    jit = numba.njit(inline="always")

    @jit
    def where(cond, a, b):
        return a if cond else b

    @jit
    def minimum(a, b):
        return a if a < b else b

    @jit
    def maximum(a, b):
        return a if a > b else b

    @jit
    def fabs(a):
        return abs(a)

    @jit
    def tiny_of(x):
        return tiny

    @jit
    def alpha_vc_over_sin(alpha, flow):
        # sin(alpha) = |cross-flow|/Vc
        return alpha * flow[1] / flow[0]

    @jit
    def vc_over_sin(alpha, small, flow):
        # sin(alpha) = alpha to roundoff where alpha is held at SMALL_ALPHA
        return flow[2] / alpha if small else flow[1] / flow[0]

    @jit
    def interval(x, xq):
        j = np.searchsorted(x, xq, side="right") - 1
        return min(max(j, 0), x.shape[0] - 2)

    n_lo = ftype(0.0)

    @jit
    def find_cell(x, n):
        """The cell holding x (as `cell` of the JAX namespace), as a float:
        truncation of the clamped value is its floor (it is >= 0); a NaN x
        gives cell 0 (the maximum's select) and stays NaN through t."""
        return ftype(np.int32(min(maximum(x, n_lo), ftype(n - 1))))

    # The lanes read a table's cell coefficients in a loop of their own (a
    # gather inside a lane loop keeps LLVM from vectorising it where gathers
    # are slow): the curves get `tab` = (the 8 coefficients of the cell the
    # lane found by `find_cell`, that cell), so `cell` and `fetch` read them.
    @jit
    def cell(x, tab):
        return tab[8]

    @jit
    def node(x, n):
        # truncation of a clamped x >= 0 is its floor
        return min(max(int(x), 0), n - 2)

    @jit
    def fetch(row, j):
        return row

    f = ftype
    c0, c1, c2, c4 = f(0.0), f(1.0), f(2.0), f(4.0)
    half_pi = f(math.pi / 2)
    # Taylor coefficients of sin and cos to r^15 and r^16: on |r| <= pi/4
    # the first terms left out are below 5e-17 of 1
    s_k = tuple(f((-1) ** k / math.factorial(2 * k + 1)) for k in range(1, 8))
    c_k = tuple(f((-1) ** k / math.factorial(2 * k)) for k in range(1, 9))

    @jit
    def cos_sin_turn(u):
        """(cos, sin) of 2 pi u for u in [0, 1] (clamped), with arithmetic
        and selects only, so a lane loop stays vectorised: 2 pi u = pi +
        n pi/2 + r, n the nearest quarter turn, |r| <= pi/4."""
        w = c4 * min(maximum(u, c0), c1) - c2
        n = where(w > f(1.5), c2, where(w > f(0.5), c1, where(w < f(-1.5), -c2,
                  where(w < f(-0.5), -c1, c0))))  # fmt: skip
        r = (w - n) * half_pi
        z = r * r
        sr = s_k[6]
        for k in range(5, -1, -1):
            sr = sr * z + s_k[k]
        sr = r + r * z * sr
        cr = c_k[7]
        for k in range(6, -1, -1):
            cr = cr * z + c_k[k]
        cr = c1 + z * cr
        # cos and sin of n pi/2 + r, then of pi more (both negated)
        cn = where(n == c0, cr, where(n == c1, -sr, where(n == -c1, sr, -cr)))
        sn = where(n == c0, sr, where(n == c1, cr, where(n == -c1, -cr, -sr)))
        return -cn, -sn

    power = _power(ftype, where, minimum, maximum)

    return types.SimpleNamespace(
        name=f"numba-{np.dtype(dtype).name}",
        const=ftype,
        jit=jit,
        where=where,
        sqrt=math.sqrt,
        minimum=minimum,
        maximum=maximum,
        abs=fabs,
        atan2=None,
        tiny=tiny_of,
        alpha_vc_over_sin=alpha_vc_over_sin,
        vc_over_sin=vc_over_sin,
        interval=interval,
        cell=cell,
        fetch=fetch,
        node=node,
        find_cell=find_cell,
        # exp(n log x) as the JAX namespace's, in arithmetic (a lane loop
        # stays vectorised; libm's pow is a scalar call per lane)
        power=power,
        cos_sin_turn=cos_sin_turn,
    )


@typing.no_type_check  # numba compiles these: no run-time type checks inside
def _power(ftype, where, minimum, maximum):
    """x^n = exp(n log x) for float type `ftype`, with arithmetic, selects
    and bit casts only, so that LLVM vectorises a lane loop that calls it.
    log is fdlibm's (e_log.c: x = m 2^k, m in [sqrt(1/2), sqrt(2)), log m
    from s = (m - 1)/(m + 1) by its minimax polynomial in s^2), exp is
    Cody and Waite's reduction y = k log 2 + r, |r| <= log(2)/2, with the
    Taylor polynomial of exp(r) to r^13 (the first term left out is below
    5e-18 of 1) and 2^k formed in two halves (so that 2^k may be
    subnormal). Both lie within an ulp or two of libm's; the integers go
    through the floating-point magic-number trick, as AVX2 has no vector
    conversion between float64 and int64. log x is NaN for x < 0 or NaN,
    -inf at 0 and inf at inf."""
    import math

    import numba
    from numba.extending import intrinsic

    f = ftype
    fi = np.finfo(ftype)
    wide = fi.bits == 64
    nb_f = numba.from_dtype(np.dtype(ftype))
    nb_i = numba.types.int64 if wide else numba.types.int32
    mbits = fi.nmant  # 52 or 23
    bias = fi.maxexp - 1  # 1023 or 127
    one_bits = int(np.array([1.0], ftype).view(np.int64 if wide else np.int32)[0])
    mmask = (1 << mbits) - 1
    exp_bits = int(np.array([2.0**mbits], ftype).view(np.int64 if wide else np.int32)[0])
    round_magic = f(1.5 * 2.0**mbits)
    round_bits = int(np.array([1.5 * 2.0**mbits], ftype).view(np.int64 if wide else np.int32)[0])
    big_exp = f(2.0**mbits + bias)
    sub_scale, sub_k = f(2.0 ** (mbits + 2)), f(mbits + 2)
    tiny_normal = f(fi.tiny)
    # |k| <= 2 (maxexp - 2): each half of 2^k is a normal number
    y_lim = f(2 * (fi.maxexp - 2) * math.log(2.0) * (1 - 1e-6))
    zero, one, two, half, inf = f(0.0), f(1.0), f(2.0), f(0.5), f(np.inf)
    nan = f(np.nan)
    sqrt2 = f(math.sqrt(2.0))
    ln2_hi, ln2_lo = f(6.93147180369123816490e-01), f(1.90821492927058770002e-10)
    inv_ln2 = f(1.0 / math.log(2.0))
    Lg = tuple(f(x) for x in (6.666666666666735130e-01, 3.999999999940941908e-01,
                              2.857142874366239149e-01, 2.222219843214978396e-01,
                              1.818357216161805012e-01, 1.531383769920937332e-01,
                              1.479819860511658591e-01))  # fmt: skip
    inv_fact = tuple(f(1.0 / math.factorial(k)) for k in range(14))

    @intrinsic
    def to_bits(typingctx, x):
        if x != nb_f:
            return None

        def codegen(context, builder, sig, args):
            return builder.bitcast(args[0], context.get_value_type(nb_i))

        return nb_i(x), codegen

    @intrinsic
    def from_bits(typingctx, b):
        if not isinstance(b, numba.types.Integer):
            return None

        def codegen(context, builder, sig, args):
            v, ity = args[0], context.get_value_type(nb_i)
            if b.bitwidth > nb_i.bitwidth:
                v = builder.trunc(v, ity)
            elif b.bitwidth < nb_i.bitwidth:
                v = builder.sext(v, ity)
            return builder.bitcast(v, context.get_value_type(nb_f))

        return nb_f(b), codegen

    jit = numba.njit(inline="always")

    @jit
    def log(x):
        sub = x < tiny_normal
        xs = where(sub, x * sub_scale, x)
        b = to_bits(xs)
        # the exponent field as a float: 2^mbits + field, less 2^mbits + bias
        k = from_bits((b >> mbits) | exp_bits) - big_exp
        m = from_bits((b & mmask) | one_bits)
        up = m > sqrt2
        m = where(up, m * half, m)
        k = k + where(up, one, zero) - where(sub, sub_k, zero)
        g = m - one
        s = g / (two + g)
        z = s * s
        w = z * z
        t1 = w * (Lg[1] + w * (Lg[3] + w * Lg[5]))
        t2 = z * (Lg[0] + w * (Lg[2] + w * (Lg[4] + w * Lg[6])))
        hfsq = half * g * g
        r = k * ln2_hi - ((hfsq - (s * (hfsq + (t1 + t2)) + k * ln2_lo)) - g)
        r = where(x > zero, r, where(x == zero, -inf, nan))
        return where(x == inf, inf, r)

    @jit
    def scale2(kf):
        """2^kf for an integer-valued kf with a normal result."""
        return from_bits((to_bits(kf + round_magic) - (round_bits - bias)) << mbits)

    @jit
    def exp(y):
        yc = minimum(maximum(y, -y_lim), y_lim)
        kf = (yc * inv_ln2 + round_magic) - round_magic  # nearest integer
        r = (yc - kf * ln2_hi) - kf * ln2_lo
        p = inv_fact[13]
        for i in range(12, -1, -1):
            p = p * r + inv_fact[i]
        k1 = np.floor(kf * half)
        e = p * scale2(k1) * scale2(kf - k1)
        return where(y != y, y, e)

    @jit
    def power(x, n):
        return exp(n * log(x))

    return power
