"""Directional and point lights.

Radiometry is deliberately simple (the classic local model): a directional light
of intensity I gives a white Lambert surface the radiance ``I max(0, N.L)`` --
no 1/pi -- and a point light ``I max(0, N.L) / d^2`` at distance d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._camera import _unit, _vec3, direction_from_angles
from ._tables import check_field_keys, number, table

__all__ = ["DirectionalLight", "PointLight", "light_from_dict"]


def _colour(value, name: str) -> tuple[float, float, float]:
    c = _vec3(value, name, "r, g, b")
    if min(c) < 0:
        raise InputError(f"{name} must be non-negative (linear RGB), got {value!r}")
    return c


@dataclass(frozen=True, kw_only=True)
class DirectionalLight:
    """A light at infinity (the sun).

    Parameters
    ----------
    direction_to_light : tuple of 3 floats
        Direction from the surface *towards* the light (normalised on creation).
    intensity : float
        Radiance scale, >= 0.
    color : tuple of 3 floats
        Linear RGB.
    cast_shadows : bool
        Trace shadow rays towards the light.
    """

    direction_to_light: tuple[float, float, float] = (0.0, 0.0, 1.0)
    intensity: float = 1.0
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    cast_shadows: bool = True

    def __post_init__(self) -> None:
        # Python floats: to_dict must hold plain numbers, not numpy scalars
        object.__setattr__(
            self, "direction_to_light", tuple(float(x) for x in _unit(self.direction_to_light, "direction_to_light"))
        )
        object.__setattr__(self, "color", _colour(self.color, "light color"))
        object.__setattr__(self, "intensity", number(self.intensity, "light intensity", minimum=0.0))
        if not isinstance(self.cast_shadows, (bool, np.bool_)):
            raise InputError(f"light cast_shadows must be true or false, got {self.cast_shadows!r}")

    @classmethod
    def from_angles(cls, azimuth: float, elevation: float, *, up=(0.0, 0.0, 1.0), **kw) -> "DirectionalLight":
        """A light from ``azimuth``/``elevation`` degrees about ``up`` (see ``reliefkit.render._camera``)."""
        return cls(direction_to_light=tuple(direction_from_angles(azimuth, elevation, up=up)), **kw)

    def to_dict(self) -> dict:
        return {
            "type": "directional",
            "direction_to_light": list(self.direction_to_light),
            "intensity": self.intensity,
            "color": list(self.color),
            "cast_shadows": self.cast_shadows,
        }

    def towards(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(unit L per point (k, 3), radiance scale per point (k,)) at ``points`` (k, 3)."""
        d = np.broadcast_to(np.asarray(self.direction_to_light, dtype=np.float64), points.shape)
        return d, np.full(len(points), self.intensity)

    def shadow_rays(self, origins: np.ndarray) -> tuple[np.ndarray, float]:
        """(directions (k, 3) float32, tfar) of the shadow rays from ``origins`` (k, 3) float32: unbounded."""
        return np.broadcast_to(np.asarray(self.direction_to_light, dtype=np.float32), origins.shape), math.inf


@dataclass(frozen=True, kw_only=True)
class PointLight:
    """An isotropic point light with inverse-square fall-off.

    Parameters
    ----------
    position : tuple of 3 floats
        Mesh units.
    intensity : float
        Radiance at distance 1 on a surface facing the light, >= 0.
    color : tuple of 3 floats
        Linear RGB.
    cast_shadows : bool
        Trace shadow rays towards the light.
    """

    position: tuple[float, float, float] = (0.0, 0.0, 10.0)
    intensity: float = 1.0
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    cast_shadows: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec3(self.position, "light position"))
        object.__setattr__(self, "color", _colour(self.color, "light color"))
        object.__setattr__(self, "intensity", number(self.intensity, "light intensity", minimum=0.0))
        if not isinstance(self.cast_shadows, (bool, np.bool_)):
            raise InputError(f"light cast_shadows must be true or false, got {self.cast_shadows!r}")

    def to_dict(self) -> dict:
        return {
            "type": "point",
            "position": list(self.position),
            "intensity": self.intensity,
            "color": list(self.color),
            "cast_shadows": self.cast_shadows,
        }

    def towards(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(unit L per point (k, 3), radiance scale I / d^2 per point (k,)) at ``points`` (k, 3)."""
        offset = np.asarray(self.position) - points
        d2 = np.maximum(np.einsum("ij,ij->i", offset, offset), 1e-30)
        return offset / np.sqrt(d2)[:, None], self.intensity / d2

    def shadow_rays(self, origins: np.ndarray) -> tuple[np.ndarray, float]:
        """(directions (k, 3) float32, tfar) of the shadow rays from ``origins`` (k, 3) float32.

        The direction is the full offset to the light, so tfar = 1 stops the ray at the light.
        """
        return np.asarray(self.position, dtype=np.float32) - origins, 1.0


def light_from_dict(d: dict, *, up=(0.0, 0.0, 1.0)) -> "DirectionalLight | PointLight":
    """A light from its dict: ``type`` = 'directional' (direction_to_light or azimuth/elevation) or 'point'."""
    d = table(d, "light")
    kind = d.pop("type", "directional")
    if kind == "directional":
        check_field_keys(DirectionalLight, d, "directional light", extra=("azimuth", "elevation", "up"))
        if "azimuth" in d or "elevation" in d:
            if "direction_to_light" in d:
                raise InputError("a directional light takes direction_to_light or azimuth/elevation, not both")
            az, el = d.pop("azimuth", 0.0), d.pop("elevation", 45.0)
            return DirectionalLight.from_angles(az, el, up=d.pop("up", up), **d)
        if "up" in d:
            raise InputError("a directional light's up is the axis of azimuth/elevation: give those, or drop up")
        return DirectionalLight(**d)
    if kind == "point":
        check_field_keys(PointLight, d, "point light")
        return PointLight(**d)
    raise InputError(f"unknown light type {kind!r}: use 'directional' or 'point'")
