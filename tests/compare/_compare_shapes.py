"""Shapes of the compare tests: the grid plane and the strongly bumped sphere."""

from __future__ import annotations

import numpy as np

from reliefkit.mesh import Mesh, plane, sphere


def grid_plane(n: int = 32, size: float = 2.0, z=None) -> Mesh:
    """An n x n-quad square of side ``size`` in z = 0 (or z = z(x, y)), centred at the origin, UV = [0, 1]^2."""
    mesh = plane(width=size, height=size).tessellate(n, n)
    if z is None:
        return mesh
    v = mesh.vertices.copy()
    v[:, 2] = z(v[:, 0], v[:, 1])
    return mesh.replace(vertices=v)


def bumpy_sphere() -> tuple[Mesh, np.ndarray]:
    """A unit UV sphere (48 x 24 quads) and a 64 x 128 egg-crate height map of 12 x 6 periods in [0, 1]."""
    rows, cols = 64, 128
    r, c = np.mgrid[0:rows, 0:cols]
    height = 0.5 + 0.5 * np.sin(2 * np.pi * 12 * (c + 0.5) / cols) * np.sin(2 * np.pi * 6 * (r + 0.5) / rows)
    return sphere(radius=1.0).tessellate(48, 24), height.astype(np.float32)
