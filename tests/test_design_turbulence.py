"""The "stable in this turbulence" design objective: a smooth value with the
pathwise gradient of the SDE solve, and its spec entry."""

import jax
import numpy as np
import pytest
from test_design import table_problem

from parajax import design as d


def test_turbulence_response_gradient_matches_differences():
    p = table_problem()
    obj = d.TurbulenceResponse(sigma=0.6, scale=200.0, duration=40.0, seeds=2)

    def f(x, lam):
        return obj.value(p.evaluate(x, lam))

    v = float(f(6.0, 0.2))
    assert np.isfinite(v) and v > 0.0
    g = jax.grad(f, argnums=(0, 1))(6.0, 0.2)
    for j, h in ((0, 1e-4), (1, 1e-5)):
        args_p = [6.0, 0.2]
        args_m = [6.0, 0.2]
        args_p[j] += h
        args_m[j] -= h
        fd = (float(f(*args_p)) - float(f(*args_m))) / (2 * h)
        assert abs(float(g[j]) - fd) < 1e-4 * abs(fd) + 1e-8, (j, float(g[j]), fd)
    # more turbulence stirs the canopy more
    strong = d.TurbulenceResponse(sigma=1.2, scale=200.0, duration=40.0, seeds=2)
    assert float(strong.value(p.evaluate(6.0, 0.2))) > 2.0 * v


def test_turbulence_response_from_spec():
    obj = d.objective_from_spec({"turbulence_response": {"weight": 2.0, "sigma": 0.4, "seeds": 4}})
    (term,) = obj.terms
    assert isinstance(term, d.TurbulenceResponse)
    assert term.sigma == 0.4 and term.seeds == 4 and float(obj.weights[0]) == 2.0
    with pytest.raises(ValueError, match="objective.turbulence_response.sigmaa"):
        d.objective_from_spec({"turbulence_response": {"sigmaa": 0.4}})
    with pytest.raises(ValueError, match="sigma must be in"):
        d.objective_from_spec({"turbulence_response": {"sigma": -1.0}})
    with pytest.raises(ValueError, match="must be an integer"):
        d.objective_from_spec({"turbulence_response": {"seeds": 2.5}})
    # the options tables of both host-level objectives suggest the nearest name
    with pytest.raises(ValueError, match="did you mean 'direction'"):
        d.objective_from_spec({"pitch_threshold": {"directon": "-pitch"}})
