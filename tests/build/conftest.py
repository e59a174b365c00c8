"""Fixtures and checkers shared by the builder tests."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

from plugdem.build.psd import DiscretePSD

OVERLAP_TOL_M = 1e-12


@pytest.fixture(scope="session")
def table4() -> DiscretePSD:
    return DiscretePSD.from_table4()


def max_overlap(positions: np.ndarray, radii: np.ndarray, gap: float = 0.0) -> float:
    """Largest (r_i + r_j + gap) - |x_i - x_j| over all pairs (negative: no overlap).

    Brute force over all pairs for <= 5,000 spheres, cell/tree based above that.
    """
    n = radii.size
    if n < 2:
        return -np.inf
    if n <= 5000:
        i, j = np.triu_indices(n, 1)
        return float(np.max(radii[i] + radii[j] + gap - pdist(positions)))
    pairs = cKDTree(positions).query_pairs(2 * radii.max() + gap, output_type="ndarray")
    if pairs.size == 0:
        return -np.inf
    i, j = pairs[:, 0], pairs[:, 1]
    return float(
        np.max(radii[i] + radii[j] + gap - np.linalg.norm(positions[i] - positions[j], axis=1))
    )


def max_overlap_with(positions, radii, centers, obstacle_radii, gap: float = 0.0) -> float:
    """Largest overlap (+gap) between the spheres and a second set of spheres."""
    tree = cKDTree(centers)
    worst = -np.inf
    reach = radii.max() + obstacle_radii.max() + gap
    for k, js in enumerate(tree.query_ball_point(positions, reach)):
        if js:
            js = np.asarray(js)
            d = np.linalg.norm(centers[js] - positions[k], axis=1)
            worst = max(worst, float(np.max(radii[k] + obstacle_radii[js] + gap - d)))
    return worst


@pytest.fixture(scope="session")
def overlap():
    """``overlap(positions, radii, gap=0.0)``: see :func:`max_overlap`."""
    return max_overlap


@pytest.fixture(scope="session")
def overlap_with():
    """``overlap_with(positions, radii, centers, obstacle_radii, gap=0.0)``."""
    return max_overlap_with
