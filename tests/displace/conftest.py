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
