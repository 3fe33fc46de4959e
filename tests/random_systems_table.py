"""The class of random systems at their default horizon against a run 8x as long
(docs/large-disturbance.md, "Random systems").

Run from the repository root:

    python tests/random_systems_table.py [N] [SEED] [planar]

Systems are drawn over the ranges a user can give (k != i, C_Na 0.05-0.8,
alpha0 8-35 deg, C_Ta -0.4-0, with the Eq. 32 polynomial curves), each with
one random disturbance. Each is integrated to its own `default_horizon` T
and, separately, to 8 T, and classified over the last quarter of each run,
sampled 16 times per fastest linear period (`late_samples`).
It prints the Markdown table of the docs and writes docs/data/random-systems.csv
(random-systems-planar.csv with `planar`: pitch disturbances alone).
`tests/test_random_systems.py` runs the same code on a smaller draw.
Not collected by pytest (the file name does not start with test_).
"""

from __future__ import annotations

import csv
import math
import os
import sys
import time

import numpy as np

import parajax as pj
from parajax._horizon import default_horizon, late_samples

#: the horizon factor of the long run
FACTOR = 8
#: classes a long run must not contradict: a limit cycle that then decays,
#: or a glide / decay that then cones or oscillates
LIMIT_CYCLES = (pj.Motion.pitching_oscillation, pj.Motion.coning)
GLIDING = (pj.Motion.glide, pj.Motion.decaying)


def draw(n: int, seed: int, planar: bool = False):
    """n random systems (one batched System) and a disturbance each (n, 12),
    with the drawn parameters as a dict of arrays. `planar`: pitch
    disturbances alone (lateral = p = 0), the kind that throws a canopy into
    a pitching oscillation."""
    rng = np.random.default_rng(seed)
    par = {
        "k": rng.uniform(0.5, 10.0, n),
        "i": rng.uniform(0.3, 5.0, n),
        "r_c": rng.uniform(0.0, 0.6, n),
        "r_ch": rng.uniform(0.0, 0.3, n),
        "C_T0": rng.uniform(0.4, 1.2, n),
        "alpha0_deg": rng.uniform(8.0, 35.0, n),
        "C_Na": rng.uniform(0.05, 0.8, n),
        "C_Ta": rng.uniform(-0.4, 0.0, n),
        "pitch_deg": rng.uniform(-40.0, 40.0, n),
        "lateral_deg": rng.uniform(-40.0, 40.0, n),
        "p": rng.uniform(-0.05, 0.05, n),
        "q": rng.uniform(-0.05, 0.05, n),
    }
    if planar:
        par["lateral_deg"] = np.zeros(n)
        par["p"] = np.zeros(n)
    system = pj.System(
        k=par["k"],
        i=par["i"],
        r_c=par["r_c"],
        r_ch=par["r_ch"],
        C_T0=par["C_T0"],
        aero=pj.PolynomialAero(np.radians(par["alpha0_deg"]), par["C_Na"], par["C_Ta"]),
    )
    y0 = pj.disturb(
        system,
        np.radians(par["pitch_deg"]),
        np.radians(par["lateral_deg"]),
        p=par["p"],
        q=par["q"],
    )
    return system, np.asarray(y0), par


def member(system, j):
    """Member j of a flat batched System."""
    import equinox as eqx
    import jax

    arrays, static = eqx.partition(system, eqx.is_array)
    return eqx.combine(jax.tree_util.tree_map(lambda x: x[j], arrays), static)


