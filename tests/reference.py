"""An independent NumPy/SciPy implementation of White & Wolf's equations.

Written directly from the paper, not from parajax: plain scalar Python
(`math`) for the right-hand side and `scipy.integrate.solve_ivp` for the
integration. Nothing from `parajax` is imported here, so a mistake in the
package's dynamics cannot be copied into its reference.

State (11 components, the paper's own variables):

    [u, v, w, p, q, theta, phi, psi, x1, y1, z1]

* Eqs. 5: the five dimensionless force and moment equations, with the
  normal force as printed, C_N Vc^2 (u_c, v_c) / (Vc^2 - w^2)^(1/2)
  (the root evaluated as |(u_c, v_c)|, which is the same quantity).
* Eq. 2: d(theta)/dt* = q cos(phi), d(phi)/dt* = p + q sin(phi) tan(theta).
* Eq. 3: d(psi)/dt* = q sin(phi) sec(theta) and the earth-axis position
  rates (dimensionless form identical, position in units of L).
* Eq. 8: alpha, the canopy angle of attack. The paper prints
  arctan(sqrt(u_c^2 + v_c^2) / w); we use atan2(sqrt(.), w), identical for
  w > 0 and also right when the canopy flies sideways/backwards (w <= 0).
* Eq. 9: Vc^2 = w^2 + u_c^2 + v_c^2.
* Eq. 32: the polynomial C_N(alpha), C_T(alpha).

The Euler form is singular at theta = +-90 deg (tan, sec) and the printed
normal-force form is singular at zero cross-flow (alpha = 0). Both are
limits of this reference, on purpose: it is the paper's formulation, and
the tests only use it where it is valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "RefSystem",
    "basic",
    "unstable",
    "rhs",
    "initial_state",
    "solve",
    "dcm",
    "alpha_of",
    "coning_angle",
    "late_measures",
    "RefGust",
    "rhs_inertial",
    "solve_inertial",
    "air_relative",
    "RefParachute",
    "troposphere_density",
    "rhs_descent_si",
    "solve_descent_si",
]


@dataclass(frozen=True)
class RefSystem:
    """Dimensionless groups of Eq. 6 and the Eq. 32 curve parameters (radians)."""

    k: float
    i: float
    r_c: float
    r_ch: float
    C_T0: float
    alpha0: float
    C_Na: float
    C_Ta: float

    def C_N(self, a: float) -> float:
        """Eq. 32: C_N = alpha0 C_Na (a/alpha0)(a/alpha0 - 1)."""
        x = a / self.alpha0
        return self.alpha0 * self.C_Na * x * (x - 1.0)

    def C_T(self, a: float) -> float:
        """Eq. 32: C_T = C_T0 + 1/2 C_Ta alpha0 (a^2/alpha0^2 - 1)."""
        return self.C_T0 + 0.5 * self.C_Ta * self.alpha0 * ((a / self.alpha0) ** 2 - 1.0)


def basic(C_Na: float = 0.552) -> RefSystem:
    """The basic system of Eq. 31 (C_T0 = 0.7, C_Ta = -0.1, alpha0 = 25 deg,
    k = i = 1, r_c = r_ch = 0.1)."""
    return RefSystem(1.0, 1.0, 0.1, 0.1, 0.7, math.radians(25.0), C_Na, -0.1)


def unstable() -> RefSystem:
    """The glide-unstable system of the paper: Eq. 31 with C_Na = 0.152."""
    return basic(0.152)


def alpha_of(s: RefSystem, u, v, w, p, q):
    """Eq. 8 (with atan2, see the module docstring). Works on arrays too."""
    uc = u - q / (1.0 + s.r_c)
    vc = v + p / (1.0 + s.r_c)
    return np.arctan2(np.sqrt(uc**2 + vc**2), w)


def rhs(t: float, y, s: RefSystem) -> list[float]:
    """d/dt* of [u, v, w, p, q, theta, phi, psi, x1, y1, z1]: Eqs. 5, 2 and 3."""
    u, v, w, p, q, th, ph, ps = y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7]
    rc1 = 1.0 + s.r_c
    uc = u - q / rc1
    vc = v + p / rc1
    Vc2 = w * w + uc * uc + vc * vc  # Eq. 9
    # (Vc^2 - w^2)^(1/2) of Eqs. 5, written as |(u_c, v_c)| (the same number)
    # to avoid the cancellation of Vc^2 - w^2 when the cross-flow is tiny.
    cross = math.hypot(uc, vc)
    a = math.atan2(cross, w)  # Eq. 8
    CN = s.C_N(a)
    CT = s.C_T(a)
    sth, cth = math.sin(th), math.cos(th)
    sph, cph = math.sin(ph), math.cos(ph)
    sps, cps = math.sin(ps), math.cos(ps)
    fk = CN * Vc2 / (2.0 * s.k * cross)
    fi = CN * Vc2 / (2.0 * s.i * rc1 * cross)
    g = s.C_T0 / (2.0 * s.k)
    m = s.C_T0 * s.r_ch / (2.0 * s.i * rc1)
    # Eqs. 5
    du = -fk * uc - g * sth - q * w
    dv = -fk * vc + g * cth * sph + p * w
    dw = -CT * Vc2 / (2.0 * s.k) + g * cth * cph - p * v + q * u
    dp = -fi * vc - m * cth * sph
    dq = fi * uc - m * sth
    # Eq. 2 and the first of Eq. 3
    dth = q * cph
    dph = p + q * sph * math.tan(th)
    dps = q * sph / cth
    # Eq. 3, earth-axis position
    dx = u * cth * cps + v * (sph * sth * cps - cph * sps) + w * (cph * sth * cps + sph * sps)
    dy = u * cth * sps + v * (sph * sth * sps + cph * cps) + w * (cph * sth * sps - sph * cps)
    dz = -u * sth + v * sph * cth + w * cph * cth
    return [du, dv, dw, dp, dq, dth, dph, dps, dx, dy, dz]


def dcm(theta, phi, psi) -> np.ndarray:
    """Body -> earth direction cosines, read off the coefficients of Eq. 3:
    (dx1, dy1, dz1) = R (U, V, W)."""
    sth, cth = math.sin(theta), math.cos(theta)
    sph, cph = math.sin(phi), math.cos(phi)
    sps, cps = math.sin(psi), math.cos(psi)
    return np.array(
        [
            [cth * cps, sph * sth * cps - cph * sps, cph * sth * cps + sph * sps],
            [cth * sps, sph * sth * sps + cph * cps, cph * sth * sps - sph * cps],
            [-sth, sph * cth, cph * cth],
        ]
    )


def initial_state(
    s: RefSystem, pitch=0.0, lateral=0.0, *, p=0.0, q=0.0, psi=0.0, v_earth=None
) -> np.ndarray:
    """A disturbed glide: theta = pitch, phi = lateral, psi given (radians),
    with the earth-axis velocity kept at the glide velocity of Eq. 10,
    (sin alpha0, 0, cos alpha0) (or `v_earth` if given), so the body
    velocity is R^T v_earth."""
    if v_earth is None:
        v_earth = np.array([math.sin(s.alpha0), 0.0, math.cos(s.alpha0)])
    R = dcm(pitch, lateral, psi)
    u, v, w = R.T @ np.asarray(v_earth, dtype=float)
    return np.array([u, v, w, p, q, pitch, lateral, psi, 0.0, 0.0, 0.0])


def solve(
    s: RefSystem,
    y0,
    t1: float,
    t_eval=None,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str = "DOP853",
    events=None,
):
    """Integrate with `solve_ivp`; returns its OdeResult (y has shape (11, n))."""
    return solve_ivp(
        rhs,
        (0.0, float(t1)),
        np.asarray(y0, dtype=float),
        method=method,
        t_eval=t_eval,
        args=(s,),
        rtol=rtol,
        atol=atol,
        events=events,
    )


def coning_angle(theta, phi):
    """beta of Eq. 33: cos(beta) = cos(theta) cos(phi)."""
    return np.arccos(np.clip(np.cos(theta) * np.cos(phi), -1.0, 1.0))


def late_measures(s: RefSystem, t, y, late_fraction: float = 0.25) -> dict[str, float]:
    """Measures of the motion over the last `late_fraction` of [t0, t_end]:
    pitch and lateral amplitudes ((max - min)/2 of theta, phi), the mean,
    min and max of the coning angle beta, and the alpha range (radians)."""
    t = np.asarray(t)
    sel = t >= t[-1] - late_fraction * (t[-1] - t[0])
    u, v, w, p, q, th, ph = (y[j][sel] for j in range(7))
    beta = coning_angle(th, ph)
    a = alpha_of(s, u, v, w, p, q)
    return {
        "pitch_amplitude": 0.5 * (th.max() - th.min()),
        "lateral_amplitude": 0.5 * (ph.max() - ph.min()),
        "coning_angle": float(beta.mean()),
        "beta_min": float(beta.min()),
        "beta_max": float(beta.max()),
        "alpha_min": float(a.min()),
        "alpha_max": float(a.max()),
        "theta_max": float(th.max()),
        "theta_min": float(th.min()),
    }


# ---------------------------------------------------------------------------
# Flight in moving air, in inertial variables.
#
# An independent route to the air-relative model of docs/wind.md: the state
# holds the system centroid's velocity relative to the EARTH (body axes), so
# the momentum equations are Eqs. 1 with only two changes, both written from
# the physics rather than from parajax:
#   * the aerodynamic force is that of the canopy's velocity relative to the
#     air at the canopy centroid, V + Omega x r_c - R^T W(x_c, t);
#   * the apparent mass m_ch, carried at the canopy centroid, is driven by
#     the acceleration of the air there, A = dW/dt + (W . grad) W: a force
#     m_ch A at the canopy, and its moment about the system centroid.
# The rate at which the relative wind changes (the Wdot of docs/wind.md)
# never appears: it is implicit in the inertial state. The gust's wind and
# its air acceleration are differentiated here by hand.
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RefGust:
    """A "1 - cosine" gust: W = d a/2 (1 - cos(2 pi s / length)) on
    0 <= s <= length, with s = t - start ("time") or z1 - start ("depth")."""

    amplitude: float
    length: float
    start: float
    direction: tuple[float, float, float]
    along: str

    def _d(self) -> np.ndarray:
        d = np.asarray(self.direction, dtype=float)
        return d / np.linalg.norm(d)

    def _s(self, x, t) -> float:
        return (t if self.along == "time" else x[2]) - self.start

    def wind(self, x, t) -> np.ndarray:
        s = self._s(x, t)
        if not 0.0 <= s <= self.length:
            return np.zeros(3)
        return self._d() * 0.5 * self.amplitude * (1.0 - math.cos(2.0 * math.pi * s / self.length))

    def accel(self, x, t) -> np.ndarray:
        """A = dW/dt + (W . grad) W, the air's own acceleration."""
        s = self._s(x, t)
        if not 0.0 <= s <= self.length:
            return np.zeros(3)
        dshape = math.pi * self.amplitude / self.length * math.sin(2.0 * math.pi * s / self.length)
        if self.along == "time":
            return self._d() * dshape  # dW/dt; W does not vary in space
        W = self.wind(x, t)
        return self._d() * dshape * W[2]  # W_z dW/dz1; steady in time


