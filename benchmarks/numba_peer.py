"""The strongest CPU peer we know of: a numba Tsit5 in SIMD lanes.

What a skilled numba user writes for this workload, independent of
parajax's code: the basic system's vector field by hand with every
constant folded (Eqs. 5, quaternion attitude, the Eq. 32 polynomials, an
arctan2 by its own minimax-style polynomial so that the lane loop stays
vectorised), a per-trajectory Tsit5 with diffrax's PID controller rule
(safety 0.9, factors 0.2 and 10, error order 5, the 100-ulp clip at t1) and
the same stopping events (alpha outside [0, 120 deg], |u..q| > 1e3 or a
non-finite state), so that it takes the same steps. Each thread (`prange`
over `threads` workers) integrates `LANES` trajectories side by side in a
(12, LANES) array of compile-time shape (which is what lets LLVM vectorise
the lane loops), and refills a lane from its share of the work the moment
its trajectory ends. Final states only, fixed first step dt0.

`rhs_only` times the same vector field alone over the same lanes, the bound
no integrator on this machine can beat: `n_rhs` evaluations per trajectory.
"""

from __future__ import annotations

import math
import os
import time

import diffrax
import numba
import numpy as np

LANES = 32

# Tsit5 (Tsitouras 2011), its coefficients copied from diffrax's tableau so
# that both take the very same steps.
_TAB = diffrax.Tsit5.tableau
_A = tuple(tuple(float(x) for x in row) for row in _TAB.a_lower)
_B = tuple(float(x) for x in _TAB.b_sol)
_E = tuple(float(x) for x in _TAB.b_error)


def _atan_coefficients():
    """arctan(x)/x on |x| <= tan(pi/8) as a polynomial in x^2 (degree 10,
    least squares on Chebyshev nodes)."""
    zmax = math.tan(math.pi / 8) ** 2
    s = np.cos(np.pi * (np.arange(2000) + 0.5) / 2000)
    z = 0.5 * (s + 1.0) * zmax
    g = np.arctan(np.sqrt(z)) / np.sqrt(z)
    c = np.polynomial.Chebyshev.fit(s, g, 10, domain=[-1, 1]).convert(kind=np.polynomial.Polynomial)
    return tuple(float(x) for x in c(np.polynomial.Polynomial([-1.0, 2.0 / zmax])).coef[::-1])


