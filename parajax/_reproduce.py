"""`parajax reproduce`: regenerate the paper's figures and tables, and a report.

Each step writes its files and returns report rows (`parajax._verdict.report_row`:
section, name, paper as printed, parajax, unit, rel_diff, printed_formula,
verdict, link, note), each graded by the one verdict function there. After
every step `report.json` is rewritten, so an interrupted run keeps what it
finished; `report.md` is written at the end from the same rows.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable

from ._figures import caption
from ._verdict import COMPARED, LISTED, MEANINGS, UNEXPLAINED, VERDICTS, report_row
from ._version import __version__

CONING_DOC = "docs/coning.md#table-2-with-the-printed-a-and-b"


def _step_fig2(out):
    from ._paperfigs import fig2

    return [fig2(os.path.join(out, "fig2.png"))], []


def _step_large(out):
    from ._paperfigs import figs_6_to_9

    return figs_6_to_9(out)


def _step_charts(out):
    from ._charts import write_charts
    from ._linear import paper_comparison

    return write_charts(out), paper_comparison()


def _write_table(path_base, header, rows):
    import csv

    with open(path_base + ".csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(_fmt(v) for v in r) + " |" for r in rows]
    with open(path_base + ".md", "w") as fh:
        fh.write("\n".join(md) + "\n")
    return [path_base + ".csv", path_base + ".md"]


#: Table 1 of the paper exactly as printed: altitude (ft) -> k, i, r_c, r_ch
TABLE1_PRINTED = {
    180600: ("198", "11.0", "0.051", "0.0006"),
    143300: ("49.8", "2.76", "0.052", "0.0023"),
    121800: ("20.0", "1.11", "0.057", "0.0066"),
}
TABLE1_NAMES = {
    "k": "mass parameter k",
    "i": "inertia parameter i",
    "r_c": "canopy-mass ratio r_c",
    "r_ch": "hydrodynamic-mass ratio r_ch",
}
#: Table 2 exactly as printed: altitude -> beta deg, gamma-dot, theoretical rps, observed rps
TABLE2_PRINTED = {
    180600: ("39.3", "0.0352", "0.105", "0.10"),
    143300: ("39.0", "0.0702", "0.110", "0.12"),
    121800: ("38.5", "0.114", "0.115", "0.22"),
}


def _step_coning(out):
    from . import presets
    from ._coning import paper_comparison, plot_fig11, sand_table2

    files = [plot_fig11(os.path.join(out, "fig11.png"))]
    rows = paper_comparison()

    # Table 1: the SAND input data, as used by the presets.
    t1 = []
    sec1 = "SAND Table 1 (input data)"
    for alt in (180600, 143300, 121800):
        s = presets.get(f"sand-{alt}")
        t1.append([alt, float(s.k), float(s.i), float(s.r_c), float(s.r_ch)])
        for key, printed in zip(("k", "i", "r_c", "r_ch"), TABLE1_PRINTED[alt]):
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
    files += _write_table(os.path.join(out, "table1"), ["altitude_ft", "k", "i", "r_c", "r_ch"], t1)

    # Table 2: SAND coning, derived coning theory beside the paper.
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
    files += _write_table(
        os.path.join(out, "table2"),
        [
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
        ],
        t2,
    )
    return files, rows


def _step_threshold(out):
    import math

    from . import presets
    from ._threshold import find_threshold

    system = presets.white_wolf()
    half = math.degrees(float(system.alpha0)) / 2.0
    import numpy as np

    # the paper's C_Na and one just above C_Na(min) = 0.352, in one batch
    pair = system.replace(C_Na=np.array([float(system.aero.C_Na), 0.40]))
    res = {d: find_threshold(pair, d, "pitch") for d in ("-pitch", "pitch")}
    thr = {d: [float(x) for x in r.threshold_deg] for d, r in res.items()}
    rows = []
    for direction, r in res.items():
        rows.append(
            report_row(
                "pitch-transition threshold",
                f"pitch disturbance that starts a pitching oscillation ({direction} direction), "
                "against the rule of thumb α0/2",
                f"{half:g}",
                thr[direction][0],
                "deg",
                f"find_threshold, {int(r.solves[0])} solves, verified at t* = 600: "
                f"{bool(r.verified[0])}. The paper states a rule of thumb, not a computation: "
                "its own runs only bracket the threshold between 10° (damps) and 20° (jumps), "
                "which the −pitch value meets (the paper's 20° run is our −20°; +20° damps to "
                "the glide at −α0). Tried: both pitch signs (thresholds "
                f"{thr['-pitch'][0]:.2f}° and {thr['pitch'][0]:.2f}°), the body-axis reading "
                "of the disturbance (docs/large-disturbance.md, damps at 20°), and a softer "
                f"canopy: at C_Nα = 0.40, just above C_Nα(min), the thresholds are "
                f"{thr['-pitch'][1]:.1f}° and {thr['pitch'][1]:.1f}°, near α0/2; at the "
                "paper's C_Nα = 0.552 nothing we tried gives 12.5°",
                otherwise=UNEXPLAINED,
                link="docs/large-disturbance.md#sign-convention-of-the-pitch-disturbance",
            )
        )
    return [], rows


def _step_inputs(out):
    """Printed numbers that are data, not results: how parajax uses each."""
    import math

    from . import presets
    from ._system import apparent_mass

    rows = []
    sec = "input data (apparent-mass anchors, wind-tunnel and flight data)"
    for lam, (pm, pi_) in ((0.0, ("0.7", "0.23")), (0.4, ("0.03", "0.04"))):
        B_m, B_i = (float(x) for x in apparent_mass(lam))
        anchor = (
            "the log-linear apparent_mass assumption is fitted through this point, so it "
            "returns it by construction"
        )
        rows.append(
            report_row(
                sec,
                f"apparent-mass coefficient B_m at {lam:.0%} porosity (Ref. 16)",
                pm,
                B_m,
                "1",
                anchor,
                source="identity",
            )
        )
        rows.append(
            report_row(
                sec,
                f"apparent-inertia coefficient B_i at {lam:.0%} porosity (Ref. 17)",
                pi_,
                B_i,
                "1",
                anchor,
                source="identity",
            )
        )
    rows.append(
        report_row(
            sec,
            "measured tangent-force slope C_Tα, lower end of the range (Ref. 2)",
            "-0.4",
            None,
            "1/rad",
            "wind-tunnel data; used as the Fig. 3 C_Tα",
            source="input",
        )
    )
    rows.append(
        report_row(
            sec,
            "measured normal-force slope C_Nα, upper end of the range (Ref. 2)",
            "0.4",
            None,
            "1/rad",
            "wind-tunnel data",
            source="input",
        )
    )
    sand = presets.get("sand-180600")
    for name, printed, ours, unit in (
        (
            "SAND tangent-force coefficient C_T0 (Ref. 2, effective porosity 0.042)",
            "0.8",
            float(sand.C_T0),
            "1",
        ),
        (
            "SAND glide angle of attack α0 (Ref. 2)",
            "19",
            math.degrees(float(sand.aero.alpha0)),
            "deg",
        ),
        ("SAND normal-force slope C_Nα (Ref. 2)", "0.2", float(sand.aero.C_Na), "1/rad"),
    ):
        rows.append(
            report_row(
                sec,
                name,
                printed,
                None,
                unit,
                f"wind-tunnel datum, used as given by the SAND presets ({ours:g})",
                source="input",
            )
        )
    for name, printed, unit, note in (
        (
            "SAND parachute nominal diameter",
            "50.5",
            "ft",
            "flight-test datum; feeds the rev/s conversion of Table 2",
        ),
        ("SAND payload", "700", "lb", "flight-test datum; feeds the rev/s conversion of Table 2"),
        (
            "SAND parachute type: extended-skirt size (a 14.3 % full extended skirt)",
            "14.3",
            "%",
            "the canopy's extended-skirt size (the paper: \"a 14.3% full extended skirt "
            'parachute"), not a porosity; not used by the model',
        ),
    ):
        rows.append(report_row(sec, name, printed, None, unit, note, source="input"))
    return [], rows


def steps() -> list[tuple[str, Callable]]:
    """The ordered reproduction steps (name, fn(out) -> (files, rows))."""
    return [
        ("Fig. 2 coefficient curves", _step_fig2),
        ("Figs. 3-5 design charts, stability numbers", _step_charts),
        ("Figs. 6-9 large disturbances", _step_large),
        ("Fig. 11, Tables 1-2, coning numbers", _step_coning),
        ("pitch-transition thresholds", _step_threshold),
        ("input data", _step_inputs),
    ]


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def verdict_counts(rows) -> dict[str, int]:
    """Rows per verdict, in the order of `VERDICTS` (every verdict listed)."""
    return {v: sum(r["verdict"] == v for r in rows) for v in VERDICTS}


def summary_line(rows) -> str:
    """The report's summary: the count of every verdict; inputs and
    identities are counted apart, never as results."""
    c = verdict_counts(rows)
    compared = ", ".join(f"{c[v]} {v}" for v in COMPARED)
    listed = ", ".join(f"{c[v]} {v}" for v in LISTED)
    return (
        f"Verdicts of the {sum(c[v] for v in COMPARED)} compared numbers: {compared}. "
        f"Listed, not counted: {listed}."
    )


def write_report_json(path, rows, files, meta):
    data = {
        "meta": meta,
        "verdicts": MEANINGS,
        "counts": verdict_counts(rows),
        "summary": summary_line(rows),
        "files": files,
        "rows": [{k: _clean(v) for k, v in r.items()} for r in rows],
    }
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1, ensure_ascii=False)
    os.replace(tmp, path)


def _fmt(v):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _cell(text: str) -> str:
    """Text for a markdown table cell (a literal | would end the cell)."""
    return str(text).replace("|", "\\|")


_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _link(target: str, from_dir: str) -> str:
    """A repo-relative docs link (with an optional #anchor) made relative to
    the report's folder (in a source checkout); otherwise left repo-relative."""
    path, _, anchor = target.partition("#")
    full = os.path.join(_ROOT, path)
    if os.path.exists(full):
        path = os.path.relpath(full, from_dir)
    return path + ("#" + anchor if anchor else "")


def write_report_md(path, rows, files, meta):
    here = os.path.dirname(os.path.abspath(path))
    lines = [
        "# parajax reproduction of White & Wolf (1968)",
        "",
        f"parajax {meta['parajax_version']}, generated {meta['generated']}, "
        f"{meta['elapsed_s']:.0f} s.",
        "",
        "Every number in the *parajax* column is computed by the model; the *paper* column",
        "is the value exactly as the paper prints it. `rel. diff` = |parajax − paper| / |paper|.",
        "*Printed formula gives* is the value of the paper's printed (misprinted) formula",
        "where there is one.",
        "",
        summary_line(rows),
        "",
        "## Verdicts",
        "",
        "Each row has exactly one verdict:",
        "",
        "| verdict | meaning |",
        "|---|---|",
    ]
    lines += [f"| {v} | {m} |" for v, m in MEANINGS.items()]
    lines.append("")
    header = [
        "| quantity | paper | parajax | unit | rel. diff | printed formula gives | verdict "
        "| note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    section = None
    for j, r in enumerate(rows):
        if r["section"] != section:
            section = r["section"]
            lines += [f"## {section}", ""] + header
        verdict = r["verdict"]
        if r.get("link"):
            verdict = f"[{verdict}]({_link(r['link'], here)})"
        lines.append(
            f"| {_cell(r['name'])} | {r['paper']} | {_fmt(r['parajax'])} | {r['unit']} | "
            f"{_fmt(r['rel_diff'])} | {_fmt(r.get('printed_formula'))} | {verdict} | "
            f"{_cell(r.get('note', ''))} |"
        )
        if j == len(rows) - 1 or rows[j + 1]["section"] != section:
            lines.append("")
    figures = [
        f
        for f in files
        if f.endswith(".png")
        and caption(f) is not None
        and os.path.dirname(os.path.abspath(f)) == here
    ]
    if figures:
        lines += ["## Figures", ""]
        for f in figures:
            name = os.path.basename(f)
            svg = os.path.splitext(name)[0] + ".svg"
            lines += [f"![{caption(f)}]({name})", "", f"*{caption(f)}* (vector: `{svg}`)", ""]
    lines += ["## Files", ""] + [f"- `{os.path.basename(f)}`" for f in files] + [""]
    with open(path, "w") as fh:
        fh.write("\n".join(lines))


def reproduce(out: str = "parajax-out", *, progress: bool = True) -> dict:
    """Run every step, writing figures and `report.json`/`report.md` under `out`.

    Returns the report data (as written to report.json).
    """
    from tqdm.auto import tqdm

    os.makedirs(out, exist_ok=True)
    t0 = time.time()
    rows: list[dict] = []
    files: list[str] = []
    meta = {
        "parajax_version": __version__,
        "generated": time.strftime("%Y-%m-%d %H:%M:%S"),
        "elapsed_s": 0.0,
        "complete": False,
    }
    json_path = os.path.join(out, "report.json")
    todo = steps()
    bar = tqdm(todo, desc="reproduce", unit="step", disable=not progress)
    for name, fn in bar:
        bar.set_postfix_str(name)
        f, r = fn(out)
        files += list(f)
        for row in r:
            if row["verdict"] not in VERDICTS:
                raise RuntimeError(f"bad verdict {row['verdict']!r} in step {name}")
            if any(row["name"] == old["name"] for old in rows):
                raise RuntimeError(f"duplicate report row {row['name']!r} in step {name}")
        rows += list(r)
        meta["elapsed_s"] = time.time() - t0
        write_report_json(json_path, rows, files, meta)
    meta["complete"] = True
    meta["elapsed_s"] = time.time() - t0
    write_report_json(json_path, rows, files, meta)
    write_report_md(os.path.join(out, "report.md"), rows, files, meta)
    with open(json_path) as fh:
        return json.load(fh)


def write_docs_page(path: str | None = None, out: str | None = None) -> str:
    """Run `reproduce` and write its report.md as docs/reproduction.md (links
    relative to docs/). Returns the page's path."""
    import tempfile

    path = path or os.path.join(_ROOT, "docs", "reproduction.md")
    with tempfile.TemporaryDirectory() as tmp:
        data = reproduce(out or tmp, progress=False)
    write_report_md(path, data["rows"], data["files"], data["meta"])
    return path


if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["--docs"]:
        raise SystemExit("usage: python -m parajax._reproduce --docs")
    print(write_docs_page())
