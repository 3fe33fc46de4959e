"""Design charts: the paper's Figs. 3-5 regenerated from the stability criteria.

Each chart is one jitted, vmapped evaluation of `cna_min` (Eq. 24) or
`cna_min_conservative` (Eq. 29) over its whole grid of practical parameters
(Eq. 27, `System.from_practical`); no Python loop over grid points.

* Fig. 3: C_Na(min) against m_c/m_p for several glide angles alpha0, with
  C_Ta = -0.4, V0^2/gL = D0/L = 1, zero porosity (Eq. 24). The alpha0 = 0
  curve is Eq. 29 (with sin(alpha0) = 0, C_Ta drops out of the quartic).
* Fig. 4: Eq. 29 against m_c/m_p for several Froude numbers and slenderness
  ratios, C_T0 = 0.7, zero porosity.
* Fig. 5: Eq. 29 against m_c/m_p for several C_T0 and porosities,
  V0^2/gL = D0/L = 1, with B_m, B_i from `apparent_mass(porosity)`.

The paper does not print C_T0 for Fig. 3; C_T0 = 0.7 (the value of Fig. 4 and
Eq. 31) is assumed. Zero porosity means B_m = 0.7, B_i = 0.23 (the paper's
anchors, through `apparent_mass(0)`).
"""

from __future__ import annotations

import math
import os

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._aero import PolynomialAero
from ._linear import cna_min, cna_min_conservative
from ._system import System, apparent_mass

__all__ = ["fig3_data", "fig4_data", "fig5_data", "write_charts", "MASS_RATIO"]

#: abscissa of every chart: canopy-to-payload mass ratio m_c/m_p
MASS_RATIO = np.linspace(0.0, 2.0, 201)


def _criterion(froude, slenderness, mass_ratio, C_T0, porosity, alpha0, C_Ta, conservative):
    """One grid point: C_Na(min) of the practical system (Eq. 27)."""
    B_m, B_i = apparent_mass(porosity)
    aero = PolynomialAero(alpha0, 1.0, C_Ta)  # C_Na is not used by the criteria
    s = System.from_practical(froude, slenderness, mass_ratio, C_T0, B_m, B_i, aero)
    return jnp.where(conservative, cna_min_conservative(s), cna_min(s))


@eqx.filter_jit
def evaluate_grid(froude, slenderness, mass_ratio, C_T0, porosity, alpha0, C_Ta, conservative):
    """C_Na(min) over a grid: the arguments broadcast together, then one vmap
    over the flattened grid. `conservative` selects Eq. 29 (True) or Eq. 24."""
    args = jnp.broadcast_arrays(
        *(
            jnp.asarray(a, dtype=float)
            for a in (froude, slenderness, mass_ratio, C_T0, porosity, alpha0, C_Ta)
        ),
        jnp.asarray(conservative, dtype=bool),
    )
    shape = args[0].shape
    flat = [a.reshape(-1) for a in args]
    out = jax.vmap(_criterion)(*flat)
    return out.reshape(shape)


def fig3_data(alphas_deg=(0.0, 10.0, 20.0, 30.0), C_Ta=-0.4, C_T0=0.7):
    """(mass_ratio, {alpha0_deg: C_Na(min) curve}) for Fig. 3 (Eq. 24)."""
    a = np.radians(np.asarray(alphas_deg, dtype=float))[:, None]
    # alpha0 = 0 is outside PolynomialAero's open range; its curve is Eq. 29.
    cons = a == 0.0
    a_safe = np.where(cons, math.radians(1.0), a)
    out = evaluate_grid(1.0, 1.0, MASS_RATIO[None, :], C_T0, 0.0, a_safe, C_Ta, cons)
    return MASS_RATIO, {float(d): np.asarray(out[j]) for j, d in enumerate(alphas_deg)}


