"""Materials: base colour, texture layers with blend modes, shading-normal sources.

Texture fields accept a :class:`~reliefkit.textures.Texture` or a file path; a
path is read when the material is made and remembered for ``to_dict``. Colour
textures (base colour, layers) are decoded to linear RGB (``color_space``; 8-bit
files are sRGB under ``auto``); data maps (normal, height, bump, masks) are
linear, as docs/conventions.md requires.

Texture filters for colour textures (``texture_filter``):
``nearest`` and ``bilinear`` read one point per pixel sample; ``mipmap`` reads a
trilinear mip-map with the pixel footprint from ray differentials; ``sat`` the
average over the footprint's axis-aligned bounding box in UV from a summed-area
table. Data maps are always read bilinearly (averaging normals or heights over a
footprint would change the shading, not anti-alias it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from .._choices import NORMAL_MAP_Y
from ..errors import InputError, check_choice
from ..textures import Texture, TextureTransform, check_normal_map, load_texture, normal_map_convention, sample
from ..textures import MipMap, SummedAreaTable, footprint_texels
from ._color import COLOR_SPACES, _rgb, decode_color_texture
from ._lights import _colour
from ._tables import check_field_keys as _check_keys
from ._tables import number, table, tables
from ._techniques import TECHNIQUES

__all__ = ["Material", "Layer", "SHADING_MODES", "TEXTURE_FILTERS", "BLEND_MODES"]

# one per technique: a new shading mode is a new class in _techniques
SHADING_MODES = tuple(TECHNIQUES)
TEXTURE_FILTERS = ("nearest", "bilinear", "mipmap", "sat")
LAYER_ADDRESS_MODES = ("wrap", "clamp", "mirror", "border")
LAYER_KINDS = ("color", "bump")
BLEND_MODES = ("mix", "multiply", "add", "subtract", "screen", "overlay", "darken", "lighten")


def _load(value, what: str, base_dir=None) -> tuple[Texture | None, str | None]:
    """(texture, source path) of a Texture, a path or None."""
    if value is None or isinstance(value, Texture):
        return value, None
    if isinstance(value, (str, os.PathLike)):
        path = Path(base_dir or ".") / value
        try:
            return load_texture(path), str(value)
        except InputError as exc:
            raise InputError(f"{what}: {exc}") from None
    if isinstance(value, np.ndarray):
        return Texture(value), None
    raise InputError(f"{what} must be a Texture, an image path or None, got {type(value).__name__}")


def _transform(value, what: str) -> TextureTransform | None:
    """``value`` (None, a TextureTransform or a scene table of its coefficients) as a TextureTransform.

    A scene file's table is checked key by key, so that a typo (``scal``) or a
    wrong type (``[1, 2]``, ``"2"``) names the key instead of reaching the
    constructor's ``TypeError``.
    """
    if value is None or isinstance(value, TextureTransform):
        return value
    d = table(value, what)
    _check_keys(TextureTransform, d, what)
    return TextureTransform(**{k: number(v, f"{what} {k}") for k, v in d.items()})


def _check_transform(value, what: str) -> None:
    if value is not None and not isinstance(value, TextureTransform):
        raise InputError(
            f"{what} must be a TextureTransform (a table of a_u, b_u, c_u, a_v, b_v, c_v in a scene "
            f"file) or None, got {type(value).__name__} {value!r}"
        )


def _blend(mode: str, base: np.ndarray, top: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Blend ``top`` over ``base`` (both (n, 3) linear RGB) with coverage ``alpha`` (n, 1)."""
    if mode == "mix":
        mixed = top
    elif mode == "multiply":
        mixed = base * top
    elif mode == "add":
        mixed = base + top
    elif mode == "subtract":
        mixed = np.maximum(base - top, 0.0)
    elif mode == "screen":
        mixed = 1.0 - (1.0 - base) * (1.0 - top)
    elif mode == "overlay":
        mixed = np.where(base < 0.5, 2 * base * top, 1.0 - 2 * (1.0 - base) * (1.0 - top))
    elif mode == "darken":
        mixed = np.minimum(base, top)
    else:  # lighten
        mixed = np.maximum(base, top)
    return base + (mixed - base) * alpha


