"""Sweep and design specs that describe their parachute with a config file
(``system = "cargo.toml"``) or its tables inline (``[system.canopy]``, ...):
the same System as `load_config`, bit for bit; axes in the config's units;
errors that name the file, the key and the line."""

from __future__ import annotations

import math
import os
import re
import shutil

import jax
import numpy as np
import pytest
import tomllib
from helpers import leaves_equal

import parajax as pj
from parajax import design
from parajax._config import standard_atmosphere_density
from parajax._sweep import SweepSpecError, build_case_inputs, chunk_params, load_spec, sweep
from parajax.design import DesignSpecError

EXAMPLES = os.path.join(os.path.dirname(pj.__file__), "examples")
CARGO = os.path.join(EXAMPLES, "cargo.toml")


def member(system, j, n=None):
    """Case `j` of a batched System of `n` cases (a leaf the same in every case
    is kept once, unbatched: a scalar, or a table whose length is not `n`)."""
    return jax.tree.map(lambda x: x[j] if np.ndim(x) and n in (None, np.shape(x)[0]) else x, system)


def inline_tables(path=CARGO) -> str:
    """The config's tables as ``[system.TABLE]`` tables of a spec."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    out = ["[system]"] + [f"{k} = {v!r}" for k, v in data.items() if not isinstance(v, dict)]
    for table, values in data.items():
        if not isinstance(values, dict):
            continue
        out.append(f"[system.{table}]")
        out += [f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}" for k, v in values.items()]
    return "\n".join(out).replace("'", '"') + "\n"


def sweep_text(system_lines: str, axes: str = "") -> str:
    return f'name = "s"\n{system_lines}\n[run]\nt1 = 20.0\n{axes}'


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def edited_cargo(tmp_path, **changes) -> str:
    """A copy of cargo.toml with `changes` ({"lines.length": 20.0}) written in."""
    text = open(CARGO).read()
    for key, value in changes.items():
        table, name = key.split(".")
        head = text.index(f"[{table}]")
        m = re.compile(rf"^{name} = [^#\n]*", re.M).search(text, head)
        text = text[: m.start()] + f"{name} = {value!r} " + text[m.end() :]
    return write(tmp_path, "edited.toml", text)


# -- one description: the System of load_config, bit for bit --------------------------


def test_sweep_spec_referencing_the_config_gives_load_configs_system(tmp_path):
    base = pj.load_config(CARGO)
    spec = load_spec({"system": CARGO, "grid": {"lines.length": {"values": [10.0, 20.0, 4.5]}}})
    assert leaves_equal(spec.config.base, base)
    system, y0 = build_case_inputs(spec, chunk_params(spec, 0)[0])
    assert y0.shape == (3, 12)
    assert leaves_equal(member(system, 0), base)  # the config's own L
    for j, L in ((1, 20.0), (2, 4.5)):  # another L: the config with that L, loaded
        assert leaves_equal(
            member(system, j), pj.load_config(edited_cargo(tmp_path, **{"lines.length": L}))
        )
    # no system axis: the config's System itself, unbatched
    spec = load_spec({"system": CARGO, "grid": {"pitch_deg": {"values": [0.0, 10.0]}}})
    assert leaves_equal(build_case_inputs(spec, chunk_params(spec, 0)[0])[0], base)


def test_inline_tables_are_the_referenced_file(tmp_path):
    axes = (
        "[grid.lines.length]\nvalues = [8.0, 12.0]\n[grid.canopy.porosity]\nvalues = [0.0, 0.2]\n"
    )
    ref = load_spec(write(tmp_path, "ref.toml", sweep_text(f'system = "{CARGO}"', axes)))
    inline = load_spec(write(tmp_path, "in.toml", sweep_text(inline_tables(), axes)))
    # the quoted form of an axis is the same axis
    quoted = axes.replace("grid.lines.length", 'grid."lines.length"')
    again = load_spec(write(tmp_path, "q.toml", sweep_text(inline_tables(), quoted)))
    assert ref.to_json() == inline.to_json() == again.to_json()
    assert ref.inputs == ["lines.length", "canopy.porosity"]
    a = build_case_inputs(ref, chunk_params(ref, 0)[0])[0]
    b = build_case_inputs(inline, chunk_params(inline, 0)[0])[0]
    assert leaves_equal(a, b)
    # porosity 0.2 at L = 12 m: load_config of that config
    edited = edited_cargo(tmp_path, **{"lines.length": 12.0, "canopy.porosity": 0.2})
    assert leaves_equal(member(a, 3), pj.load_config(edited))


def test_design_spec_referencing_the_config_gives_load_configs_system(tmp_path):
    base = pj.load_config(CARGO)
    problem, _, _ = design.load_spec(os.path.join(EXAMPLES, "cargo_design.toml"))
    assert problem.chain == "physical" and problem.x_bounds == (5.0, 40.0)
    # the example has line mass: at the config's point it is the config with
    # the lines' mass added to the canopy's
    ev = problem.evaluate(10.0, 0.1)
    heavier = edited_cargo(tmp_path, **{"canopy.mass": 8.0 + 2.0 * 10.0})
    assert leaves_equal(ev.system, pj.load_config(heavier))
    # without line mass, the config itself; inline tables the same
    body = "[design]\nline_length = [5.0, 30.0]\nporosity = [0.0, 0.3]\n"
    for head in (f'system = "{CARGO}"\n', inline_tables()):
        problem, objective, _ = design.load_spec(write(tmp_path, "d.toml", head + body))
        ev = problem.evaluate(10.0, 0.1)
        assert leaves_equal(ev.system, base)
        rho, area = standard_atmosphere_density(1000.0), math.pi * 20.0**2 / 4
        V0 = math.sqrt(1008.0 * 9.80665 / (0.5 * rho * 0.75 * area))
        assert float(ev.V0) == pytest.approx(V0, rel=1e-14)
        # another design point: the config with that L and porosity
        other = edited_cargo(tmp_path, **{"lines.length": 17.5, "canopy.porosity": 0.25})
        assert leaves_equal(problem.system(17.5, 0.25), pj.load_config(other))
    # the gradient flows through the physical chain
    g = jax.grad(lambda L: objective.score(problem.evaluate(L, 0.1)))(10.0)
    assert np.isfinite(float(g)) and float(g) != 0.0


# -- units and a real sweep ----------------------------------------------------------


def test_sweep_over_line_length_in_metres_labels_its_axes(tmp_path):
    spec = load_spec(os.path.join(EXAMPLES, "cargo_sweep.toml"))
    assert spec.units == {"lines.length": "m", "pitch_deg": "deg"}
    # the same axis, shrunk to run in a test: two lengths, a short horizon
    small = {
        "system": CARGO,
        "disturbance": {"pitch_deg": 10.0},
        "run": {"t1": 30.0, "n_late": 21},
        "grid": {"lines.length": {"values": [6.0, 25.0]}},
    }
    ds = sweep(small, tmp_path / "s.zarr", workers=1, progress=False)
    assert ds["lines.length"].attrs["units"] == "m"
    np.testing.assert_array_equal(ds["lines.length"].values, [6.0, 25.0])
    assert (ds.result.values == 0).all() and np.isfinite(ds.t_end.values).all()
    again = pj.open_sweep(tmp_path / "s.zarr")
    assert again["lines.length"].attrs["units"] == "m"
    # the dimensionless spec: "1" for a dimensionless number, "deg" for an angle
    spec = load_spec({"grid": {"k": {"values": [1.0]}, "C_Na": {"values": [0.3]}}})
    assert spec.units == {"k": "1", "C_Na": "1/rad"}


def test_every_config_key_has_a_unit():
    spec = load_spec({"system": CARGO})
    from parajax._config_data import unit_of

    units = {k: unit_of(k) for k in spec.config.numeric_keys()}
    assert units["lines.length"] == "m" and units["payload.mass"] == "kg"
    assert units["atmosphere.altitude"] == "m" and units["atmosphere.density"] == "kg/m^3"
    assert units["aero.alpha0_deg"] == "deg" and units["aero.C_Na"] == "1/rad"
    assert units["canopy.porosity"] == "1" and units["descent.C_T0"] == "1"
    assert units["descent.V0"] == "m/s"


def test_axis_replaces_the_alternative_key(tmp_path):
    """Sweeping the density replaces the config's altitude (and V0 its C_T0)."""
    spec = load_spec(
        {
            "system": CARGO,
            "grid": {"atmosphere.density": {"values": [1.0]}, "descent.V0": {"values": [8.0]}},
        }
    )
    system = build_case_inputs(spec, chunk_params(spec, 0)[0])[0]
    text = open(CARGO).read().replace("altitude = 1000.0", "density = 1.0")
    text = text.replace("C_T0 = 0.75", "V0 = 8.0")
    assert leaves_equal(member(system, 0), pj.load_config(write(tmp_path, "c.toml", text)))


