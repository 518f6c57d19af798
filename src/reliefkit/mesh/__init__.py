"""Mesh core: the :class:`Mesh` type, file I/O, normals, tangent frames, primitives.

Knows nothing of any stage (displace, bake, render, compare).
"""

from ._io import MESH_SUFFIXES, UV_SUFFIXES, check_mesh_output, load_mesh, save_mesh, weld
from ._mesh import Mesh
from ._normals import corner_angles, double_areas, face_normals, unit_rows, vertex_normals
from ._checks import MeshWarning, check_float32_range, check_mesh, is_watertight, MeshReport, warn_misoriented
from ._tangents import SINGULAR_FRAME, bitangents, tangent_to_world, tangents, world_to_tangent
from ._unwrap import UVSummary, check_unwrap_options, signed_uv_areas, unwrap, uv_summary
from ._simplify import check_face_count, lowpoly, simplify
from ._primitives import (
    Cylinder,
    ParametricSurface,
    Plane,
    Sphere,
    Torus,
    cylinder,
    plane,
    quarter_cylinder,
    sphere,
    torus,
)

__all__ = [
    "SINGULAR_FRAME",
    "angle_weighted_normals",
    "warn_misoriented",
    "check_unwrap_options",
    "check_face_count",
    "Mesh",
    "load_mesh",
    "save_mesh",
    "weld",
    "MESH_SUFFIXES",
    "UV_SUFFIXES",
    "check_mesh_output",
    "MeshWarning",
    "face_normals",
    "vertex_normals",
    "corner_angles",
    "double_areas",
    "unit_rows",
    "check_mesh",
    "check_float32_range",
    "is_watertight",
    "MeshReport",
    "tangents",
    "bitangents",
    "tangent_to_world",
    "world_to_tangent",
    "unwrap",
    "uv_summary",
    "UVSummary",
    "signed_uv_areas",
    "simplify",
    "lowpoly",
    "ParametricSurface",
    "Plane",
    "Cylinder",
    "Sphere",
    "Torus",
    "plane",
    "cylinder",
    "quarter_cylinder",
    "sphere",
    "torus",
]


def __getattr__(name: str):
    # the compiled normals kernel, imported on first use
    if name == "angle_weighted_normals":
        from ._kernels import angle_weighted_normals

        return angle_weighted_normals
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
