"""Triangle-mesh geometry: the validated mesh, container primitives, STL in/out.

Normal convention: the side a face normal points to is the *contact side*, where
particles live. Container primitives (box, cylinder, funnel, shear box, plug cell) have
normals pointing into the container; plates and platens have their normal pointing
towards the particles. See ``docs/geometry.md``.
"""

from plugdem.geometry.mesh import (
    EDGE_BOUNDARY,
    EDGE_CONCAVE,
    EDGE_CONVEX,
    EDGE_FLAT,
    EDGE_IRREGULAR,
    EDGE_KIND_NAMES,
    TriangleMesh,
    rotation_matrix,
)
from plugdem.geometry.primitives import (
    PLUG_CELL_BOTTOM_SIDE_M,
    PLUG_CELL_DEPTH_M,
    PLUG_CELL_TOP_SIDE_M,
    ShearBox,
    box,
    cone_frustum,
    cylinder,
    funnel,
    platen,
    plug_cell,
    rectangle_plate,
    split_shear_box,
    truncated_pyramid,
)
from plugdem.geometry.stl import load_stl, save_stl

__all__ = [
    "TriangleMesh",
    "rotation_matrix",
    "EDGE_FLAT",
    "EDGE_CONVEX",
    "EDGE_CONCAVE",
    "EDGE_BOUNDARY",
    "EDGE_IRREGULAR",
    "EDGE_KIND_NAMES",
    "box",
    "rectangle_plate",
    "cylinder",
    "cone_frustum",
    "funnel",
    "split_shear_box",
    "ShearBox",
    "truncated_pyramid",
    "plug_cell",
    "platen",
    "PLUG_CELL_TOP_SIDE_M",
    "PLUG_CELL_BOTTOM_SIDE_M",
    "PLUG_CELL_DEPTH_M",
    "load_stl",
    "save_stl",
]