class _Sampler:
    """A texture with its lazily built mip-map and summed-area table."""

    def __init__(self, texture: Texture, address_mode: str) -> None:
        self.texture = texture
        self.address_mode = "clamp" if address_mode == "border" else address_mode
        self._mip: MipMap | None = None
        self._sat: SummedAreaTable | None = None

    def __call__(self, st: np.ndarray, dst_dx, dst_dy, filter: str) -> np.ndarray:
        if filter in ("nearest", "bilinear") or dst_dx is None:
            return sample(
                self.texture,
                st,
                filter="nearest" if filter == "nearest" else "bilinear",
                address_mode=self.address_mode,
            )
        if filter == "mipmap":
            if self._mip is None:
                self._mip = MipMap(self.texture, self.address_mode)
            return self._mip.sample(st, footprint_texels(dst_dx, dst_dy, self.texture.shape[:2]))
        if self._sat is None:
            self._sat = SummedAreaTable(self.texture, self.address_mode)
        half = 0.5 * (np.abs(dst_dx) + np.abs(dst_dy))
        return self._sat.box(st, half)


def _uv_gradient(read, uv: np.ndarray, transform: TextureTransform | None, width: int, height: int) -> np.ndarray:
    """d h/d(u, v) per point (n, 2) by central differences one texel wide in texture space.

    ``read(st)`` gives the height (float64, shape (k,)) at texture coordinates
    ``st`` (k, 2); ``width`` and ``height`` (texels) set the step. The
    derivatives in (s, t) are taken to (u, v) by the chain rule through M_T.
    """
    st = uv if transform is None else transform.to_texture(uv)
    ds, dt = 1.0 / width, 1.0 / height
    offsets = np.array([[ds, 0.0], [-ds, 0.0], [0.0, dt], [0.0, -dt]])
    h = read((st[None, :, :] + offsets[:, None, :]).reshape(-1, 2)).reshape(4, -1)
    grad = np.stack([(h[0] - h[1]) / (2 * ds), (h[2] - h[3]) / (2 * dt)], axis=1)
    if transform is not None:
        grad = grad @ transform.jacobian()  # d h/d(u,v) = d h/d(s,t) . d(s,t)/d(u,v)
    return grad


def _texture_coords(transform: TextureTransform | None, uv, duv_dx, duv_dy):
    """(s, t) and their screen derivatives under M_T^-1."""
    if transform is None or transform.is_identity():
        return uv, duv_dx, duv_dy
    jac = transform.jacobian()
    st = transform.to_texture(uv)
    if duv_dx is None:
        return st, None, None
    return st, duv_dx @ jac.T, duv_dy @ jac.T


