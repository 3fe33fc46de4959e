"""descend_batch: every member is the descent `descend` flies for it."""

import numpy as np
import pytest

import parajax as pj
from parajax._config import read_physical

CFG = "parajax/examples/personnel.toml"
KW = dict(max_time=400.0, save_every=0.5)


@pytest.fixture(scope="module")
def batch():
    pitch = np.radians([0.0, 12.0, 4.0])
    lateral = np.radians([0.0, 3.0, 9.0])
    mass = np.array([100.0, 85.0, 115.0])
    wind = pj.PowerLawWind(
        speed=np.array([0.0, 6.0, 3.0]), h_ref=10.0, exponent=1 / 7, altitude0=1000.0
    )
    # chunks of 2: the second one padded
    b = pj.descend_batch(
        CFG,
        1000.0,
        members={"payload_mass": mass},
        pitch=pitch,
        lateral=lateral,
        wind=wind,
        chunk_size=2,
        **KW,
    )
    return b, pitch, lateral, mass, wind


def test_members_are_descend(batch):
    b, pitch, lateral, mass, wind = batch
    assert len(b) == 3
    # the members differ in mass alone: they keep the config's C_T0
    c_t0 = float(pj.System.from_physical(**read_physical(CFG)).C_T0)
    for i in range(3):
        w = pj.PowerLawWind(
            speed=float(wind.speed[i]), h_ref=10.0, exponent=1 / 7, altitude0=1000.0
        )
        params = dict(read_physical(CFG), payload_mass=float(mass[i]), C_T0=c_t0, V0=None)
        d = pj.descend(params, 1000.0, pitch=pitch[i], lateral=lateral[i], wind=w, **KW)
        assert bool(d.landed) and bool(b.landed[i])
        assert int(b.num_steps[i]) == int(d.num_steps)
        assert int(b.result[i]) == int(d.result)
        np.testing.assert_allclose([b.x[i], b.y[i]], [d.x[-1], d.y[-1]], rtol=0, atol=1e-8)
        np.testing.assert_allclose(b.time_to_ground[i], d.time_to_ground, rtol=1e-12)
        np.testing.assert_allclose(b.descent_speed[i], d.descent_speed[-1], rtol=1e-10)
        np.testing.assert_allclose(b.max_swing_deg[i], d.swing.max_deg, rtol=1e-10)
        np.testing.assert_allclose(b.rms_swing_deg[i], d.swing.rms_deg, rtol=1e-10)
        np.testing.assert_allclose(b.final_swing_deg[i], d.swing.final_deg, rtol=1e-10)
        np.testing.assert_allclose(b.V0[i], d.V0, rtol=1e-14)
    # a heavier payload falls faster
    assert b.V0[2] > b.V0[0] > b.V0[1]
    # the impact speed is the ground speed: at least its vertical part
    assert np.all(b.impact_speed >= b.descent_speed - 1e-12)


def test_dataset_has_units(batch):
    ds = batch[0].to_dataset()
    assert ds.sizes["member"] == 3
    assert ds["x"].attrs["units"] == "m" and ds["time_to_ground"].attrs["units"] == "s"
    assert ds.attrs["altitude0_m"] == 1000.0


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(members={"porosity": [0.1, 0.2]}), "cannot differ between members"),
        (dict(members={"payload_mass": np.ones((1, 1))}), "1-d array"),
        (dict(members={"payload_mass": [90.0, 100.0]}, pitch=[0.1, 0.2, 0.3]), "agree on"),
        (dict(pitch=[0.1, 4.0]), r"pitch must be in \[-pi, pi\]"),
        (dict(), "give n"),
        (dict(n=2, chunk_size=0), "chunk_size"),
        (dict(n=2, members={"payload_mass": [-5.0, 100.0]}), "payload_mass"),
    ],
)
def test_bad_input_is_named(kw, match):
    with pytest.raises(ValueError, match=match):
        pj.descend_batch(CFG, 1000.0, **kw)


