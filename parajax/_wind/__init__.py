"""Flight in moving air: wind fields (`models`) and turbulence (`turbulence`);
the physics is in docs/wind.md. No imports here, so that the dynamics can
import the wind models without loading the solvers built on the dynamics."""
