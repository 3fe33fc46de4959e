"""Real air in the Monte Carlo studies, before and after the fast paths:
`parajax gust` on the SDE path against the fast turbulence path, and a
10^4-case gust sweep on the diffrax path against the numba lanes.

  gust     `parajax gust --preset white-wolf --flights F --intensities
           0,0.01,...,0.15` (12 intensities; F = 1000 gives the 12 000
           flights of docs/wind.md), each path in a fresh process with an
           empty compilation cache, compile included, as a user meets it:
           `--path sde` (the SDE at dt = 0.1 t*, noise per step) and
           `--path fast` (the air sampled on a 0.5 t* grid, flown by the lanes)
  sweep    `parajax.sweep` of 10^4 cases in this process (workers = 1): a
           1 - cos gust in time (length 10 t*, start 5 t*) of amplitude
           0..0.5 V0 (100 values) times a release pitch of -30..30 deg (100
           values) on the basic system, t1 = 200 t*; once as it runs (the
           numba lanes) and once with `simulate_ensemble` held to
           backend="jax" (one vmapped diffrax solve per chunk, the path gust
           cases took before the lanes had wind); compile included, then
           each again in the same process (compiled)

Prints one JSON line: the wall seconds of each and the ratios
`ratio_gust_sde_vs_fast` and `ratio_sweep_jax_vs_lanes` (before over after),
and whether the two sweeps classify every case alike.

Usage:
  python benchmarks/gust_study.py --json              # F = 1000, 10^4 cases
  python benchmarks/gust_study.py --quick --json      # F = 50, 400 cases
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

INTENSITIES = "0,0.01,0.02,0.03,0.04,0.05,0.06,0.07,0.08,0.1,0.12,0.15"


def gust_wall(path: str, flights: int) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PARAJAX_CACHE_DIR=os.path.join(tmp, "cache"),
                   JAX_COMPILATION_CACHE_DIR=os.path.join(tmp, "cache"))  # fmt: skip
        cmd = [sys.executable, "-m", "parajax._cli.main", "gust", "--preset", "white-wolf",
               "--flights", str(flights), "--intensities", INTENSITIES, "--path", path,
               "--json"]  # fmt: skip
        t = time.perf_counter()
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t
    rows = json.loads(out.stdout)["rows"]
    return wall, {f"{r['intensity']:g}": round(r["coning_fraction"], 4) for r in rows}


def sweep_wall(n_side: int, backend: str | None) -> tuple[float, object]:
    import numpy as np

    import parajax as pj
    from parajax import _ensemble

    spec = {
        "run": {"t1": 200.0},
        "wind": {"gust_along": "time", "gust_length": 10.0, "gust_start": 5.0},
        "grid": {
            "gust_amplitude": {"start": 0.0, "stop": 0.5, "num": n_side},
            "pitch_deg": {"start": -30.0, "stop": 30.0, "num": n_side},
        },
    }
    real = _ensemble.simulate_ensemble
    if backend is not None:
        _ensemble.simulate_ensemble = lambda *a, **k: real(*a, **{**k, "backend": backend})
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            ds = pj.sweep(spec, os.path.join(tmp, "g.zarr"), workers=1, progress=False)
            wall = time.perf_counter() - t
            motion = np.asarray(ds["motion"]).copy()
    finally:
        _ensemble.simulate_ensemble = real
    return wall, motion


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flights", type=int, default=1000)
    ap.add_argument("--side", type=int, default=100, help="sweep cases = side^2")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.quick:
        a.flights, a.side = 50, 20
    sde, sde_f = gust_wall("sde", a.flights)
    fast, fast_f = gust_wall("fast", a.flights)
    lanes, m_lanes = sweep_wall(a.side, None)
    jaxp, m_jax = sweep_wall(a.side, "jax")
    # again, compiled: the solves alone
    lanes_warm, _ = sweep_wall(a.side, None)
    jax_warm, _ = sweep_wall(a.side, "jax")
    import numpy as np

    out = {
        "benchmark": "gust_study",
        "gust_flights": 12 * a.flights,
        "gust_sde_s": round(sde, 1),
        "gust_fast_s": round(fast, 1),
        "ratio_gust_sde_vs_fast": round(sde / fast, 2),
        "coning_fraction_sde": sde_f,
        "coning_fraction_fast": fast_f,
        "sweep_cases": a.side**2,
        "sweep_jax_s": round(jaxp, 1),
        "sweep_lanes_s": round(lanes, 1),
        "ratio_sweep_jax_vs_lanes": round(jaxp / lanes, 2),
        "sweep_jax_warm_s": round(jax_warm, 1),
        "sweep_lanes_warm_s": round(lanes_warm, 1),
        "ratio_sweep_jax_vs_lanes_warm": round(jax_warm / lanes_warm, 2),
        "sweep_same_classes": bool(np.array_equal(m_lanes, m_jax)),
        "sweep_classes_differ": int(np.sum(m_lanes != m_jax)),
        "cpu_count": os.cpu_count(),
        "load_avg": [round(x, 2) for x in os.getloadavg()],
    }
    print(json.dumps(out) if a.json else json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
