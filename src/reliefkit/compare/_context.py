"""The pair of renders every metric reads, and the per-pixel quantities they share.

Conventions (docs/metrics.md):

- ``B`` is the bump path (coarse mesh, perturbed shading normal), ``D`` the
  displacement path (displaced mesh, its own smooth normal); both come from
  :func:`reliefkit.render.render` with the same camera, lights and materials.
- Object pixels are those with ``object_id >= 0``; ground pixels ``object_id == -2``.
- Light-related metrics use one light, the *key light* (index ``light``,
  default 0): its shadow mask and its N.L buffers; :meth:`MetricContext.for_light`
  gives the same pair seen through another light (the ``per_light`` records).
- Image metrics compare *display-encoded* images: linear radiance clipped to
  [0, 1] and encoded with the sRGB transfer curve, so errors are in display
  units with data range 1 (what a viewer sees, and what FLIP's LDR mode expects).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..errors import InputError
from ._contours import mask_contours

# the image metrics' display encoding is the renderer's (exported here as srgb_encode)
from ..render import linear_to_srgb as srgb_encode

__all__ = ["MetricContext", "srgb_encode", "luminance"]

_LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


def luminance(image: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of a linear (H, W, 3) image, float32 (H, W)."""
    return (np.asarray(image, dtype=np.float32)[..., :3] @ _LUMA).astype(np.float32)


def _light_slice(a: np.ndarray, light: int) -> np.ndarray:
    a = np.asarray(a)
    return a[..., light] if a.ndim == 3 else a


def _light_crossings(crossings, light: int):
    """One light's tables of ``RenderResult.shadow_crossings`` (None without them)."""
    return None if crossings is None else tuple(_light_slice(t, light) for t in crossings)


