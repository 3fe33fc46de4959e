"""A descent through the standard atmosphere (parajax.descend), against the
steady-glide law, an independent SI integration and the dimensionless model."""

import logging
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
import tomllib
from helpers import unchecked

import parajax as pj
from parajax import _atmosphere

PERSONNEL = Path(pj.__file__).parent / "examples" / "personnel.toml"
H0 = 3000.0
PITCH = 0.05  # rad, a small release disturbance


@pytest.fixture(scope="module")
def descent():
    return pj.descend(PERSONNEL, H0, pitch=PITCH)


def test_lands_in_a_few_thousand_steps(descent):
    assert bool(descent.landed)
    assert int(descent.result) == pj.Result.success
    assert float(descent.altitude[-1]) == pytest.approx(0.0, abs=1e-6)
    assert float(descent.time_to_ground) == pytest.approx(float(descent.time[-1]), rel=1e-12)
    # a few hundred seconds of flight at rtol 1e-8
    assert 300.0 < float(descent.time_to_ground) < 800.0
    assert int(descent.num_steps) < 4000
    # the release: the glide speed at the density of 3000 m
    assert float(descent.density0) == pytest.approx(_atmosphere.density(H0), rel=1e-12)
    assert float(descent.airspeed[0]) == pytest.approx(float(descent.V0), rel=1e-12)
    assert np.all(np.diff(np.asarray(descent.time)) > 0)


def test_a_second_call_compiles_nothing(descent, caplog):
    """The same descent again reuses every compiled piece: the solve, the
    classification and the eager operations around them."""
    with caplog.at_level(logging.WARNING), jax.log_compiles():
        again = pj.descend(PERSONNEL, H0, pitch=PITCH)
    compiled = [r.getMessage() for r in caplog.records if "Compiling" in r.getMessage()]
    assert compiled == []
    np.testing.assert_array_equal(np.asarray(again.state), np.asarray(descent.state))
    assert float(again.time_to_ground) == float(descent.time_to_ground)


def test_settled_descent_speed_follows_the_density(descent):
    """Once settled, the glide speed is V0_sl sqrt(rho_sl / rho) at every altitude
    (the weight balances C_T0 1/2 rho V^2 A) and the descent speed its vertical
    component at alpha0."""
    rho_sl = _atmosphere.density(0.0)
    V0_sl = float(descent.V0) * math.sqrt(float(descent.density0) / rho_sl)
    # the history resolves the swing (16 points a period): the release's
    # swing is below 0.1 deg of alpha from about 130 s on
    settled = np.asarray(descent.time) > 150.0
    alt = np.asarray(descent.altitude)[settled]
    assert alt.size > 300 and alt.max() > 2000.0 and alt.min() < 10.0
    expect = V0_sl * np.sqrt(rho_sl / np.array([_atmosphere.density(h) for h in alt]))
    airspeed = np.asarray(descent.airspeed)[settled]
    np.testing.assert_allclose(airspeed, expect, rtol=5e-3)
    a0 = float(descent.system.alpha0)
    np.testing.assert_allclose(
        np.asarray(descent.descent_speed)[settled], expect * math.cos(a0), rtol=5e-3
    )
    np.testing.assert_allclose(np.asarray(descent.alpha)[settled], math.degrees(a0), atol=0.1)
    # the speed grows by sqrt(rho_3000 / rho_sl) - 1 = 16 % over the descent:
    # the check is not that of a constant
    assert expect.max() / expect.min() > 1.1


def _reference_parachute():
    cfg = tomllib.loads(PERSONNEL.read_text())
    c = cfg["canopy"]
    # B_m, B_i from the porosity by the log-linear law of `apparent_mass` (docs/config.md)
    lam = c["porosity"] / 0.4
    a = cfg["aero"]
    rho_cfg = ref.troposphere_density(cfg["atmosphere"]["altitude"])
    W = (c["mass"] + cfg["payload"]["mass"]) * 9.80665
    C_T0 = W / (0.5 * rho_cfg * cfg["descent"]["V0"] ** 2 * math.pi * c["diameter"] ** 2 / 4)
    return ref.RefParachute(
        m_c=c["mass"],
        m_p=cfg["payload"]["mass"],
        D0=c["diameter"],
        L=cfg["lines"]["length"],
        B_m=0.7 * (0.03 / 0.7) ** lam,
        B_i=0.23 * (0.04 / 0.23) ** lam,
        C_T0=C_T0,
        alpha0=math.radians(a["alpha0_deg"]),
        C_Na=a["C_Na"],
        C_Ta=a["C_Ta"],
    )


