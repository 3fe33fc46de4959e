"""Benchmark: `find_threshold` with its classification solves on the fast
ensemble path against the vmapped diffrax path, timed in the same run.

Workload: the basic system (Eq. 31, `presets.white_wolf()`), coning
thresholds along --n directions spread evenly over the (pitch, lateral)
circle, with the library's default search settings (t1 = 600, n_scan = 20,
rtol = 1e-8). The classification solves (the bracket scan, the verification
probes, the bisection fallback) need no derivatives; the Newton steps use
forward-mode tangents through diffrax in both variants.

Prints one JSON line: wall time of a first call (compiles included) and of a
warm call for each variant, the time inside the classification solves, the
warm ratio, and the largest threshold difference between the two variants
(they take the same Tsit5 steps except near save times, which the fast path
hits exactly rather than interpolates). Not part of the tests.

    python benchmarks/threshold.py [--n 16] [--out FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time

if __name__ == "__main__":
    # both CPU cores as JAX devices, as a user of the fast path does
    os.environ.setdefault(
        "XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}"
    )

import jax  # noqa: E402
import numpy as np  # noqa: E402

import parajax as pj  # noqa: E402
from parajax import _threshold as T  # noqa: E402


def run(system, dirs, fast):
    """(first-call s, warm s, classify s of the warm call, result)."""
    solvers = T.make_solvers(fast)
    spent = {"classify": 0.0}

    def timed_classify(*a):
        t = time.perf_counter()
        out = jax.block_until_ready(solvers.classify(*a))
        spent["classify"] += time.perf_counter() - t
        return out

    timed = dataclasses.replace(solvers, classify=timed_classify)
    t = time.perf_counter()
    pj.find_threshold(system, dirs, mode="coning", solvers=timed)
    first = time.perf_counter() - t
    spent["classify"] = 0.0
    t = time.perf_counter()
    res = pj.find_threshold(system, dirs, mode="coning", solvers=timed)
    warm = time.perf_counter() - t
    return first, warm, spent["classify"], res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=16, help="directions (default 16)")
    ap.add_argument("--out", default=None, help="also write the JSON line here")
    args = ap.parse_args(argv)
    if args.n < 1:
        ap.error("--n must be positive")
    system = pj.presets.white_wolf()
    ang = np.linspace(0.0, 2.0 * np.pi, args.n, endpoint=False)
    dirs = np.stack([np.cos(ang), np.sin(ang), 0.0 * ang, 0.0 * ang], 1)
    load0 = os.getloadavg()[0]
    out = {"n_directions": args.n}
    results = {}
    for name, fast in (("diffrax", False), ("fast", True)):
        first, warm, cls, res = run(system, dirs, fast)
        out[name] = {
            "first_call_s": first,
            "warm_s": warm,
            "warm_classify_s": cls,
            "solves": int(np.sum(res.solves)),
        }
        results[name] = res
    a = np.asarray(results["diffrax"].threshold_deg)
    b = np.asarray(results["fast"].threshold_deg)
    both = np.isfinite(a) & np.isfinite(b)
    out["same_found"] = bool(np.array_equal(np.isfinite(a), np.isfinite(b)))
    out["max_threshold_diff_deg"] = float(np.max(np.abs(a[both] - b[both]))) if both.any() else 0.0
    out["xtol_deg"] = 0.01
    out["ratio_warm"] = out["diffrax"]["warm_s"] / out["fast"]["warm_s"]
    out["ratio_warm_classify"] = out["diffrax"]["warm_classify_s"] / out["fast"]["warm_classify_s"]
    out["devices"] = [str(d) for d in jax.devices()]
    out["load_avg"] = [load0, os.getloadavg()[0]]
    out["machine"] = {"cpu_count": os.cpu_count(), "platform": platform.platform()}
    line = json.dumps(out)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(line + "\n")
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
