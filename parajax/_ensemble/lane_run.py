"""Running the CPU lanes from the host (`lanes.py` builds them): which systems
they take, the members' parameters and tables as arrays, and the worker
threads, each integrating its share of the members."""

from __future__ import annotations

import numpy as np

from .lanes import LANES, lane_kernel

__all__ = ["lane_curves", "run_lanes", "t1_clip_floor"]


def lane_curves(system) -> str | None:
    """The equations' name of the system's aero curves when the lane
    integrator can run it: a library model, not a subclass that may
    redefine its curves (a table model's tables may be per member)."""
    return type(system.aero).__dict__.get("curves")


# Members per call of a worker: bounds the time the host waits without
# control (an interrupt is seen between calls).
_BLOCK = 16384


def t1_clip_floor(t1, dtype) -> float:
    """t1 less 100 ulp in `dtype` (the JAX kernel's `_t1_clip_floor`:
    equinox's `prevbefore` 100 times), in NumPy."""
    x = np.asarray(t1, dtype)
    for _ in range(100):
        x = -np.finfo(dtype).tiny if x == 0 else np.nextafter(x, np.asarray(-np.inf, dtype))
        x = np.asarray(x, dtype)
    return float(x)


def run_lanes(
    system,
    y,
    ts,
    t0,
    t1,
    t1_floor,
    rtol,
    atol,
    dt0,
    max_steps,
    *,
    dtype,
    order,
    threads,
    lanes=None,
):
    """Integrate members y (n, 12) of `system` (leaves broadcast to n or
    shared) on `threads` workers. Returns (state (n, S, 12), code, num_steps,
    t_stop) as NumPy arrays; state is +inf where nothing was saved."""
    from concurrent.futures import ThreadPoolExecutor

    from .._solve import alpha_bounds

    dtype = np.dtype(dtype)
    curves = lane_curves(system)
    worker = lane_kernel(curves, dtype.name, int(lanes or LANES[dtype.name]))
    n = y.shape[0]
    aero = system.aero
    cols = (
        system.k,
        system.i,
        system.r_c,
        system.r_ch,
        system.C_T0,
        aero.alpha0,
        # the table curves read only alpha0 and the tables (curve_args)
        0.0 if curves == "table" else aero.C_Na,
        0.0 if curves == "table" else aero.C_Ta,
    )
    P = np.empty((8, n), dtype)
    for j, x in enumerate(cols):
        P[j] = np.asarray(x, dtype).reshape(-1) if np.size(x) != 1 else np.asarray(x, dtype)
    if curves == "table":
        # (1, R): shared by every member; (n, R): a row per member
        raw = [
            np.asarray(x, dtype)
            for x in (aero.alpha_table, aero.C_N_table, aero.C_T_table, aero.m_N, aero.m_T)
        ]
        R = raw[0].shape[-1]
        rows = n if any(x.size != R for x in raw) else 1
        tables = tuple(
            np.ascontiguousarray(np.broadcast_to(x.reshape(-1, R), (rows, R))) for x in raw
        )
    else:
        tables = ()
    cos_lo, cos_hi = (dtype.type(c) for c in alpha_bounds(system))
    ts = np.ascontiguousarray(ts, dtype)
    y = np.ascontiguousarray(y, dtype)
    S = ts.shape[0]
    final_only = bool(S == 1 and ts[0] == t1)
    out = np.full((n, S, 12), np.inf, dtype)
    code = np.full(n, -1, np.int32)
    steps = np.zeros(n, np.int32)
    tstop = np.zeros(n, dtype)
    f = dtype.type
    args = (
        ts,
        f(t0),
        f(t1),
        f(t1_floor),
        f(rtol),
        f(atol),
        f(-1.0 if dt0 is None else dt0),
        int(max_steps),
        cos_lo,
        cos_hi,
        final_only,
        out,
        code,
        steps,
        tstop,
    )
    order = np.asarray(order, np.int64)
    threads = max(1, int(threads))
    with ThreadPoolExecutor(threads) as pool:
        for start in range(0, n, _BLOCK * threads):
            block = order[start : start + _BLOCK * threads]
            parts = [np.ascontiguousarray(block[w::threads]) for w in range(threads)]
            futures = [pool.submit(worker, p, y, P, tables, *args) for p in parts if p.size]
            for fut in futures:
                fut.result()
    return out, code, steps, tstop
