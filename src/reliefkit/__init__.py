"""reliefkit: displacement and texture baking on triangle meshes.

The core (``reliefkit.mesh``, ``reliefkit.textures``) knows no stage; the stages
(``displace``, ``bake``, ``render``) use the core and not each other; ``compare``
uses ``render``; ``batch`` runs stages; ``cli`` is a thin face over all of them.

Conventions (docs/conventions.md): UV origin bottom-left, v up; image row 0 at the top;
heights displace by ``scale * (h - midlevel)`` along the normal; MikkTSpace
tangent frames; lengths in mesh units or ``"N%"`` of the bounding-box diagonal.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .errors import InputError, ProcessingError, ReliefError

if TYPE_CHECKING:  # what the names below are, for type checkers and editors; loaded on first use
    from .mesh import Mesh, load_mesh, save_mesh, tangents, vertex_normals
    from .textures import Texture, TextureTransform, load_texture, sample, save_texture

__version__ = "0.1.0"

_STAGES = ("displace", "bake", "render", "compare", "batch")
_CORE = ("mesh", "textures")  # subpackages too: ``import reliefkit; reliefkit.mesh.unwrap(...)``

# the core's public names and the module each comes from: imported on first access (PEP 562),
# because numpy, scipy and Open3D cost a second before ``relief --help`` or a Ctrl-C handler could run
_LAZY = {
    "Mesh": "mesh",
    "load_mesh": "mesh",
    "save_mesh": "mesh",
    "tangents": "mesh",
    "vertex_normals": "mesh",
    "Texture": "textures",
    "TextureTransform": "textures",
    "load_texture": "textures",
    "sample": "textures",
    "save_texture": "textures",
}


def __getattr__(name: str):
    """Load a core name or a stage on first use (``reliefkit.load_mesh``, ``reliefkit.compare``)."""
    # the stages load on first use too (Open3D, matplotlib, dask are heavy), so that
    # ``import reliefkit; reliefkit.compare.compare(...)`` works without importing them all
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value  # later accesses are plain attribute lookups
        return value
    if name in _STAGES or name in _CORE:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'reliefkit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_STAGES) | set(_CORE))


__all__ = [
    "ReliefError",
    "InputError",
    "ProcessingError",
    "Mesh",
    "load_mesh",
    "save_mesh",
    "vertex_normals",
    "tangents",
    "Texture",
    "TextureTransform",
    "load_texture",
    "save_texture",
    "sample",
]
