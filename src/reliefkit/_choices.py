"""The names options take, shared by several stages, declared once (and importable without numpy).

Each module that acts on one of these re-exports it (``reliefkit.textures.FILTERS``);
settings rules and the CLI read them from here, so that ``relief CMD --help`` loads
nothing heavy.
"""

from __future__ import annotations

__all__ = ["FILTERS", "ADDRESS_MODES", "NORMAL_MAP_Y", "AXES", "TEXTURE_SUFFIXES"]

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
