"""A large dispersion: wall time, members/s and peak memory of
`run_dispersion` on N members, against `descend` member by member.

Workload: the personnel canopy (`parajax/examples/personnel.toml`) released
at 1500 m over ground at 500 m, heading 30 deg, in a uniform 6 m/s wind
from 250 deg with Gaussian uncertainty (wind_east std 1.5 m/s, wind_north
1.0 m/s, wind_scale 1 +- 0.1) and a release pitch drawn in +-10 deg, seed
5, chunks of `--chunk` members. The run writes its Zarr store, dataset,
GIS files, figure and summary into a temporary directory (all of it timed).

  dispersion   `run_dispersion` on all N members, first call (the compile
               of the chunk's solve included) in this process
  loop         `descend` on `--loop-n` of the same members, one call each
               after a warm-up call, with the run's max_time and save_every

Prints one JSON line: wall_s, members_per_s, peak_rss_mib (this process's
peak resident memory, from getrusage), the loop's members/s and
`ratio_dispersion_vs_loop`; the kσ ellipses' coverage is printed too.

Usage:
  python benchmarks/dispersion_scale.py --json              # N = 100 000
  python benchmarks/dispersion_scale.py --samples 4096 --json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import sys
import tempfile
import time

CFG = os.path.join(os.path.dirname(__file__), "..", "parajax", "examples", "personnel.toml")


def spec(n: int, chunk: int) -> dict:
    return {
        "system": os.path.abspath(CFG),
        "samples": n,
        "seed": 5,
        "chunk_size": chunk,
        "release": {"latitude": 46.95, "longitude": 7.45, "altitude": 1500.0,
                    "ground_altitude": 500.0, "heading_deg": 30.0},
        "target": {"latitude": 46.957, "longitude": 7.457},
        "wind": {"speed": 6.0, "direction_deg": 250.0},
        "random": {
            "wind_east": {"dist": "normal", "mean": 0.0, "std": 1.5},
            "wind_north": {"dist": "normal", "mean": 0.0, "std": 1.0},
            "wind_scale": {"dist": "normal", "mean": 1.0, "std": 0.1, "low": 0.5, "high": 1.5},
            "pitch_deg": {"dist": "uniform", "low": -10.0, "high": 10.0},
        },
    }  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--chunk", type=int, default=1024)
    ap.add_argument("--loop-n", type=int, default=8)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    import numpy as np

    import parajax as pj
    from parajax._dispersion.fly import plan
    from parajax._dispersion.run import run_dispersion

    s = spec(a.samples, a.chunk)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        r = run_dispersion(s, os.path.join(tmp, "run"), progress=False)
        wall = time.perf_counter() - t0
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        store_mib = (
            sum(
                os.path.getsize(os.path.join(d, f))
                for d, _, fs in os.walk(os.path.join(tmp, "run"))
                for f in fs
            )
            / 2**20
        )
    # the same members one by one through descend
    p = plan(s)
    lv = p.levels
    d = math.radians(250.0)
    times = []
    for i in range(a.loop_n + 1):
        sc = p.draws["wind_scale"][i]
        e = -6.0 * math.sin(d) * sc + p.draws["wind_east"][i]
        n = -6.0 * math.cos(d) * sc + p.draws["wind_north"][i]
        psi = math.radians(30.0)
        x1, y1 = e * math.sin(psi) + n * math.cos(psi), e * math.cos(psi) - n * math.sin(psi)
        wind = pj.TableWind(lv[0], [x1, x1], [y1, y1], 1500.0)
        t = time.perf_counter()
        pj.descend(CFG, 1500.0, to_altitude=500.0, wind=wind, pitch=float(p.pitch[i]),
                   max_time=r.max_time, save_every=r.save_every)  # fmt: skip
        if i:  # the first call compiles
            times.append(time.perf_counter() - t)
    loop = len(times) / sum(times)
    out = {
        "benchmark": "dispersion_scale",
        "samples": a.samples,
        "chunk_size": a.chunk,
        "landed": int(np.asarray(r.dataset["landed"]).sum()),
        "wall_s": round(wall, 2),
        "members_per_s": round(a.samples / wall, 1),
        "peak_rss_mib": round(rss, 1),
        "run_directory_mib": round(store_mib, 2),
        "loop_members_per_s": round(loop, 2),
        "ratio_dispersion_vs_loop": round(a.samples / wall / loop, 2),
        "coverage": {
            f"{el.k:g}": [round(el.coverage, 4), round(el.expected, 4)] for el in r.stats.ellipses
        },  # fmt: skip
        "cpu_count": os.cpu_count(),
    }
    print(json.dumps(out) if a.json else json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
