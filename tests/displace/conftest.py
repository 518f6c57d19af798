"""Helpers shared by the displacement tests."""

from __future__ import annotations

import pytest

from reliefkit.displace._adaptive import edge_lengths
from reliefkit.displace._edges import unique_edges


@pytest.fixture(scope="session")
def mesh_edge_lengths():
    """``mesh_edge_lengths(mesh, metric, shape=None)``: every welded edge's length, (e,).

    ``metric`` is ``'length'`` (mesh units) or ``'texels'`` of a ``shape`` (H, W)
    image, as :func:`reliefkit.displace._adaptive.edge_lengths` measures them.
    A fixture rather than a function because test modules cannot import a conftest.
    """

    def lengths(mesh, metric, shape=None):
        edges, ce = unique_edges(mesh.faces, mesh.n_vertices)
        return edge_lengths(mesh, edges, ce, metric=metric, texture_shape=shape)

    return lengths


@pytest.fixture(scope="session")
def numpy_refine():
    """``numpy_refine(v, f, uv, uf, domain, scheme, level)``: uniform subdivision in plain numpy.

    The form ``refine_uniform`` had before its compiled kernels, kept as the
    reference they must match: the same numbering (vertices, faces, edges) and the
    same float steps. Returns (vertices, faces, uvs, uv_faces, domain); ``uv`` may
    carry extra columns (``uv_domain``), interpolated like the UVs.
    """
    import numpy as np

    def four(f, ce, edges, n):
        m, e = len(f), len(edges)
        mid = ce + n
        faces4 = np.stack(
            [f[:, 0], mid[:, 0], mid[:, 2], f[:, 1], mid[:, 1], mid[:, 0], f[:, 2], mid[:, 2], mid[:, 1]], axis=1
        )
        faces4 = np.concatenate([faces4.reshape(m, 3, 3), mid[:, None]], axis=1).reshape(-1, 3)
        start_is_lo = edges[ce, 0] == f
        near_start = 2 * ce + (~start_is_lo)
        near_end = 2 * ce + start_is_lo
        inner = (2 * e + 3 * np.arange(m))[:, None] + np.arange(3)[None, :]
        ce4 = np.stack(
            [
                np.stack([near_start[:, 0], inner[:, 2], near_end[:, 2]], 1),
                np.stack([near_start[:, 1], inner[:, 0], near_end[:, 0]], 1),
                np.stack([near_start[:, 2], inner[:, 1], near_end[:, 1]], 1),
                inner,
            ],
            axis=1,
        ).reshape(-1, 3)
        split = np.stack([edges.ravel(), np.repeat(n + np.arange(e), 2)], axis=1)
        b = np.roll(mid, -1, axis=1)
        interior = np.stack([np.minimum(mid, b).ravel(), np.maximum(mid, b).ravel()], axis=1)
        return faces4, np.concatenate([split, interior]), ce4

    def loop(v, f, edges, ce):
        n, e = len(v), len(edges)
        count = np.bincount(ce.ravel(), minlength=e)
        boundary = count == 1
        opp = np.roll(f, -2, axis=1)
        opp_sum = np.stack([np.bincount(ce.ravel(), weights=v[opp.ravel(), c], minlength=e) for c in range(3)], 1)
        ends = v[edges[:, 0]] + v[edges[:, 1]]
        odd = np.where(boundary[:, None], 0.5 * ends, 0.375 * ends + 0.125 * opp_sum)
        valence = np.bincount(edges.ravel(), minlength=n).astype(np.float64)

        def sums(ed):
            return np.stack(
                [
                    np.bincount(ed[:, 0], weights=v[ed[:, 1], c], minlength=n)
                    + np.bincount(ed[:, 1], weights=v[ed[:, 0], c], minlength=n)
                    for c in range(3)
                ],
                1,
            )

        bnd = edges[boundary]
        beta = np.where(valence == 3, 3.0 / 16.0, 3.0 / (8.0 * np.maximum(valence, 1)))
        even = (1 - valence * beta)[:, None] * v + beta[:, None] * sums(edges)
        on_boundary = np.bincount(bnd.ravel(), minlength=n) > 0
        even = np.where(on_boundary[:, None], 0.75 * v + 0.125 * sums(bnd), even)
        return np.concatenate([even, odd])

    def refine(v, f, uv, uf, domain, scheme, level):
        edges, ce = unique_edges(f, len(v))
        if uf is not None:
            uv_edges, uce = unique_edges(uf, len(uv))
        dom = domain
        for _ in range(level):
            n = len(v)
            if scheme == "loop":
                v = loop(v, f, edges, ce)
            else:
                v = np.concatenate([v, 0.5 * (v[edges[:, 0]] + v[edges[:, 1]])])
            dom = np.concatenate([dom, 0.5 * (dom[edges[:, 0]] + dom[edges[:, 1]])])
            f, edges, ce = four(f, ce, edges, n)
            if uf is not None:
                k = len(uv)
                uv = np.concatenate([uv, 0.5 * (uv[uv_edges[:, 0]] + uv[uv_edges[:, 1]])])
                uf, uv_edges, uce = four(uf, uce, uv_edges, k)
        return v, f, uv, uf, dom

    return refine