def _fast_basic_system():
    """The basic system of Eq. 31 (k = i = 1, r_c = r_ch = 0.1, C_T0 = 0.7)
    in physical units at sea level, with D0 = L = 0.3 m: V0 = 2.8 m/s, so a
    300 m drop lasts about 1000 t*, long enough for its motion to settle."""
    import math

    from parajax.presets import white_wolf

    rho, D, L = 1.225, 0.3, 0.3
    A = math.pi * D**2 / 4
    m = rho * A * L  # k = 1
    mp = m / 1.1  # r_c = r_ch = 0.1 with no canopy mass: m_ch = 0.1 m_p
    I_ch = rho * A * L**3 * (1.0 - 0.1 / 1.21)  # i = 1
    return dict(
        canopy_mass=0.0, payload_mass=mp, diameter=D, line_length=L, C_T0=0.7,
        B_m=6 * 0.1 * mp / (math.pi * rho * D**3), B_i=60 * I_ch / (math.pi * rho * D**5),
        aero=white_wolf().aero, density=rho,
    )  # fmt: skip


def test_the_class_at_landing_is_descend_s():
    """A glide, a cone and an unsettled member: the batch's class at landing,
    cone angle and rate are those of `descend`'s `Swing`."""
    from parajax import Motion

    cfg = _fast_basic_system()
    s = pj.System.from_physical(**cfg)
    assert (float(s.k), float(s.i)) == pytest.approx((1.0, 1.0))
    lateral = np.radians([10.0, 40.0, 70.0])
    b = pj.descend_batch(cfg, 300.0, lateral=lateral)
    assert [Motion(int(c)).name for c in b.landing_class] == ["glide", "coning", "unsettled"]
    np.testing.assert_array_equal(b.coning, [False, True, False])
    for j, lat in enumerate(lateral):
        sw = pj.descend(cfg, 300.0, lateral=float(lat)).swing
        assert sw.landing_class == Motion(int(b.landing_class[j])).name
        if sw.coning:
            assert float(b.coning_angle_deg[j]) == pytest.approx(sw.coning_angle_deg, rel=1e-9)
            assert float(b.coning_rate_rev_s[j]) == pytest.approx(sw.coning_rate_rev_s, rel=1e-9)
        else:
            assert np.isnan(b.coning_angle_deg[j]) and np.isnan(b.coning_rate_rev_s[j])
    # a drop too short for the slowest periods is not classified (-1)
    short = pj.descend_batch("parajax/examples/personnel.toml", 600.0, to_altitude=500.0, n=1)
    assert int(short.landing_class[0]) == -1
    sw = pj.descend("parajax/examples/personnel.toml", 600.0, to_altitude=500.0).swing
    assert not sw.classified


def test_members_may_differ_in_their_aero_coefficients():
    """C_Na and C_Ta per member replace those of the config's polynomial
    aero: each member is the descent of a config with its coefficients."""
    C_Na = np.array([0.1, 0.25, 0.4])
    C_Ta = np.array([-0.05, -0.1, -0.3])
    pitch = np.radians(10.0)
    b = pj.descend_batch(CFG, 800.0, members={"C_Na": C_Na, "C_Ta": C_Ta}, pitch=pitch, **KW)
    base = read_physical(CFG)
    for j in range(3):
        aero = pj.PolynomialAero(base["aero"].alpha0, C_Na[j], C_Ta[j])
        d = pj.descend(dict(base, aero=aero), 800.0, pitch=pitch, **KW)
        assert float(b.x[j]) == pytest.approx(float(d.x[-1]), rel=1e-9, abs=1e-9)
        assert float(b.max_swing_deg[j]) == pytest.approx(d.swing.max_deg, rel=1e-9)
    assert len(set(np.round(b.rms_swing_deg, 6))) == 3  # the slopes matter
    table = "parajax/examples/cargo_table.toml"
    with pytest.raises(ValueError, match="coefficients of the polynomial aero model"):
        pj.descend_batch(table, 800.0, members={"C_Na": C_Na}, **KW)
