"""Small analytic test shapes with exact UVs (grid plane, latitude-longitude sphere)."""

from __future__ import annotations

import numpy as np

from reliefkit.mesh import Mesh


def grid_plane(n: int = 32, size: float = 2.0, z=None) -> Mesh:
    """An n x n-quad square of side ``size`` in z = 0 (or z = z(x, y)), centred at the origin, UV = [0, 1]^2."""
    t = np.linspace(0.0, 1.0, n + 1)
    u, v = np.meshgrid(t, t, indexing="xy")
    x, y = (u - 0.5) * size, (v - 0.5) * size
    zz = np.zeros_like(x) if z is None else z(x, y)
    verts = np.stack([x, y, zz], -1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    uvs = np.stack([u, v], -1).reshape(-1, 2)
    return Mesh(verts, faces, uvs, faces.copy())


def uv_sphere(n_lon: int = 64, n_lat: int = 32, radius: float = 1.0, centre=(0.0, 0.0, 0.0)) -> Mesh:
    """A latitude-longitude sphere, counter-clockwise outward, u = longitude / 2 pi, v = latitude."""
    lon = np.linspace(0.0, 2 * np.pi, n_lon + 1)
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    LON, LAT = np.meshgrid(lon, lat, indexing="xy")
    xyz = np.stack([np.cos(LAT) * np.cos(LON), np.cos(LAT) * np.sin(LON), np.sin(LAT)], -1) * radius
    uv_grid = np.stack([LON / (2 * np.pi), (LAT + np.pi / 2) / np.pi], -1)
    idx = np.arange((n_lat + 1) * (n_lon + 1)).reshape(n_lat + 1, n_lon + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    uv_faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    # weld positions (seam and poles) so normals are smooth across them
    pts = np.round(xyz.reshape(-1, 3), 9)
    uniq, inverse = np.unique(pts, axis=0, return_inverse=True)
    faces = inverse.reshape(-1)[uv_faces]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    verts = uniq.astype(np.float64) + np.asarray(centre, float)
    return Mesh(verts, faces[keep], uv_grid.reshape(-1, 2), uv_faces[keep])
