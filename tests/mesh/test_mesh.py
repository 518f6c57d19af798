"""The Mesh value: read-only arrays, derived data computed once and kept."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.mesh import Mesh, load_mesh, tangents, vertex_normals


def test_mesh_arrays_are_read_only_and_the_callers_stay_writable():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    f = np.array([[0, 1, 2]])
    mesh = Mesh(v, f)
    with pytest.raises(ValueError, match="read-only"):
        mesh.vertices[0, 0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        mesh.faces[0, 0] = 1
    v[0, 0] = 2.0  # the caller's own array is not frozen by being given to a mesh
    moved = mesh.replace(vertices=mesh.vertices + 1.0)  # a change is a new mesh
    assert moved.vertices[0, 0] == mesh.vertices[0, 0] + 1.0


def test_mesh_normals_and_tangents_are_computed_once_and_match_the_functions(spot_path):
    spot = load_mesh(spot_path)
    assert spot.normals is spot.normals  # kept, not recomputed
    np.testing.assert_array_equal(spot.normals, vertex_normals(spot.vertices, spot.faces))
    np.testing.assert_array_equal(spot.corner_tangents, tangents(spot))
    assert not spot.normals.flags.writeable and not spot.corner_tangents.flags.writeable


def test_keep_normals_is_what_normals_returns_and_checks_its_shape():
    import numpy as np
    import pytest

    from reliefkit.errors import InputError
    from reliefkit.mesh import Mesh

    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    mesh = Mesh(v, np.array([[0, 1, 2]]))
    assert mesh.cached_normals is None
    mine = np.tile([0.0, 0.0, 1.0], (3, 1))
    mesh.keep_normals(mine)
    assert mesh.normals is mesh.cached_normals
    assert np.array_equal(mesh.normals, mine) and not mesh.normals.flags.writeable
    assert mine.flags.writeable  # the caller's array is not frozen: a copy is kept
    with pytest.raises(InputError, match="shape"):
        Mesh(v, np.array([[0, 1, 2]])).keep_normals(np.zeros((2, 3)))
