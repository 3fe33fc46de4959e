"""The dispersion run's store and air (parajax/_dispersion/store.py, fly.py,
profiles.ProfileDensity): a damaged chunk is found by its digest and flown
again, a Dask cluster's chunks are this process's bit for bit, and the
descent can fly through the sounding's own air density."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import zarr

import parajax as pj
from parajax._dispersion import read_profile
from parajax._dispersion.profiles import profile_density
from parajax._dispersion.run import run_dispersion
from parajax._dispersion.spec import DispersionSpecError, load_dispersion

EXAMPLES = Path(pj.__file__).resolve().parent / "examples"
CONFIG = str(EXAMPLES / "personnel.toml")
SOUNDING = str(EXAMPLES / "winds" / "sounding_wyoming.txt")
H0, H1 = 1500.0, 500.0


def _spec(wind, samples=16, **extra):
    spec = {
        "system": CONFIG,
        "samples": samples,
        "seed": 3,
        "chunk_size": 8,
        "max_time": 900.0,
        "release": {"latitude": 46.95, "longitude": 7.45, "altitude": H0, "ground_altitude": H1},
        "wind": wind,
        "random": {"pitch_deg": {"dist": "uniform", "low": -10.0, "high": 10.0}},
    }
    spec.update(extra)
    return spec


def _same(a, b):
    for k in a.data_vars:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def test_a_damaged_chunk_is_flown_again(tmp_path):
    spec = _spec({"speed": 4.0, "direction_deg": 90.0})
    ref = run_dispersion(spec, tmp_path / "r", outputs=False)
    assert (ref.chunks_run, ref.chunks_damaged) == (2, [])
    g = zarr.open_group(str(tmp_path / "r" / "members.zarr"), mode="r+")
    east = g["east"][:]
    g["east"][9] = east[9] + 1.0  # a row changed behind the digest's back
    again = run_dispersion(spec, tmp_path / "r", outputs=False)
    assert (again.chunks_run, again.chunks_skipped, again.chunks_damaged) == (1, 1, [1])
    _same(again.dataset, ref.dataset)
    # a flag set without its rows (a chunk file deleted): its rows read as
    # the fill value and fail the digest
    (tmp_path / "r" / "members.zarr" / "east" / "c" / "0").unlink()
    third = run_dispersion(spec, tmp_path / "r", outputs=False)
    assert third.chunks_damaged == [0]
    _same(third.dataset, ref.dataset)


def test_dask_chunks_are_this_process_s(tmp_path):
    spec = _spec({"speed": 4.0, "direction_deg": 90.0})
    here = run_dispersion(spec, tmp_path / "here", outputs=False)
    there = run_dispersion(spec, tmp_path / "dask", outputs=False, scheduler="local", workers=1)
    assert there.chunks_run == 2
    _same(there.dataset, here.dataset)


def test_run_arguments_are_checked(tmp_path):
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        run_dispersion(_spec({}), tmp_path / "x", scheduler="local", workers=0)
    with pytest.raises(ValueError, match="tcp://HOST:PORT"):
        run_dispersion(_spec({}), tmp_path / "x", scheduler="nowhere")


def test_the_descent_can_fly_through_the_sounding_s_own_density(tmp_path):
    """atmosphere.density = "profile": the still-air time to ground is the
    integral of dh / w(h) with w from the sounding's density (0.5 %), and
    the sounding's air (about 7 K warmer than the standard at these levels)
    brings the canopy down about 1 % faster than the standard atmosphere's."""
    prof = read_profile(SOUNDING)
    rho_p = profile_density(prof)
    # at the levels: p / (R T)
    np.testing.assert_allclose(np.asarray(rho_p(prof.altitude)), prof.level_density(), rtol=1e-12)
    base = _spec({"file": SOUNDING, "speed_scale": 0.0}, samples=1, random={})
    std = run_dispersion(base, tmp_path / "std", outputs=False)
    own = run_dispersion(dict(base, atmosphere={"density": "profile"}), tmp_path / "own",
                         outputs=False)  # fmt: skip
    system = pj.load_config(CONFIG)
    h = np.linspace(H1, H0, 4001)
    rho = prof.density(h)
    V0 = float(own.dataset["V0"][0])
    w = V0 * np.sqrt(rho[-1] / rho) * math.cos(float(system.alpha0))
    T = float(np.trapezoid(1.0 / w, h))
    t_own = float(own.dataset["time_to_ground"][0])
    t_std = float(std.dataset["time_to_ground"][0])
    assert t_own == pytest.approx(T, rel=5e-3)
    # the same integral through the standard atmosphere: the ratio of the
    # two flights is the ratio of the two integrals (about 1 % here)
    from parajax._atmosphere import density

    rho_s = np.array([density(x) for x in h])
    w_s = float(std.dataset["V0"][0]) * np.sqrt(rho_s[-1] / rho_s) * math.cos(float(system.alpha0))
    T_s = float(np.trapezoid(1.0 / w_s, h))
    assert T / T_s < 0.995
    assert t_own / t_std == pytest.approx(T / T_s, rel=1e-3)

    assert V0 / float(std.dataset["V0"][0]) == pytest.approx(
        math.sqrt(density(H0) / float(rho[-1])), rel=1e-9
    )


