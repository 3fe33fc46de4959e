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
from helpers import leaves_equal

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
    if "system" in doc:  # the parachute is a config: its variables by config key
        names = {d.VARIABLES[n].key: n for n in problem.variables}
        assert set(names) == set(doc["design"])
        for key, n in names.items():
            assert problem.bounds(n) == tuple(doc["design"][key])
        assert problem.chain == "physical"
        return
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


# ---------------------------------------------------------------------------
# Any two physical config keys as the design's variables
# ---------------------------------------------------------------------------

CARGO = os.path.join(EXAMPLES, "cargo.toml")


def _config_spec(tmp_path, design: str, extra: str = "", name="v.toml"):
    path = tmp_path / name
    path.write_text(f'name = "v"\nsystem = "{CARGO}"\n{extra}[design]\n{design}')
    return str(path)


def _edited_cargo(tmp_path, **changes) -> str:
    """cargo.toml with `changes` ({"payload.mass": 1200.0}) written in."""
    with open(CARGO, "rb") as f:
        data = tomllib.load(f)
    for key, value in changes.items():
        table, k = key.split(".")
        data[table][k] = value
        if key == "atmosphere.density":
            data[table].pop("altitude", None)
    lines = [f'name = "{data["name"]}"']
    for table, values in data.items():
        if isinstance(values, dict):
            lines.append(f"[{table}]")
            lines += [f"{k} = {v!r}" for k, v in values.items()]
    path = tmp_path / "edited.toml"
    path.write_text("\n".join(lines).replace("'", '"') + "\n")
    return str(path)


def test_spec_varying_payload_mass_and_altitude_gives_load_configs_system(tmp_path):
    import parajax as pj

    base = pj.load_config(CARGO)
    spec = _config_spec(
        tmp_path, '"payload.mass" = [800.0, 1500.0]\n"atmosphere.altitude" = [0.0, 5000.0]\n'
    )
    problem, _, _ = d.load_spec(spec)
    assert problem.variables == ("payload_mass", "altitude")
    assert problem.x_bounds == (800.0, 1500.0) and problem.y_bounds == (0.0, 5000.0)
    # the keys not varied stay at the config's: L, porosity, canopy, C_T0
    assert problem.L_bounds == (10.0, 10.0) and problem.porosity_bounds == (0.1, 0.1)
    # at the config's own values: load_config's System, bit for bit
    assert leaves_equal(problem.system(1000.0, 1000.0), base)
    # elsewhere: the config with those values, to rounding (the density is the
    # standard atmosphere's, traced)
    other = pj.load_config(_edited_cargo(tmp_path, **{"payload.mass": 1200.0}))
    ev = problem.evaluate(1200.0, 3000.0)
    from parajax._config import standard_atmosphere_density

    assert float(ev.density) == pytest.approx(standard_atmosphere_density(3000.0), rel=1e-14)
    at_alt = pj.load_config(
        _edited_cargo(
            tmp_path,
            **{"payload.mass": 1200.0, "atmosphere.density": standard_atmosphere_density(3000.0)},
        )
    )
    for f in ("k", "i", "r_c", "r_ch", "C_T0"):
        assert float(getattr(ev.system, f)) == pytest.approx(float(getattr(at_alt, f)), rel=1e-13)
    assert float(problem.system(1200.0, 1000.0).k) == float(other.k)
    # payload mass and lines.length: the config's System at its own values
    spec = _config_spec(tmp_path, 'lines.length = [5.0, 40.0]\n"payload.mass" = [800.0, 1500.0]\n')
    problem, _, _ = d.load_spec(spec)
    assert problem.variables == ("line_length", "payload_mass")
    assert leaves_equal(problem.system(10.0, 1000.0), base)


