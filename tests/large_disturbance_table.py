"""Compute the numbers of docs/large-disturbance.md (Figs. 6-9 of the paper).

Run from the repository root:

    python tests/large_disturbance_table.py

Every number comes from two independent integrations: parajax (`simulate`
+ `classify`, rtol 1e-10) and the SciPy reference of tests/reference.py
(DOP853, rtol 1e-11), both saved every 0.05 time units to t* = 400. Late
measures use the last quarter of the run (t* = 300..400). The closed forms
of Eqs. 30 and 35-37 are evaluated directly for comparison.
Not collected by pytest (the file name does not start with test_).
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
from scipy.optimize import brentq
from scipy.signal import argrelextrema

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference as ref  # noqa: E402

import parajax as pj  # noqa: E402

T1 = 400.0
TS = np.linspace(0.0, T1, 8001)
CASES = [
    ("basic", 0.552, 1.0, 0.0),
    ("basic", 0.552, -1.0, 0.0),
    ("basic", 0.552, 10.0, 0.0),
    ("basic", 0.552, -10.0, 0.0),
    ("basic", 0.552, 20.0, 0.0),
    ("basic", 0.552, -20.0, 0.0),
    ("basic", 0.552, 0.0, 1.0),
    ("basic", 0.552, 0.0, 40.0),
    ("unstable", 0.152, 1.0, 0.0),
    ("unstable", 0.152, 0.0, 1.0),
]
deg = math.degrees


def peaks(t, x):
    i = argrelextrema(x, np.greater)[0]
    return t[i], x[i]


def damping_and_period(t, theta, t_lo=5.0, t_hi=120.0):
    """Exponential damping rate and mean period from the positive peaks of
    |theta| (log-linear fit) between t_lo and t_hi."""
    tp, xp = peaks(t, np.abs(theta))
    sel = (tp > t_lo) & (tp < t_hi) & (xp > 1e-9)
    tp, xp = tp[sel], xp[sel]
    rate = -np.polyfit(tp, np.log(xp), 1)[0]
    tq, _ = peaks(t, theta)
    tq = tq[(tq > t_lo) & (tq < t_hi)]
    return rate, float(np.mean(np.diff(tq)))


def zero_period(t, x):
    k = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tz = t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
    return float(np.mean(np.diff(tz)))


def axis_azimuth_rate(sol, sel):
    """gamma-dot: slope of the unwrapped azimuth of the symmetry axis."""
    e = np.stack([ref.dcm(th, ph, ps)[:, 2] for th, ph, ps in sol.y[5:8, sel].T])
    gamma = np.unwrap(np.arctan2(e[:, 1], e[:, 0]))
    return float(np.polyfit(sol.t[sel], gamma, 1)[0])


def coning_closed_form(s):
    """beta (Eq. 35), Vc (Eq. 36) and gamma-dot (Eq. 37)."""
    b = ((1 + s.r_c) ** 2 + 1) / ((1 + s.r_c) ** 2 - s.r_ch)
    a = (1 + s.r_ch * b * s.k / s.i) / (1 + s.r_c) ** 2

    def f(beta):
        return s.C_T(beta) / s.C_N(beta) - a * math.tan(beta) - b / math.tan(beta)

    grid = np.linspace(s.alpha0 + 1e-3, math.radians(89.0), 800)
    vals = [f(x) for x in grid]
    (beta,) = [brentq(f, grid[j], grid[j + 1]) for j in range(799) if vals[j] * vals[j + 1] < 0]
    Vc2 = s.C_T0 * math.sin(beta) / (b * s.C_N(beta))
    gdot = math.sqrt((1 + s.r_c) / (2 * s.k) * (s.C_T(beta) * Vc2 - s.C_T0 * math.cos(beta)))
    gdot /= math.sin(beta)
    return beta, math.sqrt(Vc2), gdot, a, b


def main():
    C_Na = np.array([c[1] for c in CASES])
    pitch = np.radians([c[2] for c in CASES])
    lateral = np.radians([c[3] for c in CASES])
    system = pj.presets.white_wolf().replace(C_Na=C_Na)
    traj = pj.simulate(
        system, pj.disturb(system, pitch, lateral), T1, ts=TS, rtol=1e-10, atol=1e-12
    )
    summ = pj.classify(traj)
    late = TS >= 0.75 * T1
    for j, (name, cna, pd, ld) in enumerate(CASES):
        s = ref.basic(cna)
        sol = ref.solve(s, ref.initial_state(s, pitch[j], lateral[j]), T1, t_eval=TS, rtol=1e-11)
        m = ref.late_measures(s, sol.t, sol.y)
        th_pj = np.asarray(traj.theta[j])
        print(f"\n== {name} pitch {pd:+g} lateral {ld:g}")
        print(
            f"  parajax: motion {pj.Motion(int(summ.motion[j])).name}"
            f" glide_sign {int(summ.glide_sign[j])}"
            f" | late theta amp {deg(float(summ.pitch_amplitude[j])):.3f}"
            f" phi amp {deg(float(summ.lateral_amplitude[j])):.3f}"
            f" beta {deg(float(summ.coning_angle[j])):.3f}"
            f" |gdot| {abs(float(summ.coning_rate[j])):.4f}"
            f" alpha {deg(float(summ.alpha_min[j])):.2f}..{deg(float(summ.alpha_max[j])):.2f}"
            f" Vc {float(np.mean(np.asarray(traj.Vc[j])[late])):.4f}"
        )
        Vc_ref = np.sqrt(
            sol.y[2] ** 2 + (sol.y[0] - sol.y[4] / 1.1) ** 2 + (sol.y[1] + sol.y[3] / 1.1) ** 2
        )
        # gamma-dot only where the axis really cones (its azimuth is defined)
        gd = abs(axis_azimuth_rate(sol, late)) if m["beta_min"] > math.radians(10) else math.nan
        print(
            f"  reference: late theta amp {deg(m['pitch_amplitude']):.3f}"
            f" phi amp {deg(m['lateral_amplitude']):.3f} beta {deg(m['coning_angle']):.3f}"
            f" alpha {deg(m['alpha_min']):.2f}..{deg(m['alpha_max']):.2f}"
            f" Vc {Vc_ref[late].mean():.4f} |gdot| {gd:.4f}"
        )
        if ld == 0.0 and abs(pd) <= 10.0 and name == "basic":
            rate, per = damping_and_period(sol.t, sol.y[5])
            rate_pj, per_pj = damping_and_period(TS, th_pj)
            print(
                f"  damping rate (peaks t*=5..120): parajax {rate_pj:.4f} ref {rate:.4f};"
                f" period parajax {per_pj:.3f} ref {per:.3f}"
            )
        if abs(pd) == 20.0 or name == "unstable" and ld == 0.0:
            tp, xp = peaks(sol.t, np.abs(sol.y[5]))
            keep = xp > math.radians(0.5)
            seq = ", ".join(f"{deg(x):.1f}@{t:.0f}" for t, x in zip(tp[keep][:22], xp[keep][:22]))
            print(f"  |theta| peaks (deg@t*), reference: {seq}")
            print(f"  signed alpha range late: +-{deg(m['alpha_max']):.2f}")
        if abs(pd) == 20.0:
            # the other reading of "a 20 deg pitch disturbance": tilt the attitude
            # but keep the glide's *body-axis* velocities (alpha stays alpha0)
            y0 = ref.initial_state(s, pitch[j], 0.0)
            y0[:3] = [math.sin(s.alpha0), 0.0, math.cos(s.alpha0)]
            alt = ref.solve(s, y0, T1, t_eval=TS, rtol=1e-11)
            ma = ref.late_measures(s, alt.t, alt.y)
            tp, xp = peaks(alt.t, np.abs(alt.y[5]))
            print(
                f"  body-velocity-held variant (reference): first |theta| peaks"
                f" {', '.join(f'{deg(x):.2f}' for x in xp[:4])}; late theta amp"
                f" {deg(ma['pitch_amplitude']):.4f}, alpha {deg(ma['alpha_min']):.2f}.."
                f"{deg(ma['alpha_max']):.2f}"
            )
        if ld == 1.0 and name == "basic":
            print(
                f"  lateral period: parajax {zero_period(TS, np.asarray(traj.phi[j])):.3f}"
                f" ref {zero_period(sol.t, sol.y[6]):.3f}; induced |theta| max"
                f" {deg(np.abs(sol.y[5]).max()):.3f} deg"
            )
        if ld == 1.0 and name == "unstable":
            early = sol.t < 80
            print(f"  induced |theta| max before t*=80: {deg(np.abs(sol.y[5][early]).max()):.3f}")
    for cna in (0.552, 0.152):
        beta, Vc, gdot, a, b = coning_closed_form(ref.basic(cna))
        print(
            f"\nEqs. 35-37, C_Na={cna}: a={a:.4f} b={b:.4f} beta={deg(beta):.3f}"
            f" Vc={Vc:.4f} gdot={gdot:.4f}"
        )
    s = ref.basic()
    print(
        "Eq. 30 lateral period:",
        f"{2 * math.pi / math.sqrt(s.C_T0 * s.r_ch / (2 * s.i * (1 + s.r_c))):.3f}",
    )
    sol = ref.solve(s, ref.initial_state(s, 0.0, math.radians(0.01)), 200.0, t_eval=TS[:4001])
    print(f"  simulated at 0.01 deg (reference): {zero_period(sol.t, sol.y[6]):.3f}")


if __name__ == "__main__":
    main()
