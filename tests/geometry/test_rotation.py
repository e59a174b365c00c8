"""The one axis-angle rotation matrix (``plugdem.geometry.rotation_matrix``), used by the
mesh transforms and the experiments' rigs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from plugdem.geometry import rotation_matrix

coordinate = st.floats(-10.0, 10.0, allow_nan=False)
axes = st.tuples(coordinate, coordinate, coordinate).filter(
    lambda v: float(np.linalg.norm(v)) > 1e-3)
angles = st.floats(-4 * np.pi, 4 * np.pi, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(axes, angles)
def test_a_proper_rotation_that_keeps_its_axis(axis, angle):
    r = rotation_matrix(axis, angle)
    k = np.asarray(axis) / np.linalg.norm(axis)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(r @ k, k, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(axes, angles)
def test_matches_scipy_rotvec(axis, angle):
    k = np.asarray(axis) / np.linalg.norm(axis)
    np.testing.assert_allclose(rotation_matrix(axis, angle),
                               Rotation.from_rotvec(angle * k).as_matrix(), atol=1e-12)


def test_right_handed_quarter_turn_about_z():
    np.testing.assert_allclose(rotation_matrix((0, 0, 2), np.pi / 2) @ [1.0, 0.0, 0.0],
                               [0.0, 1.0, 0.0], atol=1e-15)


def test_about_y_is_the_textbook_matrix():
    # the compression rig's support rotation
    c, s = np.cos(0.3), np.sin(0.3)
    np.testing.assert_allclose(rotation_matrix((0, 1, 0), 0.3),
                               [[c, 0, s], [0, 1, 0], [-s, 0, c]], atol=1e-15)


def test_zero_axis_is_refused():
    with pytest.raises(ValueError, match="non-zero"):
        rotation_matrix((0, 0, 0), 1.0)
