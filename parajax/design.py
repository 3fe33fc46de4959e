"""Gradient-based design of line length and canopy porosity.

A design problem fixes the physical data of a parachute-payload system
(payload and canopy masses, nominal diameter D0, air density, g) and an
aerodynamic model as a function of geometric porosity lambda. The decision
variables are the line length L (or the slenderness D0/L) and lambda, each
within a box. Every candidate (L, lambda) is turned into a `System` by the
chain

    (L, lambda) -> C_T0(lambda), alpha0(lambda), C_Na(lambda), C_Ta(lambda)
                -> V0 = sqrt(2 (m_c + m_p) g / (rho A C_T0)),  A = pi D0^2/4
                -> Froude V0^2/(g L), D0/L, m_c/m_p, B_m(lambda), B_i(lambda)
                -> System.from_practical (Eq. 27)

and scored by a weighted sum of objectives (glide-stability margin of
Eq. 24, conservative margin of Eq. 29, coning angle, descent speed, and the
pitch-oscillation threshold of `parajax.find_threshold`; the last one is a
host-level search with an implicit-function gradient, optimised by a
host-level loop: see `PitchThreshold` and `optimize`).

Constraints
-----------
* The box on (L or D0/L, lambda) is handled by **projection**: the optimiser
  works in unit coordinates u in [0, 1]^2 and clips after every step, so no
  iterate ever leaves the box.
* The descent-speed bounds V0_min <= V0 <= V0_max are handled by an
  **augmented-Lagrangian penalty** (Powell-Hestenes-Rockafellar): the
  optimiser minimises -score + sum_j [max(0, mu_j + rho g_j)^2 - mu_j^2]/(2 rho)
  with g_j <= 0 the normalised constraints, and updates the multipliers
  mu_j <- max(0, mu_j + rho g_j) at regular intervals. Unlike a plain
  quadratic penalty this converges to the constrained optimum itself, not to
  a point slightly outside the feasible set.
* A problem where no start reaches a feasible point is reported as
  infeasible, naming the violated constraint (`InfeasibleDesignError`, or
  ``result.feasible = False`` with ``result.violated``), never as an optimum.

What makes the problem non-trivial
----------------------------------
With fixed aerodynamic coefficients V0 depends only on C_T0 and the loading,
so the V0 bounds are met either everywhere or nowhere. Two documented model
features couple the variables to the constraint and to each other:

* ``line_mass_per_length``: the suspension lines add mass to the canopy,
  m_c(L) = canopy_mass + line_mass_per_length * L (lumped at the canopy; an
  assumption). Longer lines then raise both m_c/m_p (destabilising, Fig. 3)
  and V0, against the stabilising fall of D0/L (Fig. 4), which gives an
  interior optimum in L.
* `PorosityTable`: a user table of C_T0, alpha0, C_Na and C_Ta against
  porosity, natural-cubic-spline interpolated. A lower C_T0 at high porosity
  raises V0, so the V0 bound limits the porosity.

The paper gives no such table. The default model, `FixedCoefficients`, keeps
the coefficients fixed (C_T0 = 0.7, alpha0 = 25 deg, C_Na = 0.552,
C_Ta = -0.1: the basic system of Eq. 31); porosity then acts only through
the apparent-mass coefficients B_m, B_i of `parajax.apparent_mass`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Array, ArrayLike, Float

from ._aero import AbstractAero, PolynomialAero, _spline_eval, _spline_second_derivs
from ._system import System, apparent_mass
from ._validate import check_range, is_concrete

__all__ = [
    "AbstractPorosityModel",
    "FixedCoefficients",
    "PorosityTable",
    "Problem",
    "Evaluation",
    "AbstractObjective",
    "Margin",
    "ConservativeMargin",
    "ConingAngle",
    "DescentSpeed",
    "PitchThreshold",
    "Weighted",
    "OBJECTIVES",
    "objective_from_spec",
    "InfeasibleDesignError",
    "DesignResult",
    "GridResult",
    "ParetoFront",
    "optimize",
    "grid_search",
    "pareto_front",
    "plot_contour",
    "pitch_threshold_available",
]


def _f(x: ArrayLike) -> Array:
    return jnp.asarray(x, dtype=float)


# ---------------------------------------------------------------------------
# Aerodynamic model as a function of porosity
# ---------------------------------------------------------------------------


class AbstractPorosityModel(eqx.Module):
    """Aerodynamic coefficients as a function of geometric porosity.

    Subclasses implement `coefficients(porosity) -> (C_T0, aero)`, where
    `aero` is an `AbstractAero` for the canopy at that porosity.
    """

    def coefficients(self, porosity: Array) -> tuple[Array, AbstractAero]:
        raise NotImplementedError

    def check_porosity_bounds(self, lo: float, hi: float) -> None:
        """Raise ValueError if the model is not defined on [lo, hi]."""


class FixedCoefficients(AbstractPorosityModel):
    """Coefficients that do not change with porosity (the default).

    The paper gives no data for C_T0, alpha0, C_Na and C_Ta against porosity,
    so by default they are held fixed; porosity then changes only the
    apparent-mass coefficients B_m and B_i (`parajax.apparent_mass`).

    Arguments:
        C_T0: gliding force coefficient (> 0). Default 0.7 (Eq. 31).
        aero: canopy force model. Default `PolynomialAero(25 deg, 0.552, -0.1)`,
            the basic system of Eqs. 31-32.
    """

    C_T0: Float[Array, ""]
    aero: AbstractAero

    def __init__(self, C_T0: ArrayLike = 0.7, aero: AbstractAero | None = None):
        check_range("C_T0", C_T0, 0.0, math.inf, lo_open=True, hi_open=True)
        self.C_T0 = _f(C_T0)
        if aero is None:
            aero = PolynomialAero(math.radians(25.0), 0.552, -0.1)
        if not isinstance(aero, AbstractAero):
            raise ValueError(f"aero must be an aerodynamic model, got {type(aero).__name__}")
        self.aero = aero

    def coefficients(self, porosity):
        return self.C_T0, self.aero


class PorosityTable(AbstractPorosityModel):
    """A table of C_T0, alpha0, C_Na and C_Ta against geometric porosity.

    Each column is interpolated by a natural cubic spline in porosity (C^2, so
    design gradients exist everywhere). At each porosity the canopy curves
    are the polynomials of Eq. 32 with the interpolated alpha0, C_Na and C_Ta.

    Arguments:
        porosity: strictly increasing porosities, fractions in [0, 1) (>= 2 rows).
        C_T0: gliding force coefficient at each porosity (> 0).
        alpha0: glide angle at each porosity, radians in (0, pi/2).
        C_Na, C_Ta: glide-point slopes at each porosity (per radian).

    The table is only used inside its porosity span; `Problem` refuses
    porosity bounds outside it. The paper gives no such data (Ref. 2 has it
    for ten canopies); the example specs in `examples/` use an *illustrative*
    table that is labelled as such.
    """

    porosity: Float[Array, " n"]
    C_T0_table: Float[Array, " n"]
    alpha0_table: Float[Array, " n"]
    C_Na_table: Float[Array, " n"]
    C_Ta_table: Float[Array, " n"]
    _m: Float[Array, "4 n"]

    def __init__(self, porosity, C_T0, alpha0, C_Na, C_Ta):
        cols = {
            "porosity": _f(porosity),
            "C_T0": _f(C_T0),
            "alpha0": _f(alpha0),
            "C_Na": _f(C_Na),
            "C_Ta": _f(C_Ta),
        }
        n = cols["porosity"].shape
        for name, col in cols.items():
            if col.ndim != 1 or col.shape != n:
                raise ValueError(
                    f"PorosityTable: column {name!r} must be 1-D with one value per porosity "
                    f"row ({n[0] if n else 0} rows), got shape {col.shape}"
                )
        if n[0] < 2:
            raise ValueError(f"PorosityTable: need at least 2 porosity rows, got {n[0]}")
        if all(is_concrete(c) for c in cols.values()):
            p = np.asarray(cols["porosity"])
            check_range("PorosityTable porosity", p, 0.0, 1.0, hi_open=True)
            d = np.diff(p)
            if (d <= 0).any():
                j = int(np.argmax(d <= 0))
                raise ValueError(
                    f"PorosityTable: porosity must be strictly increasing; row {j + 1} "
                    f"({p[j + 1]:g}) does not exceed row {j} ({p[j]:g})"
                )
            check_range("PorosityTable C_T0", cols["C_T0"], 0.0, math.inf, lo_open=True)
            check_range(
                "PorosityTable alpha0", cols["alpha0"], 0.0, math.pi / 2, lo_open=True, hi_open=True
            )
            check_range("PorosityTable C_Na", cols["C_Na"])
            check_range("PorosityTable C_Ta", cols["C_Ta"])
        self.porosity = cols["porosity"]
        self.C_T0_table = cols["C_T0"]
        self.alpha0_table = cols["alpha0"]
        self.C_Na_table = cols["C_Na"]
        self.C_Ta_table = cols["C_Ta"]
        self._m = jnp.stack(
            [
                _spline_second_derivs(self.porosity, c)
                for c in (self.C_T0_table, self.alpha0_table, self.C_Na_table, self.C_Ta_table)
            ]
        )

    def _interp(self, j: int, table: Array, lam: Array) -> Array:
        return _spline_eval(self.porosity, table, self._m[j], lam)

    def columns(self, porosity: ArrayLike) -> dict[str, Array]:
        """Interpolated C_T0, alpha0, C_Na, C_Ta at `porosity`."""
        lam = _f(porosity)
        return {
            "C_T0": self._interp(0, self.C_T0_table, lam),
            "alpha0": self._interp(1, self.alpha0_table, lam),
            "C_Na": self._interp(2, self.C_Na_table, lam),
            "C_Ta": self._interp(3, self.C_Ta_table, lam),
        }

    def coefficients(self, porosity):
        c = self.columns(porosity)
        return c["C_T0"], PolynomialAero(c["alpha0"], c["C_Na"], c["C_Ta"])

    def check_porosity_bounds(self, lo, hi):
        p0, p1 = float(self.porosity[0]), float(self.porosity[-1])
        if lo < p0 - 1e-12 or hi > p1 + 1e-12:
            raise ValueError(
                f"porosity bounds [{lo:g}, {hi:g}] must lie inside the aero table's porosity "
                f"span [{p0:g}, {p1:g}] (the table is not extrapolated)"
            )
        # The spline may overshoot between rows: make sure the interpolated
        # coefficients stay physical over the whole design range.
        lam = np.linspace(lo, hi, 401)
        c = {k: np.asarray(v) for k, v in self.columns(lam).items()}
        if (c["C_T0"] <= 0).any():
            bad = lam[np.argmax(c["C_T0"] <= 0)]
            raise ValueError(
                f"PorosityTable: interpolated C_T0 must stay > 0 on the porosity bounds; it "
                f"is {c['C_T0'].min():.4g} near porosity {bad:g}"
            )
        a = c["alpha0"]
        if (a <= 0).any() or (a >= math.pi / 2).any():
            raise ValueError(
                "PorosityTable: interpolated alpha0 must stay in (0, 90) deg on the porosity "
                f"bounds; it spans [{math.degrees(a.min()):.4g}, {math.degrees(a.max()):.4g}] deg"
            )


# ---------------------------------------------------------------------------
# The design problem
# ---------------------------------------------------------------------------

_VARIABLES = ("line_length", "slenderness")


class Evaluation(eqx.Module):
    """Everything derived from one design point (L, lambda).

    Fields: L (m), porosity, slenderness D0/L, froude V0^2/(g L), V0 (m/s),
    C_T0, canopy_mass m_c (kg, lines included), mass_ratio m_c/m_p,
    B_m, B_i, system (`System`, Eq. 27).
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


