import math

import numpy as np

import parajax as pj


def test_glide_is_equilibrium():
    system = pj.presets.white_wolf()
    f = pj.vector_field(0.0, pj.glide_state(system), system)
    np.testing.assert_allclose(f[:9], 0.0, atol=1e-14)


def test_basic_lateral_40_cones_near_paper():
    system = pj.presets.white_wolf()
    traj = pj.simulate(system, pj.disturb(system, 0.0, math.radians(40.0)), 400.0)
    s = pj.classify(traj)
    assert pj.Motion(int(s.motion)) is pj.Motion.coning
    # paper: beta = 38.7 deg, gamma-dot = 0.493, Vc = 1.038
    assert abs(math.degrees(float(s.coning_angle)) - 38.7) < 0.2
    assert abs(abs(float(s.coning_rate)) - 0.493) < 0.01
