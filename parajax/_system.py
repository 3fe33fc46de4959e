"""The parachute-payload system: the dimensionless groups of Eq. 6.

A `System` is an `equinox.Module`; every numeric field (including those of
its aero model) may carry leading batch axes, so ten thousand systems are one
`System` whose leaves have shape (10000,).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._aero import AbstractAero, AbstractGlidePointAero
from ._batch import AbstractBatched, core_ndims
from ._validate import check_range

__all__ = ["System", "apparent_mass"]


def _f(x: ArrayLike) -> Array:
    return jnp.asarray(x, dtype=float)


class System(AbstractBatched):
    """A parachute and rigidly attached payload (White & Wolf, Eq. 6).

    Fields (all dimensionless):
        k: system mass m / (rho A L), m = m_c + m_p + m_ch (> 0).
        i: system inertia I / (rho A L^3) about the system centroid (> 0).
        r_c: (m_c + m_ch)/m_p, canopy-to-payload mass ratio incl. apparent mass (>= 0).
        r_ch: m_ch/(m_c + m_p), apparent mass over real mass (>= 0).
        C_T0: weight coefficient (m_c + m_p) g / (1/2 rho V0^2 A) (> 0), which is
            also the tangent coefficient at the glide point.
        aero: the C_N(alpha), C_T(alpha) model (`PolynomialAero`, ...).

    The canopy centroid lies L/(1 + r_c) above the system centroid along
    the symmetry axis.
    """

    k: Float[Array, "..."]
    i: Float[Array, "..."]
    r_c: Float[Array, "..."]
    r_ch: Float[Array, "..."]
    C_T0: Float[Array, "..."]
    aero: AbstractAero

    def __init__(self, k, i, r_c, r_ch, C_T0, aero: AbstractAero):
        self.k = _f(k)
        self.i = _f(i)
        self.r_c = _f(r_c)
        self.r_ch = _f(r_ch)
        self.C_T0 = _f(C_T0)
        if not isinstance(aero, AbstractAero):
            raise ValueError(
                f"aero must be an aerodynamic model (PolynomialAero, ...), got {type(aero)}"
            )
        self.aero = aero

    def __check_init__(self):
        check_range("k", self.k, 0.0, math.inf, lo_open=True, hi_open=True)
        check_range("i", self.i, 0.0, math.inf, lo_open=True, hi_open=True)
        check_range("r_c", self.r_c, 0.0, math.inf, hi_open=True)
        check_range("r_ch", self.r_ch, 0.0, math.inf, hi_open=True)
        check_range("C_T0", self.C_T0, 0.0, math.inf, lo_open=True, hi_open=True)

    # -- convenience -----------------------------------------------------
    @property
    def alpha0(self) -> Array:
        return self.aero.alpha0

    def core_ndims(self):
        # Leaf order of a System: k, i, r_c, r_ch, C_T0, then the aero leaves.
        return [0, 0, 0, 0, 0, *jax.tree_util.tree_leaves(core_ndims(self.aero))]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Broadcast shape of all numeric leaves (their leading batch axes)."""
        from ._batch import tree_batch_shape

        return tree_batch_shape(self)

    def replace(self, **changes) -> System:
        """A copy with fields replaced. Aero fields (alpha0, C_Na, C_Ta) may be
        given directly for polynomial and linear models."""
        aero = self.aero
        for key in ("alpha0", "C_Na", "C_Ta"):
            if key in changes:
                if not isinstance(aero, AbstractGlidePointAero):
                    raise ValueError(f"{key} cannot be set on a {type(aero).__name__}")
                aero = type(aero)(
                    **{
                        "alpha0": changes.get("alpha0", aero.alpha0),
                        "C_Na": changes.get("C_Na", aero.C_Na),
                        "C_Ta": changes.get("C_Ta", aero.C_Ta),
                        "alpha_range": aero.alpha_range,
                    }
                )
                break
        fields = {f: changes.pop(f) for f in ("k", "i", "r_c", "r_ch", "C_T0") if f in changes}
        for key in ("alpha0", "C_Na", "C_Ta"):
            changes.pop(key, None)
        if changes:
            raise ValueError(
                f"unknown System field(s) {sorted(changes)}; allowed: k, i, r_c, r_ch, C_T0, "
                "alpha0, C_Na, C_Ta"
            )
        return System(
            fields.get("k", self.k),
            fields.get("i", self.i),
            fields.get("r_c", self.r_c),
            fields.get("r_ch", self.r_ch),
            fields.get("C_T0", self.C_T0),
            aero,
        )

    # -- alternative constructors ---------------------------------------
    @classmethod
    def from_practical(
        cls,
        froude: ArrayLike,
        slenderness: ArrayLike,
        mass_ratio: ArrayLike,
        C_T0: ArrayLike,
        B_m: ArrayLike,
        B_i: ArrayLike,
        aero: AbstractAero,
    ) -> System:
        """Build a System from the practical groups of the paper (Eq. 27).

        Arguments:
            froude: descent Froude number V0^2/(g L) (> 0).
            slenderness: D0/L, nominal diameter over line length (> 0).
            mass_ratio: m_c/m_p, canopy over payload mass (>= 0).
            C_T0: gliding force coefficient (> 0).
            B_m: apparent-mass coefficient 6 m_ch/(pi rho D0^3), Eq. 25 (>= 0).
            B_i: apparent-inertia coefficient 60 I_ch/(pi rho D0^5), Eq. 26 (>= 0).
            aero: aerodynamic model.

        The reference area is the nominal area A = pi D0^2/4. Eq. 27:
            k    = C_T0 Fr/2 + (2/3) B_m D0/L
            r_ch = 2 B_m (D0/L) / (3k - 2 B_m D0/L)
            r_c  = (m_c/m_p)(1 + r_ch) + r_ch
            i    = k r_c/(1 + r_c)^2 + B_i (D0/L)^3 / 15
        (derived and checked in docs/errata.md; the inertia of the real masses
        about their own centroids is neglected, as in the paper, so the only
        inertia beyond the point-mass dumbbell is the canopy's apparent inertia).
        Differentiable in every argument.
        """
        for name, val, lo, lo_open in (
            ("froude", froude, 0.0, True),
            ("slenderness", slenderness, 0.0, True),
            ("mass_ratio", mass_ratio, 0.0, False),
            ("C_T0", C_T0, 0.0, True),
            ("B_m", B_m, 0.0, False),
            ("B_i", B_i, 0.0, False),
        ):
            check_range(name, val, lo, math.inf, lo_open=lo_open, hi_open=True)
        froude, s, mr, C_T0 = _f(froude), _f(slenderness), _f(mass_ratio), _f(C_T0)
        B_m, B_i = _f(B_m), _f(B_i)
        h = 2.0 * B_m * s / 3.0
        k = 0.5 * C_T0 * froude + h
        r_ch = h / (k - h)
        r_c = mr * (1.0 + r_ch) + r_ch
        i = k * r_c / (1.0 + r_c) ** 2 + B_i * s**3 / 15.0
        return cls(k, i, r_c, r_ch, C_T0, aero)

    @classmethod
    def from_physical(
        cls,
        *,
        canopy_mass: ArrayLike,
        payload_mass: ArrayLike,
        diameter: ArrayLike,
        line_length: ArrayLike,
        density: ArrayLike = 1.225,
        g: ArrayLike = 9.80665,
        V0: ArrayLike | None = None,
        C_T0: ArrayLike | None = None,
        B_m: ArrayLike | None = None,
        B_i: ArrayLike | None = None,
        porosity: ArrayLike | None = None,
        aero: AbstractAero,
    ) -> System:
        """Build a System from physical quantities in SI units.

        Arguments:
            canopy_mass, payload_mass: m_c and m_p in kg (canopy > = 0, payload > 0).
            diameter: nominal canopy diameter D0 in m; the reference area is
                A = pi D0^2/4.
            line_length: L, distance between canopy and payload centroids, m.
            density: air density rho, kg/m^3 (> 0).
            g: gravitational acceleration, m/s^2 (> 0).
            V0 / C_T0: give exactly one; they are linked by
                C_T0 = (m_c + m_p) g / (1/2 rho V0^2 A).
            B_m, B_i: apparent-mass and apparent-inertia coefficients of
                Eqs. 25-26. If omitted they come from `apparent_mass(porosity)`
                (porosity defaults to 0, i.e. a solid canopy).
            aero: aerodynamic model.
        """
        check_range("canopy_mass", canopy_mass, 0.0, math.inf, hi_open=True, unit=" kg")
        check_range(
            "payload_mass", payload_mass, 0.0, math.inf, lo_open=True, hi_open=True, unit=" kg"
        )
        check_range("diameter", diameter, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m")
        check_range(
            "line_length", line_length, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m"
        )
        check_range("density", density, 0.0, math.inf, lo_open=True, hi_open=True, unit=" kg/m^3")
        check_range("g", g, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m/s^2")
        if (V0 is None) == (C_T0 is None):
            raise ValueError("from_physical: give exactly one of V0 (m/s) or C_T0")
        mc, mp, D0, L = _f(canopy_mass), _f(payload_mass), _f(diameter), _f(line_length)
        rho, g = _f(density), _f(g)
        A = jnp.pi * D0**2 / 4.0
        W = (mc + mp) * g
        if V0 is not None:
            check_range("V0", V0, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m/s")
            V0 = _f(V0)
            C_T0 = W / (0.5 * rho * V0**2 * A)
        else:
            check_range("C_T0", C_T0, 0.0, math.inf, lo_open=True, hi_open=True)
            C_T0 = _f(C_T0)
            V0 = jnp.sqrt(W / (0.5 * rho * C_T0 * A))
        if B_m is None or B_i is None:
            bm, bi = apparent_mass(0.0 if porosity is None else porosity)
            B_m = bm if B_m is None else B_m
            B_i = bi if B_i is None else B_i
        # Direct from Eq. 6 with m_ch = B_m pi rho D0^3 / 6 and
        # I_ch = B_i pi rho D0^5 / 60 (Eqs. 25-26); identical to Eq. 27.
        m_ch = _f(B_m) * jnp.pi * rho * D0**3 / 6.0
        I_ch = _f(B_i) * jnp.pi * rho * D0**5 / 60.0
        m = mc + mp + m_ch
        r_c = (mc + m_ch) / mp
        r_ch = m_ch / (mc + mp)
        # point masses: canopy+apparent mass at L/(1+r_c) above the centroid,
        # payload at L r_c/(1+r_c) below: I = m L^2 r_c/(1+r_c)^2 + I_ch.
        I = m * L**2 * r_c / (1.0 + r_c) ** 2 + I_ch
        k = m / (rho * A * L)
        i = I / (rho * A * L**3)
        return cls(k, i, r_c, r_ch, C_T0, aero)


# ---------------------------------------------------------------------------
# Apparent mass against porosity
# ---------------------------------------------------------------------------

# Anchors cited by the paper (Refs. 16-17): values at 0 % and 40 % geometric
# porosity. Between them we assume an exponential decay, log-linear in
# porosity: "dropping sharply" in the paper's words, positive for every
# porosity, and smooth (so gradients with respect to porosity exist).
_BM_0, _BM_40 = 0.7, 0.03
_BI_0, _BI_40 = 0.23, 0.04


def apparent_mass(porosity: ArrayLike) -> tuple[Array, Array]:
    """Apparent-mass coefficients (B_m, B_i) against geometric porosity.

    Arguments:
        porosity: geometric porosity as a fraction in [0, 1) (0.4 = 40 %).

    Returns:
        (B_m, B_i) of Eqs. 25-26.

    ASSUMPTION: the paper gives only the end points, B_m ~= 0.7 at 0 % falling
    to ~= 0.03 at 40 %, and B_i ~= 0.23 falling to ~= 0.04. We interpolate
    each log-linearly, B(lambda) = B(0) (B(0.4)/B(0))^(lambda/0.4), i.e. an
    exponential decay. It passes through both anchors, stays positive,
    reproduces the "sharp" initial drop in relative terms, and is smooth.
    Beyond 40 % it extrapolates the same decay; values there are not
    anchored by any data.
    """
    check_range("porosity", porosity, 0.0, 1.0, hi_open=True)
    lam = _f(porosity) / 0.4
    B_m = _BM_0 * (_BM_40 / _BM_0) ** lam
    B_i = _BI_0 * (_BI_40 / _BI_0) ** lam
    return B_m, B_i
