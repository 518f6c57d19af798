"""Decimation results every command accepts (reliefkit.mesh._simplify): no zero-area faces, edge-manifold.

fast-simplification leaves, on scans and noisy surfaces, oppositely wound face pairs
over the same vertices (their edges shared by four faces) and edges where two sheets
pinch; Loop subdivision refuses both and displace's checks refuse zero-area faces.
The inputs are pymeshlab's bunny.obj (the Stanford scan), the same scan with 1% of
its diagonal of noise (a rough scan), and Spot displaced by a solid texture.
"""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.displace import DisplaceSettings, displace
from reliefkit.errors import ProcessingError
from reliefkit.mesh import Mesh, check_mesh, is_watertight, load_mesh, lowpoly, simplify
from reliefkit.mesh._checks import edge_counts, misoriented_edges
from reliefkit.mesh import _simplify
from reliefkit.textures import as_texture


@pytest.fixture(scope="module")
def bunny(sample_mesh_path):
    return load_mesh(sample_mesh_path("bunny.obj"))


@pytest.fixture(scope="module")
def rough_bunny(bunny):
    noise = np.random.default_rng(1).normal(size=bunny.vertices.shape) * 0.01 * bunny.diagonal()
    return Mesh(bunny.vertices + noise, bunny.faces)


@pytest.fixture(scope="module")
def marble_spot(spot):
    return displace(
        spot.without_uvs(), solid="marble", settings=DisplaceSettings(scheme="loop", level=1, scale=0.05, frequency=3.0)
    ).mesh


def _assert_every_command_accepts(mesh: Mesh, source: Mesh) -> None:
    report = check_mesh(mesh)  # what displace and bake run on LOW: refuses zero-area faces
    _, count, _ = edge_counts(mesh.faces)
    assert count.max() <= 2 and report.nonmanifold_edges == 0
    assert len(np.unique(np.sort(mesh.faces, axis=1), axis=0)) == mesh.n_faces  # no two faces on one vertex set
    assert misoriented_edges(mesh.faces) == 0
    assert is_watertight(mesh.faces) == is_watertight(source.faces)
    assert len(np.unique(mesh.faces)) == mesh.n_vertices


@pytest.mark.parametrize("faces", [50, 500, 2000, 5000])
def test_lowpoly_of_bunny_scan_is_accepted_by_displace(bunny, brick, faces):
    low = lowpoly(bunny, faces=faces, resolution=512)
    _assert_every_command_accepts(low, bunny)
    assert abs(low.n_faces - faces) <= max(2, faces // 100)
    refined = displace(low, height=as_texture(brick), settings=DisplaceSettings(scheme="loop", level=1, scale=0.01))
    assert refined.mesh.n_faces == 4 * low.n_faces


@pytest.mark.parametrize(
    "name, faces",
    [("rough_bunny", 500), ("rough_bunny", 2000), ("rough_bunny", 5000), ("marble_spot", 3000), ("marble_spot", 5000)],
)
def test_simplify_of_noisy_surfaces_is_manifold(request, name, faces):
    source = request.getfixturevalue(name)
    low = simplify(source, faces=faces, repair=True)
    _assert_every_command_accepts(low, source)
    # folds removed cost faces; a second decimation to a raised target makes most of them up
    assert abs(low.n_faces - faces) <= faces // 50
    displace(low, solid="marble", settings=DisplaceSettings(scheme="loop", level=1))


def test_repair_cancels_opposite_face_pairs_and_keeps_one_of_equal_ones(spot):
    extra = np.concatenate([spot.faces[:5][:, ::-1], spot.faces[5:8], np.roll(spot.faces[8:9], 1, axis=1)])
    faces = np.concatenate([spot.faces, extra])
    kept = _simplify._cancel_duplicates(faces)
    # faces 0..4 cancel against their reversed copies; 5..8 stay once
    np.testing.assert_array_equal(kept, np.delete(spot.faces, np.arange(5), axis=0))


def test_repair_collapses_zero_area_faces(spot):
    vertices = spot.vertices.copy()
    a, b, c = spot.faces[100]
    vertices[b] = vertices[a] + 1e-9 * (vertices[b] - vertices[a])  # a needle: b almost on a
    a, b, c = spot.faces[3000]
    vertices[c] = (vertices[a] + vertices[b]) / 2  # a cap: c on the middle of its opposite edge
    points, triangles = _simplify._repair(vertices, spot.faces, faces=spot.n_faces, oriented=True)
    repaired = Mesh(points, triangles)
    _assert_every_command_accepts(repaired, spot)
    assert spot.n_faces - 8 <= repaired.n_faces < spot.n_faces


def test_repair_says_in_one_line_what_it_cannot_remove(bunny, monkeypatch):
    monkeypatch.setattr(_simplify, "_REPAIR_ROUNDS", 0)  # no repair: fast-simplification's folds at 50 faces stay
    with pytest.raises(
        ProcessingError,
        match=r"decimating to 50 faces left \d+ edges shared by more than two faces .*"
        r"ask for more --faces",
    ) as info:
        simplify(bunny, faces=50, repair=True)
    assert "\n" not in str(info.value)
