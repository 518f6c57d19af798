"""Environment maps: equirectangular (polar coordinates) and cube maps.

The seed's approximation: every surface point is taken to lie at the map's
centre, so the environment seen along a direction depends on the direction only.

Equirectangular convention (about an ``up`` axis, default +Z, with the reference
axes e1, e2 of ``reliefkit.render._camera``): a unit direction d has longitude
``phi = atan2(d.e2, d.e1)`` and latitude ``theta = asin(d.up)``; it is read at
``u = 0.5 + phi / (2 pi)`` (wrapping), ``v = 0.5 + theta / pi`` -- the zenith is
the top row, the direction e1 the image's centre column, e2 a quarter to the right.

Cube-map convention (world axes, independent of ``up``): face ``+x`` is what a
90-degree pinhole camera at the centre sees looking along +X with image-up +Z;
likewise ``-x``, ``+y``, ``-y`` (up +Z), ``+z`` (up -Y) and ``-z`` (up +Y). A
direction d on face F (forward f, up u, right r = f x u) lands at
``x = d.r / d.f``, ``y = d.u / d.f`` in [-1, 1], texture coordinates
``((x + 1) / 2, (y + 1) / 2)``. :func:`render_cube_faces` renders exactly these
cameras, so a rendered map and its lookup agree by construction.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..textures import Texture, load_texture, sample
from ._camera import _basis, _vec3
from ._color import _rgb, decode_color_texture

__all__ = ["EquirectMap", "CubeMap", "CUBE_FACES", "cube_face_cameras", "envmap_from_dict"]

# name, forward, image up
CUBE_FACES = (
    ("+x", (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ("-x", (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ("+y", (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    ("-y", (0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    ("+z", (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)),
    ("-z", (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
)
# file-name stems of the faces (no '+'/'-' in file names)
FACE_STEMS = {"+x": "px", "-x": "nx", "+y": "py", "-y": "ny", "+z": "pz", "-z": "nz"}


def _unit_rows(d: np.ndarray) -> np.ndarray:
    d = np.asarray(d, dtype=np.float64)
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)


@dataclass(frozen=True, kw_only=True)
class EquirectMap:
    """An equirectangular (latitude-longitude) environment map.

    Parameters
    ----------
    texture : Texture
        Linear RGB, width normally twice the height.
    up : tuple of 3 floats
        The axis of the poles (default +Z).
    intensity : float
        Scale applied to every lookup.
    source : str, optional
        The file it was read from (kept for ``to_dict``).
    """

    texture: Texture
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    intensity: float = 1.0
    source: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.texture, Texture):
            raise InputError(f"EquirectMap texture must be a Texture, got {type(self.texture).__name__}")
        object.__setattr__(self, "up", _vec3(self.up, "environment up"))

    def direction_to_uv(self, directions: np.ndarray) -> np.ndarray:
        """Texture coordinates (u, v) of directions, shape (..., 2)."""
        d = _unit_rows(directions)
        e1, e2, u = _basis(self.up)
        phi = np.arctan2(d @ e2, d @ e1)
        theta = np.arcsin(np.clip(d @ u, -1.0, 1.0))
        return np.stack([np.mod(0.5 + phi / (2 * math.pi), 1.0), 0.5 + theta / math.pi], axis=-1)

    def uv_to_direction(self, uv: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`direction_to_uv`, unit vectors of shape (..., 3)."""
        uv = np.asarray(uv, dtype=np.float64)
        e1, e2, u = _basis(self.up)
        phi = (uv[..., 0] - 0.5) * 2 * math.pi
        theta = (uv[..., 1] - 0.5) * math.pi
        c = np.cos(theta)[..., None]
        return c * (np.cos(phi)[..., None] * e1 + np.sin(phi)[..., None] * e2) + np.sin(theta)[..., None] * u

    def lookup(self, directions: np.ndarray) -> np.ndarray:
        """Radiance along directions (..., 3) -> (..., 3) float32."""
        uv = self.direction_to_uv(directions)
        # clamp v by hand so that u still wraps around the seam
        uv[..., 1] = np.clip(uv[..., 1], 0.5 / self.texture.height, 1 - 0.5 / self.texture.height)
        return _rgb(sample(self.texture, uv, filter="bilinear", address_mode="wrap")) * np.float32(self.intensity)

    def to_dict(self) -> dict:
        if self.source is None:
            raise InputError("this environment map was built in memory: save it (save_texture) and load it from the file to write the scene")
        return {"type": "equirect", "path": self.source, "up": list(self.up), "intensity": self.intensity}


