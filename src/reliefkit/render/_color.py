"""Colour spaces: sRGB transfer functions and the display transform of the PNG output.

The renderer works in linear RGB. Colour textures read from 8-bit files are
sRGB-encoded (photographs, paintings) and are decoded once when a material is
built; data maps (normal, height, bump, masks) are always linear
(docs/conventions.md). Float and 16-bit files are taken as linear.
"""

from __future__ import annotations

import numpy as np

from ..errors import check_choice
from ..textures import Texture

__all__ = ["srgb_to_linear", "linear_to_srgb", "to_display", "decode_color_texture", "COLOR_SPACES"]

COLOR_SPACES = ("auto", "srgb", "linear")


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 decoding of values in [0, 1]."""
    x = np.asarray(x, dtype=np.float32)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 encoding; input clipped to [0, 1]."""
    x = np.clip(np.asarray(x, dtype=np.float32), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055).astype(np.float32)


def to_display(image: np.ndarray, *, exposure: float = 1.0) -> np.ndarray:
    """Linear radiance -> display values in [0, 1]: scale, clip, sRGB encode."""
    return linear_to_srgb(np.asarray(image, dtype=np.float32) * np.float32(exposure))


def _rgb(data: np.ndarray) -> np.ndarray:
    """Colour channels of texels or samples (..., C) as RGB (..., 3) float32.

    Gray (one channel, or two with alpha) is repeated into R, G and B; an alpha
    channel is dropped.
    """
    data = np.asarray(data, dtype=np.float32)
    c = data.shape[-1]
    if c == 3:
        return data
    if c in (1, 2):
        return np.repeat(data[..., :1], 3, axis=-1)
    return data[..., :3]


def decode_color_texture(texture: Texture, color_space: str) -> Texture:
    """The texture in linear RGB: ``auto`` decodes sRGB for 8-bit sources only.

    An alpha channel (the 2nd of 2 or 4th of 4) is left linear.
    """
    check_choice("color_space", color_space, COLOR_SPACES)
    srgb = color_space == "srgb" or (color_space == "auto" and texture.bit_depth == 8)
    if not srgb:
        return texture
    d = texture.data.copy()
    n = {1: 1, 2: 1, 3: 3, 4: 3}[texture.channels]
    d[:, :, :n] = srgb_to_linear(d[:, :, :n])
    return Texture(d, 32)
