"""Landing ellipses against their normal coverage on 10 000 members: with
Gaussian wind uncertainty and a fixed glide azimuth the landings are a
Gaussian cloud, and the k-sigma ellipse of the sample covariance holds
1 - exp(-k^2/2) of them (within 2 %, for k = 1, 2, 3)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import parajax as pj
from parajax._dispersion.run import run_dispersion

CONFIG = str(Path(pj.__file__).resolve().parent / "examples" / "personnel.toml")


def test_ellipse_coverage_over_ten_thousand_members(tmp_path):
    n = 10_000
    spec = {
        "system": CONFIG,
        "samples": n,
        "seed": 5,
        "chunk_size": 2500,
        "release": {"latitude": 46.95, "longitude": 7.45, "altitude": 700.0,
                    "ground_altitude": 500.0, "heading_deg": 30.0},
        "wind": {"speed": 6.0, "direction_deg": 250.0},
        "random": {
            "wind_east": {"dist": "normal", "mean": 0.0, "std": 1.5},
            "wind_north": {"dist": "normal", "mean": 0.0, "std": 1.0},
            "wind_scale": {"dist": "normal", "mean": 1.0, "std": 0.1, "low": 0.5, "high": 1.5},
        },
    }  # fmt: skip
    r = run_dispersion(spec, tmp_path / "run", outputs=False, progress=False)
    assert int(np.asarray(r.dataset["landed"]).sum()) == n
    assert r.stats.shape == "ellipse"
    for el in r.stats.ellipses:
        assert abs(el.coverage - (1.0 - math.exp(-(el.k**2) / 2.0))) < 0.02, el
    # the cloud is the wind's: its spread is the wind's spread times the time
    # to ground (the wind adds W T to a landing that is otherwise the same)
    T = float(np.median(np.asarray(r.dataset["time_to_ground"])))
    east = np.asarray(r.dataset["east"])
    north = np.asarray(r.dataset["north"])
    assert np.ptp(np.asarray(r.dataset["time_to_ground"])) < 1e-6 * T
    we = -6.0 * math.sin(math.radians(250.0))
    wn = -6.0 * math.cos(math.radians(250.0))
    sd_e = math.hypot(1.5, 0.1 * we) * T
    sd_n = math.hypot(1.0, 0.1 * wn) * T
    assert np.std(east) / sd_e == pytest.approx(1.0, rel=0.03)
    assert np.std(north) / sd_n == pytest.approx(1.0, rel=0.03)
