"""Why no two float32 integrators take identical steps at the benchmark's tolerance.

The ensemble benchmark (`ensemble.py`) asks every method for identical step
counts and result codes. In float64 they hold member by member for every
pair of implementations. In float32 they cannot: at rtol = 1e-6 the error
estimate of a step is made of float32 rounding as much as of truncation
error, so any two implementations whose operations round differently (the
order of a sum, a fused multiply-add, the arctan2 or sqrt of a library)
accept different steps. This script shows it in two measurements, on the
benchmark's workload (the basic system, disturbances uniform in +-40 deg,
t* = 200, rtol = 1e-6, atol = 1e-8, first step 0.01):

1. **Pairs of integrators.** Four integrators of the same Tsit5 with the
   same controller (diffrax's `diffeqsolve` vmapped, parajax's JAX kernel,
   parajax's numba lanes, the numba peer of `numba_peer.py`) run the same N
   members; for every pair the fraction of members with identical step
   counts and identical result codes is reported, in float64 and float32.
   Two XLA programs of diffrax's own arithmetic differ in float32 as much
   as XLA and numba do.
2. **The error estimate's rounding.** Along float64 trajectories of M
   members (every accepted step's state and size, from diffrax), the scaled
   error norm of that step is evaluated again in float64 and in float32 with
   two orders of the same sum (Tsit5's sum_j e_j k_j forwards and
   backwards). The relative difference of the two float32 norms is the
   rounding noise any two implementations see; the fraction of steps whose
   accept decision (norm < 1) flips between them, and the spread of the
   next step's size (norm^(-1/5)), follow from it.

Usage:
  python benchmarks/float32_steps.py --json [--n 1024] [--m 16] [--no-peer]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=1")

import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

T1, RTOL, ATOL, DT0 = 200.0, 1e-6, 1e-8, 0.01


def cast(system, dtype):
    """The system with its float leaves in `dtype`."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    arrays, static = eqx.partition(system, eqx.is_inexact_array)
    return eqx.combine(jax.tree.map(lambda x: jnp.asarray(x, dtype), arrays), static)


def diffrax_batch(system, y0, dtype, *, save_steps=False):
    """diffrax's diffeqsolve (Tsit5, PIDController, the benchmark's first
    step), vmapped, in `dtype`: (final states, steps, result codes), or
    with save_steps every accepted step's (t, y) as well."""
    import diffrax
    import jax
    import jax.numpy as jnp

    import parajax as pj

    sys_d = cast(system, dtype)
    term = diffrax.ODETerm(pj.vector_field)
    saveat = diffrax.SaveAt(steps=True) if save_steps else diffrax.SaveAt(t1=True)

    def one(y):
        sol = diffrax.diffeqsolve(
            term,
            diffrax.Tsit5(),
            jnp.asarray(0.0, dtype),
            jnp.asarray(T1, dtype),
            jnp.asarray(DT0, dtype),
            y,
            args=sys_d,
            saveat=saveat,
            stepsize_controller=diffrax.PIDController(rtol=RTOL, atol=ATOL),
            max_steps=20_000 if save_steps else 1_000_000,
            throw=False,
        )
        return sol.ts, sol.ys, sol.stats["num_steps"], sol.result._value

    ts, ys, steps, res = jax.jit(jax.vmap(one))(jnp.asarray(y0, dtype))
    return np.asarray(ts), np.asarray(ys), np.asarray(steps), np.asarray(res)


def pairs(system, y0, peer=True):
    """Fraction of members with identical steps and codes, for every pair of
    the four integrators (three without the peer), in float64 and float32."""
    from numba_peer import build, integrate

    import parajax as pj

    a = system.aero
    consts = (system.k, system.i, system.r_c, system.r_ch, system.C_T0, a.alpha0, a.C_Na, a.C_Ta)
    out = {}
    for dt in ("float64", "float32"):
        runs = {}
        _, _, s, r = diffrax_batch(system, y0, dt)
        # diffrax's RESULTS: 0 success; a member that stops on an event is
        # not part of this workload (the disturbances stay in range)
        runs["diffrax"] = (s, np.where(r == 0, 0, -1))
        for backend in ("jax", "numba"):
            tr = pj.simulate_ensemble(system, y0, T1, ts=[T1], rtol=RTOL, atol=ATOL, dt0=DT0,
                                      dtype=dt, backend=backend)  # fmt: skip
            code = np.asarray(tr.result)
            runs[f"parajax_{backend}"] = (np.asarray(tr.num_steps), np.where(code == 0, 0, -1))
        if peer:
            run, _ = build(consts, dtype=dt)
            _, code, steps = integrate(run, y0, t1=T1, rtol=RTOL, atol=ATOL, dt0=DT0, threads=1,
                                       dtype=dt)  # fmt: skip
            runs["peer"] = (steps, np.where(code == 0, 0, -1))
        names = list(runs)
        rec = {"steps_mean": {k: float(np.mean(v[0])) for k, v in runs.items()}}
        for i, p in enumerate(names):
            for q in names[i + 1 :]:
                (sp, cp), (sq, cq) = runs[p], runs[q]
                rec[f"{p}~{q}"] = {
                    "steps_identical_fraction": float(np.mean(sp == sq)),
                    "codes_identical_fraction": float(np.mean(cp == cq)),
                    "max_step_difference": int(np.max(np.abs(sp.astype(int) - sq.astype(int)))),
                }
        out[dt] = rec
    return out


