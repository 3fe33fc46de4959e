"""Size caps of the optimiser and the grid search, checked before anything is allocated.

The optimiser records every start's path, (starts, steps + 1) points of a
few float64 each, and vmaps all starts at once; a grid search evaluates
n_x * n_porosity points. The caps are far above any useful study and keep a
mistyped spec (starts = 100000000) from exhausting the machine. See
docs/design.md, "Size limits of a spec".
"""

from __future__ import annotations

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
