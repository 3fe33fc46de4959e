"""The amplitude envelope of a late window and its trend: the refined peak
(and the trough) of a signal over equal sub-windows, and least-squares
slopes of its logarithm (`classify`, docs/large-disturbance.md)."""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["peak", "envelope", "slope"]


def peak(ts, x, valid, w):
    """Peak of x over the samples `w` (..., n), refined by the parabola
    through the largest sample and its two neighbours (where both are valid
    samples and the three bend down): sampled maxima of an oscillation fall
    short of its crest by up to 1 - cos(pi/N) at N samples a period, enough
    to fake a trend between sub-windows; the vertex removes most of it."""
    n = x.shape[-1]
    xm = jnp.where(w, x, -jnp.inf)
    i = jnp.argmax(xm, axis=-1)[..., None]
    im, ip = jnp.maximum(i - 1, 0), jnp.minimum(i + 1, n - 1)

    def at(a, j):
        return jnp.take_along_axis(jnp.broadcast_to(a, x.shape), j, axis=-1)[..., 0]

    x0, xl, xr = at(x, i), at(x, im), at(x, ip)
    t0, tl, tr = at(ts, i), at(ts, im), at(ts, ip)
    ok = (i[..., 0] > 0) & (i[..., 0] < n - 1) & at(valid, im) & at(valid, ip)
    h1 = jnp.where(ok, t0 - tl, 1.0)
    h2 = jnp.where(ok, tr - t0, 1.0)
    d1 = (x0 - jnp.where(ok, xl, x0)) / h1
    d2 = (jnp.where(ok, xr, x0) - x0) / h2
    c = (d2 - d1) / (h1 + h2)  # half the second derivative of the parabola
    b = d1 + c * h1  # its slope at the largest sample
    bend = ok & (c < 0)
    vertex = x0 - b**2 / (4.0 * jnp.where(bend, c, -1.0))
    return jnp.where(bend, jnp.maximum(vertex, x0), x0)


def envelope(ts, dev, valid, window, t_lo, t_end, n_env):
    """Envelope of `dev` over `n_env` equal sub-windows of the late window:
    (peaks (..., n_env), troughs (..., n_env), centre times (..., n_env),
    every sub-window holds a sample)."""
    span = (t_end - t_lo) / n_env
    peaks, troughs, centres, full = [], [], [], []
    for j in range(n_env):
        a = t_lo + j * span
        w = window & (ts >= a) & ((ts < a + span) if j < n_env - 1 else True)
        peaks.append(peak(ts, dev, valid, w))
        troughs.append(jnp.min(jnp.where(w, dev, jnp.inf), axis=-1))
        centres.append((a + 0.5 * span)[..., 0])
        full.append(jnp.any(w, axis=-1))
    full = jnp.all(jnp.stack(full, -1), axis=-1)
    return jnp.stack(peaks, -1), jnp.stack(troughs, -1), jnp.stack(centres, -1), full


def slope(x, y):
    """Least-squares slope of y against x along the last axis."""
    xc = x - jnp.mean(x, axis=-1, keepdims=True)
    yc = y - jnp.mean(y, axis=-1, keepdims=True)
    return jnp.sum(xc * yc, axis=-1) / jnp.maximum(jnp.sum(xc * xc, axis=-1), 1e-300)
