"""Wind parameters as sweep dimensions: gusts and turbulence in `parajax.sweep`."""

import numpy as np
import pytest

import parajax as pj


@pytest.mark.parametrize("path", ["sde", "fast"])
def test_turbulence_sweep_matches_the_study(tmp_path, path):
    """A sweep over turbulence seeds classifies each case as the turbulence
    study does (same seeds, same settings, the same path), case by case."""
    n = 12
    wind = {"turbulence_scale": 30.0, "turbulence_time": 80.0, "turbulence_dt": 0.1}
    if path == "fast":
        wind.update(turbulence_path="fast", turbulence_step=0.5)
    spec = {
        "chunk_size": n,
        "run": {"t1": 300.0, "max_t1": 1200.0},
        "wind": wind,
        "grid": {
            "turbulence_intensity": {"values": [0.0, 0.12]},
            "turbulence_seed": {"start": 0, "stop": n - 1, "num": n},
        },
    }
    ds = pj.sweep(spec, str(tmp_path / "t.zarr"), progress=False)
    motion = np.asarray(ds["motion"]).reshape(2, n)
    assert np.all(motion[0] == pj.Motion.glide)
    assert np.any(motion[1] == pj.Motion.coning)
    study = pj.turbulence_study(
        pj.presets.white_wolf(),
        [0.0, 0.12],
        n,
        scale=30.0,
        t_turb=80.0,
        dt=0.1,
        t_settle=300.0,
        max_t1=1200.0,
        path=path,  # a sweep's turbulence crosses on the SDE path unless told
    )
    counts = np.stack([np.bincount(m, minlength=len(pj.Motion)) for m in motion])
    np.testing.assert_array_equal(counts, study.counts)
    np.testing.assert_array_equal(np.asarray(ds["turbulence_seed"]).reshape(2, n)[1], np.arange(n))


def test_gust_sweep_zero_amplitude_is_still_air(tmp_path):
    """A gust of zero amplitude is still air: the same class and the same late
    measures as the still-air sweep (both run on the numba ensemble lanes,
    the gust in its wind kernel: the same steps as `simulate`, with their
    own rounding, which 200 t* of the large pitching motion carry to 2.5e-9
    of its amplitude)."""
    run = {"t1": 200.0}
    grid = {"pitch_deg": {"values": [-30.0, -10.0, 10.0]}}
    still = pj.sweep({"run": run, "grid": grid}, str(tmp_path / "s.zarr"), progress=False)
    gust = pj.sweep(
        {
            "run": run,
            "grid": {**grid, "gust_amplitude": {"values": [0.0, 0.5]}},
            "wind": {"gust_along": "time", "gust_length": 10.0, "gust_start": 5.0},
        },
        str(tmp_path / "g.zarr"),
        progress=False,
    )
    g = {k: np.asarray(gust[k]).reshape(3, 2) for k in ("motion", "pitch_amplitude_deg")}
    np.testing.assert_array_equal(g["motion"][:, 0], np.asarray(still["motion"]))
    np.testing.assert_allclose(
        g["pitch_amplitude_deg"][:, 0],
        np.asarray(still["pitch_amplitude_deg"]),
        rtol=1e-8,
        atol=1e-9,
    )
    assert np.max(np.abs(g["pitch_amplitude_deg"][:, 1] - g["pitch_amplitude_deg"][:, 0])) > 0


@pytest.mark.parametrize(
    "spec, text",
    [
        ({"wind": {"gust_along": "up"}}, 'key \'wind.gust_along\': must be "depth" or "time"'),
        ({"wind": {"turbulence_intensity": 2.0}}, "key 'wind.turbulence_intensity': must be in"),
        ({"wind": {"gust_amplitud": 0.1}}, "did you mean 'gust_amplitude'?"),
        ({"wind": {"turbulence_seed": 1.5}}, "must be an integer in"),
        (
            {"wind": {"gust_amplitude": 0.1}, "run": {"max_t1": 1200.0}},
            "key 'run.max_t1': cannot settle a case in a gust",
        ),
        (
            {"wind": {"turbulence_intensity": 0.1}, "grid": {"turbulence_dt": {"values": [0.1]}}},
            "key 'grid.turbulence_dt': turbulence_dt is fixed",
        ),
        (
            {"wind": {"gust_amplitude": 0.1}, "grid": {"gust_amplitude": {"values": [0.1]}}},
            "both fixed and swept",
        ),
    ],
)
def test_bad_wind_specs_name_the_key(tmp_path, spec, text):
    with pytest.raises(ValueError, match=None) as info:
        pj.sweep(spec, str(tmp_path / "x.zarr"), progress=False)
    assert text in str(info.value)
    assert not (tmp_path / "x.zarr").exists()
