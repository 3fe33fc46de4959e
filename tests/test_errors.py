"""Error paths: bad System fields, bad aero models and tables, bad simulate
arguments (each a clear ValueError naming the field and its allowed range),
and bad batch members (flagged by their result code, never raised)."""

from __future__ import annotations

import math
import sys

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import unchecked

import parajax as pj

AERO = pj.PolynomialAero(math.radians(25.0), 0.552, -0.1)
GOOD = dict(k=1.0, i=1.0, r_c=0.1, r_ch=0.1, C_T0=0.7)


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("k", 0.0, r"k must be in \(0, inf\), got 0"),
        ("k", -1.0, r"k must be in \(0, inf\), got -1"),
        ("i", 0.0, r"i must be in \(0, inf\), got 0"),
        ("i", -2.5, r"i must be in \(0, inf\), got -2.5"),
        ("r_c", -0.1, r"r_c must be in \[0, inf\), got -0.1"),
        ("r_ch", -0.01, r"r_ch must be in \[0, inf\), got -0.01"),
        ("C_T0", 0.0, r"C_T0 must be in \(0, inf\), got 0"),
        ("C_T0", -0.7, r"C_T0 must be in \(0, inf\), got -0.7"),
    ],
)
def test_system_field_out_of_range(field, value, match):
    with pytest.raises(ValueError, match=match):
        pj.System(**{**GOOD, field: value}, aero=AERO)


@pytest.mark.parametrize("field", ["k", "i", "r_c", "r_ch", "C_T0"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_system_field_not_finite(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be finite"):
        pj.System(**{**GOOD, field: value}, aero=AERO)


def test_system_bad_member_of_a_batch_is_named():
    with pytest.raises(ValueError, match=r"r_ch must be in \[0, inf\), got -0.2"):
        pj.System(**{**GOOD, "r_ch": np.array([0.1, -0.2, 0.3])}, aero=AERO)
    with pytest.raises(ValueError, match=r"k must be in \(0, inf\), got 2 bad values"):
        pj.System(**{**GOOD, "k": np.array([1.0, 0.0, -1.0])}, aero=AERO)


def test_system_replace_checks_too():
    system = pj.presets.white_wolf()
    with pytest.raises(ValueError, match=r"i must be in \(0, inf\), got 0"):
        system.replace(i=0.0)
    with pytest.raises(ValueError, match=r"unknown System field\(s\) \['foo'\]; allowed: k, i"):
        system.replace(foo=1.0)
    with pytest.raises(ValueError, match=r"alpha0 must be in \(0, 1.5708\)"):
        system.replace(alpha0=-0.1)


def test_system_needs_an_aero_model():
    with unchecked(), pytest.raises(ValueError, match="aero must be an aerodynamic model"):
        pj.System(**GOOD, aero={"alpha0": 0.4})


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(alpha0=0.0, C_Na=0.5), r"alpha0 must be in \(0, 1.5708\), got 0"),
        (dict(alpha0=math.pi / 2, C_Na=0.5), r"alpha0 must be in \(0, 1.5708\)"),
        (dict(alpha0=0.4, C_Na=math.nan), r"C_Na must be finite, got nan"),
        (dict(alpha0=0.4, C_Na=0.5, C_Ta=math.inf), r"C_Ta must be finite, got inf"),
        (dict(alpha0=0.4, C_Na=0.5, alpha_range=(1.0, 0.5)), r"alpha_range must satisfy"),
    ],
)
def test_polynomial_aero_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pj.PolynomialAero(**kwargs)


def test_linear_aero_cannot_reach_zero_crossflow():
    with pytest.raises(ValueError, match=r"LinearAero.alpha_range must start above 0"):
        pj.LinearAero(0.4, 0.5, alpha_range=(0.0, 1.0))


# -- tables -------------------------------------------------------------------


