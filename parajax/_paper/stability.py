"""The paper's printed glide-point stability numbers (Eqs. 18-30) beside parajax's.

The rows of docs/reproduction-stability.md, and the E- and K-constants exactly
as printed (Eqs. 20, 23), which docs/errata.md (errata 1-2, findings 5-7)
compares with the re-derived ones of `parajax._linear`.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from .. import presets
from .._linear import (
    cna_min,
    cna_min_conservative,
    cubic_roots,
    e_constants,
    lateral_period,
    linearize,
)
from .._system import System
from .verdict import UNEXPLAINED, report_row

__all__ = ["STABILITY_SECTION", "printed_quartic", "paper_comparison"]

STABILITY_SECTION = "glide-point stability (Eqs. 18-30)"


def printed_quartic(system: System):
    """The E- and K-constants exactly as printed (Eqs. 20, 23, 24), for the
    errata comparison only.

    Returns (E3 as printed, (K1, K2, K3) as printed, the root C_Na(min) of
    Eq. 24 that they give). The other E-constants are printed correctly and
    come from `parajax._linear.e_constants`.
    """
    k, i, C_T0 = system.k, system.i, system.C_T0
    R = 1.0 + system.r_c
    iR2 = i * R**2
    E1, E2, _, E4, E5, E6, E7 = e_constants(system)
    E3p = C_T0 * (k + iR2 + k**2 * R) / (2.0 * k**2 * iR2)
    K1 = E1 * (E3p * E5 - E1 * E7)
    K2 = E5 * (E2 * E3p - E1 * E4 - E5) + E1 * (E3p * E6 - 2.0 * E2 * E7)
    K3 = E2 * (E4 * E5 + E3p * E6 - E2 * E7) + E6 * (E1 * E4 - 2.0 * E5)
    r = -K2 / (2 * K1) + jnp.sqrt(K2**2 / (4 * K1**2) - K3 / K1)
    return E3p, (K1, K2, K3), r


def paper_comparison() -> list[dict]:
    """The paper's printed glide-point stability numbers beside parajax's.

    Returns report rows (`verdict.report_row`: keys section, name,
    paper, paper_value, parajax, unit, rel_diff, printed_formula, verdict,
    link, note), graded by the one verdict function of the report.
    """
    rows = []

    def add(name, paper, ours, unit, note, **kw):
        rows.append(report_row(STABILITY_SECTION, name, paper, float(ours), unit, note, **kw))

    base = presets.white_wolf(0.552)
    E3p, _, printed_root = printed_quartic(base)
    add(
        "minimum normal-force slope C_Nα(min), basic system, Eq. 24",
        "0.352",
        float(cna_min(base)),
        "1/rad",
        "quartic boundary with C_Tα = −0.1 and the corrected E3 and K2 (errata 1-2): 0.3529 "
        "rounds to 0.353. Likely reason: the paper states one value for Eqs. 24 and 29, and "
        "the two differ only in the fourth digit (finding 6); the printed E3 and K2 would give "
        f"{float(printed_root):.3f}, so the printed 0.352 does not come from them",
        link="docs/errata.md#erratum-2-k2-in-eq-23",
    )
    add(
        "minimum normal-force slope C_Nα(min), basic system, Eq. 29",
        "0.352",
        float(cna_min_conservative(base)),
        "1/rad",
        "conservative cubic boundary (C_Tα = 0), bracket as corrected in erratum 4",
    )
    lin = linearize(base)
    add(
        "damping rate of the pitching mode, quartic Eq. 18 (C_Nα = 0.552)",
        "0.0478",
        float(lin.dominant_damping),
        "1",
        "−Re of the least-damped root of the derived quartic; the autodiff Jacobian and a fit "
        "of a simulated 1° response give the same 0.0565. Tried: the printed E3, the printed "
        "Eq. 14, Eq. 14 with +sin α0 D, C_Tα = 0, +0.1, −0.2, C_Nα = 0.52; none gives both "
        "0.0478 and 13.03 (errata, finding 5)",
        otherwise=UNEXPLAINED,
        link="docs/errata.md#finding-5-not-a-misprint-we-can-identify-the-damping-rate-from-eq-18",
    )
    add(
        "period T* of the pitching mode, quartic Eq. 18 (C_Nα = 0.552)",
        "13.03",
        float(lin.dominant_period),
        "1",
        "2π/Im of the least-damped quartic root. Likely reason: the same unexplained slip as "
        "the printed damping rate 0.0478 of this root (errata, finding 5), which moves the "
        "period much less",
        link="docs/errata.md#finding-5-not-a-misprint-we-can-identify-the-damping-rate-from-eq-18",
    )
    cub = cubic_roots(base)
    lam = cub[jnp.argmax(cub.real + 1e-12 * jnp.sign(cub.imag))]
    add(
        "damping rate of the pitching mode, cubic Eq. 28 (C_Nα = 0.552)",
        "0.0518",
        float(-lam.real),
        "1",
        "−Re of the complex cubic root",
    )
    add(
        "period T* of the pitching mode, cubic Eq. 28 (C_Nα = 0.552)",
        "12.87",
        float(2 * math.pi / abs(float(lam.imag))),
        "1",
        "2π/Im of the complex cubic root. Likely reason: 12.8647 sits next to the rounding "
        "boundary (0.04 % off), within the arithmetic precision of a 1968 hand or machine "
        "computation; the damping of the same root agrees to all printed digits",
    )
    add(
        "period T* of the lateral oscillation, Eq. 30",
        "35.2",
        float(lateral_period(base)),
        "1",
        "2π (2 i (1 + r_c)/(C_T0 r_ch))^(1/2)",
    )
    # Eq. 29 sets C_Ta = 0; the other SAND coefficients are the presets' (Table 1, Ref. 2)
    sand = {alt: presets.sand(alt, C_Ta=0.0) for alt in presets.SAND_TABLE1}
    values = {alt: float(cna_min_conservative(s)) for alt, s in sand.items()}
    spread = ", ".join(f"{v:.4f}" for v in values.values())
    for alt in sand:
        add(
            f"SAND minimum normal-force slope C_Nα(min), Eq. 29, {alt:,} ft",
            "0.045",
            values[alt],
            "1/rad",
            'Table 1 with C_T0 = 0.8. The paper quotes one value, 0.045, "for all three '
            f'altitudes"; Eq. 29 gives {spread} at 180,600, 143,300 and 121,800 ft (0.046, '
            "0.044, 0.042 to the printed precision). Tried: Table 1 as printed, Eq. 29 with the "
            "corrected bracket (erratum 4), Eq. 24 with C_Tα = 0 (the same boundary); 0.045 is "
            "close to their mean, but the paper does not say how it got one value. The "
            "conclusion (glide-stable at C_Nα = 0.2) stands (errata, finding 7)",
            otherwise=UNEXPLAINED,
            link="docs/errata.md#finding-7-sand-c_nαmin-from-table-1",
        )
    return rows
