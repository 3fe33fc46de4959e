"""The coning threshold of real canopies against the horizon, beside a direct
lateral scan (docs/large-disturbance.md, "A cargo canopy").

Run from the repository root:

    python tests/threshold_horizon_table.py [FACTORS]

For each canopy (parajax/examples/cargo.toml, personnel.toml) and each horizon
T = factor x `default_horizon` (factors 1, 2, 4, 8, 16 by default), it runs
`find_threshold(system, "lateral", "coning", t1=T)` and a direct scan of
lateral seeds 0.5-40 deg in 0.5 deg steps classified at T (sampled as
`late_samples` says; the first coning
seed, and how many seeds below it have not settled), and the same at the
horizon of a descent from 2000 m (`descent_horizon`). It prints the Markdown
table of the docs and writes docs/data/threshold-horizon.csv.
Not collected by pytest (the file name does not start with test_).
"""

from __future__ import annotations

import csv
import os
import sys
import time
from pathlib import Path

import numpy as np

import parajax as pj
from parajax._horizon import late_samples

EXAMPLES = Path(pj.__file__).resolve().parent / "examples"
CANOPIES = ("cargo", "personnel")
SEEDS_DEG = np.arange(0.5, 40.01, 0.5)
RELEASE_M = 2000.0


def direct_scan(system, t1):
    """(first coning seed in deg or NaN, unsettled/decaying seeds below it)."""
    lat = np.radians(SEEDS_DEG)
    n = min(late_samples(system, t1, 121), 2**30 // (96 * lat.size))
    traj = pj.simulate_ensemble(
        system,
        pj.disturb(system, 0.0 * lat, lat),
        t1,
        ts=np.linspace(0.75 * t1, t1, n),
        max_steps=20_000_000,
    )
    motion = np.asarray(pj.classify(traj, late_fraction=1.0).motion)
    cone = np.flatnonzero(motion == pj.Motion.coning)
    first = cone[0] if cone.size else motion.size
    open_ = int(np.sum(~pj.is_settled(motion[:first])))
    return (float(SEEDS_DEG[first]) if cone.size else float("nan")), open_


def row(name, system, t1, label):
    t = time.perf_counter()
    r = pj.find_threshold(system, "lateral", "coning", t1=t1, max_steps=20_000_000)
    scan_deg, open_ = direct_scan(system, t1)
    return {
        "canopy": name,
        "horizon": label,
        "t1": t1,
        "threshold_deg": float(r.threshold_deg),
        "verified": bool(r.verified),
        "method": str(r.method),
        "scan_first_coning_deg": scan_deg,
        "scan_unsettled_below": open_,
        "reason": str(r.reason),
        "seconds": time.perf_counter() - t,
    }


def main(argv):
    factors = [float(f) for f in argv[1].split(",")] if len(argv) > 1 else [1, 2, 4, 8, 16]
    rows = []
    for name in CANOPIES:
        path = EXAMPLES / f"{name}.toml"
        system = pj.load_config(path)
        t0, _ = pj.default_horizon(system)
        td, _ = pj.descent_horizon(path, RELEASE_M)
        rows.append(row(name, system, td, f"descent from {RELEASE_M:g} m"))
        print(rows[-1], flush=True)
        for f in factors:
            rows.append(row(name, system, f * t0, f"{f:g} x default"))
            print(rows[-1], flush=True)
    print()
    print(
        "| canopy | horizon | t* | threshold (deg) | verified | direct scan: first coning (deg) |"
        " seeds below it not settled |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        thr = "—" if not np.isfinite(r["threshold_deg"]) else f"{r['threshold_deg']:.2f}"
        scan = (
            "—"
            if not np.isfinite(r["scan_first_coning_deg"])
            else f"{r['scan_first_coning_deg']:g}"
        )
        print(
            f"| {r['canopy']} | {r['horizon']} | {r['t1']:.4g} | {thr} | {r['verified']} |"
            f" {scan} | {r['scan_unsettled_below']} |"
        )
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, "..", "docs", "data", "threshold-horizon.csv")
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("wrote", os.path.normpath(path))


if __name__ == "__main__":
    main(sys.argv)
