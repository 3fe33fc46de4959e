"""`parajax coning` command line."""

import json
import math

import pytest

import parajax as pj
from parajax._cli import main

KEYS = {"beta_deg", "Vc", "gamma_dot", "omega", "sigma_deg", "a", "b", "roots_deg", "valid"}


def run_json(capsys, argv):
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 0
    lines = out.strip().splitlines()
    assert len(lines) == 1
    return json.loads(lines[0])


def test_coning_json_matches_library(capsys):
    d = run_json(capsys, ["coning", "--preset", "white-wolf", "--set", "C_Na=0.552", "--json"])
    assert KEYS <= set(d)
    sol = pj.coning(pj.presets.white_wolf(C_Na=0.552))
    assert d["valid"] is True
    assert d["beta_deg"] == pytest.approx(math.degrees(float(sol.beta)), rel=1e-12)
    assert d["gamma_dot"] == pytest.approx(float(sol.gamma_dot), rel=1e-12)
    assert d["Vc"] == pytest.approx(float(sol.Vc), rel=1e-12)
    assert d["roots_deg"] == [pytest.approx(d["beta_deg"])]
    assert 38.6 < d["beta_deg"] < 38.8


def test_coning_sand_preset_and_set(capsys):
    d = run_json(capsys, ["coning", "--preset", "sand-143300", "--set", "C_Ta=-0.4", "--json"])
    sol = pj.coning(pj.presets.sand(143300, C_Ta=-0.4))
    assert d["beta_deg"] == pytest.approx(math.degrees(float(sol.beta)), rel=1e-12)
    assert d["a"] == pytest.approx(float(sol.a))


def test_coning_invalid_system_reports_null(capsys):
    d = run_json(
        capsys, ["coning", "--set", "k=5", "--set", "i=0.5", "--set", "r_ch=0.2", "--json"]
    )
    assert d["valid"] is False
    assert d["beta_deg"] is None and d["gamma_dot"] is None and d["roots_deg"] == []


def test_coning_text_and_fig11(capsys, tmp_path):
    png = tmp_path / "fig11.png"
    assert main(["coning", "--fig11", str(png)]) == 0
    out = capsys.readouterr().out
    assert "beta_deg" in out
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "argv, match",
    [
        (["coning", "--n-grid", "3"], "--n-grid"),
        (["coning", "--preset", "nope"], "unknown preset"),
        (["coning", "--set", "C_Na=abc"], "not a number"),
        (["coning", "--set", "alpha0_deg=95"], "alpha0"),
    ],
)
def test_coning_errors(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
