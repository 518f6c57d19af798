"""The names options take, shared by several stages, declared once (and importable without numpy).

Each module that acts on one of these re-exports it (``reliefkit.textures.FILTERS``);
settings rules and the CLI read them from here, so that ``relief CMD --help`` loads
nothing heavy.
"""

from __future__ import annotations

import ast
import functools
import sys
from pathlib import Path

__all__ = [
    "FILTERS",
    "ADDRESS_MODES",
    "NORMAL_MAP_Y",
    "AXES",
    "TEXTURE_SUFFIXES",
    "solid_texture_names",
    "solid_texture_help",
]

#: Texture sampling filters (``reliefkit.textures.sample``).
FILTERS = ("nearest", "bilinear", "bicubic")

#: Texture addressing outside [0, 1].
ADDRESS_MODES = ("wrap", "clamp", "mirror")

#: Green-channel conventions of tangent-space normal maps: OpenGL (+Y, green up) and DirectX (green down).
NORMAL_MAP_Y = ("opengl", "directx")

#: Axis names a direction may be given as (``--up y``), as unit vectors.
AXES = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
    "-x": (-1.0, 0.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "-z": (0.0, 0.0, -1.0),
}

#: Image and data-map files reliefkit reads (``reliefkit.textures.load_texture``).
TEXTURE_SUFFIXES = (".png", ".tif", ".tiff", ".exr", ".npy", ".jpg", ".jpeg", ".bmp")


_PROCEDURAL = "reliefkit.textures._procedural"


def solid_texture_names() -> tuple[str, ...]:
    """The procedural textures a solid displacement can use (those taking 3D points), sorted.

    They are declared once, by ``@register_texture("NAME")`` in
    ``reliefkit.textures._procedural``: once that module is imported this is its
    registry (``procedural_names()``, a texture registered since included); before,
    the built-ins are read from its source without importing it, so that
    ``relief displace --help`` imports no numpy.
    """
    module = sys.modules.get(_PROCEDURAL)
    if module is not None:
        return tuple(n for n in module.procedural_names() if 3 in module.procedural_dims(n))
    return _builtin_solid_names()


@functools.cache
def _builtin_solid_names() -> tuple[str, ...]:
    """``NAME`` of every ``@register_texture("NAME"[, dims=...])`` in the procedural module's source whose
    dims (default 2 and 3) include 3."""
    source = Path(__file__).resolve().parent / "textures" / "_procedural.py"
    names = []
    for node in ast.parse(source.read_text(encoding="utf-8")).body:
        for deco in getattr(node, "decorator_list", ()):
            if not (isinstance(deco, ast.Call) and getattr(deco.func, "id", None) == "register_texture"):
                continue
            dims = next((ast.literal_eval(k.value) for k in deco.keywords if k.arg == "dims"), (2, 3))
            if deco.args and isinstance(deco.args[0], ast.Constant) and 3 in dims:
                names.append(deco.args[0].value)
    return tuple(sorted(names))


def solid_texture_help() -> str:
    """The help of a solid texture option (``relief displace --solid``, a displace job's ``solid``, the docs)."""
    return (
        "Procedural solid texture by name, evaluated at the surface's positions (no UVs needed; --frequency "
        f"sets its scale): one of {', '.join(solid_texture_names())}"
    )
