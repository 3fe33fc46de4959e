"""Transition thresholds: the smallest disturbance that ends in a pitching
oscillation or in coning, and the minimal seed over several components.

Disturbance space. A disturbance is ``s * d`` where ``d`` is a unit vector
over the components (pitch, lateral, p, q) of `disturb` (angles in radians,
rates dimensionless) and ``s >= 0`` its magnitude. For angle-only directions
``s`` in degrees is the Euclidean norm of the angles in degrees; that is
the number reported as ``threshold_deg`` / ``norm_deg``. (With rate
components, ``s`` mixes radians and dimensionless rates: it is the Euclidean
norm of (pitch, lateral [rad], p, q), still reported converted by 180/pi.)

The method (`find_threshold`):

1. *Bracket* by brute force: one batch of ``n_scan`` magnitudes along ``d``
   is integrated to ``t1`` (default 600) and classified (on the fast
   ensemble path, `simulate_ensemble`, like every classification solve of
   the search: they need no derivatives); the
   first magnitude whose final motion is the target, and the one before it,
   bracket the threshold.
2. *Smooth functional.* The final class is a step function of ``s``. The
   functional used instead is

       F_T(s) = log( mean over t* in [3T/4, T] of E(y(t*; s)) ),

   with E = q^2 (pitch mode: the squared pitch rate, which decays to 0 in a
   glide and stays O(0.01) in a pitching oscillation) or E = 1 - cos(beta)
   (coning mode: beta of Eq. 33, which stays a small constant after a
   lateral disturbance of the neutrally stable glide, Eq. 30, and is
   1 - cos 38.7 deg in the basic system's coning). At a finite horizon
   ``T`` the flow is smooth in the initial condition, so F_T is smooth: it
   rises through a transition whose width shrinks like exp(-lambda T)
   around the basin boundary (lambda: the escape rate of the saddle motion
   on the boundary). Its level ``m = (F_T(a) + F_T(b))/2`` between the
   bracket ends is crossed inside that transition.
3. *Root finding with gradients*: a safeguarded Newton iteration (Newton
   steps from the exact derivative dF_T/ds, computed by forward-mode
   autodiff through the diffrax solve, ``ForwardMode`` adjoint; a bisection
   step whenever Newton would leave the sign bracket or fails to halve
   |F - m|), stopped when the bracket or the step is below ``xtol_deg``.
4. *Verification* at ``t1``: the final motions at s - delta and s + delta
   (delta = ``xtol_deg``) must be non-target and target. If not, the horizon
   is doubled (up to ``t1``) and step 3 resumes from the current point; if
   that still fails, the method finishes with bisection on the final class
   and says so (``method = "bisection-fallback"``).

`solves` counts every trajectory integration (scan, each functional +
tangent solve, verification).

Batches: ``system`` may carry batch axes (e.g. a range of C_Na). All
members then advance in lockstep: every scan, Newton step or verification
of the whole batch is one vmapped solve, and the per-member bookkeeping
(brackets, step choice) is vectorised.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "find_threshold",
    "minimal_seed",
    "ThresholdResult",
    "MinimalSeedResult",
    "parse_direction",
    "threshold_value_and_grad",
    "ThresholdGradient",
]

COMPONENTS = ("pitch", "lateral", "p", "q")
MODES = {"pitch": 1, "coning": 2}  # mode -> target Motion code


def parse_direction(direction) -> np.ndarray:
    """A unit 4-vector over (pitch, lateral, p, q) from a name ("pitch",
    "-pitch", "lateral", ...), a dict {"pitch": -1, "lateral": 0.2} or a
    sequence of 4 numbers."""
    if isinstance(direction, str):
        name = direction.strip()
        sign = -1.0 if name.startswith("-") else 1.0
        name = name.lstrip("+-")
        if name not in COMPONENTS:
            raise ValueError(
                f"direction {direction!r}: unknown component; use one of {', '.join(COMPONENTS)} "
                "(optionally signed, e.g. -pitch), a dict or 4 numbers"
            )
        v = np.zeros(4)
        v[COMPONENTS.index(name)] = sign
        return v
    if isinstance(direction, dict):
        bad = sorted(set(direction) - set(COMPONENTS))
        if bad:
            raise ValueError(f"direction: unknown component(s) {bad}; allowed {list(COMPONENTS)}")
        v = np.array([float(direction.get(c, 0.0)) for c in COMPONENTS])
    else:
        v = np.asarray(direction, dtype=float).reshape(-1)
        if v.shape != (4,):
            raise ValueError(f"direction must have 4 components {COMPONENTS}, got shape {v.shape}")
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"direction must be a finite non-zero vector, got {v}")
    return v / n


def _check_mode(mode):
    if mode not in MODES:
        raise ValueError(f"mode must be 'pitch' or 'coning', got {mode!r}")
    return MODES[mode]


# ---------------------------------------------------------------------------
# Solves (jitted, vmapped over a flat batch of (system, magnitude, direction))
# ---------------------------------------------------------------------------


def _y0(system, s, d):
    from ._state import disturb

    return disturb(system, s * d[0], s * d[1], p=s * d[2], q=s * d[3])


def _classify_batch(system, s, d, t1, n_late, rtol, atol, max_steps):
    """Final motion codes at t1 for a flat batch."""
    import jax
    import jax.numpy as jnp

    from ._classify import classify
    from ._simulate import simulate

    ts = jnp.linspace(0.75 * t1, t1, n_late)
    y0 = jax.vmap(_y0)(system, s, d)
    traj = simulate(system, y0, t1, ts=ts, rtol=rtol, atol=atol, max_steps=max_steps)
    return classify(traj, late_fraction=1.0).motion


_Y0_FLAT = None


def _classify_settled(system, s, d, t1, n_late, rtol, atol, max_steps, max_t1):
    """Final motion codes of a flat batch, each member's run extended (the
    horizon doubled, at most max_t1) while its motion is unsettled."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    from ._classify import simulate_until_settled

    global _Y0_FLAT
    if _Y0_FLAT is None:  # one jitted function, traced once per batch size
        _Y0_FLAT = eqx.filter_jit(jax.vmap(_y0))
    y0 = _Y0_FLAT(system, jnp.asarray(s), jnp.asarray(d))
    run = simulate_until_settled(
        system,
        y0,
        t1,
        max_t1=max_t1,
        late_fraction=0.25,  # the window [0.75 t1, t1] of the unextended path
        n_late=n_late,
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
        devices=1 if int(np.shape(s)[0]) <= 64 else None,
    )
    return run.summary.motion