# -- errors: the file, the key, the line ------------------------------------------------


def test_unknown_key_in_a_referenced_config_names_file_key_and_line(tmp_path):
    shutil.copy(os.path.join(EXAMPLES, "cargo.toml"), tmp_path / "cargo.toml")
    text = (tmp_path / "cargo.toml").read_text().replace("mass = 8.0", "masss = 8.0")
    (tmp_path / "cargo.toml").write_text(text)
    line = text.splitlines().index(next(x for x in text.splitlines() if x.startswith("masss"))) + 1
    cfg = str(tmp_path / "cargo.toml")
    want = f"{cfg}:{line}: key 'canopy.masss': unknown key; did you mean 'mass'?"
    with pytest.raises(pj.ConfigError, match=re.escape(want)):
        pj.load_config(cfg)
    spec = write(tmp_path, "s.toml", sweep_text('system = "cargo.toml"'))
    with pytest.raises(SweepSpecError, match=re.escape(want)):
        load_spec(spec)
    dspec = write(tmp_path, "d.toml", 'system = "cargo.toml"\n[design]\nline_length = [5.0, 9.0]\n')
    with pytest.raises(DesignSpecError, match=re.escape(want)):
        design.load_spec(dspec)


def test_unknown_key_in_inline_tables_names_the_spec_line(tmp_path):
    text = sweep_text(inline_tables().replace("mass = 8.0", "masss = 8.0"))
    line = text.splitlines().index("masss = 8.0") + 1
    path = write(tmp_path, "s.toml", text)
    with pytest.raises(
        SweepSpecError,
        match=re.escape(
            f"{path}:{line}: key 'system.canopy.masss': unknown key; did you mean 'mass'?"
        ),
    ):
        load_spec(path)
    bad = (
        inline_tables().replace("length = 10.0", "length = -1.0")
        + "[design]\nline_length = [5.0, 9.0]\n"
    )
    line = bad.splitlines().index("length = -1.0") + 1
    path = write(tmp_path, "d.toml", bad)
    with pytest.raises(
        DesignSpecError,
        match=re.escape(f"{path}:{line}: key 'system.lines.length': must be in (0, inf) m, got -1"),
    ):
        design.load_spec(path)


