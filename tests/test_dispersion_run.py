"""`parajax dispersion` (parajax/_dispersion/spec.py, run.py): the spec and
its errors, the drift in a uniform wind against the still-air members, the
drift through a sounding against the quasi-steady integral, resume after an
interrupted run, and the GIS files read back.

The runs are small (8 members a chunk, one compiled solve shared by the
uniform-wind tests: the same chunk size, members and wind shape)."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import geojson
import numpy as np
import pytest
import zarr

import parajax as pj
from parajax._cli.main import main
from parajax._dispersion import fly as fly_mod
from parajax._dispersion import read_profile
from parajax._dispersion.fly import rotate
from parajax._dispersion.run import run_dispersion
from parajax._dispersion.spec import DispersionSpecError, load_dispersion

EXAMPLES = Path(pj.__file__).resolve().parent / "examples"
CONFIG = str(EXAMPLES / "personnel.toml")
SOUNDING = str(EXAMPLES / "winds" / "sounding_wyoming.txt")
H0, H1 = 1500.0, 500.0


def _spec(wind, samples=8, **extra):
    spec = {
        "system": CONFIG,
        "samples": samples,
        "seed": 7,
        "chunk_size": 8,
        "max_time": 900.0,
        "release": {"latitude": 46.95, "longitude": 7.45, "altitude": H0, "ground_altitude": H1},
        "wind": wind,
        "random": {"pitch_deg": {"dist": "uniform", "low": -15.0, "high": 15.0}},
    }
    spec.update(extra)
    return spec


def _toml(path: Path, text: str) -> str:
    path.write_text(text, encoding="utf-8")
    return str(path)


# -- the drift in a uniform wind -----------------------------------------------


def test_uniform_wind_drift_is_wind_times_time_to_ground(tmp_path):
    """In a uniform steady wind W, every member's landing minus the same
    member's still-air landing is W times its time to ground (1e-6
    relative), the time to ground is the still air's, and it is `descend`'s."""
    W, direction = 7.0, 250.0
    windy = run_dispersion(
        _spec({"speed": W, "direction_deg": direction}), tmp_path / "w", outputs=False
    )
    still = run_dispersion(
        _spec({"speed": 0.0, "direction_deg": direction}), tmp_path / "s", outputs=False
    )
    a, b = windy.dataset, still.dataset
    assert bool(np.all(a["landed"] == 1)) and bool(np.all(b["landed"] == 1))
    T = np.asarray(a["time_to_ground"])
    np.testing.assert_allclose(T, np.asarray(b["time_to_ground"]), rtol=1e-6)
    # the members differ (their release pitch), so their times do
    assert np.ptp(T) > 1e-3
    d = math.radians(direction)
    we, wn = -W * math.sin(d), -W * math.cos(d)  # toward east, north
    de = np.asarray(a["east"]) - np.asarray(b["east"])
    dn = np.asarray(a["north"]) - np.asarray(b["north"])
    err = np.hypot(de - we * T, dn - wn * T) / (W * T)
    assert err.max() < 1e-6, err
    # the still-air glide goes along the heading (north): east is 0
    assert np.abs(np.asarray(b["east"])).max() < 1e-6 * np.abs(np.asarray(b["north"])).max()

    # member 3 alone, as `descend` flies it with the run's options
    wind = pj.TableWind([H1, H0], [wn, wn], [we, we], H0)
    pitch = float(a["pitch"][3])
    assert pitch == pytest.approx(math.radians(float(a["draw_pitch_deg"][3])))
    d3 = pj.descend(
        CONFIG, H0, to_altitude=H1, wind=wind, pitch=pitch,
        max_time=windy.max_time, save_every=windy.save_every,
    )  # fmt: skip
    assert float(a["time_to_ground"][3]) == pytest.approx(d3.time_to_ground, rel=1e-9)
    assert float(a["north"][3]) == pytest.approx(float(d3.x[-1]), rel=1e-9)
    assert float(a["east"][3]) == pytest.approx(float(d3.y[-1]), rel=1e-9)


def test_rotate_is_east_north_at_heading_zero_and_turns_clockwise():
    from parajax._dispersion import east_north

    x, y = np.array([3.0, -1.0]), np.array([2.0, 5.0])
    np.testing.assert_array_equal(np.array(rotate(x, y, 0.0)), np.array(east_north(x, y)))
    e, n = rotate(1.0, 0.0, 90.0)  # x1 pointing east
    assert (e, n) == pytest.approx((1.0, 0.0), abs=1e-15)


# -- resume ------------------------------------------------------------------


def test_resume_after_interruption_gives_identical_results(tmp_path, monkeypatch, capsys):
    wind = {"speed": 5.0, "direction_deg": 200.0}
    spec = _spec(wind, samples=20, target={"latitude": 46.96, "longitude": 7.46})
    spec["random"]["release_east"] = {"dist": "normal", "mean": 0.0, "std": 40.0}
    # the reference run, in one go, through the command line
    ref_path = tmp_path / "spec.toml"
    ref_path.write_text(_as_toml(spec), encoding="utf-8")
    assert main(["dispersion", str(ref_path), "--out", str(tmp_path / "ref"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["samples"] == 20 and summary["chunks_run"] == 3
    # each member's class at landing is counted
    assert sum(summary["landing_classes"].values()) == 20
    for k in ("dataset", "geojson", "kml", "figure", "summary"):
        assert Path(summary["files"][k]).is_file()

    # interrupted after its first chunk
    calls = []
    real = fly_mod.descend_batch

    def dies_second(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(fly_mod, "descend_batch", dies_second)
    with pytest.raises(KeyboardInterrupt):
        run_dispersion(str(ref_path), tmp_path / "cut")
    monkeypatch.setattr(fly_mod, "descend_batch", real)
    store = zarr.open_group(str(tmp_path / "cut" / "members.zarr"), mode="r")
    assert list(store["chunk_done"][:]) == [1, 0, 0]
    assert not (tmp_path / "cut" / "members.zarr.lock").exists()
    again = run_dispersion(str(ref_path), tmp_path / "cut")
    assert (again.chunks_run, again.chunks_skipped) == (2, 1)
    ref = run_dispersion(str(ref_path), tmp_path / "ref", outputs=False)
    assert (ref.chunks_run, ref.chunks_skipped) == (0, 3)
    for k in ref.dataset.data_vars:
        np.testing.assert_array_equal(np.asarray(again.dataset[k]), np.asarray(ref.dataset[k]))

    # the landing point is the release error plus the flown displacement
    ds = ref.dataset
    np.testing.assert_allclose(
        np.asarray(ds["east"]), np.asarray(ds["y1"]) + np.asarray(ds["release_east"]), rtol=1e-12
    )
    # another spec on the same directory is refused, naming what differs
    other = dict(spec, seed=8)
    with pytest.raises(ValueError, match=r"holds a run of another spec \(it differs in seed\)"):
        run_dispersion(other, tmp_path / "ref")

    # the GIS files read back: every landing, the origin and three ellipses
    with open(summary["files"]["geojson"], encoding="utf-8") as f:
        assert geojson.load(f).is_valid
    with open(summary["files"]["geojson"], encoding="utf-8") as f:
        fc = json.load(f)  # geojson.load rounds to 6 decimals; the file has 9
    kinds = [feat["properties"]["feature"] for feat in fc["features"]]
    assert kinds.count("landing") == 20 and kinds.count("origin") == 1
    assert len(fc["features"]) == 1 + 20 + 3
    pts = {
        feat["properties"]["member"]: feat["geometry"]["coordinates"]
        for feat in fc["features"]
        if feat["properties"]["feature"] == "landing"
    }
    for m in range(20):
        lon, lat = pts[m]
        assert lat == pytest.approx(float(ds["latitude"][m]), abs=1e-8)
        assert lon == pytest.approx(float(ds["longitude"][m]), abs=1e-8)
    kml = ET.parse(summary["files"]["kml"]).getroot()
    ns = "{http://www.opengis.net/kml/2.2}"
    assert len(kml.findall(f".//{ns}Placemark")) == 1 + 20 + 3
    # the one-screen summary says where the ellipses are and what they hold
    text = ref.describe()
    assert "1-sigma ellipse" in text and "of landings (normal: 39.3%)" in text
    assert "mean from target" in text


def _as_toml(spec: dict) -> str:
    lines, tables = [], []
    for k, v in spec.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    for k, v in tables:
        if k == "random":
            for name, d in v.items():
                lines.append(f"[random.{name}]")
                lines += [f"{a} = {json.dumps(b)}" for a, b in d.items()]
        else:
            lines.append(f"[{k}]")
            lines += [f"{a} = {json.dumps(b)}" for a, b in v.items()]
    return "\n".join(lines) + "\n"


# -- a sounding: the drift against the quasi-steady integral ---------------------


def test_sounding_drift_agrees_with_the_quasi_steady_integral(tmp_path):
    """With no dispersion, the drift through the sounding agrees with the
    quasi-steady integral D = int W(h)/w(h) dh over the descent (w the steady
    descent speed at h, computed here from the standard atmosphere and the
    glide's V0 and alpha0), within 0.5 % of |D|.

    The glide does not simply add to D: the wind's shear turns the glide's
    azimuth (the lateral mode is neutral, Eq. 30; about 28 deg clockwise
    here), so "landing minus the still-air glide" misses D by about a quarter
    of it. The glide keeps its length, the steady glide's in the air, so the
    landing lies on the circle of the still-air glide's length about D."""
    from parajax._atmosphere import density

    r = run_dispersion(_spec({"file": SOUNDING}, samples=1, random={}), tmp_path / "w",
                       outputs=False)  # fmt: skip
    s = run_dispersion(
        _spec({"file": SOUNDING, "speed_scale": 0.0}, samples=1, random={}),
        tmp_path / "s",
        outputs=False,
    )
    land = np.array([float(r.dataset["east"][0]), float(r.dataset["north"][0])])
    glide = np.array([float(s.dataset["east"][0]), float(s.dataset["north"][0])])

    system = pj.load_config(CONFIG)
    V0 = float(r.dataset["V0"][0])
    h = np.linspace(H1, H0, 4001)
    rho = np.array([density(x) for x in h])
    w = V0 * np.sqrt(density(H0) / rho) * math.cos(float(system.alpha0))
    T = np.trapezoid(1.0 / w, h)
    assert float(s.dataset["time_to_ground"][0]) == pytest.approx(T, rel=5e-3)
    e, n = read_profile(SOUNDING).east_north(h)
    D = np.array([np.trapezoid(e / w, h), np.trapezoid(n / w, h)])
    assert np.hypot(*D) > 500.0  # a drift worth comparing
    assert abs(np.hypot(*(land - D)) - np.hypot(*glide)) < 5e-3 * np.hypot(*D)
    # the glide turned: the naive difference is far off
    assert np.hypot(*(land - glide - D)) > 0.1 * np.hypot(*D)


# -- the spec ------------------------------------------------------------------

GOOD = f"""\
system = "{CONFIG}"
samples = 10
[release]
latitude = 46.95
longitude = 7.45
altitude = 1500.0
ground_altitude = 500.0
"""


@pytest.mark.parametrize(
    ("extra", "line", "message"),
    [
        ("[random.payload_mass]\ndist = 'normal'\nmean = 10.0\nstd = 5.0\n", 8,
         "key 'random.payload_mass': a normal payload mass m_p reaches"),
        ("[random.payload_mass]\ndist = 'uniform'\nlow = -1.0\nhigh = 5.0\n", 10,
         "key 'random.payload_mass.low': payload mass m_p must be in (0, inf) kg, got low = -1"),
        ("[random.pitch_deg]\ndist = 'uniform'\nlow = -200.0\nhigh = 5.0\n", 10,
         "key 'random.pitch_deg.low': release pitch displacement must be in [-180, 180] deg"),
        ("[random.payload]\ndist = 'uniform'\nlow = 1.0\nhigh = 5.0\n", 8,
         "key 'random.payload': not a quantity a dispersion draws; did you mean 'payload_mass'?"),
        ("[random.wind_scale]\ndist = 'gauss'\n", 9,
         "key 'random.wind_scale.dist': must be one of"),
        ("[wind]\nspeed = 200.0\ndirection_deg = 10.0\n", 9,
         "key 'wind.speed': must be in [0, 150] m/s, got 200.0"),
        ("[wind]\nspeed = 5.0\n", 8, "key 'wind.direction_deg': missing required key"),
        ("[wind]\nfile = 'nope.csv'\n", 9,
         "key 'wind.file': wind profile 'nope.csv' does not exist"),
        ("[wind]\nspead = 5.0\n", 9, "key 'wind.spead': unknown key; did you mean 'speed'?"),
        ("[target]\nlatitude = 95.0\nlongitude = 7.0\n", 9,
         "key 'target.latitude': must be in [-90, 90] deg, got 95.0"),
    ],
)  # fmt: skip
def test_spec_errors_are_one_line_at_the_key(tmp_path, extra, line, message):
    path = _toml(tmp_path / "d.toml", GOOD + extra)
    with pytest.raises(DispersionSpecError) as err:
        load_dispersion(path)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"{path}:{line}: "), text
    assert message in text, text