@dataclass(frozen=True, kw_only=True)
class Layer:
    """One texture layer: blended over the base colour, or (``kind='bump'``) added to the bumps.

    Parameters
    ----------
    texture : Texture, path or tuple of 3 floats
        The layer's colour (RGB, gray, or with alpha as the last of 2 or 4 channels);
        for a bump layer, its height map (first channel).
    kind : {'color', 'bump'}
        ``bump`` layers are the bumps among multi-texturing layers: each
        adds the derivatives of ``bump_scale * opacity * mask * (h - midlevel)`` to
        the Blinn perturbation of a ``shading='bump'`` material, in layer order
        (derivatives add, so the order does not change the result).
    bump_scale : float
        Height scale of a bump layer, mesh units per map unit.
    blend : str
        One of :data:`BLEND_MODES`; ``mix`` is "normal" alpha compositing.
    opacity : float
        In [0, 1], multiplies the coverage.
    mask : Texture or path, optional
        Linear coverage map (first channel), e.g. a dirt mask.
    transform : TextureTransform, optional
        M_T of this layer (texture placed on the surface's (u, v)).
    address_mode : {'wrap', 'clamp', 'mirror', 'border'}
        ``border`` makes the layer transparent outside [0, 1]^2 (a decal).
    color_space : {'auto', 'srgb', 'linear'}
    sources : dict
        File paths of the texture fields given as paths (filled in on creation;
        ``to_dict`` writes them).
    """

    #: The fields that may be read from an image file (their paths are in ``sources``).
    PATH_FIELDS: ClassVar[tuple[str, ...]] = ("texture", "mask")

    texture: object
    kind: str = "color"
    bump_scale: float = 1.0
    blend: str = "mix"
    opacity: float = 1.0
    mask: object = None
    transform: TextureTransform | None = None
    address_mode: str = "wrap"
    color_space: str = "auto"
    sources: dict = field(default_factory=dict)
    _samplers: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        check_choice("layer kind", self.kind, LAYER_KINDS)
        if self.texture is None:
            raise InputError(
                "a layer needs a 'texture' (an image path; a colour layer may give a constant [r, g, b] instead)"
            )
        if self.kind == "bump" and isinstance(self.texture, (tuple, list)):
            raise InputError("a bump layer needs a height map texture, not a constant colour")
        # number() refuses strings ("0.01" would pass float() here and fail mid-render) and bools
        object.__setattr__(self, "bump_scale", number(self.bump_scale, "layer bump_scale"))
        check_choice("layer blend mode", self.blend, BLEND_MODES)
        check_choice("layer address mode", self.address_mode, LAYER_ADDRESS_MODES)
        check_choice("layer color_space", self.color_space, COLOR_SPACES)
        opacity = number(self.opacity, "layer opacity")
        if not 0.0 <= opacity <= 1.0:
            raise InputError(f"layer opacity must be in [0, 1], got {self.opacity}")
        object.__setattr__(self, "opacity", opacity)
        _check_transform(self.transform, "layer transform")
        sources = dict(self.sources)
        if isinstance(self.texture, (tuple, list)):
            object.__setattr__(self, "texture", _colour(self.texture, "layer colour"))
        else:
            tex, src = _load(self.texture, "layer texture")
            if tex is None:
                raise InputError("a layer needs a texture (image or path) or a constant colour")
            if src:
                sources["texture"] = src
            # a bump layer's height is data: linear, never sRGB-decoded (docs/conventions.md)
            if self.kind == "bump":
                object.__setattr__(self, "texture", tex.luminance() if tex.channels > 2 else tex)
                self._samplers["texture"] = _Sampler(self.texture, self.address_mode)
            else:
                # the field keeps the texture as given and only the sampler reads it decoded, so that
                # a copy of the layer (dataclasses.replace) does not decode sRGB a second time
                object.__setattr__(self, "texture", tex)
                self._samplers["texture"] = _Sampler(decode_color_texture(tex, self.color_space), self.address_mode)
        mask, src = _load(self.mask, "layer mask")
        if src:
            sources["mask"] = src
        object.__setattr__(self, "mask", mask)
        if mask is not None:
            self._samplers["mask"] = _Sampler(mask, self.address_mode)
        object.__setattr__(self, "sources", sources)

    @property
    def uses_uvs(self) -> bool:
        return isinstance(self.texture, Texture) or self.mask is not None

    def height_derivatives(self, uv: np.ndarray, midlevel: float) -> np.ndarray:
        """(b_u, b_v) of a bump layer at ``uv`` (n, 2): central differences of its masked height, (n, 2)."""

        def height(st: np.ndarray) -> np.ndarray:
            h = self._samplers["texture"](st, None, None, "bilinear")[:, 0].astype(np.float64) - midlevel
            if self.mask is not None:
                h = h * self._samplers["mask"](st, None, None, "bilinear")[:, 0]
            if self.address_mode == "border":
                h = h * np.all((st >= 0.0) & (st <= 1.0), axis=1)
            return h

        grad = _uv_gradient(height, uv, self.transform, self.texture.width, self.texture.height)
        return self.bump_scale * self.opacity * grad

    def apply(self, base: np.ndarray, uv, duv_dx, duv_dy, filter: str) -> np.ndarray:
        """Blend this layer over ``base`` (n, 3) at surface coordinates ``uv`` (n, 2); bump layers pass."""
        if self.kind == "bump":
            return base
        n = len(base)
        st, dx, dy = _texture_coords(self.transform, uv, duv_dx, duv_dy)
        alpha = np.full((n, 1), self.opacity, dtype=np.float32)
        if isinstance(self.texture, Texture):
            t = self._samplers["texture"](st, dx, dy, filter)
            rgb = _rgb(t)
            if t.shape[1] in (2, 4):
                alpha = alpha * t[:, -1:]
        else:
            rgb = np.broadcast_to(np.asarray(self.texture, dtype=np.float32), (n, 3))
        if self.mask is not None:
            alpha = alpha * self._samplers["mask"](st, dx, dy, filter)[:, :1]
        if self.address_mode == "border":
            inside = np.all((st >= 0.0) & (st <= 1.0), axis=1)
            alpha = alpha * inside[:, None]
        return _blend(self.blend, base, rgb, alpha).astype(np.float32)

    def to_dict(self) -> dict:
        d: dict = {
            "blend": self.blend,
            "opacity": self.opacity,
            "address_mode": self.address_mode,
            "color_space": self.color_space,
        }
        if self.kind != "color":
            d["kind"] = self.kind
            d["bump_scale"] = self.bump_scale
        if isinstance(self.texture, Texture):
            d["texture"] = _source(self.sources, "texture", "layer texture")
        else:
            d["texture"] = list(self.texture)
        if self.mask is not None:
            d["mask"] = _source(self.sources, "mask", "layer mask")
        if self.transform is not None:
            d["transform"] = self.transform.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict, *, base_dir=None) -> "Layer":
        d = table(d, "layer")
        _check_keys(cls, d, "layer")
        if "texture" not in d:
            raise InputError(
                "a layer needs a 'texture' (an image path; a colour layer may give a constant [r, g, b] instead)"
            )
        sources = {}
        for key in cls.PATH_FIELDS:
            if isinstance(d.get(key), str):
                sources[key] = d[key]
                d[key], _ = _load(d[key], f"layer {key}", base_dir)
        if "transform" in d:
            d["transform"] = _transform(d["transform"], "layer transform")
        try:
            return cls(**d, sources=sources)
        except TypeError as exc:
            raise InputError(f"bad layer description: {exc}") from None


