"""The box walls every bed and rig shares (``plugdem.build.box``)."""

from __future__ import annotations

import numpy as np
import pytest

from plugdem.build.box import add_box_planes, add_box_walls
from plugdem.engine.simulation import Simulation
from plugdem.presets import as_preset, interactions_from, materials_from


@pytest.fixture
def sim():
    pre = as_preset("broccoli")
    return Simulation(materials_from(pre), interactions_from(pre), dt=1e-6,
                      domain=((-0.05, -0.05, -0.01), (0.05, 0.05, 0.05)))


def test_five_planes_facing_into_the_box(sim):
    add_box_planes(sim, (-0.01, -0.02), (0.03, 0.04))
    assert list(sim.walls) == ["floor", "x_lo", "x_hi", "y_lo", "y_hi"]
    inside = np.array([0.01, 0.01, 0.01])
    for name, (point_axis, value) in {"floor": (2, 0.0), "x_lo": (0, -0.01),
                                      "x_hi": (0, 0.03), "y_lo": (1, -0.02),
                                      "y_hi": (1, 0.04)}.items():
        row = sim.walls[name].prim_ref[0]
        p, n = row[0:3], row[3:6]
        assert p[point_axis] == value and abs(n[point_axis]) == 1.0
        assert (inside - p) @ n > 0  # the inside is the side the normal points to
        assert sim.walls[name].material == "steel"


def test_named_sides_without_a_floor(sim):
    add_box_planes(sim, (0.0, -0.01), (0.02, 0.01), floor=None,
                   names=("frame_x0", "frame_x1", "frame_y0", "frame_y1"))
    assert list(sim.walls) == ["frame_x0", "frame_x1", "frame_y0", "frame_y1"]


def test_planes_or_one_open_mesh(sim):
    add_box_walls(sim, 0.02, 0.03, 0.01, walls="mesh", mesh_edge=5e-3)
    assert list(sim.walls) == ["box"] and sim.walls["box"].kind == "mesh"
