"""Baking: normal, height, bump, AO, position and curvature maps from HIGH onto LOW's UVs.

``bake(high, low, settings=...)`` works on meshes and returns arrays;
``bake_files(high_path, low_path, outdir, ...)`` reads, bakes and writes the maps
with their ``bake.json`` sidecar (the CLI's and the batch runner's entry point);
``bake_tile_files`` bakes a band of texel rows to a tile file and ``stitch_tiles``
finishes the maps from the tiles, byte-identical to ``bake_files`` (``tile_rows``
splits the rows).
"""

from ._bake import BakeWarning, bake
from ._files import bake_files, write_maps
from ._gltf import export_gltf
from ._settings import DEFAULT_SIZE, MAP_NAMES, BakeResult, BakeSettings
from ._tiles import bake_tile_files, stitch_tiles, tile_rows

__all__ = ["bake", "bake_files", "write_maps", "export_gltf", "bake_tile_files", "stitch_tiles", "tile_rows",
           "BakeSettings", "BakeResult", "BakeWarning", "MAP_NAMES", "DEFAULT_SIZE"]
