"""Baking: normal, height, bump, AO, position and curvature maps from HIGH onto LOW's UVs.

``bake(high, low, settings=...)`` works on meshes and returns arrays;
``bake_files(high_path, low_path, outdir, ...)`` reads, bakes and writes the maps
with their ``bake.json`` sidecar (the CLI's and the batch runner's entry point).
"""

from ._bake import BakeWarning, bake
from ._files import bake_files, write_maps
from ._gltf import export_gltf
from ._settings import MAP_NAMES, BakeResult, BakeSettings

__all__ = ["bake", "bake_files", "write_maps", "export_gltf", "BakeSettings", "BakeResult", "BakeWarning", "MAP_NAMES"]
