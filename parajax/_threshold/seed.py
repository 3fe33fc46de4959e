"""The minimal seed: the smallest disturbance over several components that
ends in a given motion, by gradient descent on the threshold over the
direction (docs/sweeps.md, "Minimal seed")."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .checks import (
    COMPONENTS,
    SOLVE_DEFAULTS,
    check_components,
    check_mode,
    search_opts,
    with_system,
)
from .functional import default_solvers, flat_system
from .gradient import implicit_gradient
from .search import find_threshold


@dataclasses.dataclass
class MinimalSeedResult:
    """Result of `minimal_seed` (single system).

    norm_deg: the seed's magnitude (Euclidean norm of the components, angles
        in degrees for angle-only components).
    seed: component -> value (angles in degrees, rates dimensionless).
    final_motion: the final motion just past the seed (norm * (1 + 1e-3)).
    solves: trajectory integrations used (all directions of the batched
        start counted).
    history: (direction angle, norm_deg) of each optimiser iterate.
    gradients: d norm_deg / d direction angles (degrees per radian) at each
        iterate where a step was taken.
    verified: the threshold along the seed's direction verified
        (`ThresholdResult.verified`: settled on both sides at t1), and the
        motion just past the seed is the target.
    reason: why it is not verified ("" where it is).
    t1: the horizon the seed holds at.
    """

    norm_deg: float
    seed: dict
    mode: str
    components: list
    final_motion: str
    solves: int
    history: list
    start_norm_deg: float
    gradients: list = dataclasses.field(default_factory=list)
    verified: bool = False
    reason: str = ""
    t1: float = math.nan

    def to_dict(self):
        out = {
            "norm_deg": self.norm_deg,
            "verified": self.verified,
            "reason": self.reason,
            "t1": self.t1,
            "mode": self.mode,
            "components": self.components,
            "final_motion": self.final_motion,
            "solves": self.solves,
            "start_norm_deg": self.start_norm_deg,
            "history": self.history,
        }
        for c, v in self.seed.items():
            out[f"{c}_deg" if c in ("pitch", "lateral") else c] = v
        return out


def sphere_direction(theta, idx) -> tuple[np.ndarray, np.ndarray]:
    """Hyperspherical coordinates: k-1 angles -> (d, D): the unit 4-vector d
    over COMPONENTS, non-zero at the k indices `idx`, and its Jacobian
    D = dd/dtheta (4, k-1), in closed form."""
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    k = theta.size + 1

    def factor(m, j, deriv):
        # v_m = prod_j f_mj(theta_j): sin before m, cos at m, 1 after
        x = theta[j]
        if j < m:
            return math.cos(x) if deriv else math.sin(x)
        if j == m:
            return -math.sin(x) if deriv else math.cos(x)
        return 0.0 if deriv else 1.0

    v = np.array([math.prod(factor(m, j, False) for j in range(k - 1)) for m in range(k)])
    jac = np.array(
        [
            [math.prod(factor(m, j, j == i) for j in range(k - 1)) for i in range(k - 1)]
            for m in range(k)
        ]
    )
    d = np.zeros(4)
    d[idx] = v
    D = np.zeros((4, k - 1))
    D[idx] = jac
    return d, D


def threshold_gradient(solvers, system, s_deg, theta, idx, horizon, mode_code, opts):
    """ds/dtheta (degrees per radian) of the threshold s_deg along the
    direction of angles theta, by the implicit function theorem on F_T at
    the horizon where that threshold verified and with the search's own
    late window (``opts``: `search_opts`). NaN where s_deg is not finite."""
    d, D = sphere_direction(theta, idx)
    ig = implicit_gradient(
        solvers,
        flat_system(system, 1),
        np.array([math.radians(s_deg)]),
        d[None],
        np.array([float(horizon)]),
        np.array([math.isfinite(s_deg)]),
        mode_code,
        opts,
        D=D[None],
        wrt_system=False,
    )
    return np.degrees(ig.direction[0])


def minimal_seed(
    system,
    mode: str = "coning",
    components=("pitch", "lateral"),
    *,
    n_directions: int = 16,
    steps: int = 12,
    learning_rate: float = 0.08,
    t1: float | None = None,
    max_deg: float = 60.0,
    horizon: float | None = None,
    xtol_deg: float = 0.01,
    **kw,
):
    """The smallest-norm disturbance over `components` that ends in `mode`.

    Norm: the Euclidean norm of the disturbance vector over the chosen
    components, angles in degrees (for angle-only components this is the
    norm of the angles in degrees; p and q enter as their dimensionless
    values times 180/pi, the same scaling as `find_threshold`).

    Method: directions in the component space are parametrised by angles
    on the unit sphere (one angle for two components). (1) A coarse start:
    the threshold magnitude s(d) along ``n_directions`` directions, all
    found in one batched `find_threshold` call (directions are a batch axis).
    (2) Gradient descent (optax Adam) on the direction angles, minimising
    s(d). The gradient comes from the implicit function theorem on the
    smooth functional of `find_threshold`: F_T(s, d) = m at the threshold, so
    ds/dd = -(dF/dd)/(dF/ds), both from forward-mode derivatives of one
    solve (`implicit_gradient`, the step the threshold's gradient with
    respect to the System shares), taken at the horizon T where that
    threshold verified and with the same late window (``n_late``). After
    each step the threshold along the new direction is re-solved (scanned
    up to 1.5 times the previous magnitude). The best iterate is returned.

    Arguments:
        system: an unbatched System.
        mode: "pitch" or "coning".
        components: 2+ distinct names from ("pitch", "lateral", "p", "q").
        n_directions: directions of the coarse start.
        steps, learning_rate: Adam iterations and step size (radians).
        t1, max_deg, horizon, xtol_deg, **kw: options of `find_threshold`,
            used by every threshold and gradient solved here (t1: default
            `default_horizon(system)`).

    Returns:
        a `MinimalSeedResult`.
    """
    import jax.numpy as jnp
    import optax

    from .._classify import Motion
    from .._horizon import default_horizon

    if t1 is None:
        t1 = default_horizon(system)[0]
    if horizon is None:
        horizon = float(t1) / 3.0  # as find_threshold
    mode_code = check_mode(mode)
    comps = list(components)
    idx = check_components(components)
    k = len(comps)
    solvers = kw.pop("solvers", None)
    solvers = default_solvers() if solvers is None else solvers
    # the options of every threshold solved here, and of its gradient
    solve_kw = {**SOLVE_DEFAULTS, **{n: v for n, v in kw.items() if n in SOLVE_DEFAULTS}}
    sopts = with_system(search_opts(t1, max_deg, horizon, xtol_deg, **solve_kw), system)
    opts = dict(t1=t1, max_deg=max_deg, horizon=horizon, xtol_deg=xtol_deg, **kw)
    solves = 0
    # (1) coarse start over directions, one batched call per direction set
    thetas = np.linspace(-math.pi, math.pi, n_directions, endpoint=False)
    if k > 2:
        rng = np.random.default_rng(0)
        thetas = rng.uniform(-math.pi, math.pi, size=(n_directions, k - 1))
    # (norm, theta, horizon of F_T where it verified, verified, reason)
    best = (np.inf, None, None, False, "")
    batch = np.stack([sphere_direction(th, idx)[0] for th in thetas])
    res = find_threshold(system, batch, mode, solvers=solvers, **opts)
    solves = int(np.sum(res.solves))
    reasons = np.broadcast_to(np.asarray(res.reason, dtype=object), thetas.shape[:1])
    for th, thr, hor, ver, why in zip(
        thetas, np.asarray(res.threshold_deg), np.asarray(res.horizon), res.verified, reasons
    ):
        if np.isfinite(thr) and float(thr) < best[0]:
            best = (float(thr), np.atleast_1d(th).astype(float), float(hor), bool(ver), str(why))
    if best[1] is None:
        raise ValueError(f"no {mode} transition found up to {max_deg} deg in any direction")
    start_norm = best[0]
    s_deg, theta, hor = best[:3]
    theta = theta.copy()
    opt = optax.adam(learning_rate)
    state = opt.init(jnp.asarray(theta))
    history = [(theta.tolist(), s_deg)]
    gradients = []
    for _ in range(int(steps)):
        # (2) implicit gradient ds/dtheta at the current threshold (one solve)
        g = threshold_gradient(solvers, system, s_deg, theta, idx, hor, mode_code, sopts)
        solves += 1
        gradients.append(g.tolist())
        if not np.all(np.isfinite(g)):
            break
        upd, state = opt.update(jnp.asarray(g), state)
        theta = theta + np.asarray(upd)
        r = find_threshold(
            system,
            sphere_direction(theta, idx)[0],
            mode,
            solvers=solvers,
            **{**opts, "max_deg": min(max_deg, s_deg * 1.5)},
        )
        solves += int(r.solves)
        if not np.isfinite(r.threshold_deg):
            break
        s_deg, hor = float(r.threshold_deg), float(r.horizon)
        history.append((theta.tolist(), s_deg))
        if s_deg < best[0]:
            best = (s_deg, theta.copy(), hor, bool(r.verified), str(r.reason))
    s_deg, theta, _, verified, reason = best
    d = sphere_direction(theta, idx)[0]
    seed = {c: float(s_deg * d[COMPONENTS.index(c)]) for c in comps}
    mot = int(
        np.asarray(
            solvers.classify(
                flat_system(system, 1),
                np.array([math.radians(s_deg) * (1 + 1e-3)]),
                d[None],
                sopts["t1"],
                sopts["n_classify"],
                sopts["rtol"],
                sopts["atol"],
                sopts["max_steps"],
                sopts["max_t1"],
            )
        )[0]
    )
    solves += 1
    if verified and mot != mode_code:
        verified = False
        reason = f"the motion just past the seed is {Motion(mot).name}, not {mode}"
    return MinimalSeedResult(
        norm_deg=float(s_deg),
        seed=seed,
        mode=mode,
        components=comps,
        final_motion=Motion(mot).name,
        solves=int(solves),
        history=[(list(map(float, t)), float(v)) for t, v in history],
        start_norm_deg=float(start_norm),
        gradients=gradients,
        verified=verified,
        reason=reason,
        t1=float(t1),
    )
