"""The :class:`Mesh` type: welded geometry plus face-corner attributes.

Conventions (docs/conventions.md):

- ``vertices`` are *welded*: one row per distinct position, so that topology,
  normals and displacement never see a UV seam as a boundary.
- ``uvs`` / ``uv_faces`` are the *face-corner* view: corner ``j`` of face ``i``
  has texture coordinate ``uvs[uv_faces[i, j]]``. A vertex on a UV seam has one
  position but several UVs.
- Triangles are counter-clockwise seen from outside.
- UV origin is bottom-left with v up (OBJ, glTF, Blender).

A mesh is a value: its arrays are read-only views (changing one is a new mesh,
``mesh.replace(vertices=...)``), so what is derived from them -- smooth
normals, MikkTSpace tangents -- is computed once and kept on it
(:attr:`Mesh.normals`, :attr:`Mesh.corner_tangents`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import InputError

__all__ = ["Mesh"]


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh with welded positions and face-corner UVs.

    Parameters
    ----------
    vertices : ndarray of shape (n, 3), float64
        Welded vertex positions, mesh units.
    faces : ndarray of shape (m, 3), int64
        Counter-clockwise triangles indexing ``vertices``.
    uvs : ndarray of shape (k, 2), float64, optional
        Texture coordinates (u right, v up, origin bottom-left).
    uv_faces : ndarray of shape (m, 3), int64, optional
        Per face corner, an index into ``uvs``. Required with ``uvs``.
    corner_normals : ndarray of shape (m, 3, 3), float32, optional
        Normals read from the file, per face corner (kept, never recomputed).
    """

    vertices: np.ndarray
    faces: np.ndarray
    uvs: np.ndarray | None = None
    uv_faces: np.ndarray | None = None
    corner_normals: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._set_arrays()
        for name in ("vertices", "faces", "uvs", "uv_faces", "corner_normals"):
            value = getattr(self, name)
            if value is not None:
                # a read-only view: the caller's own array stays writable, and this mesh cannot drift
                # away from what was derived from it (normals, tangents)
                view = value.view()
                view.flags.writeable = False
                object.__setattr__(self, name, view)

    def _set_arrays(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        f = np.ascontiguousarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise InputError(f"vertices must have shape (n, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise InputError(f"faces must have shape (m, 3) (triangles), got {f.shape}")
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise InputError(f"faces index vertices 0..{len(v) - 1} but contain {f.min()}..{f.max()}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        if (self.uvs is None) != (self.uv_faces is None):
            raise InputError("uvs and uv_faces must be given together")
        if self.uvs is not None:
            uv = np.ascontiguousarray(self.uvs, dtype=np.float64)
            uf = np.ascontiguousarray(self.uv_faces, dtype=np.int64)
            if uv.ndim != 2 or uv.shape[1] != 2:
                raise InputError(f"uvs must have shape (k, 2), got {uv.shape}")
            if uf.shape != f.shape:
                raise InputError(f"uv_faces must have the shape of faces {f.shape}, got {uf.shape}")
            if uf.size and (uf.min() < 0 or uf.max() >= len(uv)):
                raise InputError(f"uv_faces index uvs 0..{len(uv) - 1} but contain {uf.min()}..{uf.max()}")
            object.__setattr__(self, "uvs", uv)
            object.__setattr__(self, "uv_faces", uf)
        if self.corner_normals is not None:
            cn = np.ascontiguousarray(self.corner_normals, dtype=np.float32)
            if cn.shape != (len(f), 3, 3):
                raise InputError(f"corner_normals must have shape {(len(f), 3, 3)}, got {cn.shape}")
            object.__setattr__(self, "corner_normals", cn)

    # -- derived data, computed once ----------------------------------------------
    @cached_property
    def normals(self) -> np.ndarray:
        """Angle-weighted smooth vertex normals of the welded mesh, shape (n, 3), unit (read-only).

        :func:`reliefkit.mesh.vertex_normals` of ``vertices`` and ``faces``,
        computed on first use and kept.
        """
        from ._normals import vertex_normals

        n = vertex_normals(self.vertices, self.faces)
        n.flags.writeable = False
        return n

    @property
    def cached_normals(self) -> np.ndarray | None:
        """:attr:`normals` if they are computed or kept already, else None (nothing is computed)."""
        return self.__dict__.get("normals")

    def keep_normals(self, normals: np.ndarray) -> None:
        """Keep ``normals`` as :attr:`normals`, so that they are not computed again.

        For a stage that computed this mesh's angle-weighted smooth vertex normals
        with the mesh (displacement does, in its own compiled pass): they must be
        what :attr:`normals` would compute. Stored as a read-only float64 copy when
        they are not one already.

        Raises
        ------
        InputError
            When ``normals`` is not of shape (n_vertices, 3).
        """
        n = np.asarray(normals, dtype=np.float64)
        if n.shape != self.vertices.shape:
            raise InputError(f"normals must have shape {self.vertices.shape}, got {n.shape}")
        if n.flags.writeable:
            if n is normals:  # the caller's own array: freeze a copy, not theirs
                n = n.copy()
            n.flags.writeable = False
        # Mesh.normals is a functools.cached_property: its value lives in the instance's __dict__
        self.__dict__["normals"] = n

    @cached_property
    def corner_tangents(self) -> np.ndarray:
        """MikkTSpace tangents per face corner, shape (m, 3, 4): xyz and the bitangent sign (read-only).

        :func:`reliefkit.mesh.tangents` of this mesh (needs UVs), computed on
        first use and kept.
        """
        from ._tangents import tangents

        t = np.asarray(tangents(self))
        t.flags.writeable = False
        return t

    # -- sizes ---------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def has_uvs(self) -> bool:
        return self.uvs is not None

    # -- derived views -------------------------------------------------------
    def corner_uvs(self) -> np.ndarray:
        """Texture coordinates per face corner, shape (m, 3, 2).

        Raises
        ------
        InputError
            If the mesh has no UVs.
        """
        self.require_uvs()
        return self.uvs[self.uv_faces]

    def corners(self) -> np.ndarray:
        """Positions per face corner, shape (m, 3, 3)."""
        return self.vertices[self.faces]

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box, shape (2, 3): min and max corner."""
        # column by column: a reduction along axis 0 of an (n, 3) array is ~7x slower (strided)
        columns = self.vertices.T
        return np.array([[c.min() for c in columns], [c.max() for c in columns]], dtype=np.float64)

    def diagonal(self) -> float:
        """Length of the bounding-box diagonal, mesh units (the unit of ``%`` lengths)."""
        lo, hi = self.bounds()
        return float(np.linalg.norm(hi - lo))

    def require_uvs(self, what: str = "this operation") -> None:
        """Raise a helpful :class:`InputError` when the mesh has no UVs."""
        if self.uvs is None:
            raise InputError(
                f"the mesh has no UV coordinates, which {what} needs: unwrap it first "
                "(`relief unwrap MESH -o OUT.obj`, xatlas) or use a solid texture (`--solid NAME`)"
            )

    def split_at_seams(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One vertex per distinct (position, UV) pair, as GPU formats and MikkTSpace want.

        Returns
        -------
        vertex : ndarray of shape (p,)
            Welded vertex of each split vertex.
        uv : ndarray of shape (p,)
            UV index of each split vertex.
        faces : ndarray of shape (m, 3)
            Faces over the split vertices.

        Notes
        -----
        When every UV index belongs to one position (true of meshes read from files
        and of everything reliefkit refines) the split vertices are the UV indices
        themselves and no sort is needed.
        """
        self.require_uvs("splitting at UV seams")
        owner = np.full(len(self.uvs), -1, dtype=np.int64)
        owner[self.uv_faces.ravel()] = self.faces.ravel()
        if np.array_equal(owner[self.uv_faces], self.faces):
            used = np.flatnonzero(owner >= 0)
            if len(used) == len(owner):
                return owner, used, self.uv_faces
            remap = np.full(len(owner), -1, dtype=np.int64)
            remap[used] = np.arange(len(used))
            return owner[used], used, remap[self.uv_faces]
        key = self.faces.ravel() * np.int64(len(self.uvs)) + self.uv_faces.ravel()
        uniq, inverse = np.unique(key, return_inverse=True)
        return uniq // len(self.uvs), uniq % len(self.uvs), inverse.reshape(-1, 3)

    def replace(self, **changes) -> "Mesh":
        """Return a copy with some fields replaced (dataclasses.replace)."""
        from dataclasses import replace

        return replace(self, **changes)

    def without_uvs(self) -> "Mesh":
        return Mesh(self.vertices, self.faces)


def require_mesh(value: object) -> None:
    """Raise a helpful :class:`InputError` unless ``value`` is a :class:`Mesh` (e.g. a path or a trimesh)."""
    if not isinstance(value, Mesh):
        raise InputError(f"mesh must be a reliefkit Mesh, got {type(value).__name__}: load it with load_mesh")