def rhs_inertial(t: float, y, s: RefSystem, gust: RefGust) -> list[float]:
    """d/dt* of [U, V, W (earth-relative, body axes), p, q, theta, phi, psi,
    x1, y1, z1] in the wind `gust` (see the block comment above)."""
    U, V, Wb, p, q, th, ph, ps = y[:8]
    rc1 = 1.0 + s.r_c
    lc = 1.0 / rc1  # L_c / L
    R = dcm(th, ph, ps)
    x_c = np.asarray(y[8:11]) + R @ np.array([0.0, 0.0, -lc])
    W_air = R.T @ gust.wind(x_c, t)
    A = R.T @ gust.accel(x_c, t)
    # canopy velocity relative to the air: V + (p, q, 0) x (0, 0, -L_c) - W
    uc = U - q * lc - W_air[0]
    vc = V + p * lc - W_air[1]
    wc = Wb - W_air[2]
    Vc2 = wc * wc + uc * uc + vc * vc
    cross = math.hypot(uc, vc)
    a = math.atan2(cross, wc)
    CN, CT = s.C_N(a), s.C_T(a)
    sth, cth = math.sin(th), math.cos(th)
    sph, cph = math.sin(ph), math.cos(ph)
    fk = CN * Vc2 / (2.0 * s.k * cross)
    fi = CN * Vc2 / (2.0 * s.i * rc1 * cross)
    g = s.C_T0 / (2.0 * s.k)
    m = s.C_T0 * s.r_ch / (2.0 * s.i * rc1)
    mch_m = s.r_ch / (1.0 + s.r_ch)  # m_ch / m
    mch_lc_i = s.k * mch_m * lc / s.i  # m_ch L_c / I in the groups of Eq. 6
    du = -fk * uc - g * sth - q * Wb + mch_m * A[0]
    dv = -fk * vc + g * cth * sph + p * Wb + mch_m * A[1]
    dw = -CT * Vc2 / (2.0 * s.k) + g * cth * cph - p * V + q * U + mch_m * A[2]
    # moment of m_ch A at r_c = (0, 0, -L_c): (L_c A_y, -L_c A_x)
    dp = -fi * vc - m * cth * sph + mch_lc_i * A[1]
    dq = fi * uc - m * sth - mch_lc_i * A[0]
    dth = q * cph
    dph = p + q * sph * math.tan(th)
    dps = q * sph / cth
    dx1, dy1, dz1 = R @ np.array([U, V, Wb])
    return [du, dv, dw, dp, dq, dth, dph, dps, dx1, dy1, dz1]


