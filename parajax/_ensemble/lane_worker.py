"""The lane integrator's step loop (see `lanes.lane_kernel`).

`worker_code(KEY)` returns the worker as plain Python. `lane_kernel` rebinds
its code to the globals it needs (the compiled equations and step pieces,
the Tsit5 coefficients, the lane count L: constants of one specialisation),
so the names below that this file does not define are those globals; KEY,
its one free variable, names that specialisation in numba's disk cache.

A step is a sequence of loops over the L lanes. Every loop but three is
branch-free arithmetic that LLVM vectorises: the six stages (vector field
inlined), the candidate and its error, err^(-1/5), the controller and the
events. The accept copies a kept step's state with a branch per lane
(measured faster than vector selects). The other two scalar loops are the
dense saves and the bookkeeping of the lanes whose member just stopped (its
outputs, then the next member), which run only where a step covered a save
time or a member stopped.
"""

# ruff: noqa: F821

import math
import typing

import numpy as np

__all__ = ["worker_code"]


@typing.no_type_check  # numba compiles the worker: no run-time type checks inside
def worker_code(KEY):
    """The worker's code, with KEY as its only free variable (see `lane_kernel`)."""

    def worker(members, y0, P, tables, WK, WP, WT, ts, t0, t1, t1_floor, rtol, atol, dt0,
               max_steps, cos_lo, cos_hi, final_only, out, code_out, steps_out,
               tstop_out):  # fmt: skip
        """Integrate `members` (indices into y0/P) on L lanes; WK, WP, WT
        are the members' wind (`lane_run.wind_arrays`, unread in still air)."""
        KEY  # noqa: B018  (the specialisation, in numba's cache key)
        S = ts.shape[0]
        Y = np.empty((12, L), ftype)
        YI = np.empty((12, L), ftype)
        Y1 = np.empty((12, L), ftype)
        K = np.zeros((7, 12, L), ftype)
        G = np.ones((6, L), ftype)
        AP = np.ones((3, L), ftype)
        SC = np.empty(12, ftype)
        T = np.zeros(L, ftype)  # the lane's time
        TN = np.zeros(L, ftype)  # the end of its next step
        H = np.zeros(L, ftype)
        S2 = np.zeros(L, ftype)
        ERR = np.zeros(L, ftype)
        INV = np.zeros(L, ftype)
        BITS = np.zeros(L, itype)
        TNEW = np.zeros(L, ftype)
        FIN = np.zeros(L, np.bool_)
        KEEP = np.zeros(L, np.bool_)
        RUN = np.zeros(L, np.bool_)
        CODE = np.zeros(L, np.int64)
        J = np.zeros(L, np.int64)  # the next save time
        NS = np.zeros(L, np.int64)
        MEM = np.full(L, -1, np.int64)  # the member in the lane, -1 if none
        TR = np.zeros(L, np.int64)  # the row of its tables (a table model)
        WR = np.zeros(L, np.int64)  # ... of its wind's tables
        DR = np.zeros((2, L), ftype)  # its apparent-mass drive (m_frac, mom)
        XS = np.zeros((10, L), ftype)  # a stage's inputs and canopy depth
        JS = np.zeros(L, ftype)  # ... its table cell
        CG = np.zeros((5, L), ftype)  # ... its table angles and curves (`stage`)
        WB = np.zeros((9, L), ftype)  # ... the wind there: W, dW/dz1, dW/dt
        TS = np.zeros(L, ftype)  # ... its time
        WL = np.zeros((WP.shape[0], L), ftype)  # the lane's wind parameters
        X = (T, TN, MEM, XS, JS, CG, WB, WK, WP, WT, WR, DR, TS, WL)
        n = members.shape[0]
        nxt = 0
        active = 0
        for l in range(L):
            while nxt < n:
                mem = members[nxt]
                nxt += 1
                if load(l, mem, y0, P, tables, TR, ts, t0, t1, rtol, atol, dt0, cos_lo, cos_hi, Y,
                        K, G, AP, T, TN, J, YI, SC, out, code_out, steps_out,
                        tstop_out, X):  # fmt: skip
                    MEM[l] = mem
                    NS[l] = 0
                    active += 1
                    break
        while active > 0:
            for l in range(L):
                RUN[l] = MEM[l] >= 0
                H[l] = TN[l] - T[l] if RUN[l] else zero
            # the six stages written out: each its own loop, its number a constant
            stage(Y, H, K, G, AP, tables, TR, 1, Y1, X)
            stage(Y, H, K, G, AP, tables, TR, 2, Y1, X)
            stage(Y, H, K, G, AP, tables, TR, 3, Y1, X)
            stage(Y, H, K, G, AP, tables, TR, 4, Y1, X)
            stage(Y, H, K, G, AP, tables, TR, 5, Y1, X)
            stage(Y, H, K, G, AP, tables, TR, 6, Y1, X)
            step_end(Y, H, K, Y1, S2, FIN, rtol, atol)
            for l in range(L):
                err = math.sqrt(S2[l] / twelve)
                fin = FIN[l] & np.isfinite(err)
                FIN[l] = fin
                ERR[l] = err if fin else inf
            inv_fifth_root(ERR, INV, BITS)
            control(H, T, TN, ERR, INV, RUN, NS, KEEP, TNEW, t1, t1_floor)
            if not final_only:
                for l in range(L):
                    if KEEP[l] and J[l] < S and ts[J[l]] <= TNEW[l]:
                        J[l] = save_covered(l, MEM[l], Y, K, H[l], T[l], TNEW[l], J[l], ts, SC,
                                            out)  # fmt: skip
            accept(Y, Y1, K, KEEP)
            done = events(Y, G, KEEP, RUN, FIN, H, INV, TNEW, NS, CODE, T, t1, max_steps,
                          cos_lo, cos_hi)  # fmt: skip
            if done == 0:
                continue
            for l in range(L):
                code = CODE[l]
                if code == _RUNNING:
                    continue
                # the member is done: its outputs, then the next member
                mem = MEM[l]
                code_out[mem] = code
                steps_out[mem] = NS[l]
                tstop_out[mem] = T[l]
                if final_only and code == success:
                    for c in range(12):
                        out[mem, 0, c] = Y[c, l]
                MEM[l] = -1
                CODE[l] = _RUNNING
                active -= 1
                while nxt < n:
                    m2 = members[nxt]
                    nxt += 1
                    if load(l, m2, y0, P, tables, TR, ts, t0, t1, rtol, atol, dt0, cos_lo, cos_hi,
                            Y, K, G, AP, T, TN, J, YI, SC, out, code_out, steps_out,
                            tstop_out, X):  # fmt: skip
                        MEM[l] = m2
                        NS[l] = 0
                        active += 1
                        break

    return worker
