"""Texture core: images as float32 textures, file I/O, sampling, M_T, procedural textures.

Knows nothing of any stage. UV origin bottom-left, v up; image row 0 at the top.
"""

from ._sampling import ADDRESS_MODES, FILTERS, address, sample, texel_centers, uv_to_texel
from ._texture import (
    MAX_PIXELS,
    MAX_PIXELS_ENV,
    TEXTURE_SUFFIXES,
    ImageSize,
    Texture,
    as_texture,
    check_normal_map,
    image_size,
    load_normal_map,
    load_texture,
    normal_map_convention,
    pixel_limit,
    png_add_text,
    png_text,
    save_texture,
)
from ._transform import TextureTransform
from ._procedural import procedural, procedural_dims, procedural_image, procedural_names, register_texture
from ._filtering import MipMap, SummedAreaTable, footprint_texels

__all__ = [
    "Texture",
    "as_texture",
    "load_texture",
    "load_normal_map",
    "check_normal_map",
    "save_texture",
    "png_text",
    "png_add_text",
    "normal_map_convention",
    "TEXTURE_SUFFIXES",
    "MAX_PIXELS",
    "MAX_PIXELS_ENV",
    "ImageSize",
    "image_size",
    "pixel_limit",
    "TextureTransform",
    "sample",
    "address",
    "uv_to_texel",
    "texel_centers",
    "FILTERS",
    "ADDRESS_MODES",
    "procedural",
    "procedural_names",
    "procedural_dims",
    "procedural_image",
    "register_texture",
    "MipMap",
    "SummedAreaTable",
    "footprint_texels",
]
