"""`parajax reproduce`: regenerate the paper's figures and tables, and a report.

Each step writes its files and returns comparison rows (dicts with keys
section, name, paper, parajax, unit, rel_diff, verdict, link, note). After
every step `report.json` is rewritten, so an interrupted run keeps what it
finished; `report.md` is written at the end from the same rows.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable

from ._version import __version__

VERDICTS = ("reproduced", "differs: see errata", "not reproducible: missing data")


def _step_fig2(out):
    from ._paperfigs import fig2

    return [fig2(os.path.join(out, "fig2.png"))], []


def _step_large(out):
    from ._paperfigs import figs_6_to_9

    return figs_6_to_9(out)


def _as_report_rows(rows, section, link, unit=""):
    """Map a module's comparison rows onto the report's three verdicts.

    The modules grade a row 'agrees' (inside the paper's printing precision)
    or 'close (<1 %)', both reported as reproduced; anything else differs
    and links to the page that explains it.
    """
    out = []
    for r in rows:
        ok = r["verdict"] in ("agrees", "close (<1 %)")
        rel = r.get("rel_diff")
        out.append(
            {
                "section": section,
                "name": r["name"],
                "paper": r["paper"],
                "parajax": r["parajax"],
                "unit": r.get("unit", unit),
                "rel_diff": abs(rel) if rel is not None else None,
                "verdict": "reproduced" if ok else "differs: see errata",
                "link": None if ok else link,
                "note": r.get("note", ""),
            }
        )
    return out


def _step_charts(out):
    from ._charts import write_charts
    from ._linear import paper_comparison

    files = write_charts(out)
    rows = _as_report_rows(paper_comparison(), "glide-point stability", "docs/errata.md")
    return files, rows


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


def _step_coning(out):
    from . import presets
    from ._coning import paper_comparison, plot_fig11, sand_table2

    files = [plot_fig11(os.path.join(out, "fig11.png"))]
    rows = _as_report_rows(paper_comparison(), "coning (Eqs. 33-38)", "docs/coning.md")

    # Table 1: the SAND input data, as used by the presets.
    t1 = []
    for alt in (180600, 143300, 121800):
        s = presets.get(f"sand-{alt}")
        t1.append([alt, float(s.k), float(s.i), float(s.r_c), float(s.r_ch)])
        for key, val in zip(("k", "i", "r_c", "r_ch"), t1[-1][1:]):
            rows.append(
                {
                    "section": "SAND Table 1 (input data)",
                    "name": f"Table 1, {alt} ft: {key}",
                    "paper": val,
                    "parajax": None,
                    "unit": "-",
                    "rel_diff": None,
                    "verdict": "not reproducible: missing data",
                    "link": "docs/coning.md",
                    "note": "input to the model; recomputing it needs the canopy mass, "
                    "apparent mass and line length, which the paper does not give",
                }
            )
    files += _write_table(os.path.join(out, "table1"), ["altitude_ft", "k", "i", "r_c", "r_ch"], t1)

    # Table 2: SAND coning, derived coning theory beside the paper.
    t2 = []
    for r in sand_table2():
        alt = r["altitude_ft"]
        t2.append(
            [
                alt,
                r["beta_deg"],
                r["paper_beta_deg"],
                r["gamma_dot"],
                r["paper_gamma_dot"],
                r["rps"],
                r["paper_rps"],
                r["observed_rps"],
                r["V0_over_L"],
            ]
        )
        for key, ours, paper, unit in (
            ("beta", r["beta_deg"], r["paper_beta_deg"], "deg"),
            ("gamma-dot", r["gamma_dot"], r["paper_gamma_dot"], "-"),
            ("theoretical rate", r["rps"], r["paper_rps"], "rev/s"),
            ("observed rate (flight data) vs parajax", r["rps"], r["observed_rps"], "rev/s"),
        ):
            rel = abs(ours - paper) / abs(paper)
            ok = rel <= 0.01 if key != "observed rate (flight data) vs parajax" else rel <= 0.1
            rows.append(
                {
                    "section": "SAND Table 2 (coning)",
                    "name": f"Table 2, {alt} ft: {key}",
                    "paper": paper,
                    "parajax": ours,
                    "unit": unit,
                    "rel_diff": rel,
                    "verdict": "reproduced" if ok else "differs: see errata",
                    "link": None if ok else "docs/coning.md",
                    "note": f"a = {r['a']:.3g}, b = {r['b']:.3g} (derived); printed formulas "
                    f"give a = {r['a_printed']:.3g}, b = {r['b_printed']:.3g}; "
                    f"V0/L = {r['V0_over_L']:.3g} 1/s (derived, see docs/coning.md)",
                }
            )
    # The flight observation quoted in the text: "coned continuously at beta ~ 40 deg".
    for r in sand_table2():
        rel = abs(r["beta_deg"] - 40.0) / 40.0
        rows.append(
            {
                "section": "SAND Table 2 (coning)",
                "name": f"observed coning angle ~40° (flight) vs parajax, {r['altitude_ft']} ft",
                "paper": 40.0,
                "parajax": r["beta_deg"],
                "unit": "deg",
                "rel_diff": rel,
                "verdict": "reproduced" if rel <= 0.1 else "differs: see errata",
                "link": None if rel <= 0.1 else "docs/coning.md",
                "note": "flight data quoted to one figure; 10 % tolerance",
            }
        )
    files += _write_table(
        os.path.join(out, "table2"),
        [
            "altitude_ft",
            "beta_deg",
            "paper_beta_deg",
            "gamma_dot",
            "paper_gamma_dot",
            "rps",
            "paper_rps",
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
    rows = []
    for direction in ("-pitch", "pitch"):
        res = find_threshold(system, direction, "pitch")
        thr = float(res.threshold_deg)
        rel = abs(thr - half) / half
        ok = rel <= 0.1
        rows.append(
            {
                "section": "large-disturbance",
                "name": f"rule of thumb: pitch jump beyond alpha0/2 ({direction} direction)",
                "paper": half,
                "parajax": thr,
                "unit": "deg",
                "rel_diff": rel,
                "verdict": "reproduced" if ok else "differs: see errata",
                "link": None if ok else "docs/sweeps.md",
                "note": f"find_threshold, {int(res.solves)} solves, verified at t* = 600: "
                f"{bool(res.verified)}; the paper states a rule of thumb, not a computed value",
            }
        )
    return [], rows


def _step_inputs(out):
    """Printed numbers that are data, not results: how parajax uses each."""
    import math

    from . import presets
    from ._system import apparent_mass

    rows = []

    def add(name, paper, ours, note, verdict=None, link=None):
        rel = None if ours is None else abs(ours - paper) / abs(paper)
        if verdict is None:
            verdict = "reproduced" if rel is not None and rel <= 0.01 else "differs: see errata"
        rows.append(
            {
                "section": "input data (anchors and wind-tunnel/flight data)",
                "name": name,
                "paper": paper,
                "parajax": ours,
                "unit": "-",
                "rel_diff": rel,
                "verdict": verdict,
                "link": link,
                "note": note,
            }
        )

    for lam, (pm, pi_) in ((0.0, (0.7, 0.23)), (0.4, (0.03, 0.04))):
        B_m, B_i = (float(x) for x in apparent_mass(lam))
        anchor = "anchor of the log-linear apparent_mass assumption (passes through it)"
        add(f"B_m at {lam:.0%} porosity (Ref. 16)", pm, B_m, anchor)
        add(f"B_i at {lam:.0%} porosity (Ref. 17)", pi_, B_i, anchor)
    gone = "not reproducible: missing data"
    data = "docs/coning.md"
    add(
        "measured C_Ta range lower end, Ref. 2",
        -0.4,
        None,
        "wind-tunnel data; used as the Fig. 3 C_Ta",
        gone,
        "docs/errata.md",
    )
    add(
        "measured C_Na range upper end, Ref. 2",
        0.4,
        None,
        "wind-tunnel data",
        gone,
        "docs/errata.md",
    )
    sand = presets.get("sand-180600")
    for name, paper, ours in (
        ("SAND C_T0 (Ref. 2, porosity 0.042)", 0.8, float(sand.C_T0)),
        ("SAND alpha0 deg (Ref. 2)", 19.0, math.degrees(float(sand.aero.alpha0))),
        ("SAND C_Na (Ref. 2)", 0.2, float(sand.aero.C_Na)),
    ):
        add(
            name,
            paper,
            None,
            f"wind-tunnel datum, used as given by the SAND presets ({ours:g})",
            gone,
            data,
        )
    for name, paper in (
        ("SAND nominal diameter, ft", 50.5),
        ("SAND payload, lb", 700.0),
        ("SAND canopy porosity (fully extended skirt), %", 14.3),
    ):
        add(
            name,
            paper,
            None,
            "flight-test datum; diameter and payload feed the rev/s "
            "conversion of Table 2, porosity is not used",
            gone,
            data,
        )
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


def write_report_json(path, rows, files, meta):
    data = {
        "meta": meta,
        "files": files,
        "rows": [{k: _clean(v) for k, v in r.items()} for r in rows],
    }
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, path)


def _fmt(v):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _link(target: str, from_dir: str) -> str:
    """A repo-relative docs link made relative to the report's folder (in a
    source checkout); otherwise left repo-relative."""
    full = os.path.join(_ROOT, target)
    if os.path.exists(full):
        return os.path.relpath(full, from_dir)
    return target


def write_report_md(path, rows, files, meta):
    lines = [
        "# parajax reproduction of White & Wolf (1968)",
        "",
        f"parajax {meta['parajax_version']}, generated {meta['generated']}, "
        f"{meta['elapsed_s']:.0f} s.",
        "",
        "Every number in the *parajax* column is computed by the model; the *paper* column",
        "is the value printed in the paper. `rel. diff` = |parajax − paper| / |paper|.",
        "",
    ]
    counts = {v: sum(r["verdict"] == v for r in rows) for v in VERDICTS}
    lines.append("Verdicts: " + ", ".join(f"{n} {v}" for v, n in counts.items()) + ".")
    lines.append("")
    section = None
    for r in rows:
        if r["section"] != section:
            section = r["section"]
            lines += [
                f"## {section}",
                "",
                "| quantity | paper | parajax | unit | rel. diff | verdict | note |",
                "|---|---|---|---|---|---|---|",
            ]
        verdict = r["verdict"]
        if r.get("link"):
            verdict = f"[{verdict}]({_link(r['link'], os.path.dirname(os.path.abspath(path)))})"
        lines.append(
            f"| {r['name']} | {_fmt(r['paper'])} | {_fmt(r['parajax'])} | {r.get('unit', '')} | "
            f"{_fmt(r['rel_diff'])} | {verdict} | {r.get('note', '')} |"
        )
        if r is rows[-1] or rows[rows.index(r) + 1]["section"] != section:
            lines.append("")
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
        rows += list(r)
        meta["elapsed_s"] = time.time() - t0
        write_report_json(json_path, rows, files, meta)
    meta["complete"] = True
    meta["elapsed_s"] = time.time() - t0
    write_report_json(json_path, rows, files, meta)
    write_report_md(os.path.join(out, "report.md"), rows, files, meta)
    with open(json_path) as fh:
        return json.load(fh)
