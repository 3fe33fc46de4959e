"""The 1976 U.S. Standard Atmosphere against the standard's tables."""

import math

import pytest

from parajax import _atmosphere
from parajax._config import standard_atmosphere_density as config_density
from parajax._paper.sand import standard_atmosphere_density as sand_density

R0 = _atmosphere.R_EARTH


def geometric(h):
    """Geometric altitude of a geopotential height."""
    return R0 * h / (R0 - h)


# Base pressures (Pa) and temperatures (K) of the layers, by geopotential height (Table 4)
@pytest.mark.parametrize(
    "h, T, p",
    [
        (0.0, 288.15, 101325.0),
        (11_000.0, 216.65, 22632.06),
        (20_000.0, 216.65, 5474.889),
        (32_000.0, 228.65, 868.0187),
        (47_000.0, 270.65, 110.9063),
        (51_000.0, 270.65, 66.93887),
        (71_000.0, 214.65, 3.956420),
    ],
)
def test_layer_bases(h, T, p):
    T_, p_ = _atmosphere.temperature_pressure(geometric(h))
    assert T_ == pytest.approx(T, abs=1e-9)
    assert p_ == pytest.approx(p, rel=2e-6)


# Densities (kg/m^3) at geometric altitudes (Table 1); 47 km is the geopotential
# height of the stratopause base, where the tables give 1.4275e-3
@pytest.mark.parametrize(
    "z, rho",
    [
        (0.0, 1.2250),
        (11_000.0, 0.36480),
        (20_000.0, 0.088910),
        (32_000.0, 1.3555e-2),
        (geometric(47_000.0), 1.4275e-3),
        (50_000.0, 1.0269e-3),
        (70_000.0, 8.2829e-5),
        (-1_000.0, 1.3470),
    ],
)
def test_density_table(z, rho):
    assert _atmosphere.density(z) == pytest.approx(rho, rel=1e-3)


def test_one_atmosphere_for_config_and_sand():
    for z in (0.0, 3_000.0, 11_000.0, 15_500.0, 20_000.0):
        assert config_density(z) == sand_density(z) == _atmosphere.density(z)
    # R*/M0 of the 1976 standard: 8.31432 J/(mol K) / 28.9644 g/mol
    assert _atmosphere.R_AIR == pytest.approx(287.0531, rel=1e-7)


def test_ranges_named():
    with pytest.raises(ValueError, match=r"altitude must be in \[-1000, 20000\] m, got 25000"):
        config_density(25000.0)
    with pytest.raises(ValueError, match=r"altitude must be in \[0, 86000\] m"):
        sand_density(-5.0)
    with pytest.raises(ValueError, match=r"altitude must be in \[-5000, 86000\] m, got 90000"):
        _atmosphere.density(90_000.0)
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError, match="altitude must be in"):
            _atmosphere.density(bad)
    with pytest.raises(ValueError, match="altitude must be a number"):
        _atmosphere.density("high")
    with pytest.raises(ValueError, match="altitude_range"):
        _atmosphere.density(0.0, (-10_000.0, 0.0))


def test_traceable_density_equals_the_float_version():
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    lo, hi = _atmosphere.ALTITUDE_RANGE
    # many altitudes, the layer bases (as geometric altitudes) among them
    bases = [geometric(hb) for hb, *_ in _atmosphere.LAYER_BASES]
    zs = np.concatenate([np.linspace(lo, hi, 2001), bases, [lo, hi]])
    T, P = _atmosphere.temperature_pressure_jnp(zs)
    rho = _atmosphere.density_jnp(zs)
    ref = np.array([_atmosphere.temperature_pressure(float(z)) for z in zs])
    ref_rho = np.array([_atmosphere.density(float(z)) for z in zs])
    np.testing.assert_allclose(T, ref[:, 0], rtol=1e-12)
    np.testing.assert_allclose(P, ref[:, 1], rtol=1e-12)
    np.testing.assert_allclose(rho, ref_rho, rtol=1e-12)
    # jittable and elementwise over any shape
    rho2 = jax.jit(_atmosphere.density_jnp)(zs.reshape(-1, 1))
    np.testing.assert_allclose(rho2[:, 0], ref_rho, rtol=1e-12)


def test_traceable_density_gradient_against_finite_differences():
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    grad = jax.vmap(jax.grad(_atmosphere.density_jnp))
    # inside the layers (central differences straddle no base)
    zs = np.array([-4000.0, 0.0, 1500.0, 3000.0, 9000.0, 15000.0, 25000.0, 40000.0, 60000.0])
    zs = np.concatenate([zs, [75000.0, 85000.0]])
    d = 1e-2
    fd = np.array([(_atmosphere.density(z + d) - _atmosphere.density(z - d)) / (2 * d) for z in zs])
    g = np.asarray(grad(zs))
    assert np.all(np.isfinite(g)) and np.all(g < 0)
    np.testing.assert_allclose(g, fd, rtol=1e-7)
    # the density scale height near the ground is about 10 km
    assert -_atmosphere.density(0.0) / g[1] == pytest.approx(1.04e4, rel=0.02)
