"""is_watertight and check_mesh's watertight flag: one definition, on small hand-made cases.

Expected values are trimesh's ``is_watertight and is_winding_consistent`` on the same
faces (checked when the cases were written; trimesh is also asserted below).
"""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.mesh import Mesh, check_mesh, is_watertight

# unit tetrahedron, counter-clockwise seen from outside (first face is the floor, normal -z);
# vertices 4 and 5 serve the repeated-index and the second-tetrahedron cases
TET_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0], [2, 1, 0]], float)
TET_F = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
CASES = {
    "closed tetrahedron": (TET_F, True),
    "open (one face removed)": (TET_F[:3], False),
    "one face flipped": (np.vstack([TET_F[:3], TET_F[3:, ::-1]]), False),
    # a closed tetrahedron plus a face with a repeated index: its edges (4, 5) and (5, 4)
    # pair up and (4, 4) is its own reverse, which a directed-edge test alone calls closed
    "repeated index": (np.vstack([TET_F, [[4, 4, 5]]]), False),
    # two closed tetrahedra sharing edge (0, 1): used by four faces
    "non-manifold edge": (np.vstack([TET_F, np.where(TET_F >= 2, TET_F + 2, TET_F)]), False),
}


@pytest.mark.parametrize("name", list(CASES))
def test_is_watertight_and_check_mesh_agree(name):
    import trimesh

    faces, expected = CASES[name]
    assert is_watertight(faces) is expected
    assert check_mesh(Mesh(TET_V, faces), allow_degenerate=True).watertight is expected
    ref = trimesh.Trimesh(TET_V, faces, process=False)
    assert (ref.is_watertight and ref.is_winding_consistent) is expected


def test_is_watertight_lone_repeated_index_face():
    assert not is_watertight(np.array([[0, 0, 1]]))
    assert not is_watertight(np.zeros((0, 3), dtype=np.int64))
    # check_mesh refuses it outright: its only face has zero area
    with pytest.raises(InputError, match="zero area"):
        check_mesh(Mesh(TET_V[:2], np.array([[0, 0, 1]])), allow_degenerate=True)


def test_check_mesh_spot_is_watertight(spot):
    report = check_mesh(spot)
    assert report.watertight and is_watertight(spot.faces)
    assert report.boundary_edges == 0 and report.nonmanifold_edges == 0


def test_misoriented_edges_counts_a_flipped_face(spot):
    from reliefkit.mesh._checks import misoriented_edges

    assert misoriented_edges(spot.faces) == 0
    faces = spot.faces.copy()
    faces[10] = faces[10, ::-1]  # wound the wrong way: all three of its edges now repeat a direction
    assert misoriented_edges(faces) == 3


@pytest.mark.parametrize(
    "transform, message",
    [
        (lambda v: v * 1e30, r"has coordinates up to 1\.\d+e\+30 in magnitude, beyond 1e\+15: float32"),
        (lambda v: v * 2e15, r"beyond 1e\+15"),
        (
            lambda v: v + [1e6, 0, 0],
            r"at distance 1e\+06 from the origin is only 2\.59 across: float32 cannot "
            r"resolve it; move it near the origin",
        ),
    ],
)
def test_check_float32_range_refuses_what_float32_cannot_hold(spot, transform, message):
    from reliefkit.mesh import check_float32_range, unwrap

    mesh = Mesh(transform(spot.vertices), spot.faces)
    with pytest.raises(InputError, match=message):
        check_float32_range(mesh)
    # stages given a Mesh built in memory refuse it too, before xatlas or Open3D see it
    with pytest.raises(InputError, match=message):
        check_mesh(mesh)
    with pytest.raises(InputError, match=message):
        unwrap(mesh)


def test_check_float32_range_accepts_large_but_resolvable_meshes(spot):
    from reliefkit.mesh import check_float32_range

    check_float32_range(spot)
    check_float32_range(spot.vertices * 1e14)  # big, and far only in proportion to its size
    check_float32_range(spot.vertices + [1e2, 0, 0])  # ~50 diagonals away: float32 still has 2**16 steps across
    check_float32_range(np.zeros((3, 3)))  # a point: nothing to resolve (check_mesh calls it degenerate)


@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_load_mesh_refuses_geometry_out_of_float32_range(spot, tmp_path, suffix):
    from reliefkit import load_mesh, save_mesh

    path = save_mesh(Mesh(spot.vertices * 1e30, spot.faces), tmp_path / f"huge{suffix}")
    with pytest.raises(InputError, match=rf"{path.name} has coordinates up to .* beyond 1e\+15"):
        load_mesh(path)