def solve_inertial(s: RefSystem, gust: RefGust, y0, t1: float, t_eval, **kw):
    """Integrate `rhs_inertial` with solve_ivp (DOP853, tight tolerances)."""
    kw = {"rtol": 1e-12, "atol": 1e-13, "method": "DOP853", **kw}
    return solve_ivp(
        rhs_inertial, (0.0, float(t1)), np.asarray(y0, float), t_eval=t_eval, args=(s, gust), **kw
    )


def air_relative(s: RefSystem, gust: RefGust, t: float, y) -> np.ndarray:
    """The velocity relative to the air at the canopy centroid, body axes:
    V - R^T W(x_c), parajax's velocity states in moving air."""
    R = dcm(y[5], y[6], y[7])
    x_c = np.asarray(y[8:11]) + R @ np.array([0.0, 0.0, -1.0 / (1.0 + s.r_c)])
    return np.asarray(y[:3]) - R.T @ gust.wind(x_c, t)


# ---------------------------------------------------------------------------
# A descent through the atmosphere, dimensional (SI), from Eqs. 1.
#
# The state is the paper's own dimensional variables, [U, V, W (m/s), P, Q
# (rad/s), theta, phi, psi, x1, y1, z1 (m)], and the right-hand side is
# Eqs. 1 as printed, with the masses, lengths and inertia of the system
# centroid recomputed at every instant from the air density at the current
# altitude (the apparent mass m_ch and inertia I_ch of Eqs. 25-26 scale with
# rho). The atmosphere is the troposphere of the 1976 U.S. Standard
# Atmosphere, written here from the standard's defining constants.
# ---------------------------------------------------------------------------

