"""STL round trips (binary and ASCII) and clear errors for bad files."""

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stl import Mode
from stl import mesh as stl_mesh

from plugdem.geometry import TriangleMesh, cylinder, load_stl, plug_cell, save_stl


def write_raw_stl(path, triangles, mode=Mode.BINARY):
    data = np.zeros(len(triangles), dtype=stl_mesh.Mesh.dtype)
    data["vectors"] = np.asarray(triangles, dtype=np.float32)
    stl_mesh.Mesh(data, calculate_normals=False).save(str(path), mode=mode)


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize(
    "make",
    [
        lambda: plug_cell(open_top=False, max_edge_length=6e-3),
        lambda: plug_cell(),
        lambda: cylinder((0.01, -0.02, 0.005), 0.02, 0.03, 24, bottom=True, top=True),
    ],
)
def test_round_trip(tmp_path, binary, make):
    mesh = make()
    path = save_stl(mesh, tmp_path / "m.stl", binary=binary)
    back = load_stl(path)
    assert back.n_vertices == mesh.n_vertices and back.n_faces == mesh.n_faces
    # faces keep their order and corner order; coordinates to float32 precision
    np.testing.assert_allclose(back.triangles, mesh.triangles, rtol=0, atol=1e-7 * mesh.size)
    np.testing.assert_array_equal(back.face_neighbors, mesh.face_neighbors)
    assert back.is_closed == mesh.is_closed and back.is_manifold
    np.testing.assert_allclose(back.normals, mesh.normals, atol=1e-5)
    # the vertex arrays match after mapping each vertex to its nearest original
    nearest = np.argmin(np.linalg.norm(back.vertices[:, None] - mesh.vertices[None], axis=2), 1)
    np.testing.assert_array_equal(nearest[back.faces], mesh.faces)
    assert not list(tmp_path.glob(".*tmp"))  # written atomically
    text = path.read_bytes()[:5]
    assert (text == b"solid") != binary


def test_millimetre_file(tmp_path):
    mesh = plug_cell(open_top=False)
    path = save_stl(mesh.scaled(1e3), tmp_path / "cell_mm.stl")
    with pytest.raises(ValueError, match=r"62\.4\d* m across .*scale=1e-3"):
        load_stl(path)
    back = load_stl(path, scale=1e-3)
    np.testing.assert_allclose(back.triangles, mesh.triangles, atol=1e-8)
    assert back.volume == pytest.approx(mesh.volume, rel=1e-6)
    assert load_stl(path, check_units=False).size == pytest.approx(1e3 * mesh.size, rel=1e-6)


def test_tiny_mesh_is_suspicious(tmp_path):
    path = save_stl(plug_cell().scaled(1e-4), tmp_path / "tiny.stl")
    with pytest.raises(ValueError, match="outside the plausible range"):
        load_stl(path)
    assert load_stl(path, check_units=False).n_faces == plug_cell().n_faces


def test_empty_and_missing_files(tmp_path):
    (tmp_path / "empty.stl").write_bytes(b"")
    with pytest.raises(ValueError, match="empty"):
        load_stl(tmp_path / "empty.stl")
    with pytest.raises(FileNotFoundError):
        load_stl(tmp_path / "nope.stl")
    write_raw_stl(tmp_path / "zero.stl", np.zeros((0, 3, 3)))
    with pytest.raises(ValueError, match="no facets"):
        load_stl(tmp_path / "zero.stl")


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.integers(1, 49 * 3 + 40))
def test_truncated_binary(tmp_path, cut):
    path = save_stl(plug_cell(), tmp_path / "full.stl")
    raw = path.read_bytes()
    bad = tmp_path / "cut.stl"
    bad.write_bytes(raw[:-cut])
    with pytest.raises(ValueError, match="truncated or broken|shorter than the 84-byte"):
        load_stl(bad)


def test_truncated_and_garbled_ascii(tmp_path):
    path = save_stl(plug_cell(), tmp_path / "a.stl", binary=False)
    text = path.read_text()
    (tmp_path / "cut.stl").write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match="ASCII STL .* truncated"):
        load_stl(tmp_path / "cut.stl")
    (tmp_path / "garbled.stl").write_text(text.replace("vertex", "vortex", 1))
    with pytest.raises(ValueError, match="could not be parsed"):
        load_stl(tmp_path / "garbled.stl")
    (tmp_path / "short.stl").write_bytes(b"\x00\x01garbage")
    with pytest.raises(ValueError, match="broken"):
        load_stl(tmp_path / "short.stl")


def test_binary_header_starting_with_solid_is_still_binary(tmp_path):
    path = save_stl(plug_cell(), tmp_path / "s.stl")
    raw = bytearray(path.read_bytes())
    raw[:11] = b"solid thing"
    path.write_bytes(bytes(raw))
    assert load_stl(path).n_faces == plug_cell().n_faces


@pytest.mark.parametrize("binary", [True, False])
def test_non_finite_coordinates(tmp_path, binary):
    tri = plug_cell().triangles.copy()
    tri[3, 1, 2] = np.nan
    path = tmp_path / "nan.stl"
    write_raw_stl(path, tri, Mode.BINARY if binary else Mode.ASCII)
    with pytest.raises(ValueError, match="facet 3 has non-finite"):
        load_stl(path)


def test_non_manifold_rejected_on_request(tmp_path):
    v = 1e-2 * np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [0, 1, 0], [-1, -1, 0]], dtype=float)
    book = TriangleMesh(v, [[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    path = save_stl(book, tmp_path / "book.stl")
    assert load_stl(path).n_faces == 3
    with pytest.raises(ValueError, match="not a manifold .* more than two facets"):
        load_stl(path, require_manifold=True)
    cell = plug_cell(open_top=False)
    bowtie = cell.merged(cell.scaled(-1.0, about=cell.vertices[0]), weld=True)
    path = save_stl(bowtie, tmp_path / "bowtie.stl")
    with pytest.raises(ValueError, match="bow-tie"):
        load_stl(path, require_manifold=True)


def test_degenerate_facets(tmp_path):
    tri = plug_cell().triangles.copy()
    sliver = np.array([[tri[0, 0], tri[0, 0] + 1e-12, tri[0, 1]]])
    path = tmp_path / "deg.stl"
    write_raw_stl(path, np.concatenate((tri, sliver)))
    with pytest.raises(ValueError, match=f"facet {len(tri)} is degenerate"):
        load_stl(path)
    back = load_stl(path, drop_degenerate=True)
    assert back.n_faces == len(tri) and back.n_vertices == plug_cell().n_vertices


@settings(
    max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.floats(1e-3, 5.0), st.tuples(*[st.floats(-1.0, 1.0)] * 3))
def test_round_trip_any_scale_and_offset(tmp_path, s, offset):
    mesh = cylinder((0, 0, 0), 0.5, 1.0, 12, bottom=True).scaled(s).translated(offset)
    back = load_stl(save_stl(mesh, tmp_path / "h.stl"))
    assert back.n_vertices == mesh.n_vertices and back.is_manifold
    np.testing.assert_array_equal(back.face_neighbors, mesh.face_neighbors)
    np.testing.assert_allclose(back.triangles, mesh.triangles, atol=2e-7 * (s + 2))


def test_count_field_is_unsigned(tmp_path):
    # a header count that cannot match the size is reported, not misread
    path = save_stl(plug_cell(), tmp_path / "c.stl")
    raw = bytearray(path.read_bytes())
    raw[80:84] = struct.pack("<I", 2**31 + 5)
    path.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="announces 2147483653 facets"):
        load_stl(path)