def _functional_one(system, s, d, T, mode_code, n_late, rtol, atol, max_steps):
    """F_T(s) for one member (see module docs)."""
    import diffrax
    import jax.numpy as jnp

    from ._dynamics import vector_field

    ts = jnp.linspace(0.75 * T, T, n_late)
    y0 = _y0(system, s, d)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        diffrax.Tsit5(),
        0.0,
        T,
        0.01,
        y0,
        args=system,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        adjoint=diffrax.ForwardMode(),  # forward-mode tangents: d/ds is one JVP
        max_steps=max_steps,
        throw=False,
    )
    ys = sol.ys
    if mode_code == MODES["pitch"]:
        e = ys[:, 4] ** 2
    else:
        qn = ys[:, 5:9] / jnp.linalg.norm(ys[:, 5:9], axis=-1, keepdims=True)
        e = 2.0 * (qn[:, 1] ** 2 + qn[:, 2] ** 2)  # 1 - cos(beta)
    # +1e-300 keeps log finite for an exactly undisturbed member
    return jnp.log(jnp.mean(e) + 1e-300)


# The classification solves of the search (bracket scan, verification probes,
# bisection fallback) need no derivatives, so they run on `simulate_ensemble`
# (same Tsit5 steps as diffrax, save times hit exactly instead of
# interpolated); False restores the vmapped diffrax path. Measured in
# benchmarks/README.md ("Thresholds").
_FAST_CLASSIFY = True


def _make_solvers():
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    from ._classify import classify
    from ._ensemble import simulate_ensemble

    if not _FAST_CLASSIFY:

        @eqx.filter_jit
        def classify_jitted(system, s, d, t1, n_late, rtol, atol, max_steps):
            return _classify_batch(system, s, d, t1, n_late, rtol, atol, max_steps)

        def classify_flat(system, s, d, t1, n_late, rtol, atol, max_steps, max_t1=None):
            if max_t1 is not None and max_t1 > t1:
                return _classify_settled(system, s, d, t1, n_late, rtol, atol, max_steps, max_t1)
            return classify_jitted(system, s, d, t1, n_late, rtol, atol, max_steps)

        classify_flat = _padded(classify_flat)
    else:
        y0_flat = eqx.filter_jit(jax.vmap(_y0))
        classify_jit = jax.jit(classify, static_argnames=("late_fraction",))

        def classify_flat(system, s, d, t1, n_late, rtol, atol, max_steps, max_t1=None):
            """Final motion codes at t1 (extended up to max_t1 while unsettled):
            the non-differentiable solves of the search (scan, probes,
            bisection) on the fast ensemble path."""
            if max_t1 is not None and max_t1 > t1:
                return _classify_settled(system, s, d, t1, n_late, rtol, atol, max_steps, max_t1)
            n = int(np.shape(s)[0])
            ts = np.linspace(0.75 * t1, t1, n_late)
            y0 = y0_flat(system, jnp.asarray(s), jnp.asarray(d))
            # a small batch on one device: 64 lanes instead of 64 per device
            traj = simulate_ensemble(
                system,
                y0,
                t1,
                ts=ts,
                rtol=rtol,
                atol=atol,
                max_steps=max_steps,
                devices=1 if n <= 64 else None,
            )
            return classify_jit(traj, late_fraction=1.0).motion

        # padded batch sizes: the jitted initial states and `classify` then
        # compile once per power of two, not once per batch size
        classify_flat = _padded(classify_flat)

    @eqx.filter_jit
    def functional_jvp(system, s, d, dd, T, mode_code, n_late, rtol, atol, max_steps):
        """(F, dF/ds, dF/dd . dd) per member, from one forward-mode solve each."""

        def one(sys, s1, d1, dd1):
            f = lambda s_, d_: _functional_one(
                sys, s_, d_, T, mode_code, n_late, rtol, atol, max_steps
            )  # noqa: E731
            val, ds_ = jax.jvp(lambda x: f(x, d1), (s1,), (1.0,))
            if dd is None:
                return val, ds_, 0.0 * val
            _, dd_ = jax.jvp(lambda y: f(s1, y), (d1,), (dd1,))
            return val, ds_, dd_

        if dd is None:
            return jax.vmap(lambda a, b, c: one(a, b, c, None))(system, s, d)
        return jax.vmap(one)(system, s, d, dd)

    return classify_flat, _padded(functional_jvp)