def test_time_to_ground_matches_an_independent_si_integration(descent):
    s = _reference_parachute()
    t = np.asarray(descent.time)
    sol = ref.solve_descent_si(s, H0, PITCH, 2 * t[-1], t_eval=t[t < t[-1]])
    assert sol.status == 1  # stopped by the ground event
    t_ground = sol.t_events[0][0]
    assert float(descent.time_to_ground) == pytest.approx(t_ground, rel=1e-6)
    # and the histories on the way: altitude, drift, attitude, speeds
    U, V, W, P, Q, th, ph, ps, x1, y1, z1 = sol.y
    n = sol.t.size
    np.testing.assert_allclose(np.asarray(descent.altitude)[:n], H0 - z1, atol=1e-4)
    np.testing.assert_allclose(np.asarray(descent.x)[:n], x1, atol=1e-4)
    np.testing.assert_allclose(np.asarray(descent.theta)[:n], np.degrees(th), atol=1e-6)
    np.testing.assert_allclose(
        np.asarray(descent.state_si)[:n, :3], np.stack([U, V, W], 1), atol=1e-7
    )
    dz = [
        ref.rhs_descent_si(0.0, sol.y[:, j], s, H0, ref.troposphere_density)[10] for j in range(n)
    ]
    np.testing.assert_allclose(np.asarray(descent.descent_speed)[:n], dz, atol=1e-7)


def test_constant_density_is_the_dimensional_model_of_simulate():
    """With a constant density the descent is `simulate` of the System at that
    density; a wind given in SI (m/s) is `simulate`'s wind in units of V0."""
    rho = 1.0
    wind_si = np.array([3.0, -1.0, 0.5])  # m/s

    def constant(h):
        return 0.0 * h + rho

    kw = dict(to_altitude=700.0, pitch=-0.3, wind=pj.UniformWind(wind_si), atmosphere=constant)
    d = pj.descend(PERSONNEL, 1000.0, max_time=100.0, save_every=0.5, **kw)
    # too short a flight: not landed, and no time to ground (the same save
    # count, so the same compiled solve)
    short = pj.descend(PERSONNEL, 1000.0, max_time=20.0, save_every=0.1, **kw)
    assert not bool(short.landed) and int(short.result) == pj.Result.success
    assert math.isnan(float(short.time_to_ground))
    assert float(short.time[-1]) == pytest.approx(20.0, rel=1e-12)
    assert 800.0 < float(short.altitude[-1]) < 950.0
    assert bool(d.landed) and float(d.density0) == rho
    params = pj._config.read_physical(PERSONNEL)
    C_T0 = pj.System.from_physical(**params).C_T0
    params.update(density=rho, V0=None, C_T0=C_T0)
    system = pj.System.from_physical(**params)
    V0 = math.sqrt(108 * 9.80665 / (0.5 * rho * float(C_T0) * math.pi * 8.5**2 / 4))
    assert float(d.V0) == pytest.approx(V0, rel=1e-12)
    traj = pj.simulate(
        system,
        pj.disturb(system, -0.3),
        float(d.t_star[-1]),
        ts=d.t_star[:-1],
        wind=pj.UniformWind(wind_si / V0),
    )
    assert int(traj.result) == pj.Result.success
    np.testing.assert_allclose(np.asarray(d.state[:-1]), np.asarray(traj.state), atol=1e-12)
    np.testing.assert_allclose(np.asarray(d.x[:-1]), np.asarray(traj.x) * 9.0, rtol=1e-12)