class Problem(eqx.Module):
    """A parachute design problem in line length and porosity.

    Arguments (keyword only; SI units):
        payload_mass: m_p, kg (> 0).
        canopy_mass: m_c without the lines, kg (>= 0).
        diameter: nominal canopy diameter D0, m (> 0); reference area pi D0^2/4.
        line_length: bounds (L_min, L_max) on the line length L, m
            (0 < L_min <= L_max). Give exactly one of line_length / slenderness.
        slenderness: bounds on D0/L instead; the optimiser then works in D0/L.
        porosity: bounds (lambda_min, lambda_max), fractions in [0, 1).
            Default (0, 0.4), the span of the paper's apparent-mass data.
        V0_min, V0_max: descent-speed bounds, m/s (None: unbounded).
        aero: `FixedCoefficients` (default) or `PorosityTable`.
        density: air density rho, kg/m^3 (default 1.225).
        g: gravity, m/s^2 (default 9.80665).
        line_mass_per_length: mass of all suspension lines per metre of L,
            kg/m (>= 0, default 0), lumped into the canopy mass.

    L is the distance between the canopy and payload centroids, as in Eq. 6.
    """

    payload_mass: Array
    canopy_mass: Array
    diameter: Array
    density: Array
    g: Array
    line_mass_per_length: Array
    aero: AbstractPorosityModel
    variable: str = eqx.field(static=True)
    # Bounds are array leaves (not static), so problems that differ only in
    # their numbers share one compilation; which V0 bounds are active is static.
    box: Float[Array, "2 2"]
    V0_box: Float[Array, " 2"]
    constraint_names: tuple[str, ...] = eqx.field(static=True)

    def __init__(
        self,
        *,
        payload_mass: ArrayLike,
        canopy_mass: ArrayLike,
        diameter: ArrayLike,
        line_length: Sequence[float] | None = None,
        slenderness: Sequence[float] | None = None,
        porosity: Sequence[float] = (0.0, 0.4),
        V0_min: float | None = None,
        V0_max: float | None = None,
        aero: AbstractPorosityModel | None = None,
        density: ArrayLike = 1.225,
        g: ArrayLike = 9.80665,
        line_mass_per_length: ArrayLike = 0.0,
    ):
        check_range("payload_mass", payload_mass, 0.0, math.inf, lo_open=True, unit=" kg")
        check_range("canopy_mass", canopy_mass, 0.0, math.inf, unit=" kg")
        check_range("diameter", diameter, 0.0, math.inf, lo_open=True, unit=" m")
        check_range("density", density, 0.0, math.inf, lo_open=True, unit=" kg/m^3")
        check_range("g", g, 0.0, math.inf, lo_open=True, unit=" m/s^2")
        check_range("line_mass_per_length", line_mass_per_length, 0.0, math.inf, unit=" kg/m")
        self.payload_mass = _f(payload_mass)
        self.canopy_mass = _f(canopy_mass)
        self.diameter = _f(diameter)
        self.density = _f(density)
        self.g = _f(g)
        self.line_mass_per_length = _f(line_mass_per_length)
        if (line_length is None) == (slenderness is None):
            raise ValueError(
                "Problem: give exactly one of line_length=(L_min, L_max) in m or "
                "slenderness=(min, max) for D0/L"
            )
        variable = "line_length" if line_length is not None else "slenderness"
        unit = " m" if variable == "line_length" else ""
        self.variable = variable
        xb = _bounds(
            variable,
            line_length if line_length is not None else slenderness,
            0.0,
            math.inf,
            lo_open=True,
            unit=unit,
        )
        pb = _bounds("porosity", porosity, 0.0, 1.0, hi_open=True)
        self.box = jnp.array([xb, pb], dtype=float)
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
        """Bounds on the first variable (L in m, or D0/L)."""
        return (float(self.box[0, 0]), float(self.box[0, 1]))

    @property
    def porosity_bounds(self) -> tuple[float, float]:
        return (float(self.box[1, 0]), float(self.box[1, 1]))

    @property
    def V0_bounds(self) -> tuple[float, float]:
        """(V0_min, V0_max) in m/s; 0 and inf where unbounded."""
        return (float(self.V0_box[0]), float(self.V0_box[1]))

    @property
    def L_bounds(self) -> tuple[float, float]:
        """Bounds on the line length L in m (derived when working in D0/L)."""
        if self.variable == "line_length":
            return self.x_bounds
        D0 = float(self.diameter)
        return (D0 / self.x_bounds[1], D0 / self.x_bounds[0])

    def line_length(self, x: ArrayLike) -> Array:
        """L in m from the first decision variable (L itself, or D0/L)."""
        x = _f(x)
        return x if self.variable == "line_length" else self.diameter / x

    def to_unit(self, x: ArrayLike, porosity: ArrayLike) -> Array:
        """Map (x, lambda) to unit coordinates u in [0, 1]^2 (last axis)."""
        lo, span = self.box[:, 0], self.box[:, 1] - self.box[:, 0]
        xy = jnp.stack(jnp.broadcast_arrays(_f(x), _f(porosity)), axis=-1)
        return jnp.where(span > 0, (xy - lo) / jnp.where(span > 0, span, 1.0), 0.0)

    def from_unit(self, u: Array) -> tuple[Array, Array]:
        """(x, lambda) from unit coordinates u (last axis 2)."""
        lo, span = self.box[:, 0], self.box[:, 1] - self.box[:, 0]
        xy = lo + u * span
        return xy[..., 0], xy[..., 1]

    # -- the physics chain ---------------------------------------------------
    def evaluate(self, x: ArrayLike, porosity: ArrayLike) -> Evaluation:
        """The chain (L, lambda) -> V0, Froude, D0/L, B_m, B_i -> System (Eq. 27).

        Arguments:
            x: the first decision variable: L in m, or D0/L if the problem
                was set up with `slenderness` bounds.
            porosity: geometric porosity lambda (fraction).

        Scalar inputs; use `jax.vmap` for batches. Differentiable in both.
        """
        L = self.line_length(x)
        lam = _f(porosity)
        D0 = self.diameter
        C_T0, aero = self.aero.coefficients(lam)
        m_c = self.canopy_mass + self.line_mass_per_length * L
        m_p = self.payload_mass
        area = jnp.pi * D0**2 / 4.0
        # The glide speed is defined by C_T(alpha0) = C_T0 (Eq. 6 definition).
        V0 = jnp.sqrt(2.0 * (m_c + m_p) * self.g / (self.density * area * C_T0))
        froude = V0**2 / (self.g * L)
        s = D0 / L
        B_m, B_i = apparent_mass(lam)
        system = System.from_practical(froude, s, m_c / m_p, C_T0, B_m, B_i, aero)
        return Evaluation(L, lam, s, froude, V0, C_T0, m_c, m_c / m_p, B_m, B_i, system)

    def system(self, x: ArrayLike, porosity: ArrayLike) -> System:
        """The `System` of design point (x, porosity); see `evaluate`."""
        return self.evaluate(x, porosity).system

    # -- constraints ---------------------------------------------------------
    def constraint_text(self, name: str) -> str:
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