def _padded(fn):
    """Call `fn` on batches padded to the next power of two (>= 2), repeating
    the last member, and cut the outputs back: the search calls its solves
    with many batch sizes (scan, probes, Newton steps, members still
    running), and padding keeps the number of distinct compilations small.
    Members never interact, so padding does not change any result."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    def pad(x, n, m):
        if not eqx.is_array(x) and not isinstance(x, np.ndarray):
            return x
        x = jnp.asarray(x)
        if x.ndim == 0 or x.shape[0] != n or m == n:
            return x
        return jnp.concatenate([x, jnp.repeat(x[-1:], m - n, axis=0)], axis=0)

    def wrapped(system, s, d, *rest):
        n = int(np.shape(s)[0])
        m = max(2, 1 << (n - 1).bit_length())
        system_p = jax.tree_util.tree_map(lambda x: pad(x, n, m), system)
        rest = tuple(pad(r, n, m) if isinstance(r, (np.ndarray, jax.Array)) else r for r in rest)
        out = fn(system_p, pad(s, n, m), pad(d, n, m), *rest)
        return jax.tree_util.tree_map(lambda y: y[:n], out)

    return wrapped


_SOLVERS = None


def _solvers():
    global _SOLVERS
    if _SOLVERS is None:
        _SOLVERS = _make_solvers()
    return _SOLVERS


def _flat_system(system, n):
    from ._batch import flatten_batch

    return flatten_batch(system, (n,))


def _broadcast_system(system, n):
    from ._batch import flatten_batch

    return flatten_batch(system, (n,))


def _repeat_system(sys_flat, k):
    """Each member repeated k times (member-major): (n,) -> (n*k,)."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    arrays, static = eqx.partition(sys_flat, eqx.is_array)
    rep = jax.tree_util.tree_map(lambda x: jnp.repeat(x, k, axis=0), arrays)
    return eqx.combine(rep, static)


# ---------------------------------------------------------------------------
# Threshold search
# ---------------------------------------------------------------------------


@dataclasses.dataclass
class ThresholdResult:
    """Result of `find_threshold` (arrays over the system's batch shape).

    threshold_deg: magnitude s (converted by 180/pi; see module docs);
        NaN where no transition was found up to max_deg.
    bracket_deg: (lo, hi) of the scan bracket; NaN where nothing was
        bracketed (no transition found).
    found: whether the scan found the target motion up to max_deg.
    max_deg: the largest magnitude scanned.
    solves: trajectory integrations used (per member).
    newton_steps, bisection_steps: accepted steps of each kind.
    verified: the final motions at threshold -+ xtol_deg are non-target /
        target at t1.
    method: "newton" or "bisection-fallback" per member.
    """

    threshold_deg: np.ndarray
    mode: str
    direction: dict
    bracket_deg: np.ndarray
    found: np.ndarray
    max_deg: float
    solves: np.ndarray
    newton_steps: np.ndarray
    bisection_steps: np.ndarray
    verified: np.ndarray
    method: np.ndarray
    horizon: np.ndarray

    @property
    def message(self):
        """One line per member saying what was found (a list for a batch)."""
        found = np.asarray(self.found)
        thr = np.asarray(self.threshold_deg)

        def line(f, t):
            if f:
                return f"{self.mode} threshold {t:.4g} deg"
            return f"no {self.mode} transition found up to {self.max_deg:g} deg"

        if found.ndim == 0:
            return line(bool(found), float(thr))
        return [line(bool(f), float(t)) for f, t in zip(found.reshape(-1), thr.reshape(-1))]

    def to_dict(self):
        """JSON-ready dict; a member with no transition has threshold_deg and
        bracket_deg None (nothing was bracketed)."""

        def clean(x):
            if isinstance(x, list):
                return [clean(v) for v in x]
            if isinstance(x, float) and not math.isfinite(x):
                return None
            return x

        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = clean(v.tolist()) if isinstance(v, np.ndarray) else v
        found = np.asarray(self.found)
        if found.ndim == 0 and not bool(found):
            out["bracket_deg"] = None
        elif found.ndim:
            br = np.asarray(self.bracket_deg).reshape(-1, 2)
            out["bracket_deg"] = [
                [float(a), float(b)] if f else None for f, (a, b) in zip(found.reshape(-1), br)
            ]
        out["message"] = self.message
        return out


def _scan(system_flat, n, d, mode_code, max_deg, n_scan, opts):
    classify_flat, _ = _solvers()
    grid = np.linspace(max_deg / n_scan, max_deg, n_scan) * (math.pi / 180.0)
    sys_rep = _repeat_system(system_flat, n_scan)
    s = np.tile(grid, n)
    dd = np.repeat(d, n_scan, axis=0)  # d: (n, 4) per member
    motion = np.asarray(
        classify_flat(
            sys_rep,
            s,
            dd,
            opts["t1"],
            opts["n_late"],
            opts["rtol"],
            opts["atol"],
            opts["max_steps"],
            opts["max_t1"],
        )
    ).reshape(n, n_scan)
    hit = motion == mode_code
    found = hit.any(axis=1)
    first = np.where(found, hit.argmax(axis=1), 0)
    hi = grid[first]
    lo = np.where(first > 0, grid[np.maximum(first - 1, 0)], 0.0)
    return lo, hi, found


