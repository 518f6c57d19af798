"""The grid plane of the compare tests: reliefkit's plane primitive, optionally lifted to z = z(x, y)."""

from __future__ import annotations

from reliefkit.mesh import Mesh, plane


def grid_plane(n: int = 32, size: float = 2.0, z=None) -> Mesh:
    """An n x n-quad square of side ``size`` in z = 0 (or z = z(x, y)), centred at the origin, UV = [0, 1]^2."""
    mesh = plane(width=size, height=size).tessellate(n, n)
    if z is None:
        return mesh
    v = mesh.vertices.copy()
    v[:, 2] = z(v[:, 0], v[:, 1])
    return mesh.replace(vertices=v)
