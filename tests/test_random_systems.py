"""Classes that mean the same on every system: random systems over the ranges
a user can give, a slowly (algebraically) decaying swing, and a cargo canopy
in SI, each held against a much longer run or a direct scan
(docs/large-disturbance.md, "Random systems" and "A cargo canopy")."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import random_systems_table as rst

import parajax as pj
from parajax._horizon import default_horizon, late_samples

CARGO = Path(pj.__file__).resolve().parent / "examples" / "cargo.toml"
M = pj.Motion


def test_class_at_default_horizon_holds_in_a_run_8x_as_long():
    """No limit cycle that the long run shows decaying, no glide or decay
    that it shows coning or oscillating; a pitching oscillation keeps its
    amplitude, a decaying member glides or still decays."""
    rows = rst.study(48, seed=7, max_horizon=2400.0)
    assert len(rows) >= 16
    assert rst.contradictions(rows) == []
    seen = {r["short"] for r in rows}
    assert {"glide", "coning", "decaying"} <= seen, seen
    for r in rows:
        if r["short"] == r["long"] == "pitching_oscillation":
            assert r["long_pitch_amp_deg"] == pytest.approx(r["short_pitch_amp_deg"], rel=0.05)
        if r["short"] == "decaying":
            assert r["long"] in ("glide", "decaying"), r
            assert r["long_envelope_deg"] < r["short_envelope_deg"]
        if r["short"] == "coning":
            assert r["long"] == "coning", r


def _example_two():
    s = pj.System(
        k=5.086647521695277,
        i=2.502050185667869,
        r_c=0.5235602111462091,
        r_ch=0.16810222246610249,
        C_T0=0.5684702798876551,
        aero=pj.PolynomialAero(0.5003751785744301, 0.7684306581925334, -0.11064203526207073),
    )
    y0 = pj.disturb(
        s, 0.07700195356668782, 0.4677211409721906, p=0.022333709697367726, q=0.033495659978199574
    )
    return s, y0


def test_algebraic_decay_is_decaying_at_every_horizon():
    """A glide-stable system whose swing (theta 7 deg at t* = 600, alpha within
    0.3 deg of alpha0) decays as t^-1/2: decaying, never a pitching
    oscillation, with the same exponent at every horizon."""
    s, y0 = _example_two()
    assert float(pj.cna_min(s)) < float(s.aero.C_Na)  # glide-stable
    for T in (600.0, 1200.0, 2400.0, 4800.0):
        traj = pj.simulate_ensemble(s, y0[None], T, ts=np.linspace(0.75 * T, T, 121))
        c = pj.classify(traj, late_fraction=1.0)
        assert int(c.motion[0]) == M.decaying, (T, M(int(c.motion[0])))
        assert float(c.decay_exponent[0]) == pytest.approx(0.5, abs=0.06)
        assert abs(float(c.alpha_max[0]) - float(s.alpha0)) < math.radians(0.3)
        assert "decaying towards the glide" in pj.describe(c)[0]


def test_cargo_canopy_horizon_and_threshold_are_its_own():
    """The cargo canopy's default horizon follows its least-damped mode; its
    coning threshold is not verified at that horizon, because lateral
    seeds well below it are still growing there (a direct scan shows the
    first coning case keeps moving down with the horizon)."""
    s = pj.load_config(CARGO)
    t1, why = default_horizon(s)
    assert t1 == 4800.0 and "e-folding" in why
    r = pj.find_threshold(s, "lateral", "coning")
    assert r.t1 == 4800.0 and r.horizon_reason.startswith("t* = 4800")
    assert bool(r.found) and not bool(r.verified)
    assert "not settled" in str(r.reason) and "not verified" in r.message
    # the direct scan at the same horizon: every lateral seed from 3 deg up
    # is either coning or not yet settled; none is a settled glide
    lat = np.radians([3.0, 6.0, 9.0])
    n = late_samples(s, t1, 121)  # 16 samples a period of its fastest mode
    assert n > 2000
    traj = pj.simulate_ensemble(
        s, pj.disturb(s, 0.0 * lat, lat), t1, ts=np.linspace(0.75 * t1, t1, n)
    )
    motion = np.asarray(pj.classify(traj, late_fraction=1.0).motion)
    assert not np.any(motion == M.glide) and not np.any(motion == M.decaying), motion
