"""reliefkit: displacement and texture baking on triangle meshes.

The core (``reliefkit.mesh``, ``reliefkit.textures``) knows no stage; the stages
(``displace``, ``bake``, ``render``) use the core and not each other; ``compare``
uses ``render``; ``batch`` runs stages; ``cli`` is a thin face over all of them.

Conventions (CONVENTIONS.md): UV origin bottom-left, v up; image row 0 at the top;
heights displace by ``scale * (h - midlevel)`` along the normal; MikkTSpace
tangent frames; lengths in mesh units or ``"N%"`` of the bounding-box diagonal.
"""

from .errors import InputError, ProcessingError, ReliefError
from .mesh import Mesh, load_mesh, save_mesh, tangents, vertex_normals
from .textures import Texture, TextureTransform, load_texture, sample, save_texture

__version__ = "0.1.0"

_STAGES = ("displace", "bake", "render", "compare", "batch")


def __getattr__(name: str):
    # the stages load on first use (Open3D, matplotlib, dask are heavy), so that
    # ``import reliefkit; reliefkit.compare(...)`` works without importing them all
    if name in _STAGES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'reliefkit' has no attribute {name!r}")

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
