"""The verdicts of `parajax reproduce`: one meaning each, one grading function.

Every row of the reproduction report (docs/reproduction.md) carries exactly
one verdict from `VERDICTS`. The printed value is kept as the string the
paper prints, so that "agrees to the paper's printing precision" can be
checked: the precision is half a unit of the printed string's last digit.
"""

from __future__ import annotations

import math
from decimal import Decimal

__all__ = [
    "VERDICTS",
    "MEANINGS",
    "COMPARED",
    "LISTED",
    "half_unit",
    "rounds_to_printed",
    "grade",
    "report_row",
]

REPRODUCED = "reproduced"
CLOSE = "close"
MISPRINT = "misprint"
UNEXPLAINED = "unexplained"
MODEL_VS_EXPERIMENT = "model vs experiment"
FIGURE_READING = "reading of a figure"
INPUT = "input"
IDENTITY = "identity"

#: verdict -> its one meaning (rendered into every report and docs/reproduction.md)
MEANINGS = {
    REPRODUCED: "parajax's number rounds to the printed value (the paper's printing precision: "
    "half a unit of its last printed digit)",
    CLOSE: "within 1 % of the printed value but not to its printing precision; the note gives "
    "the likely reason",
    MISPRINT: "the printed value follows from a printed formula that is shown to be misprinted; "
    "the row links the erratum and shows what the printed formula gives",
    UNEXPLAINED: "a difference beyond 1 % that we could not explain; the note says what was tried",
    MODEL_VS_EXPERIMENT: "the paper's measured (flight) data against the model: a comparison of "
    "model and experiment, not a reproduction of a computation",
    FIGURE_READING: "a value read off a plotted curve of the paper; the note says how we read "
    "the same quantity from the simulation",
    INPUT: "a value the paper gives as data and parajax uses as given (listed, not counted)",
    IDENTITY: "a value that holds by construction in parajax (e.g. an anchor a fit passes "
    "through; listed, not counted)",
}
VERDICTS = tuple(MEANINGS)
#: verdicts of rows that compare a parajax result with the paper
COMPARED = (REPRODUCED, CLOSE, MISPRINT, UNEXPLAINED, MODEL_VS_EXPERIMENT, FIGURE_READING)
#: verdicts of rows that are listed for completeness, never counted as results
LISTED = (INPUT, IDENTITY)

#: the kind of printed number -> how it is graded
SOURCES = ("computed", "experiment", "figure", "input", "identity")


def half_unit(printed: str) -> float:
    """Half a unit of the last printed digit of `printed` ("0.0478" -> 5e-5,
    "35.2" -> 0.05, "40" -> 5: trailing zeros of an integer are not
    significant)."""
    text = printed.strip().lstrip("~≈").replace(",", "")
    d = Decimal(text)
    if "." in text or "e" in text.lower():
        exp = d.as_tuple().exponent
    else:
        digits = text.lstrip("+-")
        exp = len(digits) - len(digits.rstrip("0")) if digits.strip("0") else 0
    return 0.5 * 10.0**exp


def rounds_to_printed(value: float, printed: str) -> bool:
    """Whether `value` rounds to the printed string at its printed precision."""
    p = float(printed.strip().lstrip("~≈").replace(",", ""))
    # the 1e-12 relative slack only absorbs binary representation of the tie
    return math.isfinite(value) and abs(value - p) <= half_unit(printed) * (1 + 1e-12)


def grade(printed: str, value: float | None, *, source: str = "computed", otherwise=None) -> str:
    """The verdict of one printed number beside parajax's `value`.

    Arguments:
        printed: the value exactly as the paper prints it.
        value: parajax's number (None for inputs and identities).
        source: "computed" (a number the paper computed: reproduced, close or
            `otherwise`), "experiment" (measured data: model vs experiment),
            "figure" (read off a plotted curve: reading of a figure), "input"
            or "identity".
        otherwise: the verdict of a computed number more than 1 % away:
            "misprint" or "unexplained" (required then).
    """
    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
    if source == "input":
        return INPUT
    if source == "identity":
        return IDENTITY
    if source == "experiment":
        return MODEL_VS_EXPERIMENT
    if source == "figure":
        return FIGURE_READING
    if value is None or not math.isfinite(value):
        raise ValueError(f"a computed row needs a finite parajax value, got {value!r}")
    if rounds_to_printed(value, printed):
        return REPRODUCED
    p = float(printed.strip().lstrip("~≈").replace(",", ""))
    if abs(value - p) <= 0.01 * abs(p):
        return CLOSE
    if otherwise not in (MISPRINT, UNEXPLAINED):
        raise ValueError(
            f"{value:g} is more than 1 % from the printed {printed}: say why "
            f"(otherwise='misprint' or 'unexplained')"
        )
    return otherwise


def report_row(
    section: str,
    name: str,
    printed: str,
    value: float | None,
    unit: str,
    note: str,
    *,
    source: str = "computed",
    otherwise: str | None = None,
    link: str | None = None,
    printed_formula: float | None = None,
) -> dict:
    """One row of the reproduction report, graded by `grade`.

    Keys: section, name, paper (the printed string), paper_value (its
    float), parajax, unit, rel_diff, printed_formula (what the misprinted
    formula gives, where there is one), verdict, link, note. A misprint row
    must link its erratum and give `printed_formula`; close, unexplained,
    model-vs-experiment and figure-reading rows must have a note.
    """
    if not unit:
        raise ValueError(f"row {name!r}: unit is required ('1' for dimensionless)")
    verdict = grade(printed, value, source=source, otherwise=otherwise)
    if verdict == MISPRINT and (not link or printed_formula is None):
        raise ValueError(f"misprint row {name!r} needs a link and the printed formula's value")
    if verdict in (CLOSE, UNEXPLAINED, MODEL_VS_EXPERIMENT, FIGURE_READING) and not note:
        raise ValueError(f"{verdict} row {name!r} needs a note")
    p = float(printed.strip().lstrip("~≈").replace(",", ""))
    rel = None if value is None else abs(value - p) / abs(p) if p != 0 else None
    return {
        "section": section,
        "name": name,
        "paper": printed,
        "paper_value": p,
        "parajax": None if value is None else float(value),
        "unit": unit,
        "rel_diff": rel,
        "printed_formula": None if printed_formula is None else float(printed_formula),
        "verdict": verdict,
        "link": link,
        "note": note,
    }
