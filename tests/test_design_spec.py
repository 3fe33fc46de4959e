"""parajax.design.load_spec: the example specs load through the library, and a
bad spec raises `DesignSpecError` with the one line the CLI prints."""

from __future__ import annotations

import glob
import math
import os
import re

import numpy as np
import pytest
import tomllib

from parajax import design as d
from parajax._cli import main as cli_main
from parajax.design._spec import DesignSpecError

EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "parajax", "examples")
SPECS = sorted(glob.glob(os.path.join(EXAMPLES, "design_*.toml")))


def test_every_example_spec_is_found():
    names = {os.path.basename(p) for p in SPECS}
    assert {"design_margin.toml", "design_coning.toml", "design_threshold.toml"} <= names


@pytest.mark.parametrize("path", SPECS, ids=os.path.basename)
def test_example_spec_loads(path):
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    problem, objective, options = d.load_spec(path)
    assert isinstance(problem, d.Problem) and isinstance(objective, d.Weighted)
    # the numbers of the file reach the problem
    assert float(problem.payload_mass) == doc["payload"]["mass"]
    assert float(problem.canopy_mass) == doc["canopy"]["mass"]
    assert float(problem.diameter) == doc["canopy"]["diameter"]
    assert float(problem.line_mass_per_length) == doc.get("lines", {}).get("mass_per_length", 0.0)
    design = doc["design"]
    variable = "line_length" if "line_length" in design else "slenderness"
    assert problem.variable == variable
    assert problem.x_bounds == tuple(design[variable])
    assert problem.porosity_bounds == tuple(design.get("porosity", (0.0, 0.4)))
    cons = doc.get("constraints", {})
    assert problem.constraint_names == tuple(k for k in ("V0_min", "V0_max") if k in cons)
    assert problem.V0_bounds == (cons.get("V0_min", 0.0), cons.get("V0_max", math.inf))
    aero = doc.get("aero", {})
    if "porosity_table" in aero:
        tab = aero["porosity_table"]
        assert isinstance(problem.aero, d.PorosityTable)
        np.testing.assert_allclose(problem.aero.porosity, tab["porosity"], rtol=0, atol=0)
        np.testing.assert_allclose(problem.aero.alpha0_table, np.radians(tab["alpha0_deg"]))
    else:
        assert isinstance(problem.aero, d.FixedCoefficients)
        assert float(problem.aero.C_T0) == aero.get("C_T0", 0.7)
        assert float(problem.aero.aero.alpha0) == pytest.approx(
            math.radians(aero.get("alpha0_deg", 25.0)), rel=1e-15
        )
    # one term per [objective] entry, in order, with its weight
    spec_obj = doc.get("objective", {"margin": 1.0})
    assert [t.name for t in objective.terms] == list(spec_obj)
    weights = [w["weight"] if isinstance(w, dict) else w for w in spec_obj.values()]
    np.testing.assert_array_equal(np.asarray(objective.weights), weights)
    # the [optimizer] integers and floats become keyword arguments of optimize
    opt = doc.get("optimizer", {})
    for key in ("steps", "starts", "seed", "outer", "learning_rate", "penalty"):
        assert options.get(key) == opt.get(key)
    assert ("optimizer" in options) == (opt.get("name", "adam") != "adam")


def test_load_spec_accepts_a_path_object(tmp_path):
    import pathlib

    problem, _, _ = d.load_spec(pathlib.Path(EXAMPLES) / "design_margin.toml")
    assert problem.L_bounds == (2.0, 25.0)


MARGIN = open(os.path.join(EXAMPLES, "design_margin.toml")).read()