def test_wind_si_is_the_dimensionless_wind():
    V0, L = 6.5, 9.0
    si = pj.PowerLawWind(speed=5.0, h_ref=10.0, exponent=1 / 7, altitude0=3000.0, heading=0.4)
    dimless = pj.PowerLawWind(
        speed=5.0 / V0, h_ref=10.0 / L, exponent=1 / 7, altitude0=3000.0 / L, heading=0.4
    )
    w = pj.wind_si(si, V0=V0, L=L)
    for z in (0.0, 100.0, 330.0, 333.2):
        x = jnp.array([1.0, -2.0, z])
        np.testing.assert_allclose(w.velocity(x, 3.0), dimless.velocity(x, 3.0), rtol=1e-12)
    # a gust along time: start and length in s become t* = V0 t / L
    g_si = pj.Gust(amplitude=2.0, length=4.0, start=10.0, along="time")
    g = pj.Gust(amplitude=2.0 / V0, length=4.0 * V0 / L, start=10.0 * V0 / L, along="time")
    for t in (0.0, 7.5, 8.0, 9.0):
        x = jnp.zeros(3)
        np.testing.assert_allclose(
            pj.wind_si(g_si, V0, L).velocity(x, t), g.velocity(x, t), rtol=1e-13, atol=1e-16
        )
    with pytest.raises(ValueError, match=r"V0 must be in \(0, inf\) m/s"):
        pj.wind_si(si, V0=0.0, L=L)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(altitude0=90_000.0), r"altitude0 must be in \[-5000, 86000\] m, got 90000"),
        (dict(altitude0=math.nan), r"altitude0 must be in \[-5000, 86000\] m"),
        (dict(altitude0="high"), r"altitude0 must be a number"),
        (dict(to_altitude=-6000.0), r"to_altitude must be in \[-5000, 86000\] m"),
        (dict(to_altitude=3000.0), r"to_altitude must be below altitude0 = 3000 m, got 3000"),
        (dict(pitch=4.0), r"pitch must be in \[-3.14159, 3.14159\] rad"),
        (dict(max_time=-1.0), r"max_time must be in \(0, inf\) s"),
        (dict(save_every=0.0), r"save_every must be in \(0, inf\) s"),
        (dict(wind=3.0), r"wind must be a wind model"),
    ],
)
def test_bad_input_names_the_argument(kwargs, match):
    args = dict(altitude0=3000.0)
    args.update(kwargs)
    # a wrong type on purpose reaches parajax's own check, as without a type checker
    with unchecked(), pytest.raises(ValueError, match=match):
        pj.descend(PERSONNEL, args.pop("altitude0"), **args)


def test_bad_configs(tmp_path):
    cfg = tmp_path / "dimless.toml"
    cfg.write_text(
        "[system]\nk = 1.0\ni = 1.0\nr_c = 0.1\nr_ch = 0.1\nC_T0 = 0.7\n"
        '[aero]\npreset = "white-wolf"\n'
    )
    with pytest.raises(pj.ConfigError, match=r"dimless.toml:1: key 'system': gives dimensionless"):
        pj.descend(cfg, 3000.0)
    with pytest.raises(ValueError, match=r"unknown physical parameter\(s\) \['mass'\]"):
        pj.descend({"mass": 3.0}, 3000.0)
    params = pj._config.read_physical(PERSONNEL)
    params["payload_mass"] = -1.0
    with pytest.raises(ValueError, match=r"payload_mass must be in \(0, inf\) kg"):
        pj.descend(params, 3000.0)


def test_descent_horizon_is_in_the_configs_own_units():
    """The drop's seconds in t* of the System the config gives (V0 at the
    config's density), the units a threshold search runs it in."""
    from parajax._units import scales_from_config

    path = "parajax/examples/cargo.toml"
    t1, why = pj.descent_horizon(path, 2000.0)
    d = pj.descend(path, 2000.0)
    scales = scales_from_config(path)
    np.testing.assert_allclose(t1 * scales.time_unit, float(d.time_to_ground), rtol=1e-12)
    assert f"lasts {float(d.time_to_ground):.4g} s" in why