def build(system_constants, dtype=np.float64, lanes=LANES, fastmath=False):
    """(run, rhs_only) compiled for one system and float dtype.

    system_constants: (k, i, r_c, r_ch, C_T0, alpha0, C_Na, C_Ta).
    fastmath: numba's fastmath flags for the step loops and the RHS-only
    loop (False: IEEE rules, numba's default; {"contract"}: multiply-adds
    fused, as parajax's lanes compile)."""
    f = np.dtype(dtype).type
    k, i, r_c, r_ch, C_T0, a0, C_Na, C_Ta = (float(x) for x in system_constants)
    inv2k, inv2i = f(0.5 / k), f(0.5 / (i * (1.0 + r_c)))
    grav, pend, s = f(C_T0 * 0.5 / k), f(C_T0 * r_ch * 0.5 / (i * (1.0 + r_c))), f(1.0 / (1 + r_c))
    inv_a0, cna, cta = f(1.0 / a0), f(C_Na), f(0.5 * C_Ta * a0)
    c_t0 = f(C_T0)
    P = tuple(f(x) for x in _atan_coefficients())
    p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10 = P
    t8, pi, pi2, pi4 = f(math.tan(math.pi / 8)), f(math.pi), f(math.pi / 2), f(math.pi / 4)
    tiny = f(np.finfo(dtype).tiny)
    one, two, half, zero = f(1.0), f(2.0), f(0.5), f(0.0)
    cos_hi = f(math.cos(2 * math.pi / 3))
    big = f(1e3)
    B = tuple(f(x) for x in _B)
    E = tuple(f(x) for x in _E)
    L = int(lanes)
    inline = numba.njit(inline="always", error_model="numpy")

    @inline
    def vf(u, v, w, p, q, e0, e1, e2, e3):
        n = one / math.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        q0, q1, q2, q3 = e0 * n, e1 * n, e2 * n, e3 * n
        gx = two * (q1 * q3 - q0 * q2)
        gy = two * (q2 * q3 + q0 * q1)
        gz = one - two * (q1 * q1 + q2 * q2)
        uc = u - q * s
        vc = v + p * s
        c2 = uc * uc + vc * vc
        c = math.sqrt(c2 + tiny)
        V2 = w * w + c2
        # alpha = arctan2(c, w), c >= 0
        aw = abs(w)
        lo = c if c < aw else aw
        hi_ = c if c > aw else aw
        big_arg = lo > t8 * hi_
        num = lo - hi_ if big_arg else lo
        den = lo + hi_ if big_arg else hi_
        x = num / (den if den > zero else one)
        z = x * x
        acc = ((((((((((p0 * z + p1) * z + p2) * z + p3) * z + p4) * z + p5) * z + p6) * z
                   + p7) * z + p8) * z + p9) * z + p10)  # fmt: skip
        th = x * acc + (pi4 if big_arg else zero)
        th = pi2 - th if c > aw else th
        alpha = pi - th if w < zero else th
        xa = alpha * inv_a0
        gV = cna * (xa - one) * (alpha / c) * V2
        Fx = gV * uc
        Fy = gV * vc
        CT = c_t0 + cta * (xa * xa - one)
        return (
            -Fx * inv2k + grav * gx - q * w,
            -Fy * inv2k + grav * gy + p * w,
            -CT * V2 * inv2k + grav * gz - p * v + q * u,
            -Fy * inv2i - pend * gy,
            Fx * inv2i + pend * gx,
            half * (-q1 * p - q2 * q),
            half * (q0 * p - q3 * q),
            half * (q0 * q + q3 * p),
            half * (q1 * q - q2 * p),
            (one - two * (q2 * q2 + q3 * q3)) * u + two * (q1 * q2 - q0 * q3) * v
            + two * (q1 * q3 + q0 * q2) * w,
            two * (q1 * q2 + q0 * q3) * u + (one - two * (q1 * q1 + q3 * q3)) * v
            + two * (q2 * q3 - q0 * q1) * w,
            gx * u + gy * v + gz * w,
        )  # fmt: skip

    Am = np.zeros((6, 6), dtype)
    for m, row in enumerate(_A):
        Am[m, : len(row)] = row

    @inline
    def comb(K, c, l, m):
        acc = Am[m - 1, 0] * K[0, c, l]
        for j in range(1, m):
            acc += Am[m - 1, j] * K[j, c, l]
        return acc

    @inline
    def stage(Y, H, K, m):
        for l in range(L):
            h = H[l]
            r = vf(
                Y[0, l] + h * comb(K, 0, l, m), Y[1, l] + h * comb(K, 1, l, m),
                Y[2, l] + h * comb(K, 2, l, m), Y[3, l] + h * comb(K, 3, l, m),
                Y[4, l] + h * comb(K, 4, l, m), Y[5, l] + h * comb(K, 5, l, m),
                Y[6, l] + h * comb(K, 6, l, m), Y[7, l] + h * comb(K, 7, l, m),
                Y[8, l] + h * comb(K, 8, l, m),
            )  # fmt: skip
            K[m, 0, l], K[m, 1, l], K[m, 2, l], K[m, 3, l] = r[0], r[1], r[2], r[3]
            K[m, 4, l], K[m, 5, l], K[m, 6, l], K[m, 7, l] = r[4], r[5], r[6], r[7]
            K[m, 8, l], K[m, 9, l], K[m, 10, l], K[m, 11, l] = r[8], r[9], r[10], r[11]

    @inline
    def start(Y, K, l, y0, j):
        for c in range(12):
            Y[c, l] = y0[j, c]
        r = vf(Y[0, l], Y[1, l], Y[2, l], Y[3, l], Y[4, l], Y[5, l], Y[6, l], Y[7, l], Y[8, l])
        for c in range(12):
            K[0, c, l] = r[c]

    @inline
    def stopped(Y, l):
        """The stopping events: alpha > 120 deg, a runaway or non-finite state."""
        fin = True
        for c in range(12):
            fin = fin and np.isfinite(Y[c, l])
        run_away = False
        for c in range(5):
            run_away = run_away or abs(Y[c, l]) > big
        uc = Y[0, l] - Y[4, l] * s
        vc = Y[1, l] + Y[3, l] * s
        w = Y[2, l]
        out = w < cos_hi * math.sqrt(uc * uc + vc * vc + w * w)
        return (not fin) or run_away, out

    @numba.njit(error_model="numpy", fastmath=fastmath)
    def worker(w, y0, t1, t1_floor, rtol, atol, dt0, max_steps, threads, out, code, steps):
        n = y0.shape[0]
        if True:
            Y = np.empty((12, L), dtype)
            Y1 = np.empty((12, L), dtype)
            K = np.zeros((7, 12, L), dtype)
            T = np.zeros(L, dtype)
            TN = np.zeros(L, dtype)
            H = np.zeros(L, dtype)
            S2 = np.zeros(L, dtype)
            FIN = np.zeros(L, np.bool_)
            NS = np.zeros(L, np.int64)
            J = np.full(L, -1, np.int64)
            nxt = np.int64(w)
            active = 0
            for l in range(L):
                while nxt < n:
                    j = nxt
                    nxt += threads
                    start(Y, K, l, y0, j)
                    div, left = stopped(Y, l)
                    if div or left:
                        code[j] = 3 if div else 2
                        steps[j] = 0
                        continue
                    J[l], T[l], TN[l], NS[l] = j, zero, min(dt0, t1), 0
                    active += 1
                    break
            while active > 0:
                for l in range(L):
                    H[l] = TN[l] - T[l] if J[l] >= 0 else zero
                stage(Y, H, K, 1)
                stage(Y, H, K, 2)
                stage(Y, H, K, 3)
                stage(Y, H, K, 4)
                stage(Y, H, K, 5)
                stage(Y, H, K, 6)
                for l in range(L):
                    h = H[l]
                    s2 = zero
                    fin = True
                    for c in range(12):
                        y = Y[c, l]
                        y1 = y + h * (
                            B[0] * K[0, c, l]
                            + B[1] * K[1, c, l]
                            + B[2] * K[2, c, l]
                            + B[3] * K[3, c, l]
                            + B[4] * K[4, c, l]
                            + B[5] * K[5, c, l]
                        )
                        e = h * (
                            E[0] * K[0, c, l]
                            + E[1] * K[1, c, l]
                            + E[2] * K[2, c, l]
                            + E[3] * K[3, c, l]
                            + E[4] * K[4, c, l]
                            + E[5] * K[5, c, l]
                            + E[6] * K[6, c, l]
                        )
                        Y1[c, l] = y1
                        x = e / (atol + rtol * max(abs(y), abs(y1)))
                        s2 += x * x
                        fin = fin and np.isfinite(y1)
                    S2[l] = s2
                    FIN[l] = fin
                for l in range(L):
                    j = J[l]
                    if j < 0:
                        continue
                    h, t, tn = H[l], T[l], TN[l]
                    err = math.sqrt(S2[l] / f(12.0))
                    fin = FIN[l] and np.isfinite(err)
                    if not fin:
                        err = f(np.inf)
                    keep = err < one
                    inv_root = math.exp(math.log(err) * f(-0.2)) if err > zero else f(np.inf)
                    factor = min(
                        max(f(0.9) * inv_root, one if keep else f(0.2)), f(10.0) if keep else f(0.9)
                    )
                    dt_new = h * factor
                    t_new = tn if keep else t
                    tn_new = t_new + dt_new
                    if tn_new > t1_floor:
                        tn_new = t1 if keep else t_new + half * (t1 - t_new)
                    if not np.isfinite(tn_new):
                        tn_new = tn
                    NS[l] += 1
                    c_ = -1
                    if keep:
                        for c in range(12):
                            Y[c, l] = Y1[c, l]
                            K[0, c, l] = K[6, c, l]
                        div, left = stopped(Y, l)
                        if div:
                            c_ = 3
                        elif left:
                            c_ = 2
                        elif t_new >= t1:
                            c_ = 0
                    if (not fin) and dt_new < f(1e-12):
                        c_ = 3
                    if c_ < 0 and NS[l] >= max_steps:
                        c_ = 1
                    T[l], TN[l] = t_new, tn_new
                    if c_ < 0:
                        continue
                    code[j] = c_
                    steps[j] = NS[l]
                    if c_ == 0:
                        for c in range(12):
                            out[j, c] = Y[c, l]
                    J[l] = -1
                    active -= 1
                    while nxt < n:
                        j2 = nxt
                        nxt += threads
                        start(Y, K, l, y0, j2)
                        div, left = stopped(Y, l)
                        if div or left:
                            code[j2] = 3 if div else 2
                            steps[j2] = 0
                            continue
                        J[l], T[l], TN[l], NS[l] = j2, zero, min(dt0, t1), 0
                        active += 1
                        break

    @numba.njit(parallel=True, error_model="numpy", fastmath=fastmath)
    def run(y0, t1, t1_floor, rtol, atol, dt0, max_steps, threads, out, code, steps):
        for w in numba.prange(threads):
            worker(w, y0, t1, t1_floor, rtol, atol, dt0, max_steps, threads, out, code, steps)

    @numba.njit(error_model="numpy", fastmath=fastmath)
    def rhs_worker(w, y0, evals, threads):
        n = y0.shape[0]
        Y = np.empty((12, L), dtype)
        K = np.zeros((7, 12, L), dtype)
        acc = zero
        for b in range(np.int64(w) * L, n, threads * L):
            for l in range(L):
                for c in range(12):
                    Y[c, l] = y0[min(b + l, n - 1), c]
            for e in range(evals):
                m = 1 + e % 6
                for l in range(L):
                    r = vf(Y[0, l], Y[1, l], Y[2, l], Y[3, l], Y[4, l], Y[5, l], Y[6, l],
                           Y[7, l], Y[8, l])  # fmt: skip
                    K[m, 0, l], K[m, 1, l], K[m, 2, l], K[m, 3, l] = r[0], r[1], r[2], r[3]
                    K[m, 4, l], K[m, 5, l], K[m, 6, l], K[m, 7, l] = r[4], r[5], r[6], r[7]
                    K[m, 8, l], K[m, 9, l], K[m, 10, l], K[m, 11, l] = r[8], r[9], r[10], r[11]
            acc += K[1, 0, 0]
        return acc

    @numba.njit(parallel=True, error_model="numpy", fastmath=fastmath)
    def rhs_only(y0, evals, threads):
        """`evals` evaluations of the vector field per trajectory, in the same
        lanes and nothing else; returns a checksum (nothing is optimised away)."""
        total = np.zeros(threads, dtype)
        for w in numba.prange(threads):
            total[w] = rhs_worker(w, y0, evals, threads)
        return total.sum()

    return run, rhs_only


