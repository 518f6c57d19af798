"""Tests for the parametric primitives (reliefkit.mesh._primitives).

The central one is the classic worked example: a texture on a quarter cylinder
of radius r and height h with M_T u = s pi/2, v = t h; from a ray-cast hit point
(x, y, z) one recovers u = acos(x / r), v = z and s = 2u/pi, t = v/h.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.mesh import (
    ParametricSurface,
    cylinder,
    face_normals,
    is_watertight,
    plane,
    quarter_cylinder,
    sphere,
    torus,
    weld,
)
from reliefkit.textures import TextureTransform

SURFACES = {
    "plane": plane(width=2.0, height=3.0),
    "cylinder": cylinder(radius=0.5, height=2.0),
    "quarter_cylinder": quarter_cylinder(radius=1.5, height=2.0),
    "sphere": sphere(radius=0.7),
    "torus": torus(major_radius=1.0, minor_radius=0.3),
}
CLOSED = ("sphere", "torus")


def _barycentric_uv(mesh, prim_ids, bary):
    """UV at a hit from Open3D's primitive_uvs: P = v0 (1 - a - b) + v1 a + v2 b (docs/conventions.md)."""
    corner = mesh.corner_uvs()[prim_ids]
    a, b = bary[:, :1], bary[:, 1:2]
    return corner[:, 0] * (1 - a - b) + corner[:, 1] * a + corner[:, 2] * b


def _cast(mesh, origins, directions):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh.vertices.astype(np.float32), mesh.faces.astype(np.uint32))
    rays = o3d.core.Tensor(np.hstack([origins, directions]).astype(np.float32))
    hit = scene.cast_rays(rays)
    t = hit["t_hit"].numpy()
    assert np.isfinite(t).all(), "every ray aimed at the surface must hit it"
    points = origins + t[:, None] * directions
    return points, hit["primitive_ids"].numpy().astype(np.int64), hit["primitive_uvs"].numpy().astype(np.float64)


def test_quarter_cylinder_transform_is_seed_m_t():
    r, h = 1.5, 2.0
    surf = quarter_cylinder(radius=r, height=h)
    assert surf.transform == TextureTransform.scale(math.pi / 2, h)
    st = np.array([[0.0, 0.0], [1.0, 1.0], [0.5, 0.25]])
    np.testing.assert_allclose(surf.transform.to_surface(st), [[0, 0], [math.pi / 2, h], [math.pi / 4, h / 4]])
    # M_T^-1: s = 2u/pi, t = v/h
    uv = np.array([[0.3, 1.1], [1.2, 0.4]])
    np.testing.assert_allclose(surf.transform.to_texture(uv), np.stack([2 * uv[:, 0] / math.pi, uv[:, 1] / h], 1))


def test_quarter_cylinder_seed_example_by_ray_casting():
    """Seed's worked example with real Open3D ray casting against the tessellated quarter cylinder."""
    r, h, nu, nv = 1.5, 2.0, 48, 8
    surf = quarter_cylinder(radius=r, height=h)
    mesh = surf.tessellate(nu, nv)
    rng = np.random.default_rng(2024)
    n = 500
    phi = rng.uniform(0.05, math.pi / 2 - 0.05, n)
    z = rng.uniform(0.02 * h, 0.98 * h, n)
    origins = np.stack([3 * r * np.cos(phi), 3 * r * np.sin(phi), z], axis=1)
    directions = np.stack([-np.cos(phi), -np.sin(phi), np.zeros(n)], axis=1)  # towards the axis
    points, prim, bary = _cast(mesh, origins, directions)
    mesh_st = _barycentric_uv(mesh, prim, bary)

    # the inverse maps M_VP^-1 and M_T^-1
    u = np.arccos(np.clip(points[:, 0] / r, -1, 1))
    v = points[:, 2]
    seed_st = np.stack([2 * u / math.pi, v / h], axis=1)

    # t is linear along z: exact up to Open3D's float32 arithmetic
    np.testing.assert_allclose(seed_st[:, 1], mesh_st[:, 1], atol=1e-5)
    # s: a hit lies on a chord, inside the circle, so acos(x / r) is off by the chord sag:
    # at most one tessellation step 1/nu in s, and mostly far less
    ds = np.abs(seed_st[:, 0] - mesh_st[:, 0])
    assert ds.max() < 1.0 / nu
    assert np.median(ds) < 0.05 / nu
    # parameters() uses atan2, the exact angle of the chord point; along a chord it departs
    # from the linear UV interpolation by O(step^3) only
    step = (math.pi / 2) / nu
    exact = surf.texture_coordinates(points)
    assert np.abs(exact[:, 0] - mesh_st[:, 0]).max() < step**3 / (math.pi / 2)
    np.testing.assert_allclose(exact[:, 1], mesh_st[:, 1], atol=1e-5)