@pytest.mark.parametrize(
    ("good", "bad", "line", "message"),
    [
        ("samples = 10", "samples = 0", 2, "key 'samples': must be in [1, 1e+07], got 0"),
        ("samples = 10", "samples = 2.5", 2, "key 'samples': must be an integer, got 2.5"),
        ("ground_altitude = 500.0", "ground_altitude = 1600.0", 7,
         "key 'release.ground_altitude': must be below release.altitude = 1500 m, got 1600"),
        ("latitude = 46.95", "latitud = 46.95", 4,
         "key 'release.latitud': unknown key; did you mean 'latitude'?"),
        (f'system = "{CONFIG}"', 'system = "missing.toml"', 1,
         "key 'system': config file 'missing.toml' does not exist"),
    ],
)  # fmt: skip
def test_spec_errors_of_the_top_keys(tmp_path, good, bad, line, message):
    path = _toml(tmp_path / "d.toml", GOOD.replace(good, bad))
    with pytest.raises(DispersionSpecError) as err:
        load_dispersion(path)
    assert str(err.value).startswith(f"{path}:{line}: "), str(err.value)
    assert message in str(err.value)


def test_a_missing_table_points_at_the_file(tmp_path):
    path = _toml(tmp_path / "d.toml", f'system = "{CONFIG}"\nsamples = 3\n')
    with pytest.raises(DispersionSpecError, match=r"key 'release': missing required key"):
        load_dispersion(path)


