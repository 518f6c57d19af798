"""xatlas unwrapping (unwrap, uv_summary) and fast-simplification decimation (simplify, lowpoly).

Invariants rather than reference numbers: positions and faces are untouched by
unwrap; charts lie in the unit square, do not overlap and are not mirrored;
decimation reaches its target and stays on the original surface. UV layouts
are rasterised with Open3D ray casting (rays straight down onto the UV
triangles laid in z = 0).
"""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.mesh import (
    Mesh,
    is_watertight,
    load_mesh,
    lowpoly,
    simplify,
    tangents,
    unwrap,
    uv_summary,
)

MISS = 4294967295  # Open3D's primitive id of a miss


def _rasterise_uvs(mesh: Mesh, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Per texel centre (docs/conventions.md): how many UV triangles cover it, and the first one's id."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    flat = np.c_[mesh.uvs, np.zeros(len(mesh.uvs))].astype(np.float32)
    scene.add_triangles(flat, mesh.uv_faces.astype(np.uint32))
    centres = (np.arange(size) + 0.5) / size
    u, v = np.meshgrid(centres, 1 - centres)
    rays = np.zeros((size * size, 6), dtype=np.float32)
    rays[:, 0], rays[:, 1], rays[:, 2], rays[:, 5] = u.ravel(), v.ravel(), 1, -1
    rays = o3d.core.Tensor(rays)
    counts = scene.count_intersections(rays).numpy().reshape(size, size)
    ids = scene.cast_rays(rays)["primitive_ids"].numpy().reshape(size, size)
    return counts, ids


def _chart_of_face(mesh: Mesh) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    uf = mesh.uv_faces
    k = len(mesh.uvs)
    graph = coo_matrix((np.ones(2 * len(uf)), (np.r_[uf[:, 0], uf[:, 1]], np.r_[uf[:, 1], uf[:, 2]])), shape=(k, k))
    return connected_components(graph, directed=False)[1][uf[:, 0]]


@pytest.fixture(scope="module")
def spot_unwrapped(spot):
    return unwrap(spot, resolution=256, padding=2)


def test_unwrap_keeps_positions_and_faces(spot, spot_unwrapped):
    assert np.array_equal(spot_unwrapped.vertices, spot.vertices)
    assert np.array_equal(spot_unwrapped.faces, spot.faces)
    assert spot_unwrapped.uv_faces.shape == spot.faces.shape
    # seams split UVs only: more UVs than (welded) vertices
    assert len(spot_unwrapped.uvs) > spot.n_vertices


def test_unwrap_charts_in_unit_square_not_mirrored(spot_unwrapped):
    summary = uv_summary(spot_unwrapped)
    assert summary.in_unit_square
    assert summary.mirrored_faces == 0
    assert summary.charts > 1
    assert 0.2 < summary.uv_area <= 1.0


def test_unwrap_tangent_signs_all_positive(spot_unwrapped):
    # no mirrored chart, so MikkTSpace's bitangent sign is +1 everywhere
    assert (tangents(spot_unwrapped)[..., 3] == 1).all()


def test_unwrap_charts_do_not_overlap_and_keep_padding(spot_unwrapped):
    size = 256  # the resolution the charts were packed for
    counts, ids = _rasterise_uvs(spot_unwrapped, size)
    # a texel centre exactly on a shared edge counts twice; real overlaps would cover many texels
    assert np.mean(counts > 1) < 1e-3
    face = np.minimum(ids, spot_unwrapped.n_faces - 1)  # misses masked below
    chart = np.where(ids != MISS, _chart_of_face(spot_unwrapped)[face], -1)
    # padding 2: texel centres of two different charts are never 4-neighbours
    for a, b in ((chart[:, 1:], chart[:, :-1]), (chart[1:], chart[:-1])):
        assert not ((a != b) & (a >= 0) & (b >= 0)).any()


def test_unwrap_default_resolution(spot):
    result = unwrap(spot)
    summary = uv_summary(result)
    assert summary.in_unit_square and summary.mirrored_faces == 0
    np.testing.assert_array_equal(result.faces, spot.faces)


def test_unwrap_degenerate_faces(spot):
    # zero-area faces (a vertex moved onto its neighbour) must not break the mapping
    vertices = spot.vertices.copy()
    for f in spot.faces[7::389]:
        vertices[f[0]] = vertices[f[1]]
    result = unwrap(Mesh(vertices, spot.faces))
    np.testing.assert_array_equal(result.faces, spot.faces)
    assert uv_summary(result).in_unit_square


def test_unwrap_progress_reaches_total(spot):
    calls = []
    unwrap(spot, resolution=128, progress=lambda done, total, label: calls.append((done, total)))
    assert calls[0][0] == 0 and calls[-1][0] == calls[-1][1]


@pytest.mark.parametrize(
    "options, match",
    [
        ({"resolution": 8}, "resolution"),
        ({"resolution": 100.5}, "resolution"),
        ({"padding": -1}, "padding"),
        ({"padding": True}, "padding"),
    ],
)
def test_unwrap_bad_options_raise(spot, options, match):
    with pytest.raises(InputError, match=match):
        unwrap(spot, **options)


def test_uv_summary_mirrored_faces_match_blender_signs(spot):
    # reference: Blender's MikkTSpace signs for spot (tests/data/blender), which
    # are -1 exactly on the faces that are clockwise in UV
    from pathlib import Path

    fixture = Path(__file__).resolve().parents[1] / "data" / "blender" / "blender_tangents_spot.npz"
    blender_mirrored = int((np.load(fixture)["sign"] < 0).all(axis=1).sum())
    summary = uv_summary(spot)
    assert summary.mirrored_faces == blender_mirrored
    assert summary.charts >= 1
    assert not summary.in_unit_square  # spot.obj has UVs slightly outside [0, 1]


def test_simplify_reaches_target_on_the_surface(spot):
    import open3d as o3d

    low = simplify(spot, faces=1000)
    assert abs(low.n_faces - 1000) <= 10
    assert not low.has_uvs
    assert is_watertight(low.faces)  # spot is closed once welded; collapses keep it closed
    assert len(np.unique(low.faces)) == low.n_vertices  # no unused vertices
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(spot.vertices.astype(np.float32), spot.faces.astype(np.uint32))
    distance = scene.compute_distance(low.vertices.astype(np.float32)).numpy()
    assert distance.max() < 0.01 * spot.diagonal()


def test_simplify_target_above_count_keeps_geometry(spot):
    kept = simplify(spot, faces=spot.n_faces + 5)
    np.testing.assert_array_equal(kept.vertices, spot.vertices)
    np.testing.assert_array_equal(kept.faces, spot.faces)


@pytest.mark.parametrize("faces", [3, 0, 100.0, True, "100"])
def test_simplify_bad_faces_raise(spot, faces):
    with pytest.raises(InputError, match="faces must be an integer"):
        simplify(spot, faces=faces)


def test_lowpoly_bunny_is_unwrapped(pymeshlab_bunny10k):
    low = lowpoly(pymeshlab_bunny10k, faces=2000, resolution=512)
    assert abs(low.n_faces - 2000) <= 20
    summary = uv_summary(low)
    assert summary.in_unit_square and summary.mirrored_faces == 0


@pytest.fixture(scope="module")
def pymeshlab_bunny10k(sample_mesh_path):
    return load_mesh(sample_mesh_path("bunny10k_textured.obj"))


def test_lowpoly_library_warns(spot):
    from reliefkit.mesh import MeshWarning, lowpoly

    with pytest.warns(MeshWarning, match="not decimated"):
        lowpoly(spot, faces=spot.n_faces)
    # at 20 faces fast-simplification folds faces onto each other, which left the mesh open and
    # non-manifold (a warning); the repair removes the folds and the result stays closed
    assert is_watertight(lowpoly(spot, faces=20).faces)


def test_lowpoly_to_too_few_faces_says_so_in_one_line(spot):
    from reliefkit.errors import ProcessingError
    from reliefkit.mesh import lowpoly

    # fast-simplification's 4 faces are two pairs folded onto each other: no surface
    with pytest.raises(ProcessingError, match="decimating to 4 faces left only faces folded onto each other"):
        lowpoly(spot, faces=4)


def test_lowpoly_of_displaced_spot_has_no_overlapping_uvs(spot):
    # decimating a noisy surface leaves sharp cones that xatlas's LSCM folds over
    # one another inside a chart (faces sharing one vertex, tens of texels at 2048);
    # the bake's overlap detector must find none
    from reliefkit.bake._raster import rasterize, texel_triangles
    from reliefkit.displace import DisplaceSettings, displace

    dense = displace(
        spot.without_uvs(), solid="marble", settings=DisplaceSettings(scheme="loop", level=1, scale=0.05, frequency=3.0)
    ).mesh
    size = 2048
    for low in (lowpoly(dense, faces=3000), lowpoly(dense, faces=3000, resolution=1024)):
        summary = uv_summary(low)
        assert summary.in_unit_square and summary.mirrored_faces == 0
        tri = texel_triangles(low.corner_uvs(), (size, size))
        assert rasterize(tri, (size, size), (0, size)).overlap == 0
        np.testing.assert_array_equal(low.faces, simplify(dense, faces=3000, repair=True).faces)
