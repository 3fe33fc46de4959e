"""Property tests: no input reaches the user as a traceback.

Hypothesis generates config files, design specs and argument lists for
`simulate`, `stability`, `coning`, `threshold`, `design` and `init`, most of
them hostile (wrong types, NaN and infinity, 400-digit integers, deep
nesting, unknown keys, devices and FIFOs as paths). The CLI runs in-process
(`parajax._cli.main`) with stdout and stderr captured. Each run must either
exit 0 with a valid result (one JSON object for --json) or exit 2 with
exactly one line on stderr; `design` may also exit 1 (infeasible, with its
JSON). Any other exception fails the test.

Examples are kept cheap: a valid `simulate` always runs to t* = 2, a valid
`design` takes 2 steps from 1 start, and every `threshold` example carries
at least one invalid argument, so no long solve runs (static shapes are
fixed, so each command compiles once).
"""

from __future__ import annotations

import json
import math
import os

import pytest
from helpers import run_cli
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from parajax import design as d

SETTINGS = dict(
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


# ---------------------------------------------------------------------------
# running the CLI and checking what the user sees
# ---------------------------------------------------------------------------


def _reject_constant(name):
    raise AssertionError(f"JSON output holds {name}")


def check_user_sees_no_traceback(argv, *, allow_infeasible=False):
    code, out, err = run_cli(argv)
    command = argv[0] if argv else ""
    event(f"{command} exit {code}")  # --hypothesis-show-statistics
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1, (argv, err)
        assert lines[0].startswith(f"parajax {command}: error: "), (argv, err)
        assert "Traceback" not in err
        return code
    ok = (0, 1) if allow_infeasible else (0,)
    assert code in ok, (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if "--json" in argv:
        lines = out.splitlines()
        assert len(lines) == 1, (argv, out)
        obj = json.loads(lines[0], parse_constant=_reject_constant)
        assert isinstance(obj, dict) and obj
    else:
        assert out.strip(), argv
    return code


# ---------------------------------------------------------------------------
# TOML values, hostile and not
# ---------------------------------------------------------------------------


def _float_text(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)


finite_floats = st.floats(-1e3, 1e3, allow_nan=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)
huge_ints = st.sampled_from(["9" * 400, "-" + "9" * 400, "7" * 5000, "1" + "0" * 309])
scalars = st.one_of(
    any_float.map(_float_text),
    st.integers(-(10**30), 10**30).map(str),
    huge_ints,
    st.booleans().map(lambda b: "true" if b else "false"),
    st.text(max_size=8).map(json.dumps),
    st.sampled_from(['"white-wolf"', '"adam"', "1979-05-27", "0x1F", "'lit'"]),
)


def _nest(depth: int) -> str:
    return "[" * depth + "1" + "]" * depth


toml_values = st.one_of(
    scalars,
    st.lists(scalars, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
    st.sampled_from([_nest(3), _nest(600), _nest(5000), "{ a = 1 }", "[[1, 2], [3]]"]),
)


def _render(tables: dict[str, dict[str, str]], garbage: str | None = None) -> str:
    parts = []
    for name, body in tables.items():
        if name:
            parts.append(f"[{name}]")
        parts.extend(f"{k} = {v}" for k, v in body.items())
    if garbage is not None:
        parts.append(garbage)
    return "\n".join(parts) + "\n"


def _mutations(schema_keys, extra_values=toml_values):
    """Edits of a valid document: set a key to a value, delete it, add an unknown key."""
    table_key = st.sampled_from(schema_keys)
    return st.lists(
        st.one_of(
            st.tuples(st.just("set"), table_key, extra_values),
            st.tuples(st.just("del"), table_key, st.just("")),
            st.tuples(
                st.just("add"),
                st.tuples(
                    st.sampled_from([t for t, _ in schema_keys] + ["bogus"]),
                    st.text("abcxyz_", min_size=1, max_size=5),
                ),
                toml_values,
            ),
        ),
        max_size=3,
    )


def _apply(base: dict[str, dict[str, str]], edits) -> dict[str, dict[str, str]]:
    doc = {t: dict(body) for t, body in base.items()}
    for op, (table, key), value in edits:
        body = doc.setdefault(table, {})
        if op == "del":
            body.pop(key, None)
        else:
            body[key] = value
    return doc


garbage_lines = st.one_of(
    st.none(),
    st.sampled_from(["[unclosed", "= 1", "k = ", "[[system]]", 'x = """', "a.b.c = 1", "\x00"]),
    st.text(max_size=12),
)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    os.mkfifo(d / "fifo")
    (d / "subdir").mkdir()
    (d / "good.toml").write_text(_render(CONFIG_BASE))
    return d


# ---------------------------------------------------------------------------
# config files (`--config`) through stability, coning and simulate
# ---------------------------------------------------------------------------

CONFIG_BASE = {
    "canopy": {"mass": "8.0", "diameter": "8.5", "porosity": "0.1"},
    "payload": {"mass": "100.0"},
    "lines": {"length": "9.0"},
    "atmosphere": {"altitude": "1000.0"},
    "descent": {"V0": "6.0"},
    "aero": {"alpha0_deg": "25.0", "C_Na": "0.552", "C_Ta": "-0.1"},
}
CONFIG_KEYS = [
    ("canopy", "mass"),
    ("canopy", "diameter"),
    ("canopy", "porosity"),
    ("canopy", "B_m"),
    ("payload", "mass"),
    ("lines", "length"),
    ("atmosphere", "altitude"),
    ("atmosphere", "density"),
    ("atmosphere", "g"),
    ("descent", "V0"),
    ("descent", "C_T0"),
    ("aero", "alpha0_deg"),
    ("aero", "C_Na"),
    ("aero", "C_Ta"),
    ("aero", "alpha_max_deg"),
    ("aero", "preset"),
    ("aero", "table"),
    ("system", "k"),
    ("", "name"),
]


@settings(max_examples=40, **SETTINGS)
@given(
    edits=_mutations(CONFIG_KEYS),
    garbage=garbage_lines,
    command=st.sampled_from(["stability", "stability", "coning", "simulate"]),
)
def test_config_files(workdir, edits, garbage, command):
    path = workdir / "config.toml"
    path.write_text(_render(_apply(CONFIG_BASE, edits), garbage), encoding="utf-8")
    argv = [command, "--config", str(path), "--json"]
    if command == "simulate":
        argv += ["--t1", "2"]
    check_user_sees_no_traceback(argv)


# ---------------------------------------------------------------------------
# argument lists: simulate, stability, coning, threshold
# ---------------------------------------------------------------------------

float_args = st.one_of(
    any_float.map(_float_text),
    finite_floats.map(repr),
    st.sampled_from(["abc", "", "1e999", "-0", "0x10", "1_000", "--json"]),
)
set_items = st.tuples(
    st.sampled_from(["k", "i", "r_c", "r_ch", "C_T0", "alpha0_deg", "C_Na", "C_Ta", "alpha0", "x"]),
    st.one_of(
        st.floats(0.05, 20.0).map(repr),  # moderate values: no stiff solve
        st.sampled_from(["nan", "inf", "-1", "0", "abc", "", "9" * 400]),
    ),
).map(lambda kv: ["--set", f"{kv[0]}={kv[1]}"])


def _path_choice(workdir):
    return st.sampled_from(
        [
            str(workdir / "good.toml"),
            str(workdir / "fifo"),
            str(workdir / "subdir"),
            str(workdir / "absent.toml"),
            "/dev/zero",
            "",
        ]
    )


def system_args(workdir):
    return st.lists(
        st.one_of(
            set_items,
            st.sampled_from(["white-wolf", "nope", "", "WHITE-WOLF"]).map(
                lambda p: ["--preset", p]
            ),
            _path_choice(workdir).map(lambda p: ["--config", p]),
            st.just(["--bogus"]),
            st.just(["stray"]),
        ),
        max_size=3,
    ).map(lambda xs: [a for x in xs for a in x])


@settings(max_examples=40, **SETTINGS)
@given(data=st.data())
def test_simulate_arguments(workdir, data):
    opts = data.draw(
        st.lists(
            st.one_of(
                st.tuples(st.sampled_from(["--pitch", "--lateral", "--p", "--q"]), float_args),
                # only invalid horizons: a valid one is always t* = 2 (fixed save grid)
                st.tuples(st.just("--t1"), st.sampled_from(["0", "-1", "nan", "inf", "abc"])),
                st.tuples(
                    st.sampled_from(["--rtol", "--atol"]),
                    st.one_of(
                        st.floats(1e-9, 1e-3).map(repr),
                        st.sampled_from(["0", "1", "-1e-8", "nan", "inf"]),
                    ),
                ),
            ),
            max_size=4,
        ).map(lambda xs: [f"{k}={v}" for k, v in xs])
    )
    argv = ["simulate", "--t1", "2", *data.draw(system_args(workdir)), *opts]
    if data.draw(st.booleans()):
        argv.append("--json")
    check_user_sees_no_traceback(argv)


@settings(max_examples=30, **SETTINGS)
@given(data=st.data())
def test_stability_and_coning_arguments(workdir, data):
    command = data.draw(st.sampled_from(["stability", "coning"]))
    argv = [command, *data.draw(system_args(workdir))]
    if command == "coning":
        for flag in ("--n-grid", "--max-roots"):
            if data.draw(st.booleans()):
                # the defaults, or invalid counts (other valid counts would recompile)
                v = data.draw(st.sampled_from(["256", "4", "0", "-3", "7", "1e3", "10" * 7, "x"]))
                argv.append(f"{flag}={v}")
    if data.draw(st.booleans()):
        argv.append("--json")
    check_user_sees_no_traceback(argv)


@settings(max_examples=25, **SETTINGS)
@given(data=st.data())
def test_threshold_arguments(workdir, data):
    # every example has at least one invalid argument: a threshold search is
    # dozens of solves, too slow for a property test (tests/test_threshold.py
    # covers the valid runs)
    poison = data.draw(
        st.sampled_from(
            [
                ["--t1=0"],
                ["--t1=nan"],
                ["--max-deg=-5"],
                ["--xtol-deg=inf"],
                ["--direction=sideways"],
                ["--direction=1,2,3"],
                ["--direction=1,x,0,0"],
                ["--steps=-1", "--minimal-seed"],
                ["--directions=1", "--minimal-seed"],
                ["--set", "k=nan"],
                ["--config", "/dev/zero"],
                ["--mode=spin"],
                ["--t1", "abc"],
            ]
        )
    )
    mode = data.draw(st.sampled_from([["--mode", "pitch"], ["--mode", "coning"], []]))
    argv = ["threshold", *mode, *data.draw(system_args(workdir)), *poison]
    # nothing after the poison can override it
    argv += data.draw(st.sampled_from([[], ["--json"]]))
    code, out, err = run_cli(argv)
    assert code == 2, (argv, code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("parajax threshold: error: "), (argv, err)


# ---------------------------------------------------------------------------
# design specs
# ---------------------------------------------------------------------------

SPEC_BASE = {
    "canopy": {"mass": "2.0", "diameter": "5.0"},
    "payload": {"mass": "50.0"},
    "lines": {"mass_per_length": "0.01"},
    "atmosphere": {"density": "1.225"},
    "design": {"line_length": "[3.0, 12.0]", "porosity": "[0.0, 0.3]"},
    "constraints": {"V0_max": "9.0"},
    "aero": {"C_T0": "0.7", "alpha0_deg": "25.0", "C_Na": "0.552", "C_Ta": "-0.1"},
    "objective": {"margin": "1.0"},
    "optimizer": {"steps": "2", "starts": "1", "learning_rate": "0.05"},
}
SPEC_KEYS = [
    ("canopy", "mass"),
    ("canopy", "diameter"),
    ("payload", "mass"),
    ("lines", "mass_per_length"),
    ("atmosphere", "density"),
    ("atmosphere", "g"),
    ("design", "line_length"),
    ("design", "slenderness"),
    ("design", "porosity"),
    ("constraints", "V0_min"),
    ("constraints", "V0_max"),
    ("aero", "C_T0"),
    ("aero", "alpha0_deg"),
    ("aero", "C_Na"),
    ("aero", "C_Ta"),
    ("aero", "porosity_table"),
    ("objective", "margin"),
    ("objective", "nope"),
    ("optimizer", "learning_rate"),
    ("optimizer", "penalty"),
    ("optimizer", "name"),
]
# optimiser sizes: invalid values only (another valid count would compile anew)
OPTIMIZER_SIZE = st.tuples(
    st.just("set"),
    st.sampled_from([("optimizer", "steps"), ("optimizer", "starts"), ("optimizer", "outer")]),
    st.sampled_from(["0", "-1", "2.5", "true", '"2"', "100000000", "9" * 400, "[2]"]),
)


@settings(max_examples=40, **SETTINGS)
@given(
    edits=_mutations(SPEC_KEYS),
    size=st.lists(OPTIMIZER_SIZE, max_size=1),
    garbage=garbage_lines,
    grid=st.sampled_from([[], [], ["--grid", "1"], ["--grid", "100000"], ["--grid=x"]]),
)
def test_design_specs(workdir, edits, size, garbage, grid):
    path = workdir / "spec.toml"
    path.write_text(_render(_apply(SPEC_BASE, edits + size), garbage), encoding="utf-8")
    try:
        d.load_spec(path)
    except d.DesignSpecError as exc:
        # an error of a spec file names the file (and the key's line)
        assert str(exc).startswith(f"{path}:") and "\n" not in str(exc), exc
    check_user_sees_no_traceback(["design", str(path), "--json", *grid], allow_infeasible=True)


@settings(max_examples=15, **SETTINGS)
@given(path=st.sampled_from(["fifo", "subdir", "absent.toml", "/dev/zero", ""]))
def test_design_spec_paths(workdir, path):
    full = path if path in ("/dev/zero", "") else str(workdir / path)
    assert check_user_sees_no_traceback(["design", full]) == 2


# ---------------------------------------------------------------------------
# init
# ---------------------------------------------------------------------------


@settings(max_examples=25, **SETTINGS)
@given(
    name=st.one_of(
        st.text("abcXYZ019._-", min_size=1, max_size=12),
        st.sampled_from(["subdir", "good.toml", "missing/dir/x.toml", ".", ".."]),
    ),
    flags=st.lists(st.sampled_from(["--force", "--json", "--bogus"]), max_size=3, unique=True),
)
def test_init_paths(workdir, name, flags):
    os.makedirs(workdir / "init" / "subdir", exist_ok=True)
    (workdir / "init" / "good.toml").write_text("# exists\n")
    target = str(workdir / "init" / name)
    check_user_sees_no_traceback(["init", target, *flags])
