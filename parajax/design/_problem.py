"""The design problem: the chain (L, lambda) -> System of Eq. 27 (or Eq. 6).

`Problem` holds the physical data, the box on (L or D0/L, porosity) and the
descent-speed bounds; `Problem.evaluate` gives an `Evaluation` with every
derived quantity. See docs/design.md, "From (L, λ) to a System".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._atmosphere import density_jnp
from .._system import System, apparent_mass
from .._validate import check_range
from ._common import as_float
from ._porosity import AbstractPorosityModel, FixedCoefficients
from ._variables import VARIABLES, check_bounds, ordered


class Evaluation(eqx.Module):
    """Everything derived from one design point.

    Fields: L (m), porosity, slenderness D0/L, froude V0^2/(g L), V0 (m/s),
    C_T0, canopy_mass m_c (kg, lines included), mass_ratio m_c/m_p,
    B_m, B_i, system (`System`, Eq. 27), payload_mass m_p (kg), diameter
    D0 (m), density rho (kg/m^3).
    """

    L: Array
    porosity: Array
    slenderness: Array
    froude: Array
    V0: Array
    C_T0: Array
    canopy_mass: Array
    mass_ratio: Array
    B_m: Array
    B_i: Array
    system: System
    payload_mass: Array
    diameter: Array
    density: Array


class Problem(eqx.Module):
    """A parachute design problem in two variables: line length and porosity,
    or any two of `VARIABLES`.

    Arguments (keyword only; SI units):
        payload_mass: m_p, kg (> 0).
        canopy_mass: m_c without the lines, kg (>= 0).
        diameter: nominal canopy diameter D0, m (> 0); reference area pi D0^2/4.
        line_length: bounds (L_min, L_max) on the line length L, m
            (0 < L_min <= L_max). Give exactly one of line_length / slenderness.
            With `vary`: the fixed L (a number) where L is not varied.
        slenderness: bounds on D0/L instead; the optimiser then works in D0/L.
        porosity: bounds (lambda_min, lambda_max), fractions in [0, 1).
            Default (0, 0.4), the span of the paper's apparent-mass data.
            With `vary`: the fixed porosity (a number) where it is not varied.
        V0_min, V0_max: descent-speed bounds, m/s (None: unbounded).
        aero: `FixedCoefficients` (default) or `PorosityTable`.
        density: air density rho, kg/m^3 (default 1.225).
        g: gravity, m/s^2 (default 9.80665).
        line_mass_per_length: mass of all suspension lines per metre of L,
            kg/m (>= 0, default 0), lumped into the canopy mass.
        chain: how a design point becomes a `System`: "practical" (default)
            through the practical groups and `System.from_practical` (Eq. 27);
            "physical" through `System.from_physical` (Eq. 6), the call of
            `load_config`, so that a problem read from a design spec that names
            a config gives, at the config's own values, the System of
            `load_config` bit for bit. The two agree to rounding.
        vary: the two variables and their (min, max) bounds, e.g.
            ``{"payload_mass": (800, 1500), "line_length": (5, 40)}``: any
            two of `VARIABLES` (line_length or slenderness, payload_mass,
            canopy_mass, diameter, altitude, density, porosity; not D0/L with
            the diameter, nor the altitude with the density). The other
            quantities keep the values given by their keywords; the keywords
            of the varied ones may be left out (they are not used). Default:
            the box of `line_length` (or `slenderness`) and `porosity`.
        altitude: with "altitude" in `vary`, the altitude (m) at which the
            density is exactly `density`; elsewhere the density is `density`
            times the 1976 standard atmosphere's ratio rho(z) / rho(altitude)
            (traceable: `parajax._atmosphere.density_jnp`). Default: the
            standard atmosphere's density itself.

    L is the distance between the canopy and payload centroids, as in Eq. 6.
    """

    payload_mass: Array
    canopy_mass: Array
    diameter: Array
    density: Array
    g: Array
    line_mass_per_length: Array
    #: L (m) and porosity where they are not varied (NaN where they are)
    fixed_line_length: Array
    fixed_porosity: Array
    #: where the density is `density` when the altitude is varied (m)
    base_altitude: Array
    aero: AbstractPorosityModel
    variable: str = eqx.field(static=True)
    variables: tuple[str, str] = eqx.field(static=True)
    # Bounds are array leaves (not static), so problems that differ only in
    # their numbers share one compilation; which V0 bounds are active is static.
    box: Float[Array, "2 2"]
    V0_box: Float[Array, " 2"]
    constraint_names: tuple[str, ...] = eqx.field(static=True)
    chain: str = eqx.field(static=True)

    def __init__(
        self,
        *,
        payload_mass: ArrayLike | None = None,
        canopy_mass: ArrayLike | None = None,
        diameter: ArrayLike | None = None,
        line_length: Sequence[float] | float | None = None,
        slenderness: Sequence[float] | None = None,
        porosity: Sequence[float] | float | None = None,
        V0_min: float | None = None,
        V0_max: float | None = None,
        aero: AbstractPorosityModel | None = None,
        density: ArrayLike | None = None,
        g: ArrayLike = 9.80665,
        line_mass_per_length: ArrayLike = 0.0,
        chain: str = "practical",
        vary: Mapping[str, Sequence[float]] | None = None,
        altitude: float | None = None,
    ):
        if chain not in _CHAINS:
            raise ValueError(f"Problem: chain must be one of {', '.join(_CHAINS)}, got {chain!r}")
        self.chain = chain
        if vary is None:
            vary = _legacy_box(line_length, slenderness, porosity)
            line_length = porosity = None
        names = _check_vary(vary)
        self.variables = names
        self.variable = names[0]
        bounds = [check_bounds(n, vary[n]) for n in names]
        self.box = jnp.array(bounds, dtype=float)
        values = {
            "payload_mass": payload_mass,
            "canopy_mass": canopy_mass,
            "diameter": diameter,
            "line_length": line_length,
            "porosity": porosity,
        }
        if "slenderness" in names or "line_length" in names:
            if line_length is not None:
                values["line_length"] = None  # not used: L is varied
        elif slenderness is not None:
            raise ValueError("Problem: slenderness is a variable: give it in vary, or line_length")
        fixed = {}
        for name, v in values.items():
            if name in names or (name == "line_length" and "slenderness" in names):
                fixed[name] = math.nan
                continue
            if v is None:
                raise ValueError(f"Problem: give {name} (a number), or vary it")
            iv = VARIABLES[name].interval
            if np.ndim(v) != 0:
                raise ValueError(f"Problem: {name} must be a number here, got {v!r}")
            check_range(name, v, iv.lo, iv.hi, lo_open=iv.lo_open, hi_open=iv.hi_open, unit=iv.unit)
            fixed[name] = v
        if "altitude" in names:
            if (altitude is None) != (density is None):
                raise ValueError(
                    "Problem: with the altitude varied, density is the density at `altitude`: "
                    "give both or neither"
                )
            if altitude is None:
                altitude = 0.0
                density = float(density_jnp(0.0))
            check_bounds("altitude", (altitude, altitude))
        elif altitude is not None:
            raise ValueError("Problem: altitude is used where it is varied; give density")
        if density is None:
            density = math.nan if "density" in names else 1.225
        if "density" not in names:
            check_range("density", density, 0.0, math.inf, lo_open=True, unit=" kg/m^3")
        check_range("g", g, 0.0, math.inf, lo_open=True, unit=" m/s^2")
        check_range("line_mass_per_length", line_mass_per_length, 0.0, math.inf, unit=" kg/m")
        self.payload_mass = as_float(fixed["payload_mass"])
        self.canopy_mass = as_float(fixed["canopy_mass"])
        self.diameter = as_float(fixed["diameter"])
        self.fixed_line_length = as_float(fixed["line_length"])
        self.fixed_porosity = as_float(fixed["porosity"])
        self.base_altitude = as_float(math.nan if altitude is None else altitude)
        self.density = as_float(density)
        self.g = as_float(g)
        self.line_mass_per_length = as_float(line_mass_per_length)
        vlo = 0.0 if V0_min is None else float(V0_min)
        vhi = math.inf if V0_max is None else float(V0_max)
        if V0_min is not None:
            check_range("V0_min", vlo, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m/s")
        if V0_max is not None:
            check_range("V0_max", vhi, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m/s")
        if vlo > vhi:
            raise ValueError(f"V0_min ({vlo:g} m/s) must not exceed V0_max ({vhi:g} m/s)")
        self.V0_box = jnp.array([vlo, vhi], dtype=float)
        self.constraint_names = (("V0_min",) if V0_min is not None else ()) + (
            ("V0_max",) if V0_max is not None else ()
        )
        if aero is None:
            aero = FixedCoefficients()
        if not isinstance(aero, AbstractPorosityModel):
            raise ValueError(
                "aero must be a porosity model (FixedCoefficients or PorosityTable), got "
                f"{type(aero).__name__}"
            )
        aero.check_porosity_bounds(*self.porosity_bounds)
        self.aero = aero

    # -- variables --------------------------------------------------------
    @property
    def x_bounds(self) -> tuple[float, float]:
        """Bounds on the first variable (L in m, or D0/L, by default)."""
        return (float(self.box[0, 0]), float(self.box[0, 1]))

    @property
    def y_bounds(self) -> tuple[float, float]:
        """Bounds on the second variable (the porosity, by default)."""
        return (float(self.box[1, 0]), float(self.box[1, 1]))

    def bounds(self, name: str) -> tuple[float, float]:
        """Bounds on the variable `name` (one of `variables`)."""
        return self.x_bounds if name == self.variables[0] else self.y_bounds

    @property
    def porosity_bounds(self) -> tuple[float, float]:
        """Bounds on the porosity lambda (fractions); (p, p) where it is fixed at p."""
        if self.variables[1] == "porosity":
            return self.y_bounds
        p = float(self.fixed_porosity)
        return (p, p)

    @property
    def V0_bounds(self) -> tuple[float, float]:
        """(V0_min, V0_max) in m/s; 0 and inf where unbounded."""
        return (float(self.V0_box[0]), float(self.V0_box[1]))

    @property
    def L_bounds(self) -> tuple[float, float]:
        """Bounds on the line length L in m (derived when working in D0/L;
        (L, L) where it is fixed at L)."""
        if self.variable == "line_length":
            return self.x_bounds
        if self.variable == "slenderness":
            D0 = float(self.diameter)
            return (D0 / self.x_bounds[1], D0 / self.x_bounds[0])
        L = float(self.fixed_line_length)
        return (L, L)

    def line_length(self, x: ArrayLike) -> Array:
        """L in m from the first decision variable (L itself, or D0/L; the
        fixed L where the line length is not varied)."""
        x = as_float(x)
        if self.variable == "line_length":
            return x
        if self.variable == "slenderness":
            return self.diameter / x
        return jnp.broadcast_to(self.fixed_line_length, x.shape)

    def porosity_of(self, y: ArrayLike) -> Array:
        """The porosity from the second decision variable (the fixed
        porosity where it is not varied)."""
        y = as_float(y)
        if self.variables[1] == "porosity":
            return y
        return jnp.broadcast_to(self.fixed_porosity, y.shape)

    def to_unit(self, x: ArrayLike, y: ArrayLike) -> Array:
        """Map (x, y) to unit coordinates u in [0, 1]^2 (last axis)."""
        lo, span = self.box[:, 0], self.box[:, 1] - self.box[:, 0]
        xy = jnp.stack(jnp.broadcast_arrays(as_float(x), as_float(y)), axis=-1)
        return jnp.where(span > 0, (xy - lo) / jnp.where(span > 0, span, 1.0), 0.0)

    def from_unit(self, u: Array) -> tuple[Array, Array]:
        """(x, y) from unit coordinates u (last axis 2)."""
        lo, span = self.box[:, 0], self.box[:, 1] - self.box[:, 0]
        xy = lo + u * span
        return xy[..., 0], xy[..., 1]

    # -- the physics chain ---------------------------------------------------
    def _point(self, x, y):
        """(L, lambda, m_p, m_c without lines, D0, rho) at the design point (x, y)."""
        m_p, m_c, D0, rho = self.payload_mass, self.canopy_mass, self.diameter, self.density
        x = as_float(x)
        for name, v in zip(self.variables, (x, as_float(y))):
            if name == "payload_mass":
                m_p = v
            elif name == "canopy_mass":
                m_c = v
            elif name == "diameter":
                D0 = v
            elif name == "density":
                rho = v
            elif name == "altitude":
                # the standard atmosphere's ratio: `density` at base_altitude exactly
                rho = self.density * (density_jnp(v) / density_jnp(self.base_altitude))
        return self.line_length(x), self.porosity_of(y), m_p, m_c, D0, rho

    def evaluate(self, x: ArrayLike, y: ArrayLike) -> Evaluation:
        """The chain (x, y) -> V0, Froude, D0/L, B_m, B_i -> System (Eq. 27;
        Eq. 6 with ``chain="physical"``).

        Arguments:
            x: the first decision variable: by default L in m, or D0/L if
                the problem was set up with `slenderness` bounds.
            y: the second: by default the geometric porosity lambda (fraction).

        Scalar inputs; use `jax.vmap` for batches. Differentiable in both.
        """
        L, lam, m_p, m_c0, D0, rho = self._point(x, y)
        C_T0, aero = self.aero.coefficients(lam)
        m_c = m_c0 + self.line_mass_per_length * L
        area = jnp.pi * D0**2 / 4.0
        B_m, B_i = apparent_mass(lam)
        s = D0 / L
        if self.chain == "physical":
            # V0 as `System.from_physical` computes it from C_T0 (Eq. 6)
            V0 = jnp.sqrt((m_c + m_p) * self.g / (0.5 * rho * C_T0 * area))
            froude = V0**2 / (self.g * L)
            system = System.from_physical(
                canopy_mass=m_c,
                payload_mass=m_p,
                diameter=D0,
                line_length=L,
                density=rho,
                g=self.g,
                C_T0=C_T0,
                B_m=B_m,
                B_i=B_i,
                aero=aero,
            )
        else:
            # The glide speed is defined by C_T(alpha0) = C_T0 (Eq. 6 definition).
            V0 = jnp.sqrt(2.0 * (m_c + m_p) * self.g / (rho * area * C_T0))
            froude = V0**2 / (self.g * L)
            system = System.from_practical(froude, s, m_c / m_p, C_T0, B_m, B_i, aero)
        return Evaluation(
            L, lam, s, froude, V0, C_T0, m_c, m_c / m_p, B_m, B_i, system, m_p, D0, rho
        )

    def system(self, x: ArrayLike, y: ArrayLike) -> System:
        """The `System` of design point (x, y); see `evaluate`."""
        return self.evaluate(x, y).system

    # -- constraints ---------------------------------------------------------
    def constraint_text(self, name: str) -> str:
        """The constraint `name` ("V0_min" or "V0_max") as text, e.g. "V0 <= 8 m/s"."""
        if name == "V0_min":
            return f"V0 >= {self.V0_bounds[0]:g} m/s"
        if name == "V0_max":
            return f"V0 <= {self.V0_bounds[1]:g} m/s"
        raise ValueError(f"unknown constraint {name!r}")

    def constraints(self, ev: Evaluation) -> Array:
        """Normalised constraint values g_j (feasible where g_j <= 0), one per
        `constraint_names` entry: (V0_min - V0)/V0_min and (V0 - V0_max)/V0_max."""
        g = []
        if "V0_min" in self.constraint_names:
            g.append((self.V0_box[0] - ev.V0) / self.V0_box[0])
        if "V0_max" in self.constraint_names:
            g.append((ev.V0 - self.V0_box[1]) / self.V0_box[1])
        if not g:
            return jnp.zeros((0,), dtype=ev.V0.dtype)
        return jnp.stack(g)


#: the ways `Problem.evaluate` builds a System (see `Problem`)
_CHAINS = ("practical", "physical")


def _legacy_box(line_length, slenderness, porosity) -> dict:
    """The box of a problem given without `vary`: L (or D0/L) and porosity."""
    if (line_length is None) == (slenderness is None):
        raise ValueError(
            "Problem: give exactly one of line_length=(L_min, L_max) in m or "
            "slenderness=(min, max) for D0/L"
        )
    if line_length is not None:
        first = {"line_length": line_length}
    else:
        first = {"slenderness": slenderness}
    return {**first, "porosity": (0.0, 0.4) if porosity is None else porosity}


def _check_vary(vary) -> tuple[str, str]:
    """The names of `vary` in the box's order, checked: two known, compatible variables."""
    from .._toml import suggest

    if not isinstance(vary, Mapping) or len(vary) != 2:
        raise ValueError(
            f"Problem: vary must map exactly two variables to (min, max) bounds, got {vary!r}"
        )
    for name in vary:
        if name not in VARIABLES:
            raise ValueError(
                f"Problem: unknown variable {name!r}" + suggest(str(name), list(VARIABLES))
            )
    names = ordered(vary)
    for a, b, why in _EXCLUSIVE:
        if {a, b} == set(names):
            raise ValueError(f"Problem: vary {a} or {b}, not both ({why})")
    return names


#: pairs of variables a problem does not vary together
_EXCLUSIVE = (
    ("line_length", "slenderness", "both set L"),
    ("slenderness", "diameter", "D0/L would then move with the diameter: vary line_length"),
    ("altitude", "density", "the altitude sets the density"),
)
