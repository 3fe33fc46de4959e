"""The lane integrator's vector-field stages (see `lanes.lane_kernel`): the
six Tsit5 stages over L lanes, for one aero model, in still or moving air.

In still air with a closed-form aero model a stage is one lane loop with
the vector field inlined. A table model and a wind each need work that
LLVM will not vectorise inside that loop: the table's cell coefficients
are a gather (slow on some CPUs, so LLVM keeps such a loop scalar), and a
wind is a run-time list of parts. Their stages are then split: the stage
inputs (one vectorised loop, with the canopy's depth and, for a table,
alpha, its cell and the factor Vc/sin of `normal_angle`), the cells (a
scalar loop: 8 contiguous loads per lane and the two cubics), the wind
(per part a branch-free loop over the lanes: a gust's and a power law's
vectorise, with `cos_sin_turn` and `power` of parajax/_ops.py; a height
table's search and a time series' reads are scalar) and the vector field
(vectorised), which reads what they found and, given the curves, skips
the arctan2 of alpha. The formulas are those of parajax/_equations.py in
every case.
"""

from __future__ import annotations

import typing

import numpy as np

from .._solve import TSIT5_C

__all__ = ["stage_functions", "WIND_KINDS"]

# The wind parts the lanes evaluate, by their code in the part table
# (`lane_run.wind_arrays`): uniform (wx, wy, wz), power law (speed, h_ref,
# exponent, cos heading, sin heading, altitude0), height table (altitude0;
# heights, wind_x, wind_y rows), gust along the depth or the time
# (amplitude, length, start, direction), a series in time (t_start, step;
# the nodes' W, dW/dt and d2W/dt2, 9 per node).
WIND_KINDS = {"uniform": 0, "power": 1, "table": 2, "gust_depth": 3, "gust_time": 4, "series": 5}