def error_norms(system, y0):
    """The scaled error norm of every accepted float64 step of the members
    y0, evaluated again in float64 and in float32 forwards and backwards."""
    import jax
    import jax.numpy as jnp

    import parajax as pj
    from parajax._solve import TSIT5_A, TSIT5_B, TSIT5_E

    ts, ys, _, _ = diffrax_batch(system, y0, "float64", save_steps=True)

    def norm(y, h, sys_d, dtype, backwards):
        ks = [pj.vector_field(0.0, y, sys_d)]
        for a in TSIT5_A:
            inc = sum(jnp.asarray(c, dtype) * k for c, k in zip(a, ks))
            ks.append(pj.vector_field(0.0, y + h * inc, sys_d))
        y1 = y + h * sum(jnp.asarray(c, dtype) * k for c, k in zip(TSIT5_B, ks))
        terms = [jnp.asarray(c, dtype) * k for c, k in zip(TSIT5_E, ks)]
        order = terms[::-1] if backwards else terms
        e = order[0]
        for x in order[1:]:
            e = e + x
        scale = ATOL + RTOL * jnp.maximum(jnp.abs(y), jnp.abs(y1))
        return jnp.sqrt(jnp.mean(jnp.square(h * e / scale)))

    res = {}
    for dt in ("float64", "float32"):
        sys_d = cast(system, dt)
        for backwards in (False, True):
            f = jax.jit(jax.vmap(lambda y, h, s=sys_d, d=dt, b=backwards: norm(y, h, s, d, b)))
            vals = []
            for m in range(y0.shape[0]):
                k = int(np.isfinite(ts[m]).sum())  # the accepted steps (their ends)
                starts = np.concatenate([y0[m][None], ys[m, : k - 1]])
                y = jnp.asarray(starts, dt)
                h = jnp.asarray(np.diff(np.concatenate([[0.0], ts[m, :k]])), dt)
                vals.append(np.asarray(f(y, h), np.float64))
            res[(dt, backwards)] = np.concatenate(vals)
    e64 = res[("float64", False)]
    f32a, f32b = res[("float32", False)], res[("float32", True)]
    e64b = res[("float64", True)]
    rel32 = np.abs(f32a - f32b) / e64
    rel64 = np.abs(res[("float64", False)] - e64b) / e64
    dev32 = np.abs(f32a - e64) / e64
    q = lambda x: {k: float(np.quantile(x, p)) for k, p in (("median", 0.5), ("p90", 0.9))}
    return {
        "accepted_steps": int(e64.size),
        "norm_median_float64": float(np.median(e64)),
        "float64_two_orders_rel_diff": q(rel64),
        "float32_two_orders_rel_diff": q(rel32),
        "float32_vs_float64_rel_diff": q(dev32),
        "float32_accept_flips_between_orders": float(np.mean((f32a < 1) != (f32b < 1))),
        "float32_accept_flips_vs_float64": float(np.mean((f32a < 1) != (e64 < 1))),
        "float64_accept_flips_between_orders": float(np.mean((e64 < 1) != (e64b < 1))),
        "float32_next_step_rel_spread_median": float(
            np.median(np.abs((f32a / f32b) ** -0.2 - 1.0))
        ),
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--n", type=int, default=1024, help="members for the pairs (default 1024)")
    p.add_argument("--m", type=int, default=16, help="members for the error norms (default 16)")
    p.add_argument("--no-peer", action="store_true", help="leave out the numba peer")
    p.add_argument("--json", action="store_true", help="print one JSON line")
    args = p.parse_args(argv)
    from ensemble import machine, workload

    t = time.perf_counter()
    system, y0 = workload(args.n)
    rec = {
        "benchmark": "float32_steps",
        "n": args.n,
        "m": args.m,
        "t1": T1,
        "rtol": RTOL,
        "atol": ATOL,
        "pairs": pairs(system, y0, peer=not args.no_peer),
        "error_norm": error_norms(system, y0[: args.m]),
        "machine": machine(),
        "python": platform.python_version(),
    }
    rec["wall_s"] = round(time.perf_counter() - t, 1)
    print(json.dumps(rec) if args.json else json.dumps(rec, indent=1))


if __name__ == "__main__":
    main()
