"""Will this canopy cone or pitch in the air it meets? The fractions of final
motions after a flight through Dryden turbulence, against its intensity, with
confidence intervals (docs/wind.md, "Turbulence study").

Each flight starts from the glide, crosses `t_turb` of turbulence, and then
meets air that stops fluctuating: the wind keeps its last value, a steady
uniform wind, which by Galilean invariance leaves the attitude dynamics those
of still air. The canopy then settles on its own, and `simulate_until_settled`
classifies the motion it ends in, with the still-air classes of `Motion`.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import time

import jax.numpy as jnp
import numpy as np

from .._classify import Motion, simulate_until_settled
from .._state import glide_state
from .._system import System
from .._validate import check_range
from .turbulence import (
    MIN_TURBULENCE_DT,
    T_AIR,
    DrydenTurbulence,
    check_turbulence_step,
    simulate_turbulence,
)

__all__ = [
    "TurbulenceStudy",
    "turbulence_study",
    "turbulent_end",
    "wilson_interval",
    "plot_turbulence_study",
    "TURBULENCE_PATHS",
]

#: how a flight crosses its turbulence: "fast" (the sampled air flown by the
#: ensemble lanes, `simulate_turbulence_fast`) or "sde" (`simulate_turbulence`)
TURBULENCE_PATHS = ("fast", "sde")


def turbulent_end(system, y0, t_turb, turb, *, wind=None, path="fast", dt=0.1, step=0.5):
    """The states (..., 12) at the end of `t_turb` t* in turbulence `turb`
    (over an optional mean `wind`): on the fast path (air sampled on a grid
    of `step`, the same statistics as the SDE's; docs/wind.md) or the SDE
    path (`noise="steps"` at the fixed step `dt`). A flight that tumbled or
    diverged comes back non-finite."""
    if path not in TURBULENCE_PATHS:
        raise ValueError(f"path must be one of {', '.join(TURBULENCE_PATHS)}, got {path!r}")
    if path == "sde":
        flight = simulate_turbulence(
            system, y0, t_turb, turb, wind=wind, ts=jnp.array([t_turb]), dt=dt, noise="steps"
        )
    else:
        from .turbulence_fast import simulate_turbulence_fast

        flight = simulate_turbulence_fast(
            system, y0, t_turb, turb, wind=wind, ts=np.array([t_turb]), step=step
        )
    return flight.trajectory.state[..., -1, :]


#: the classes a study counts, in the order of its tables
CLASSES = tuple(Motion)
_Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def wilson_interval(k, n, z: float = _Z95):
    """Wilson score interval of a binomial proportion k/n (95 % by default):
    unlike the normal approximation it stays inside [0, 1] and is not empty
    at k = 0 or k = n."""
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    p = np.where(n > 0, k / np.maximum(n, 1), np.nan)
    den = 1.0 + z**2 / n
    mid = (p + z**2 / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    # exact ends where the formula's rounding would leave 1e-17 of slack
    lo = np.where(k == 0, 0.0, np.clip(mid - half, 0.0, 1.0))
    hi = np.where(k == n, 1.0, np.clip(mid + half, 0.0, 1.0))
    return lo, hi


@dataclasses.dataclass(frozen=True)
class TurbulenceStudy:
    """Counts of the final motions per turbulence intensity.

    Fields:
        intensity: the RMS gust speeds sigma, in V0, shape (m,).
        counts: flights ending in each `Motion`, shape (m, len(Motion)) (columns in
            `Motion` order).
        n: flights per intensity, shape (m,).
        seconds: wall time of each intensity's flights, shape (m,).
        settings: the study's other parameters (scale, t_turb, dt, ...).
    """

    intensity: np.ndarray
    counts: np.ndarray
    n: np.ndarray
    seconds: np.ndarray
    settings: dict

    def fraction(self, motion: Motion) -> np.ndarray:
        return self.counts[:, int(motion)] / self.n

    def interval(self, motion: Motion):
        """The 95 % Wilson interval of `fraction(motion)`: (low, high)."""
        return wilson_interval(self.counts[:, int(motion)], self.n)

    def rows(self) -> list[dict]:
        out = []
        for j, sig in enumerate(self.intensity):
            row = {"intensity": float(sig), "n": int(self.n[j]), "seconds": float(self.seconds[j])}
            for m in CLASSES:
                lo, hi = self.interval(m)
                row[m.name] = int(self.counts[j, int(m)])
                row[f"{m.name}_fraction"] = float(self.fraction(m)[j])
                row[f"{m.name}_low"] = float(lo[j])
                row[f"{m.name}_high"] = float(hi[j])
            out.append(row)
        return out


def turbulence_study(
    system: System,
    intensities,
    n_flights: int,
    *,
    scale: float = 30.0,
    t_turb: float = 200.0,
    dt: float = 0.1,
    t_settle: float = 600.0,
    max_t1: float = 4800.0,
    seed: int = 0,
    csv_path: str | os.PathLike | None = None,
    progress: bool = False,
    path: str = "fast",
    step: float = 0.5,
) -> TurbulenceStudy:
    """Fly `n_flights` seeded flights through isotropic Dryden turbulence at
    each intensity and count the motions they end in.

    Arguments:
        system: one System (no batch axes).
        intensities: RMS gust speeds sigma, in V0 (each in [0, 1]).
        n_flights: flights per intensity (1 to 10^6).
        scale: scale length of the turbulence, in L, the same in all three
            components (`DrydenTurbulence.isotropic`).
        t_turb: time in turbulence, t*.
        dt: the SDE path's step (noise drawn per step, `noise="steps"`).
        path: "fast" (default): the air sampled exactly on a grid of `step`
            and flown by the ensemble lanes (`simulate_turbulence_fast`, the
            SDE's statistics, tests/test_turbulence_fast.py); "sde": the SDE
            path at `dt`. The two draw different air for a seed.
        step: the fast path's grid spacing, t*.
        t_settle, max_t1: first and largest horizon of the settling run in
            calm air (`simulate_until_settled`).
        seed: flight f uses the noise seed seed + f at every intensity
            (common random numbers: the same air, scaled, so the fractions of
            neighbouring intensities differ by the intensity alone).
        csv_path: if given, each intensity's row is appended there as soon as
            it is done, and intensities already in the file (with the same
            settings) are read back instead of flown again: an interrupted
            study resumes where it stopped.
        progress: show a progress bar (tqdm) over the intensities.

    Returns:
        a `TurbulenceStudy`.
    """
    intensities = np.atleast_1d(np.asarray(intensities, dtype=float))
    if intensities.ndim != 1 or intensities.size == 0 or intensities.size > 1000:
        raise ValueError("intensities must be a list of 1 to 1000 numbers")
    check_range("intensity", intensities, 0.0, 1.0)
    if isinstance(n_flights, bool) or n_flights != int(n_flights):
        raise ValueError(f"n_flights must be an integer, got {n_flights!r}")
    check_range("n_flights", n_flights, 1, 1e6)
    check_range("scale", scale, 0.0, 1e6, lo_open=True)
    check_range("t_turb", t_turb, 0.0, T_AIR, lo_open=True)
    check_range("dt", dt, MIN_TURBULENCE_DT, min(1.0, t_turb))
    check_turbulence_step(dt, t_turb, span_name="t_turb")
    if path not in TURBULENCE_PATHS:
        raise ValueError(f"path must be one of {', '.join(TURBULENCE_PATHS)}, got {path!r}")
    check_range("step", step, 0.01, min(10.0, t_turb))
    check_range("t_settle", t_settle, 0.0, 1e5, lo_open=True)
    check_range("max_t1", max_t1, t_settle, 1e6)
    if system.batch_shape != ():
        raise ValueError("turbulence_study takes one system, not a batch")
    n_flights = int(n_flights)
    settings = dict(
        scale=float(scale),
        t_turb=float(t_turb),
        dt=float(dt),
        t_settle=float(t_settle),
        max_t1=float(max_t1),
        n=n_flights,
        seed=int(seed),
        fast=1.0 if path == "fast" else 0.0,
        step=float(step),
    )
    done = _read_rows(csv_path, settings) if csv_path is not None else {}
    y0 = glide_state(system)
    counts = np.zeros((intensities.size, len(CLASSES)), dtype=np.int64)
    seconds = np.zeros(intensities.size)
    steps = range(intensities.size)
    if progress:
        from tqdm.auto import tqdm

        steps = tqdm(steps, desc="intensities", unit="sigma")
    for j in steps:
        sig = float(intensities[j])
        if sig in done:
            counts[j], seconds[j] = done[sig]
            continue
        t = time.perf_counter()
        seeds = seed + np.arange(n_flights)
        turb = DrydenTurbulence.isotropic(sig, scale, seed=jnp.asarray(seeds, jnp.uint32))
        y_end = np.asarray(turbulent_end(system, y0, t_turb, turb, path=path, dt=dt, step=step))
        # tumbled or diverged in the turbulence: counted as such, not settled
        ok = np.isfinite(y_end).all(axis=1)
        motion = np.full(n_flights, int(Motion.tumbling), dtype=np.int64)
        if ok.any():
            run = simulate_until_settled(system, jnp.asarray(y_end[ok]), t_settle, max_t1=max_t1)
            motion[ok] = np.asarray(run.summary.motion)
        counts[j] = np.bincount(motion, minlength=len(CLASSES))[: len(CLASSES)]
        seconds[j] = time.perf_counter() - t
        if csv_path is not None:
            _append_row(csv_path, sig, counts[j], seconds[j], settings)
    return TurbulenceStudy(
        intensities, counts, np.full(intensities.size, n_flights), seconds, settings
    )


_SETTING_KEYS = ("scale", "t_turb", "dt", "t_settle", "max_t1", "n", "seed", "fast", "step")


def _header():
    return ["intensity", *_SETTING_KEYS, "seconds", *(m.name for m in CLASSES)]


def _read_rows(path, settings) -> dict:
    """Rows of an earlier run of the same study: {sigma: (counts, seconds)}."""
    if not os.path.exists(path):
        return {}
    out = {}
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames != _header():
            raise ValueError(f"{path}: not a turbulence study file of this version")
        for row in reader:
            same = all(float(row[k]) == float(settings[k]) for k in _SETTING_KEYS)
            if not same:
                raise ValueError(
                    f"{path}: holds a study with other settings; use another file to start anew"
                )
            out[float(row["intensity"])] = (
                np.array([int(row[m.name]) for m in CLASSES]),
                float(row["seconds"]),
            )
    return out


def _append_row(path, sig, counts, seconds, settings) -> None:
    new = not os.path.exists(path)
    with open(path, "a", newline="") as fh:
        w = csv.writer(fh)
        if new:
            w.writerow(_header())
        w.writerow(
            [
                repr(sig),
                *(settings[k] for k in _SETTING_KEYS),
                f"{seconds:.3f}",
                *(int(c) for c in counts),
            ]
        )
        fh.flush()
        os.fsync(fh.fileno())


def study_title(study: TurbulenceStudy, system_name: str | None = None) -> str:
    """The figure's title: the system, the turbulence's scale length and the
    time in it, and the flights per intensity."""
    st = study.settings
    return (
        f"{system_name or 'system'}: Dryden scale {st['scale']:g} L, "
        f"t_turb = {st['t_turb']:g} t*\n"
        f"{int(study.n[0])} flights per intensity, 95 % Wilson intervals"
    )


def plot_turbulence_study(
    study: TurbulenceStudy, path, title: str | None = None, system_name: str | None = None
) -> list[str]:
    """Fractions of coning and of pitching oscillation (with their 95 %
    Wilson intervals) against the intensity; saved as PNG and SVG. The
    title names the system (`system_name`), the turbulence's scale length
    and the time in it, and the flights per intensity, unless `title` is
    given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._figures import save_figure, style

    with style():
        fig, ax = plt.subplots(figsize=(5.0, 3.4))
        for motion, marker in (
            (Motion.coning, "o"),
            (Motion.pitching_oscillation, "s"),
            (Motion.glide, "^"),
        ):
            frac = study.fraction(motion)
            lo, hi = study.interval(motion)
            ax.errorbar(
                study.intensity,
                frac,
                yerr=[frac - lo, hi - frac],
                marker=marker,
                ms=4,
                capsize=2,
                lw=1,
                label=motion.name.replace("_", " "),
            )
        ax.set_xlabel(r"turbulence intensity $\sigma/V_0$")
        ax.set_ylabel("fraction of flights")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(frameon=False)
        ax.set_title(title or study_title(study, system_name), fontsize=9)
        out = save_figure(fig, path)
        plt.close(fig)
        return list(out)