def _refine(system_flat, d, mode_code, lo, hi, s0, T, xtol, max_iter, opts, active, counts):
    """Safeguarded Newton on f = F_T - m inside [lo, hi], vectorised over members."""
    import jax.numpy as jnp

    _, functional_jvp = _solvers()
    dd = d
    args = (
        jnp.asarray(T, dtype=float),
        mode_code,
        opts["n_late"],
        opts["rtol"],
        opts["atol"],
        opts["max_steps"],
    )
    # level m between the bracket ends (2 solves per member)
    fe = np.stack(
        [np.asarray(functional_jvp(system_flat, e, dd, None, *args)[0]) for e in (lo, hi)], 1
    )
    counts["solves"] += 2 * active
    m = 0.5 * (fe[:, 0] + fe[:, 1])
    sign = np.where(fe[:, 1] >= fe[:, 0], 1.0, -1.0)  # f(hi) > 0 after orientation
    separated = np.abs(fe[:, 1] - fe[:, 0]) > 1.0
    s = np.clip(s0, lo, hi)
    a, b = lo.copy(), hi.copy()
    dx_old = b - a
    running = active & separated
    for _ in range(max_iter):
        if not running.any():
            break
        f, df, _ = functional_jvp(system_flat, s, dd, None, *args)
        f = sign * (np.asarray(f) - m)
        df = sign * np.asarray(df)
        counts["solves"] += running
        a = np.where(running & (f < 0), s, a)
        b = np.where(running & (f >= 0), s, b)
        # rtsafe's test (Numerical Recipes): bisect when the Newton step
        # would leave [a, b] or would not shrink faster than bisection.
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            newton = s - f / df
            ok = (
                np.isfinite(newton)
                & (newton > a)
                & (newton < b)
                & (np.abs(2.0 * f) <= np.abs(dx_old * df))
            )
        new = np.where(ok, newton, 0.5 * (a + b))
        counts["newton"] += running & ok
        counts["bisection"] += running & ~ok
        step = np.abs(new - s)
        dx_old = np.where(running, step, dx_old)
        s = np.where(running, new, s)
        running &= ~((step < xtol) | (b - a < xtol))
    return s, separated


def _solve_in_bracket(sys_flat, d, mode_code, a, b, found, s, T, xtol, max_iter, opts, counts):
    """Steps 3-4 of `find_threshold` (refine, verify, fall back) for members
    with a class bracket [a, b] (radians; non-target at a, target at b),
    starting Newton from s at horizon T. Returns (s, verified, method,
    horizons, ends): ends (n, 2) are the bracket ends of the last refinement,
    whose mean F_T is the level m."""
    import jax.numpy as jnp

    n = len(found)
    rtol, atol = opts["rtol"], opts["atol"]
    verified = np.zeros(n, bool)
    method = np.array(["newton"] * n, dtype=object)
    t1 = opts["t1"]
    horizons = np.full(n, T)
    ends = np.stack([a, b], 1)  # bracket ends whose mean F_T is the level m
    classify_flat, _ = _solvers()
    todo = found.copy()
    dd2 = np.repeat(d, 2, axis=0)
    sys2 = _repeat_system(sys_flat, 2)
    while todo.any():
        s, separated = _refine(
            sys_flat, d, mode_code, a, b, s, T, xtol, max_iter, opts, todo, counts
        )
        horizons = np.where(todo, T, horizons)
        ends = np.where(todo[:, None], np.stack([a, b], 1), ends)
        probe = np.stack([np.maximum(s - xtol, a), np.minimum(s + xtol, b)], 1).reshape(-1)
        mot = np.asarray(
            classify_flat(
                sys2,
                jnp.asarray(probe),
                dd2,
                opts["t1"],
                opts["n_late"],
                rtol,
                atol,
                opts["max_steps"],
                opts["max_t1"],
            )
        ).reshape(n, 2)
        counts["solves"] += 2 * todo
        ok = (mot[:, 0] != mode_code) & (mot[:, 1] == mode_code)
        # a failed probe still narrows the class bracket
        a = np.where(todo & (mot[:, 0] != mode_code), probe.reshape(n, 2)[:, 0], a)
        b = np.where(todo & (mot[:, 1] == mode_code), probe.reshape(n, 2)[:, 1], b)
        verified |= todo & ok
        todo &= ~ok & separated
        if T >= t1:
            break
        T = min(2 * T, float(t1))
    # Fallback: bisection on the final class for members not verified.
    left = found & ~verified
    if left.any():
        method = np.where(left, "bisection-fallback", method)
        s = np.where(left, 0.5 * (a + b), s)
        while (left & (b - a > xtol)).any():
            # two interior points per round (one batched solve of 2n, the
            # same shape as the verification probes): the bracket shrinks 3x
            act = left & (b - a > xtol)
            p3 = np.stack([a + (b - a) / 3, a + 2 * (b - a) / 3], 1)
            mot = np.asarray(
                classify_flat(
                    sys2,
                    jnp.asarray(p3.reshape(-1)),
                    dd2,
                    opts["t1"],
                    opts["n_late"],
                    rtol,
                    atol,
                    opts["max_steps"],
                    opts["max_t1"],
                )
            ).reshape(n, 2)
            counts["solves"] += 2 * act
            hit = mot == mode_code
            na = np.where(hit[:, 0], a, np.where(hit[:, 1], p3[:, 0], p3[:, 1]))
            nb = np.where(hit[:, 0], p3[:, 0], np.where(hit[:, 1], p3[:, 1], b))
            a = np.where(act, na, a)
            b = np.where(act, nb, b)
        s = np.where(left, 0.5 * (a + b), s)
        verified |= left
    return s, verified, method, horizons, ends


