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


def steps() -> list[tuple[str, Callable]]:
    """The ordered reproduction steps (name, fn(out) -> (files, rows))."""
    return [
        ("Fig. 2 coefficient curves", _step_fig2),
        ("Figs. 6-9 large disturbances", _step_large),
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
            verdict = f"[{verdict}]({r['link']})"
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