@pytest.mark.parametrize(
    ("atmosphere", "wind", "message"),
    [
        ({"density": "sounding"}, {"file": SOUNDING}, 'must be "standard" or "profile"'),
        ({"density": "profile"}, {"speed": 3.0, "direction_deg": 0.0}, "needs one wind.file"),
        ({"rho": 1.0}, {}, "key 'atmosphere.rho': unknown key"),
    ],
)
def test_atmosphere_errors(atmosphere, wind, message):
    with pytest.raises(DispersionSpecError, match=message):
        load_dispersion(_spec(wind, atmosphere=atmosphere))


def test_a_profile_without_thermodynamics_cannot_give_the_density(tmp_path):
    f = tmp_path / "w.csv"
    f.write_text("altitude_m,speed_ms,direction_deg\n0,3,90\n3000,8,120\n", encoding="utf-8")
    with pytest.raises(DispersionSpecError, match="atmosphere.density.*has no air density"):
        load_dispersion(_spec({"file": str(f)}, atmosphere={"density": "profile"}))


def test_the_forward_throw_is_airspeed_and_wind_times_the_travel_time(tmp_path):
    """The carrier's airspeed U along the heading plus the wind at release,
    for the forward travel time t: every landing moves by (U u + W) t."""
    W, direction, U, t, psi = 5.0, 200.0, 60.0, 3.5, 40.0
    wind = {"speed": W, "direction_deg": direction}
    rel = {"latitude": 46.95, "longitude": 7.45, "altitude": H0, "ground_altitude": H1,
           "heading_deg": psi}  # fmt: skip
    base = run_dispersion(_spec(wind, samples=8, release=rel), tmp_path / "a", outputs=False)
    thrown = dict(rel, airspeed=U, forward_travel_time=t)
    r = run_dispersion(_spec(wind, samples=8, release=thrown), tmp_path / "b", outputs=False)
    d = math.radians(direction)
    expect_e = (U * math.sin(math.radians(psi)) - W * math.sin(d)) * t
    expect_n = (U * math.cos(math.radians(psi)) - W * math.cos(d)) * t
    de = np.asarray(r.dataset["east"]) - np.asarray(base.dataset["east"])
    dn = np.asarray(r.dataset["north"]) - np.asarray(base.dataset["north"])
    np.testing.assert_allclose(de, expect_e, rtol=1e-9)
    np.testing.assert_allclose(dn, expect_n, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(r.dataset["throw_east"]), expect_e, rtol=1e-12)
    with pytest.raises(DispersionSpecError, match=r"release.airspeed': must be in \[0, 300\]"):
        load_dispersion(_spec(wind, release=dict(rel, airspeed=-1.0)))


def test_the_kml_holds_every_kth_landing_past_its_cap(tmp_path, monkeypatch):
    """GeoJSON keeps every landing; KML (a globe viewer's load) every k-th
    past `KML_POINTS`, and says so in its name."""
    import json
    import xml.etree.ElementTree as ET

    from parajax._dispersion import run as run_mod

    monkeypatch.setattr(run_mod, "KML_POINTS", 5)
    r = run_dispersion(_spec({"speed": 4.0, "direction_deg": 90.0}), tmp_path / "k")
    assert r.kml_points == 4 and r.summary()["kml_points"] == 4
    with open(r.files["geojson"], encoding="utf-8") as f:
        feats = json.load(f)["features"]
    assert sum(f["properties"]["feature"] == "landing" for f in feats) == 16
    # each landing carries its class at landing (None: not classified)
    assert all("class" in f["properties"] for f in feats if f["properties"]["feature"] == "landing")
    kml = ET.parse(r.files["kml"]).getroot()
    ns = "{http://www.opengis.net/kml/2.2}"
    names = [e.text for e in kml.iter(f"{ns}name")]
    assert any("every 4th of 16 landings" in (n or "") for n in names)
    assert len(kml.findall(f".//{ns}Placemark")) == 1 + 4 + 3


