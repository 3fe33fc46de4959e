"""`parajax stability` and `parajax charts`."""

import json

import numpy as np
import pytest

import parajax as pj
from parajax._cli import main
from parajax.presets import white_wolf

KEYS = {
    "cna_min",
    "cna_min_conservative",
    "routh_margin",
    "stable",
    "longitudinal_eigenvalues",
    "lateral_eigenvalues",
    "dominant_period",
    "dominant_damping",
    "lateral_period",
    "sensitivities",
}


def _run_json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_stability_json(capsys):
    out = _run_json(capsys, "stability", "--preset", "white-wolf", "--set", "C_Na=0.552", "--json")
    assert KEYS <= set(out)
    s = white_wolf(0.552)
    assert out["cna_min"] == pytest.approx(float(pj.cna_min(s)), rel=1e-12)
    assert out["cna_min_conservative"] == pytest.approx(
        float(pj.cna_min_conservative(s)), rel=1e-12
    )
    assert out["stable"] is True and out["stable_jacobian"] is True
    assert all(set(z) == {"re", "im"} for z in out["longitudinal_eigenvalues"])
    lam = np.array([z["re"] + 1j * z["im"] for z in out["longitudinal_eigenvalues"]])
    assert lam.shape == (4,) and np.all(lam.real < 0)
    lin = pj.linearize(s)
    np.testing.assert_allclose(
        np.sort_complex(lam), np.sort_complex(np.asarray(lin.longitudinal_eigenvalues)), rtol=1e-10
    )
    assert len(out["lateral_eigenvalues"]) == 3
    assert out["lateral_period"] == pytest.approx(35.22, abs=0.01)
    assert set(out["sensitivities"]) == {"k", "i", "r_c", "r_ch", "C_T0", "alpha0", "C_Ta"}


def test_stability_unstable_and_set(capsys):
    out = _run_json(capsys, "stability", "--preset", "white-wolf", "--set", "C_Na=0.152", "--json")
    assert out["stable"] is False and out["stable_jacobian"] is False
    assert out["routh_margin"] < 0
    assert out["dominant_damping"] < 0
    out2 = _run_json(capsys, "stability", "--set", "C_Ta=0", "--set", "alpha0_deg=10", "--json")
    assert out2["cna_min"] == pytest.approx(out2["cna_min_conservative"], rel=1e-10)


def test_stability_text(capsys):
    assert main(["stability", "--preset", "white-wolf-unstable"]) == 0
    txt = capsys.readouterr().out
    assert "C_Na(min) Eq. 24" in txt and "stable: False" in txt


def test_stability_bad_input(capsys):
    assert main(["stability", "--set", "k=-1"]) == 2
    assert "k must be in" in capsys.readouterr().err
    assert main(["stability", "--preset", "nope"]) == 2
    assert "unknown preset" in capsys.readouterr().err


def test_charts(tmp_path, capsys):
    assert main(["charts", "--out", str(tmp_path / "c")]) == 0
    printed = capsys.readouterr().out.split()
    for n in (3, 4, 5):
        png = tmp_path / "c" / f"fig{n}.png"
        assert str(png) in printed
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        data = np.loadtxt(tmp_path / "c" / f"fig{n}.csv", delimiter=",", skiprows=1)
        assert np.all(np.isfinite(data)) and np.all(data[:, 1:] >= 0)


def test_chart_trends():
    """The paper's qualitative statements about Figs. 3-5."""
    from parajax._paper import charts as C

    mr, c3 = C.fig3_data()
    # heavier payload (small m_c/m_p) is more stable; negative C_Ta stabilises at finite alpha0
    assert all(np.all(np.diff(y) >= -1e-12) for y in c3.values())
    assert np.all(c3[30.0][1:] < c3[10.0][1:]) and np.all(c3[10.0][1:] < c3[0.0][1:])
    _, c4 = C.fig4_data()
    assert np.all(c4[(5.0, 1.0)] < c4[(0.5, 1.0)])  # fast descent stabilises
    assert np.all(c4[(1.0, 0.5)] < c4[(1.0, 2.0)])  # long lines stabilise
    _, c5 = C.fig5_data()
    assert np.all(c5[(1.0, 0.0)][1:] > c5[(0.5, 0.0)][1:])  # high drag less stable
    assert np.all(c5[(0.7, 0.4)] < c5[(0.7, 0.0)])  # porosity slightly stabilises
    # one grid point against a direct evaluation
    B_m, B_i = pj.apparent_mass(0.0)
    s = pj.System.from_practical(
        1.0, 1.0, mr[50], 0.7, B_m, B_i, pj.PolynomialAero(np.radians(10.0), 1.0, -0.4)
    )
    assert c3[10.0][50] == pytest.approx(float(pj.cna_min(s)), rel=1e-12)


def test_stability_json_has_no_negative_zero(capsys):
    """Real eigenvalues (the lateral ones include zeros) print 0.0, never -0.0."""
    assert main(["stability", "--json"]) == 0
    text = capsys.readouterr().out
    assert "-0.0," not in text and "-0.0}" not in text and "-0.0]" not in text
    out = json.loads(text)
    ims = [z["im"] for z in out["lateral_eigenvalues"] + out["longitudinal_eigenvalues"]]
    assert 0.0 in ims  # the case the rule is about does occur


def test_emit_json_turns_negative_zero_into_zero(capsys):
    from parajax._cli.common import emit_json

    emit_json({"a": -0.0, "b": [np.float64(-0.0), float("nan")], "c": np.array([-0.0, 1.5])})
    assert capsys.readouterr().out == '{"a": 0.0, "b": [0.0, null], "c": [0.0, 1.5]}\n'
