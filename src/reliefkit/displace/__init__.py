"""Displacement mapping: subdivide a coarse UV-mapped mesh and really move its vertices.

Public API: :func:`displace` (library), :func:`displace_files` (paths in, file out,
used by the CLI and batch), :class:`DisplaceSettings`, :class:`DisplaceResult`,
and the subdivision building blocks :func:`subdivide`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

if TYPE_CHECKING:  # what the names below are, for type checkers and editors; loaded on first use
    from ._adaptive import refine_adaptive
    from ._api import subdivide
    from ._displace import DisplaceResult, corner_heights, displace, transport_normals
    from ._files import displace_files, preview_output
    from ._settings import MAX_FACES, NORMAL_SOURCES, SCHEMES, DisplaceSettings, check_uniform_faces
    from ._subdivide import Refined, refine_uniform

# each public name and its module, imported on first access (PEP 562): the settings alone (what
# `relief displace --help` needs) import no numpy
_LAZY = {
    "refine_adaptive": "_adaptive",
    "subdivide": "_api",
    "DisplaceResult": "_displace",
    "corner_heights": "_displace",
    "displace": "_displace",
    "transport_normals": "_displace",
    "displace_files": "_files",
    "preview_output": "_files",
    "MAX_FACES": "_settings",
    "NORMAL_SOURCES": "_settings",
    "SCHEMES": "_settings",
    "DisplaceSettings": "_settings",
    "check_uniform_faces": "_settings",
    "Refined": "_subdivide",
    "refine_uniform": "_subdivide",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())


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
