"""Gradient-based design of line length and canopy porosity, or of any two
of `VARIABLES` (payload mass, canopy mass, diameter, altitude, air density).

A `Problem` turns each design point (by default L or D0/L, and porosity)
into a `System` (Eq. 27); objectives score it, `optimize` finds the best point inside the box
and the descent-speed bounds, `grid_search` and `pareto_front` explore the
box, `plot_contour` draws it, and `load_spec` reads a spec file of
`parajax design`. The guide, with the model assumptions, is docs/design.md.

One file per question:
    _porosity.py    aerodynamic coefficients against porosity
    _variables.py   the quantities a problem may vary: config keys, units, ranges
    _problem.py     the problem and the chain (x, y) -> System
    _objectives.py  the objectives, their weighted sums, spec -> objective
    _solve.py       the jitted optimiser (projected steps, augmented Lagrangian)
    _host.py        the host-level optimiser for the pitch-threshold objective
    _optimize.py    `optimize` and `DesignResult`
    _explore.py     grid search and Pareto front
    _plot.py        the contour plot
    _limits.py      size caps checked before allocation
    _spec.py        the TOML spec loader
"""

from .._aero import PolynomialAero as PolynomialAero
from ._explore import GridResult as GridResult
from ._explore import ParetoFront as ParetoFront
from ._explore import grid_search as grid_search
from ._explore import pareto_front as pareto_front
from ._limits import MAX_GRID_POINTS as MAX_GRID_POINTS
from ._limits import MAX_OPTIMIZER_POINTS as MAX_OPTIMIZER_POINTS
from ._limits import MAX_SEED as MAX_SEED
from ._limits import MAX_STARTS as MAX_STARTS
from ._limits import MAX_STEPS as MAX_STEPS
from ._limits import check_grid_size as check_grid_size
from ._limits import check_optimizer_size as check_optimizer_size
from ._objectives import OBJECTIVES as OBJECTIVES
from ._objectives import AbstractObjective as AbstractObjective
from ._objectives import ConingAngle as ConingAngle
from ._objectives import ConservativeMargin as ConservativeMargin
from ._objectives import DescentSpeed as DescentSpeed
from ._objectives import Margin as Margin
from ._objectives import PitchThreshold as PitchThreshold
from ._objectives import TurbulenceResponse as TurbulenceResponse
from ._objectives import Weighted as Weighted
from ._objectives import objective_from_spec as objective_from_spec
from ._optimize import DesignResult as DesignResult
from ._optimize import InfeasibleDesignError as InfeasibleDesignError
from ._optimize import optimize as optimize
from ._plot import plot_contour as plot_contour
from ._porosity import AbstractPorosityModel as AbstractPorosityModel
from ._porosity import FixedCoefficients as FixedCoefficients
from ._porosity import PorosityTable as PorosityTable
from ._problem import Evaluation as Evaluation
from ._problem import Problem as Problem
from ._spec import DesignSpecError as DesignSpecError
from ._spec import load_spec as load_spec
from ._variables import VARIABLES as VARIABLES
from ._variables import Variable as Variable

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
    "TurbulenceResponse",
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
    "load_spec",
    "DesignSpecError",
    "VARIABLES",
    "Variable",
]
