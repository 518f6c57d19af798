"""Queries on HIGH: first hits inside a ray window, closest points, smooth normals, occlusion.

Open3D's :class:`~open3d.t.geometry.RaycastingScene` (Embree) does the geometry in
float32; HIGH is translated to its bounding-box centre first so float32 keeps
~1e-7 of the diagonal everywhere. Barycentrics follow Open3D (CONVENTIONS.md):
``primitive_uvs`` (u, v) give P = v0 (1 - u - v) + v1 u + v2 v.

HIGH's normal at a hit is its *smooth* normal (angle-weighted vertex normals of the
welded mesh, interpolated with the hit's barycentrics, then normalised), as
Blender's baker uses for smooth-shaded meshes -- not the face normal that
``cast_rays`` returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh import Mesh, vertex_normals

__all__ = ["HighSurface", "Hits", "frisvad_basis"]

_INVALID = np.uint32(4294967295)


@dataclass(frozen=True, kw_only=True)
class Hits:
    """Result of :meth:`HighSurface.first_hits` for k rays.

    Attributes
    ----------
    hit : ndarray of shape (k,), bool
        A surface was found inside the window.
    t : ndarray of shape (k,), float64
        Distance from the ray origin to the hit, mesh units (inf on a miss).
    face : ndarray of shape (k,), int64
        HIGH face hit (-1 on a miss).
    bary : ndarray of shape (k, 3), float32
        Barycentrics of the hit in that face (zeros on a miss).
    """

    hit: np.ndarray
    t: np.ndarray
    face: np.ndarray
    bary: np.ndarray


def frisvad_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing unit normals ``n`` (k, 3) to orthonormal frames.

    Duff et al. 2017, "Building an Orthonormal Basis, Revisited" (branch-free Frisvad).
    """
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    s = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t, s


