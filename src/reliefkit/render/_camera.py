"""The pinhole camera, primary rays and the helper that frames an object.

Conventions
-----------
- Right-handed world; the camera looks from ``eye`` towards ``target``; ``up``
  fixes the roll (default +Z, as in Blender's world).
- ``fov`` is the *vertical* field of view in degrees; pixels are square.
- Pixel (row i, column j) covers image-plane coordinates
  ``x in [j, j + 1] / W`` and ``y in [i, i + 1] / H``, row 0 at the top; its
  primary ray goes through the pixel centre (``+ 0.5``) unless sub-pixel
  offsets are asked for (supersampling).
- Azimuth and elevation (degrees) are measured about an ``up`` axis: elevation
  above the plane orthogonal to ``up``, azimuth counter-clockwise (seen from
  above) from the reference axis ``e1`` -- the world X axis made orthogonal to
  ``up`` (the Y axis when ``up`` is X) -- towards ``e2 = up x e1``. With
  ``up = +Z`` this is the usual (cos el cos az, cos el sin az, sin el).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._tables import check_field_keys, number
from ._settings import check_fov, check_pixels

__all__ = ["Camera", "frame_object", "direction_from_angles", "angles_from_direction"]


def _vec3(value, name: str, parts: str = "x, y, z") -> tuple[float, float, float]:
    """``value`` as three finite floats; ``parts`` names them in the message (``"r, g, b"`` for a colour)."""
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be three numbers ({parts}), got {value!r}") from None
    if a.shape != (3,) or not np.isfinite(a).all():
        raise InputError(f"{name} must be three finite numbers ({parts}), got {value!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


# a vector whose computed length is this close to 1 is a unit vector already: dividing once by the norm
# leaves the length within 1.5 ulp of 1 (measured over 150,000 random vectors of lengths 1e-100..1e100)
_UNIT_LENGTH_TOLERANCE = 4 * float(np.finfo(np.float64).eps)


def _unit(value, name: str) -> np.ndarray:
    """``value`` as a unit vector, float64 of shape (3,).

    Idempotent: a vector already of length 1 (to rounding) comes back unchanged.
    Dividing it by its computed norm, 1 give or take an ulp, would change its
    last digits, and then again on every load of a saved scene, so that a light
    or an up axis would not round-trip through ``save_scene`` exactly.
    """
    a = np.asarray(_vec3(value, name))
    scale = float(np.abs(a).max())
    if scale == 0:
        raise InputError(f"{name} must not be the zero vector")
    n = float(np.linalg.norm(a))
    if abs(n - 1.0) <= _UNIT_LENGTH_TOLERANCE:
        return a
    if not 1e-150 < n < 1e150:  # the squares would underflow or overflow: measure the length at unit scale
        a = a / scale
        n = float(np.linalg.norm(a))
    return a / n


def _basis(up) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reference axes (e1, e2, up) of the azimuth/elevation convention."""
    u = _unit(up, "up")
    ref = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - ref.dot(u) * u
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1), u


