"""The turbulence study and `parajax gust`: counts, intervals, resume, input errors."""

import argparse
import csv
import json

import numpy as np
import pytest
from helpers import run_cli

import parajax as pj
from parajax._wind.study import wilson_interval


def test_wilson_interval_known_values():
    # 0/10 and 10/10 are not degenerate; 5/10 is symmetric about 1/2
    # closed forms: at k = n the lower end is 1/(1 + z^2/n), at k = 0 the
    # upper end is (z^2/n)/(1 + z^2/n); k = n/2 is symmetric about 1/2
    z2n = 1.959963984540054**2 / 10
    lo, hi = wilson_interval(np.array([0, 5, 10]), np.array([10, 10, 10]))
    np.testing.assert_allclose(lo[[0, 2]], [0.0, 1 / (1 + z2n)], atol=1e-12)
    np.testing.assert_allclose(hi[[0, 2]], [z2n / (1 + z2n), 1.0], atol=1e-12)
    np.testing.assert_allclose(lo[1] + hi[1], 1.0, atol=1e-12)
    half = 1.959963984540054 * np.sqrt(0.025 + z2n / 40) / (1 + z2n)
    np.testing.assert_allclose(hi[1] - lo[1], 2 * half, atol=1e-12)
    # the interval narrows as 1/sqrt(n)
    lo1, hi1 = wilson_interval(500, 1000)
    lo2, hi2 = wilson_interval(5000, 10000)
    assert abs((hi1 - lo1) / (hi2 - lo2) - np.sqrt(10)) < 0.01


def test_the_paths_are_recorded_and_not_mixed(tmp_path):
    """The study's CSV records its path: a file of the fast path is not
    resumed by an SDE study."""
    s = pj.presets.white_wolf()
    path = tmp_path / "study.csv"
    kw = dict(t_turb=40.0, t_settle=300.0, max_t1=600.0, csv_path=path)
    a = pj.turbulence_study(s, [0.1], 8, **kw)
    assert a.settings["fast"] == 1.0 and a.counts.sum() == 8
    with pytest.raises(ValueError, match="other settings"):
        pj.turbulence_study(s, [0.1], 8, path="sde", **kw)
    with pytest.raises(ValueError, match="path must be one of fast, sde"):
        pj.turbulence_study(s, [0.1], 8, path="lanes")


def test_study_counts_and_resumes(tmp_path):
    """Calm air leaves every flight gliding; strong turbulence throws some
    into coning. A second call with the same file reads the finished
    intensities back instead of flying them again."""
    s = pj.presets.white_wolf()
    path = tmp_path / "study.csv"
    kw = dict(t_turb=60.0, t_settle=300.0, max_t1=1200.0, csv_path=path)
    a = pj.turbulence_study(s, [0.0, 0.15], 24, **kw)
    assert a.counts.sum(axis=1).tolist() == [24, 24]
    assert a.counts[0, int(pj.Motion.glide)] == 24
    assert a.counts[1, int(pj.Motion.coning)] > 0
    lo, hi = a.interval(pj.Motion.coning)
    f = a.fraction(pj.Motion.coning)
    assert np.all(lo <= f) and np.all(f <= hi)
    rows = list(csv.DictReader(open(path)))
    assert [float(r["intensity"]) for r in rows] == [0.0, 0.15]
    b = pj.turbulence_study(s, [0.0, 0.15], 24, **kw)
    np.testing.assert_array_equal(b.counts, a.counts)
    np.testing.assert_allclose(b.seconds, a.seconds, atol=5e-4)  # read back, not recomputed
    with pytest.raises(ValueError, match="other settings"):
        pj.turbulence_study(s, [0.0], 24, **{**kw, "t_turb": 30.0})


@pytest.mark.parametrize(
    "argv, text",
    [
        (["--intensities", "0,2"], "--intensities: each must be in [0, 1], got 2"),
        (["--intensities", "a,b"], "--intensities must be comma-separated numbers"),
        (["--intensities", "0.1,0.1"], "may appear only once"),
        (["--flights", "0"], "--flights must be an integer in [1, 1000000], got 0"),
        (["--dt", "5"], "--dt must be in [0.0001, 1] t*, got 5"),
        (["--scale", "nan"], "--scale must be in (0, 1e+06], got nan"),
        (["--seed", "-1"], "--seed must be an integer in [0, 2^31)"),
        (["--step", "0"], "--step must be in [0.01, 10] t*, got 0"),
    ],
)
def test_gust_cli_rejects_bad_input_in_one_line(argv, text):
    code, out, err = run_cli(["gust", *argv])
    assert code == 2
    assert text in err and len(err.strip().splitlines()) == 1


def test_gust_cli_writes_its_results(tmp_path):
    out = tmp_path / "run"
    argv = ["gust", "--intensities", "0,0.12", "--flights", "8", "--t-turb", "40", "--json"]
    code, text, err = run_cli([*argv, "--out", str(out)])
    assert code == 0, err
    res = json.loads(text)
    assert [r["intensity"] for r in res["rows"]] == [0.0, 0.12]
    assert all(r["n"] == 8 for r in res["rows"])
    assert json.loads((out / "study.json").read_text())["rows"] == res["rows"]
    assert (out / "study.png").stat().st_size > 0 and (out / "study.svg").stat().st_size > 0


def test_study_figure_names_the_system_and_the_turbulence():
    from parajax._cli.gust import _system_name
    from parajax._wind.study import study_title

    study = pj.TurbulenceStudy(
        np.array([0.0, 0.1]),
        np.zeros((2, len(pj.Motion)), np.int64),
        np.array([8, 8]),
        np.zeros(2),
        dict(scale=30.0, t_turb=40.0, dt=0.1, t_settle=600.0, max_t1=4800.0, n=8, seed=0),
    )
    args = argparse.Namespace(preset="white-wolf", config=None, set=["C_Na=0.4"])
    title = study_title(study, _system_name(args))
    assert title.startswith("white-wolf C_Na=0.4: Dryden scale 30 L, t_turb = 40 t*")
    assert "8 flights per intensity" in title
    args = argparse.Namespace(preset="white-wolf", config="/x/cargo.toml", set=[])
    assert study_title(study, _system_name(args)).startswith("cargo.toml: ")
