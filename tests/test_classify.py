"""The large-disturbance cases of Figs. 6-9, against the independent reference.

All nine cases run in one batched `simulate` call; the reference integrates
each with SciPy. The final motion class is checked against the behaviour the
paper describes (with our sign convention for the pitch disturbance, see
`parajax.disturb` and docs/large-disturbance.md), and every measure
(amplitudes, coning angle and rate, alpha range) against the reference, never
against printed numbers. Steady coning angles are also checked against the
exact coning relation of Eq. 35, solved here from scratch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference as ref
from scipy.optimize import brentq

import parajax as pj

T1 = 400.0  # long enough for the unstable system's 1 deg lateral case to settle
TS = np.linspace(0.0, T1, 1601)
LATE = 0.25  # classify's default late window

G, P, C = pj.Motion.glide, pj.Motion.pitching_oscillation, pj.Motion.coning
# (label, C_Na, pitch deg, lateral deg, expected motion, expected glide sign)
CASES = [
    ("basic pitch +1", 0.552, 1.0, 0.0, G, 1),
    ("basic pitch -1", 0.552, -1.0, 0.0, G, 1),
    ("basic pitch +10", 0.552, 10.0, 0.0, G, 1),
    ("basic pitch -10", 0.552, -10.0, 0.0, G, 1),
    # alpha starts at 5 deg, on the C_N hump: thrown across to the glide at -alpha0
    ("basic pitch +20", 0.552, 20.0, 0.0, G, -1),
    # alpha starts at 45 deg: swings over the hump into a persisting oscillation
    ("basic pitch -20", 0.552, -20.0, 0.0, P, 0),
    # neutral small lateral oscillation about the glide (Fig. 8, lower curve)
    ("basic lateral 1", 0.552, 0.0, 1.0, G, 1),
    ("basic lateral 40", 0.552, 0.0, 40.0, C, 0),
    ("unstable pitch 1", 0.152, 1.0, 0.0, P, 0),
    ("unstable lateral 1", 0.152, 0.0, 1.0, C, 0),
    # not in the paper's figures: a larger disturbance of the unstable system
    ("unstable pitch 10", 0.152, 10.0, 0.0, P, 0),
]
IDS = [c[0] for c in CASES]


@pytest.fixture(scope="module")
def runs():
    C_Na = np.array([c[1] for c in CASES])
    pitch = np.radians([c[2] for c in CASES])
    lateral = np.radians([c[3] for c in CASES])
    system = pj.presets.white_wolf().replace(C_Na=C_Na)
    traj = pj.simulate(
        system, pj.disturb(system, pitch, lateral), T1, ts=TS, rtol=1e-10, atol=1e-12
    )
    summary = pj.classify(traj)
    refs = []
    for j, (_, cna, *_rest) in enumerate(CASES):
        s = ref.basic(cna)
        sol = ref.solve(s, ref.initial_state(s, pitch[j], lateral[j]), T1, t_eval=TS, rtol=1e-11)
        assert sol.status == 0
        refs.append((s, sol))
    return traj, summary, refs


def _ref_coning_rate(sol, late=LATE):
    """Mean azimuth rate of the symmetry axis about the vertical (gamma-dot of
    Fig. 10) from a linear fit of its unwrapped azimuth over the late window."""
    sel = sol.t >= sol.t[-1] * (1 - late)
    e = np.stack([ref.dcm(th, ph, ps)[:, 2] for th, ph, ps in sol.y[5:8, sel].T])
    gamma = np.unwrap(np.arctan2(e[:, 1], e[:, 0]))
    return np.polyfit(sol.t[sel], gamma, 1)[0]


def _eq35_coning_angle(s: ref.RefSystem) -> float:
    """beta from Eq. 35: C_T/C_N = a tan(beta) + b cot(beta), alpha = beta."""
    b = ((1 + s.r_c) ** 2 + 1) / ((1 + s.r_c) ** 2 - s.r_ch)
    a = (1 + s.r_ch * b * s.k / s.i) / (1 + s.r_c) ** 2

    def f(beta):
        return s.C_T(beta) / s.C_N(beta) - a * math.tan(beta) - b / math.tan(beta)

    grid = np.linspace(s.alpha0 + 1e-3, math.radians(89.0), 400)
    vals = [f(x) for x in grid]
    roots = [
        brentq(f, grid[j], grid[j + 1]) for j in range(len(grid) - 1) if vals[j] * vals[j + 1] < 0
    ]
    assert len(roots) == 1  # "a single coning solution exists" (paper)
    return roots[0]


@pytest.mark.parametrize("j", range(len(CASES)), ids=IDS)
def test_large_disturbance_case(runs, j):
    traj, summary, refs = runs
    label, _, _, _, motion, sign = CASES[j]
    s, sol = refs[j]
    m = ref.late_measures(s, sol.t, sol.y, LATE)
    assert int(traj.result[j]) == pj.Result.success
    assert int(summary.motion[j]) == motion, label
    assert int(summary.glide_sign[j]) == sign, label

    # measures against the reference (radians; amplitudes of the saved samples)
    for name in ("pitch_amplitude", "lateral_amplitude", "coning_angle", "alpha_min", "alpha_max"):
        got = float(getattr(summary, name)[j])
        assert got == pytest.approx(m[name], rel=1e-4, abs=1e-6), (label, name)
    beta_range = float(summary.coning_angle_range[j])
    assert beta_range == pytest.approx(m["beta_max"] - m["beta_min"], rel=1e-4, abs=1e-6)

    if motion == C:
        gdot = float(summary.coning_rate[j])
        assert gdot == pytest.approx(_ref_coning_rate(sol), rel=1e-4)
        # the steady coning angle is the exact solution of Eq. 35
        assert float(summary.coning_angle[j]) == pytest.approx(_eq35_coning_angle(s), abs=1e-5)
        assert float(summary.pitch_amplitude[j]) == pytest.approx(m["coning_angle"], rel=2e-3)
    if motion == P:
        # a large symmetric oscillation through the vertical, beyond +-alpha0
        assert m["theta_max"] > s.alpha0 and -m["theta_min"] > s.alpha0
        assert float(summary.pitch_amplitude[j]) > s.alpha0
    if motion == G:
        a0 = s.alpha0
        assert abs(m["alpha_min"] - a0) < math.radians(2) and abs(
            m["alpha_max"] - a0
        ) < math.radians(2)


def test_small_lateral_oscillation_period(runs):
    """The 1 deg lateral case is a persisting (neutral) oscillation; its period
    matches the reference, and is close to the linear value of Eq. 30,
    2 pi / sqrt(C_T0 r_ch / (2 i (1 + r_c))) = 35.22 (1 deg adds 0.3 %)."""
    traj, summary, refs = runs
    j = IDS.index("basic lateral 1")
    s, sol = refs[j]

    def period(t, x):
        k = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
        tz = t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
        return np.mean(np.diff(tz))

    T_pj = period(TS, np.asarray(traj.phi[j]))
    T_ref = period(sol.t, sol.y[6])
    assert T_pj == pytest.approx(T_ref, rel=1e-6)
    T_lin = 2 * math.pi / math.sqrt(s.C_T0 * s.r_ch / (2 * s.i * (1 + s.r_c)))
    assert T_pj == pytest.approx(T_lin, rel=5e-3)
    assert float(summary.lateral_amplitude[j]) > math.radians(0.8)  # not damped out


def test_pitching_oscillation_is_an_attractor(runs):
    """The unstable system's pitching oscillation has the same late amplitude
    whatever the size of the disturbance (paper: "other size disturbances
    would approach the same final pitching motion")."""
    traj, summary, refs = runs
    a1 = float(summary.pitch_amplitude[IDS.index("unstable pitch 1")])
    a10 = float(summary.pitch_amplitude[IDS.index("unstable pitch 10")])
    assert a10 == pytest.approx(a1, rel=1e-3)


# ---------------------------------------------------------------------------
# Each class by its own test: synthetic late windows with known measures
# ---------------------------------------------------------------------------


def _synthetic(theta, phi=None, result=None):
    """A Trajectory over t* = 450-600 with the given theta(t) (and phi(t))
    histories (radians, shape (m, n)), the glide's earth-axis velocity (so
    alpha = alpha0 - theta, as after `disturb`), and q = d theta/dt;
    classify reads only these."""
    ts = np.linspace(450.0, 600.0, 301)
    theta = np.atleast_2d(theta)
    phi = np.zeros_like(theta) if phi is None else np.atleast_2d(phi)
    m = theta.shape[0]
    system = pj.presets.white_wolf().replace(C_Na=np.full(m, 0.552))
    a0 = float(system.alpha0[0]) if np.ndim(system.alpha0) else float(system.alpha0)
    state = np.zeros((m, ts.size, 12))
    state[..., 0], state[..., 2] = np.sin(a0 - theta), np.cos(a0 - theta)
    state[..., 4] = np.gradient(theta, ts, axis=-1)
    state[..., 5:9] = np.asarray(pj.euler_to_quat(0.0 * theta, theta, phi))
    res = np.zeros(m, np.int32) if result is None else np.asarray(result, np.int32)
    return pj.Trajectory(
        ts=ts,
        state=state,
        result=res,
        t_end=np.full(m, 600.0),
        num_steps=np.zeros(m, np.int32),
        system=system,
    )


def test_each_class_by_its_own_test():
    t = np.linspace(450.0, 600.0, 301)
    w = 2 * math.pi / 15.0
    A = math.radians(30.0)
    theta = np.stack(
        [
            A * np.sin(w * t),  # sustained planar oscillation above the floor
            A * np.exp(-0.01 * (t - 450.0)) * np.sin(w * t),  # still decaying
            A * np.exp(+0.004 * (t - 450.0)) * np.sin(w * t),  # still growing
            math.radians(1.0) * np.sin(w * t),  # small, within the glide tolerance
            math.radians(3.0) * np.sin(w * t),  # small but above the 2 deg floor, sustained
            A * np.sin(w * t),  # non-planar: phi swings as much
            A * np.sin(w * t),  # left the alpha range
        ]
    )
    phi = np.zeros_like(theta)
    phi[5] = 0.5 * A * np.sin(w * t + 1.0)
    result = [0, 0, 0, 0, 0, 0, int(pj.Result.left_alpha_range)]
    s = pj.classify(_synthetic(theta, phi, result), late_fraction=1.0)
    M = pj.Motion
    expected = [
        M.pitching_oscillation,
        M.decaying,
        M.unsettled,
        M.glide,
        M.pitching_oscillation,
        M.unsettled,
        M.tumbling,
    ]
    assert [M(int(c)) for c in s.motion] == expected
    ratio = np.asarray(s.pitch_amplitude_ratio)
    assert abs(ratio[0] - 1) < 0.02 and ratio[1] < 0.6 and ratio[2] > 1.2
    # the measures of an unsettled member are reported as for any class
    assert float(s.pitch_amplitude[2]) > 0 and np.isfinite(float(s.coning_angle[2]))
    # the envelope's trend: e^(-0.01 t) falls at 0.01 per t*, e^(+0.004 t)
    # grows; a sustained one has none
    rate, expo = np.asarray(s.decay_rate), np.asarray(s.decay_exponent)
    np.testing.assert_allclose(rate[1], 0.01, rtol=0.05)
    np.testing.assert_allclose(rate[2], -0.004, rtol=0.1)
    assert abs(expo[0]) < 0.01 and abs(rate[0]) < 1e-5


def test_unsettled_code_is_appended():
    """Stored sweeps keep their meaning: the old codes are unchanged."""
    assert [(m.name, int(m)) for m in pj.Motion] == [
        ("glide", 0),
        ("pitching_oscillation", 1),
        ("coning", 2),
        ("tumbling", 3),
        ("failed", 4),
        ("unsettled", 5),
        ("decaying", 6),
    ]


def test_random_disturbances_example_has_no_small_pitching_oscillation(tmp_path):
    """parajax/examples/random_disturbances.toml (2000 cases, t* = 600): no case whose
    late pitch amplitude is under 2 deg is a pitching oscillation (three
    decaying glides used to be); those cases are decaying, and settle into
    a glide."""
    from pathlib import Path

    from parajax._classify import simulate_until_settled

    examples = Path(__file__).resolve().parents[1] / "parajax" / "examples"
    example = examples / "random_disturbances.toml"
    ds = pj.sweep(str(example), str(tmp_path / "mc.zarr"), progress=False)
    motion = np.asarray(ds["motion"])
    amp = np.asarray(ds["pitch_amplitude_deg"])
    assert motion.size == 2000
    assert not np.any((motion == pj.Motion.pitching_oscillation) & (amp < 2.0))
    assert not np.any(motion == pj.Motion.unsettled)
    odd = np.flatnonzero(motion == pj.Motion.decaying)
    assert 0 < odd.size < 20
    s = pj.presets.white_wolf().replace(C_Na=np.asarray(ds["C_Na"])[odd])
    y0 = pj.disturb(
        s,
        np.radians(np.asarray(ds["pitch_deg"])[odd]),
        np.radians(np.asarray(ds["lateral_deg"])[odd]),
        q=np.asarray(ds["q"])[odd],
    )
    run = simulate_until_settled(s, y0, 600.0, max_t1=4800.0)
    assert np.all(np.asarray(run.summary.motion) == pj.Motion.glide)
