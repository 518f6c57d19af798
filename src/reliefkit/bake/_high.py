"""Queries on HIGH: first hits, closest points, smooth normals at hits, curvature, occlusion.

Open3D's :class:`~open3d.t.geometry.RaycastingScene` (Embree) does the geometry in
float32; HIGH is translated to its bounding-box centre first so float32 keeps
~1e-7 of the diagonal everywhere. Barycentrics follow Open3D (docs/conventions.md):
``primitive_uvs`` (u, v) give P = v0 (1 - u - v) + v1 u + v2 v.

HIGH's normal at a hit is its *smooth* normal (angle-weighted vertex normals of the
welded mesh -- libigl's weighting, :func:`reliefkit.mesh.vertex_normals`, whose
kernel the bake runs beside the BVH build -- interpolated with the hit's barycentrics,
then normalised), as
Blender's baker uses for smooth-shaded meshes -- not the face normal that
``cast_rays`` returns.
"""

from __future__ import annotations

import numpy as np

from ..mesh import Mesh, vertex_normals
from . import _kernels

__all__ = ["HighSurface"]


class HighSurface:
    """HIGH prepared for ray queries (one Embree scene, built once).

    Parameters
    ----------
    mesh : Mesh
        The detailed mesh; its UVs are not used.
    """

    def __init__(self, mesh: Mesh, *, normals: bool = True) -> None:
        import open3d as o3d

        self.mesh = mesh
        lo, hi = mesh.bounds()
        self.center = (lo + hi) / 2.0
        # int32 corners: half the gather traffic of int64 when looking up hit faces
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int32)
        self._normals: np.ndarray | None = (
            vertex_normals(mesh.vertices, self.faces).astype(np.float32) if normals else None
        )
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(mesh.vertices - self.center, dtype=np.float32)),
            o3d.core.Tensor.from_numpy(self.faces.view(np.uint32)),
        )
        self._curvature: np.ndarray | None = None
        self._diagonal = float(np.linalg.norm(hi - lo))
        #: +1 where HIGH's faces are counter-clockwise seen from outside (docs/conventions.md), -1 for a
        #: HIGH wound inside out; the bake's probe sets it (:meth:`cast_nearest` reads it)
        self.orientation = 1

    @property
    def normals(self) -> np.ndarray:
        """HIGH's unit vertex normals (n, 3) float32: angle-weighted, as ``reliefkit.mesh.vertex_normals``."""
        if self._normals is None:
            raise RuntimeError("HighSurface made with normals=False: set_normals() first")
        return self._normals

    def set_normals(self, normals: np.ndarray) -> None:
        """Give the vertex normals computed elsewhere (the bake computes them during the BVH build)."""
        self._normals = normals

    def cast(self, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bare first hits of rays ``(k, 6)`` float32 (origin relative to :attr:`center`, unit direction).

        Returns
        -------
        t : ndarray of shape (k,), float32
            Distance to the first hit (inf on a miss).
        face : ndarray of shape (k,), uint32
            HIGH face hit (4294967295 on a miss).
        uv : ndarray of shape (k, 2), float32
            Open3D's barycentrics (u, v) of the hit.
        """
        import open3d as o3d

        out = self.scene.cast_rays(o3d.core.Tensor.from_numpy(rays))
        return out["t_hit"].numpy(), out["primitive_ids"].numpy(), out["primitive_uvs"].numpy()

    def cast_nearest(
        self, rays: np.ndarray, target: np.ndarray | float, limit: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Of the hits on the front of HIGH with ``t <= limit``, the one whose ``t`` is closest to ``target``.

        Same arguments and results as :meth:`cast` (``target`` and ``limit`` are
        scalars or one value per ray). A hit is on the front when its face's normal
        (its winding, times :attr:`orientation`) points against the ray, i.e. the way
        LOW's normal points: the surface LOW stands for. The back of a face is the
        other side of a thin part of HIGH (an eyelid, a tooth, an ear) or where the ray
        leaves HIGH; taken, it reads that side's normal, which points into LOW's surface.
        A ray whose window holds only backs of faces finds no surface: it is a miss
        (t inf, face 4294967295), for the bake's ``miss`` rule.

        Every intersection along the rays comes from Open3D's ``list_intersections``
        and the choice is vectorised (one sort). Where the nearest front hit is the
        first hit in the window (ties go to the first, and so do hits within 1e-5
        of HIGH's diagonal of it), the result is :meth:`cast`'s, bit for bit
        (``list_intersections`` can differ from ``cast_rays`` in the last bits of
        ``t``), so this equals the first hit wherever the two agree.
        ``list_intersections`` has no far limit: the cost grows with the number of
        HIGH layers each whole ray crosses. A ray whose listed hits all lie beyond
        ``limit`` keeps :meth:`cast`'s first hit (the caller's window test rejects
        it, as for a first-hit bake).
        """
        import open3d as o3d

        t, face, uv = self.cast(rays)
        k = len(rays)
        out = self.scene.list_intersections(o3d.core.Tensor.from_numpy(rays))
        ids = out["ray_ids"].numpy().astype(np.intp)
        t_all = out["t_hit"].numpy()
        target = np.broadcast_to(np.asarray(target, np.float32), (k,))
        limit = np.broadcast_to(np.asarray(limit, np.float32), (k,))
        inside = np.flatnonzero(t_all <= limit[ids])
        if len(inside) == 0:
            return t, face, uv
        prim = out["primitive_ids"].numpy()
        ids, t_in = ids[inside], t_all[inside]
        front = _kernels.front_facing(self.mesh.vertices, self.faces, prim[inside], ids, rays, self.orientation)
        score = np.abs(target[ids] - t_in)
        # by ray, then front before back, then nearest the target, then first
        order = np.lexsort((t_in, score, ~front, ids))
        ids_sorted = ids[order]
        starts = np.flatnonzero(np.r_[True, ids_sorted[1:] != ids_sorted[:-1]])
        t_first = np.minimum.reduceat(t_in[order], starts)  # the first hit in the window, front or back
        pick = order[starts]
        rid_all = ids_sorted[starts]
        t, face, uv = t.copy(), face.copy(), uv.copy()
        # only backs of faces in the window: no surface facing LOW
        back = ~front[pick]
        t[rid_all[back]] = np.inf
        face[rid_all[back]] = _kernels.MISS
        # the nearest front hit is not the first: take it from the list. Within 1e-5 of the diagonal of the
        # first it counts as the first (a hit on an edge or vertex is listed once per face, t a few ulps apart)
        later = ~back & (t_in[pick] > t_first + np.float32(1e-5 * self._diagonal))
        rid, best = rid_all[later], inside[pick[later]]
        if len(rid):
            t[rid] = t_all[best]
            face[rid] = prim[best]
            uv[rid] = out["primitive_uvs"].numpy()[best]
        return t, face, uv

    def hit_normals(self, face: np.ndarray, uv: np.ndarray, *, unit: bool = True) -> np.ndarray:
        """Smooth normals at hits given as Open3D's (face, (u, v)), shape (k, 3), float32.

        Unit length, or with ``unit=False`` the bare interpolation of the unit vertex
        normals (for a consumer that normalises anyway).
        """
        return _kernels.hit_normals(self.faces, self.normals, face, uv, unit)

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
        return values[f[:, 0]] * bary[:, :1] + values[f[:, 1]] * bary[:, 1:2] + values[f[:, 2]] * bary[:, 2:3]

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

    def unoccluded(
        self,
        points: np.ndarray,
        normals: np.ndarray,
        *,
        n_rays: int,
        distance: float,
        seed: int,
        keys: np.ndarray,
        batch: int = 1 << 20,
    ) -> np.ndarray:
        """Ambient occlusion: fraction of cosine-weighted hemisphere rays that escape.

        Parameters
        ----------
        points, normals : ndarray of shape (k, 3)
            Points on HIGH (mesh units, relative to :attr:`center`) and HIGH's unit
            normals there.
        n_rays : int
            Rays per point.
        distance : float
            Occluders further than this (mesh units) do not count.
        seed : int
            The bake's seed.
        keys : ndarray of shape (k,), int
            One key per point (the texel sample it belongs to), so that each
            point's rays are the same however the points are batched.

        Returns
        -------
        ndarray of shape (k,), float32
            1 = nothing in the way, 0 = fully occluded.

        Notes
        -----
        The n rays of a point are a Hammersley set on the unit square, mapped to
        the cosine-weighted hemisphere (the AO integral's cosine becomes the
        density) and shifted by a random offset per point (Cranley-Patterson
        rotation): stratified, so less noisy than independent directions, and
        still unbiased.
        """
        import open3d as o3d

        from ._sampling import AO, uniform

        k = len(points)
        out = np.zeros(k, dtype=np.float32)
        eps = 1e-5 * self._diagonal
        j = np.arange(n_rays)
        base_u = (j + 0.5) / n_rays
        # radical inverse in base 2 of j: the Hammersley set's second coordinate
        base_v = np.zeros(n_rays)
        bits, scale = j.copy(), 0.5
        while bits.any():
            base_v += (bits & 1) * scale
            bits >>= 1
            scale *= 0.5
        keys = np.asarray(keys).astype(np.uint64) * np.uint64(2)
        per = max(1, batch // n_rays)
        for s in range(0, k, per):
            key = keys[s : s + per]
            rays = _kernels.ao_rays(
                points[s : s + per],
                normals[s : s + per],
                uniform(seed, AO, key),
                uniform(seed, AO, key + np.uint64(1)),
                base_u,
                base_v,
                eps,
            )
            blocked = self.scene.test_occlusions(
                o3d.core.Tensor.from_numpy(rays), tnear=0.0, tfar=float(distance)
            ).numpy()
            out[s : s + per] = 1.0 - blocked.reshape(len(key), n_rays).mean(axis=1)
        return out
