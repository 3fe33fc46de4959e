"""Figures 2 and 6-9 of the paper, and the large-disturbance comparison rows.

Every number here is computed by simulation; the paper's printed values are
only used as the comparison column of the report.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from . import presets
from ._classify import Motion, classify
from ._simulate import simulate
from ._state import disturb
from ._verdict import report_row

SECTION = "large disturbances (Figs. 6-9)"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fig2(path: str) -> str:
    """Fig. 2: the Eq. 32 coefficient curves of the basic system (both C_Na cases)."""
    plt = _plt()
    deg = np.linspace(0.0, 90.0, 361)
    a = jnp.deg2rad(deg)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for cna, ls in ((0.552, "-"), (0.152, "--")):
        s = presets.white_wolf(cna)
        ax.plot(deg, s.aero.C_N(a), "C0" + ls, label=f"$C_N$, $C_{{N\\alpha}}$={cna}")
    s = presets.white_wolf()
    ax.plot(deg, s.C_T0 + s.aero.delta_C_T(a), "C1", label="$C_T$ ($C_{T\\alpha}=-0.1$)")
    a0 = math.degrees(float(s.aero.alpha0))
    # the linear slopes of Eq. 12 at the glide point
    lin = np.array([a0 - 12, a0 + 12])
    ax.plot(lin, 0.552 * np.radians(lin - a0), "k:", lw=1, label="Eq. 12 slope")
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(a0, color="grey", lw=0.5)
    ax.annotate(r"$\alpha_0$", (a0, 0.02))
    ax.set_xlabel(r"$\alpha$ (deg)")
    ax.set_ylabel("force coefficient")
    ax.set_title("Fig. 2: Eq. 32 coefficient curves (basic system, Eq. 31)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# name, C_Na, pitch_deg, lateral_deg, t1
LARGE_CASES = [
    ("stable_pitch_+1", 0.552, 1.0, 0.0, 300.0),
    ("stable_pitch_+10", 0.552, 10.0, 0.0, 300.0),
    ("stable_pitch_+20", 0.552, 20.0, 0.0, 300.0),
    ("stable_pitch_-1", 0.552, -1.0, 0.0, 300.0),
    ("stable_pitch_-10", 0.552, -10.0, 0.0, 300.0),
    ("stable_pitch_-20", 0.552, -20.0, 0.0, 300.0),
    ("stable_lateral_1", 0.552, 0.0, 1.0, 300.0),
    ("stable_lateral_40", 0.552, 0.0, 40.0, 300.0),
    ("unstable_pitch_1", 0.152, 1.0, 0.0, 300.0),
    ("unstable_lateral_1", 0.152, 0.0, 1.0, 300.0),
]


def run_large_cases(t1: float = 400.0):
    """All Figs. 6-9 cases in one batched solve. Returns (names, traj, summary)."""
    names = [c[0] for c in LARGE_CASES]
    cna = jnp.array([c[1] for c in LARGE_CASES])
    pitch = jnp.deg2rad(jnp.array([c[2] for c in LARGE_CASES]))
    lat = jnp.deg2rad(jnp.array([c[3] for c in LARGE_CASES]))
    system = presets.white_wolf().replace(C_Na=cna)
    y0 = disturb(system, pitch, lat)
    ts = jnp.linspace(0.0, t1, int(4 * t1) + 1)
    traj = simulate(system, y0, t1, ts=ts)
    return names, traj, classify(traj)


def _lateral_period(ts, phi):
    """Mean period from upward zero crossings of phi (linear interpolation)."""
    s = np.sign(phi)
    idx = np.where((s[:-1] < 0) & (s[1:] >= 0))[0]
    tc = ts[idx] - phi[idx] * (ts[idx + 1] - ts[idx]) / (phi[idx + 1] - phi[idx])
    return float(np.mean(np.diff(tc))) if len(tc) > 1 else float("nan")


def _first_peak(x):
    """Value at the first interior local maximum of x (nan if none)."""
    k = np.where((x[1:-1] >= x[:-2]) & (x[1:-1] > x[2:]))[0]
    return float(x[k[0] + 1]) if len(k) else float("nan")


def figs_6_to_9(outdir: str, run=None) -> tuple[list[str], list[dict]]:
    """Write Figs. 6-9 and return (files, comparison rows)."""
    import os

    plt = _plt()
    names, traj, summ = run if run is not None else run_large_cases()
    ts = np.asarray(traj.ts)
    th = np.degrees(np.asarray(traj.theta))
    ph = np.degrees(np.asarray(traj.phi))
    al = np.degrees(np.asarray(traj.alpha))
    ix = {n: j for j, n in enumerate(names)}
    files = []

    def save(fig, name):
        p = os.path.join(outdir, name)
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)

    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for sgn, ax in ((+1, axs[0]), (-1, axs[1])):
        for d in (1, 10, 20):
            j = ix[f"stable_pitch_{'+' if sgn > 0 else '-'}{d}"]
            ax.plot(ts, th[j], label=f"{sgn * d:+d}°")
        ax.set_ylabel(r"$\theta$ (deg)")
        ax.legend(title="pitch", loc="upper right")
        ax.grid(alpha=0.3)
    axs[1].set_xlabel(r"$t^*$")
    axs[0].set_title(r"Fig. 6: stable system ($C_{N\alpha}$=0.552), pitch displacements")
    axs[1].set_xlim(0, 150)
    save(fig, "fig6.png")

    fig, ax = plt.subplots(figsize=(8, 3.8))
    j = ix["unstable_pitch_1"]
    ax.plot(ts, th[j], label=r"$\theta$")
    ax.plot(ts, al[j], lw=0.7, label=r"$\alpha$")
    ax.set_xlabel(r"$t^*$")
    ax.set_ylabel("deg")
    ax.set_title(r"Fig. 7: unstable system ($C_{N\alpha}$=0.152), 1° pitch")
    ax.legend()
    ax.grid(alpha=0.3)
    save(fig, "fig7.png")

    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, n in zip(axs, ("stable_lateral_1", "stable_lateral_40")):
        j = ix[n]
        ax.plot(ts, ph[j], label=r"$\phi$")
        ax.plot(ts, th[j], label=r"$\theta$")
        ax.set_ylabel("deg")
        ax.legend(loc="upper right", title=n.split("_")[-1] + "° lateral")
        ax.grid(alpha=0.3)
    axs[1].set_xlabel(r"$t^*$")
    axs[1].set_xlim(0, 200)
    axs[0].set_title(r"Fig. 8: stable system, 1° and 40° lateral displacements")
    save(fig, "fig8.png")

    fig, ax = plt.subplots(figsize=(8, 3.8))
    j = ix["unstable_lateral_1"]
    m = ts >= 80
    ax.plot(ts[m], ph[j][m], label=r"$\phi$")
    ax.plot(ts[m], th[j][m], label=r"$\theta$")
    ax.set_xlabel(r"$t^*$")
    ax.set_ylabel("deg")
    ax.set_title("Fig. 9: unstable system, 1° lateral (from t* = 80, as in the paper)")
    ax.legend()
    ax.grid(alpha=0.3)
    save(fig, "fig9.png")

    def g(field, n):
        return float(np.asarray(getattr(summ, field))[ix[n]])

    def motion(n):
        return Motion(int(np.asarray(summ.motion)[ix[n]])).name.replace("_", " ")

    def peaks(n, t_lo, t_hi):
        """|theta| peaks (deg) between t_lo and t_hi, as 'value (t*)'."""
        x = np.abs(th[ix[n]])
        k = np.where((x[1:-1] >= x[:-2]) & (x[1:-1] > x[2:]))[0] + 1
        k = k[(ts[k] >= t_lo) & (ts[k] <= t_hi)]
        return ", ".join(f"{x[j]:.1f}° ({ts[j]:.0f})" for j in k)

    rows = []

    def row(name, printed, value, unit, note, **kw):
        rows.append(report_row(SECTION, name, printed, value, unit, note, **kw))

    # beta, gamma-dot and Vc* of these runs are the coning rows (Eqs. 35-37),
    # which say that the simulations land on them; listed once there.
    row(
        "pitch and roll amplitudes of the 40° lateral run (Fig. 8)",
        "38.7",
        math.degrees(g("pitch_amplitude", "stable_lateral_40")),
        "deg",
        "late (max − min)/2 of θ; that of φ is "
        f"{math.degrees(g('lateral_amplitude', 'stable_lateral_40')):.3f}°; final motion "
        f"{motion('stable_lateral_40')}",
    )
    j1 = ix["stable_lateral_1"]
    row(
        "period T* of the simulated 1° lateral oscillation (Fig. 8)",
        "35.2",
        _lateral_period(ts, ph[j1]),
        "1",
        "mean period of the zero crossings of φ. Likely reason: the paper prints the linear "
        "period of Eq. 30 (35.22, reproduced above); at 1° the nonlinear oscillation is 0.3 % "
        "slower (at 0.01° the simulation gives 35.22)",
    )
    ju = ix["unstable_lateral_1"]
    row(
        "induced pitch θ′ at the start of the unstable 1° lateral run (Fig. 9)",
        "0.02",
        _first_peak(np.abs(th[ju])),
        "deg",
        "read as the first local maximum of |θ| (the seed of the build-up, t* < 10); the "
        "paper reads 0.02° off its Fig. 9 without saying where; |θ| then grows to about 2° "
        f"by t* = 80; final motion {motion('unstable_lateral_1')}",
        source="figure",
    )
    row(
        "amplitude of the pitching oscillation after a 20° pitch (Fig. 6)",
        "32",
        math.degrees(g("pitch_amplitude", "stable_pitch_-20")),
        "deg",
        "parajax: late (max − min)/2 of θ of the −20° case (α0 + 20° at t* = 0), final motion "
        f"{motion('stable_pitch_-20')} (+20° ends in {motion('stable_pitch_+20')}). The "
        "oscillation grows for about 150 time units: |θ| peaks "
        f"{peaks('stable_pitch_-20', 5, 60)}; the paper's ±32° matches the cycles near "
        "t* = 30-40, so we read Fig. 6 as ending before the oscillation settles",
        source="figure",
    )
    row(
        "amplitude of α in the pitching oscillation after a 20° pitch (Fig. 6)",
        "32",
        math.degrees(g("alpha_max", "stable_pitch_-20")),
        "deg",
        "parajax: late maximum of α (α ≥ 0 by Eq. 8) of the −20° case, in the settled "
        "oscillation; the paper's ±32° is read off the same still-growing part of Fig. 6 "
        "as its θ amplitude",
        source="figure",
    )
    row(
        "amplitude of the pitching oscillation of the unstable system after 1° (Fig. 7)",
        "65",
        math.degrees(g("pitch_amplitude", "unstable_pitch_1")),
        "deg",
        f"parajax: late (max − min)/2 of θ, final motion {motion('unstable_pitch_1')}; "
        f"|θ| peaks {peaks('unstable_pitch_1', 135, 200)}: 65° is passed while the motion "
        "still grows; we read the paper's 65° as taken off Fig. 7 before it settled",
        source="figure",
    )
    return files, rows