def _search_opts(
    t1, max_deg, horizon, xtol_deg, n_scan, n_late, rtol, atol, max_steps, max_t1=None, **more
):
    """Validate the search arguments shared by the threshold functions and
    return the solve options (ValueError names the bad argument)."""
    checks = [("t1", t1), ("max_deg", max_deg), ("horizon", horizon), ("xtol_deg", xtol_deg)]
    for name, val in checks + list(more.items()):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be a positive number, got {val!r}")
    if max_t1 is not None and not (
        isinstance(max_t1, (int, float)) and math.isfinite(max_t1) and max_t1 >= t1
    ):
        raise ValueError(f"max_t1 must be a number >= t1 = {t1:g}, got {max_t1!r}")
    if max_deg > 180:
        raise ValueError(f"max_deg must be <= 180, got {max_deg}")
    if int(n_scan) < 2:
        raise ValueError(f"n_scan must be >= 2, got {n_scan}")
    return {
        "t1": float(t1),
        "n_late": int(n_late),
        "rtol": rtol,
        "atol": atol,
        "max_steps": int(max_steps),
        "max_t1": None if max_t1 is None else float(max_t1),
    }


def find_threshold(
    system,
    direction="pitch",
    mode: str = "pitch",
    *,
    t1: float = 600.0,
    max_deg: float = 60.0,
    n_scan: int = 20,
    horizon: float = 200.0,
    xtol_deg: float = 0.01,
    max_iter: int = 30,
    n_late: int = 61,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 200_000,
    max_t1: float | None = None,
) -> ThresholdResult:
    """Smallest disturbance magnitude along `direction` whose final motion is
    a pitching oscillation (``mode="pitch"``) or coning (``mode="coning"``).

    Arguments:
        system: a System (batch axes allowed: one threshold per member).
        direction: a component name ("pitch", "-pitch", "lateral", "q", ...),
            a dict of components or 4 numbers over (pitch, lateral, p, q); or
            a (k, 4) numpy array of k directions for an unbatched system (the
            directions then form the batch).
        mode: "pitch" or "coning".
        t1: horizon of the final-motion classification (t*).
        max_deg: largest magnitude scanned (degrees-equivalent).
        n_scan: magnitudes in the brute-force bracket scan.
        horizon: first horizon T of the smooth functional F_T (doubled on a
            failed verification, at most t1).
        xtol_deg: tolerance on the threshold.
        max_t1: settle option: a classification run whose motion is still
            `Motion.unsettled` at t1 is extended (horizon doubled) up to this
            t*, so a slowly decaying glide or a slowly building coning is
            classified by what it settles into (default None: classify at t1).

    Returns:
        a `ThresholdResult` (see the module docs for the method); where no
        transition is found up to max_deg, `found` is False, threshold_deg is
        NaN and there is no bracket (NaN).
    """

    mode_code = _check_mode(mode)
    multi = isinstance(direction, np.ndarray) and direction.ndim == 2
    if multi:
        if system.batch_shape:
            raise ValueError("a batch of directions needs a single (unbatched) system")
        dirs = np.stack([parse_direction(v) for v in direction])
        system = _broadcast_system(system, dirs.shape[0])
    else:
        d0 = parse_direction(direction)
    opts = _search_opts(
        t1, max_deg, horizon, xtol_deg, n_scan, n_late, rtol, atol, max_steps, max_t1
    )
    shape = tuple(system.batch_shape)
    n = int(np.prod(shape)) if shape else 1
    sys_flat = _flat_system(system, n)
    d = dirs if multi else np.tile(d0, (n, 1))
    xtol = math.radians(xtol_deg)
    counts = {"solves": np.zeros(n, int), "newton": np.zeros(n, int), "bisection": np.zeros(n, int)}

    lo, hi, found = _scan(sys_flat, n, d, mode_code, float(max_deg), int(n_scan), opts)
    counts["solves"] += int(n_scan)
    s, verified, method, horizons, _ = _solve_in_bracket(
        sys_flat,
        d,
        mode_code,
        lo.copy(),
        hi.copy(),
        found,
        0.5 * (lo + hi),
        float(min(horizon, t1)),
        xtol,
        max_iter,
        opts,
        counts,
    )
    thr = np.where(found, np.degrees(s), np.nan)
    r = lambda x: np.asarray(x).reshape(shape) if shape else np.asarray(x).reshape(())  # noqa: E731
    return ThresholdResult(
        threshold_deg=r(thr),
        mode=mode,
        direction=(
            [{c: float(v) for c, v in zip(COMPONENTS, row)} for row in dirs]
            if multi
            else {c: float(v) for c, v in zip(COMPONENTS, d0)}
        ),
        bracket_deg=np.where(found[:, None], np.degrees(np.stack([lo, hi], -1)), np.nan).reshape(
            shape + (2,)
        ),
        found=r(found),
        max_deg=float(max_deg),
        solves=r(counts["solves"]),
        newton_steps=r(counts["newton"]),
        bisection_steps=r(counts["bisection"]),
        verified=r(verified & found),
        method=r(np.where(found, method, "not-found")),
        horizon=r(horizons),
    )


# ---------------------------------------------------------------------------
# Gradient of the threshold with respect to the system (implicit function)
# ---------------------------------------------------------------------------