def _table():
    """A valid table: the Eq. 32 curves sampled every 5 deg on [0, 90] deg."""
    a = np.radians(np.arange(0.0, 91.0, 5.0))
    a0 = math.radians(25.0)
    C_N = a0 * 0.552 * (a / a0) * (a / a0 - 1)
    C_T = 0.7 + 0.5 * -0.1 * a0 * ((a / a0) ** 2 - 1)
    return a, C_N, C_T


def test_valid_table_finds_its_glide_point():
    a, C_N, C_T = _table()
    t = pj.TabulatedAero(a, C_N, C_T)
    assert float(t.alpha0) == pytest.approx(math.radians(25.0), abs=1e-9)
    assert float(t.C_Na) == pytest.approx(0.552, rel=1e-3)
    assert float(t.C_T0_table) == pytest.approx(0.7, abs=1e-9)


@pytest.mark.parametrize("column", ["alpha", "C_N", "C_T"])
def test_table_with_nan(column):
    cols = dict(zip(("alpha", "C_N", "C_T"), _table(), strict=True))
    cols[column] = cols[column].copy()
    cols[column][4] = np.nan
    with pytest.raises(ValueError, match=rf"column '{column}' has NaN/inf at row 4"):
        pj.TabulatedAero(cols["alpha"], cols["C_N"], cols["C_T"])


def test_table_non_monotone_alpha():
    a, C_N, C_T = _table()
    a = a.copy()
    a[7], a[8] = a[8], a[7]
    with pytest.raises(ValueError, match=r"alpha must be strictly increasing; row 8"):
        pj.TabulatedAero(a, C_N, C_T)
    a, C_N, C_T = _table()
    a = a.copy()
    a[3] = a[2]
    with pytest.raises(ValueError, match=r"alpha must be strictly increasing; row 3"):
        pj.TabulatedAero(a, C_N, C_T)


@pytest.mark.parametrize("kind", ["all positive", "all negative", "unstable crossing only"])
def test_table_without_stable_zero_crossing(kind):
    a, C_N, C_T = _table()
    if kind == "all positive":
        C_N = np.abs(C_N) + 0.01
        a, C_N, C_T = a[1:], C_N[1:], C_T[1:]  # start off zero (C_N(0) rule)
    elif kind == "all negative":
        C_N = -np.abs(C_N) - 0.01
        a, C_N, C_T = a[1:], C_N[1:], C_T[1:]
    else:
        C_N = -C_N  # + to - with increasing alpha: an unstable crossing
    with pytest.raises(ValueError, match=r"C_N has no stable zero crossing"):
        pj.TabulatedAero(a, C_N, C_T)


def test_table_shape_and_range_errors():
    a, C_N, C_T = _table()
    with pytest.raises(ValueError, match=r"1-D arrays of one length"):
        pj.TabulatedAero(a, C_N[:-1], C_T)
    with pytest.raises(ValueError, match=r"need at least 4 table rows, got 3"):
        pj.TabulatedAero(a[:3], C_N[:3], C_T[:3])
    with pytest.raises(ValueError, match=r"alpha must lie in \[0, pi\] radians"):
        pj.TabulatedAero(np.degrees(a), C_N, C_T)  # degrees passed as radians
    with pytest.raises(ValueError, match=r"C_N\(0\) = 0.1; a normal force at zero cross-flow"):
        pj.TabulatedAero(a, C_N + np.where(a == 0, 0.1, 0.0), C_T)