def test_wind_errors_per_layer_are_correlated_in_altitude(tmp_path):
    """wind.layer_std / layer_correlation: each member's wind error at the
    levels is Gaussian with that deviation and correlated as exp(-dh/l), and
    a member flies the wind it drew (member 0 against `descend` in the same
    table)."""
    from parajax._dispersion.fly import member_winds, plan

    wind = {"speed": 4.0, "direction_deg": 90.0, "layer_std": 2.0, "layer_correlation": 400.0}
    p = plan(_spec(wind, samples=4000, random={}))
    alt = p.levels[0]
    assert alt[0] == H1 and alt[-1] == H0 and np.max(np.diff(alt)) <= 100.0 + 1e-9
    le, ln = p.layers
    assert le.shape == (4000, alt.size)
    np.testing.assert_allclose(le.std(axis=0), 2.0, rtol=0.06)
    np.testing.assert_allclose(ln.std(axis=0), 2.0, rtol=0.06)
    for j in (1, 4, 8):
        r = np.corrcoef(le[:, 0], le[:, j])[0, 1]
        assert r == pytest.approx(math.exp(-(alt[j] - alt[0]) / 400.0), abs=0.05)
    assert abs(np.corrcoef(le[:, 3], ln[:, 3])[0, 1]) < 0.05  # the components are independent

    small = _spec(wind, samples=8, random={})
    run = run_dispersion(small, tmp_path / "l", outputs=False)
    q = plan(small)
    w = member_winds(q.levels, {}, q.heading, H0, 8, q.layers)
    one = pj.TableWind(w.height[0], w.wind_x[0], w.wind_y[0], H0)
    d = pj.descend(CONFIG, H0, to_altitude=H1, wind=one, max_time=run.max_time,
                   save_every=run.save_every)  # fmt: skip
    # the table's kinks at its 11 levels make the adaptive steps sensitive to
    # rounding, which the batched and the single solve do differently (1463
    # and 1430 steps here): the landings agree to the solver's accuracy
    assert float(run.dataset["north"][0]) == pytest.approx(float(d.x[-1]), rel=2e-6)
    assert float(run.dataset["east"][0]) == pytest.approx(float(d.y[-1]), rel=2e-6)
    assert float(run.dataset["time_to_ground"][0]) == pytest.approx(d.time_to_ground, rel=1e-7)
    # the drift differs from member to member by the layers' errors alone
    assert np.std(np.asarray(run.dataset["east"])) > 20.0
    with pytest.raises(DispersionSpecError, match=r"wind.layer_correlation': must be in \(0"):
        load_dispersion(_spec(dict(wind, layer_correlation=0.0)))


