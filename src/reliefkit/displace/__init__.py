"""Displacement mapping: subdivide a coarse UV-mapped mesh and really move its vertices.

Public API: :func:`displace` (library), :func:`displace_files` (paths in, file out,
used by the CLI and batch), :class:`DisplaceSettings`, :class:`DisplaceResult`,
and the subdivision building blocks :func:`subdivide`.
"""

from ._displace import NORMAL_SOURCES, DisplaceResult, DisplaceSettings, corner_heights, displace, transport_normals
from ._files import displace_files, preview_output
from ._subdivide import MAX_FACES, SCHEMES, Refined, check_uniform_faces, refine_uniform
from ._adaptive import refine_adaptive
from ._api import subdivide

__all__ = [
    "preview_output",
    "displace",
    "displace_files",
    "DisplaceSettings",
    "DisplaceResult",
    "corner_heights",
    "transport_normals",
    "subdivide",
    "refine_uniform",
    "check_uniform_faces",
    "MAX_FACES",
    "refine_adaptive",
    "Refined",
    "SCHEMES",
    "NORMAL_SOURCES",
]
