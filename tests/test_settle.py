"""Motions that have not settled: `Motion.unsettled` and `simulate_until_settled`.

References: the exact coning solution (`coning`, Eqs. 33-38) for the SAND
runs, and a single long `simulate_ensemble` run for the continued solve.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import parajax as pj
from parajax._classify import simulate_until_settled

# A glide still decaying at t* = 600 (case 1308 of parajax/examples/random_disturbances.toml):
# beta peaks above 2 deg while alpha stays within 0.13 deg of alpha0.
C_NA = 0.46766347980836454
PITCH, LATERAL, Q = 17.392507230532537, 11.466535121483547, 0.012548640578285392


def _example():
    s = pj.presets.white_wolf(C_Na=C_NA)
    return s, pj.disturb(s, math.radians(PITCH), math.radians(LATERAL), q=Q)


def _classify_at(system, y0, t1, n_late=121):
    ts = np.linspace(0.75 * t1, t1, n_late)
    traj = pj.simulate_ensemble(system, y0[None], t1, ts=ts)
    return pj.classify(traj, late_fraction=1.0)


def test_decaying_glide_is_decaying_not_a_pitching_oscillation():
    s, y0 = _example()
    m600 = _classify_at(s, y0, 600.0)
    assert int(m600.motion[0]) == pj.Motion.decaying
    assert float(m600.coning_angle_range[0]) > math.radians(2.0)  # beta still above 2 deg
    assert abs(float(m600.alpha_max[0]) - float(s.alpha0)) < math.radians(0.2)
    assert int(_classify_at(s, y0, 1200.0).motion[0]) == pj.Motion.glide

    run = simulate_until_settled(s, y0, 600.0, max_t1=4800.0)
    assert int(run.summary.motion) == pj.Motion.glide
    assert float(run.t_settled) == 1200.0 and float(run.t_end) == 1200.0
    # capped before it settles: reported as decaying, with its measures
    capped = simulate_until_settled(s, y0, 600.0, max_t1=600.0)
    assert int(capped.summary.motion) == pj.Motion.decaying
    assert np.isnan(float(capped.t_settled))
    assert float(capped.summary.pitch_amplitude) > 0


def test_continued_run_equals_one_long_run():
    """Continuing from the state at t* = 600 gives the late window of a
    single run to 1200 (the system is autonomous), to the solver tolerance."""
    s, y0 = _example()
    tol = dict(rtol=1e-10, atol=1e-12)
    run = simulate_until_settled(s, y0, 600.0, max_t1=1200.0, **tol)
    ts = np.asarray(run.late_ts)
    assert ts[0] == 900.0 and ts[-1] == 1200.0
    one = pj.simulate_ensemble(s, y0[None], 1200.0, ts=ts, **tol)
    got, ref = np.asarray(run.late_state), np.asarray(one.state[0])
    # velocities, rates and attitude; the position (x, y, z ~ 1e2-1e3) relatively
    np.testing.assert_allclose(got[:, :9], ref[:, :9], atol=1e-7)
    np.testing.assert_allclose(got[:, 9:], ref[:, 9:], rtol=1e-7, atol=1e-6)


def test_sand_lateral_runs_settle_into_the_exact_coning():
    """SAND at t* = 3000 after 25 and 40 deg lateral disturbances: the
    180,600 ft runs are still converging (unsettled, never pitching); with
    settling on, every run is coning at the beta and gamma-dot of Eqs. 35-37."""
    alts = (180600, 143300, 121800)
    systems = [pj.presets.sand(a) for a in alts]
    batch = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *systems)
    batch = jax.tree_util.tree_map(lambda x: jnp.repeat(x, 2, axis=0), batch)
    lateral = np.radians(np.tile([25.0, 40.0], 3))
    y0 = pj.disturb(batch, 0.0, lateral)
    first = pj.classify(
        pj.simulate_ensemble(batch, y0, 3000.0, ts=np.linspace(2250.0, 3000.0, 301)),
        late_fraction=1.0,
    )
    codes = np.asarray(first.motion)
    assert not np.any(codes == pj.Motion.pitching_oscillation)
    assert np.all(codes[:2] == pj.Motion.unsettled)  # 180,600 ft: still converging

    run = simulate_until_settled(batch, y0, 3000.0, max_t1=24000.0, n_late=301)
    assert np.all(np.asarray(run.summary.motion) == pj.Motion.coning)
    assert np.all(np.asarray(run.t_settled)[2:] == 3000.0)
    for j, s in enumerate([s for s in systems for _ in range(2)]):
        sol = pj.coning(s)
        assert float(run.summary.coning_angle[j]) == pytest.approx(float(sol.beta), abs=1e-4)
        assert abs(float(run.summary.coning_rate[j])) == pytest.approx(
            float(sol.gamma_dot), rel=1e-3
        )


def test_bad_arguments():
    s, y0 = _example()
    with pytest.raises(ValueError, match="max_t1 must be"):
        simulate_until_settled(s, y0, 600.0, max_t1=300.0)
    with pytest.raises(ValueError, match="growth must be"):
        simulate_until_settled(s, y0, 600.0, max_t1=1200.0, growth=1.0)
    with pytest.raises(ValueError, match="late_fraction"):
        simulate_until_settled(s, y0, 600.0, max_t1=1200.0, late_fraction=0.0)