def _source(sources: dict, key: str, what: str) -> str:
    if key not in sources:
        raise InputError(
            f"the {what} was given in memory, so the scene cannot be written: "
            "save it as an image and pass its path instead"
        )
    return sources[key]


@dataclass(frozen=True, kw_only=True)
class Material:
    """Surface appearance: Lambert + Blinn-Phong + mirror, and the shading-normal source.

    Parameters
    ----------
    base_color : tuple of 3 floats, Texture or path
        Linear RGB albedo, or a colour texture (decoded per ``color_space``).
    diffuse, specular : float
        Weights of the Lambert and Blinn-Phong terms, >= 0.
    shininess : float
        Blinn-Phong exponent, > 0.
    mirror : float
        In [0, 1]: share of the radiance taken from the mirror direction (one
        ray-traced bounce, or ``environment`` when given).
    shading : {'geometric', 'normal_map', 'bump'}
        The technique that shades it: where the shading normal comes from (see
        ``reliefkit.render._techniques``).
    normal_map : Texture or path, optional
        Tangent-space normal map (MikkTSpace), rgb = (n + 1) / 2.
    normal_map_y : {'opengl', 'directx'}, optional
        Green-channel convention of the normal map (DirectX flips it). Default
        (None): the ``reliefkit:y`` tag of a normal map given as a path (written
        by ``relief bake --y``), else ``'opengl'``; an explicit value wins over
        the tag. A map tagged as another kind (``bump.png``) or as object space
        is refused (:func:`reliefkit.textures.normal_map_convention`).
    height_map : Texture or path, optional
        Height for ``bump`` (first channel): derivatives by central differences
        of one texel, times ``bump_scale`` (mesh units per unit of the map).
    bump_map : Texture or path, optional
        Baked derivative map for ``bump``: channels (b_u, b_v) in height units per
        UV unit. Float maps (EXR, NPY) are decoded as ``bump_scale * value``,
        integer maps (PNG) as ``bump_scale * 2 (value - 0.5)`` -- the encoding of
        ``relief bake``'s ``bump.png``, whose ``bump_scale`` is in ``bake.json``.
        Used instead of ``height_map`` when both are given.
    bump_scale : float
        Height (or derivative) scale, mesh units per map unit.
    midlevel : float
        Height map value of the undisplaced surface (docs/conventions.md); it shifts
        heights, so it does not change bump normals, and is kept for consistency
        with the displacement path.
    layers : tuple of Layer
        Blended over the base colour in order.
    texture_filter : {'nearest', 'bilinear', 'mipmap', 'sat'}
        Filter of the colour textures.
    address_mode : {'wrap', 'clamp', 'mirror'}
        Addressing of the material's own maps.
    transform : TextureTransform, optional
        M_T of the material's own maps.
    color_space : {'auto', 'srgb', 'linear'}
        Encoding of a base-colour texture.
    environment : EquirectMap or CubeMap, optional
        When given, the mirror term reads it along the reflection direction (the
        classic environment mapping) instead of tracing a ray.
    terminator_fix : bool
        Scale each light's contribution by Chiang, Li & Burley's (2019)
        shadow-terminator term G = -g^3 + g^2 + g, g = min(1, (N_g.L) / ((N_s.L)
        (N_g.N_s))) with the geometric (coarse) normal N_g and the shading normal
        N_s, which darkens bump/normal-mapped light that the coarse surface could
        not receive. Off by default (the plain bump path).
    sources : dict
        File paths of the texture fields given as paths (filled in on creation;
        ``to_dict`` writes them).

    Notes
    -----
    A field given as a path is read when the material is made (so that a bad
    file fails at once, where it is named) and its path kept in ``sources``:
    :data:`PATH_FIELDS` (and ``Layer.PATH_FIELDS``) name those fields once for
    writing the material back, for rebasing a saved scene's paths and, through
    :meth:`paths`, for listing the files a render reads.
    """

    #: The fields that may be read from an image file (their paths are in ``sources``).
    PATH_FIELDS: ClassVar[tuple[str, ...]] = ("base_color", "normal_map", "height_map", "bump_map")

    base_color: object = (0.8, 0.8, 0.8)
    diffuse: float = 1.0
    specular: float = 0.0
    shininess: float = 32.0
    mirror: float = 0.0
    shading: str = "geometric"
    normal_map: object = None
    normal_map_y: str | None = None
    height_map: object = None
    bump_map: object = None
    bump_scale: float = 1.0
    midlevel: float = 0.5
    layers: tuple = ()
    texture_filter: str = "mipmap"
    address_mode: str = "wrap"
    transform: TextureTransform | None = None
    color_space: str = "auto"
    environment: object = None
    terminator_fix: bool = False
    sources: dict = field(default_factory=dict)
    _samplers: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        check_choice("shading mode", self.shading, SHADING_MODES)
        check_choice("texture filter", self.texture_filter, TEXTURE_FILTERS)
        check_choice("address mode", self.address_mode, ("wrap", "clamp", "mirror"))
        check_choice("color_space", self.color_space, COLOR_SPACES)
        if self.normal_map_y is not None:
            check_choice("normal_map_y", self.normal_map_y, NORMAL_MAP_Y)
        if not isinstance(self.terminator_fix, (bool, np.bool_)):
            raise InputError(f"material terminator_fix must be true or false, got {self.terminator_fix!r}")
        object.__setattr__(self, "terminator_fix", bool(self.terminator_fix))
        _check_transform(self.transform, "material transform")
        if self.normal_map_y is None:
            # a path given here is read relative to the working folder, as _load reads it
            tagged = (
                normal_map_convention(self.normal_map) if isinstance(self.normal_map, (str, os.PathLike)) else "opengl"
            )
            object.__setattr__(self, "normal_map_y", tagged)
        elif isinstance(self.normal_map, (str, os.PathLike)):
            normal_map_convention(self.normal_map)
        for name in ("diffuse", "specular"):
            object.__setattr__(self, name, number(getattr(self, name), f"material {name}", minimum=0.0))
        object.__setattr__(self, "shininess", number(self.shininess, "material shininess", positive=True))
        if not 0.0 <= number(self.mirror, "material mirror") <= 1.0:
            raise InputError(f"material mirror must be in [0, 1], got {self.mirror}")
        number(self.bump_scale, "material bump_scale")
        number(self.midlevel, "material midlevel")
        sources = dict(self.sources)
        for name in self.PATH_FIELDS:
            value = getattr(self, name)
            if name == "base_color" and isinstance(value, (tuple, list)):
                object.__setattr__(self, name, _colour(value, "base_color"))
                continue
            tex, src = _load(value, f"material {name}")
            if src:
                sources[name] = src
            if tex is not None and name == "normal_map":  # a grey image here is a height map given by mistake
                tex = check_normal_map(tex, src or "material normal_map")
            if tex is not None and name == "height_map" and tex.channels > 2:
                # an RGB height map means its luminance, as reliefkit.displace and compare read it
                tex = tex.luminance()
            object.__setattr__(self, name, tex)
            if tex is not None:
                # the base colour is decoded for its sampler only (the field keeps what was given),
                # so that a copy of the material does not decode sRGB a second time
                read = decode_color_texture(tex, self.color_space) if name == "base_color" else tex
                self._samplers[name] = _Sampler(read, self.address_mode)
        object.__setattr__(self, "sources", sources)
        layers = tuple(self.layers)
        if not all(isinstance(layer, Layer) for layer in layers):
            raise InputError("material layers must be Layer objects (or dicts in a scene file)")
        object.__setattr__(self, "layers", layers)
        TECHNIQUES[self.shading].check(self)
        if self.bump_map is not None and self.bump_map.channels < 2:
            raise InputError(f"bump_map needs two channels (b_u, b_v), got {self.bump_map.channels}")

    # -- what the renderer asks ------------------------------------------------
    @property
    def uv_needs(self) -> list[str]:
        """Names of the inputs that read textures through the mesh's UVs."""
        needs = [n for n in self.PATH_FIELDS if isinstance(getattr(self, n), Texture)]
        if self.shading == "geometric":
            needs = [n for n in needs if n == "base_color"]
        return needs + ["layers"] * any(layer.uses_uvs for layer in self.layers)

    @property
    def needs_footprints(self) -> bool:
        return self.texture_filter in ("mipmap", "sat") and (
            isinstance(self.base_color, Texture) or any(layer.uses_uvs for layer in self.layers)
        )

    def albedo(self, uv, duv_dx, duv_dy, n: int, filter: str | None = None) -> np.ndarray:
        """Linear base colour after all layers, shape (n, 3) float32."""
        filter = filter or self.texture_filter
        if isinstance(self.base_color, Texture):
            st, dx, dy = _texture_coords(self.transform, uv, duv_dx, duv_dy)
            out = _rgb(self._samplers["base_color"](st, dx, dy, filter))
        else:
            out = np.tile(np.asarray(self.base_color, dtype=np.float32), (n, 1))
        for layer in self.layers:
            out = layer.apply(out, uv, duv_dx, duv_dy, filter)
        return out

    def read_map(self, name: str, uv: np.ndarray) -> np.ndarray:
        """Bilinear read of a data map at surface coordinates, shape (n, C) float32."""
        st, _, _ = _texture_coords(self.transform, uv, None, None)
        return self._samplers[name](st, None, None, "bilinear")

    def height_map_derivatives(self, uv: np.ndarray) -> np.ndarray:
        """(b_u, b_v) of the height map at surface coordinates ``uv`` (n, 2), mesh units per UV unit.

        ``bump_scale`` times the central differences of the map, one texel wide.
        """
        sampler = self._samplers["height_map"]

        def height(st: np.ndarray) -> np.ndarray:
            return sampler(st, None, None, "bilinear")[:, 0].astype(np.float64)

        return self.bump_scale * _uv_gradient(height, uv, self.transform, self.height_map.width, self.height_map.height)

    # -- serialisation ---------------------------------------------------------
    def paths(self) -> list[str]:
        """The image files this material's textures were read from, as given (relative to where they were read).

        Its own :data:`PATH_FIELDS` in that order, then each layer's
        ``Layer.PATH_FIELDS``; textures given in memory have none. The
        environment map is not a texture of the material and is not listed (its
        ``source`` may be a cube map's folder).
        """
        found = [self.sources[name] for name in self.PATH_FIELDS if name in self.sources]
        for layer in self.layers:
            found.extend(layer.sources[name] for name in layer.PATH_FIELDS if name in layer.sources)
        return found

    def to_dict(self) -> dict:
        d: dict = {}
        for name in (
            "diffuse",
            "specular",
            "shininess",
            "mirror",
            "shading",
            "normal_map_y",
            "bump_scale",
            "midlevel",
            "texture_filter",
            "address_mode",
            "color_space",
            "terminator_fix",
        ):
            value = getattr(self, name)
            if value is not None:
                d[name] = value
        for name in self.PATH_FIELDS:
            value = getattr(self, name)
            if isinstance(value, Texture):
                d[name] = _source(self.sources, name, f"material {name}")
            elif value is not None:
                d[name] = list(value)
        if self.layers:
            d["layers"] = [layer.to_dict() for layer in self.layers]
        if self.transform is not None:
            d["transform"] = self.transform.to_dict()
        if self.environment is not None:
            d["environment"] = self.environment.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict, *, base_dir=None) -> "Material":
        from ._envmap import envmap_from_dict

        d = table(d, "material")
        _check_keys(cls, d, "material")
        sources = {}
        for name in cls.PATH_FIELDS:
            if isinstance(d.get(name), str):
                if name == "normal_map":
                    # the tags are read where the scene resolves the path (its folder), as the quick form
                    # reads them; an explicit normal_map_y wins over the tag
                    y = normal_map_convention(Path(base_dir or ".") / d[name], what=f"material {name}")
                    d.setdefault("normal_map_y", y)
                sources[name] = d[name]
                d[name], _ = _load(d[name], f"material {name}", base_dir)
        d["layers"] = tuple(Layer.from_dict(x, base_dir=base_dir) for x in tables(d.get("layers", []), "layers"))
        if "transform" in d:
            d["transform"] = _transform(d["transform"], "material transform")
        if "environment" in d:
            d["environment"] = envmap_from_dict(d["environment"], base_dir=base_dir or ".")
        try:
            return cls(**d, sources=sources)
        except TypeError as exc:
            raise InputError(f"bad material description: {exc}") from None