def test_missing_referenced_file_names_the_key_and_the_path(tmp_path):
    path = write(tmp_path, "s.toml", sweep_text('system = "nope.toml"'))
    looked = os.path.join(str(tmp_path), "nope.toml")
    with pytest.raises(
        SweepSpecError,
        match=re.escape(
            f"{path}:2: key 'system': config file 'nope.toml' does not exist "
            f"(looked for at {looked})"
        ),
    ):
        load_spec(path)
    path = write(
        tmp_path, "d.toml", 'name = "d"\nsystem = "nope.toml"\n[design]\nline_length = [5.0, 9.0]\n'
    )
    with pytest.raises(
        DesignSpecError, match=re.escape(f"{path}:2: key 'system': config file 'nope.toml'")
    ):
        design.load_spec(path)


@pytest.mark.parametrize(
    "grid, match",
    [
        (
            {"lines.length": {"values": [5.0, -1.0]}},
            re.escape("key 'grid.lines.length': must be in (0, inf) m, got -1"),
        ),
        (  # the first value too (tried with the other axes' first values)
            {"lines.length": {"values": [-3.0, 5.0]}},
            re.escape("key 'grid.lines.length': must be in (0, inf) m, got -3"),
        ),
        (
            {"lines.lenght": {"values": [5.0]}},
            "key 'grid.lines.lenght': not a numeric key of the config",
        ),
        ({"line_length": {"values": [5.0]}}, "did you mean 'lines.length'?"),
        (
            {"aero.alpha_max_deg": {"values": [80.0]}},
            "key 'grid.aero.alpha_max_deg': cannot be swept",
        ),
        (
            {"atmosphere.altitude": {"values": [0.0, 30000.0]}},
            r"must be in \[-1000, 20000\] m, got 30000",
        ),
    ],
)
def test_bad_axes_are_refused_naming_the_axis(grid, match):
    with pytest.raises(SweepSpecError, match=match):
        load_spec({"system": CARGO, "grid": grid})


