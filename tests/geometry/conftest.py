"""Shared meshes for the geometry tests."""

import numpy as np
import pytest

from plugdem.geometry import TriangleMesh


def tetra_vertices() -> np.ndarray:
    return np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


# outward (right-hand rule) faces of the unit right tetrahedron
TETRA_FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


@pytest.fixture
def tetra() -> TriangleMesh:
    """Unit right tetrahedron, outward normals, volume 1/6 m³."""
    return TriangleMesh(tetra_vertices(), TETRA_FACES)


@pytest.fixture
def unit_cube_outward() -> TriangleMesh:
    """Cube [0, 1]³ m with outward normals (a solid block)."""
    from plugdem.geometry import box

    return box((0, 0, 0), (1, 1, 1), inward=False)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