_R_STAR, _M0, _G0, _R0 = 8.31432, 0.0289644, 9.80665, 6_356_766.0


def troposphere_density(z: float) -> float:
    """Density (kg/m^3) of the 1976 standard's lowest layer (geometric
    altitude z in m, below 11 km): T = 288.15 K - 6.5 K/km H, hydrostatic."""
    H = _R0 * z / (_R0 + z)  # geopotential height
    if H > 11_000.0:
        raise ValueError("troposphere_density: only the lowest layer (H <= 11 km)")
    T = 288.15 - 0.0065 * H
    p = 101_325.0 * (T / 288.15) ** (_G0 * _M0 / (_R_STAR * 0.0065))
    return p * _M0 / (_R_STAR * T)


@dataclass(frozen=True)
class RefParachute:
    """A parachute system in SI: masses (kg), nominal diameter and line
    length (m), apparent-mass coefficients B_m, B_i (Eqs. 25-26), the
    weight coefficient C_T0 of the canopy and the Eq. 32 curves (radians)."""

    m_c: float
    m_p: float
    D0: float
    L: float
    B_m: float
    B_i: float
    C_T0: float
    alpha0: float
    C_Na: float
    C_Ta: float
    g: float = 9.80665

    @property
    def area(self) -> float:
        return math.pi * self.D0**2 / 4.0

    def masses(self, rho: float):
        """(m, I, L_c, L_p) at density rho: m = m_c + m_p + m_ch, the canopy
        (with m_ch) L_c above and the payload L_p below the system centroid."""
        m_ch = self.B_m * math.pi * rho * self.D0**3 / 6.0
        I_ch = self.B_i * math.pi * rho * self.D0**5 / 60.0
        m = self.m_c + self.m_p + m_ch
        L_c = self.L * self.m_p / m
        L_p = self.L * (self.m_c + m_ch) / m
        I = (self.m_c + m_ch) * L_c**2 + self.m_p * L_p**2 + I_ch
        return m, I, L_c, L_p

    def glide_speed(self, rho: float) -> float:
        """V0 of Eq. 6 at density rho."""
        return math.sqrt((self.m_c + self.m_p) * self.g / (0.5 * rho * self.C_T0 * self.area))


