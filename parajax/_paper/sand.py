"""The SAND sampler: Tables 1 and 2 of the paper, and Table 2 reproduced.

Table 1 (the inputs) lives with the presets that use it
(`parajax.presets.TABLE1_AS_PRINTED`); Table 2 (the coning results) and the
flight data that convert it to rev/s live here. The derivation of V0 and L,
the assumed atmosphere and the C_Ta assumption are in docs/coning.md (Sec. 5).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from .. import _atmosphere, presets
from .._coning import coning, coning_coefficients
from .._system import System
from .coning import printed_coefficients
from .verdict import UNEXPLAINED, report_row

__all__ = [
    "TABLE1_NAMES",
    "TABLE2_PRINTED",
    "TABLE2_COLUMNS",
    "D0_FT",
    "PAYLOAD_LB",
    "CONING_DOC",
    "standard_atmosphere_density",
    "sand_table2",
    "table1",
    "table2",
]

TABLE1_NAMES = {
    "k": "mass parameter k",
    "i": "inertia parameter i",
    "r_c": "canopy-mass ratio r_c",
    "r_ch": "hydrodynamic-mass ratio r_ch",
}
#: Table 2 exactly as printed: altitude (ft) -> the columns of `TABLE2_COLUMNS`
TABLE2_PRINTED = {
    180600: ("39.3", "0.0352", "0.105", "0.10"),
    143300: ("39.0", "0.0702", "0.110", "0.12"),
    121800: ("38.5", "0.114", "0.115", "0.22"),
}
#: beta deg, gamma-dot, theoretical and observed coning rate (rev/s)
TABLE2_COLUMNS = ("beta_deg", "gamma_dot", "rps", "observed_rps")
#: flight-test data, as printed: nominal diameter (ft) and payload (lb)
D0_FT = "50.5"
PAYLOAD_LB = "700"

CONING_DOC = "docs/coning.md#table-2-with-the-printed-a-and-b"


def standard_atmosphere_density(altitude_m: float) -> float:
    """Air density (kg/m^3) of the U.S. Standard Atmosphere 1976, 0-86 km
    (`parajax._atmosphere`)."""
    return _atmosphere.density(altitude_m, (0.0, 86_000.0))


def _sand_dimensional(altitude_ft: float, system: System) -> dict:
    """V0 and L of the SAND system at one altitude (see docs/coning.md).

    Data the paper gives: D0 = 50.5 ft, payload 700 lb, Table 1, C_T0.
    Assumptions: U.S. Standard Atmosphere 1976 density at the altitude; the
    reference area is the nominal area pi D0^2/4; the total mass follows from
    r_c: m = m_c + m_p + m_ch = m_p (1 + r_c), and the weight-bearing mass
    m_c + m_p = m/(1 + r_ch). Then L = m/(rho A k) (Eq. 6) and
    V0 = sqrt(2 (m_c + m_p) g/(rho A C_T0)) (Eq. 6).
    """
    ft = 0.3048
    lb = 0.45359237
    g = _atmosphere.G0
    rho = standard_atmosphere_density(altitude_ft * ft)
    A = math.pi * (float(D0_FT) * ft) ** 2 / 4.0
    m_p = float(PAYLOAD_LB) * lb
    k, r_c, r_ch, C_T0 = (float(x) for x in (system.k, system.r_c, system.r_ch, system.C_T0))
    m = m_p * (1.0 + r_c)
    L = m / (rho * A * k)
    V0 = math.sqrt(2.0 * m / (1.0 + r_ch) * g / (rho * A * C_T0))
    return {"rho": rho, "L_ft": L / ft, "V0_ft_s": V0 / ft, "V0_over_L": V0 / L}


def _eq35_root_numpy(system: System, a: float, b: float) -> float:
    """The largest root above alpha0 of C_T/C_N = a tan(beta) + b cot(beta)
    (Eq. 35) for given a, b (e.g. the printed ones), by a grid and
    bisection in float64; NaN if there is none."""
    a0 = float(system.alpha0)
    grid = np.linspace(a0 + 1e-4, math.pi / 2 - 1e-4, 2001)

    def f(x):
        x = np.asarray(x, dtype=float)
        CN = np.asarray(system.aero.C_N(jnp.asarray(x)))
        CT = float(system.C_T0) + np.asarray(system.aero.delta_C_T(jnp.asarray(x)))
        return CT / CN - a * np.tan(x) - b / np.tan(x)

    v = f(grid)
    idx = np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)
    if idx.size == 0:
        return float("nan")
    lo, hi = grid[idx[-1]], grid[idx[-1] + 1]
    flo = float(f(lo))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fm = float(f(mid))
        if np.sign(fm) == np.sign(flo):
            lo, flo = mid, fm
        else:
            hi = mid
    return 0.5 * (lo + hi)


def sand_table2(C_Ta: float | None = None, **aero_overrides) -> list[dict]:
    """Reproduce Table 2 (SAND coning) beside the paper's values.

    Arguments:
        C_Ta: tangent-force slope for the SAND presets (default: the presets'
            documented default, `parajax.presets.SAND_C_TA`).
        aero_overrides: C_T0, alpha0_deg, C_Na overrides passed to `presets.sand`.

    Returns one dict per altitude with the paper's beta, gamma-dot and rates,
    parajax's beta, gamma-dot, Vc*, the dimensional rate (rev/s), the derived
    rho, L, V0, V0/L, and two curve-independent checks: the gamma-dot that
    Eq. 37 gives at the *paper's* beta with the derived a/b and with the
    printed a/b (at a root of Eq. 35, gamma-dot^2 = (1 + r_c) C_T0 (a/b)/(2k cos beta)),
    the rate that the printed a/b give at the paper's beta, and the beta that
    Eq. 35 gives with the printed a/b and the presets' curves.
    """
    rows = []
    for alt, printed in TABLE2_PRINTED.items():
        paper = dict(zip(TABLE2_COLUMNS, (float(x) for x in printed)))
        kw = dict(aero_overrides)
        if C_Ta is not None:
            kw["C_Ta"] = C_Ta
        system = presets.sand(alt, **kw)
        sol = coning(system)
        dim = _sand_dimensional(alt, system)
        k, r_c, C_T0 = float(system.k), float(system.r_c), float(system.C_T0)
        a, b = (float(x) for x in coning_coefficients(system))
        pa, pb = (float(x) for x in printed_coefficients(system))
        cosb = math.cos(math.radians(paper["beta_deg"]))

        # gamma-dot^2 = (1 + r_c) C_T0 (a/b)/(2k cos beta) at a root of Eq. 35
        gd_scale = (1.0 + r_c) * C_T0 / (2.0 * k * cosb)

        gd = float(sol.gamma_dot)
        beta_pr = _eq35_root_numpy(system, pa, pb)
        gd_pr_paper = math.sqrt(gd_scale * pa / pb)
        rows.append(
            {
                "altitude_ft": alt,
                "beta_printed_deg": math.degrees(beta_pr),
                "rps_at_paper_beta_printed": gd_pr_paper * dim["V0_over_L"] / (2.0 * math.pi),
                "paper_beta_deg": paper["beta_deg"],
                "beta_deg": math.degrees(float(sol.beta)),
                "paper_gamma_dot": paper["gamma_dot"],
                "gamma_dot": gd,
                "Vc": float(sol.Vc),
                "paper_rps": paper["rps"],
                "rps": gd * dim["V0_over_L"] / (2.0 * math.pi),
                "observed_rps": paper["observed_rps"],
                "paper_implied_V0_over_L": 2.0 * math.pi * paper["rps"] / paper["gamma_dot"],
                "a": a,
                "b": b,
                "a_printed": pa,
                "b_printed": pb,
                "gamma_dot_at_paper_beta_derived": math.sqrt(gd_scale * a / b),
                "gamma_dot_at_paper_beta_printed": math.sqrt(gd_scale * pa / pb),
                "valid": bool(sol.valid),
                **dim,
            }
        )
    return rows


def table1() -> tuple[list[str], list[list], list[dict]]:
    """Table 1 (the SAND input data) as the presets use it.

    Returns (header, table rows, report rows); the report rows are inputs,
    listed beside the printed values and never graded.
    """
    rows = []
    t1 = []
    sec1 = "SAND Table 1 (input data)"
    for alt in presets.TABLE1_AS_PRINTED:
        s = presets.get(f"sand-{alt}")
        t1.append([alt, float(s.k), float(s.i), float(s.r_c), float(s.r_ch)])
        for key, printed in zip(("k", "i", "r_c", "r_ch"), presets.TABLE1_AS_PRINTED[alt]):
            used = float(getattr(s, key))
            rows.append(
                report_row(
                    sec1,
                    f"{TABLE1_NAMES[key]}, {alt:,} ft",
                    printed,
                    None,
                    "1",
                    f"used as given by the preset sand-{alt} ({used:g}); recomputing it needs the "
                    "canopy mass, apparent mass and line length, which the paper does not give",
                    source="input",
                )
            )
    return ["altitude_ft", "k", "i", "r_c", "r_ch"], t1, rows


def table2() -> tuple[list[str], list[list], list[dict]]:
    """Table 2 (SAND coning): the derived coning theory beside the paper.

    Returns (header, table rows, report rows), from `sand_table2` at the
    presets' C_Ta and, for the notes, at C_Ta = -0.4.
    """
    rows = []
    t2 = []
    sec2 = "SAND Table 2 (coning)"
    assume = (
        "C_Tα = −0.1 is parajax's assumption (the paper gives no SAND C_T curve; presets.SAND_C_TA)"
    )
    beta_printed_04 = {r["altitude_ft"]: r["beta_printed_deg"] for r in sand_table2(C_Ta=-0.4)}
    for r in sand_table2():
        alt = r["altitude_ft"]
        pb, pg, prps, pobs = TABLE2_PRINTED[alt]
        t2.append(
            [
                alt,
                r["beta_deg"],
                r["paper_beta_deg"],
                r["beta_printed_deg"],
                r["gamma_dot"],
                r["paper_gamma_dot"],
                r["gamma_dot_at_paper_beta_printed"],
                r["rps"],
                r["paper_rps"],
                r["rps_at_paper_beta_printed"],
                r["observed_rps"],
                r["V0_over_L"],
            ]
        )
        coeffs = (
            f"derived a = {r['a']:.3g}, b = {r['b']:.3g}; printed a = {r['a_printed']:.3g}, "
            f"b = {r['b_printed']:.3g}"
        )
        rows.append(
            report_row(
                sec2,
                f"coning angle β, {alt:,} ft",
                pb,
                r["beta_deg"],
                "deg",
                f"root of Eq. 35 with the {coeffs}; {assume}. Tried: the printed a, b give "
                f"{r['beta_printed_deg']:.1f}° (printed-formula column), "
                f"{beta_printed_04[alt]:.1f}° with C_Tα = −0.4; neither the derived nor the "
                "printed coefficients give the paper's β with any curve we could build from "
                "the paper's data",
                otherwise=UNEXPLAINED,
                link=CONING_DOC,
                printed_formula=r["beta_printed_deg"],
            )
        )
        rows.append(
            report_row(
                sec2,
                f"coning rate γ̇, {alt:,} ft",
                pg,
                r["gamma_dot"],
                "1",
                f"Eq. 37 at parajax's β ({coeffs}); {assume}. The printed-formula column is "
                "Eq. 37 with the printed a/b at the paper's own β, which needs no aerodynamic "
                f"curve; the derived a/b there give {r['gamma_dot_at_paper_beta_derived']:.4f}",
                otherwise="misprint",
                link=CONING_DOC,
                printed_formula=r["gamma_dot_at_paper_beta_printed"],
            )
        )
        rows.append(
            report_row(
                sec2,
                f"theoretical coning rate, {alt:,} ft",
                prps,
                r["rps"],
                "rev/s",
                f"γ̇ V0/L/2π with V0/L = {r['V0_over_L']:.3g} 1/s derived from the paper's data "
                "(docs/coning.md); the printed-formula column is the printed a/b at the "
                f"paper's β with the same V0/L; {assume}",
                otherwise="misprint",
                link=CONING_DOC,
                printed_formula=r["rps_at_paper_beta_printed"],
            )
        )
        rows.append(
            report_row(
                sec2,
                f"observed coning rate (flight) against the model, {alt:,} ft",
                pobs,
                r["rps"],
                "rev/s",
                f"flight data against parajax's theoretical rate; {assume}",
                source="experiment",
            )
        )
        # "coned continuously at an angle beta ~ 40 deg throughout the altitude range"
        rows.append(
            report_row(
                sec2,
                f"observed coning angle ~40° (flight) against the model, {alt:,} ft",
                "40",
                r["beta_deg"],
                "deg",
                "the flight observation quoted in the text, one value for the whole altitude "
                f"range; {assume}",
                source="experiment",
            )
        )
    header = [
        "altitude_ft",
        "beta_deg",
        "paper_beta_deg",
        "printed_ab_beta_deg",
        "gamma_dot",
        "paper_gamma_dot",
        "printed_ab_gamma_dot_at_paper_beta",
        "rps",
        "paper_rps",
        "printed_ab_rps_at_paper_beta",
        "observed_rps",
        "V0_over_L_per_s",
    ]
    return header, t2, rows
