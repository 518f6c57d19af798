"""UV rasterisation: texel-centre coverage, conservative edges, barycentrics, overlaps."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.bake._raster import rasterize, texel_triangles
from reliefkit.textures import texel_centers


def _inside(p, tri):
    """Reference point-in-triangle test by edge functions (either winding)."""

    def edge(a, b):
        return (b[0] - a[0]) * (p[..., 1] - a[1]) - (b[1] - a[1]) * (p[..., 0] - a[0])

    e = np.stack([edge(tri[0], tri[1]), edge(tri[1], tri[2]), edge(tri[2], tri[0])])
    return (e >= 0).all(0) | (e <= 0).all(0)


@pytest.mark.parametrize("winding", [1, -1])
def test_rasterize_covers_texel_centres_inside(winding, rng):
    shape = (37, 53)
    uv = rng.uniform(0.05, 0.95, (1, 3, 2))[:, ::winding]
    tri = texel_triangles(uv, shape)
    frags = rasterize(tri, shape, (0, shape[0]), reach=0.0)
    got = np.zeros(shape[0] * shape[1], bool)
    got[frags.index] = True
    centres = texel_centers(*shape)
    expected = _inside(centres, uv[0])
    assert np.array_equal(got.reshape(shape), expected)


def test_rasterize_barycentrics_reproduce_uv(rng):
    shape = (64, 64)
    uv = rng.uniform(0.0, 1.0, (5, 3, 2))
    frags = rasterize(texel_triangles(uv, shape), shape, (0, 64), reach=0.0)
    r, c = np.divmod(frags.index, 64)
    centre = texel_centers(*shape)[r, c]
    back = np.einsum("kj,kjd->kd", frags.bary, uv[frags.face])
    assert np.allclose(back, centre, atol=1e-12)
    assert np.allclose(frags.bary.sum(1), 1.0)


def test_rasterize_conservative_edge_reaches_half_a_texel(rng):
    shape = (48, 48)
    uv = np.array([[[0.2, 0.2], [0.8, 0.25], [0.45, 0.8]]])
    tri = texel_triangles(uv, shape)
    strict = rasterize(tri, shape, (0, 48), reach=0.0)
    loose = rasterize(tri, shape, (0, 48), reach=0.5)
    assert set(strict.index) < set(loose.index)
    extra = ~np.isin(loose.index, strict.index)
    assert not loose.inside[extra].any()
    # the extra texels' samples sit at the nearest point of the face: on an edge, inside [0, 1]
    assert (loose.bary[extra] >= -1e-12).all() and (loose.bary[extra].min(1) < 1e-9).all()
    r, c = np.divmod(loose.index[extra], 48)
    nearest = np.einsum("kj,jd->kd", loose.bary[extra], tri[0])
    dist = np.hypot(nearest[:, 0] - c, nearest[:, 1] - r)
    assert dist.max() <= 0.5 + 1e-12


def test_rasterize_bands_match_whole_image(spot):
    shape = (96, 80)
    tri = texel_triangles(spot.corner_uvs(), shape)
    whole = rasterize(tri, shape, (0, 96))
    parts = [rasterize(tri, shape, (r0, r0 + 32)) for r0 in (0, 32, 64)]
    index = np.concatenate([p.index + r0 * 80 for p, r0 in zip(parts, (0, 32, 64))])
    face = np.concatenate([p.face for p in parts])
    assert np.array_equal(index, whole.index)
    assert np.array_equal(face, whole.face)


def test_rasterize_counts_overlapping_texels():
    shape = (32, 32)
    a = np.array([[0.1, 0.1], [0.6, 0.1], [0.1, 0.6]])
    uv = np.stack([a, a + 0.2])  # second triangle shifted onto the first
    frags = rasterize(texel_triangles(uv, shape), shape, (0, 32))
    centres = texel_centers(*shape)
    both = _inside(centres, a) & _inside(centres, a + 0.2)
    # strictly-inside overlap: within a texel or so of the analytic intersection
    assert abs(frags.overlap - both.sum()) <= 0.2 * both.sum()
    # and adjacent triangles sharing an edge do not count as overlapping
    quad = np.array([[[0.1, 0.1], [0.9, 0.1], [0.9, 0.9]], [[0.1, 0.1], [0.9, 0.9], [0.1, 0.9]]])
    assert rasterize(texel_triangles(quad, shape), shape, (0, 32)).overlap == 0


def test_rasterize_jitter_offsets_move_the_sample():
    shape = (16, 16)
    uv = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    offsets = np.full((16, 16, 2), 0.25)
    frags = rasterize(texel_triangles(uv, shape), shape, (0, 16), offsets=offsets, reach=0.0)
    r, c = np.divmod(frags.index, 16)
    back = np.einsum("kj,kjd->kd", frags.bary, uv[frags.face])
    assert np.allclose(back[:, 0], (c + 0.75) / 16)
    assert np.allclose(back[:, 1], 1 - (r + 0.75) / 16)