def _bounds(name, b, lo, hi, *, lo_open=False, hi_open=False, unit=""):
    try:
        b0, b1 = (float(v) for v in b)
    except (TypeError, ValueError):
        raise ValueError(f"{name} bounds must be a pair (min, max) of numbers, got {b!r}") from None
    check_range(f"{name} lower bound", b0, lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit)
    check_range(f"{name} upper bound", b1, lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit)
    if b0 > b1:
        raise ValueError(f"{name} bounds: lower bound {b0:g} exceeds upper bound {b1:g}")
    return (b0, b1)


# ---------------------------------------------------------------------------
# Objectives
# ---------------------------------------------------------------------------


class AbstractObjective(eqx.Module):
    """A design objective: `value(evaluation)` and a sense ("max" or "min").

    The optimiser maximises `score = value` for "max" objectives and
    `score = -value` for "min" objectives. Objectives combine linearly *in
    their scores*, so a positive weight always means "more of this goodness":
    ``Margin() + 0.01 * DescentSpeed()`` scores margin - 0.01 V0, the same as
    ``Weighted((Margin(), DescentSpeed()), (1.0, 0.01))``.
    """

    name: ClassVar[str] = "objective"
    sense: ClassVar[str] = "max"
    unit: ClassVar[str] = ""

    def value(self, ev: Evaluation) -> Array:
        raise NotImplementedError

    def score(self, ev: Evaluation) -> Array:
        v = self.value(ev)
        return v if self.sense == "max" else -v

    def __call__(self, ev: Evaluation) -> Array:
        return self.score(ev)

    # -- combination ------------------------------------------------------
    def _as_weighted(self) -> Weighted:
        return Weighted((self,), (1.0,))

    def __mul__(self, w):
        if isinstance(w, AbstractObjective):
            return NotImplemented
        ww = self._as_weighted()
        return Weighted(ww.terms, ww.weights * w)

    __rmul__ = __mul__

    def __neg__(self):
        return self * -1.0

    def __add__(self, other):
        if not isinstance(other, AbstractObjective):
            return NotImplemented
        a, b = self._as_weighted(), other._as_weighted()
        return Weighted(a.terms + b.terms, jnp.concatenate([a.weights, b.weights]))

    def __sub__(self, other):
        if not isinstance(other, AbstractObjective):
            return NotImplemented
        return self + (-other)


class Margin(AbstractObjective):
    """Glide-stability margin C_Na - C_Na(min) (Eq. 24), larger is better."""

    name: ClassVar[str] = "margin"
    sense: ClassVar[str] = "max"

    def value(self, ev):
        from ._linear import cna_min

        return ev.system.aero.C_Na - cna_min(ev.system)


class ConservativeMargin(AbstractObjective):
    """Conservative margin C_Na - C_Na(min) with C_Ta = 0 (Eq. 29), larger is better."""

    name: ClassVar[str] = "conservative_margin"
    sense: ClassVar[str] = "max"

    def value(self, ev):
        from ._linear import cna_min_conservative

        return ev.system.aero.C_Na - cna_min_conservative(ev.system)


class ConingAngle(AbstractObjective):
    """Steady coning angle beta in degrees (Eqs. 33-35), smaller is better.

    Uses `parajax.coning`. Where Eq. 35 has no valid root the value is NaN;
    the optimiser treats such points as infeasible.
    """

    name: ClassVar[str] = "coning_angle"
    sense: ClassVar[str] = "min"
    unit: ClassVar[str] = "deg"

    def value(self, ev):
        from ._coning import coning

        sol = coning(ev.system)
        return jnp.where(sol.valid, jnp.degrees(sol.beta), jnp.nan)


class DescentSpeed(AbstractObjective):
    """Descent speed V0 in m/s, smaller is better (a softer landing)."""

    name: ClassVar[str] = "descent_speed"
    sense: ClassVar[str] = "min"
    unit: ClassVar[str] = "m/s"

    def value(self, ev):
        return ev.V0


class Weighted(AbstractObjective):
    """A weighted sum of objectives: score = sum_k w_k score_k.

    Each term contributes its *score* (value for "max" terms, -value for "min"
    terms), so positive weights always mean "better". `weights` is an array
    leaf: vmap over it to trace a Pareto front.
    """

    terms: tuple[AbstractObjective, ...]
    weights: Float[Array, " n"]
    name: ClassVar[str] = "weighted"
    sense: ClassVar[str] = "max"

    def __init__(self, terms, weights):
        terms = tuple(terms)
        for t in terms:
            if not isinstance(t, AbstractObjective) or isinstance(t, Weighted):
                raise ValueError(f"Weighted: terms must be plain objectives, got {t!r}")
        if not terms:
            raise ValueError("Weighted: need at least one objective term")
        self.terms = terms
        self.weights = _f(weights)
        if self.weights.shape[-1:] != (len(terms),):
            raise ValueError(
                f"Weighted: need one weight per term ({len(terms)}), got shape {self.weights.shape}"
            )

    def _as_weighted(self):
        return self

    def term_values(self, ev) -> Array:
        return jnp.stack([t.value(ev) for t in self.terms])

    def value(self, ev):
        return jnp.sum(self.weights * jnp.stack([t.score(ev) for t in self.terms]))

    def describe(self) -> str:
        w = np.asarray(self.weights)
        return " + ".join(
            f"{wi:g}*" + (f"(-{t.name})" if t.sense == "min" else t.name)
            for wi, t in zip(w, self.terms)
        )


class PitchThreshold(AbstractObjective):
    """The pitch-oscillation threshold, in degrees, larger is better.

    The smallest planar disturbance along `direction` (default "-pitch":
    the canopy pitched nose-down, alpha above alpha0) after which the
    motion ends in a pitching oscillation instead of the glide
    (`parajax.find_threshold`, mode "pitch"). Where no such disturbance
    exists up to `max_deg` the value is `max_deg` (saturated, zero
    gradient): "no oscillation up to max_deg" counts as max_deg.

    This objective is a host-level computation (a bracket scan and a Newton
    iteration on trajectory solves), not a jax expression: `optimize`
    switches to its host-level loop for objectives that contain it, with
    the gradient from the implicit function theorem
    (`parajax._threshold.threshold_value_and_grad`). Calling `value` on a
    concrete `Evaluation` runs `find_threshold`; under `jax.jit`/`vmap` it
    raises. See docs/design.md, "Pitch-oscillation threshold".

    Arguments:
        direction: "-pitch" (default) or "pitch", or any direction accepted
            by `find_threshold`.
        max_deg: largest disturbance considered (degrees, default 60).
        xtol_deg: tolerance of the threshold (default 0.01 deg).
        t1: horizon of the final-motion classification (default 600).
    """

    direction: str = eqx.field(static=True, default="-pitch")
    max_deg: float = eqx.field(static=True, default=60.0)
    xtol_deg: float = eqx.field(static=True, default=0.01)
    t1: float = eqx.field(static=True, default=600.0)
    name: ClassVar[str] = "pitch_threshold"
    sense: ClassVar[str] = "max"
    unit: ClassVar[str] = "deg"

    def __check_init__(self):
        from ._threshold import parse_direction

        parse_direction(self.direction)
        for key in ("max_deg", "xtol_deg", "t1"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"PitchThreshold: {key} must be a positive number, got {v!r}")
        if self.max_deg > 180:
            raise ValueError(f"PitchThreshold: max_deg must be <= 180, got {self.max_deg}")

    def threshold_options(self) -> dict[str, Any]:
        return {
            "max_deg": float(self.max_deg),
            "xtol_deg": float(self.xtol_deg),
            "t1": float(self.t1),
        }

    def value(self, ev):
        if not is_concrete(ev.system.k):
            raise ValueError(
                "PitchThreshold cannot be evaluated under jax.jit/vmap/grad (it is a host-level "
                "threshold search); use design.optimize, which runs a host-level loop for it, or "
                "parajax._threshold.threshold_value_and_grad for its gradient"
            )
        from ._threshold import find_threshold

        r = find_threshold(ev.system, self.direction, "pitch", **self.threshold_options())
        thr = np.asarray(r.threshold_deg, dtype=float)
        return jnp.asarray(np.where(np.isfinite(thr), thr, float(self.max_deg)))


def _has_threshold(objective) -> bool:
    w = objective if isinstance(objective, Weighted) else objective._as_weighted()
    return any(isinstance(t, PitchThreshold) for t in w.terms)


#: spec name -> objective class.
OBJECTIVES: dict[str, type[AbstractObjective]] = {
    "margin": Margin,
    "conservative_margin": ConservativeMargin,
    "coning_angle": ConingAngle,
    "descent_speed": DescentSpeed,
    "pitch_threshold": PitchThreshold,
}