def test_porosity_axis_refused_where_the_config_fixes_B(tmp_path):
    text = open(CARGO).read().replace("porosity = 0.10", "porosity = 0.10\nB_m = 0.3\nB_i = 0.1")
    cfg = write(tmp_path, "b.toml", text)
    with pytest.raises(
        SweepSpecError, match="grid.canopy.porosity': cannot be swept: the config gives canopy.B_m"
    ):
        load_spec({"system": cfg, "grid": {"canopy.porosity": {"values": [0.0, 0.2]}}})
    body = f'system = "{cfg}"\n[design]\nline_length = [5.0, 9.0]\n'
    with pytest.raises(DesignSpecError, match="derives B_m and B_i from the porosity"):
        design.load_spec(write(tmp_path, "d.toml", body))


def test_a_config_given_as_a_spec_says_what_it_is():
    with pytest.raises(
        SweepSpecError,
        match=r"cargo.toml:\d+: key 'canopy': a sweep spec has no such table: this is a table "
        "of a system config",
    ):
        load_spec(CARGO)


def test_design_with_a_config_refuses_its_own_parachute_tables(tmp_path):
    body = f'system = "{CARGO}"\n[canopy]\nmass = 3.0\n[design]\nline_length = [5.0, 9.0]\n'
    with pytest.raises(
        DesignSpecError, match=r"d.toml:2: key 'canopy': the parachute is the config"
    ):
        design.load_spec(write(tmp_path, "d.toml", body))
    body = f'system = "{CARGO}"\n[lines]\nlength = 3.0\n[design]\nline_length = [5.0, 9.0]\n'
    with pytest.raises(
        DesignSpecError,
        match=r"key 'lines.length': the design varies it: give its bounds as design.line_length",
    ):
        design.load_spec(write(tmp_path, "d.toml", body))


def test_design_spec_altitude_gives_the_standard_density(tmp_path):
    text = open(os.path.join(EXAMPLES, "design_margin.toml")).read()
    text = text.replace("density = 1.225         # kg/m^3", "altitude = 1000.0")
    problem, _, _ = design.load_spec(write(tmp_path, "a.toml", text))
    assert float(problem.density) == standard_atmosphere_density(1000.0)
    bad = text.replace("altitude = 1000.0", "altitude = 1000.0\ndensity = 1.0")
    with pytest.raises(DesignSpecError, match="give either altitude or density, not both"):
        design.load_spec(write(tmp_path, "b.toml", bad))
    assert math.isclose(float(problem.density), 1.1116, rel_tol=1e-4)


def test_a_config_given_as_a_design_spec_says_what_it_is():
    with pytest.raises(
        DesignSpecError,
        match=r"cargo.toml:1: key 'design': missing table \[design\]: this file is a system config",
    ):
        design.load_spec(CARGO)


def test_every_sweep_parameter_has_a_listed_unit():
    from parajax._sweep._spec import DISTURBANCE_KEYS, SYSTEM_KEYS
    from parajax._sweep._units import UNITS
    from parajax._sweep._wind import WIND_KEYS

    names = {*DISTURBANCE_KEYS, *WIND_KEYS, *(k for ks in SYSTEM_KEYS.values() for k in ks)}
    assert names <= set(UNITS)
    assert {UNITS[k] for k in ("diameter", "line_length", "lateral_deg", "q")} == {"m", "deg", "1"}


