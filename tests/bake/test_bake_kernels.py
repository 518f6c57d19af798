"""Tests of the compiled bake kernels against plain numpy / libigl formulations of the same quantities."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.bake import _kernels
from reliefkit.bake._bake import _Low, _Prefetch, encode_tangent
from reliefkit.bake._high import HighSurface
from reliefkit.bake._raster import Triangles, rasterize, texel_triangles
from reliefkit.errors import InputError
from reliefkit.mesh import Mesh, vertex_normals


def _numpy_rays(table, face, bary, front, cage):
    values = np.einsum("kj,kjc->kc", bary.astype(np.float64), table[face].astype(np.float64))
    p, n = values[:, :3], values[:, 3:6]
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    if cage is None:
        return values, np.concatenate([p + front * n, -n], axis=1), np.full(len(face), front)
    c = values[:, cage : cage + 3]
    d = p - c
    dist = np.linalg.norm(d, axis=1)
    flat = dist <= 1e-12
    direction = np.where(flat[:, None], -n, d / np.where(flat, 1.0, dist)[:, None])
    return values, np.concatenate([c, direction], axis=1), dist


@pytest.mark.parametrize("with_cage", [False, True])
def test_low_rays_equal_numpy_interpolation(spot, rng, with_cage):
    cage = None
    if with_cage:
        moved = spot.vertices + 0.02 * vertex_normals(spot.vertices, spot.faces)
        moved[spot.faces[0]] = spot.vertices[spot.faces[0]]  # the cage touches LOW on face 0: rays along -n
        cage = Mesh(vertices=moved, faces=spot.faces)
    low = _Low(spot, cage, center=np.zeros(3), tangent=True)
    k = 4000
    face = rng.integers(0, spot.n_faces, k)
    face[:10] = 0
    bary = rng.dirichlet([1, 1, 1], k).astype(np.float32)
    values, rays, reach = low.rays(face, bary, 0.03)
    want_values, want_rays, want_reach = _numpy_rays(
        low.table, face, bary, 0.03, None if cage is None else low.cage.start
    )
    assert values.dtype == rays.dtype == reach.dtype == np.float32
    assert np.allclose(values, want_values, atol=1e-6)
    assert np.allclose(rays, want_rays, atol=1e-5)
    assert np.allclose(reach, want_reach, atol=1e-6)


def test_shade_normals_equal_hit_normals_then_encoding(spot, rng):
    surface = HighSurface(spot)
    k = 3000
    face = rng.integers(0, spot.n_faces, k).astype(np.uint32)
    uv = rng.dirichlet([1, 1, 1], k)[:, 1:].astype(np.float32)
    values = rng.normal(size=(k, 10)).astype(np.float32)
    values[:, 9] = rng.choice([-1.0, 1.0], k)
    idx = rng.permutation(2 * k)[:k]
    n_high = surface.hit_normals(face, uv, unit=False)
    for tangent_col, expected in (
        (6, encode_tangent(n_high, values[:, 6:10], values[:, 3:6])),
        (-1, n_high / np.linalg.norm(n_high, axis=1, keepdims=True)),
    ):
        acc = np.full((2 * k, 3), 7.0, np.float32)
        _kernels.shade_normals(acc, idx, surface.faces, surface.normals, face, uv, values, tangent_col, 1e-6, True)
        assert np.allclose(acc[idx], expected, atol=1e-5)  # float32 throughout, frames far from orthogonal
        untouched = np.setdiff1d(np.arange(2 * k), idx)
        assert (acc[untouched] == 7.0).all()
        _kernels.shade_normals(acc, idx, surface.faces, surface.normals, face, uv, values, tangent_col, 1e-6, False)
        assert np.allclose(acc[idx], 2.0 * expected, atol=2e-5)  # the second sample adds


@pytest.mark.parametrize("jitter", [False, True])
def test_prefetch_equals_rasterize_and_vertex_normals(spot, jitter):
    surface = HighSurface(spot, normals=False)
    shape = (64, 80)
    triangles = Triangles(texel_triangles(spot.corner_uvs(), shape))
    offsets = np.random.default_rng(1).uniform(-0.5, 0.5, (30, 80, 2)).astype(np.float32) if jitter else None
    prefetch = _Prefetch(surface, triangles, shape, (10, 40), offsets)
    prefetch.start_and_wait()
    assert prefetch.started[0] == 1
    normals, frags = prefetch.result()
    assert np.array_equal(normals, vertex_normals(spot.vertices, spot.faces).astype(np.float32))
    want = rasterize(triangles, shape, (10, 40), offsets=offsets)
    for name in ("index", "face", "bary", "inside"):
        assert np.array_equal(getattr(frags, name), getattr(want, name)), name
    assert frags.overlap == want.overlap


def test_prefetch_reraises_in_the_callers_thread(spot):
    surface = HighSurface(spot, normals=False)
    triangles = Triangles(texel_triangles(spot.corner_uvs(), (16, 16)))
    bad = _Prefetch(surface, triangles, (16, 16), (0, 16), np.zeros((8, 16, 2), np.float32))  # 8 rows, not 16
    bad.start_and_wait()
    with pytest.raises(ValueError, match=r"offsets must have shape \(rows, W, 2\) = \(16, 16, 2\)"):
        bad.result()
    with pytest.raises(RuntimeError, match="set_normals"):
        _ = surface.normals


def test_kernels_refuse_indices_out_of_range(spot):
    # the kernels do not bounds-check: their wrappers must, or a miss (face 2^32 - 1) would read anywhere
    surface = HighSurface(spot)
    miss = np.array([4294967295], np.uint32)
    with pytest.raises(IndexError, match="HIGH face index out of range"):
        surface.hit_normals(miss, np.zeros((1, 2), np.float32))
    acc = np.zeros((4, 3), np.float32)
    with pytest.raises(IndexError, match="texel index out of range"):
        _kernels.shade_normals(
            acc,
            np.array([4]),
            surface.faces,
            surface.normals,
            np.array([0], np.uint32),
            np.zeros((1, 2), np.float32),
            np.zeros((1, 10), np.float32),
            6,
            1e-6,
            True,
        )
    with pytest.raises(InputError, match="faces index vertices 0..9"):
        vertex_normals(spot.vertices[:10], spot.faces)
    low = _Low(spot, None, center=np.zeros(3), tangent=False)
    with pytest.raises(IndexError, match="LOW face index out of range"):
        low.rays(np.array([spot.n_faces]), np.full((1, 3), 1 / 3, np.float32), 0.01)


def test_ao_rays_are_the_rotated_hammersley_set_on_the_cosine_hemisphere(rng):
    k, n = 200, 16
    normals = rng.normal(size=(k, 3))
    normals[:3] = [[0, 0, 1], [0, 0, -1], [1, 0, 0]]  # both poles of the Frisvad basis
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = rng.normal(size=(k, 3)).astype(np.float32)
    u1, u2 = rng.random(k), rng.random(k)
    base_u = (np.arange(n) + 0.5) / n
    base_v = np.array([int(f"{j:04b}"[::-1], 2) / 16 for j in range(n)])  # base-2 radical inverse
    rays = _kernels.ao_rays(points, normals, u1, u2, base_u, base_v, 1e-4).reshape(k, n, 6)
    d = rays[..., 3:].astype(np.float64)
    assert np.allclose(np.linalg.norm(d, axis=2), 1.0, atol=1e-6)
    cos = np.einsum("knc,kc->kn", d, normals)
    r1 = (base_u + u1[:, None]) % 1.0
    assert np.allclose(cos, np.sqrt(1.0 - r1), atol=1e-6)  # cosine-weighted: cos(theta) = sqrt(1 - r1)
    # the azimuth: the tangent-plane part turns by 2 pi (base_v + u2) around the normal
    phi = 2 * np.pi * ((base_v + u2[:, None]) % 1.0)
    flat = d - cos[..., None] * normals[:, None]
    turn = np.einsum("knc,knc->kn", flat[:, 1:], flat[:, :1])  # against ray 0 of each point
    expected = np.sqrt(r1[:, 1:] * r1[:, :1]) * np.cos(phi[:, 1:] - phi[:, :1])
    assert np.allclose(turn, expected, atol=1e-5)
    assert np.allclose(rays[..., :3], points[:, None] + 1e-4 * normals[:, None], atol=1e-6)