def pitch_threshold_available() -> bool:
    """Whether the pitch-oscillation-threshold objective (`PitchThreshold`)
    is offered: True. Its gradient comes from the implicit function theorem
    on the smooth functional of `parajax.find_threshold`
    (`parajax._threshold.threshold_value_and_grad`); `optimize` runs a
    host-level loop for objectives that contain it."""
    return True


def _short(v) -> str:
    """repr of a value for a one-line message, at most 40 characters."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**20:
        return f"an integer of {len(str(abs(v)))} digits"
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


def objective_from_spec(spec: Any) -> AbstractObjective:
    """A `Weighted` objective from a name ("margin"), a mapping
    {name: weight}, or an `AbstractObjective` (a single one is wrapped with
    weight 1, so equal problems share one compilation whichever form is used).
    For "pitch_threshold" the weight may be a mapping {"weight", "direction",
    "max_deg", "xtol_deg", "t1"} (the `PitchThreshold` options)."""
    if isinstance(spec, AbstractObjective):
        return spec._as_weighted()
    if isinstance(spec, str):
        spec = {spec: 1.0}
    if not isinstance(spec, Mapping) or not spec:
        raise ValueError(
            "objective must be a name, a non-empty mapping {name: weight} or an objective; "
            f"got {spec!r}"
        )
    terms, weights = [], []
    for name, w in spec.items():
        if name == "pitch_threshold" and isinstance(w, Mapping):
            # {"weight": 1.0, "direction": "-pitch", "max_deg": 60, "xtol_deg": 0.01}
            allowed = {"weight", "direction", "max_deg", "xtol_deg", "t1"}
            bad = sorted(set(w) - allowed)
            if bad:
                raise ValueError(
                    f"objective 'pitch_threshold': unknown option {bad[0]!r}; allowed: "
                    + ", ".join(sorted(allowed))
                )
            opts = {k: v for k, v in w.items() if k != "weight"}
            for k in ("max_deg", "xtol_deg", "t1"):
                if k in opts:
                    try:
                        opts[k] = float(opts[k])
                    except (TypeError, ValueError, OverflowError):
                        raise ValueError(
                            f"objective 'pitch_threshold': {k} must be a number, "
                            f"got {_short(opts[k])}"
                        ) from None
            try:
                terms.append(PitchThreshold(**opts))
            except (TypeError, OverflowError) as exc:  # e.g. a 400-digit direction component
                raise ValueError(f"objective 'pitch_threshold': {exc}") from None
            w = w.get("weight", 1.0)
            try:
                w = float(w)
            except (TypeError, ValueError, OverflowError):
                raise ValueError(
                    f"objective weight for {name!r} must be a number, got {_short(w)}"
                ) from None
            if not math.isfinite(w):
                raise ValueError(f"objective weight for {name!r} must be finite, got {w}")
            weights.append(w)
            continue
        if name not in OBJECTIVES:
            raise ValueError(f"unknown objective {name!r}; choose from {', '.join(OBJECTIVES)}")
        try:
            w = float(w)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(
                f"objective weight for {name!r} must be a number, got {_short(w)}"
            ) from None
        if not math.isfinite(w):
            raise ValueError(f"objective weight for {name!r} must be finite, got {w}")
        terms.append(OBJECTIVES[name]())
        weights.append(w)
    return Weighted(tuple(terms), weights)


# ---------------------------------------------------------------------------
# Optimiser: projected optax steps + augmented Lagrangian for V0
# ---------------------------------------------------------------------------


class InfeasibleDesignError(ValueError):
    """No design in the box meets the constraints; the message names them."""


# Size caps, checked before anything is allocated (docs/design.md, "Limits").
# The optimiser records every start's path, (starts, steps + 1) points of a
# few float64 each, and vmaps all starts at once; a grid search evaluates
# n_x * n_porosity points. The caps are far above any useful study and keep
# a mistyped spec (starts = 100000000) from exhausting the machine.
MAX_STARTS = 4096
MAX_STEPS = 100_000
MAX_OPTIMIZER_POINTS = 2_000_000  # starts * (steps + 1)
MAX_GRID_POINTS = 4_000_000  # n_x * n_porosity
MAX_SEED = 2**32 - 1


def check_optimizer_size(starts: int, steps: int, outer: int = 1, seed: int = 0) -> None:
    """Raise ValueError naming the first of starts, steps, outer, seed over its cap.

    Arguments are plain integers (the number of starts, not the array).
    """
    for name, v, lo, hi in (
        ("starts", starts, 1, MAX_STARTS),
        ("steps", steps, 1, MAX_STEPS),
        ("outer", outer, 1, MAX_STEPS),
        ("seed", seed, 0, MAX_SEED),
    ):
        if not lo <= v <= hi:
            shown = v if abs(v) < 10**20 else f"an integer of {len(str(abs(v)))} digits"
            raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {shown}")
    if starts * (steps + 1) > MAX_OPTIMIZER_POINTS:
        raise ValueError(
            f"starts * (steps + 1) = {starts * (steps + 1)} optimiser points is over the "
            f"limit of {MAX_OPTIMIZER_POINTS}: use fewer starts or steps"
        )


def check_grid_size(nx: int, nl: int) -> None:
    """Raise ValueError if an n_x by n_porosity grid is too small or over the cap."""
    if nx < 2 or nl < 2:
        raise ValueError(f"grid_search: n must be >= 2 per axis, got {(nx, nl)}")
    if nx * nl > MAX_GRID_POINTS:
        raise ValueError(
            f"grid_search: n_x * n_porosity = {nx * nl} points is over the limit of "
            f"{MAX_GRID_POINTS}"
        )


@dataclasses.dataclass(frozen=True)
class DesignResult:
    """Result of `optimize`.

    Attributes:
        feasible: whether the returned point meets every constraint (to ctol).
        violated: names of the violated constraints ("V0_max", ...) when not.
        message: one line saying what happened.
        L, porosity, slenderness, V0: the optimum (best feasible start).
        objective: its objective value (the maximised score).
        values: per-objective-term values at the optimum {name: value}.
        constraints: {name: {"value", "bound", "satisfied", "text"}}.
        converged: projected-gradient and constraint tolerances met.
        history: {"L", "porosity", "objective", "violation"} along the best
            start's path (step 0 = the start).
        starts: per-start arrays {"L0", "porosity0", "L", "porosity",
            "objective", "violation", "converged", "feasible"}.
        best: index of the chosen start; steps: optimiser steps per start.
        evaluation: the `Evaluation` at the optimum.
    """

    feasible: bool
    violated: tuple[str, ...]
    message: str
    L: float
    porosity: float
    slenderness: float
    V0: float
    objective: float
    values: dict[str, float]
    constraints: dict[str, dict[str, Any]]
    converged: bool
    history: dict[str, np.ndarray]
    starts: dict[str, np.ndarray]
    best: int
    steps: int
    projected_gradient: float
    evaluation: Evaluation = dataclasses.field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no history arrays)."""
        return {
            "feasible": self.feasible,
            "violated": list(self.violated),
            "message": self.message,
            "L": self.L,
            "porosity": self.porosity,
            "slenderness": self.slenderness,
            "objective": self.objective,
            "values": self.values,
            "V0": self.V0,
            "constraints": self.constraints,
            "converged": self.converged,
            "projected_gradient": self.projected_gradient,
            "starts": int(len(self.starts["L"])),
            "starts_converged": int(np.sum(self.starts["converged"])),
            "steps": self.steps,
        }


@functools.lru_cache(maxsize=32)
def _default_optimizer(
    steps: int, learning_rate: float, decay: float = 1e-4
) -> optax.GradientTransformation:
    # Adam in unit coordinates (the box is [0, 1]^2, so one learning rate
    # suits both variables whatever their units); the step size decays
    # geometrically to 1e-4 of its start so the last iterates settle to
    # well below any plotting or grid resolution.
    sched = optax.exponential_decay(learning_rate, transition_steps=steps, decay_rate=decay)
    return optax.adam(sched)


def _lagrangian(problem, objective, rho):
    def f(u, mu, scales):
        x, lam = problem.from_unit(u)
        ev = problem.evaluate(x, lam)
        score = objective.score(ev)
        g = problem.constraints(ev)
        # scaled objective and constraints: O(1) gradients in unit coordinates
        gs = g / scales[1:]
        pen = jnp.sum(jnp.maximum(0.0, mu + rho * gs) ** 2 - mu**2) / (2.0 * rho)
        viol = jnp.max(jnp.maximum(g, 0.0), initial=0.0)
        return -score / scales[0] + pen, (score, g, gs, viol)

    return f


def _raw(problem, objective):
    def f(u):
        x, lam = problem.from_unit(u)
        ev = problem.evaluate(x, lam)
        return jnp.concatenate([objective.score(ev)[None], problem.constraints(ev)])

    return f