def direction_from_angles(azimuth: float, elevation: float, *, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Unit vector at ``azimuth``/``elevation`` degrees about ``up`` (see module notes)."""
    e1, e2, u = _basis(up)
    az = math.radians(number(azimuth, "azimuth (degrees)"))
    el = math.radians(number(elevation, "elevation (degrees)"))
    return math.cos(el) * (math.cos(az) * e1 + math.sin(az) * e2) + math.sin(el) * u


def angles_from_direction(direction, *, up=(0.0, 0.0, 1.0)) -> tuple[float, float]:
    """(azimuth, elevation) in degrees of ``direction`` about ``up``: the inverse of :func:`direction_from_angles`.

    Parameters
    ----------
    direction : tuple of 3 floats
        Any non-zero vector (normalised here), e.g. ``eye - target`` of a camera
        or a light's ``direction_to_light``.
    up : tuple of 3 floats
        The axis of the angles (see the module notes).

    Returns
    -------
    azimuth : float
        Degrees in [-180, 180], from ``e1`` towards ``e2``.
    elevation : float
        Degrees in [-90, 90] above the plane orthogonal to ``up``. Along ``up``
        itself every azimuth gives the same direction and the one returned is
        arbitrary.
    """
    e1, e2, u = _basis(up)
    d = _unit(direction, "direction")
    return (math.degrees(math.atan2(d.dot(e2), d.dot(e1))), math.degrees(math.asin(np.clip(d.dot(u), -1.0, 1.0))))


@dataclass(frozen=True, kw_only=True)
class Camera:
    """A pinhole camera.

    Parameters
    ----------
    eye, target : tuple of 3 floats
        Centre of projection and a point it looks at, mesh units.
    up : tuple of 3 floats
        Approximate up direction of the image (default +Z); must not be
        parallel to the viewing direction.
    fov : float
        Vertical field of view, degrees, in (0, 180).
    width, height : int
        Image size in pixels.
    """

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = 40.0
    width: int = 512
    height: int = 512

    def __post_init__(self) -> None:
        object.__setattr__(self, "eye", _vec3(self.eye, "camera eye"))
        object.__setattr__(self, "target", _vec3(self.target, "camera target"))
        object.__setattr__(self, "up", _vec3(self.up, "camera up"))
        object.__setattr__(self, "fov", check_fov(self.fov))
        for name in ("width", "height"):
            object.__setattr__(self, name, check_pixels(getattr(self, name), f"camera {name}"))
        f = np.subtract(self.target, self.eye)
        if np.linalg.norm(f) == 0:
            raise InputError("camera eye and target coincide: move the target in front of the eye")
        if np.linalg.norm(np.cross(f / np.linalg.norm(f), _unit(self.up, "camera up"))) < 1e-6:
            raise InputError("camera up is parallel to the viewing direction: choose another up vector")

    # -- frame -----------------------------------------------------------------
    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Orthonormal (forward, right, up') of the camera, world coordinates."""
        f = np.subtract(self.target, self.eye)
        f = f / np.linalg.norm(f)
        r = np.cross(f, self.up)
        r /= np.linalg.norm(r)
        return f, r, np.cross(r, f)

    @property
    def tan_half_fov(self) -> float:
        return math.tan(math.radians(self.fov) / 2.0)

    @property
    def pixel_size(self) -> float:
        """Side of one pixel on the image plane at distance 1 from the eye."""
        return 2.0 * self.tan_half_fov / self.height

    def directions(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Unnormalised ray directions through continuous pixel coordinates.

        Parameters
        ----------
        rows, cols : ndarray
            Continuous pixel coordinates (row 0.5 is the centre of the top row).

        Returns
        -------
        ndarray of shape rows.shape + (3,), float64
            ``forward + x right + y up'`` with x, y on the image plane at distance 1.
        """
        f, r, u = self.frame()
        s = self.pixel_size
        x = (np.asarray(cols, dtype=np.float64) - self.width / 2.0) * s
        y = (self.height / 2.0 - np.asarray(rows, dtype=np.float64)) * s
        return f + x[..., None] * r + y[..., None] * u

    def to_dict(self) -> dict:
        return {
            "eye": list(self.eye),
            "target": list(self.target),
            "up": list(self.up),
            "fov": self.fov,
            "width": self.width,
            "height": self.height,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        """A camera from a scene file's ``[camera]`` table: ``eye`` and ``target`` are required."""
        check_field_keys(cls, d, "[camera]", extra=("frame",))
        missing = [k for k in ("eye", "target") if k not in d]
        if missing:
            raise InputError(
                f"[camera] needs {' and '.join(missing)} (with eye and target, or a [camera.frame] "
                "table that frames the objects)"
            )
        return cls(**d)


def frame_object(
    mesh_or_bounds,
    *,
    azimuth: float = 30.0,
    elevation: float = 20.0,
    fov: float = 40.0,
    width: int = 512,
    height: int = 512,
    margin: float = 1.1,
    up=(0.0, 0.0, 1.0),
    points=None,
) -> Camera:
    """A camera that sees the whole object from a direction.

    Parameters
    ----------
    mesh_or_bounds : Mesh or array_like of shape (2, 3)
        The object (or its axis-aligned bounds, min and max corner).
    points : array_like of shape (n, 3), optional
        Points the image must contain (e.g. the object's vertices): the camera
        then moves in until the nearest one to a border leaves ``margin`` of
        room, instead of fitting the bounding sphere, so an elongated object
        fills the frame. Aimed at the bounds' centre either way.
    azimuth, elevation : float
        Direction from the object's centre towards the eye, degrees about ``up``
        (see the module notes).
    fov : float
        Vertical field of view, degrees.
    width, height : int
        Image size, pixels.
    margin : float
        >= 1: the bounding sphere's radius times ``margin`` fits in the narrower
        field of view.
    up : tuple of 3 floats
        The up axis of both the angles and the image.

    Returns
    -------
    Camera
    """
    # checked before the distance is computed from them: a bad fov would otherwise surface as a
    # ZeroDivisionError or as a NaN "camera eye"
    fov = check_fov(fov)
    width, height = check_pixels(width, "camera width"), check_pixels(height, "camera height")
    margin = number(margin, "camera margin")
    bounds = mesh_or_bounds.bounds() if hasattr(mesh_or_bounds, "bounds") else np.asarray(mesh_or_bounds, float)
    if bounds.shape != (2, 3) or not np.isfinite(bounds).all():
        raise InputError(f"frame_object needs a mesh or bounds of shape (2, 3), got shape {bounds.shape}")
    if not margin >= 1.0:
        raise InputError(f"margin must be >= 1 (1 = touching the image border), got {margin}")
    centre = bounds.mean(axis=0)
    radius = max(float(np.linalg.norm(bounds[1] - bounds[0])) / 2.0, 1e-9)
    half_v = math.radians(fov) / 2.0
    half_h = math.atan(math.tan(half_v) * width / height)
    dist = radius * margin / math.sin(min(half_v, half_h))
    d = direction_from_angles(azimuth, elevation, up=up)
    cam_up = np.asarray(_unit(up, "up"))
    if abs(d.dot(cam_up)) > 0.999:  # looking straight down or up: roll by the reference axis
        cam_up = _basis(up)[1]
    if points is not None:
        dist = _fitting_distance(np.asarray(points, float) - centre, d, cam_up, half_h, half_v, margin, radius)
    return Camera(
        eye=tuple(centre + dist * d), target=tuple(centre), up=tuple(cam_up), fov=fov, width=width, height=height
    )


def _fitting_distance(
    offsets: np.ndarray,
    toward_eye: np.ndarray,
    up: np.ndarray,
    half_h: float,
    half_v: float,
    margin: float,
    radius: float,
) -> float:
    """The eye's distance from the centre at which every point (offsets from the centre) is in the frame.

    A point at depth z towards the eye and lateral offsets x (right), y (up)
    is seen at tan-angle |x| / (D - z); it fits when D >= z + margin |x| / tan(half_h),
    and likewise for y. The points' convex hull then fits too (a perspective
    projection keeps convex hulls), so a mesh's vertices frame the mesh. Never
    closer than just outside the bounding sphere.
    """
    right = np.cross(-toward_eye, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, -toward_eye)
    z, x, y = offsets @ toward_eye, offsets @ right, offsets @ true_up
    need = np.maximum(z + margin * np.abs(x) / math.tan(half_h), z + margin * np.abs(y) / math.tan(half_v))
    return float(max(need.max(), 1.05 * radius))
