"""Uniform subdivision: against libigl, UV seams carried, topology kept."""

from __future__ import annotations

import igl
import numpy as np
import pytest
from scipy.spatial import cKDTree

from reliefkit.displace import refine_uniform, subdivide
from reliefkit.errors import InputError
from reliefkit.mesh import Mesh, is_watertight


def _same_point_sets(a: np.ndarray, b: np.ndarray) -> float:
    assert a.shape == b.shape
    d, _ = cKDTree(b).query(a)
    return float(d.max())


@pytest.mark.parametrize("level", [1, 2, 3])
def test_refine_uniform_loop_matches_igl_loop(spot, level):
    # igl.loop uses Warren's weights, as we do: the vertex sets must coincide
    ref_v, ref_f = igl.loop(spot.vertices, spot.faces, level)
    ours = refine_uniform(spot, np.zeros((spot.n_vertices, 0)), scheme="loop", level=level).mesh
    assert ours.n_faces == len(ref_f) == spot.n_faces * 4**level
    assert _same_point_sets(ours.vertices, ref_v) < 1e-12


@pytest.mark.parametrize("level", [1, 3])
def test_refine_uniform_midpoint_matches_igl_upsample_positions_and_uvs(spot, level):
    ref_v, _ = igl.upsample(spot.vertices, spot.faces, level)
    ref_uv, _ = igl.upsample(spot.uvs, spot.uv_faces, level)
    ours = refine_uniform(spot, np.zeros((spot.n_vertices, 0)), scheme="midpoint", level=level).mesh
    assert _same_point_sets(ours.vertices, ref_v) < 1e-12
    assert len(ours.uvs) == len(ref_uv)
    assert _same_point_sets(ours.uvs, ref_uv) < 1e-12


def test_refine_uniform_corner_uvs_follow_positions(spot):
    # Each refined corner's UV must be the LOW-face-affine image of its position:
    # carry LOW positions as the domain and compare per refined corner through the
    # parent face's affine map (uv -> position), which seams make discontinuous.
    r = refine_uniform(spot, spot.vertices.copy(), scheme="midpoint", level=2)
    np.testing.assert_allclose(r.domain, r.mesh.vertices, atol=1e-12)
    parent = np.repeat(np.arange(spot.n_faces), 16)  # _four keeps children contiguous per parent
    p = spot.corners()[parent]  # (M, 3, 3) parent corner positions
    t = spot.corner_uvs()[parent]  # (M, 3, 2)
    uv = r.mesh.corner_uvs()  # (M, 3, 2)
    # barycentrics of each child corner's uv in the parent's uv triangle
    a = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], axis=-1)  # (M, 2, 2)
    rhs = uv - t[:, :1]
    w = np.linalg.solve(a[:, None], rhs[..., None])[..., 0]  # (M, 3, 2)
    pos = p[:, :1] + w[..., :1] * (p[:, 1:2] - p[:, :1]) + w[..., 1:] * (p[:, 2:3] - p[:, :1])
    np.testing.assert_allclose(pos, r.mesh.corners(), atol=1e-9)


@pytest.mark.parametrize("scheme", ["loop", "midpoint"])
def test_refine_uniform_seams_stay_closed(spot, scheme):
    m = refine_uniform(spot, np.zeros((spot.n_vertices, 0)), scheme=scheme, level=2).mesh
    assert is_watertight(m.faces)
    # seams kept: more distinct UVs than positions, as in the input
    assert len(m.uvs) > m.n_vertices
    assert len(spot.uvs) - spot.n_vertices < len(m.uvs) - m.n_vertices
    # Euler characteristic unchanged (genus 0 cow): V - E + F = 2
    e = 3 * m.n_faces // 2
    assert m.n_vertices - e + m.n_faces == spot.n_vertices - 3 * spot.n_faces // 2 + spot.n_faces


def _signed_volume(m: Mesh) -> float:
    p = m.corners()
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6)


@pytest.mark.parametrize("scheme", ["loop", "midpoint"])
def test_refine_uniform_keeps_orientation(spot, scheme):
    # CCW-outward faces give a positive enclosed volume; Loop shrinks it slightly
    m = refine_uniform(spot, np.zeros((spot.n_vertices, 0)), scheme=scheme, level=2).mesh
    v0, v1 = _signed_volume(spot), _signed_volume(m)
    assert v0 > 0
    if scheme == "midpoint":
        assert v1 == pytest.approx(v0, rel=1e-9)
    else:
        assert 0.9 * v0 < v1 < v0


def test_refine_uniform_domain_is_linear_for_loop(spot):
    # the domain (LOW attributes) is interpolated linearly whatever moves the positions
    lin = refine_uniform(spot, spot.vertices.copy(), scheme="midpoint", level=2)
    loop = refine_uniform(spot, spot.vertices.copy(), scheme="loop", level=2)
    np.testing.assert_allclose(loop.domain, lin.domain, atol=1e-12)
    assert np.abs(loop.mesh.vertices - lin.mesh.vertices).max() > 1e-4


def test_refine_uniform_loop_boundary_rules():
    # an open square (two triangles): Loop's boundary rule keeps the boundary curve planar
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    m = refine_uniform(Mesh(v, f), np.zeros((4, 0)), scheme="loop", level=2).mesh
    ref_v, _ = igl.loop(v, f, 2)
    assert _same_point_sets(m.vertices, ref_v) < 1e-12
    np.testing.assert_allclose(m.vertices[:, 2], 0.0)


def test_refine_uniform_nonmanifold_loop_raises():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # edge (0, 1) in three faces
    with pytest.raises(InputError, match="manifold"):
        refine_uniform(Mesh(v, f), np.zeros((5, 0)), scheme="loop", level=1)


def test_subdivide_requires_one_mode(spot):
    with pytest.raises(InputError):
        subdivide(spot, level=1, max_edge=0.1)
    with pytest.raises(InputError):
        subdivide(spot)


def test_subdivide_refuses_a_level_above_the_face_limit_before_any_work(spot):
    import tracemalloc

    from reliefkit.displace import MAX_FACES

    # spot has 5,856 faces: level 9 would make 5,856 x 4^9 = 1,535,115,264 (about 190 GB with UVs)
    tracemalloc.start()
    try:
        with pytest.raises(InputError) as info:
            subdivide(spot, level=9)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert str(info.value) == (
        f"level 9 would make 1,535,115,264 faces (5,856 x 4^9), above the limit of "
        f"{MAX_FACES:,}: lower --level or use adaptive --max-edge"
    )
    assert peak < 1 << 20  # nothing was split: one level alone would allocate tens of MB


def test_subdivide_max_faces_is_the_limit_for_level_and_smooth_levels(spot):
    assert subdivide(spot, level=2, max_faces=16 * spot.n_faces).n_faces == 16 * spot.n_faces
    with pytest.raises(
        InputError, match=r"level 2 would make 93,696 faces \(5,856 x 4\^2\), above the limit of 93,695"
    ):
        subdivide(spot, level=2, max_faces=16 * spot.n_faces - 1)
    with pytest.raises(InputError, match=r"smooth_levels 12 would make .* faces .*: lower smooth_levels"):
        subdivide(spot, max_edge="2%", smooth_levels=12)