class ThresholdGradient(NamedTuple):
    """Result of `threshold_value_and_grad` (arrays over the system's batch
    shape).

    threshold_deg: the threshold s* (degrees-equivalent, as `find_threshold`);
        NaN where no transition was found up to max_deg.
    grad: a pytree with the structure of the System whose array leaves hold
        d threshold_deg / d leaf (degrees per unit of the leaf: k, i, r_c,
        r_ch, C_T0, aero.C_Na, ...); NaN where no threshold was found.
    solves: trajectory integrations used (per member; the gradient solve
        included).
    dF_ds: the slope dF_T/ds at s* (per radian) used in the denominator: a
        steep slope means the level sits inside the transition layer.
    horizon: the horizon T of F_T at which s* verified (and the gradient was
        taken).
    verified, method: as `ThresholdResult` ("newton" or
        "bisection-fallback"; "not-found").
    warm: whether the warm bracket around s0_deg was used (else a full scan).
    """

    threshold_deg: np.ndarray
    grad: Any
    solves: np.ndarray
    dF_ds: np.ndarray
    horizon: np.ndarray
    verified: np.ndarray
    method: np.ndarray
    warm: np.ndarray


def _make_grad_solver():
    import equinox as eqx
    import jax

    @eqx.filter_jit
    def functional_grad(system, s, d, T, mode_code, n_late, rtol, atol, max_steps):
        """(F, dF/ds, dF/dtheta) per member: one forward-mode solve carrying
        1 + (number of scalar parameters) tangents."""

        def one(sys, s1, d1, T1):
            arrays, static = eqx.partition(sys, eqx.is_inexact_array)

            def f(s_, arr):
                v = _functional_one(
                    eqx.combine(arr, static), s_, d1, T1, mode_code, n_late, rtol, atol, max_steps
                )
                return v, v

            (ds, dth), val = jax.jacfwd(f, argnums=(0, 1), has_aux=True)(s1, arrays)
            return val, ds, dth

        return jax.vmap(one)(system, s, d, T)

    return _padded(functional_grad)


_GRAD_SOLVER = None


def _grad_solver():
    global _GRAD_SOLVER
    if _GRAD_SOLVER is None:
        _GRAD_SOLVER = _make_grad_solver()
    return _GRAD_SOLVER


def _take(sys_flat, idx):
    """Members `idx` of a flat (n,) system batch."""
    import equinox as eqx
    import jax

    arrays, static = eqx.partition(sys_flat, eqx.is_array)
    return eqx.combine(jax.tree_util.tree_map(lambda x: x[idx], arrays), static)


def _warm_brackets(sys_flat, d, mode_code, s0, window, max_s, opts, counts, tries=3):
    """Class brackets around previous thresholds s0 (radians, per member).

    [s0 - w, s0 + w] is classified at t1 (one batched solve of 2n); an end
    on the wrong side moves the bracket that way by 4w (w then grows 4x), up
    to `tries` times. Returns (lo, hi, ok); members not bracketed have
    ok = False (they fall back to the full scan)."""
    import jax.numpy as jnp

    classify_flat, _ = _solvers()
    n = s0.shape[0]
    sys2 = _repeat_system(sys_flat, 2)
    dd2 = np.repeat(d, 2, axis=0)
    w = window.copy()
    lo = np.clip(s0 - w, 0.0, max_s)
    hi = np.clip(s0 + w, 0.0, max_s)
    pending = np.isfinite(s0)
    ok = np.zeros(n, bool)
    for _ in range(tries):
        if not pending.any():
            break
        probe = np.stack([lo, hi], 1).reshape(-1)
        mot = np.asarray(
            classify_flat(
                sys2,
                jnp.asarray(probe),
                dd2,
                opts["t1"],
                opts["n_late"],
                opts["rtol"],
                opts["atol"],
                opts["max_steps"],
                opts["max_t1"],
            )
        ).reshape(n, 2)
        counts["solves"] += 2 * pending
        lo_ok = mot[:, 0] != mode_code
        hi_ok = mot[:, 1] == mode_code
        good = pending & lo_ok & hi_ok & (hi > lo)
        ok |= good
        # lo already in the target class: the boundary lies below lo
        down = pending & ~lo_ok & hi_ok
        # hi still outside it: the boundary lies above hi
        up = pending & lo_ok & ~hi_ok
        pending &= ~good & (down | up)  # both ends wrong: give up (non-monotone)
        new_lo = np.where(down, np.maximum(lo - 4 * w, 0.0), np.where(up, hi, lo))
        new_hi = np.where(down, lo, np.where(up, np.minimum(hi + 4 * w, max_s), hi))
        pending &= new_hi > new_lo
        lo, hi = np.where(pending, new_lo, lo), np.where(pending, new_hi, hi)
        w = np.where(pending, 4 * w, w)
    return lo, hi, ok


