"""The release point (parajax/_dispersion/carp.py): the geodesic fixed point,
the release that puts the mean landing on the target, and the heading on
whose track the target lies."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import parajax as pj
from parajax._dispersion.carp import find_release, release_for
from parajax._dispersion.geo import from_latlon, to_latlon

EXAMPLES = Path(pj.__file__).resolve().parent / "examples"
CONFIG = str(EXAMPLES / "personnel.toml")


def _spec(**extra):
    spec = {
        "system": CONFIG,
        "samples": 8,
        "seed": 11,
        "chunk_size": 8,
        "max_time": 900.0,
        "release": {"latitude": 46.95, "longitude": 7.45, "altitude": 1200.0,
                    "ground_altitude": 500.0, "heading_deg": 0.0},
        "target": {"latitude": 46.96, "longitude": 7.47},
        "wind": {"speed": 6.0, "direction_deg": 250.0},
        "random": {
            "pitch_deg": {"dist": "uniform", "low": -10.0, "high": 10.0},
            "wind_scale": {"dist": "normal", "mean": 1.0, "std": 0.1, "low": 0.5},
        },
    }  # fmt: skip
    spec.update(extra)
    return spec


@pytest.mark.parametrize(
    ("target", "D"),
    [((46.96, 7.47), (1500.0, -800.0)), ((-33.9, 151.2), (40e3, 25e3)), ((89.9, 10.0), (3e3, 0))],
)
def test_release_for_puts_the_displacement_on_the_target(target, D):
    lat, lon = release_for(target, D)
    la, lo = to_latlon(lat, lon, *D)
    e, n = from_latlon(target[0], target[1], float(la), float(lo))
    assert math.hypot(float(e), float(n)) < 1e-3


def test_the_release_point_puts_the_mean_landing_on_the_target(tmp_path):
    c = find_release(_spec(), tmp_path / "c")
    assert c.miss_m < 5.0
    assert c.descents == 16 and len(c.steps) == 2
    # the flown displacement does not depend on where it is released: the
    # check run's mean displacement is the first run's, to rounding
    np.testing.assert_allclose(c.steps[1]["displacement"], c.steps[0]["displacement"],
                               rtol=0, atol=1e-6)  # fmt: skip
    # the release is the target less the mean displacement, in metres
    e, n = from_latlon(46.96, 7.47, c.latitude, c.longitude)
    assert math.hypot(e + c.displacement[0], n + c.displacement[1]) < 0.5
    saved = json.loads((tmp_path / "c" / "carp.json").read_text())
    assert saved["miss_m"] == pytest.approx(c.miss_m) and saved["descents"] == 16
    assert "mean landing" in c.describe()
    # a rerun finds every dispersion done
    again = find_release(_spec(), tmp_path / "c")
    assert again.dispersion.chunks_run == 0 and again.latitude == c.latitude


def test_the_heading_puts_the_target_on_the_carrier_s_track(tmp_path):
    """In a uniform wind from 250 deg the glide and the drift line up only
    flying downwind (heading 70 deg): the fixed point finds it."""
    c = find_release(_spec(), tmp_path / "h", heading=True)
    assert c.converged, c.reason
    assert c.miss_m < 5.0
    assert abs(c.steps[-2]["track_miss_m"]) < 1.0
    assert c.heading_deg == pytest.approx(70.0, abs=0.5)
    # the release, on that heading, lies short of the target along the track
    e, n = from_latlon(c.latitude, c.longitude, 46.96, 7.47)
    assert math.degrees(math.atan2(e, n)) == pytest.approx(c.heading_deg, abs=0.5)
    assert c.descents == 8 * len(c.steps)


def test_errors(tmp_path):
    spec = _spec()
    del spec["target"]
    with pytest.raises(ValueError, match=r"target: the release point needs a \[target\]"):
        find_release(spec, tmp_path / "x")
    ring = _spec(random={"heading_deg": {"dist": "uniform", "low": 0.0, "high": 360.0}})
    with pytest.raises(ValueError, match="random.heading_deg draws the glide's azimuth"):
        find_release(ring, tmp_path / "x", heading=True)
    with pytest.raises(ValueError, match="max_steps must be a positive integer"):
        find_release(_spec(), tmp_path / "x", max_steps=0)


def test_cli_carp_prints_the_release_point(tmp_path, capsys):
    from parajax._cli.main import main

    spec = tmp_path / "s.toml"
    d = _spec()
    lines = [f"{k} = {json.dumps(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k in ("release", "target", "wind"):
        lines.append(f"[{k}]")
        lines += [f"{a} = {json.dumps(b)}" for a, b in d[k].items()]
    spec.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert main(["carp", str(spec), "--out", str(tmp_path / "o"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["miss_m"] < 5.0 and out["descents"] == 16
    assert out["check_run"]["samples"] == 8
    assert main(["carp", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]) == 2
