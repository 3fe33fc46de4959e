"""The paper's printed coning numbers for the basic system (Eq. 31), and Fig. 11.

The printed a and b of Eq. 35 (`printed_coefficients`), the report rows of
the coning section beside `parajax.coning`, and the graphical solution of
Eq. 35 (Fig. 11). The derivation and its errata are in docs/coning.md.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .. import presets
from .._coning import coning, coning_coefficients
from .._system import System
from .verdict import report_row

__all__ = [
    "PAPER_ETA31",
    "CONING_SECTION",
    "printed_coefficients",
    "paper_comparison",
    "fig11_figure",
    "plot_fig11",
]

#: Printed values of the paper for the basic system (Eq. 31): coning text
#: after Figs. 8-9 and the text under Eq. 35.
PAPER_ETA31 = {
    0.552: {"a": 0.99, "b": 1.99, "beta_deg": 38.7, "Vc": 1.038, "gamma_dot": 0.493},
    0.152: {"a": 0.99, "b": 1.99, "beta_deg": 58.6, "gamma_dot": 0.606},
}

#: Table 2 of the paper (SAND coning): beta deg, gamma-dot, theoretical and observed rps.


def printed_coefficients(system: System) -> tuple[Array, Array]:
    """(a, b) exactly as printed under Eq. 35 (kept for the errata comparison).

    b = [(1+r_c)^2 + 1]/[(1+r_c)^2 - r_ch],  a = [1 + r_ch b k/i]/(1+r_c)^2.
    They equal `coning_coefficients` only when k = i.
    """
    R2 = (1.0 + system.r_c) ** 2
    b = (R2 + 1.0) / (R2 - system.r_ch)
    a = (1.0 + system.r_ch * b * system.k / system.i) / R2
    return a, b


CONING_SECTION = "coning (Eqs. 33-38)"


def _eq37(system: System, beta: float) -> float:
    """gamma-dot from Eqs. 36-37 at a given beta (e.g. the paper's printed
    one): Vc^2 = C_T0 sin(beta)/(b C_N), then Eq. 37."""
    _, b = coning_coefficients(system)
    C_N = float(system.aero.C_N(jnp.asarray(beta)))
    C_T = float(system.C_T0) + float(system.aero.delta_C_T(jnp.asarray(beta)))
    C_T0, k, r_c = float(system.C_T0), float(system.k), float(system.r_c)
    Vc2 = C_T0 * math.sin(beta) / (float(b) * C_N)
    gd2 = (1.0 + r_c) / (2.0 * k) * (C_T * Vc2 - C_T0 * math.cos(beta)) / math.sin(beta) ** 2
    return math.sqrt(gd2)


def paper_comparison() -> list[dict]:
    """The paper's printed coning numbers for Eq. 31 beside parajax's.

    Returns report rows (`verdict.report_row`), graded by the one
    verdict function of the report. a and b do not depend on C_Na, so they
    are listed once.
    """
    sim = "the simulated run of Fig. {fig} settles on the same value (to 1e-4, tested)"
    rows = []
    base = presets.white_wolf(C_Na=0.552)
    sol = coning(base)
    pa, pb = (float(x) for x in printed_coefficients(base))
    for key, value, printed, name, note in (
        (
            "a",
            float(sol.a),
            "0.99",
            "coefficient a of Eq. 35 (basic system, any C_Nα)",
            f"a = b − 1 as derived; the printed formula gives {pa:.4f} too, since k = i here",
        ),
        (
            "b",
            float(sol.b),
            "1.99",
            "coefficient b of Eq. 35 (basic system, any C_Nα)",
            f"the printed formula gives {pb:.4f} too, since k = i here",
        ),
    ):
        rows.append(report_row(CONING_SECTION, name, printed, value, "1", note))
    for C_Na, fig in ((0.552, 8), (0.152, 9)):
        system = presets.white_wolf(C_Na=C_Na)
        sol = coning(system)
        printed = PAPER_ETA31[C_Na]
        beta = math.degrees(float(sol.beta))
        gd = float(sol.gamma_dot)
        gd_at_paper_beta = _eq37(system, math.radians(float(printed["beta_deg"])))
        label = f"C_Nα = {C_Na}"
        beta_note = "root of Eq. 35; " + sim.format(fig=fig)
        if C_Na == 0.152:
            beta_note += (
                ". Likely reason: the paper solved Eq. 35 graphically (its Fig. 11) and read "
                "the crossing about 0.25° low"
            )
        rows.append(
            report_row(
                CONING_SECTION,
                f"coning angle β, {label}",
                str(printed["beta_deg"]),
                beta,
                "deg",
                beta_note,
            )
        )
        if "Vc" in printed:
            rows.append(
                report_row(
                    CONING_SECTION,
                    f"canopy speed V_c* in coning, {label}",
                    str(printed["Vc"]),
                    float(sol.Vc),
                    "1",
                    "Eq. 36",
                )
            )
        rows.append(
            report_row(
                CONING_SECTION,
                f"coning rate γ̇, {label}",
                str(printed["gamma_dot"]),
                gd,
                "1",
                f"Eq. 37; {sim.format(fig=fig)}. Likely reason: arithmetic of the paper's "
                f"Eq. 37, since with the paper's own β = {printed['beta_deg']}° Eq. 37 gives "
                f"{gd_at_paper_beta:.4f}, so rounding β does not explain it",
            )
        )
    return rows


def fig11_figure(*, n: int = 400):
    """Fig. 11 (graphical solution of Eq. 35) as a matplotlib Figure.

    Curves: C_T/C_N against beta for the basic system with C_Na = 0.552 (A)
    and 0.152 (B), and the right-hand side a tan(beta) + b cot(beta) (the
    same for both, a and b as derived); the roots from `coning` are marked,
    beside the paper's printed coning angles (`PAPER_ETA31`).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._figures import COLORS, LABELS, PAPER_STYLE, mark_value, place_legend

    fig, ax = plt.subplots(figsize=(6.3, 4.2))
    rhs_done = False
    for label, C_Na, color in (
        ("A", 0.552, COLORS["stable_system"]),
        ("B", 0.152, COLORS["unstable_system"]),
    ):
        system = presets.white_wolf(C_Na=C_Na)
        a0 = float(system.alpha0)
        betas = np.linspace(a0 + 1e-3, math.pi / 2 - 1e-3, n)
        CN = np.asarray(system.aero.C_N(jnp.asarray(betas)))
        CT = float(system.C_T0) + np.asarray(system.aero.delta_C_T(jnp.asarray(betas)))
        ax.plot(
            np.degrees(betas),
            CT / CN,
            color=color,
            label=f"{label}: $C_T/C_N$, $C_{{N\\alpha}}$ = {C_Na}",
        )
        a, b = (float(x) for x in coning_coefficients(system))
        if not rhs_done:
            ax.plot(
                np.degrees(betas),
                a * np.tan(betas) + b / np.tan(betas),
                color="k",
                label=rf"$a\,\tan\beta + b\,\cot\beta$ (a = {a:.2f}, b = {b:.2f})",
            )
            rhs_done = True
        sol = coning(system)
        bd = math.degrees(float(sol.beta))
        y = a * math.tan(float(sol.beta)) + b / math.tan(float(sol.beta))
        ax.plot([bd], [y], "o", color=color, ms=5, label=f"{label}: parajax root {bd:.2f}°")
        printed = PAPER_ETA31.get(C_Na, {}).get("beta_deg")
        if printed is not None:
            mark_value(
                ax,
                printed,
                color=PAPER_STYLE["color"],
                axis="x",
                ls=PAPER_STYLE["ls"],
                lw=PAPER_STYLE["lw"],
                text=f"{label}: paper {printed:g}°",
            )
    ax.plot([], [], **PAPER_STYLE, label="coning angles printed in the paper")
    ax.set_xlim(20, 90)
    ax.set_ylim(0, 12)
    ax.set_xlabel(LABELS["beta"])
    ax.set_ylabel(LABELS["CT_over_CN"])
    ax.set_title(
        "Fig. 11: graphical solution of Eq. 35 for the coning angle\n"
        "(basic system, Eq. 31; a root is where the curves cross)",
        pad=14,
    )
    fig.tight_layout()
    place_legend(ax)
    return fig


def plot_fig11(path: str, *, n: int = 400) -> str:
    """Write Fig. 11 (`fig11_figure`) as a PNG with an SVG twin; returns the PNG path."""
    import matplotlib.pyplot as plt

    from .._figures import save_figure, style

    with style():
        fig = fig11_figure(n=n)
        save_figure(fig, path)
    plt.close(fig)
    return path
