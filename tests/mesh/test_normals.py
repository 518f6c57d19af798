"""Tests for face and smooth vertex normals (reliefkit.mesh._normals), against libigl."""

from __future__ import annotations

import igl
import numpy as np
import pytest

from reliefkit.mesh import corner_angles, double_areas, face_normals, sphere, vertex_normals


def test_vertex_normals_equal_igl_angle_weighted(spot):
    expected = igl.per_vertex_normals(spot.vertices, spot.faces, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE)
    got = vertex_normals(spot.vertices, spot.faces)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-12)


def test_vertex_normals_differ_from_igl_default_area_weighting(spot):
    # docs/conventions.md: libigl's default (area) weighting differs by degrees; guard against using it
    area = igl.per_vertex_normals(spot.vertices, spot.faces, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    got = vertex_normals(spot.vertices, spot.faces)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", got, area), -1, 1)))
    assert angle.max() > 1.0


def test_vertex_normals_on_seams_ignore_uvs(spot):
    # normals live on the welded mesh: spot's UV seams are no creases, so a vertex on a seam
    # has one normal that agrees with its neighbours as closely as any other vertex's does
    n = vertex_normals(spot.vertices, spot.faces)
    fn = face_normals(spot.vertices, spot.faces)
    cos = np.einsum("ijk,ik->ij", n[spot.faces], fn)
    seam = np.zeros(spot.n_vertices, dtype=bool)
    uv_per_vertex = np.bincount(np.unique(np.stack([spot.faces.ravel(), spot.uv_faces.ravel()], 1), axis=0)[:, 0])
    seam[uv_per_vertex > 1] = True
    assert seam.sum() > 100
    assert np.median(cos[seam[spot.faces]]) > 0.98


def test_vertex_normals_sphere_are_radial():
    mesh = sphere(radius=2.0).tessellate(64, 32)
    n = vertex_normals(mesh.vertices, mesh.faces)
    radial = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", n, radial).min() > 0.999


def test_face_normals_unit_and_degenerate_zero():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 1, 3]])  # second face is collinear
    n = face_normals(v, f)
    np.testing.assert_array_equal(n, [[0, 0, 1], [0, 0, 0]])
    vn = vertex_normals(v, f)
    assert np.isfinite(vn).all()
    np.testing.assert_array_equal(vn[3], [0, 0, 0])  # only on the degenerate face
    # the degenerate face does not spoil its corners on the good face (libigl alone gives them NaN)
    np.testing.assert_allclose(vn[:3], [[0, 0, 1]] * 3, atol=1e-12)


def test_corner_angles_equal_igl_and_sum_to_pi(spot):
    got = corner_angles(spot.vertices, spot.faces)
    np.testing.assert_allclose(got, igl.internal_angles(spot.vertices, spot.faces), atol=1e-10)
    np.testing.assert_allclose(got.sum(axis=1), np.pi, atol=1e-10)


def test_double_areas_equal_igl(spot):
    expected = igl.doublearea(spot.vertices, spot.faces).ravel()
    np.testing.assert_allclose(double_areas(spot.vertices, spot.faces), expected, rtol=1e-12)


@pytest.mark.parametrize("angle_deg", [1e-6, 90.0, 179.9999])
def test_corner_angles_accurate_at_extremes(angle_deg):
    a = np.radians(angle_deg)
    v = np.array([[0, 0, 0], [1, 0, 0], [np.cos(a), np.sin(a), 0]])
    got = corner_angles(v, np.array([[0, 1, 2]]))
    assert got[0, 0] == pytest.approx(a, rel=1e-9)


def test_vertex_normals_equal_libigl_angle_weighting(spot):
    faces = spot.faces.copy()
    faces[:3] = faces[:3, [0, 0, 1]]  # three degenerate faces (a repeated corner) add nothing
    expected = igl.per_vertex_normals(
        spot.vertices, faces[3:].astype(np.int64), igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE
    )
    got = vertex_normals(spot.vertices, faces)
    assert got.dtype == np.float64 and got.shape == spot.vertices.shape
    assert np.abs(got - expected).max() < 1e-12


def test_vertex_normals_of_an_unused_vertex_are_zero():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], float)
    got = vertex_normals(v, np.array([[0, 1, 2]]))
    assert np.array_equal(got, [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 0]])