@typing.no_type_check  # numba compiles these: no run-time type checks inside
def stage_functions(eq, curves, wind, L, A, ftype, inline):
    """(lane_rates, stage, row_of) for aero `curves`, with `wind` or not,
    on L lanes; A is the Tsit5 tableau's (6, 6) lower part."""
    normal, delta = eq.aero[curves][1:]
    rates = eq.make_rates(normal, delta)
    wind_rates = eq.make_wind_rates(normal, delta)
    canopy, canopy_depth, table_x = eq.canopy, eq.canopy_depth, eq.table_x
    power_wind, table_wind, gust_shape = eq.power_wind, eq.table_wind, eq.gust_shape
    series_wind = eq.series_wind
    find_cell, normal_angle = eq.ops.find_cell, eq.normal_angle
    zero = ftype(0.0)
    C = np.asarray(TSIT5_C, ftype)
    table = curves == "table"

    if table:

        @inline
        def row_of(tables, mem):
            return mem if tables[0].shape[0] > 1 else 0

        @inline
        def gather(tables, r, j):
            """The 8 coefficients of cell j (contiguous: one cache line)."""
            row = tables[0]
            b = 8 * j
            return (row[r, b], row[r, b + 1], row[r, b + 2], row[r, b + 3], row[r, b + 4],
                    row[r, b + 5], row[r, b + 6], row[r, b + 7])  # fmt: skip

        @inline
        def lane_aero(x0, x1, x2, x3, x4, l, G, AP, tables, TR):
            """The lane's aero arguments at a state: the cell coefficients
            of its alpha's cell, read here."""
            alpha = canopy(x0, x1, x2, x3, x4, G[0, l])[5]
            j = find_cell(table_x(alpha, (AP[0, l], AP[1, l], AP[2, l])), tables[0].shape[1] // 8)
            c = gather(tables, TR[l], int(j))
            return (AP[0, l], AP[1, l], AP[2, l], (c[0], c[1], c[2], c[3], c[4], c[5], c[6],
                                                   c[7], j))  # fmt: skip

        table_C_N, table_delta = eq.aero["table"][0], eq.aero["table"][2]

        @inline
        def given_normal(alpha, flow, aero):
            """The normal-force factor (C_N/sin alpha) Vc the cell loop formed."""
            return aero[3][0]

        @inline
        def given_delta(alpha, aero):
            """C_T - C_T0 the cell loop formed."""
            return aero[3][1]

        # the split stage's vector field: the curves come formed, so it
        # reads neither alpha nor the cross-flow (LLVM drops their arctan2
        # and square root)
        given_rates = eq.make_rates(given_normal, given_delta)
        given_wind_rates = eq.make_wind_rates(given_normal, given_delta)

    else:

        @inline
        def row_of(tables, mem):
            return 0

        @inline
        def lane_aero(x0, x1, x2, x3, x4, l, G, AP, tables, TR):
            return (AP[0, l], AP[1, l], AP[2, l], tables)

    @inline
    def air_at(zc, t, l, wr, WK, WL, WT):
        """W, dW/dz1, dW/dt (9 values) of lane l's wind at depth zc and time
        t: the sum of its parts, in their order (WL: its parameters)."""
        w0, w1, w2 = zero, zero, zero
        z0, z1, z2 = zero, zero, zero
        t0, t1, t2 = zero, zero, zero
        for k in range(WK.shape[0]):
            kind = WK[k, 0]
            o = WK[k, 1]
            if kind == 0:
                w0 += WL[o, l]
                w1 += WL[o + 1, l]
                w2 += WL[o + 2, l]
            elif kind == 1:
                r = power_wind(zc, WL[o, l], WL[o + 1, l], WL[o + 2, l], WL[o + 3, l],
                               WL[o + 4, l], WL[o + 5, l])  # fmt: skip
                w0 += r[0]
                w1 += r[1]
                z0 += r[3]
                z1 += r[4]
            elif kind == 2:
                to, R = WK[k, 2], WK[k, 3]
                r = table_wind(zc, WT[wr, to : to + R], WT[wr, to + R : to + 2 * R],
                               WT[wr, to + 2 * R : to + 3 * R], WL[o, l])  # fmt: skip
                w0 += r[0]
                w1 += r[1]
                z0 += r[3]
                z1 += r[4]
            elif kind == 5:
                to, R = WK[k, 2], WK[k, 3]
                r = series_wind(t, WL[o, l], WL[o + 1, l], WT[wr, to : to + 3 * R])
                w0 += r[0]
                w1 += r[1]
                w2 += r[2]
                t0 += r[3]
                t1 += r[4]
                t2 += r[5]
            else:
                s_in = t if kind == 4 else zc
                shape, slope = gust_shape(s_in, WL[o, l], WL[o + 1, l], WL[o + 2, l])
                d0, d1, d2 = WL[o + 3, l], WL[o + 4, l], WL[o + 5, l]
                w0 += d0 * shape
                w1 += d1 * shape
                w2 += d2 * shape
                if kind == 4:
                    t0 += d0 * slope
                    t1 += d1 * slope
                    t2 += d2 * slope
                else:
                    z0 += d0 * slope
                    z1 += d1 * slope
                    z2 += d2 * slope
        return (w0, w1, w2), (z0, z1, z2), (t0, t1, t2)

    @inline
    def air_lanes(XS, TS, WB, WK, WL, WT, WR):
        """WB = W, dW/dz1, dW/dt of every lane at its depth XS[9] and time
        TS: the parts outside, each a branch-free loop over the lanes (a
        gust's and a power law's then vectorise; a table's search and a
        series' reads are scalar)."""
        for l in range(L):
            for c in range(9):
                WB[c, l] = zero
        for k in range(WK.shape[0]):
            kind = WK[k, 0]
            o = WK[k, 1]
            if kind == 0:
                for l in range(L):
                    WB[0, l] += WL[o, l]
                    WB[1, l] += WL[o + 1, l]
                    WB[2, l] += WL[o + 2, l]
            elif kind == 1:
                for l in range(L):
                    r = power_wind(XS[9, l], WL[o, l], WL[o + 1, l], WL[o + 2, l],
                                   WL[o + 3, l], WL[o + 4, l], WL[o + 5, l])  # fmt: skip
                    WB[0, l] += r[0]
                    WB[1, l] += r[1]
                    WB[3, l] += r[3]
                    WB[4, l] += r[4]
            elif kind == 2:
                to, R = WK[k, 2], WK[k, 3]
                for l in range(L):
                    wr = WR[l]
                    r = table_wind(XS[9, l], WT[wr, to : to + R], WT[wr, to + R : to + 2 * R],
                                   WT[wr, to + 2 * R : to + 3 * R], WL[o, l])  # fmt: skip
                    WB[0, l] += r[0]
                    WB[1, l] += r[1]
                    WB[3, l] += r[3]
                    WB[4, l] += r[4]
            elif kind == 5:
                to, R = WK[k, 2], WK[k, 3]
                for l in range(L):
                    r = series_wind(TS[l], WL[o, l], WL[o + 1, l], WT[WR[l], to : to + 3 * R])
                    WB[0, l] += r[0]
                    WB[1, l] += r[1]
                    WB[2, l] += r[2]
                    WB[6, l] += r[3]
                    WB[7, l] += r[4]
                    WB[8, l] += r[5]
            else:
                along_t = kind == 4
                for l in range(L):
                    s_in = TS[l] if along_t else XS[9, l]
                    shape, slope = gust_shape(s_in, WL[o, l], WL[o + 1, l], WL[o + 2, l])
                    d0, d1, d2 = WL[o + 3, l], WL[o + 4, l], WL[o + 5, l]
                    WB[0, l] += d0 * shape
                    WB[1, l] += d1 * shape
                    WB[2, l] += d2 * shape
                    b = 6 if along_t else 3
                    WB[b, l] += d0 * slope
                    WB[b + 1, l] += d1 * slope
                    WB[b + 2, l] += d2 * slope

    @inline
    def lane_rates(Yv, l, G, AP, tables, TR, K, m, t, mem, X):
        """K[m, :, l] = the vector field at Yv[:, l] and time t (member mem)."""
        x0, x1, x2, x3, x4 = Yv[0, l], Yv[1, l], Yv[2, l], Yv[3, l], Yv[4, l]
        x5, x6, x7, x8 = Yv[5, l], Yv[6, l], Yv[7, l], Yv[8, l]
        g = (G[0, l], G[1, l], G[2, l], G[3, l], G[4, l], G[5, l])
        aero = lane_aero(x0, x1, x2, x3, x4, l, G, AP, tables, TR)
        if wind:
            WK, WT, WR, DR, WL = X[7], X[9], X[10], X[11], X[13]
            zc = canopy_depth(Yv[11, l], x5, x6, x7, x8, G[0, l])
            W, Wz, Wt = air_at(zc, t, l, WR[l], WK, WL, WT)
            r = wind_rates(x0, x1, x2, x3, x4, x5, x6, x7, x8, g, aero, W, Wz, Wt,
                           (DR[0, l], DR[1, l]))  # fmt: skip
        else:
            r = rates(x0, x1, x2, x3, x4, x5, x6, x7, x8, g, aero)
        K[m, 0, l], K[m, 1, l], K[m, 2, l], K[m, 3, l] = r[0], r[1], r[2], r[3]
        K[m, 4, l], K[m, 5, l], K[m, 6, l], K[m, 7, l] = r[4], r[5], r[6], r[7]
        K[m, 8, l], K[m, 9, l], K[m, 10, l], K[m, 11, l] = r[8], r[9], r[10], r[11]

    @inline
    def comb(K, c, l, m):
        """sum_j a_mj K_j of component c, lane l (m constant once inlined,
        so the sum unrolls with its coefficients folded)."""
        acc = A[m - 1, 0] * K[0, c, l]
        for j in range(1, m):
            acc += A[m - 1, j] * K[j, c, l]
        return acc

    if not (table or wind):

        @inline
        def stage(Y, H, K, G, AP, tables, TR, m, Y1, X):
            """Stage m of every lane: K_m = f(y + h sum_j a_mj K_j), one
            loop over the lanes with the vector field inlined (the
            positions, which the field does not read, are not formed).
            Stage 6's inputs are y1's first 9 components, kept in Y1."""
            for l in range(L):
                h = H[l]
                x0 = Y[0, l] + h * comb(K, 0, l, m)
                x1 = Y[1, l] + h * comb(K, 1, l, m)
                x2 = Y[2, l] + h * comb(K, 2, l, m)
                x3 = Y[3, l] + h * comb(K, 3, l, m)
                x4 = Y[4, l] + h * comb(K, 4, l, m)
                x5 = Y[5, l] + h * comb(K, 5, l, m)
                x6 = Y[6, l] + h * comb(K, 6, l, m)
                x7 = Y[7, l] + h * comb(K, 7, l, m)
                x8 = Y[8, l] + h * comb(K, 8, l, m)
                if m == 6:
                    Y1[0, l], Y1[1, l], Y1[2, l], Y1[3, l], Y1[4, l] = x0, x1, x2, x3, x4
                    Y1[5, l], Y1[6, l], Y1[7, l], Y1[8, l] = x5, x6, x7, x8
                r = rates(x0, x1, x2, x3, x4, x5, x6, x7, x8,
                          (G[0, l], G[1, l], G[2, l], G[3, l], G[4, l], G[5, l]),
                          (AP[0, l], AP[1, l], AP[2, l], tables))  # fmt: skip
                K[m, 0, l], K[m, 1, l], K[m, 2, l], K[m, 3, l] = r[0], r[1], r[2], r[3]
                K[m, 4, l], K[m, 5, l], K[m, 6, l], K[m, 7, l] = r[4], r[5], r[6], r[7]
                K[m, 8, l], K[m, 9, l], K[m, 10, l], K[m, 11, l] = r[8], r[9], r[10], r[11]

        return lane_rates, stage, row_of

    @inline
    def stage(Y, H, K, G, AP, tables, TR, m, Y1, X):
        """Stage m in three loops (module docstring): the inputs into XS,
        the cells' coefficients into CG and the wind into WB, then the
        vector field."""
        T, TN, XS, JS, CG, WB = X[0], X[1], X[3], X[4], X[5], X[6]
        c_m = C[m - 1]
        for l in range(L):
            h = H[l]
            x0 = Y[0, l] + h * comb(K, 0, l, m)
            x1 = Y[1, l] + h * comb(K, 1, l, m)
            x2 = Y[2, l] + h * comb(K, 2, l, m)
            x3 = Y[3, l] + h * comb(K, 3, l, m)
            x4 = Y[4, l] + h * comb(K, 4, l, m)
            x5 = Y[5, l] + h * comb(K, 5, l, m)
            x6 = Y[6, l] + h * comb(K, 6, l, m)
            x7 = Y[7, l] + h * comb(K, 7, l, m)
            x8 = Y[8, l] + h * comb(K, 8, l, m)
            if m == 6:
                Y1[0, l], Y1[1, l], Y1[2, l], Y1[3, l], Y1[4, l] = x0, x1, x2, x3, x4
                Y1[5, l], Y1[6, l], Y1[7, l], Y1[8, l] = x5, x6, x7, x8
            XS[0, l], XS[1, l], XS[2, l], XS[3, l], XS[4, l] = x0, x1, x2, x3, x4
            XS[5, l], XS[6, l], XS[7, l], XS[8, l] = x5, x6, x7, x8
            if wind:
                XS[9, l] = canopy_depth(Y[11, l] + h * comb(K, 11, l, m), x5, x6, x7, x8, G[0, l])
            if table:
                kin = canopy(x0, x1, x2, x3, x4, G[0, l])
                alpha = kin[5]
                a, vs = normal_angle(alpha, (kin[2], kin[3], kin[4]))
                JS[l] = find_cell(table_x(alpha, (AP[0, l], AP[1, l], AP[2, l])),
                                  tables[0].shape[1] // 8)  # fmt: skip
                CG[0, l], CG[1, l], CG[2, l] = a, alpha, vs
        if table:
            for l in range(L):
                j = JS[l]
                c = gather(tables, TR[l], int(j))
                cell = (AP[0, l], AP[1, l], AP[2, l], (c[0], c[1], c[2], c[3], c[4], c[5], c[6],
                                                       c[7], j))  # fmt: skip
                CG[3, l] = table_C_N(CG[0, l], cell) * CG[2, l]
                CG[4, l] = table_delta(CG[1, l], cell)
        if wind:
            TS = X[12]
            for l in range(L):
                # the stage's time as diffrax's: the step's end where c = 1
                TS[l] = TN[l] if c_m == 1 else T[l] + c_m * H[l]
            air_lanes(XS, TS, WB, X[7], X[13], X[9], X[10])
        DR = X[11]
        for l in range(L):
            x0, x1, x2, x3, x4 = XS[0, l], XS[1, l], XS[2, l], XS[3, l], XS[4, l]
            x5, x6, x7, x8 = XS[5, l], XS[6, l], XS[7, l], XS[8, l]
            g = (G[0, l], G[1, l], G[2, l], G[3, l], G[4, l], G[5, l])
            if table:
                aero = (AP[0, l], AP[1, l], AP[2, l], (CG[3, l], CG[4, l]))
                if wind:
                    r = given_wind_rates(x0, x1, x2, x3, x4, x5, x6, x7, x8, g, aero,
                                         (WB[0, l], WB[1, l], WB[2, l]),
                                         (WB[3, l], WB[4, l], WB[5, l]),
                                         (WB[6, l], WB[7, l], WB[8, l]),
                                         (DR[0, l], DR[1, l]))  # fmt: skip
                else:
                    r = given_rates(x0, x1, x2, x3, x4, x5, x6, x7, x8, g, aero)
            elif wind:
                aero = (AP[0, l], AP[1, l], AP[2, l], tables)
                r = wind_rates(x0, x1, x2, x3, x4, x5, x6, x7, x8, g, aero,
                               (WB[0, l], WB[1, l], WB[2, l]), (WB[3, l], WB[4, l], WB[5, l]),
                               (WB[6, l], WB[7, l], WB[8, l]), (DR[0, l], DR[1, l]))  # fmt: skip
            else:
                r = rates(x0, x1, x2, x3, x4, x5, x6, x7, x8, g, (AP[0, l], AP[1, l], AP[2, l],
                                                                  tables))  # fmt: skip
            K[m, 0, l], K[m, 1, l], K[m, 2, l], K[m, 3, l] = r[0], r[1], r[2], r[3]
            K[m, 4, l], K[m, 5, l], K[m, 6, l], K[m, 7, l] = r[4], r[5], r[6], r[7]
            K[m, 8, l], K[m, 9, l], K[m, 10, l], K[m, 11, l] = r[8], r[9], r[10], r[11]

    return lane_rates, stage, row_of