class HighSurface:
    """HIGH prepared for ray queries (one Embree scene, built once).

    Parameters
    ----------
    mesh : Mesh
        The detailed mesh; its UVs are not used.
    """

    def __init__(self, mesh: Mesh) -> None:
        import open3d as o3d

        self.mesh = mesh
        lo, hi = mesh.bounds()
        self.center = (lo + hi) / 2.0
        self.normals = vertex_normals(mesh.vertices, mesh.faces).astype(np.float32)
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(mesh.vertices - self.center, dtype=np.float32)),
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(mesh.faces, dtype=np.uint32)),
        )
        self._curvature: np.ndarray | None = None

    def _rays(self, origins: np.ndarray, directions: np.ndarray):
        import open3d as o3d

        rays = np.empty((len(origins), 6), dtype=np.float32)
        rays[:, :3] = origins - self.center
        rays[:, 3:] = directions
        return o3d.core.Tensor.from_numpy(rays)

    def first_hits(self, origins: np.ndarray, directions: np.ndarray, t_max: np.ndarray | float) -> Hits:
        """First surface along each ray within ``[0, t_max]``.

        Parameters
        ----------
        origins, directions : ndarray of shape (k, 3)
            Ray origins (mesh units) and *unit* directions.
        t_max : float or ndarray of shape (k,)
            Length of each ray's window, mesh units.
        """
        out = self.scene.cast_rays(self._rays(origins, directions))
        t = out["t_hit"].numpy()
        prim = out["primitive_ids"].numpy()
        hit = (prim != _INVALID) & (t <= t_max)
        uv = out["primitive_uvs"].numpy()
        # float32 as Embree computed them; (k, 3) in corner order
        bary = np.empty((len(t), 3), dtype=np.float32)
        bary[:, 1:] = uv
        bary[:, 0] = 1.0 - uv[:, 0] - uv[:, 1]
        face = prim.astype(np.int64)
        miss = ~hit
        if miss.any():
            bary[miss] = 0.0
            face[miss] = -1
        return Hits(hit=hit, t=np.where(hit, t.astype(np.float64), np.inf), face=face, bary=bary)

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest point on HIGH to each of ``points`` (k, 3).

        Returns
        -------
        point : ndarray of shape (k, 3), float64
        face : ndarray of shape (k,), int64
        bary : ndarray of shape (k, 3), float64
        """
        import open3d as o3d

        q = o3d.core.Tensor.from_numpy(np.ascontiguousarray(points - self.center, dtype=np.float32))
        out = self.scene.compute_closest_points(q)
        face = out["primitive_ids"].numpy().astype(np.int64)
        uv = out["primitive_uvs"].numpy().astype(np.float64)
        bary = np.stack([1.0 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
        return self.interpolate(self.mesh.vertices, face, bary), face, bary

    def interpolate(self, values: np.ndarray, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Barycentric interpolation of per-vertex ``values`` (n, C) at (face, bary)."""
        f = self.mesh.faces[face]
        return (values[f[:, 0]] * bary[:, :1] + values[f[:, 1]] * bary[:, 1:2]
                + values[f[:, 2]] * bary[:, 2:3])

    def smooth_normals(self, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Unit interpolated vertex normals at (face, bary), shape (k, 3)."""
        n = self.interpolate(self.normals, face, bary.astype(np.float32))
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return n / np.where(length > 0, length, 1.0)

    def curvature(self, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Mean curvature of HIGH at (face, bary), 1 / mesh units, positive where convex.

        Per vertex from the cotangent Laplacian (libigl): H n = -(1/2) M^-1 L x,
        projected on the smooth normal, then interpolated.
        """
        if self._curvature is None:
            import igl
            import scipy.sparse as sp

            v, f = self.mesh.vertices, self.mesh.faces
            lap = igl.cotmatrix(v, f)
            mass = igl.massmatrix(v, f, igl.MASSMATRIX_TYPE_VORONOI)
            area = mass.diagonal()
            inv = sp.diags(np.where(area > 0, 1.0 / np.where(area > 0, area, 1.0), 0.0))
            hn = -0.5 * (inv @ (lap @ v))
            self._curvature = np.einsum("ij,ij->i", hn, self.normals)[:, None]
        return self.interpolate(self._curvature, face, bary)[:, 0]

    def unoccluded(self, points: np.ndarray, normals: np.ndarray, *, n_rays: int, distance: float,
                   rng: np.random.Generator, batch: int = 2_000_000) -> np.ndarray:
        """Ambient occlusion: fraction of cosine-weighted hemisphere rays that escape.

        Parameters
        ----------
        points, normals : ndarray of shape (k, 3)
            Points on HIGH and HIGH's unit normals there.
        n_rays : int
            Rays per point.
        distance : float
            Occluders further than this (mesh units) do not count.
        rng : numpy.random.Generator
            Source of the directions.

        Returns
        -------
        ndarray of shape (k,), float32
            1 = nothing in the way, 0 = fully occluded.
        """
        import open3d as o3d

        k = len(points)
        out = np.zeros(k, dtype=np.float32)
        eps = 1e-5 * float(np.linalg.norm(self.mesh.bounds()[1] - self.mesh.bounds()[0]))
        per = max(1, batch // n_rays)
        for s in range(0, k, per):
            p, n = points[s : s + per], normals[s : s + per]
            t1, t2 = frisvad_basis(n)
            r1 = rng.random((len(p), n_rays))
            phi = 2.0 * np.pi * rng.random((len(p), n_rays))
            # cosine-weighted: the AO integral's cos term becomes the density
            a, b, c = np.sqrt(r1) * np.cos(phi), np.sqrt(r1) * np.sin(phi), np.sqrt(1.0 - r1)
            d = a[..., None] * t1[:, None] + b[..., None] * t2[:, None] + c[..., None] * n[:, None]
            o = np.broadcast_to((p + eps * n)[:, None], d.shape)
            rays = self._rays(o.reshape(-1, 3), d.reshape(-1, 3))
            blocked = self.scene.test_occlusions(rays, tnear=0.0, tfar=float(distance)).numpy()
            out[s : s + per] = 1.0 - blocked.reshape(len(p), n_rays).mean(axis=1)
        return out