def test_a_table_aero_is_read_once_and_shared_by_the_cases():
    path = os.path.join(EXAMPLES, "cargo_table.toml")
    L0 = tomllib.load(open(path, "rb"))["lines"]["length"]
    spec = load_spec({"system": path, "grid": {"lines.length": {"values": [L0, 2 * L0]}}})
    # the canonical form names the table by its absolute path
    assert os.path.isabs(spec.data["system"]["aero"]["table"])
    system = build_case_inputs(spec, chunk_params(spec, 0)[0])[0]
    assert system.k.shape == (2,) and system.aero.alpha_table.ndim == 1
    assert leaves_equal(member(system, 0, 2), pj.load_config(path))


def test_design_of_a_config_that_gives_V0_holds_its_C_T0(tmp_path):
    """personnel.toml gives V0: the design holds the C_T0 it implies, so at the
    config's point the System and V0 are the config's."""
    path = os.path.join(EXAMPLES, "personnel.toml")
    body = f'system = "{path}"\n[design]\nline_length = [5.0, 12.0]\n'
    problem, _, _ = design.load_spec(write(tmp_path, "p.toml", body))
    ev = problem.evaluate(9.0, 0.1)
    assert leaves_equal(ev.system, pj.load_config(path))
    assert float(ev.V0) == pytest.approx(6.0, rel=1e-14)


def test_design_bounds_by_their_config_keys(tmp_path):
    body = f'system = "{CARGO}"\n[design]\nlines.length = [5.0, 30.0]\n'
    body += '"canopy.porosity" = [0.0, 0.2]\n'
    problem, _, _ = design.load_spec(write(tmp_path, "d.toml", body))
    assert problem.x_bounds == (5.0, 30.0) and problem.porosity_bounds == (0.0, 0.2)
    # a config key the design cannot vary is refused, with the list of those it can
    body = f'system = "{CARGO}"\n[design]\nline_length = [5.0, 30.0]\natmosphere.g = [9.0, 10.0]\n'
    with pytest.raises(
        DesignSpecError,
        match=r"d2.toml:4: key 'design.atmosphere.g': a design varies lines.length",
    ):
        design.load_spec(write(tmp_path, "d2.toml", body))
    body = f'system = "{CARGO}"\n[design]\nline_length = [5.0, 30.0]\nlines.length = [5.0, 9.0]\n'
    with pytest.raises(DesignSpecError, match=r"key 'design.lines.length': given twice"):
        design.load_spec(write(tmp_path, "d3.toml", body))


def test_line_length_axis_replaces_the_hardware_and_back(tmp_path):
    """A config that gives L from its hardware sweeps lines.length (the value
    replaces the hardware keys), and a config that gives lines.length sweeps
    the hardware (lines.suspension replaces lines.length)."""
    text = open(CARGO).read()
    hardware = text.replace(
        "length = 10.0       # L: canopy centroid to payload centroid, m",
        "suspension = 1.0\nriser = 1.5",
    ).replace("[canopy]", "[canopy]\ninflated_diameter = 14.0", 1)
    hw_path = write(tmp_path, "hw.toml", hardware)
    spec = load_spec({"system": hw_path, "grid": {"lines.length": {"values": [12.0]}}})
    system = build_case_inputs(spec, chunk_params(spec, 0)[0])[0]
    want = pj.load_config(edited_cargo(tmp_path, **{"lines.length": 12.0}))
    assert leaves_equal(member(system, 0), want)

    # the spec's value replaces lines.length; the rest of the hardware is the spec's
    spec = load_spec(
        {
            "system": CARGO,
            "grid": {
                "lines.suspension": {"values": [1.0]},
                "lines.riser": {"values": [1.5]},
                "canopy.inflated_diameter": {"values": [14.0]},
            },
        }
    )
    system = build_case_inputs(spec, chunk_params(spec, 0)[0])[0]
    want = pj.load_config(hw_path)
    assert leaves_equal(member(system, 0), want)