def t1_floor(t1, dtype=np.float64):
    """t1 less 100 ulp (diffrax's clip of a last step to t1)."""
    x = np.asarray(t1, dtype)
    for _ in range(100):
        x = np.nextafter(x, np.asarray(-np.inf, dtype))
    return x


def integrate(run, y0, *, t1, rtol, atol, dt0, threads, dtype=np.float64, max_steps=200_000):
    """Final states, result codes and step counts of every trajectory."""
    f = np.dtype(dtype).type
    y = np.ascontiguousarray(y0, dtype)
    n = y.shape[0]
    out = np.full((n, 12), np.inf, dtype)
    code = np.full(n, -1, np.int32)
    steps = np.zeros(n, np.int64)
    run(y, f(t1), t1_floor(t1, dtype), f(rtol), f(atol), f(dt0), max_steps, threads, out, code,
        steps)  # fmt: skip
    return out, code, steps


def pin(cpus):
    """Restrict every thread of this process to `cpus`."""
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), cpus)
        except OSError:  # a thread that has just ended
            pass


def compare(system, workload, *, sizes=(4096, 16384), cores=(1, 2), dtypes=("float64", "float32"),
            rounds=5, t1, rtol, atol):  # fmt: skip
    """parajax.simulate_ensemble against the peer, in interleaved rounds.

    The peer runs twice: compiled with numba's defaults (IEEE rules, the
    technique as specified: `peer`) and with multiply-adds fused (fastmath
    "contract", the one relaxation parajax's lanes use: `peer_contract`).
    Every round times each (size, cores, dtype) configuration once for each
    of the three methods, their order rotating from round to round; the
    result per configuration is the median over rounds of the per-round
    ratio parajax/peer, with its spread. All run `c` threads pinned to `c`
    CPUs. Before timing, each configuration's steps and result codes are
    compared member by member. The RHS-only bound is the peer's vector
    field alone (in both compilations), evaluated as often per trajectory as
    parajax evaluates it (6 per step, plus the first), timed in the same
    rounds; the fraction of it reached is taken per round, then its median."""
    import parajax as pj

    all_cpus = sorted(os.sched_getaffinity(0))
    a = system.aero
    consts = (system.k, system.i, system.r_c, system.r_ch, system.C_T0, a.alpha0, a.C_Na, a.C_Ta)
    peers = {
        (who, dt): build(consts, dtype=dt, fastmath=fm)
        for who, fm in (("peer", False), ("peer_contract", {"contract"}))
        for dt in dtypes
    }
    cases = {n: workload(n)[1] for n in sizes}
    configs = [(n, c, dt) for n in sizes for c in cores for dt in dtypes]
    methods = ("peer", "peer_contract", "parajax")

    def run_parajax(n, c, dt):
        return pj.simulate_ensemble(system, cases[n], t1, ts=[t1], rtol=rtol, atol=atol,
                                    dtype=dt, backend="numba", threads=c)  # fmt: skip

    def run_peer(who, n, c, dt):
        numba.set_num_threads(c)
        return integrate(peers[who, dt][0], cases[n], t1=t1, rtol=rtol, atol=atol, dt0=0.01,
                         threads=c, dtype=dt)  # fmt: skip

    out = {}
    for n, c, dt in configs:  # compile, and the agreement of every member
        tr = run_parajax(n, c, dt)
        fin, code, steps = run_peer("peer", n, c, dt)
        _, code_c, steps_c = run_peer("peer_contract", n, c, dt)
        ok = np.asarray(tr.result) == 0
        out[f"n{n}_{c}core_{dt}"] = {
            "steps_identical": bool(np.array_equal(np.asarray(tr.num_steps), steps)),
            "codes_identical": bool(np.array_equal(np.asarray(tr.result), code)),
            "steps_identical_peer_contract": bool(
                np.array_equal(np.asarray(tr.num_steps), steps_c)
            ),
            "codes_identical_peer_contract": bool(np.array_equal(np.asarray(tr.result), code_c)),
            "max_abs_diff_final": float(np.max(np.abs(np.asarray(tr.state)[ok, -1] - fin[ok]))),
            "rhs_per_traj": float(np.mean(6 * np.asarray(tr.num_steps) + 1)),
            "steps_mean_parajax": float(np.mean(np.asarray(tr.num_steps))),
            "steps_mean_peer": float(np.mean(steps)),
            **{who: [] for who in methods},
        }
    bounds = (("rhs", "peer"), ("rhs_contract", "peer_contract"))
    for n, c, dt in configs:
        rec = out[f"n{n}_{c}core_{dt}"]
        rec["evals"] = int(round(rec["rhs_per_traj"]))
        rec["y"] = np.ascontiguousarray(cases[n], dt)
        for key, who in bounds:
            rec[key] = []
            peers[who, dt][1](rec["y"][:64], 6, c)  # compile
    # Every round times, per configuration, the three methods and the two
    # RHS-only loops, in an order rotating from round to round; each ratio
    # and fraction is taken within a round, then its median over rounds.
    timed = methods + tuple(key for key, _ in bounds)
    for r in range(rounds):
        for n, c, dt in configs:
            pin(set(all_cpus[:c]))
            rec = out[f"n{n}_{c}core_{dt}"]
            for who in timed[r % 5 :] + timed[: r % 5]:
                t = time.perf_counter()
                if who == "parajax":
                    run_parajax(n, c, dt)
                elif who in methods:
                    run_peer(who, n, c, dt)
                else:
                    numba.set_num_threads(c)
                    peers[dict(bounds)[who], dt][1](rec["y"], rec["evals"], c)
                rec[who].append(n / (time.perf_counter() - t))
    pin(set(all_cpus))
    for rec in out.values():
        del rec["y"], rec["evals"]
        par = np.array(rec["parajax"])
        for who, suffix in (("peer", ""), ("peer_contract", "_contract")):
            ratios = par / np.array(rec[who])
            rec[f"ratio_vs_numba_lanes{suffix}"] = float(np.median(ratios))
            rec[f"ratio_spread{suffix}"] = [float(ratios.min()), float(ratios.max())]
            rec[f"{who}_traj_per_s"] = float(np.median(rec[who]))
        # the same ratio per step taken (it differs only where the step
        # counts do, in float32)
        rec["ratio_per_step"] = rec["ratio_vs_numba_lanes"] * (
            rec["steps_mean_parajax"] / rec["steps_mean_peer"]
        )
        rec["parajax_traj_per_s"] = float(np.median(par))
        for key, suffix in (("rhs", ""), ("rhs_contract", "_contract")):
            bound = np.array(rec[key])
            rec[f"{key.replace('rhs', 'rhs_only')}_traj_per_s"] = float(np.median(bound))
            frac = par / bound
            rec[f"fraction_of_rhs_bound{suffix}"] = float(np.median(frac))
            rec[f"fraction_of_rhs_bound{suffix}_spread"] = [float(frac.min()), float(frac.max())]
            for who in ("peer", "peer_contract"):
                rec[f"{who}_fraction_of_rhs_bound{suffix}"] = float(
                    np.median(np.array(rec[who]) / bound)
                )
        for who in timed:
            rec[f"rounds_{who}"] = rec.pop(who)
    return out
