"""`simulate` against the independent SciPy reference; batching; gradients.

Most checks share one mixed batch, integrated in a single `simulate` call
(one compilation): 24 random parameter + disturbance sets, three cases that
pass through theta = 90 deg, and one tumbling member. The same batch then
shows that one member tumbling out of the aero model's range neither stops
nor changes the others.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from helpers import (
    concat_params,
    make_batch,
    paper_params,
    pj_as_ref,
    random_params,
    state_error,
)

import parajax as pj
from parajax._state import quat_to_dcm

N_RANDOM = 24
T1 = 100.0
TS = np.linspace(0.0, T1, 201)
TIGHT = dict(rtol=1e-11, atol=1e-13)
REF_TIGHT = dict(rtol=1e-11, atol=1e-13)

# Indices of the special members after the random ones.
PLANAR_90 = N_RANDOM  # basic system, q = 1: pitches through 90 deg and back
PLANAR_LOOP = N_RANDOM + 1  # basic system, q = 3: loops over, theta through +-180 deg
SPATIAL_90 = N_RANDOM + 2  # basic system, q = 1 and phi = 0.5 deg: 3-D, by 90 deg
TUMBLER = N_RANDOM + 3  # unstable system, q = 3: flips backwards, leaves alpha range


@pytest.fixture(scope="module")
def mixed():
    par, dist = concat_params(
        random_params(N_RANDOM, seed=2026),
        paper_params(0.552, q=1.0),
        paper_params(0.552, q=3.0),
        paper_params(0.552, q=1.0, lateral=math.radians(0.5)),
        paper_params(0.152, q=3.0),
    )
    system, y0, refs, ref_y0 = make_batch(par, dist)
    traj = pj.simulate(system, y0, T1, ts=TS, **TIGHT)
    return system, y0, refs, ref_y0, traj


@pytest.fixture(scope="module")
def reference_runs(mixed):
    """Reference solutions of the random members, saved at TS."""
    _, _, refs, ref_y0, _ = mixed
    return [ref.solve(refs[j], ref_y0[j], T1, t_eval=TS, **REF_TIGHT) for j in range(N_RANDOM)]


# -- Must show 1: agreement with the reference ------------------------------


def test_random_sets_match_reference_at_t100(mixed, reference_runs):
    """>= 20 random parameter + disturbance sets: relative error <= 1e-6 at t* = 100
    in u v w p q, the Euler angles (from the quaternion) and x y z."""
    *_, traj = mixed
    assert np.all(np.asarray(traj.result[:N_RANDOM]) == pj.Result.success)
    worst = 0.0
    for j, sol in enumerate(reference_runs):
        assert sol.status == 0
        for t_index in (100, 200):  # t* = 50 and t* = 100
            err = state_error(pj_as_ref(traj, j, t_index), sol.y[:, t_index])
            worst = max(worst, err.max())
    assert worst <= 1e-6, worst


def test_random_sets_cover_distinct_motions(mixed, reference_runs):
    """The random sets are not all trivially back at the glide: some end far
    from it (large coning or oscillation angles), so the agreement above is
    tested on real nonlinear motion."""
    _, _, refs, _, _ = mixed
    beta_end = [float(ref.coning_angle(sol.y[5, -1], sol.y[6, -1])) for sol in reference_runs]
    assert max(beta_end) > math.radians(30.0)
    assert min(beta_end) < math.radians(5.0)


# -- Must show 5: through theta = 90 deg --------------------------------------


def _pitch_of_axis(traj, j):
    """Unwrapped in-plane pitch of the symmetry axis: atan2(-R31, R33)."""
    R = np.asarray(quat_to_dcm(traj.quat[j]))
    return np.unwrap(np.arctan2(-R[:, 2, 0], R[:, 2, 2]))


@pytest.mark.parametrize("member, through", [(PLANAR_90, 90.0), (PLANAR_LOOP, 360.0)])
def test_planar_motion_through_vertical_matches_reference(mixed, member, through):
    """In the glide plane (phi = 0) the reference's Eq. 2 reduces to
    d(theta)/dt* = q and stays valid through theta = 90 deg, so the two can be
    compared over the whole run, in convention-independent terms."""
    system, _, refs, ref_y0, traj = mixed
    assert int(traj.result[member]) == pj.Result.success
    pitch = _pitch_of_axis(traj, member)
    assert np.degrees(np.max(np.abs(pitch))) > through
    sol = ref.solve(refs[member], ref_y0[member], T1, t_eval=TS, **REF_TIGHT)
    assert sol.status == 0
    np.testing.assert_allclose(pitch, sol.y[5], atol=1e-6)
    R = np.asarray(quat_to_dcm(traj.quat[member]))
    Rref = np.stack([ref.dcm(th, ph, ps) for th, ph, ps in sol.y[5:8].T])
    np.testing.assert_allclose(R, Rref, atol=1e-6)
    for name, row in (("u", 0), ("w", 2), ("q", 4), ("x", 8), ("z", 10)):
        a = np.asarray(getattr(traj, name)[member])
        np.testing.assert_allclose(a, sol.y[row], rtol=1e-6, atol=1e-6, err_msg=name)
    np.testing.assert_allclose(np.asarray(traj.v[member]), 0.0, atol=1e-13)


def test_spatial_motion_through_vertical(mixed):
    """Out of the glide plane the Euler form is singular at theta = 90 deg
    (tan, sec in Eqs. 2-3). A 3-D path passes it at a small distance (here
    0.4 deg), where phi and psi swing through 180 deg in a fraction of a time
    unit. parajax's quaternion integrates through without blow-up, and the
    run agrees with the reference wherever the reference's Euler angles are
    well-conditioned (|theta| < 85 deg), before and after the passage; the
    rotation matrix agrees everywhere."""
    system, _, refs, ref_y0, traj = mixed
    j = SPATIAL_90
    assert int(traj.result[j]) == pj.Result.success
    assert np.all(np.isfinite(np.asarray(traj.state[j])))
    theta = np.degrees(np.asarray(traj.theta[j]))
    assert theta.max() > 89.5
    assert np.max(np.abs(np.linalg.norm(np.asarray(traj.quat[j]), axis=-1) - 1.0)) < 1e-8
    sol = ref.solve(refs[j], ref_y0[j], T1, t_eval=TS, **REF_TIGHT)
    assert sol.status == 0
    ok = np.abs(sol.y[5]) < math.radians(85.0)
    assert ok.sum() > 150 and not ok.all()
    assert TS[~ok].max() < TS[ok].max()  # compared after the passage too
    for k in np.flatnonzero(ok):
        err = state_error(pj_as_ref(traj, j, k), sol.y[:, k])
        assert err.max() < 1e-6, (TS[k], err)
    R = np.asarray(quat_to_dcm(traj.quat[j]))
    Rref = np.stack([ref.dcm(th, ph, ps) for th, ph, ps in sol.y[5:8].T])
    np.testing.assert_allclose(R, Rref, atol=1e-6)


# -- Must show 3 and 6: batches ----------------------------------------------


def test_vmap_equals_loop_of_single_solves(mixed):
    """Members solved alone (batch shape ()) give the batch's numbers exactly,
    including a member next to the tumbling one."""
    system, y0, *_, traj = mixed
    for j in (0, 7, PLANAR_90, SPATIAL_90, TUMBLER):
        sys_j = jax.tree_util.tree_map(lambda a, j=j: a[j], system)
        solo = pj.simulate(sys_j, y0[j], T1, ts=TS, **TIGHT)
        assert solo.state.shape == (TS.size, 12)
        np.testing.assert_array_equal(np.asarray(solo.state), np.asarray(traj.state[j]))
        assert int(solo.result) == int(traj.result[j])
        assert int(solo.num_steps) == int(traj.num_steps[j])
        assert float(solo.t_end) == float(traj.t_end[j])


def test_tumbling_member_ends_promptly(mixed):
    """The unstable system hit with q = 3 flips backwards (alpha -> 180 deg,
    a true singularity of the model). It stops at the aero model's range
    with its own code after a few time units, spending a small fraction of
    the steps the others need; it is classified as tumbling."""
    *_, traj = mixed
    codes = np.asarray(traj.result)
    assert codes[TUMBLER] == pj.Result.left_alpha_range
    assert np.all(np.delete(codes, TUMBLER) == pj.Result.success)
    assert float(traj.t_end[TUMBLER]) < 10.0
    steps = np.asarray(traj.num_steps)
    assert steps[TUMBLER] < 0.25 * np.median(np.delete(steps, TUMBLER))
    valid = np.asarray(traj.valid[TUMBLER])
    assert np.all(np.isinf(np.asarray(traj.state[TUMBLER])[~valid]))
    alpha = np.asarray(traj.alpha[TUMBLER])[valid]
    assert np.degrees(alpha.max()) > 90.0  # it really was flipping over
    s = pj.classify(traj[TUMBLER])
    assert int(s.motion) == pj.Motion.tumbling


def test_large_mixed_batch_one_call():
    """4096 mixed disturbances of both paper systems in one call (short t1,
    coarse save times); spot checks against the reference."""
    n = 4096
    rng = np.random.default_rng(7)
    C_Na = np.where(np.arange(n) % 2 == 0, 0.552, 0.152)
    system = pj.presets.white_wolf().replace(C_Na=C_Na)
    pitch = np.radians(rng.uniform(-30, 30, n))
    lateral = np.radians(rng.uniform(-40, 40, n))
    q = rng.uniform(-0.3, 0.3, n)
    y0 = pj.disturb(system, pitch, lateral, q=q)
    t1 = 5.0
    traj = pj.simulate(system, y0, t1, ts=jnp.array([0.0, t1]))  # default tolerances
    assert traj.state.shape == (n, 2, 12)
    assert np.all(np.asarray(traj.result) == pj.Result.success)
    assert np.all(np.isfinite(np.asarray(traj.state)))
    for j in (0, 1, 1234, n - 1):
        s = ref.basic(float(C_Na[j]))
        sol = ref.solve(s, ref.initial_state(s, pitch[j], lateral[j], q=q[j]), t1, rtol=1e-11)
        err = state_error(pj_as_ref(traj, j, -1), sol.y[:, -1])
        assert err.max() < 1e-6, (j, err)


# -- Must show 4: gradients ---------------------------------------------------

GRAD_T = 30.0
GRAD_TS = jnp.array([8.0, GRAD_T])
_BASE = pj.presets.white_wolf()


def _state0(params, v_earth, shift):
    """Initial state from params = (C_Na, pitch, lateral, q0): attitude
    (theta, phi) = (pitch, lateral), earth-axis velocity `v_earth`, pitch
    rate q0, plus `shift` * q0/(1 + r_c) on u (shift = 1 with v_earth
    vertical cancels the cross-flow: alpha = 0 exactly)."""
    _, pitch, lateral, q0 = params
    quat = pj.euler_to_quat(0.0, pitch, lateral)
    R = quat_to_dcm(quat)
    vb = R.T @ v_earth + jnp.array([shift * q0 / (1.0 + _BASE.r_c), 0.0, 0.0])
    return jnp.concatenate([vb, jnp.stack([0.0, q0]), quat, jnp.zeros(3)])


def _late_quantity(params, v_earth, shift, weights):
    """theta + phi/2 + u + x/10 at the save times, weighted (a scalar per
    member); params may carry a leading batch axis."""
    system = _BASE.replace(C_Na=params[..., 0])
    flat = params.reshape(-1, 4)
    y0 = jax.vmap(_state0, in_axes=(0, None, None))(flat, v_earth, shift)
    y0 = y0.reshape(params.shape[:-1] + (12,))
    traj = pj.simulate(system, y0, GRAD_T, ts=GRAD_TS, rtol=1e-12, atol=1e-14)
    out = traj.theta + 0.5 * traj.phi + traj.u + 0.1 * traj.x
    return out @ weights, traj.result


_grad = jax.jit(jax.grad(lambda *a: _late_quantity(*a)[0]))
_value = jax.jit(_late_quantity)

_A0 = math.radians(25.0)
GRAD_CASES = {
    # a disturbed glide: 10 deg pitch, 5 deg lateral, quantity at t* = 30
    "glide": (
        [0.552, math.radians(10.0), math.radians(5.0), 0.0],
        [math.sin(_A0), 0, math.cos(_A0)],
        0.0,
        [0.0, 1.0],
    ),
    # starts at zero cross-flow (alpha = 0) with a pitch rate, quantity at t* = 30
    "alpha0_rate": ([0.552, 0.0, 0.0, 0.05], [0, 0, 1.0], 1.0, [0.0, 1.0]),
    # pure vertical descent (u = v = 0, w = 1): alpha = 0 for all time;
    # it is statically unstable, so the quantity is read at t* = 8
    "vertical": ([0.552, 0.0, 0.0, 0.0], [0, 0, 1.0], 0.0, [1.0, 0.0]),
}


@pytest.mark.parametrize("case", list(GRAD_CASES))
def test_gradients_match_finite_differences(case):
    """d(late quantity)/d(C_Na, pitch, lateral, q0) by reverse-mode AD through
    the solve equals central finite differences (float64).

    At alpha = 0 the field contains terms like |c| c in the cross-flow c
    (C^1, not C^2), so the central difference converges only as O(h); one
    Richardson step (2 D(h/2) - D(h)) removes that term."""
    p, v_e, shift, wts = (jnp.asarray(x, dtype=float) for x in GRAD_CASES[case])
    g = np.asarray(_grad(p, v_e, shift, wts))
    assert np.all(np.isfinite(g))
    h = 1e-6
    E = jnp.eye(4)
    P = jnp.concatenate([p + h * E, p - h * E, p + 0.5 * h * E, p - 0.5 * h * E])
    val, res = _value(P, v_e, shift, wts)
    assert np.all(np.asarray(res) == pj.Result.success)
    val = np.asarray(val)
    d_h = (val[0:4] - val[4:8]) / (2 * h)
    d_h2 = (val[8:12] - val[12:16]) / h
    fd = 2 * d_h2 - d_h
    scale = np.maximum(np.abs(fd), 1e-3 * np.max(np.abs(fd)))
    np.testing.assert_array_less(np.abs(g - fd) / scale, 1e-4)
    if case == "vertical":
        assert g[0] == 0.0  # never leaves the axis: C_Na cannot matter
        assert np.all(np.abs(g[1:]) > 1.0)  # but the unstable axis amplifies tilts


@pytest.mark.parametrize(
    "pitch, lateral", [(179.0, 0.0), (-179.0, 0.0), (0.0, 179.0), (0.0, -179.0)]
)
def test_disturbance_outside_alpha_range_keeps_its_initial_state(pitch, lateral):
    """A +-179 deg disturbance starts outside the aero model's alpha range:
    the member stops at t* = 0 as `left_alpha_range`, and its t* = 0 entry
    (marked valid) is the finite initial state, not +inf."""
    system = pj.presets.white_wolf()
    y0 = pj.disturb(system, math.radians(pitch), math.radians(lateral))
    assert np.all(np.isfinite(np.asarray(y0)))
    # the disturbance itself: unit speed, unit quaternion, the requested attitude
    np.testing.assert_allclose(np.linalg.norm(np.asarray(y0[:3])), 1.0, rtol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(y0[5:9])), 1.0, rtol=1e-14)
    traj = pj.simulate(system, y0, 5.0)
    assert pj.Result(int(traj.result)) == pj.Result.left_alpha_range
    assert float(traj.t_end) == 0.0
    valid = np.asarray(traj.valid)
    assert valid[0] and not valid[1:].any()
    np.testing.assert_array_equal(np.asarray(traj.state[0]), np.asarray(y0))
    assert np.all(np.isinf(np.asarray(traj.state[1:])))
    # alpha at t0 from the stored state is beyond the range (120 deg)
    assert float(traj.alpha[0]) > system.aero.alpha_range[1]
    assert pj.Motion(int(pj.classify(traj).motion)) == pj.Motion.tumbling