# (edit of design_margin.toml, the text of the line the error names, the
# message after "PATH:LINE: "): a wrong value, a wrong type, an unknown key
# (with the nearest valid name), a missing key (the line of its table) ...
BAD = [
    (
        ("line_length = [2.0, 25.0]", "line_lenght = [2.0, 25.0]"),
        "line_lenght",
        "key 'design.line_lenght': unknown key; did you mean 'line_length'?",
    ),
    (
        ("steps = 1000", "stepz = 1000"),
        "stepz",
        "key 'optimizer.stepz': unknown key; did you mean 'steps'?",
    ),
    (
        ("seed = 0", "zzz = 0"),
        "zzz",
        "key 'optimizer.zzz': unknown key; allowed: learning_rate, name, outer, penalty, seed, "
        "starts, steps",
    ),
    (
        ('name = "50 kg', 'nme = "50 kg'),
        "nme",
        "key 'nme': unknown key; did you mean 'name'?",
    ),
    (
        ("[constraints]", "[constraint]"),
        "[constraint]",
        "key 'constraint': unknown table; did you mean 'constraints'?",
    ),
    (("mass = 50.0", "mass = -1.0"), "mass = -1.0", "key 'payload.mass': must be > 0, got -1"),
    (
        ("mass = 50.0", 'mass = "heavy"'),
        'mass = "heavy"',
        "key 'payload.mass': expected a number, got 'heavy'",
    ),
    (
        ("mass = 50.0", "mass = true"),
        "mass = true",
        "key 'payload.mass': expected a number, got true",
    ),
    (
        ("mass = 50.0             # kg", "# no mass"),
        "[payload]",
        "key 'payload.mass': missing required key",
    ),
    (
        ("C_Ta       = [-0.10, -0.15, -0.20, -0.25, -0.30]", ""),
        "[aero.porosity_table]",
        "key 'aero.porosity_table.C_Ta': missing required key",
    ),
    (
        ("line_length = [2.0, 25.0]", "line_length = [2.0]"),
        "line_length",
        "key 'design.line_length': expected [min, max], got [2.0]",
    ),
    (
        ("steps = 1000", "steps = 0"),
        "steps = 0",
        "key 'optimizer.steps': expected an integer in [1, 100000], got 0",
    ),
    (
        ('name = "adam"', 'name = "lbfgs"'),
        'name = "lbfgs"',
        "key 'optimizer.name': must be one of adam, sgd, adabelief, got 'lbfgs'",
    ),
    (
        ("margin = 1.0", "marjin = 1.0"),
        "marjin",
        "key 'objective.marjin': unknown objective; did you mean 'margin'?",
    ),
    (
        ("margin = 1.0", "pitch_threshold = { t1 = [1] }"),
        "pitch_threshold",
        "key 'objective.pitch_threshold.t1': must be a number, got [1]",
    ),
    (
        (
            "porosity   = [0.0,   0.1,   0.2,   0.3,   0.4]",
            "porosity   = [0.0, 0.2, 0.1, 0.3, 0.4]",
        ),
        "[aero.porosity_table]",
        "PorosityTable: porosity must be strictly increasing; "
        "row 2 (0.1) does not exceed row 1 (0.2)",
    ),
    (
        ("V0_max = 8.0", "V0_max = 8.0\nV0_min = 9.0"),
        "V0_min",
        "key 'constraints.V0_min': must not exceed V0_max = 8 m/s, got 9",
    ),
    (
        ("[payload]\nmass = 50.0             # kg", ""),
        None,
        "key 'payload': missing table [payload]",
    ),
]


def _line_of(text, anchor):
    """1-based number of the first line of `text` that starts with `anchor`."""
    if anchor is None:  # a missing top-level table: the document's first line
        return 1
    return next(n for n, s in enumerate(text.splitlines(), 1) if s.startswith(anchor))


@pytest.mark.parametrize("edit, anchor, message", BAD, ids=[m[:40] for _, _, m in BAD])
def test_bad_spec_raises_the_line_the_cli_prints(tmp_path, capsys, edit, anchor, message):
    old, new = edit
    assert old in MARGIN
    path = tmp_path / "bad.toml"
    text = MARGIN.replace(old, new)
    path.write_text(text)
    with pytest.raises(DesignSpecError) as info:
        d.load_spec(str(path))
    text_err = str(info.value)
    assert isinstance(info.value, ValueError)
    assert text_err == f"{path}:{_line_of(text, anchor)}: {message}"
    assert "\n" not in text_err
    # the CLI prints exactly that line, exit code 2, before any optimisation
    assert cli_main(["design", str(path), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.splitlines() == [f"parajax design: error: {text_err}"]


def test_unreadable_spec_raises_the_library_error(tmp_path, capsys):
    missing = tmp_path / "missing.toml"
    with pytest.raises(DesignSpecError, match=re.escape(f"{missing}: cannot read design spec")):
        d.load_spec(missing)
    syntax = tmp_path / "syntax.toml"
    syntax.write_text("[canopy\nmass = 1\n")
    with pytest.raises(DesignSpecError, match=re.escape(f"{syntax}:1: TOML syntax error")) as info:
        d.load_spec(syntax)
    assert cli_main(["design", str(syntax)]) == 2
    assert capsys.readouterr().err.strip() == f"parajax design: error: {info.value}"
    # a bad value: the key being defined and its line, in TOML's own words
    syntax.write_text("[canopy]\nmass = 1\ndiameter = = 5\n")
    with pytest.raises(DesignSpecError) as info:
        d.load_spec(syntax)
    assert str(info.value) == (
        f"{syntax}:3: key 'canopy.diameter': TOML syntax error: invalid value (column 12)"
    )