def rhs_descent_si(t: float, y, s: RefParachute, h0: float, density) -> list[float]:
    """d/dt of the dimensional state (see the block comment): Eqs. 1, 2, 3
    at the density `density(h)` of the altitude h = h0 - z1."""
    U, V, W, P, Q, th, ph, ps = y[:8]
    rho = density(h0 - y[10])
    m, I, L_c, L_p = s.masses(rho)
    # canopy-centroid velocity: V + (P, Q, 0) x (0, 0, -L_c)
    uc = U - Q * L_c
    vc = V + P * L_c
    Vc2 = W * W + uc * uc + vc * vc
    cross = math.hypot(uc, vc)
    a = math.atan2(cross, W)
    x = a / s.alpha0
    CN = s.alpha0 * s.C_Na * x * (x - 1.0)
    CT = s.C_T0 + 0.5 * s.C_Ta * s.alpha0 * (x * x - 1.0)
    qA = 0.5 * rho * Vc2 * s.area
    X = -qA * CN * uc / cross
    Y = -qA * CN * vc / cross
    Z = -qA * CT
    # aerodynamic moments of the force at the canopy centroid (0, 0, -L_c)
    M = L_c * Y
    N = -L_c * X
    sth, cth = math.sin(th), math.cos(th)
    sph, cph = math.sin(ph), math.cos(ph)
    Wt = (s.m_p + s.m_c) * s.g
    dU = (X - Wt * sth) / m - Q * W
    dV = (Y + Wt * cth * sph) / m + P * W
    dW = (Z + Wt * cth * cph) / m - P * V + Q * U
    dP = (M - s.m_p * s.g * L_p * cth * sph + s.m_c * s.g * L_c * cth * sph) / I
    dQ = (N + sth * (s.m_c * s.g * L_c - s.m_p * s.g * L_p)) / I
    dth = Q * cph
    dph = P + Q * sph * math.tan(th)
    dps = Q * sph / cth
    dx1, dy1, dz1 = dcm(th, ph, ps) @ np.array([U, V, W])
    return [dU, dV, dW, dP, dQ, dth, dph, dps, dx1, dy1, dz1]


def solve_descent_si(
    s: RefParachute,
    h0: float,
    pitch: float,
    t_max: float,
    *,
    to_altitude: float = 0.0,
    density=troposphere_density,
    t_eval=None,
    rtol: float = 1e-11,
    atol: float = 1e-11,
):
    """Release at altitude h0 (m) with the glide velocity at its density,
    the axis pitched by `pitch` (rad), and integrate until the altitude
    h0 - z1 reaches `to_altitude` (a terminal event, root-found by
    solve_ivp). Returns the OdeResult; `t_events[0]` is the time to ground."""
    V0 = s.glide_speed(density(h0))
    v_earth = V0 * np.array([math.sin(s.alpha0), 0.0, math.cos(s.alpha0)])
    u, v, w = dcm(pitch, 0.0, 0.0).T @ v_earth
    y0 = np.array([u, v, w, 0.0, 0.0, pitch, 0.0, 0.0, 0.0, 0.0, 0.0])

    def ground(t, y, *args):
        return (h0 - y[10]) - to_altitude

    ground.terminal = True
    ground.direction = -1.0
    return solve_ivp(
        rhs_descent_si,
        (0.0, float(t_max)),
        y0,
        method="DOP853",
        t_eval=t_eval,
        args=(s, h0, density),
        rtol=rtol,
        atol=atol,
        events=[ground],
    )