def threshold_value_and_grad(
    system,
    direction="-pitch",
    mode: str = "pitch",
    *,
    s0_deg=None,
    window_deg: float = 0.5,
    t1: float = 600.0,
    max_deg: float = 60.0,
    n_scan: int = 20,
    horizon: float = 200.0,
    xtol_deg: float = 0.01,
    max_iter: int = 30,
    n_late: int = 61,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 200_000,
    max_t1: float | None = None,
) -> ThresholdGradient:
    """The threshold s* of `find_threshold` and its gradient with respect to
    every parameter of the System, by the implicit function theorem.

    At the threshold the smooth functional of `find_threshold` crosses its
    level, F_T(s*, theta) = m, so

        d s*/d theta = -(dF_T/d theta) / (dF_T/d s)    at (s*, theta),

    with both derivatives from one forward-mode solve of the trajectory
    functional at s* (diffrax ``ForwardMode``; 1 + P tangents for P scalar
    parameters), at the horizon T where s* verified. This neglects the
    dependence of the level m on theta: m lies inside the transition layer
    of F_T, whose width shrinks like exp(-lambda T) around the basin
    boundary, so every level inside it moves with the boundary. (Holding
    instead the bracket ends fixed and differentiating m = (F(a)+F(b))/2
    too was tried: it is the derivative of an artefact, since the ends are
    themselves earlier probes, and it disagreed with finite differences of
    the threshold, even in sign for C_Na.) See docs/design.md,
    "Pitch-oscillation threshold", for the accuracy and the limits.

    Warm start: with ``s0_deg`` (a previous threshold, per member; NaN =
    none) the class is checked at s0 -+ max(window_deg, 2% of s0) (one
    batched solve); if that does not bracket the transition the bracket
    moves and grows 4x (up to 3 tries), and only then falls back to the
    full scan of `find_threshold`. Newton then starts at s0 inside the small
    bracket and the result is verified at -+ xtol_deg as usual. A warm start
    follows the transition nearest to s0: if a new, lower transition opens
    up between two calls, it is not seen (the full scan would see it).

    Arguments as `find_threshold` (``system`` may carry batch axes);
    ``horizon`` is the first horizon of F_T (pass the previous result's
    ``horizon`` to skip horizons that did not verify before).

    Returns:
        `ThresholdGradient` (threshold_deg, grad, solves, ...).
    """
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    mode_code = _check_mode(mode)
    d0 = parse_direction(direction)
    opts = _search_opts(
        t1,
        max_deg,
        horizon,
        xtol_deg,
        n_scan,
        n_late,
        rtol,
        atol,
        max_steps,
        max_t1,
        window_deg=window_deg,
    )
    shape = tuple(system.batch_shape)
    n = int(np.prod(shape)) if shape else 1
    sys_flat = _flat_system(system, n)
    d = np.tile(d0, (n, 1))
    xtol = math.radians(xtol_deg)
    max_s = math.radians(max_deg)
    counts = {"solves": np.zeros(n, int), "newton": np.zeros(n, int), "bisection": np.zeros(n, int)}
    if s0_deg is None:
        s0 = np.full(n, np.nan)
    else:
        s0 = np.broadcast_to(np.asarray(s0_deg, dtype=float), shape).reshape(n)
        s0 = np.where((s0 > 0) & (s0 <= max_deg), np.radians(s0), np.nan)
    lo, hi, warm = np.zeros(n), np.zeros(n), np.zeros(n, bool)
    if np.isfinite(s0).any():
        win = np.maximum(math.radians(window_deg), 0.02 * np.nan_to_num(s0))
        lo, hi, warm = _warm_brackets(sys_flat, d, mode_code, s0, win, max_s, opts, counts)
    found = warm.copy()
    start = np.where(warm, np.clip(np.nan_to_num(s0), lo, hi), 0.5 * (lo + hi))
    cold = np.flatnonzero(~warm)
    if cold.size:
        sub = _take(sys_flat, jnp.asarray(cold))
        clo, chi, cfound = _scan(
            sub, cold.size, d[cold], mode_code, float(max_deg), int(n_scan), opts
        )
        counts["solves"][cold] += int(n_scan)
        lo[cold], hi[cold], found[cold] = clo, chi, cfound
        start[cold] = 0.5 * (clo + chi)
    s, verified, method, horizons, _ = _solve_in_bracket(
        sys_flat,
        d,
        mode_code,
        lo,
        hi,
        found,
        start,
        float(min(horizon, t1)),
        xtol,
        max_iter,
        opts,
        counts,
    )
    # Forward-mode derivatives of F_T at the threshold and its horizon (one
    # solve with 1 + P tangents; a dummy point for members without a
    # threshold, whose outputs are set to NaN). The level m is held fixed:
    # it is a convention inside the transition layer (module docs of
    # `threshold_value_and_grad`).
    grad_fn = _grad_solver()
    _, dfs, dth = grad_fn(
        sys_flat,
        jnp.asarray(np.where(found, s, max_s)),
        d,
        jnp.asarray(horizons, dtype=float),
        mode_code,
        opts["n_late"],
        rtol,
        atol,
        opts["max_steps"],
    )
    counts["solves"] += 1
    dfs = np.asarray(dfs)
    scale = np.where(found & (dfs != 0), -180.0 / math.pi / np.where(dfs != 0, dfs, 1.0), np.nan)

    def to_grad(x):
        x = np.asarray(x)
        g = x * scale.reshape((n,) + (1,) * (x.ndim - 1))
        return jnp.asarray(g.reshape(shape + x.shape[1:]))

    _, static = eqx.partition(sys_flat, eqx.is_inexact_array)
    grad = eqx.combine(jax.tree_util.tree_map(to_grad, dth), static)
    thr = np.where(found, np.degrees(s), np.nan)
    r = lambda x: np.asarray(x).reshape(shape) if shape else np.asarray(x).reshape(())  # noqa: E731
    return ThresholdGradient(
        threshold_deg=r(thr),
        grad=grad,
        solves=r(counts["solves"]),
        dF_ds=r(np.where(found, dfs, np.nan)),
        horizon=r(horizons),
        verified=r(verified & found),
        method=r(np.where(found, method, "not-found")),
        warm=r(warm),
    )