def _scales(problem, objective, u0):
    """Typical gradient size (infinity norm in unit coordinates) of the score
    and of each constraint at the starts (median over starts).

    Only an order of magnitude is needed, so central differences with a step
    of 1e-3 of the box are used: they reuse the primal graph, which keeps the
    compilation small (a forward-mode Jacobian would add a third copy of the
    physics to the compiled optimiser).
    """
    h = 1e-3
    offsets = jnp.array([[h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]])
    # points stay inside the box so the interpolation tables are not left
    pts = jnp.clip(u0[:, None, :], h, 1.0 - h) + offsets[None]  # (n, 4, 2)
    vals = jax.vmap(jax.vmap(_raw(problem, objective)))(pts)  # (n, 4, 1 + n_con)
    d_x = (vals[:, 0] - vals[:, 1]) / (2 * h)
    d_l = (vals[:, 2] - vals[:, 3]) / (2 * h)
    mag = jnp.nanmedian(jnp.maximum(jnp.abs(d_x), jnp.abs(d_l)), axis=0)
    s_f = jnp.where(jnp.isfinite(mag[0]) & (mag[0] > 0), mag[0], 1.0)
    # a constraint whose value hardly changes over the box (fixed
    # coefficients: V0 does not depend on porosity) keeps a floor, so it is
    # not blown up by a division by ~0
    s_g = jnp.where(jnp.isfinite(mag[1:]), jnp.maximum(mag[1:], 1e-2), 1.0)
    return jnp.concatenate([s_f[None], s_g])


