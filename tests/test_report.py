"""The reproduction report: one verdict per row, each with one meaning.

`parajax reproduce` runs once (module fixture); every row of report.json and
report.md is then checked against the definitions of `parajax._paper.verdict`,
with an independent rounding check (decimal arithmetic on the printed
string) and the errata pages the misprint rows link to.
"""

from __future__ import annotations

import json
import re
from decimal import ROUND_HALF_EVEN, ROUND_HALF_UP, Decimal
from pathlib import Path

import pytest

from parajax._paper import verdict as V

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from parajax._paper.reproduce import reproduce

    out = tmp_path_factory.mktemp("reproduce")
    data = reproduce(str(out), progress=False)
    return data, (out / "report.md").read_text(), json.loads((out / "report.json").read_text())


def _rounds_independently(value: float, printed: str) -> bool:
    """Does `value`, rounded to the printed string's last digit, give it?
    (Either tie rule: a tie is within the printing precision.)"""
    text = printed.replace(",", "")
    p = Decimal(text)
    if "." in text:
        q = Decimal(1).scaleb(p.as_tuple().exponent)
    else:
        zeros = len(text) - len(text.rstrip("0"))
        q = Decimal(1).scaleb(zeros)
    v = Decimal(repr(value))
    return any(
        (v / q).quantize(Decimal(1), rounding=r) * q == p for r in (ROUND_HALF_UP, ROUND_HALF_EVEN)
    )


def _slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def _section(page: Path, anchor: str) -> str:
    """The text under the heading whose anchor is `anchor` (to the next
    heading of the same or a higher level)."""
    lines = page.read_text().splitlines()
    for j, line in enumerate(lines):
        m = re.match(r"^(#+)\s+(.*)$", line)
        if m and _slug(m.group(2)) == anchor:
            level = len(m.group(1))
            body = []
            for nxt in lines[j + 1 :]:
                h = re.match(r"^(#+)\s", nxt)
                if h and len(h.group(1)) <= level:
                    break
                body.append(nxt)
            return "\n".join(body)
    raise AssertionError(f"{page.name} has no heading with anchor #{anchor}")


def test_printed_precision_and_grading():
    assert V.half_unit("0.0478") == pytest.approx(5e-5)
    assert V.half_unit("35.2") == pytest.approx(0.05)
    assert V.half_unit("40") == pytest.approx(5.0)
    assert V.half_unit("198") == pytest.approx(0.5)
    assert V.rounds_to_printed(0.35158, "0.352") and not V.rounds_to_printed(0.35295, "0.352")
    assert V.grade("0.352", 0.35158) == V.REPRODUCED
    assert V.grade("0.352", 0.35295) == V.CLOSE
    assert V.grade("0.0478", 0.0565, otherwise="unexplained") == V.UNEXPLAINED
    with pytest.raises(ValueError, match="more than 1 %"):
        V.grade("0.0478", 0.0565)
    assert V.grade("0.10", 0.129, source="experiment") == V.MODEL_VS_EXPERIMENT
    assert V.grade("32", 37.6, source="figure") == V.FIGURE_READING
    assert V.grade("0.8", None, source="input") == V.INPUT
    with pytest.raises(ValueError, match="link and the printed formula"):
        V.report_row("s", "n", "0.0352", 0.0466, "1", "x", otherwise="misprint")
    with pytest.raises(ValueError, match="unit is required"):
        V.report_row("s", "n", "0.352", 0.352, "", "x")
    with pytest.raises(ValueError, match="needs a note"):
        V.report_row("s", "n", "0.352", 0.3529, "1", "")


def test_only_defined_verdicts_and_the_summary_counts_them(report):
    data, md, js = report
    rows = js["rows"]
    assert rows and {r["verdict"] for r in rows} <= set(V.VERDICTS)
    counts = {v: sum(r["verdict"] == v for r in rows) for v in V.VERDICTS}
    assert js["counts"] == counts
    # the summary counts every verdict; inputs and identities are apart
    summary = js["summary"]
    assert summary in md
    compared = sum(counts[v] for v in V.COMPARED)
    assert f"Verdicts of the {compared} compared numbers" in summary
    for v in V.VERDICTS:
        assert f"{counts[v]} {v}" in summary
    head, listed = summary.split("Listed, not counted:")
    for v in V.LISTED:
        assert v not in head and f"{counts[v]} {v}" in listed
    # the verdict column of report.md holds only defined verdicts
    cells = []
    for line in md.splitlines():
        parts = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        if len(parts) == 8 and parts[0] not in ("quantity",) and not parts[0].startswith("---"):
            cells.append(re.sub(r"^\[(.*)\]\(.*\)$", r"\1", parts[6]))
    assert len(cells) == len(rows)
    assert set(cells) <= set(V.VERDICTS)
    # every meaning is written into the report
    for v, meaning in V.MEANINGS.items():
        assert f"| {v} | {meaning} |" in md