# ---------------------------------------------------------------------------
# Minimal seed
# ---------------------------------------------------------------------------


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
    """

    norm_deg: float
    seed: dict
    mode: str
    components: list
    final_motion: str
    solves: int
    history: list
    start_norm_deg: float

    def to_dict(self):
        out = {
            "norm_deg": self.norm_deg,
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


def minimal_seed(
    system,
    mode: str = "coning",
    components=("pitch", "lateral"),
    *,
    n_directions: int = 16,
    steps: int = 12,
    learning_rate: float = 0.08,
    t1: float = 600.0,
    max_deg: float = 60.0,
    horizon: float = 200.0,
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
    solve. After each step the threshold along the new direction is
    re-solved (warm bracket around the previous magnitude). The best iterate
    is returned.
    """
    import jax.numpy as jnp
    import optax

    mode_code = _check_mode(mode)
    comps = list(components)
    bad = [c for c in comps if c not in COMPONENTS]
    if bad or len(comps) < 2 or len(set(comps)) != len(comps):
        raise ValueError(
            f"components must be 2+ distinct names from {list(COMPONENTS)}, got {components!r}"
        )
    idx = [COMPONENTS.index(c) for c in comps]
    k = len(comps)

    def unit(theta):
        # hyperspherical coordinates: k-1 angles -> unit k-vector -> 4-vector
        theta = np.atleast_1d(theta)
        v = np.ones(k)
        for j in range(k - 1):
            v[j] *= np.cos(theta[j])
            v[j + 1 :] *= np.sin(theta[j])
        full = np.zeros(4)
        full[idx] = v
        return full

    def dunit(theta):
        eps = 1e-7
        theta = np.atleast_1d(theta).astype(float)
        cols = []
        for j in range(theta.size):
            tp = theta.copy()
            tp[j] += eps
            tm = theta.copy()
            tm[j] -= eps
            cols.append((unit(tp) - unit(tm)) / (2 * eps))
        return np.stack(cols, 1)  # (4, k-1), exact up to O(eps^2) (closed-form map)

    opts = dict(t1=t1, max_deg=max_deg, horizon=horizon, xtol_deg=xtol_deg, **kw)
    solves = 0
    # (1) coarse start over directions, one batched call per direction set
    thetas = np.linspace(-math.pi, math.pi, n_directions, endpoint=False)
    if k > 2:
        rng = np.random.default_rng(0)
        thetas = rng.uniform(-math.pi, math.pi, size=(n_directions, k - 1))
    best = (np.inf, None)
    batch = np.stack([unit(th) for th in thetas])
    res = find_threshold(system, batch, mode, **opts)
    solves += int(np.max(res.solves))  # per-direction solves run side by side in one batch
    solves_total = int(np.sum(res.solves))
    for th, thr in zip(thetas, np.asarray(res.threshold_deg)):
        if np.isfinite(thr) and float(thr) < best[0]:
            best = (float(thr), np.atleast_1d(th).astype(float))
    if best[1] is None:
        raise ValueError(f"no {mode} transition found up to {max_deg} deg in any direction")
    start_norm = best[0]
    theta = best[1].copy()
    s_deg = best[0]
    _, functional_jvp = _solvers()
    sys1 = _flat_system(system, 1)
    opt = optax.adam(learning_rate)
    state = opt.init(jnp.asarray(theta))
    history = [(theta.tolist(), s_deg)]
    T = float(min(horizon, t1))
    fargs = (
        jnp.asarray(T, dtype=float),
        mode_code,
        61,
        kw.get("rtol", 1e-8),
        kw.get("atol", 1e-10),
        kw.get("max_steps", 200_000),
    )
    for _ in range(int(steps)):
        d = unit(theta)
        s = math.radians(s_deg)
        # implicit gradient ds/dtheta = -(dF/dd . dd/dtheta) / (dF/ds)
        D = dunit(theta)
        g = np.zeros(theta.size)
        for j in range(theta.size):
            f, dfs, dfd = functional_jvp(sys1, np.array([s]), d[None], D[:, j][None], *fargs)
            solves += 2  # two tangent solves: d/ds and d/dd
            solves_total += 2
            g[j] = -float(dfd[0]) / float(dfs[0]) if float(dfs[0]) != 0 else 0.0
        if not np.all(np.isfinite(g)):
            break
        upd, state = opt.update(jnp.asarray(np.degrees(g)), state)
        theta = theta + np.asarray(upd)
        r = find_threshold(
            system, unit(theta), mode, **{**opts, "max_deg": min(max_deg, s_deg * 1.5)}
        )
        solves += int(r.solves)
        solves_total += int(r.solves)
        if not np.isfinite(r.threshold_deg):
            break
        s_deg = float(r.threshold_deg)
        history.append((theta.tolist(), s_deg))
        if s_deg < best[0]:
            best = (s_deg, theta.copy())
    s_deg, theta = best
    d = unit(theta)
    seed = {c: float(s_deg * d[COMPONENTS.index(c)]) for c in comps}
    classify_flat, _ = _solvers()
    mot = int(
        np.asarray(
            classify_flat(
                sys1,
                np.array([math.radians(s_deg) * (1 + 1e-3)]),
                d[None],
                float(t1),
                61,
                kw.get("rtol", 1e-8),
                kw.get("atol", 1e-10),
                kw.get("max_steps", 200_000),
                kw.get("max_t1"),
            )
        )[0]
    )
    solves += 1
    solves_total += 1
    from ._classify import Motion

    return MinimalSeedResult(
        norm_deg=float(s_deg),
        seed=seed,
        mode=mode,
        components=comps,
        final_motion=Motion(mot).name,
        solves=int(solves_total),
        history=[(list(map(float, t)), float(v)) for t, v in history],
        start_norm_deg=float(start_norm),
    )
