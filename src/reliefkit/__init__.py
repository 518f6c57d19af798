"""reliefkit: displacement and texture baking on triangle meshes.

The core (``reliefkit.mesh``, ``reliefkit.textures``) knows no stage; the stages
(``displace``, ``bake``, ``render``) use the core and not each other; ``compare``
uses ``render``; ``batch`` runs stages; ``cli`` is a thin face over all of them.
"""

from .errors import InputError, ProcessingError, ReliefError
from .mesh import Mesh, load_mesh, save_mesh, vertex_normals

__version__ = "0.1.0"

__all__ = [
    "ReliefError",
    "InputError",
    "ProcessingError",
    "Mesh",
    "load_mesh",
    "save_mesh",
    "vertex_normals",
]
