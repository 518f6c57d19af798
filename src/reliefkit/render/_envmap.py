"""Environment maps: equirectangular (polar coordinates) and cube maps.

The classic approximation: every surface point is taken to lie at the map's
centre, so the environment seen along a direction depends on the direction only.

Equirectangular convention (Blender's, Cycles ``direction_to_equirectangular``,
about an ``up`` axis, default +Z, with the reference axes e1, e2 of
``reliefkit.render._camera``): a unit direction d has longitude
``phi = atan2(d.e2, d.e1)`` and latitude ``theta = asin(d.up)``; it is read at
``u = 0.5 - phi / (2 pi)`` (wrapping), ``v = 0.5 + theta / pi`` -- the zenith is
the top row, the direction e1 the image's centre column, e2 (azimuth +90
degrees) a quarter to the *left*. u decreases with azimuth so that a panorama
seen from inside is not mirrored: looking along e1 with ``up`` up, the
camera's right is -e2, which is where the image's right half lies.

Cube-map convention (world axes, independent of ``up``): face ``+x`` is what a
90-degree pinhole camera at the centre sees looking along +X with image-up +Z;
likewise ``-x``, ``+y``, ``-y`` (up +Z), ``+z`` (up -Y) and ``-z`` (up +Y). A
direction d on face F (forward f, up u, right r = f x u) lands at
``x = d.r / d.f``, ``y = d.u / d.f`` in [-1, 1], texture coordinates
``((x + 1) / 2, (y + 1) / 2)``. :func:`render_cube_faces` renders exactly these
cameras, so a rendered map and its lookup agree by construction.

Filtering (``filter``, :data:`ENV_FILTERS`): ``bilinear`` reads one point per
direction. ``mipmap`` (the default) reads a trilinear mip-map (equirect: one
pyramid, wrapping in longitude and clamped at the poles at every level; cube:
one pyramid per face, clamped at its edges) at the footprint of the direction's
differentials ``dx``, ``dy`` (the change of the direction per pixel step, e.g.
the spread of a bump-mapped mirror's reflections). The footprint is measured
where the direction lands: the differentials are taken to texture coordinates
by the map's own projection (equirect: its Jacobian, the longitude texels
narrowing in angle as cos(latitude); cube: finite differences on the face's
plane, whose texels shrink in angle towards its corners) and, as for surface
textures (``reliefkit.textures.footprint_texels``), the longer axis in level-0
texels picks the level log2(footprint). A footprint of at most one texel reads
level 0, exactly the bilinear result. Without
differentials (a traced bounce, a lookup from user code) every filter reads
bilinearly.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, check_choice
from ..mesh import unit_rows
from ..textures import MipMap, Texture, footprint_texels, load_texture, sample
from ._camera import _basis, _vec3
from ._color import _rgb, decode_color_texture
from ._tables import check_keys, number, table
from ._settings import ENV_FILTERS  # declared with the settings, which need no numpy

__all__ = ["EquirectMap", "CubeMap", "CUBE_FACES", "ENV_FILTERS", "cube_face_cameras", "envmap_from_dict"]

# a footprint standing in for "the whole map" where a differential leaves a cube face's half-space
_HUGE_FOOTPRINT = 1e30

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


def _differentials(directions: np.ndarray, dx, dy) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(directions, dx, dy) as (n, 3) float64 rows, or None when there are no differentials."""
    if dx is None or dy is None:
        return None
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    out = []
    for name, a in (("dx", dx), ("dy", dy)):
        a = np.asarray(a, dtype=np.float64)
        if a.size != d.size or not np.isfinite(a).all():
            raise InputError(
                f"environment lookup {name} must be finite and shaped like the directions "
                f"{np.shape(directions)}, got {a.shape}: pass the direction's change per pixel step"
            )
        out.append(a.reshape(-1, 3))
    return d, out[0], out[1]