def _solve_one(problem, objective, u0, optimizer, steps, outer, rho, scales):
    """One projected augmented-Lagrangian run from u0 (unit coordinates)."""
    lag = _lagrangian(problem, objective, rho)
    vg = jax.value_and_grad(lag, has_aux=True)
    n_con = len(problem.constraint_names)
    inner = max(steps // outer, 1)

    def step(carry, k):
        u, state, mu = carry
        (_, (score, g, gs, viol)), grad = vg(u, mu, scales)
        # projected gradient of the (scaled) augmented Lagrangian at u
        pg = jnp.max(jnp.abs(u - jnp.clip(u - grad, 0.0, 1.0)))
        updates, state = optimizer.update(grad, state, u)
        u_new = jnp.clip(optax.apply_updates(u, updates), 0.0, 1.0)
        # multiplier update at the end of each inner block
        upd = (k + 1) % inner == 0
        mu = jnp.where(upd, jnp.maximum(0.0, mu + rho * gs), mu)
        return (u_new, state, mu), (u, score, g, viol, pg)

    mu0 = jnp.zeros((n_con,))
    carry = (u0, optimizer.init(u0), mu0)
    # steps + 1 evaluations: the last one only records the final point (its
    # update is discarded), so the physics is compiled once, not twice
    _, (path, scores, gs_, viols, pgs) = jax.lax.scan(step, carry, jnp.arange(steps + 1))
    return path[-1], scores[-1], gs_[-1], viols[-1], pgs[-1], path, scores, viols


def _starts_unit(problem, starts, seed) -> jnp.ndarray:
    if isinstance(starts, int | np.integer):
        if starts < 1:
            raise ValueError(f"starts must be >= 1, got {starts}")
        if starts == 1:
            return jnp.full((1, 2), 0.5)
        # Latin hypercube: each start in its own 1/n stratum of each axis, so
        # even a few starts cover both ends of both variables (local optima
        # sit at opposite porosity bounds in some problems).
        kp, kq, ku = jax.random.split(jax.random.PRNGKey(seed), 3)
        strata = jnp.stack(
            [jax.random.permutation(kp, starts), jax.random.permutation(kq, starts)], axis=-1
        )
        jitter = jax.random.uniform(ku, (starts, 2), minval=0.1, maxval=0.9)
        return (strata + jitter) / starts
    arr = np.asarray(starts, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(
            "starts must be an int or an array of shape (n, 2) of (x, porosity) points, got "
            f"shape {arr.shape}"
        )
    lo = np.array([problem.x_bounds[0], problem.porosity_bounds[0]])
    hi = np.array([problem.x_bounds[1], problem.porosity_bounds[1]])
    if ((arr < lo - 1e-12) | (arr > hi + 1e-12)).any():
        raise ValueError(
            f"starts must lie in the box {problem.variable} in [{lo[0]:g}, {hi[0]:g}], "
            f"porosity in [{lo[1]:g}, {hi[1]:g}]"
        )
    return problem.to_unit(arr[:, 0], arr[:, 1])


def _solve_starts(problem, objective, u0, optimizer, steps, outer, rho):
    """All starts in one vmap, with common scales from the starts."""
    scales = _scales(problem, objective, u0)
    return jax.vmap(
        lambda u: _solve_one(problem, objective, u, optimizer, steps, outer, rho, scales)
    )(u0)


_solve_batch = eqx.filter_jit(_solve_starts)


# ---------------------------------------------------------------------------
# Host-level optimiser for objectives with a pitch-oscillation threshold
# ---------------------------------------------------------------------------


def _split_objective(objective):
    """(smooth Weighted, [(term index, PitchThreshold, weight)]). The smooth
    part is a zero-weight DescentSpeed when every term is a threshold."""
    w = objective if isinstance(objective, Weighted) else objective._as_weighted()
    weights = np.asarray(w.weights, dtype=float)
    thr = [
        (k, t, float(weights[k])) for k, t in enumerate(w.terms) if isinstance(t, PitchThreshold)
    ]
    idx = [k for k, t in enumerate(w.terms) if not isinstance(t, PitchThreshold)]
    if idx:
        smooth = Weighted(tuple(w.terms[k] for k in idx), weights[idx])
    else:
        smooth = Weighted((DescentSpeed(),), (0.0,))
    return smooth, thr


def _unit_system(problem, ui):
    x, lam = problem.from_unit(ui)
    return problem.system(x, lam)


@eqx.filter_jit
def _systems_of(problem, u):
    """Systems of a batch of unit points u (n, 2), batch axis (n,)."""
    return jax.vmap(lambda ui: _unit_system(problem, ui))(u)


@eqx.filter_jit
def _systems_vjp(problem, u, cotangent):
    """Chain rule u -> System: sum over leaves of cotangent * d leaf / d u,
    per member (reverse mode through Problem.evaluate, no trajectories)."""

    def f(u):
        arrays, _ = eqx.partition(_systems_of.__wrapped__(problem, u), eqx.is_inexact_array)
        return arrays

    _, vjp = jax.vjp(f, u)
    return vjp(cotangent)[0]


@eqx.filter_jit
def _smooth_parts(problem, smooth, u, mu, scales, rho):
    """Per start: Jacobian rows d(smooth score, penalty)/du and the aux
    (smooth score, g, scaled g, violation)."""

    def one(ui, mui):
        def both(ui):
            x, lam = problem.from_unit(ui)
            ev = problem.evaluate(x, lam)
            score = smooth.score(ev)
            g = problem.constraints(ev)
            gs = g / scales[1:]
            pen = jnp.sum(jnp.maximum(0.0, mui + rho * gs) ** 2 - mui**2) / (2.0 * rho)
            viol = jnp.max(jnp.maximum(g, 0.0), initial=0.0)
            return jnp.stack([score, pen]), (score, g, gs, viol)

        return jax.jacrev(both, has_aux=True)(ui)

    return jax.vmap(one)(u, mu)


_scales_jit = eqx.filter_jit(lambda problem, objective, u0: _scales(problem, objective, u0))


@eqx.filter_jit
def _opt_init(optimizer, u):
    return jax.vmap(optimizer.init)(u)


@eqx.filter_jit
def _opt_step(optimizer, grad, state, u):
    updates, state = jax.vmap(optimizer.update)(grad, state, u)
    return jnp.clip(optax.apply_updates(u, updates), 0.0, 1.0), state


def _optimize_host(problem, objective, u0, optimizer, steps, outer, rho, ctol, progress):
    """Projected augmented-Lagrangian steps in a Python loop (see `optimize`).

    All starts advance in lockstep: each step runs one batched, warm-started
    `threshold_value_and_grad` per threshold term over the systems of all
    starts, chains its System gradient to u with `jax.vjp`, and adds the
    jitted smooth part (other terms, V0 penalty). Same projection, multiplier
    update and optax optimiser (vmapped over starts) as `_solve_one`.
    Returns the arrays of `_solve_batch` (end point = the best feasible
    iterate of each start, else its last) plus {term index: thresholds}.
    """
    from tqdm.auto import tqdm

    from ._threshold import threshold_value_and_grad

    smooth, thr_terms = _split_objective(objective)
    u = jnp.asarray(u0)
    n = u.shape[0]
    n_con = len(problem.constraint_names)
    scales = np.asarray(_scales_jit(problem, smooth, u))
    mu = jnp.zeros((n, n_con))
    state = _opt_init(optimizer, u)
    inner = max(steps // outer, 1)
    prev = {k: (None, 200.0) for k, _, _ in thr_terms}
    path, scores, viols, gs_hist, pgs = [], [], [], [], []
    thr_vals, thr_hist = {}, {}
    scale0 = 1.0
    bar = tqdm(range(steps + 1), desc="optimize (pitch threshold)", disable=not progress)
    for step in bar:
        systems = _systems_of(problem, u)
        thr_total = np.zeros(n)
        g_thr = np.zeros((n, 2))
        for k, t, wk in thr_terms:
            s0, hor = prev[k]
            r = threshold_value_and_grad(
                systems, t.direction, "pitch", s0_deg=s0, horizon=hor, **t.threshold_options()
            )
            thr = np.asarray(r.threshold_deg, dtype=float).reshape(n)
            found = np.isfinite(thr)
            val = np.where(found, thr, float(t.max_deg))  # saturated: max_deg, zero gradient
            cot = eqx.partition(r.grad, eqx.is_inexact_array)[0]
            mask = jnp.asarray(found)
            cot = jax.tree_util.tree_map(
                lambda x, m=mask: jnp.where(
                    m.reshape((n,) + (1,) * (x.ndim - 1)), jnp.nan_to_num(x), 0.0
                ),
                cot,
            )
            du = np.nan_to_num(np.asarray(_systems_vjp(problem, u, cot)))
            thr_total += wk * val
            g_thr += wk * du
            thr_vals[k] = val
            thr_hist.setdefault(k, []).append(val)
            hz = np.asarray(r.horizon, dtype=float).reshape(n)
            prev[k] = (
                np.where(found, thr, np.nan),
                float(np.min(hz[found])) if found.any() else 200.0,
            )
        J, (score_s, g, gs, viol) = _smooth_parts(problem, smooth, u, mu, jnp.asarray(scales), rho)
        J = np.asarray(J)
        score = np.asarray(score_s) + thr_total
        grad_score = J[:, 0, :] + g_thr
        if step == 0:
            mag = np.max(np.abs(grad_score), axis=-1)
            mag = mag[np.isfinite(mag) & (mag > 0)]
            scale0 = float(np.median(mag)) if mag.size else 1.0
        grad = -grad_score / scale0 + J[:, 1, :]
        un = np.asarray(u)
        pg = np.max(np.abs(un - np.clip(un - grad, 0.0, 1.0)), axis=-1)
        path.append(un)
        scores.append(score)
        viols.append(np.asarray(viol))
        gs_hist.append(np.asarray(g))
        pgs.append(pg)
        if thr_terms:
            bar.set_postfix(threshold=f"{float(np.mean(thr_vals[thr_terms[0][0]])):.3f}")
        if step == steps:
            break
        u, state = _opt_step(optimizer, jnp.asarray(np.nan_to_num(grad)), state, u)
        if (step + 1) % inner == 0:
            mu = jnp.maximum(0.0, mu + rho * gs)
    path = np.stack(path, axis=1)  # (n, steps + 1, 2)
    scores = np.stack(scores, axis=1)
    viols = np.stack(viols, axis=1)
    gs_all = np.stack(gs_hist, axis=1)  # (n, steps + 1, n_con)
    pgs = np.stack(pgs, axis=1)
    # Per start, the best feasible iterate visited (the last one if none is
    # feasible): with tens of steps the multipliers have not settled, and
    # the last iterate may sit a hair outside a V0 bound it has been
    # tracking, or just past a jump of the threshold.
    ok = np.isfinite(scores) & (viols <= ctol)
    pick = np.where(ok.any(axis=1), np.argmax(np.where(ok, scores, -np.inf), axis=1), steps)
    rows = np.arange(n)
    known = {k: np.stack(v, axis=1)[rows, pick] for k, v in thr_hist.items()}
    return (
        path[rows, pick],
        scores[rows, pick],
        gs_all[rows, pick],
        viols[rows, pick],
        pgs[rows, pick],
        path,
        scores,
        viols,
        known,
    )


def optimize(
    problem: Problem,
    objective: Any = "margin",
    *,
    starts: int | ArrayLike | None = None,
    seed: int = 0,
    steps: int | None = None,
    learning_rate: float = 0.05,
    optimizer: optax.GradientTransformation | None = None,
    penalty: float = 100.0,
    outer: int = 10,
    gtol: float = 1e-4,
    ctol: float = 1e-6,
    on_infeasible: str = "raise",
    progress: bool = True,
) -> DesignResult:
    """Maximise an objective over (L or D0/L, porosity) within the constraints.

    Arguments:
        problem: the `Problem`.
        objective: an `AbstractObjective`, a name ("margin",
            "conservative_margin", "coning_angle", "descent_speed") or a
            mapping {name: weight}. "min" objectives are negated, so the
            combined score is always maximised.
        starts: number of starting points (a Latin-hypercube sample of the
            box drawn from `seed`; 1 = the box centre), or an (n, 2) array of
            (x, porosity) points. All starts run in one vmapped call; the best
            feasible end point is returned. Default 8 (4 with a
            `PitchThreshold` term).
        steps: optimiser steps per start. Default 1000 (30 with a
            `PitchThreshold` term).
        learning_rate: initial step of the default optimiser (unit
            coordinates), ignored when `optimizer` is given.
        optimizer: any optax `GradientTransformation` (it minimises the
            augmented Lagrangian in unit coordinates). Default: Adam with a
            geometric decay from `learning_rate` to 1e-4 of it over `steps`.
        penalty: augmented-Lagrangian parameter rho for the V0 constraints.
        outer: number of multiplier updates spread over the steps.
        gtol: convergence tolerance on the infinity norm of the projected
            gradient of the augmented Lagrangian (score units per unit box).
        ctol: feasibility tolerance on the normalised constraints
            (relative violation of a V0 bound).
        on_infeasible: "raise" (default) raises `InfeasibleDesignError`
            naming the violated constraint; "return" returns a result with
            ``feasible=False`` and ``violated`` set (L, porosity are then the
            least-violating point found, not an optimum).
        progress: show a tqdm progress bar (host-level loop only).

    Returns:
        `DesignResult`.

    Constraints: the box by projection, V0 bounds by augmented Lagrangian
    (see the module docstring).

    Objectives with a `PitchThreshold` term cannot run inside the jitted,
    vmapped scan: `optimize` then runs a host-level loop (`_optimize_host`)
    with the same projection, augmented Lagrangian and optax optimiser.
    Each step computes the thresholds of all starts in one batched,
    warm-started threshold search (typically 15-20 trajectory solves of
    t1 = 600 per start, a full 40-60 solve scan on the first step or when
    the warm bracket fails) plus one forward-mode solve for the implicit-
    function gradient, and chains it to (L, porosity) by `jax.vjp` through
    `Problem.evaluate`. Each start returns its best feasible iterate (not
    necessarily the last: the threshold is only piecewise smooth and the
    multipliers have few steps to settle). On a 2-core CPU that is about 2 s
    per step for
    one start (the default 30 steps x 4 starts: a few minutes), against
    milliseconds for the smooth objectives. The default optimiser there
    decays the step to 1e-2 (not 1e-4) of `learning_rate` over the fewer
    steps.
    """
    if not (penalty > 0 and math.isfinite(penalty)):
        raise ValueError(f"penalty must be a positive number, got {penalty}")
    objective = objective_from_spec(objective)
    host = _has_threshold(objective)
    if steps is None:
        steps = 30 if host else 1000
    if starts is None:
        starts = 4 if host else 8
    if on_infeasible not in ("raise", "return"):
        raise ValueError(f"on_infeasible must be 'raise' or 'return', got {on_infeasible!r}")
    if int(steps) < 1 or int(outer) < 1:
        raise ValueError(f"steps and outer must be >= 1, got steps={steps}, outer={outer}")
    if isinstance(starts, int | np.integer):
        n_starts = int(starts)
    else:  # an (n, 2) array; its shape is checked by _starts_unit
        n_starts = int(np.shape(starts)[0]) if np.ndim(starts) == 2 else 1
    check_optimizer_size(max(n_starts, 1), int(steps), int(outer), int(seed))
    if optimizer is None:
        optimizer = _default_optimizer(int(steps), float(learning_rate), 1e-2 if host else 1e-4)
    u0 = _starts_unit(problem, starts, seed)
    known: dict[str, np.ndarray] = {}
    if host:
        u, score, g, viol, pgn, path, scores, viols, known = _optimize_host(
            problem,
            objective,
            u0,
            optimizer,
            int(steps),
            int(outer),
            float(penalty),
            float(ctol),
            progress,
        )
    else:
        u, score, g, viol, pgn, path, scores, viols = _solve_batch(
            problem, objective, u0, optimizer, int(steps), int(outer), float(penalty)
        )
    u, score, g, viol, pgn = (np.asarray(a) for a in (u, score, g, viol, pgn))
    path, scores, viols = np.asarray(path), np.asarray(scores), np.asarray(viols)
    finite = np.isfinite(score) & np.all(np.isfinite(u), axis=-1)
    feas = finite & (viol <= ctol)
    conv = feas & (pgn <= gtol)
    x_all, lam_all = (np.asarray(a) for a in problem.from_unit(jnp.asarray(u)))
    L_all = np.asarray(problem.line_length(x_all))
    x0, lam0 = (np.asarray(a) for a in problem.from_unit(u0))
    px, plam = (np.asarray(a) for a in problem.from_unit(jnp.asarray(path)))
    starts_info = {
        "L0": np.asarray(problem.line_length(x0)),
        "porosity0": lam0,
        "L": L_all,
        "porosity": lam_all,
        "objective": score,
        "violation": viol,
        "projected_gradient": pgn,
        "converged": conv,
        "feasible": feas,
        "path_L": np.asarray(problem.line_length(px)),
        "path_porosity": plam,
    }
    names = problem.constraint_names
    if feas.any():
        best = int(np.argmax(np.where(feas, score, -np.inf)))
        violated: tuple[str, ...] = ()
    elif finite.any():
        best = int(np.argmin(np.where(finite, viol, np.inf)))
        violated = tuple(n for n, gv in zip(names, g[best]) if not gv <= ctol)
    else:  # no start ended where the objective is defined (e.g. no coning solution)
        best = 0
        violated = ("objective_defined",)
    ev = problem.evaluate(x_all[best], lam_all[best])
    xs, lams = problem.from_unit(jnp.asarray(path[best]))
    history = {
        "L": np.asarray(problem.line_length(xs)),
        "porosity": np.asarray(lams),
        "objective": scores[best],
        "violation": viols[best],
    }
    constraints = _constraint_report(problem, ev, ctol)
    values = _term_values(objective, ev, {k: float(v[best]) for k, v in known.items()})
    if violated:
        parts = [_violation_text(problem, n, ev) for n in violated]
        message = (
            "infeasible: no (L, porosity) in the box meets "
            + "; ".join(parts)
            + f" (closest point found: L = {float(ev.L):.4g} m, porosity = "
            f"{float(ev.porosity):.4g}, V0 = {float(ev.V0):.4g} m/s)"
        )
        if host:
            message += (
                f" [host-level loop, {int(steps)} steps: the V0 multipliers may not have "
                "settled; try more steps or a feasible start]"
            )
        if on_infeasible == "raise":
            raise InfeasibleDesignError(message)
        objective_value = float("nan")
    else:
        objective_value = float(score[best])
        message = (
            "converged"
            if conv[best]
            else f"not converged: projected gradient {pgn[best]:.2e} > gtol {gtol:g}"
        )
    return DesignResult(
        feasible=not violated,
        violated=violated,
        message=message,
        L=float(ev.L),
        porosity=float(ev.porosity),
        slenderness=float(ev.slenderness),
        V0=float(ev.V0),
        objective=objective_value,
        values=values,
        constraints=constraints,
        converged=bool(conv[best]),
        history=history,
        starts=starts_info,
        best=best,
        steps=int(steps),
        projected_gradient=float(pgn[best]),
        evaluation=ev,
    )


def _violation_text(problem, name, ev):
    if name == "objective_defined":
        return "the objective's own validity (it is undefined, e.g. no coning solution)"
    return f"{problem.constraint_text(name)} (constraint {name!r})"


def _constraint_report(problem, ev, ctol):
    out: dict[str, dict[str, Any]] = {}
    g = np.asarray(problem.constraints(ev))
    V0 = float(ev.V0)
    for name, gv in zip(problem.constraint_names, g):
        bound = problem.V0_bounds[0] if name == "V0_min" else problem.V0_bounds[1]
        out[name] = {
            "value": V0,
            "bound": bound,
            "satisfied": bool(gv <= ctol),
            "text": problem.constraint_text(name),
        }
    for name, val, (lo, hi) in (
        (problem.variable, _xval(problem, ev), problem.x_bounds),
        ("porosity", float(ev.porosity), problem.porosity_bounds),
    ):
        out[name] = {
            "value": val,
            "bound": [lo, hi],
            "satisfied": bool(lo - 1e-12 <= val <= hi + 1e-12),
            "text": f"{lo:g} <= {name} <= {hi:g}",
        }
    return out


def _xval(problem, ev):
    return float(ev.L) if problem.variable == "line_length" else float(ev.slenderness)


def _term_values(objective, ev, known=None) -> dict[str, float]:
    """Per-term values at `ev`; `known` maps term keys to values already
    computed (the thresholds of the host loop, so they are not searched again)."""
    w = objective if isinstance(objective, Weighted) else objective._as_weighted()
    known = known or {}
    out = {}
    for k, t in enumerate(w.terms):
        out[t.name] = known[k] if k in known else float(t.value(ev))
    out.setdefault("descent_speed", float(ev.V0))
    return out


# ---------------------------------------------------------------------------
# Brute force: a dense vmapped grid
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class GridResult:
    """Objective and constraints on a dense grid over the box.

    Attributes:
        x, porosity: 1-D grid axes (x is L in m or D0/L, per `variable`).
        L: line length along the x axis, m.
        objective: score, shape (len(x), len(porosity)); NaN where undefined.
        V0: descent speed on the grid, m/s.
        constraints: normalised g_j on the grid, shape (n_con, nx, nlam).
        feasible_mask: all g_j <= 0 and objective finite.
        feasible: whether any grid point is feasible; violated: names if not.
        best_x, best_L, best_porosity, best_objective: best feasible grid point.
        spacing: grid spacing (dx, dporosity).
    """

    variable: str
    x: np.ndarray
    L: np.ndarray
    porosity: np.ndarray
    objective: np.ndarray
    V0: np.ndarray
    constraints: np.ndarray
    constraint_names: tuple[str, ...]
    feasible_mask: np.ndarray
    feasible: bool
    violated: tuple[str, ...]
    best_x: float
    best_L: float
    best_porosity: float
    best_objective: float
    spacing: tuple[float, float]


_GRID_CHUNK = 8192


@eqx.filter_jit
def _grid_eval(problem, objective, X, LAM):
    def one(x, lam):
        ev = problem.evaluate(x, lam)
        return objective.score(ev), ev.V0, problem.constraints(ev)

    return jax.vmap(one)(X, LAM)


def grid_search(
    problem: Problem,
    objective: Any = "margin",
    n: int | tuple[int, int] = 201,
) -> GridResult:
    """Evaluate the objective on an n x n grid over the box (vmapped, in
    fixed-size chunks of 8192 points: one compilation for any n).

    A `PitchThreshold` term is evaluated by one batched `find_threshold`
    over all n^2 grid points (saturated at its max_deg where no threshold
    exists): some 40-60 trajectory solves of t1 = 600 per point, so keep n
    small (5-11) for such objectives.

    Arguments:
        problem: the `Problem`.
        objective: as for `optimize`.
        n: points per axis (int, or (n_x, n_porosity)); >= 2 each.

    Returns:
        `GridResult`, with the best feasible grid point.
    """
    objective = objective_from_spec(objective)
    nx, nl = (n, n) if isinstance(n, int | np.integer) else (int(n[0]), int(n[1]))
    check_grid_size(nx, nl)
    xs = np.linspace(*problem.x_bounds, nx)
    ls = np.linspace(*problem.porosity_bounds, nl)
    X, LAM = np.meshgrid(xs, ls, indexing="ij")
    # fixed-size chunks: one compilation for every grid size, bounded memory
    flat_x, flat_l = X.ravel(), LAM.ravel()
    n_pts = flat_x.size
    pad = (-n_pts) % _GRID_CHUNK
    flat_x = np.concatenate([flat_x, np.full(pad, flat_x[0])])
    flat_l = np.concatenate([flat_l, np.full(pad, flat_l[0])])
    host = _has_threshold(objective)
    smooth = _split_objective(objective)[0] if host else objective
    parts = [
        _grid_eval(
            problem,
            smooth,
            jnp.asarray(flat_x[i : i + _GRID_CHUNK]),
            jnp.asarray(flat_l[i : i + _GRID_CHUNK]),
        )
        for i in range(0, flat_x.size, _GRID_CHUNK)
    ]
    score, V0, g = (np.concatenate([np.asarray(pt[k]) for pt in parts])[:n_pts] for k in range(3))
    if host:
        # threshold terms: one batched find_threshold over all grid points
        # (about 40-60 trajectory solves per point: keep n small)
        from ._threshold import find_threshold

        systems = jax.vmap(problem.system)(jnp.asarray(X.ravel()), jnp.asarray(LAM.ravel()))
        for _, t, wk in _split_objective(objective)[1]:
            r = find_threshold(systems, t.direction, "pitch", **t.threshold_options())
            thr = np.asarray(r.threshold_deg, dtype=float).reshape(-1)
            score = score + wk * np.where(np.isfinite(thr), thr, float(t.max_deg))
    score = np.asarray(score).reshape(nx, nl)
    V0 = np.asarray(V0).reshape(nx, nl)
    g = np.moveaxis(np.asarray(g).reshape(nx, nl, -1), -1, 0)
    mask = np.isfinite(score) & np.all(g <= 0.0, axis=0)
    names = problem.constraint_names
    if mask.any():
        idx = np.unravel_index(np.argmax(np.where(mask, score, -np.inf)), score.shape)
        bx, bl, bo = float(xs[idx[0]]), float(ls[idx[1]]), float(score[idx])
        violated: tuple[str, ...] = ()
    else:
        bx = bl = bo = float("nan")
        violated = tuple(nm for nm, gj in zip(names, g) if not (gj <= 0).any())
        if not violated:
            violated = names or ("objective_defined",)
    L = np.asarray(problem.line_length(xs))
    return GridResult(
        variable=problem.variable,
        x=xs,
        L=L,
        porosity=ls,
        objective=score,
        V0=V0,
        constraints=g,
        constraint_names=names,
        feasible_mask=mask,
        feasible=bool(mask.any()),
        violated=violated,
        best_x=bx,
        best_L=float(problem.line_length(bx)) if math.isfinite(bx) else float("nan"),
        best_porosity=bl,
        best_objective=bo,
        spacing=(float(xs[1] - xs[0]), float(ls[1] - ls[0])),
    )


# ---------------------------------------------------------------------------
# Pareto front by a vmap over weights
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ParetoFront:
    """Weighted-sum Pareto front between two (or more) objectives.

    Attributes:
        weights: (n, n_terms) weights used.
        names: term names; values: (n, n_terms) term values at each optimum.
        L, porosity, V0: the optima; feasible: per weight.
    """

    names: tuple[str, ...]
    weights: np.ndarray
    values: np.ndarray
    L: np.ndarray
    porosity: np.ndarray
    V0: np.ndarray
    feasible: np.ndarray


@eqx.filter_jit
def _term_grid(problem, objectives, X, LAM):
    def one(x, lam):
        ev = problem.evaluate(x, lam)
        return jnp.stack([t.value(ev) for t in objectives])

    return jax.vmap(one)(X, LAM)


def pareto_front(
    problem: Problem,
    objectives: Sequence[AbstractObjective] | None = None,
    *,
    n: int = 11,
    scales: Sequence[float] | None = None,
    starts: int = 4,
    seed: int = 0,
    steps: int = 1000,
    learning_rate: float = 0.05,
    penalty: float = 100.0,
    outer: int = 10,
    ctol: float = 1e-6,
) -> ParetoFront:
    """Trace a weighted-sum Pareto front, one vmapped call over the weights.

    The default pair is `Margin()` against `DescentSpeed()`. For weight
    w in [0, 1] the score w s_1/scale_1 + (1 - w) s_2/scale_2 is maximised
    (with `starts` starts per weight, all in the same vmapped call). A
    weighted sum finds only the convex part of a front; points on a
    non-convex stretch are skipped over.

    Arguments:
        objectives: two objectives (default margin and descent speed).
        n: number of weights.
        scales: typical magnitude of each objective (default: its range
            over a 41 x 41 grid of the box), so the weights mean something.
    """
    if objectives is None:
        objectives = (Margin(), DescentSpeed())
    objectives = tuple(objectives)
    if any(isinstance(t, PitchThreshold) for t in objectives):
        raise ValueError(
            "pareto_front does not support PitchThreshold (it runs one jitted vmapped "
            "optimisation over the weights); call optimize once per weight instead"
        )
    if len(objectives) != 2:
        raise ValueError(f"pareto_front needs exactly two objectives, got {len(objectives)}")
    if scales is None:
        xs = np.linspace(*problem.x_bounds, 41)
        ls = np.linspace(*problem.porosity_bounds, 41)
        X, LAM = np.meshgrid(xs, ls, indexing="ij")
        vals = np.asarray(
            _term_grid(problem, objectives, jnp.asarray(X.ravel()), jnp.asarray(LAM.ravel()))
        )
        scales = []
        for v in vals.T:
            v = v[np.isfinite(v)]
            span = float(v.max() - v.min()) if v.size else 1.0
            scales.append(span if span > 0 else 1.0)
    scales = np.asarray(scales, dtype=float)
    w = np.linspace(0.0, 1.0, n)
    W = np.stack([w, 1.0 - w], axis=-1) / scales
    optimizer = _default_optimizer(int(steps), float(learning_rate))
    u0 = _starts_unit(problem, starts, seed)

    @eqx.filter_jit
    def run(W):
        def for_weight(wk):
            obj = Weighted(objectives, wk)
            u, score, g, viol, pgn, *_ = _solve_starts(
                problem, obj, u0, optimizer, int(steps), int(outer), float(penalty)
            )
            ok = jnp.isfinite(score) & (viol <= ctol)
            b = jnp.argmax(jnp.where(ok, score, -jnp.inf))
            x, lam = problem.from_unit(u[b])
            ev = problem.evaluate(x, lam)
            vals = jnp.stack([t.value(ev) for t in objectives])
            return vals, ev.L, ev.porosity, ev.V0, ok[b]

        return jax.vmap(for_weight)(W)

    vals, L, lam, V0, ok = (np.asarray(a) for a in run(jnp.asarray(W)))
    return ParetoFront(
        names=tuple(t.name for t in objectives),
        weights=np.stack([w, 1.0 - w], axis=-1),
        values=vals,
        L=L,
        porosity=lam,
        V0=V0,
        feasible=ok,
    )


# ---------------------------------------------------------------------------
# Contour plot
# ---------------------------------------------------------------------------


def plot_contour(
    problem: Problem,
    objective: Any = "margin",
    result: DesignResult | None = None,
    *,
    grid: GridResult | None = None,
    n: int = 121,
    ax=None,
    levels: int = 20,
    all_paths: bool = True,
):
    """Contour plot of the objective over (L, porosity).

    Shows filled contours of the score, the infeasible region hatched, each
    V0 constraint boundary as a labelled line, the optimiser paths of every
    start (thin) and of the best start (thick), the optimum (star) and the
    best grid point (cross).

    Arguments:
        problem, objective: as for `optimize`.
        result: a `DesignResult` whose paths to draw (optional).
        grid: a precomputed `GridResult` (otherwise `grid_search(..., n)`).
        ax: matplotlib axes (default: a new figure).

    The legend sits under the axes (the filled contours leave no free place
    inside, and the colour bar takes the right); save the figure with
    `parajax._figures.save_figure` (or ``bbox_inches="tight"``) to keep it.

    Returns:
        the matplotlib Axes.
    """
    import matplotlib.pyplot as plt

    from ._figures import LABELS, place_legend

    objective = objective_from_spec(objective)
    if grid is None:
        grid = grid_search(problem, objective, n)
    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(6.4, 4.6))
    xs = grid.L
    X, LAM = np.meshgrid(xs, grid.porosity, indexing="ij")
    Z = np.ma.masked_invalid(grid.objective)
    cs = ax.contourf(X, LAM, Z, levels=levels, cmap="viridis")
    ax.figure.colorbar(cs, ax=ax, label=_objective_label(objective))
    if not grid.feasible_mask.all():
        ax.contourf(
            X,
            LAM,
            (~grid.feasible_mask).astype(float),
            levels=[0.5, 1.5],
            colors="none",
            hatches=["///"],
        )
    for name, gj in zip(grid.constraint_names, grid.constraints):
        if np.nanmin(gj) < 0 < np.nanmax(gj):
            c = ax.contour(X, LAM, gj, levels=[0.0], colors="red", linewidths=1.5)
            ax.clabel(c, fmt={0.0: problem.constraint_text(name)}, fontsize=8)
    if result is not None:
        h = result.history
        if all_paths:
            for k in range(result.starts["path_L"].shape[0]):
                if k != result.best:
                    ax.plot(
                        result.starts["path_L"][k],
                        result.starts["path_porosity"][k],
                        color="white",
                        lw=0.7,
                        alpha=0.6,
                    )
        ax.plot(h["L"], h["porosity"], color="white", lw=2.0, label="optimiser path")
        ax.plot(h["L"][0], h["porosity"][0], "o", color="white", ms=6)
        if all_paths:
            ax.plot(
                result.starts["L0"],
                result.starts["porosity0"],
                "o",
                color="white",
                ms=3,
                alpha=0.7,
                label="starts",
            )
            ax.plot(
                result.starts["L"],
                result.starts["porosity"],
                ".",
                color="orange",
                ms=5,
                label="start end points",
            )
        if result.feasible:
            ax.plot(
                result.L,
                result.porosity,
                "*",
                color="gold",
                mec="k",
                ms=16,
                label=f"optimum ({result.objective:.4g})",
            )
    if grid.feasible:
        ax.plot(
            grid.best_L,
            grid.best_porosity,
            "x",
            color="red",
            ms=10,
            mew=2,
            label=f"grid best ({grid.best_objective:.4g})",
        )
    ax.grid(False)
    ax.set_xlabel(LABELS["L"])
    ax.set_ylabel(LABELS["porosity"])
    ax.set_xlim(xs.min(), xs.max())
    ax.set_ylim(grid.porosity.min(), grid.porosity.max())
    title = f"Design objective over line length and porosity: {_objective_label(objective)}"
    if not grid.feasible_mask.all():
        title += "\nhatched: infeasible; red lines: constraint boundaries"
    ax.set_title(title, fontsize=9)
    if own:
        ax.figure.tight_layout()
    # the paths and starts are drawn white (to show on the colour map): a dark
    # legend frame keeps their keys visible
    place_legend(ax, outside="below", fontsize=8, facecolor="0.4", labelcolor="white")
    return ax


def _objective_label(objective) -> str:
    if isinstance(objective, Weighted):
        if len(objective.terms) == 1 and float(objective.weights[0]) == 1.0:
            t = objective.terms[0]
            return ("-" if t.sense == "min" else "") + t.name + (f" ({t.unit})" if t.unit else "")
        return "score = " + objective.describe()
    return objective.name
