"""Baking: normal, height, bump, AO, position and curvature maps from HIGH onto LOW's UVs.

``bake(high, low, settings=BakeSettings(...))`` works on meshes and returns a
:class:`BakeResult` (arrays, ``settings``, ``timings``, ``summary()``);
``bake_files(high, low, outdir, *, cage, gltf, settings)`` reads, bakes and writes
the maps with their ``bake.json`` sidecar (the CLI's and the batch runner's entry
point); ``bake_tile_files(high, low, tile_path, rows=..., settings=...)`` bakes a
band of texel rows to a tile file and ``stitch_tiles(tile_paths, low, outdir,
settings=...)`` finishes the maps from the tiles, byte-identical to ``bake_files``
(``tile_rows`` splits the rows). Every option is a field of :class:`BakeSettings`,
whose rules the CLI, batch and the docs read.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

if TYPE_CHECKING:  # what the names below are, for type checkers and editors; loaded on first use
    from ._bake import BakeWarning, bake
    from ._files import bake_files, write_maps
    from ._gltf import export_gltf
    from ._result import BakeResult
    from ._settings import DEFAULT_SIZE, MAP_NAMES, BakeSettings
    from ._tiles import bake_tile_files, stitch_tiles, tile_rows

# each public name and its module, imported on first access (PEP 562): the baker loads Open3D and
# scipy (a second and more), which `relief bake --help` and BakeSettings alone do not need
_LAZY = {
    "BakeWarning": "_bake",
    "bake": "_bake",
    "bake_files": "_files",
    "write_maps": "_files",
    "export_gltf": "_gltf",
    "DEFAULT_SIZE": "_settings",
    "MAP_NAMES": "_settings",
    "BakeResult": "_result",
    "BakeSettings": "_settings",
    "bake_tile_files": "_tiles",
    "stitch_tiles": "_tiles",
    "tile_rows": "_tiles",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())


__all__ = [
    "bake",
    "bake_files",
    "write_maps",
    "export_gltf",
    "bake_tile_files",
    "stitch_tiles",
    "tile_rows",
    "BakeSettings",
    "BakeResult",
    "BakeWarning",
    "MAP_NAMES",
    "DEFAULT_SIZE",
]
