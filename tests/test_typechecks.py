"""The suite runs with parajax's annotations checked at run time (jaxtyping's
import hook with beartype, set in pyproject.toml's pytest options), and the
annotations say what the functions accept: NumPy arrays and Python numbers
where the code takes them, shapes that agree across arguments."""

import pathlib

import jaxtyping
import numpy as np
import pytest

import parajax as pj
from parajax._state import quat_to_dcm


def test_annotations_are_checked_at_run_time():
    # a wrong trailing axis is refused by the annotation Float[ArrayLike, "... 4"]
    with pytest.raises(jaxtyping.TypeCheckError, match="quat"):
        pj.quat_to_euler(np.zeros(3))


def test_array_inputs_take_numpy_arrays():
    q = np.array([[1.0, 0.0, 0.0, 0.0], [np.cos(0.3), np.sin(0.3), 0.0, 0.0]])
    np.testing.assert_allclose(quat_to_dcm(q)[0], np.eye(3), atol=1e-15)
    psi, theta, phi = pj.quat_to_euler(q)
    np.testing.assert_allclose(np.asarray(phi), [0.0, 0.6], atol=1e-12)
    assert np.shape(psi) == np.shape(theta) == (2,)


def test_trajectory_from_numpy_arrays_and_its_shapes():
    system = pj.presets.white_wolf()
    ts = np.linspace(0.0, 1.0, 5)
    state = np.tile(np.asarray(pj.glide_state(system)), (2, 5, 1))
    ok = dict(result=np.zeros(2, np.int32), t_end=np.ones(2), num_steps=np.zeros(2, np.int32))
    traj = pj.Trajectory(ts=ts, state=state, system=system, **ok)
    assert np.asarray(traj.theta).shape == (2, 5)
    # the save times and the states disagree on n
    with pytest.raises(jaxtyping.TypeCheckError, match="state"):
        pj.Trajectory(ts=ts, state=state[:, :4], system=system, **ok)


def test_sweep_store_may_be_a_path(tmp_path):
    missing = pathlib.Path(tmp_path) / "nothing.zarr"
    with pytest.raises(ValueError, match="nothing.zarr"):
        pj.verify_sweep(missing)
