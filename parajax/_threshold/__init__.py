"""Transition thresholds: the smallest disturbance that ends in a pitching
oscillation or in coning, its gradient, and the minimal seed over several
components (docs/large-disturbance.md, docs/sweeps.md).

checks.py: argument checks; functional.py: F_T and the compiled solves;
search.py: `find_threshold`; gradient.py: the implicit-function gradient;
seed.py: `minimal_seed`.
"""

from .checks import COMPONENTS as COMPONENTS
from .checks import MODES as MODES
from .checks import parse_direction as parse_direction
from .functional import ThresholdSolvers as ThresholdSolvers
from .functional import make_solvers as make_solvers
from .gradient import ThresholdGradient as ThresholdGradient
from .gradient import implicit_gradient as implicit_gradient
from .gradient import threshold_value_and_grad as threshold_value_and_grad
from .search import ThresholdResult as ThresholdResult
from .search import find_threshold as find_threshold
from .seed import MinimalSeedResult as MinimalSeedResult
from .seed import minimal_seed as minimal_seed

__all__ = [
    "find_threshold",
    "minimal_seed",
    "ThresholdResult",
    "MinimalSeedResult",
    "parse_direction",
    "threshold_value_and_grad",
    "ThresholdGradient",
]