class _Lookup:
    """What both map kinds share: ``lookup`` picks the bilinear or the mip-mapped read of the subclass."""

    filter: str
    intensity: float

    @property
    def needs_footprints(self) -> bool:
        """Whether lookups use direction differentials (the renderer computes them only then)."""
        return self.filter != "bilinear"

    def lookup(self, directions: np.ndarray, dx: np.ndarray | None = None, dy: np.ndarray | None = None) -> np.ndarray:
        """Radiance along directions.

        Parameters
        ----------
        directions : ndarray of shape (..., 3)
            Need not be unit.
        dx, dy : ndarray of shape (..., 3), optional
            Change of the (unit) direction per pixel step in x and in y; with
            ``filter='mipmap'`` they set the mip level (module notes).

        Returns
        -------
        ndarray of shape (..., 3), float32
            Linear radiance times ``intensity``.
        """
        lead = np.shape(directions)[:-1]
        diff = _differentials(directions, dx, dy) if self.needs_footprints else None
        if diff is None:
            out = self._bilinear(np.reshape(directions, (-1, 3)))
        else:
            out = self._mipmapped(*diff)
        return (out * np.float32(self.intensity)).astype(np.float32, copy=False).reshape(*lead, 3)

    def _bilinear(self, directions: np.ndarray) -> np.ndarray:
        """One bilinear read per direction, (n, 3) -> (n, 3) float32, before ``intensity``."""
        raise NotImplementedError

    def _mipmapped(self, d: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Trilinear reads at the footprints of ``dx``, ``dy`` (each (n, 3)), (n, 3) float32, before ``intensity``."""
        raise NotImplementedError


@dataclass(frozen=True, kw_only=True)
class EquirectMap(_Lookup):
    """An equirectangular (latitude-longitude) environment map.

    Parameters
    ----------
    texture : Texture
        Linear RGB, width normally twice the height.
    up : tuple of 3 floats
        The axis of the poles (default +Z).
    intensity : float
        Scale applied to every lookup.
    filter : {'mipmap', 'bilinear'}
        How lookups with direction differentials are filtered (module notes).
    source : str, optional
        The file it was read from (kept for ``to_dict``).
    """

    texture: Texture
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    intensity: float = 1.0
    filter: str = "mipmap"
    source: str | None = None
    _cache: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.texture, Texture):
            raise InputError(f"EquirectMap texture must be a Texture, got {type(self.texture).__name__}")
        check_choice("environment filter", self.filter, ENV_FILTERS)
        object.__setattr__(self, "intensity", number(self.intensity, "environment intensity", minimum=0.0))
        object.__setattr__(self, "up", _vec3(self.up, "environment up"))

    def direction_to_uv(self, directions: np.ndarray) -> np.ndarray:
        """Texture coordinates (u, v) of directions, shape (..., 2)."""
        d, _ = unit_rows(np.asarray(directions, dtype=np.float64))
        e1, e2, u = _basis(self.up)
        phi = np.arctan2(d @ e2, d @ e1)
        theta = np.arcsin(np.clip(d @ u, -1.0, 1.0))
        # u decreases with azimuth (Blender): seen from inside, the image is not mirrored
        return np.stack([np.mod(0.5 - phi / (2 * math.pi), 1.0), 0.5 + theta / math.pi], axis=-1)

    def uv_to_direction(self, uv: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`direction_to_uv`, unit vectors of shape (..., 3)."""
        uv = np.asarray(uv, dtype=np.float64)
        e1, e2, u = _basis(self.up)
        phi = (0.5 - uv[..., 0]) * 2 * math.pi
        theta = (uv[..., 1] - 0.5) * math.pi
        c = np.cos(theta)[..., None]
        return c * (np.cos(phi)[..., None] * e1 + np.sin(phi)[..., None] * e2) + np.sin(theta)[..., None] * u

    def footprint(self, directions: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Level-0 texels covered by one pixel step ``dx``, ``dy`` (each (n, 3)) at ``directions`` (n, 3).

        The longer axis of the footprint in texels, through the Jacobian of
        :meth:`direction_to_uv`: du = (step . east) / (2 pi cos(theta)), dv =
        (step . north) / pi, so a step along a parallel at latitude theta covers
        1 / cos(theta) times the texels it covers at the equator. cos(theta) is
        floored at its value on the first row's centres, where the lookup clamps,
        so that the poles (where longitude is undefined) stay finite.
        """
        d, _ = unit_rows(np.asarray(directions, dtype=np.float64))
        e1, e2, up = _basis(self.up)
        phi = np.arctan2(d @ e2, d @ e1)[:, None]
        theta = np.arcsin(np.clip(d @ up, -1.0, 1.0))[:, None]
        east = np.cos(phi) * e2 - np.sin(phi) * e1
        north = np.cos(theta) * up - np.sin(theta) * (np.cos(phi) * e1 + np.sin(phi) * e2)
        cos_t = np.maximum(np.cos(theta[:, 0]), math.sin(math.pi / (2 * self.texture.height)))
        steps = [
            np.stack(
                [np.einsum("kc,kc->k", dd, east) / (2 * math.pi * cos_t), np.einsum("kc,kc->k", dd, north) / math.pi],
                axis=1,
            )
            for dd in (dx, dy)
        ]
        return footprint_texels(steps[0], steps[1], self.texture.shape[:2])

    def _bilinear(self, directions: np.ndarray) -> np.ndarray:
        """One bilinear read per direction (n, 3) -> (n, 3) float32, before ``intensity``."""
        uv = self.direction_to_uv(directions)
        # clamp v by hand so that u still wraps around the seam
        uv[..., 1] = np.clip(uv[..., 1], 0.5 / self.texture.height, 1 - 0.5 / self.texture.height)
        return _rgb(sample(self.texture, uv, filter="bilinear", address_mode="wrap"))

    def _mipmapped(self, d: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Trilinear mip-map reads (n, 3) float32, before ``intensity``; longitude wraps, latitude clamps."""
        if "mip" not in self._cache:
            self._cache["mip"] = MipMap(Texture(_rgb(self.texture.data)), "wrap")
        mip = self._cache["mip"]
        lam = mip.level_of(self.footprint(d, dx, dy))
        return mip.sample_levels(self.direction_to_uv(d), lam, clamp_axes=(False, True))

    def to_dict(self) -> dict:
        if self.source is None:
            raise InputError(
                "this environment map was built in memory: save it (save_texture) and load it from the file to write the scene"
            )
        return {
            "type": "equirect",
            "path": self.source,
            "up": list(self.up),
            "intensity": self.intensity,
            "filter": self.filter,
        }


@dataclass(frozen=True, kw_only=True)
class CubeMap(_Lookup):
    """A cube environment map: six square faces in the order of :data:`CUBE_FACES`.

    Parameters
    ----------
    faces : tuple of 6 Texture
        Linear RGB, all the same square size, in the order +x, -x, +y, -y, +z, -z.
    intensity : float
        Scale applied to every lookup.
    filter : {'mipmap', 'bilinear'}
        How lookups with direction differentials are filtered (module notes).
    source : str, optional
        The folder it was read from (files px, nx, py, ny, pz, nz + suffix).
    """

    faces: tuple
    intensity: float = 1.0
    filter: str = "mipmap"
    source: str | None = None
    _stack: np.ndarray = field(init=False, repr=False, compare=False)
    _cache: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        check_choice("environment filter", self.filter, ENV_FILTERS)
        object.__setattr__(self, "intensity", number(self.intensity, "environment intensity", minimum=0.0))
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
    def _face_projection(d: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(texture coordinates (..., 2), depth d.forward (...,)) of directions d on the plane of ``face``."""
        fwd = np.array([f[1] for f in CUBE_FACES])[face]
        up = np.array([f[2] for f in CUBE_FACES])[face]
        right = np.cross(fwd, up)
        depth = np.einsum("...i,...i->...", d, fwd)
        safe = np.where(depth > 0, depth, 1.0)  # behind the plane: the caller decides
        x = np.einsum("...i,...i->...", d, right) / safe
        y = np.einsum("...i,...i->...", d, up) / safe
        return np.stack([(x + 1) / 2, (y + 1) / 2], axis=-1), depth

    @staticmethod
    def direction_to_face_uv(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(face index (...,) int, texture coordinates (..., 2)) of directions."""
        d = np.asarray(directions, dtype=np.float64)
        axis = np.argmax(np.abs(d), axis=-1)
        negative = np.take_along_axis(d, axis[..., None], -1)[..., 0] < 0
        face = 2 * axis + negative
        # the depth is > 0 for every direction but the zero vector
        return face, CubeMap._face_projection(d, face)[0]

    def footprint(self, directions: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Level-0 texels covered by one pixel step ``dx``, ``dy`` (each (n, 3)) at ``directions`` (n, 3).

        d + dx and d + dy are projected onto the plane of d's face (continuing
        past its edge, so a footprint that straddles two faces is measured in the
        first); a step that leaves the face's half-space covers the whole map.
        """
        d, _ = unit_rows(np.asarray(directions, dtype=np.float64))
        face, uv = self.direction_to_face_uv(d)
        steps, behind = [], np.zeros(len(d), bool)
        for dd in (dx, dy):
            uv_step, depth = self._face_projection(d + dd, face)
            steps.append(uv_step - uv)
            behind |= depth <= 0
        texels = footprint_texels(steps[0], steps[1], (self.size, self.size))
        return np.where(behind, _HUGE_FOOTPRINT, texels)

    def _mipmapped(self, d: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Trilinear per-face mip-map reads (n, 3) float32, before ``intensity``."""
        if "mips" not in self._cache:
            self._cache["mips"] = [MipMap(Texture(face), "clamp") for face in self._stack]
        mips = self._cache["mips"]
        face, uv = self.direction_to_face_uv(d)
        lam = mips[0].level_of(self.footprint(d, dx, dy))
        out = np.empty((len(d), 3), dtype=np.float32)
        for f in np.unique(face):  # at most six vectorised reads
            rows = np.nonzero(face == f)[0]
            # clipping to the edge texels' centres keeps level 0 identical to the bilinear path below
            out[rows] = mips[f].sample_levels(uv[rows], lam[rows], clamp_axes=(True, True))
        return out

    def _bilinear(self, directions: np.ndarray) -> np.ndarray:
        """Bilinear within a face, (n, 3) -> (n, 3) float32, before ``intensity``."""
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
        return top * (1 - fy) + bottom * fy

    def to_dict(self) -> dict:
        if self.source is None:
            raise InputError("this cube map was built in memory: write it with `relief envmap` or save_cube_map first")
        return {"type": "cube", "path": self.source, "intensity": self.intensity, "filter": self.filter}


def cube_face_cameras(position, *, size: int):
    """The six cameras of :data:`CUBE_FACES` at ``position`` (90-degree fov, size x size)."""
    from ._camera import Camera

    p = np.asarray(_vec3(position, "envmap position"))
    return [
        Camera(eye=tuple(p), target=tuple(p + np.asarray(f)), up=u, fov=90.0, width=size, height=size)
        for _, f, u in CUBE_FACES
    ]


def _find_face(folder: Path, stem: str) -> Path:
    for suffix in (".exr", ".png", ".tif", ".tiff", ".npy", ".jpg"):
        p = folder / (stem + suffix)
        if p.is_file():
            return p
    raise InputError(f"cube map folder {folder} has no face {stem}.exr/.png: write one with `relief envmap`")


def envmap_from_dict(d: dict, *, base_dir: str | os.PathLike = ".") -> "EquirectMap | CubeMap":
    """An environment map from ``{"type": "equirect"|"cube", "path": ..., ...}``; paths relative to ``base_dir``."""
    d = table(d, "environment map")
    kind = d.pop("type", "equirect")
    if not isinstance(d.get("path"), str):
        raise InputError(
            f"environment map {kind!r} needs a 'path' string (an image for equirect, a folder for "
            f"cube), got {d.get('path')!r}"
        )
    raw = d.pop("path")
    path = Path(base_dir) / raw
    color_space = d.pop("color_space", "auto")
    # checked before the image is read
    intensity = number(d.pop("intensity", 1.0), "environment intensity", minimum=0.0)
    filter = d.pop("filter", "mipmap")
    check_choice("environment filter", filter, ENV_FILTERS)
    if kind == "equirect":
        up = d.pop("up", (0.0, 0.0, 1.0))
        check_keys(d, ("type", "path", "up", "intensity", "filter", "color_space"), "equirect environment")
        tex = decode_color_texture(load_texture(path), color_space)
        return EquirectMap(texture=tex, up=up, intensity=intensity, filter=filter, source=str(raw))
    if kind == "cube":
        check_keys(d, ("type", "path", "intensity", "filter", "color_space"), "cube environment")
        if path.is_file():
            # a cube map is six images, not one: a single file here is usually an equirect panorama
            raise InputError(
                f"cube map path {path} is a file: a cube map is a folder of six faces px, nx, py, ny, "
                "pz, nz (write one with `relief envmap`); for one panorama image use type = "
                '"equirect"'
            )
        if not path.is_dir():
            raise InputError(
                f"cube map folder not found: {path}: a cube map is a folder of six faces (write one "
                "with `relief envmap`)"
            )
        faces = tuple(
            decode_color_texture(load_texture(_find_face(path, FACE_STEMS[name])), color_space)
            for name, _, _ in CUBE_FACES
        )
        return CubeMap(faces=faces, intensity=intensity, filter=filter, source=str(raw))
    raise InputError(f"unknown environment map type {kind!r}: use 'equirect' or 'cube'")