@dataclass(frozen=True, kw_only=True, eq=False)
class MetricContext:
    """Two renders of one scene, bump (B) and displacement (D), plus what metrics need.

    Parameters
    ----------
    bump, disp : RenderResult
        The renders, same camera (same width and height) and same lights.
    light : int
        Index of the key light used by the shadow and N.L metrics.
    bump_image : ndarray of shape (H, W, 3), optional
        The bump path's linear image to compare, when it differs from
        ``bump.image`` (the shadow-terminator fix); default ``bump.image``.
    height : ndarray of shape (h, w), optional
        The height map (values in [0, 1], row 0 at the top), for the parallax
        prediction of the grazing metric.
    scale, midlevel : float
        Displacement = ``scale * (height - midlevel)``, mesh units.
    texture_shape : tuple of int, optional
        (rows, columns) of the texture whose texels the uv shift is counted
        in; default the height map's shape.
    grazing_angle : float
        Degrees; object pixels whose view ray meets the coarse normal at this
        angle or more form the *grazing* mask of the attribution.
    angle_bins : int
        Number of equal bins over [0, 90] degrees for the angle-binned error curve.
    terminator_band : int
        Half-width, pixels, of the band around the coarse terminator in which
        the terminator jump is measured.
    """

    bump: Any
    disp: Any
    light: int = 0
    bump_image: np.ndarray | None = field(default=None, repr=False)
    height: np.ndarray | None = field(default=None, repr=False)
    scale: float = 1.0
    midlevel: float = 0.5
    texture_shape: tuple[int, int] | None = None
    grazing_angle: float = 60.0
    angle_bins: int = 9
    terminator_band: int = 3

    def __post_init__(self) -> None:
        sb, sd = np.shape(self.bump.image), np.shape(self.disp.image)
        if sb != sd:
            raise InputError(
                f"the bump render is {sb[1]}x{sb[0]} px but the displacement render is {sd[1]}x{sd[0]}: "
                "render both with the same camera"
            )
        n_lights = self.n_lights
        if not 0 <= int(self.light) < max(n_lights, 1):
            raise InputError(f"light index {self.light} is out of range: the scene has {n_lights} light(s)")
        if int(self.terminator_band) != self.terminator_band or not 0 <= self.terminator_band <= 64:
            raise InputError(f"terminator_band must be a whole number of pixels in 0..64, got {self.terminator_band!r}")
        if not 0.0 < float(self.grazing_angle) < 90.0:
            raise InputError(f"grazing_angle must be in (0, 90) degrees, got {self.grazing_angle}")
        if int(self.angle_bins) < 1:
            raise InputError(f"angle_bins must be >= 1, got {self.angle_bins}")
        if self.height is not None:
            h = np.asarray(self.height, dtype=np.float32)
            if h.ndim == 3:
                h = h[..., 0]
            object.__setattr__(self, "height", h)
            if self.texture_shape is None:
                object.__setattr__(self, "texture_shape", tuple(h.shape[:2]))
        if self.bump_image is not None and np.shape(self.bump_image) != sb:
            raise InputError(f"bump_image must have shape {sb}, got {np.shape(self.bump_image)}")

    # -- sizes -----------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return tuple(np.shape(self.bump.image)[:2])

    @property
    def n_lights(self) -> int:
        """Number of lights in the renders (the last axis of the per-light buffers)."""
        return int(np.shape(self.bump.shadow)[-1]) if np.ndim(self.bump.shadow) == 3 else 1

    def for_light(self, light: int) -> "MetricContext":
        """This context with ``light`` as the key light (the same renders, its own cached masks)."""
        return self if light == self.light else dataclasses.replace(self, light=light)

    # -- masks -------------------------------------------------------------------
    @cached_property
    def obj_b(self) -> np.ndarray:
        return np.asarray(self.bump.object_id) >= 0

    @cached_property
    def obj_d(self) -> np.ndarray:
        return np.asarray(self.disp.object_id) >= 0

    @cached_property
    def obj_contours(self) -> tuple[list, list]:
        """Contours of ``obj_b`` and ``obj_d`` (:func:`mask_contours`), through the true outline where the
        renders located it (``render(refine_outlines=True)``)."""
        return (
            mask_contours(self.obj_b, self.bump.object_crossings),
            mask_contours(self.obj_d, self.disp.object_crossings),
        )

    @cached_property
    def obj_both(self) -> np.ndarray:
        return self.obj_b & self.obj_d

    @cached_property
    def ground_both(self) -> np.ndarray:
        return (np.asarray(self.bump.object_id) == -2) & (np.asarray(self.disp.object_id) == -2)

    @cached_property
    def object_region(self) -> np.ndarray:
        """Pixels of the object in either render and of its cast shadow in either: where bump mapping's
        errors are, whatever the size of the ground around them."""
        return self.obj_b | self.obj_d | self.shadow_ground_b | self.shadow_ground_d

    @cached_property
    def region(self) -> np.ndarray:
        """Pixels the image metrics average over: covered in either render."""
        return np.asarray(self.bump.coverage, bool) | np.asarray(self.disp.coverage, bool) | self.obj_b | self.obj_d

    # -- key-light buffers ---------------------------------------------------------
    @cached_property
    def shadow_b(self) -> np.ndarray:
        return _light_slice(self.bump.shadow, self.light).astype(bool)

    @cached_property
    def shadow_d(self) -> np.ndarray:
        return _light_slice(self.disp.shadow, self.light).astype(bool)

    @cached_property
    def ndl_b(self) -> np.ndarray:
        """N'.L of the bump path's shading normal."""
        return _light_slice(self.bump.n_dot_l_shading, self.light).astype(np.float32)

    @cached_property
    def ndl_coarse(self) -> np.ndarray:
        """N_g.L of the coarse mesh's smooth normal (bump path)."""
        return _light_slice(self.bump.n_dot_l_geometric, self.light).astype(np.float32)

    @cached_property
    def ndl_d(self) -> np.ndarray:
        """N.L of the displaced surface's normal (displacement path)."""
        return _light_slice(self.disp.n_dot_l_shading, self.light).astype(np.float32)

    # -- images ----------------------------------------------------------------------
    @cached_property
    def image_b(self) -> np.ndarray:
        img = self.bump.image if self.bump_image is None else self.bump_image
        return np.asarray(img, dtype=np.float32)[..., :3]

    @cached_property
    def image_d(self) -> np.ndarray:
        return np.asarray(self.disp.image, dtype=np.float32)[..., :3]

    @cached_property
    def enc_b(self) -> np.ndarray:
        return srgb_encode(self.image_b)

    @cached_property
    def enc_d(self) -> np.ndarray:
        return srgb_encode(self.image_d)

    @cached_property
    def luma_b(self) -> np.ndarray:
        return luminance(self.image_b)

    @cached_property
    def luma_d(self) -> np.ndarray:
        return luminance(self.image_d)

    @cached_property
    def sq_error(self) -> np.ndarray:
        """Per-pixel squared error of the display-encoded images, mean over RGB, (H, W)."""
        return np.mean((self.enc_b - self.enc_d) ** 2, axis=-1)

    @cached_property
    def flip(self) -> tuple[np.ndarray, float]:
        """FLIP error map (H, W) in [0, 1] (D is the reference) and its mean over the whole image."""
        import flip_evaluator

        if np.array_equal(self.enc_b, self.enc_d):
            # FLIP of identical images is exactly zero; skip its filters
            return np.zeros(self.shape, np.float32), 0.0
        err, mean, _ = flip_evaluator.evaluate(
            np.ascontiguousarray(self.enc_d),
            np.ascontiguousarray(self.enc_b),
            "LDR",
            inputsRGB=True,
            applyMagma=False,
            computeMeanError=True,
        )
        err = np.asarray(err, dtype=np.float32)
        if err.ndim == 3:
            err = err[..., 0]
        return err, float(mean)

    # -- geometry ----------------------------------------------------------------------
    @cached_property
    def view_angle(self) -> np.ndarray:
        """Degrees between the view ray and the coarse normal, (H, W); NaN off the bump object."""
        n = np.asarray(self.bump.geometric_normal, dtype=np.float64)
        v = np.asarray(self.bump.view_dir, dtype=np.float64)
        nn = np.linalg.norm(n, axis=-1) * np.linalg.norm(v, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.abs(np.sum(n * v, axis=-1)) / nn
        ang = np.degrees(np.arccos(np.clip(c, 0.0, 1.0)))
        return np.where(self.obj_b & (nn > 0), ang, np.nan).astype(np.float32)

    # -- error masks (docs/metrics.md) ------------------------------------------------
    @cached_property
    def silhouette_mask(self) -> np.ndarray:
        """Error 2: pixels covered by the object in exactly one render."""
        return self.obj_b ^ self.obj_d

    @cached_property
    def shadow_ground_b(self) -> np.ndarray:
        return self.ground_both & self.shadow_b

    @cached_property
    def shadow_ground_d(self) -> np.ndarray:
        return self.ground_both & self.shadow_d

    @cached_property
    def shadow_contours(self) -> tuple[list, list]:
        """Contours of ``shadow_ground_b`` and ``shadow_ground_d``, through the key light's shadow
        outlines where the renders located them (see ``obj_contours``)."""
        return (
            mask_contours(self.shadow_ground_b, _light_crossings(self.bump.shadow_crossings, self.light)),
            mask_contours(self.shadow_ground_d, _light_crossings(self.disp.shadow_crossings, self.light)),
        )

    @cached_property
    def cast_shadow_mask(self) -> np.ndarray:
        """Error 3: ground pixels (seen in both) shadowed in exactly one render."""
        return self.shadow_ground_b ^ self.shadow_ground_d

    @cached_property
    def lit_b(self) -> np.ndarray:
        """Object pixels the bump path lights by the key light: N'.L > 0 and unoccluded."""
        return self.obj_b & (self.ndl_b > 0) & ~self.shadow_b

    @cached_property
    def self_shadow_mask(self) -> np.ndarray:
        """Error 4: object pixels D's own geometry occludes (while facing the light) but B lights."""
        return self.obj_both & self.lit_b & self.shadow_d & (self.ndl_d > 0)

    @cached_property
    def averted_coarse_mask(self) -> np.ndarray:
        """The bump normal faces the key light while the coarse normal faces away (N'.L > 0 >= N_g.L)."""
        return self.obj_b & (self.ndl_b > 0) & (self.ndl_coarse <= 0)

    @cached_property
    def averted_true_mask(self) -> np.ndarray:
        """The bump normal faces the key light while the displaced surface faces away (N'.L > 0 >= N_D.L)."""
        return self.obj_both & (self.ndl_b > 0) & (self.ndl_d <= 0)

    @cached_property
    def averted_mask(self) -> np.ndarray:
        """Error 5: the bump normal faces the key light while the coarse or the true normal faces away."""
        return self.averted_coarse_mask | self.averted_true_mask

    @cached_property
    def grazing_mask(self) -> np.ndarray:
        """Error 1 (attribution only): object pixels seen at ``grazing_angle`` or flatter."""
        with np.errstate(invalid="ignore"):
            return self.obj_both & (self.view_angle >= self.grazing_angle)

    @cached_property
    def attribution_labels(self) -> np.ndarray:
        """:func:`reliefkit.compare.attribution_labels`, once for the attribution metric and the masks picture."""
        from ._image_metrics import attribution_labels  # not at the top: _image_metrics imports this module

        return attribution_labels(self)

    # -- texel density for the parallax prediction --------------------------------------
    @cached_property
    def texels_per_unit(self) -> np.ndarray:
        """Texels per mesh unit on the coarse surface at each pixel, (H, W); NaN where unknown.

        Estimated from neighbouring pixels of the bump render: the uv step (in
        texels) over the position step, averaged over the horizontal and
        vertical neighbours that lie on the same object (isotropic estimate).
        """
        if self.texture_shape is None:
            return np.full(self.shape, np.nan, np.float32)
        rows, cols = self.texture_shape
        uv = np.asarray(self.bump.uv, dtype=np.float64)
        texels = np.array([cols, rows], dtype=np.float64)
        pos = np.asarray(self.bump.position, dtype=np.float64)
        oid = np.asarray(self.bump.object_id)
        total = np.zeros(self.shape)
        count = np.zeros(self.shape)
        for axis in (0, 1):
            step = np.diff(uv, axis=axis)
            duv = np.linalg.norm(step * texels, axis=-1)
            dp = np.linalg.norm(np.diff(pos, axis=axis), axis=-1)
            a, b = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
            a2, b2 = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
            # a uv seam between neighbours shows up as a jump of a large part of the atlas: leave it out
            ok = (oid[a, b] >= 0) & (oid[a, b] == oid[a2, b2]) & (dp > 0) & (np.abs(step).max(axis=-1) < 0.1)
            ratio = np.where(ok, duv / np.where(dp > 0, dp, 1.0), 0.0)
            for sl in ((a, b), (a2, b2)):
                total[sl] += ratio
                count[sl] += ok
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, total / count, np.nan).astype(np.float32)