def test_quarter_cylinder_vertices_carry_exact_st():
    r, h = 1.5, 2.0
    surf = quarter_cylinder(radius=r, height=h)
    mesh = surf.tessellate(12, 5)
    # at the vertices the textbook formulas are exact: u = acos(x/r), v = z, s = 2u/pi, t = v/h
    p = mesh.vertices[mesh.faces].reshape(-1, 3)
    st = mesh.corner_uvs().reshape(-1, 2)
    seed_st = np.stack([2 * np.arccos(np.clip(p[:, 0] / r, -1, 1)) / math.pi, p[:, 2] / h], axis=1)
    np.testing.assert_allclose(seed_st, st, atol=1e-7)
    assert st.min() == 0.0 and st.max() == 1.0


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_tessellate_uvs_are_inverse_transform_of_parameters(name):
    surf = SURFACES[name]
    mesh = surf.tessellate(16, 8)
    p = mesh.corners().reshape(-1, 3)
    st = mesh.corner_uvs().reshape(-1, 2)
    got = surf.texture_coordinates(p)
    diff = np.abs(got - st)
    # on a seam the same point has s = 0 on one side and s = 1 on the other; poles have any s
    wrapped = np.minimum(diff, np.abs(1 - diff))
    if name == "sphere":
        at_pole = np.isin(st[:, 1], (0.0, 1.0))
        wrapped[at_pole, 0] = 0
    assert wrapped.max() < 1e-9


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_tessellate_outward_ccw_and_welded(name):
    surf = SURFACES[name]
    mesh = surf.tessellate(24, 12)
    # welded: no two vertices at the same position
    assert len(weld(mesh.vertices)[0]) == mesh.n_vertices
    # CCW outward: face normals agree with the analytic normal at the face centre
    centre_st = mesh.corner_uvs().mean(axis=1)
    uv = surf.transform.to_surface(centre_st)
    n = surf.normal(uv[:, 0], uv[:, 1])
    cos = np.einsum("ij,ij->i", face_normals(mesh.vertices, mesh.faces), n)
    assert cos.min() > 0.9


@pytest.mark.parametrize("name", CLOSED)
def test_tessellate_closed_is_watertight(name):
    mesh = SURFACES[name].tessellate(20, 10)
    assert is_watertight(mesh.faces)
    # Euler characteristic: sphere 2, torus 0
    edges = {tuple(sorted(e)) for f in mesh.faces.tolist() for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    chi = mesh.n_vertices - len(edges) + mesh.n_faces
    assert chi == (2 if name == "sphere" else 0)


def test_tessellate_counts_and_seams():
    nu, nv = 10, 6
    sph = sphere().tessellate(nu, nv)
    # (nv - 1) rings of nu vertices plus two poles; two triangles per quad minus one per pole quad
    assert sph.n_vertices == (nv - 1) * nu + 2
    assert sph.n_faces == 2 * nu * nv - 2 * nu
    assert len(sph.uvs) == (nu + 1) * (nv + 1)  # UVs stay split at the seam and the poles
    tor = torus().tessellate(nu, nv)
    assert tor.n_vertices == nu * nv and tor.n_faces == 2 * nu * nv
    cyl = cylinder().tessellate(nu, nv)
    assert cyl.n_vertices == nu * (nv + 1) and not is_watertight(cyl.faces)


def test_sphere_area_and_volume_converge():
    r = 0.7
    mesh = sphere(radius=r).tessellate(128, 64)
    p = mesh.corners()
    volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6
    assert volume == pytest.approx(4 / 3 * math.pi * r**3, rel=2e-3)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices, axis=1), r, atol=1e-12)


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_normal_matches_tangent_cross_product(name):
    """n = P_u x P_v / |P_u x P_v| by central differences (N = P_u x P_v)."""
    surf = SURFACES[name]
    rng = np.random.default_rng(4)
    (u0, u1), (v0, v1) = surf.domain
    u = rng.uniform(u0 + 0.1 * (u1 - u0), u1 - 0.1 * (u1 - u0), 50)
    v = rng.uniform(v0 + 0.1 * (v1 - v0), v1 - 0.1 * (v1 - v0), 50)
    e = 1e-6
    pu = (surf.position(u + e, v) - surf.position(u - e, v)) / (2 * e)
    pv = (surf.position(u, v + e) - surf.position(u, v - e)) / (2 * e)
    n = np.cross(pu, pv)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(n, surf.normal(u, v), atol=1e-6)
    # and parameters() inverts position()
    np.testing.assert_allclose(surf.parameters(surf.position(u, v)), np.stack([u, v], 1), atol=1e-9)


def test_surface_point_round_trip():
    surf = SURFACES["torus"]
    st = np.random.default_rng(8).random((30, 2))
    np.testing.assert_allclose(surf.texture_coordinates(surf.surface_point(st)), st, atol=1e-9)


def test_surfaces_are_frozen_dataclasses():
    surf = sphere(radius=2.0)
    assert isinstance(surf, ParametricSurface)
    with pytest.raises(AttributeError):
        surf.radius = 3.0


@pytest.mark.parametrize(
    "make",
    [
        lambda: sphere(radius=0),
        lambda: torus(major_radius=1.0, minor_radius=1.0),
        lambda: cylinder(angle=7.0),
        lambda: plane(width=-1),
        lambda: sphere().tessellate(2, 4),
        lambda: torus().tessellate(8, 2),
        lambda: plane().tessellate(0, 1),
    ],
)
def test_primitives_bad_input_raises(make):
    with pytest.raises(InputError):
        make()
