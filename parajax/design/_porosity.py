"""Aerodynamic coefficients of the canopy as a function of geometric porosity.

`FixedCoefficients` (the default) holds C_T0, alpha0, C_Na and C_Ta fixed;
`PorosityTable` interpolates a user table. See docs/design.md, "The
aerodynamic model against porosity".
"""

from __future__ import annotations

import abc
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._aero import AbstractAero, PolynomialAero, spline_eval, spline_second_derivs
from .._validate import check_range, is_concrete
from ._common import as_float


class AbstractPorosityModel(eqx.Module):
    """Aerodynamic coefficients as a function of geometric porosity.

    Subclasses implement `coefficients(porosity) -> (C_T0, aero)`, where
    `aero` is an `AbstractAero` for the canopy at that porosity, and
    `check_porosity_bounds`, which refuses design bounds the model does not
    cover.
    """

    @abc.abstractmethod
    def coefficients(self, porosity: Array) -> tuple[Array, AbstractAero]:
        """(C_T0, aero) at geometric porosity `porosity`."""

    @abc.abstractmethod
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
        self.C_T0 = as_float(C_T0)
        if aero is None:
            aero = PolynomialAero(math.radians(25.0), 0.552, -0.1)
        if not isinstance(aero, AbstractAero):
            raise ValueError(f"aero must be an aerodynamic model, got {type(aero).__name__}")
        self.aero = aero

    def coefficients(self, porosity):
        return self.C_T0, self.aero

    def check_porosity_bounds(self, lo, hi):
        # the same coefficients at every porosity: defined on any bounds
        return None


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
    for ten canopies); the example specs in `parajax/examples/` use an *illustrative*
    table that is labelled as such.
    """

    porosity: Float[Array, " n"]
    C_T0_table: Float[Array, " n"]
    alpha0_table: Float[Array, " n"]
    C_Na_table: Float[Array, " n"]
    C_Ta_table: Float[Array, " n"]
    # natural-spline second derivatives of the four columns, one row each
    second_derivs: Float[Array, "4 n"]

    def __init__(self, porosity, C_T0, alpha0, C_Na, C_Ta):
        cols = {
            "porosity": as_float(porosity),
            "C_T0": as_float(C_T0),
            "alpha0": as_float(alpha0),
            "C_Na": as_float(C_Na),
            "C_Ta": as_float(C_Ta),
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
        self.second_derivs = jnp.stack(
            [
                spline_second_derivs(self.porosity, c)
                for c in (self.C_T0_table, self.alpha0_table, self.C_Na_table, self.C_Ta_table)
            ]
        )

    def _interp(self, j: int, table: Array, lam: Array) -> Array:
        return spline_eval(self.porosity, table, self.second_derivs[j], lam)

    def columns(self, porosity: ArrayLike) -> dict[str, Array]:
        """Interpolated C_T0, alpha0, C_Na, C_Ta at `porosity`."""
        lam = as_float(porosity)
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