def _fd_check(problem, objective, points, rel=1e-5):
    import jax

    f = jax.jit(lambda x, y: objective.score(problem.evaluate(x, y)))
    grad = jax.jit(jax.grad(f, argnums=(0, 1)))
    for x, y in points:
        g = np.array(grad(x, y))
        hx = rel * max(abs(x), 1.0)
        hy = rel * max(abs(y), 1.0)
        fd = np.array(
            [
                (f(x + hx, y) - f(x - hx, y)) / (2 * hx),
                (f(x, y + hy) - f(x, y - hy)) / (2 * hy),
            ]
        )
        assert np.all(np.isfinite(g)) and np.all(g != 0.0)
        np.testing.assert_allclose(g, fd, rtol=1e-6)


def test_payload_mass_and_line_length_optimise_with_exact_gradients(tmp_path, capsys):
    spec = _config_spec(
        tmp_path,
        '"payload.mass" = [800.0, 1500.0]\nlines.length = [5.0, 40.0]\n',
        extra="[lines]\nmass_per_length = 2.0\n",
    )
    with open(spec, "a") as f:
        f.write("[constraints]\nV0_max = 9.0\n[optimizer]\nstarts = 4\n")
    problem, objective, options = d.load_spec(spec)
    # payload mass changes V0, the mass ratio and the Froude number
    a, b = problem.evaluate(10.0, 900.0), problem.evaluate(10.0, 1400.0)
    assert float(b.V0) > float(a.V0) and float(b.mass_ratio) < float(a.mass_ratio)
    assert float(b.froude) > float(a.froude)
    _fd_check(problem, objective, [(8.0, 900.0), (20.0, 1200.0), (35.0, 1400.0)])
    res = d.optimize(problem, objective, **options)
    grid = d.grid_search(problem, objective, 41)
    assert res.feasible and grid.feasible
    assert res.V0 <= 9.0 + 1e-6
    assert res.objective >= grid.best_objective - 1e-9
    m_p = res.variables["payload_mass"]
    assert m_p["unit"] == "kg" and m_p["key"] == "payload.mass"
    assert 800.0 <= m_p["value"] <= 1500.0
    assert res.variables["line_length"]["value"] == res.L
    assert res.constraints["payload_mass"]["text"] == "800 <= payload_mass <= 1500 kg"
    # the CLI: units in the JSON, the --grid output and the text
    assert cli_main(["design", spec, "--json", "--grid", "5"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["units"] == {"line_length": "m", "payload_mass": "kg"}
    assert out["variables"]["payload_mass"]["unit"] == "kg"
    assert out["grid"]["variables"]["payload_mass"]["unit"] == "kg"
    assert out["grid"]["variables"]["line_length"]["spacing"] == pytest.approx(35.0 / 4)
    assert cli_main(["design", spec, "--grid", "5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(ln.strip().startswith("payload_mass (kg)") for ln in lines)
    row = next(ln for ln in lines if ln.strip().startswith("porosity (fraction)"))
    assert row.rstrip().endswith("fixed")


def test_altitude_varies_the_density_of_the_standard_atmosphere(tmp_path):
    import matplotlib.pyplot as plt

    from parajax._config import standard_atmosphere_density

    spec = _config_spec(
        tmp_path, 'lines.length = [5.0, 40.0]\n"atmosphere.altitude" = [-500.0, 8000.0]\n'
    )
    with open(spec, "a") as f:
        f.write("[optimizer]\nsteps = 300\nstarts = 3\n")
    problem, objective, options = d.load_spec(spec)
    assert problem.variables == ("line_length", "altitude")
    for z in (-500.0, 1000.0, 4321.0, 8000.0):
        rho = float(problem.evaluate(10.0, z).density)
        assert rho == pytest.approx(standard_atmosphere_density(z), rel=1e-14)
    assert float(problem.evaluate(10.0, 1000.0).density) == standard_atmosphere_density(1000.0)
    # thinner air: a faster descent
    assert float(problem.evaluate(10.0, 8000.0).V0) > float(problem.evaluate(10.0, 0.0).V0)
    _fd_check(problem, objective, [(8.0, 500.0), (20.0, 3000.0), (30.0, 7000.0)])
    res = d.optimize(problem, objective, **options)
    assert res.feasible and res.variables["altitude"]["unit"] == "m"
    assert res.warnings and all(" m " in w or " m:" in w for w in res.warnings)
    # the figure's axes name the variables with their units
    ax = d.plot_contour(problem, objective, res, n=11)
    assert ax.get_xlabel() == "line length $L$ (m)" and ax.get_ylabel() == "altitude $z$ (m)"
    plt.close(ax.figure)
    spec = _config_spec(
        tmp_path, '"payload.mass" = [800.0, 1500.0]\n"atmosphere.density" = [0.6, 1.3]\n', name="r"
    )
    problem, objective, _ = d.load_spec(spec)
    ax = d.plot_contour(problem, objective, n=5)
    assert ax.get_xlabel() == "payload mass $m_p$ (kg)" and "(kg/m$^3$)" in ax.get_ylabel()
    plt.close(ax.figure)


# (the [design] lines, the line the error names (0-based within [design]),
# the message after "key ")
BAD_VARIABLES = [
    (
        '"payload.mass" = [-5.0, 1500.0]\nlines.length = [5.0, 40.0]\n',
        0,
        "'design.payload.mass': lower bound must be > 0 kg, got -5",
    ),
    (
        "lines.length = [5.0, 40.0]\npayload.mass = [1500.0, 800.0]\n",
        1,
        "'design.payload.mass': lower bound 1500 kg exceeds upper bound 800 kg",
    ),
    (
        'lines.length = [5.0, 40.0]\n"atmosphere.altitude" = [0.0, 30000.0]\n',
        1,
        "'design.atmosphere.altitude': upper bound must be in [-1000, 20000] m, got 30000",
    ),
    (
        '"canopy.mass" = [-1.0, 30.0]\n"canopy.porosity" = [0.0, 0.2]\n',
        0,
        "'design.canopy.mass': lower bound must be >= 0 kg, got -1",
    ),
    (
        '"payload.mass" = [800.0, 1500.0]\n"canopy.porosity" = [0.0, 1.0]\n',
        1,
        "'design.canopy.porosity': upper bound must be in [0, 1), got 1",
    ),
    (
        '"payload.mass" = [800.0, "heavy"]\nlines.length = [5.0, 40.0]\n',
        0,
        "'design.payload.mass': expected a number, got 'heavy'",
    ),
    (
        'lines.length = [5.0, 40.0]\n"payload.mass" = [800.0, 1500.0]\n'
        '"canopy.diameter" = [15.0, 25.0]\n',
        2,
        "'design.canopy.diameter': a design varies two variables; [design] gives "
        "line_length and payload_mass already",
    ),
    (
        'lines.length = [5.0, 40.0]\n"payload.mas" = [800.0, 1500.0]\n',
        1,
        "'design.payload.mas': unknown key; did you mean 'payload.mass'?",
    ),
    (
        "lines.length = [5.0, 40.0]\natmosphere.g = [9.0, 10.0]\n",
        1,
        "'design.atmosphere.g': a design varies lines.length, payload.mass, canopy.mass, "
        "canopy.diameter, atmosphere.altitude, atmosphere.density, canopy.porosity (and D0/L "
        "as slenderness); the config's other keys are fixed (a sweep varies any of them: "
        "docs/sweeps.md)",
    ),
    (
        '"atmosphere.altitude" = [0.0, 1000.0]\n"atmosphere.density" = [1.0, 1.2]\n',
        None,
        "None: Problem: vary altitude or density, not both (the altitude sets the density)",
    ),
]


@pytest.mark.parametrize(
    "design, line, message", BAD_VARIABLES, ids=[m[:40] for *_, m in BAD_VARIABLES]
)
def test_bad_variable_bounds_are_one_line_errors_at_the_key(
    tmp_path, capsys, design, line, message
):
    spec = _config_spec(tmp_path, design)
    head = open(spec).read().splitlines().index("[design]") + 1  # 0-based line of [design]
    with pytest.raises(DesignSpecError) as info:
        d.load_spec(spec)
    text = str(info.value)
    if line is None:  # an error of the whole box: the line of [design]
        assert text == f"{spec}:{head}: {message.removeprefix('None: ')}"
    else:
        assert text == f"{spec}:{head + 1 + line}: key {message}"
    assert "\n" not in text
    assert cli_main(["design", spec]) == 2
    assert capsys.readouterr().err.strip() == f"parajax design: error: {text}"


def test_problem_vary_checks_its_variables():
    fixed = dict(payload_mass=50.0, canopy_mass=2.5, diameter=5.0, porosity=0.1)
    p = d.Problem(**fixed, vary={"payload_mass": (40.0, 80.0), "line_length": (2.0, 25.0)})
    assert p.variables == ("line_length", "payload_mass") and p.porosity_bounds == (0.1, 0.1)
    # the default problem is the (line_length, porosity) box
    q = d.Problem(payload_mass=50.0, canopy_mass=2.5, diameter=5.0, line_length=(2.0, 25.0))
    assert q.variables == ("line_length", "porosity") and q.y_bounds == (0.0, 0.4)
    with pytest.raises(ValueError, match="unknown variable 'payload'; did you mean 'payload_mass'"):
        d.Problem(**fixed, vary={"payload": (1.0, 2.0), "line_length": (2.0, 25.0)})
    with pytest.raises(ValueError, match="vary slenderness or diameter, not both"):
        d.Problem(**fixed, vary={"slenderness": (0.2, 2.0), "diameter": (4.0, 6.0)})
    with pytest.raises(ValueError, match="give line_length"):
        d.Problem(**fixed, vary={"payload_mass": (40.0, 80.0), "diameter": (4.0, 6.0)})
    with pytest.raises(ValueError, match=r"payload_mass lower bound must be in \(0, inf\] kg"):
        d.Problem(**fixed, vary={"payload_mass": (0.0, 80.0), "line_length": (2.0, 25.0)})


def test_a_diameter_the_config_derives_from_is_refused_unless_varied_too(tmp_path):
    """A config whose L comes from its hardware (lines.suspension in D0) or
    whose canopy mass comes from its type cannot keep them fixed while the
    design varies canopy.diameter: each is refused at the key's line."""
    hardware = tmp_path / "hw.toml"
    hardware.write_text(
        'name = "hw"\n[canopy]\ntype = "flat_circular"\ndiameter = 20.0\nporosity = 0.1\n'
        "[payload]\nmass = 1000.0\nheight = 1.2\n[lines]\nsuspension = 1.0\nriser = 1.5\n"
        "[atmosphere]\naltitude = 1000.0\n[descent]\nC_T0 = 0.75\n"
        "[aero]\nalpha0_deg = 20.0\nC_Na = 0.25\nC_Ta = -0.1\n",
        encoding="utf-8",
    )
    spec = tmp_path / "d.toml"
    spec.write_text(
        f'name = "d"\nsystem = "{hardware}"\n[design]\n"canopy.diameter" = [15.0, 25.0]\n',
        encoding="utf-8",
    )
    with pytest.raises(
        d.DesignSpecError,
        match=r"d.toml:4: key 'design.canopy.diameter': the config derives lines.length from "
        r"the diameter \(its hardware\)",
    ):
        d.load_spec(str(spec))
    # varying the line length too lifts the first refusal; the canopy mass
    # of its type is then the next
    spec.write_text(
        f'name = "d"\nsystem = "{hardware}"\n[design]\n"canopy.diameter" = [15.0, 25.0]\n'
        '"lines.length" = [10.0, 30.0]\n',
        encoding="utf-8",
    )
    with pytest.raises(d.DesignSpecError, match="derives canopy.mass from the diameter"):
        d.load_spec(str(spec))