def test_turbulence_per_member_is_isotropic_dryden_air_in_si(tmp_path):
    """[turbulence]: each member meets isotropic Dryden air of the given
    intensity (m/s) from its own stream: the samples' deviation is the
    intensity, a member's air does not depend on its chunk, and member 0
    flies the air it drew (against `descend` in the same wind)."""
    from parajax._dispersion.fly import plan
    from parajax._dispersion.turbulence import member_seeds, member_turbulence

    seeds = member_seeds(3, np.arange(1000))
    assert len(set(seeds.tolist())) == 1000 and seeds.dtype == np.uint32
    np.testing.assert_array_equal(member_seeds(3, [7]), seeds[7:8])
    air = member_turbulence({"intensity": 1.5, "scale": 533.4, "step": 0.25}, 3,
                            np.arange(64), np.ones(64), np.full(64, 5.0), 3000.0)  # fmt: skip
    v = np.asarray(air.values)
    assert v.shape[0] == 64 and v.shape[-1] == 3
    np.testing.assert_allclose(v.std(axis=(0, 1)), 1.5, rtol=0.1)
    assert member_turbulence({"intensity": 0.0, "scale": 1.0, "step": 0.25}, 3, [0], [1.0],
                             [5.0], 10.0) is None  # fmt: skip

    spec = _spec({"speed": 3.0, "direction_deg": 90.0}, samples=8,
                 turbulence={"intensity": 1.0, "step": 0.25})  # fmt: skip
    r = run_dispersion(spec, tmp_path / "t", outputs=False)
    calm = run_dispersion(dict(spec, turbulence={"intensity": 0.0}), tmp_path / "c",
                          outputs=False)  # fmt: skip
    moved = np.hypot(
        np.asarray(r.dataset["east"]) - np.asarray(calm.dataset["east"]),
        np.asarray(r.dataset["north"]) - np.asarray(calm.dataset["north"]),
    )
    assert moved.min() > 1.0  # every member met its own air
    # a member's air is its own, whatever members it is sampled with
    tab = spec["turbulence"] | {"scale": 1750 * 0.3048}
    some = member_turbulence(tab, 3, np.arange(8), np.ones(8), np.full(8, 5.0), 100.0)
    five = member_turbulence(tab, 3, [5], [1.0], [5.0], 100.0)
    np.testing.assert_array_equal(np.asarray(some.values[5]), np.asarray(five.values[0]))

    from parajax._dispersion.fly import member_winds

    q = plan(spec)
    table = member_winds(q.levels, {}, q.heading[:1], H0, 1)
    one = member_turbulence(spec["turbulence"] | {"scale": 1750 * 0.3048}, 3, [0], [1.0],
                            q.V0[:1], r.max_time)  # fmt: skip
    w = pj.CombinedWind(
        pj.TableWind(table.height[0], table.wind_x[0], table.wind_y[0], H0),
        pj.TimeSeriesWind(one.t_start[0], one.step[0], one.values[0], one.slopes[0],
                          one.curvatures[0]),
    )  # fmt: skip
    pitch = float(r.dataset["pitch"][0])
    d = pj.descend(CONFIG, H0, to_altitude=H1, wind=w, pitch=pitch, max_time=r.max_time,
                   save_every=r.save_every)  # fmt: skip
    assert float(r.dataset["north"][0]) == pytest.approx(float(d.x[-1]), rel=2e-6)
    assert float(r.dataset["east"][0]) == pytest.approx(float(d.y[-1]), rel=2e-6)
    with pytest.raises(DispersionSpecError, match=r"turbulence.intensity': must be in \[0, 20\]"):
        load_dispersion(_spec({}, turbulence={"intensity": 30.0}))


def _csv(path, rows):
    lines = ["altitude_m,speed_ms,direction_deg,temperature_K,pressure_Pa"]
    lines += [",".join(str(x) for x in r) for r in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return str(path)


def test_an_ensemble_of_profiles_one_per_member(tmp_path):
    """wind.files: member i flies profile i mod K, each as one file alone."""
    a = _csv(tmp_path / "a.csv", [(0, 3, 200, 290, 101325), (1000, 6, 220, 283, 89876),
                                  (2000, 9, 240, 276, 79495)])  # fmt: skip
    b = _csv(tmp_path / "b.csv", [(0, 8, 10, 290, 101325), (700, 5, 30, 285, 93000),
                                  (1600, 2, 60, 280, 83500),
                                  (2000, 4, 80, 276, 79495)])  # fmt: skip
    ens = run_dispersion(_spec({"files": [a, b]}, samples=4, chunk_size=4), tmp_path / "e",
                         outputs=False)  # fmt: skip
    np.testing.assert_array_equal(np.asarray(ens.dataset["draw_wind_profile"]), [0, 1, 0, 1])
    for j, f in ((0, a), (1, b)):
        one = run_dispersion(_spec({"file": f}, samples=4, chunk_size=4), tmp_path / f"o{j}",
                             outputs=False)  # fmt: skip
        for m in (j, j + 2):  # the same pitch draws: the same members
            for k in ("east", "north"):
                assert float(ens.dataset[k][m]) == pytest.approx(float(one.dataset[k][m]),
                                                                 rel=2e-6)  # fmt: skip
    with pytest.raises(DispersionSpecError, match="members of an ensemble share one atmosphere"):
        load_dispersion(_spec({"files": [a, b]}, atmosphere={"density": "profile"}))
    with pytest.raises(DispersionSpecError, match="wind.files': expected a list of 2 to 10000"):
        load_dispersion(_spec({"files": [a]}))