def classify_at(system, y0, t1, n_late=121, max_bytes=2**30):
    """Classes and summaries of a batch over the last quarter of a run to t1,
    sampled finely enough for the batch's fastest linear oscillation
    (`late_samples`), within `max_bytes` of saved states."""
    n = min(late_samples(system, t1, n_late), max(n_late, max_bytes // (96 * len(y0))))
    ts = np.linspace(0.75 * t1, t1, n)
    traj = pj.simulate_ensemble(system, y0, t1, ts=ts, max_steps=50_000_000)
    return pj.classify(traj, late_fraction=1.0)


def study(n: int, seed: int, max_horizon: float = math.inf, planar: bool = False):
    """Rows of the study: each member's parameters, default horizon, and
    class / envelope measures at T and at FACTOR x T. Members whose default
    horizon exceeds `max_horizon` are left out (a cheaper draw for the suite)."""
    system, y0, par = draw(n, seed, planar)
    horizons = np.array([default_horizon(member(system, j))[0] for j in range(n)])
    keep = np.flatnonzero(horizons <= max_horizon)
    rows = []
    for T in np.unique(horizons[keep]):
        idx = keep[horizons[keep] == T]
        sub = member(system, idx)
        short = classify_at(sub, y0[idx], float(T))
        long_ = classify_at(sub, y0[idx], float(FACTOR * T))
        for k, j in enumerate(idx):
            row = {name: float(v[j]) for name, v in par.items()}
            row.update(
                member=int(j),
                horizon=float(T),
                short=pj.Motion(int(short.motion[k])).name,
                long=pj.Motion(int(long_.motion[k])).name,
                short_exponent=float(short.decay_exponent[k]),
                long_exponent=float(long_.decay_exponent[k]),
                short_envelope_deg=math.degrees(float(short.envelope[k])),
                long_envelope_deg=math.degrees(float(long_.envelope[k])),
                short_pitch_amp_deg=math.degrees(float(short.pitch_amplitude[k])),
                long_pitch_amp_deg=math.degrees(float(long_.pitch_amplitude[k])),
            )
            rows.append(row)
    return sorted(rows, key=lambda r: r["member"])


def contradictions(rows):
    """Rows whose long run contradicts the class at the default horizon."""
    bad = []
    for r in rows:
        s, lg = pj.Motion[r["short"]], pj.Motion[r["long"]]
        if (s in LIMIT_CYCLES and lg in GLIDING) or (s in GLIDING and lg in LIMIT_CYCLES):
            bad.append(r)
    return bad


def table(rows) -> str:
    """Markdown cross-table: class at T (rows) against class at 8 T (columns)."""
    names = [m.name for m in pj.Motion]
    used_s = [m for m in names if any(r["short"] == m for r in rows)]
    used_l = [m for m in names if any(r["long"] == m for r in rows)]
    head = "| at T \\ at 8 T | " + " | ".join(used_l) + " | total |"
    out = [head, "|" + "---|" * (len(used_l) + 2)]
    for s in used_s:
        cnt = [sum(r["short"] == s and r["long"] == lg for r in rows) for lg in used_l]
        out.append(f"| {s} | " + " | ".join(str(c) for c in cnt) + f" | {sum(cnt)} |")
    return "\n".join(out)


def main(argv):
    n = int(argv[1]) if len(argv) > 1 else 200
    seed = int(argv[2]) if len(argv) > 2 else 2026
    planar = len(argv) > 3 and argv[3] == "planar"
    t = time.perf_counter()
    rows = study(n, seed, planar=planar)
    secs = time.perf_counter() - t
    print(table(rows))
    hz, cnt = np.unique([r["horizon"] for r in rows], return_counts=True)
    print("\ndefault horizons:", ", ".join(f"{h:g} ({c})" for h, c in zip(hz, cnt)))
    bad = contradictions(rows)
    print(f"contradictions: {len(bad)}; {len(rows)} systems in {secs:.0f} s")
    for r in bad:
        print("  ", r)
    dec = [r for r in rows if r["short"] == "decaying"]
    if dec:
        ex = np.array([r["short_exponent"] for r in dec])
        print(
            f"decaying at T: {len(dec)}, exponent median {np.median(ex):.2f}"
            f" (range {ex.min():.2f}-{ex.max():.2f})"
        )
    here = os.path.dirname(os.path.abspath(__file__))
    name = "random-systems-planar.csv" if planar else "random-systems.csv"
    path = os.path.join(here, "..", "docs", "data", name)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("wrote", os.path.normpath(path))


if __name__ == "__main__":
    main(sys.argv)