def fig4_data(froudes=(0.5, 1.0, 2.0, 5.0), slendernesses=(0.5, 1.0, 2.0), C_T0=0.7):
    """(mass_ratio, {(froude, slenderness): curve}) for Fig. 4 (Eq. 29)."""
    fr = np.asarray(froudes, dtype=float)[:, None, None]
    sl = np.asarray(slendernesses, dtype=float)[None, :, None]
    out = evaluate_grid(fr, sl, MASS_RATIO[None, None, :], C_T0, 0.0, math.radians(20.0), 0.0, True)
    out = np.asarray(out)
    return MASS_RATIO, {
        (float(f), float(s)): out[a, b]
        for a, f in enumerate(froudes)
        for b, s in enumerate(slendernesses)
    }


def fig5_data(C_T0s=(0.5, 0.7, 1.0), porosities=(0.0, 0.2, 0.4)):
    """(mass_ratio, {(C_T0, porosity): curve}) for Fig. 5 (Eq. 29)."""
    ct = np.asarray(C_T0s, dtype=float)[:, None, None]
    po = np.asarray(porosities, dtype=float)[None, :, None]
    out = evaluate_grid(1.0, 1.0, MASS_RATIO[None, None, :], ct, po, math.radians(20.0), 0.0, True)
    out = np.asarray(out)
    return MASS_RATIO, {
        (float(c), float(p)): out[a, b]
        for a, c in enumerate(C_T0s)
        for b, p in enumerate(porosities)
    }


def write_charts(outdir: str) -> list[str]:
    """Write fig3.png, fig4.png, fig5.png (and the curves as CSV) into outdir."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(outdir, exist_ok=True)
    files = []

    def save(fig, ax, name, title, header, cols):
        ax.set_xlabel(r"$m_c/m_p$")
        ax.set_ylabel(r"$C_{N\alpha}(\min)$ (per rad)")
        ax.set_title(title, fontsize=10)
        ax.set_xlim(0, MASS_RATIO[-1])
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        png = os.path.join(outdir, f"{name}.png")
        fig.savefig(png, dpi=110)
        plt.close(fig)
        csv = os.path.join(outdir, f"{name}.csv")
        np.savetxt(
            csv,
            np.column_stack([MASS_RATIO, *cols]),
            delimiter=",",
            header=",".join(["mass_ratio", *header]),
            comments="",
            fmt="%.8g",
        )
        files.extend([png, csv])

    mr, c3 = fig3_data()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for a, y in c3.items():
        ax.plot(mr, y, label=rf"$\alpha_0$ = {a:g}°" + (" (Eq. 29)" if a == 0 else ""))
    save(
        fig,
        ax,
        "fig3",
        r"Fig. 3: glide angle, Eq. 24, $C_{T\alpha}=-0.4$, $C_{T0}=0.7$, $V_0^2/gL=D_0/L=1$, solid",
        [f"alpha0_{a:g}deg" for a in c3],
        list(c3.values()),
    )

    mr, c4 = fig4_data()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    styles = {0.5: ":", 1.0: "-", 2.0: "--"}
    colors = {}
    for (f, s), y in c4.items():
        color = colors.setdefault(f, f"C{len(colors)}")
        ax.plot(mr, y, styles.get(s, "-"), color=color, label=rf"$V_0^2/gL$={f:g}, $D_0/L$={s:g}")
    save(
        fig,
        ax,
        "fig4",
        r"Fig. 4: Froude number and slenderness, Eq. 29, $C_{T0}=0.7$, solid",
        [f"Fr_{f:g}_DL_{s:g}" for (f, s) in c4],
        list(c4.values()),
    )

    mr, c5 = fig5_data()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    styles = {0.0: "-", 0.2: "--", 0.4: ":"}
    colors = {}
    for (c, p), y in c5.items():
        color = colors.setdefault(c, f"C{len(colors)}")
        ax.plot(
            mr, y, styles.get(p, "-"), color=color, label=rf"$C_{{T0}}$={c:g}, porosity {p:.0%}"
        )
    save(
        fig,
        ax,
        "fig5",
        r"Fig. 5: $C_{T0}$ and porosity, Eq. 29, $V_0^2/gL=D_0/L=1$ (apparent mass assumed)",
        [f"CT0_{c:g}_porosity_{p:g}" for (c, p) in c5],
        list(c5.values()),
    )
    return files