def test_draws_are_reproducible_and_independent_of_the_other_variables(tmp_path):
    a = load_dispersion(_toml(tmp_path / "a.toml", GOOD))
    spec = dict(_spec({}, samples=50))
    one = load_dispersion(spec).draw()
    scale = {"dist": "normal", "mean": 1.0, "std": 0.1, "low": 0.5}
    spec2 = dict(spec, random=dict(spec["random"], wind_scale=scale))
    two = load_dispersion(spec2).draw()
    np.testing.assert_array_equal(one["pitch_deg"], two["pitch_deg"])
    assert two["wind_scale"].min() >= 0.5
    assert one["pitch_deg"].min() >= -15.0 and one["pitch_deg"].max() <= 15.0
    other = load_dispersion(dict(spec, seed=8)).draw()
    assert not np.array_equal(one["pitch_deg"], other["pitch_deg"])
    assert a.samples == 10


def test_cli_refuses_a_missing_spec_before_jax(tmp_path, capsys):
    assert main(["dispersion", str(tmp_path / "no.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "dispersion spec does not exist" in err


def test_a_profile_short_of_the_release_is_refused_at_its_key(tmp_path):
    text = (
        GOOD.replace("altitude = 1500.0", "altitude = 40000.0") + f"[wind]\nfile = '{SOUNDING}'\n"
    )
    path = _toml(tmp_path / "d.toml", text)
    with pytest.raises(DispersionSpecError) as err:
        load_dispersion(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}:9: key 'wind.file': ") and "leaves the profile's range" in msg
    # held at its ends where asked
    held = load_dispersion(_toml(tmp_path / "h.toml", text + "outside = 'hold'\n"))
    assert held.profile is not None and held.profile.span[1] < 40000.0


def test_a_changed_config_is_refused_on_resume(tmp_path):
    from parajax._dispersion.run import _check_store

    config = tmp_path / "c.toml"
    config.write_text(Path(CONFIG).read_text(encoding="utf-8"), encoding="utf-8")
    spec = _spec({}, system=str(config))
    _check_store(str(tmp_path / "run"), load_dispersion(spec).to_json())
    _check_store(str(tmp_path / "run"), load_dispersion(spec).to_json())  # the same: resumes
    config.write_text(config.read_text().replace("mass = 100.0", "mass = 110.0"))
    with pytest.raises(ValueError, match=r"another spec \(it differs in digests\)"):
        _check_store(str(tmp_path / "run"), load_dispersion(spec).to_json())


def test_random_heading_in_a_uniform_wind_lands_on_a_ring_about_the_drift(tmp_path):
    """Headings drawn all round, in a uniform wind: each member glides the
    same distance R (the still-air glide) in its own direction and drifts W T
    with the others, so the landings are a ring of radius R about W T,
    reported as a ring. The members do not depend on the chunks they fly in."""
    W, direction = 5.0, 300.0
    spec = _spec(
        {"speed": W, "direction_deg": direction},
        samples=16,
        random={"heading_deg": {"dist": "uniform", "low": 0.0, "high": 360.0}},
    )
    r = run_dispersion(spec, tmp_path / "r", outputs=False)
    ds = r.dataset
    T = np.asarray(ds["time_to_ground"])
    np.testing.assert_allclose(T, T[0], rtol=1e-6)  # the heading changes nothing in the air
    d = math.radians(direction)
    centre = np.array([-W * math.sin(d), -W * math.cos(d)]) * T[0]
    still = run_dispersion(_spec({"speed": 0.0, "direction_deg": 0.0}, samples=8, random={}),
                           tmp_path / "s", outputs=False)  # fmt: skip
    R = float(still.dataset["north"][0])  # heading 0: the glide goes north
    dist = np.hypot(np.asarray(ds["east"]) - centre[0], np.asarray(ds["north"]) - centre[1])
    np.testing.assert_allclose(dist, R, rtol=1e-6)
    # each glide points along its heading
    az = np.degrees(
        np.arctan2(np.asarray(ds["east"]) - centre[0], np.asarray(ds["north"]) - centre[1])
    )
    turn = (az - np.asarray(ds["heading_deg"]) + 180.0) % 360.0 - 180.0
    assert np.abs(turn).max() < 1e-4
    assert r.stats.shape == "ring"
    assert r.stats.ring.radius == pytest.approx(R, rel=1e-4)
    assert np.hypot(*(np.asarray(r.stats.ring.center) - centre)) < 1e-3 * R
    assert "the landings form a ring" in r.describe()

    # the same members in chunks of 4 (another compiled solve): the same descents
    four = run_dispersion(dict(spec, chunk_size=4), tmp_path / "four", outputs=False)
    assert four.chunks_run == 4
    for k in ("east", "north", "time_to_ground", "max_swing_deg", "num_steps"):
        np.testing.assert_array_equal(np.asarray(four.dataset[k]), np.asarray(ds[k]))
