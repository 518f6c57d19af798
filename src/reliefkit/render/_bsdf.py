"""The reflectance model every technique shades with: Lambert + Blinn-Phong, with a mirror share.

Per light with unit direction L, at a hit with albedo A, unit shading normal N
and unit ray direction d (from the eye towards the surface), the factor of the
light's radiance reflected towards the eye is
``diffuse A max(0, N.L) + specular max(0, N.H)^shininess`` with
H = normalize(L - d). The integrator scales it by the light's visibility,
intensity and colour, and drops it where N.L <= 0; ``mirror`` is the share of
the radiance taken from the mirror direction instead of this local model (see
``reliefkit.render._integrator``).

All arithmetic is float32, in the order the renderer has always used, so that
images do not change by rounding when the shading code is reorganised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BlinnPhong", "mirror_directions"]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("kc,kc->k", a, b)


@dataclass(frozen=True, kw_only=True)
class BlinnPhong:
    """The lobes of one material (its scalar parameters; the albedo is per hit, from its textures).

    Parameters
    ----------
    diffuse, specular : float
        Weights of the Lambert and Blinn-Phong terms, >= 0.
    shininess : float
        Blinn-Phong exponent, > 0.
    mirror : float
        In [0, 1]: the share of the radiance taken from the mirror direction.
    """

    diffuse: float = 1.0
    specular: float = 0.0
    shininess: float = 32.0
    mirror: float = 0.0

    @classmethod
    def of(cls, material) -> "BlinnPhong":
        """The lobes of a :class:`~reliefkit.render.Material`."""
        return cls(
            diffuse=material.diffuse, specular=material.specular, shininess=material.shininess, mirror=material.mirror
        )

    def eval(
        self, albedo: np.ndarray, normal: np.ndarray, direction: np.ndarray, light_dir: np.ndarray, n_dot_l: np.ndarray
    ) -> np.ndarray:
        """The reflected radiance factor (k, 3) float32 of one light at k hits.

        Parameters
        ----------
        albedo : ndarray of shape (k, 3), float32
        normal : ndarray of shape (k, 3), float32
            Unit shading normals on the viewer's side.
        direction : ndarray of shape (k, 3), float32
            Unit ray directions (towards the surface).
        light_dir : ndarray of shape (k, 3), float32
            Unit directions towards the light.
        n_dot_l : ndarray of shape (k,), float32
            ``normal . light_dir`` (the integrator has it for its buffers already).
        """
        f32 = np.float32
        term = f32(self.diffuse) * albedo * np.maximum(n_dot_l, f32(0.0))[:, None]
        if self.specular > 0:
            half = light_dir - direction
            half /= np.maximum(np.sqrt(_dot(half, half)), f32(1e-12))[:, None]
            ndh = np.maximum(_dot(normal, half), f32(0.0))
            # an exponent per hit, not a scalar: numpy squares (and square-roots) for a scalar 2 (0.5), which
            # rounds differently from powf by up to an ulp, and images must not move with the code's shape
            exponent = np.full(len(ndh), self.shininess, dtype=f32)
            term += (f32(self.specular) * ndh**exponent)[:, None]
        return term


def mirror_directions(direction: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Unit mirror reflections r = d - 2 (d.n) n of unit ray directions ``direction`` about ``normal`` (k, 3)."""
    r = direction - 2.0 * _dot(direction, normal)[:, None] * normal
    r /= np.sqrt(_dot(r, r))[:, None]
    return r
