"""Mesh core: the :class:`Mesh` type, file I/O, normals, tangent frames, primitives.

Knows nothing of any stage (displace, bake, render, compare).
"""

from ._io import MESH_SUFFIXES, load_mesh, save_mesh, weld
from ._mesh import Mesh
from ._normals import corner_angles, double_areas, face_normals, vertex_normals
from ._checks import check_mesh, is_watertight, MeshReport

__all__ = [
    "Mesh",
    "load_mesh",
    "save_mesh",
    "weld",
    "MESH_SUFFIXES",
    "face_normals",
    "vertex_normals",
    "corner_angles",
    "double_areas",
    "check_mesh",
    "is_watertight",
    "MeshReport",
]