def test_rows_have_units_human_names_and_no_duplicates(report):
    rows = report[2]["rows"]
    names = [r["name"] for r in rows]
    assert len(set(names)) == len(names)
    for r in rows:
        assert r["unit"], r["name"]
        assert not re.search(r"_deg\b|gamma_dot|beta_deg|\bVc\b", r["name"]), r["name"]
        assert " " in r["name"]
    # a and b do not depend on C_Na: listed once
    assert sum("coefficient a of Eq. 35" in n for n in names) == 1
    # 14.3 % is the extended-skirt size of the SAND canopy, not a porosity
    skirt = [r for r in rows if r["paper"] == "14.3"]
    assert len(skirt) == 1 and "porosity" not in skirt[0]["name"]
    assert "extended skirt" in skirt[0]["name"] and skirt[0]["unit"] == "%"


def test_inputs_and_identities_are_never_reproduced(report):
    rows = report[2]["rows"]
    anchors = [r for r in rows if "apparent" in r["name"] and "porosity" in r["name"]]
    assert len(anchors) == 4 and all(r["verdict"] == V.IDENTITY for r in anchors)
    table1 = [r for r in rows if r["section"].startswith("SAND Table 1")]
    assert len(table1) == 12 and all(r["verdict"] == V.INPUT for r in table1)
    for r in rows:
        if r["verdict"] in V.LISTED:
            assert r["printed_formula"] is None


def test_reproduced_rows_round_to_the_printed_value(report):
    rows = report[2]["rows"]
    reproduced = [r for r in rows if r["verdict"] == V.REPRODUCED]
    assert len(reproduced) >= 5
    for r in reproduced:
        assert _rounds_independently(r["parajax"], r["paper"]), r["name"]
    # and no row that rounds to its printed value is called anything weaker
    for r in rows:
        if r["verdict"] in (V.CLOSE, V.MISPRINT, V.UNEXPLAINED):
            assert not _rounds_independently(r["parajax"], r["paper"]), r["name"]
    for r in rows:
        if r["verdict"] == V.CLOSE:
            assert r["rel_diff"] <= 0.01 and "Likely reason" in r["note"], r["name"]
        if r["verdict"] == V.UNEXPLAINED:
            assert r["rel_diff"] > 0.01 and "Tried" in r["note"], r["name"]


def test_misprint_rows_link_an_erratum_that_shows_the_printed_formula(report):
    rows = report[2]["rows"]
    misprints = [r for r in rows if r["verdict"] == V.MISPRINT]
    assert misprints
    for r in misprints:
        page, _, anchor = r["link"].partition("#")
        assert anchor, r["name"]
        text = _section(ROOT / page, anchor)
        value = r["printed_formula"]
        assert any(f"{value:.{n}g}" in text for n in (3, 4)), (r["name"], value)
        # the printed formula explains the printed value better than parajax does
        assert abs(value - r["paper_value"]) < abs(r["parajax"] - r["paper_value"])
    # every link of the report resolves, anchors included
    for r in rows:
        if r["link"]:
            page, _, anchor = r["link"].partition("#")
            assert (ROOT / page).exists(), r["link"]
            if anchor:
                _section(ROOT / page, anchor)


def test_table2_rows_show_the_printed_coefficients_and_the_C_Ta_assumption(report):
    rows = [r for r in report[2]["rows"] if r["section"] == "SAND Table 2 (coning)"]
    computed = [r for r in rows if r["verdict"] != V.MODEL_VS_EXPERIMENT]
    assert len(computed) == 9
    for r in computed:
        assert r["printed_formula"] is not None, r["name"]
    for r in rows:
        assert "C_Tα = −0.1 is parajax's assumption" in r["note"], r["name"]
    flight = [r for r in rows if "flight" in r["name"]]
    assert len(flight) == 6 and all(r["verdict"] == V.MODEL_VS_EXPERIMENT for r in flight)


def test_committed_reproduction_page_is_the_report(report):
    """docs/reproduction.md is the generated report (regenerate it with
    `python -m parajax._paper.reproduce --docs`)."""
    rows = report[2]["rows"]
    page = (ROOT / "docs" / "reproduction.md").read_text()
    assert report[2]["summary"] in page
    for r in rows:
        line = next(ln for ln in page.splitlines() if ln.startswith(f"| {r['name']} |"))
        assert f"| {r['verdict']} |" in line or f"[{r['verdict']}](" in line, r["name"]


def test_the_library_never_imports_the_paper_package():
    """The reproduction depends on the library, never the reverse: no module
    outside parajax/_paper and the command line imports parajax._paper, at the
    top or inside a function."""
    import ast

    pkg = ROOT / "parajax"
    offenders = []
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg)
        if rel.parts[0] == "_paper" or rel.parts[0].startswith("_cli"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""] + [a.name for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            if any(n == "_paper" or "._paper" in n or n.startswith("_paper") for n in names):
                offenders.append(f"{rel}:{node.lineno}")
    assert not offenders, offenders