def test_table_csv_errors(tmp_path):
    a, C_N, C_T = _table()
    good = tmp_path / "good.csv"
    rows = "\n".join(f"{x:.6f},{n:.9f},{t:.9f}" for x, n, t in zip(np.degrees(a), C_N, C_T))
    good.write_text("alpha_deg,C_N,C_T\n" + rows + "\n")
    t = pj.TabulatedAero.from_csv(good)
    assert float(t.alpha0) == pytest.approx(math.radians(25.0), abs=1e-6)

    missing = tmp_path / "missing.csv"
    missing.write_text("alpha_deg,C_N\n0,0\n10,-0.1\n")
    with pytest.raises(ValueError, match=r"missing column 'C_T'"):
        pj.TabulatedAero.from_csv(missing)
    noalpha = tmp_path / "noalpha.csv"
    noalpha.write_text("angle,C_N,C_T\n0,0,0.7\n")
    with pytest.raises(ValueError, match=r"needs a column 'alpha_deg' or 'alpha'"):
        pj.TabulatedAero.from_csv(noalpha)
    text = tmp_path / "text.csv"
    text.write_text("alpha_deg,C_N,C_T\n0,0,0.7\n5,abc,0.7\n")
    with pytest.raises(ValueError, match=r"line 3: column 'C_N' is not a number: 'abc'"):
        pj.TabulatedAero.from_csv(text)
    with pytest.raises(ValueError, match=r"cannot read aero table .*nope.csv"):
        pj.TabulatedAero.from_csv(tmp_path / "nope.csv")
    nan = tmp_path / "nan.csv"
    lines = rows.split("\n")
    x, _, t3 = lines[3].split(",")
    lines[3] = f"{x},nan,{t3}"
    nan.write_text("alpha_deg,C_N,C_T\n" + "\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"column 'C_N' has NaN/inf at row 3"):
        pj.TabulatedAero.from_csv(nan)


# -- simulate arguments and bad members ---------------------------------------


def test_simulate_argument_errors():
    system = pj.presets.white_wolf()
    y0 = pj.glide_state(system)
    with pytest.raises(ValueError, match=r"t1 must be finite and > t0 = 0.0, got -1.0"):
        pj.simulate(system, y0, -1.0)
    with pytest.raises(ValueError, match=r"t1 must be finite"):
        pj.simulate(system, y0, math.inf)
    with (
        unchecked(),
        pytest.raises(
            ValueError, match=r"y0 must have trailing axis of size 12, got shape \(11,\)"
        ),
    ):
        pj.simulate(system, y0[:11], 10.0)
    with pytest.raises(ValueError, match=r"max_steps must be a positive integer, got 0"):
        pj.simulate(system, y0, 10.0, max_steps=0)
    with pytest.raises(ValueError, match=r"rtol and atol must be in \(0, 1\)"):
        pj.simulate(system, y0, 10.0, rtol=0.0)
    with pytest.raises(ValueError, match=r"ts must be non-decreasing and inside \[t0, t1\]"):
        pj.simulate(system, y0, 10.0, ts=jnp.array([0.0, 20.0]))
    with pytest.raises(ValueError, match=r"ts must be non-decreasing"):
        pj.simulate(system, y0, 10.0, ts=jnp.array([5.0, 1.0]))


def test_presets_unknown_name():
    with pytest.raises(ValueError, match=r"unknown preset 'nope'; choose one of: .*white-wolf"):
        pj.presets.get("nope")


def test_bad_members_are_flagged_not_raised():
    """In one batch: a glide (success), a member that runs out of steps, a NaN
    state and a runaway rate (diverged), and a tumbler (left_alpha_range).
    Nothing raises; each has its own code and motion class."""
    system = pj.presets.white_wolf().replace(C_Na=jnp.array([0.552, 0.552, 0.552, 0.552, 0.152]))
    y0 = pj.disturb(
        system,
        jnp.radians(jnp.array([0.0, -20.0, 0.0, 0.0, 0.0])),
        0.0,
        q=jnp.array([0.0, 0.0, 0.0, 0.0, 3.0]),
    )
    y0 = y0.at[2, 0].set(jnp.nan).at[3, 3].set(5e3)
    traj = pj.simulate(system, y0, 100.0, ts=jnp.linspace(0.0, 100.0, 201), max_steps=300)
    R = pj.Result
    assert [R(int(c)) for c in traj.result] == [
        R.success,
        R.max_steps,
        R.diverged,
        R.diverged,
        R.left_alpha_range,
    ]
    M = pj.Motion
    s = pj.classify(traj)
    assert [M(int(m)) for m in s.motion] == [M.glide, M.failed, M.tumbling, M.tumbling, M.tumbling]
    # the step-limited member keeps its partial history up to where it stopped
    assert 0.0 < float(traj.t_end[1]) < 100.0
    valid = np.asarray(traj.valid[1])
    assert np.all(np.isfinite(np.asarray(traj.state[1])[valid]))
    assert np.all(np.isinf(np.asarray(traj.state[1])[~valid]))
    assert int(traj.num_steps[1]) == 300


@pytest.mark.parametrize("arg", ["pitch", "lateral", "p", "q", "psi"])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_disturb_non_finite_is_a_value_error(arg, value):
    system = pj.presets.white_wolf()
    kwargs = {"pitch": 0.1, "lateral": 0.0, "p": 0.0, "q": 0.0, "psi": 0.0, arg: value}
    pitch, lateral = kwargs.pop("pitch"), kwargs.pop("lateral")
    with pytest.raises(ValueError, match=rf"^disturb: {arg} must be finite, got (nan|inf)"):
        pj.disturb(system, pitch, lateral, **kwargs)
    # a batch names the bad member's value
    with pytest.raises(ValueError, match=rf"disturb: {arg} must be finite"):
        batch = {k: jnp.array([0.0, v, 0.0]) if k == arg else v for k, v in kwargs.items()}
        pj.disturb(
            system,
            jnp.array([0.0, pitch, 0.0]) if arg == "pitch" else pitch,
            jnp.array([0.0, lateral, 0.0]) if arg == "lateral" else lateral,
            **batch,
        )


def test_disturb_traced_non_finite_is_data():
    """Under jit the inputs are tracers: no check, the NaN flows into the
    state, and `simulate` flags that member `diverged`."""
    import jax

    system = pj.presets.white_wolf()
    y0 = jax.jit(lambda q: pj.disturb(system, 0.0, 0.0, q=q))(jnp.array([0.0, jnp.nan]))
    assert np.isnan(float(y0[1, 4])) and np.all(np.isfinite(np.asarray(y0[0])))
    traj = pj.simulate(system, y0, 2.0)
    assert [pj.Result(int(c)) for c in traj.result] == [pj.Result.success, pj.Result.diverged]


def test_glide_state_non_finite_alpha0_is_a_value_error():
    import equinox as eqx

    system = eqx.tree_at(lambda s: s.aero.alpha0, pj.presets.white_wolf(), jnp.asarray(jnp.nan))
    with pytest.raises(ValueError, match=r"glide_state: alpha0 must be finite, got nan"):
        pj.glide_state(system)


# -- command-line errors that are refused before any work ----------------------


def test_cli_reproduce_unwritable_out_is_one_line_before_any_work(monkeypatch, capsys):
    import types

    from parajax._cli.main import main

    def must_not_run(*args, **kwargs):
        raise AssertionError("reproduce ran")

    stub = types.ModuleType("parajax._paper.reproduce")
    stub.reproduce = must_not_run
    monkeypatch.setitem(sys.modules, "parajax._paper.reproduce", stub)
    assert main(["reproduce", "--out", "/proc/nope", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("parajax reproduce: error: --out '/proc/nope': cannot create it")


def test_cli_reproduce_out_that_is_a_file(tmp_path, capsys):
    from parajax._cli.main import main

    f = tmp_path / "f"
    f.write_text("x")
    assert main(["reproduce", "--out", str(f)]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err


def test_cli_animate_mp4_without_ffmpeg_before_the_simulation(monkeypatch, capsys):
    import shutil

    from parajax._cli.main import main

    real_which = shutil.which
    monkeypatch.setattr(
        shutil, "which", lambda name, *a, **k: None if name == "ffmpeg" else real_which(name)
    )

    def must_not_run(*args, **kwargs):
        raise AssertionError("simulated")

    monkeypatch.setattr(pj, "simulate", must_not_run)
    assert main(["animate", "--out", "x.mp4"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs ffmpeg on PATH" in err
