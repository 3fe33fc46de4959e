"""Benchmark: the exact coning solution for 10^4 systems in one vmapped call.

Prints one JSON line: the batch time (compile excluded, best of `repeats`),
the per-system time of a Python loop of single-system `coning` calls on a
subset, measured in the same run, and their ratio. Not part of the tests.

    python benchmarks/coning_batch.py [--n 10000] [--loop 100]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax
import numpy as np

import parajax as pj


def random_systems(n: int, seed: int = 0) -> pj.System:
    rng = np.random.default_rng(seed)

    def u(lo, hi):
        return rng.uniform(lo, hi, n)

    return pj.System(
        k=u(0.5, 5.0),
        i=u(0.3, 3.0),
        r_c=u(0.02, 0.5),
        r_ch=u(0.0, 0.2),
        C_T0=u(0.4, 1.2),
        aero=pj.PolynomialAero(np.radians(u(5.0, 35.0)), u(0.05, 1.0), u(-0.4, 0.0)),
    )


def member(system, j):
    return jax.tree_util.tree_map(lambda x: x[j] if hasattr(x, "shape") else x, system)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--loop", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    systems = random_systems(args.n)
    t = time.perf_counter()
    sol = pj.coning(systems)
    jax.block_until_ready(sol.beta)
    first = time.perf_counter() - t
    best = np.inf
    for _ in range(args.repeats):
        t = time.perf_counter()
        sol = pj.coning(systems)
        jax.block_until_ready(sol.beta)
        best = min(best, time.perf_counter() - t)

    # Baseline: a Python loop of single-system calls (compiled once, warmed up).
    jax.block_until_ready(pj.coning(member(systems, 0)).beta)
    t = time.perf_counter()
    loop_beta = []
    for j in range(args.loop):
        s = pj.coning(member(systems, j))
        loop_beta.append(float(s.beta))
    loop_per = (time.perf_counter() - t) / args.loop
    same = np.allclose(
        np.asarray(sol.beta)[: args.loop], np.array(loop_beta), rtol=1e-14, equal_nan=True
    )
    batch_per = best / args.n
    print(
        json.dumps(
            {
                "benchmark": "coning_batch",
                "n_systems": args.n,
                "valid_fraction": float(np.mean(np.asarray(sol.valid))),
                "batch_first_call_s": first,
                "batch_s": best,
                "batch_per_system_us": batch_per * 1e6,
                "loop_systems": args.loop,
                "loop_per_system_us": loop_per * 1e6,
                "speedup_vs_loop": loop_per / batch_per,
                "loop_equals_batch": bool(same),
                "device": jax.devices()[0].platform,
                "machine": platform.machine(),
            }
        )
    )


if __name__ == "__main__":
    main()