@dataclass(frozen=True, kw_only=True)
class CubeMap:
    """A cube environment map: six square faces in the order of :data:`CUBE_FACES`.

    Parameters
    ----------
    faces : tuple of 6 Texture
        Linear RGB, all the same square size, in the order +x, -x, +y, -y, +z, -z.
    intensity : float
        Scale applied to every lookup.
    source : str, optional
        The folder it was read from (files px, nx, py, ny, pz, nz + suffix).
    """

    faces: tuple
    intensity: float = 1.0
    source: str | None = None
    _stack: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        faces = tuple(self.faces)
        if len(faces) != 6 or not all(isinstance(f, Texture) for f in faces):
            raise InputError("a CubeMap needs six Textures in the order +x, -x, +y, -y, +z, -z")
        shapes = {f.shape[:2] for f in faces}
        if len(shapes) != 1 or next(iter(shapes))[0] != next(iter(shapes))[1]:
            raise InputError(f"cube-map faces must be square and all the same size, got {sorted(shapes)}")
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "_stack", np.stack([_rgb(f.data) for f in faces]))

    @property
    def size(self) -> int:
        return self.faces[0].width

    @staticmethod
    def direction_to_face_uv(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(face index (...,) int, texture coordinates (..., 2)) of directions."""
        d = np.asarray(directions, dtype=np.float64)
        axis = np.argmax(np.abs(d), axis=-1)
        negative = np.take_along_axis(d, axis[..., None], -1)[..., 0] < 0
        face = 2 * axis + negative
        fwd = np.array([f[1] for f in CUBE_FACES])[face]
        up = np.array([f[2] for f in CUBE_FACES])[face]
        right = np.cross(fwd, up)
        depth = np.einsum("...i,...i->...", d, fwd)
        depth = np.where(depth > 0, depth, 1.0)  # only the zero vector gets here
        x = np.einsum("...i,...i->...", d, right) / depth
        y = np.einsum("...i,...i->...", d, up) / depth
        return face, np.stack([(x + 1) / 2, (y + 1) / 2], axis=-1)

    def lookup(self, directions: np.ndarray) -> np.ndarray:
        """Radiance along directions (..., 3) -> (..., 3) float32 (bilinear within a face)."""
        lead = np.shape(directions)[:-1]
        face, uv = self.direction_to_face_uv(np.reshape(directions, (-1, 3)))
        n = self.size
        # continuous texel coordinates, bilinear with clamping inside the face
        x = np.clip(uv[:, 0] * n - 0.5, 0, n - 1)
        y = np.clip((1 - uv[:, 1]) * n - 0.5, 0, n - 1)
        x0 = np.minimum(np.floor(x).astype(np.int64), n - 2 if n > 1 else 0)
        y0 = np.minimum(np.floor(y).astype(np.int64), n - 2 if n > 1 else 0)
        x1, y1 = np.minimum(x0 + 1, n - 1), np.minimum(y0 + 1, n - 1)
        fx = (x - x0).astype(np.float32)[:, None]
        fy = (y - y0).astype(np.float32)[:, None]
        s = self._stack
        top = s[face, y0, x0] * (1 - fx) + s[face, y0, x1] * fx
        bottom = s[face, y1, x0] * (1 - fx) + s[face, y1, x1] * fx
        out = (top * (1 - fy) + bottom * fy) * np.float32(self.intensity)
        return out.astype(np.float32).reshape(*lead, 3)

    def to_dict(self) -> dict:
        if self.source is None:
            raise InputError("this cube map was built in memory: write it with `relief envmap` or save_cube_map first")
        return {"type": "cube", "path": self.source, "intensity": self.intensity}


def cube_face_cameras(position, *, size: int):
    """The six cameras of :data:`CUBE_FACES` at ``position`` (90-degree fov, size x size)."""
    from ._camera import Camera

    p = np.asarray(_vec3(position, "envmap position"))
    return [Camera(eye=tuple(p), target=tuple(p + np.asarray(f)), up=u, fov=90.0, width=size, height=size)
            for _, f, u in CUBE_FACES]


def _find_face(folder: Path, stem: str) -> Path:
    for suffix in (".exr", ".png", ".tif", ".tiff", ".npy", ".jpg"):
        p = folder / (stem + suffix)
        if p.is_file():
            return p
    raise InputError(f"cube map folder {folder} has no face {stem}.exr/.png: write one with `relief envmap`")


def envmap_from_dict(d: dict, *, base_dir: str | os.PathLike = ".") -> "EquirectMap | CubeMap":
    """An environment map from ``{"type": "equirect"|"cube", "path": ..., ...}``; paths relative to ``base_dir``."""
    d = dict(d)
    kind = d.pop("type", "equirect")
    if "path" not in d:
        raise InputError(f"environment map {kind!r} needs a 'path' (an image for equirect, a folder for cube)")
    raw = d.pop("path")
    path = Path(base_dir) / raw
    color_space = d.pop("color_space", "auto")
    intensity = float(d.pop("intensity", 1.0))
    if kind == "equirect":
        up = d.pop("up", (0.0, 0.0, 1.0))
        if d:
            raise InputError(f"unknown equirect environment keys {sorted(d)}: use path, up, intensity, color_space")
        tex = decode_color_texture(load_texture(path), color_space)
        return EquirectMap(texture=tex, up=up, intensity=intensity, source=str(raw))
    if kind == "cube":
        if d:
            raise InputError(f"unknown cube environment keys {sorted(d)}: use path, intensity, color_space")
        if not path.is_dir():
            raise InputError(f"cube map folder not found: {path} (write one with `relief envmap`)")
        faces = tuple(decode_color_texture(load_texture(_find_face(path, FACE_STEMS[name])), color_space)
                      for name, _, _ in CUBE_FACES)
        return CubeMap(faces=faces, intensity=intensity, source=str(raw))
    raise InputError(f"unknown environment map type {kind!r}: use 'equirect' or 'cube'")
