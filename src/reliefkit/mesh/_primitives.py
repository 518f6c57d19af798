"""Parametric primitives that carry their own surface parameters (u, v).

Each primitive is a surface P(u, v) over a rectangular domain together with the
seed text's texture-object transformation M_T, the affine map from texture
coordinates (s, t) in [0, 1]^2 onto that domain. The classic worked example is
the quarter cylinder of radius r and height h::

    x = r cos u,  y = r sin u,  z = v          (u = theta in [0, pi/2], v in [0, h])
    u = s pi / 2,  v = t h                     (M_T)
    u = acos(x / r),  v = z                    (M_VP^-1, from a hit point)
    s = 2 u / pi,  t = v / h                   (M_T^-1)

:meth:`ParametricSurface.tessellate` samples the (s, t) grid uniformly, so the
mesh's UVs are exactly (s, t) = M_T^-1(u, v) at its vertices. Positions are
welded where the parameterisation wraps (cylinder, sphere and torus seams,
sphere poles) while the UVs stay split there, as in any UV-mapped mesh.

Orientation: the outward normal is P_u x P_v for every primitive, and the
triangles of each grid quad are counter-clockwise seen from that side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..textures import TextureTransform
from ._mesh import Mesh

__all__ = [
    "ParametricSurface",
    "Plane",
    "Cylinder",
    "Sphere",
    "Torus",
    "plane",
    "cylinder",
    "quarter_cylinder",
    "sphere",
    "torus",
]

_TAU = 2.0 * math.pi


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a positive length, got {value}")
    return value


def _uv_pair(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.broadcast_arrays(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    return u, v


def _points(xyz: np.ndarray) -> np.ndarray:
    p = np.asarray(xyz, dtype=np.float64)
    if p.shape[-1:] != (3,):
        raise InputError(f"points must have shape (..., 3), got {p.shape}")
    return p


@dataclass(frozen=True, kw_only=True)
class ParametricSurface:
    """A surface P(u, v) over a rectangular domain, with its texture transform M_T.

    Subclasses define :meth:`position`, :meth:`normal` and :meth:`parameters`
    and set the fields below in ``__post_init__``.

    Attributes
    ----------
    domain : ((float, float), (float, float))
        ``((u0, u1), (v0, v1))``, the parameter ranges.
    transform : TextureTransform
        M_T: (s, t) in [0, 1]^2 -> (u, v) in the domain.
    wrap_u, wrap_v : bool
        Whether P(u0, v) == P(u1, v) (resp. in v): the tessellation welds there.
    pole_v0, pole_v1 : bool
        Whether the whole edge v = v0 (resp. v1) is one point (sphere poles).
    """

    domain: tuple[tuple[float, float], tuple[float, float]] = field(init=False)
    transform: TextureTransform = field(init=False)
    wrap_u: bool = field(init=False, default=False)
    wrap_v: bool = field(init=False, default=False)
    pole_v0: bool = field(init=False, default=False)
    pole_v1: bool = field(init=False, default=False)

    def _set(self, **values) -> None:
        for key, value in values.items():
            object.__setattr__(self, key, value)

    # -- the surface ---------------------------------------------------------------------
    def position(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """P(u, v), shape (..., 3), mesh units."""
        raise NotImplementedError

    def normal(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Unit outward normal at (u, v), shape (..., 3)."""
        raise NotImplementedError

    def parameters(self, xyz: np.ndarray) -> np.ndarray:
        """Surface parameters (u, v) of points on (or near) the surface, shape (..., 2).

        The inverse of :meth:`position` (the part of the inverse viewing map M_VP^-1 that finds the surface parameters); points off the
        surface get the parameters of their radial / orthogonal projection.
        """
        raise NotImplementedError

    # -- texture coordinates -------------------------------------------------------------
    def texture_coordinates(self, xyz: np.ndarray) -> np.ndarray:
        """(s, t) = M_T^-1(parameters(xyz)), shape (..., 2)."""
        return self.transform.to_texture(self.parameters(xyz))

    def surface_point(self, st: np.ndarray) -> np.ndarray:
        """P(M_T(s, t)): the point where texel (s, t) lands, shape (..., 3)."""
        uv = self.transform.to_surface(st)
        return self.position(uv[..., 0], uv[..., 1])

    # -- meshing -------------------------------------------------------------------------
    def tessellate(self, nu: int = 64, nv: int = 32) -> Mesh:
        """Triangulate a uniform ``nu`` x ``nv`` grid in (s, t).

        Parameters
        ----------
        nu, nv : int
            Grid cells along u and along v (at least 3 along a wrapping
            direction, 1 otherwise).

        Returns
        -------
        Mesh
            Welded positions, CCW outward triangles, and UVs (s, t) at the
            (nu + 1) x (nv + 1) grid nodes: nodes on a seam share a position but
            keep their own UV (s = 0 and s = 1). Quads are split (0, 1, 2),
            (0, 2, 3); the triangle of a pole quad that collapses is dropped.
        """
        for name, n, wraps in (("nu", nu, self.wrap_u), ("nv", nv, self.wrap_v)):
            low = 3 if wraps else 1
            if int(n) != n or n < low:
                raise InputError(f"{name} must be an integer >= {low} for this surface, got {n}")
        nu, nv = int(nu), int(nv)
        if (self.pole_v0 or self.pole_v1) and nu < 3:
            raise InputError(f"nu must be an integer >= 3 around a pole, got {nu}")
        s = np.arange(nu + 1) / nu
        t = np.arange(nv + 1) / nv
        ss, tt = np.meshgrid(s, t, indexing="ij")  # node (i, j) at s_i, t_j
        st = np.stack([ss, tt], axis=-1).reshape(-1, 2)
        node = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)

        # canonical node of each grid node: seams fold onto the first column/row, poles onto node 0
        ii, jj = np.meshgrid(np.arange(nu + 1), np.arange(nv + 1), indexing="ij")
        ci = np.where(ii == nu, 0, ii) if self.wrap_u else ii
        cj = np.where(jj == nv, 0, jj) if self.wrap_v else jj
        if self.pole_v0:
            ci = np.where(jj == 0, 0, ci)
        if self.pole_v1:
            ci = np.where(jj == nv, 0, ci)
        canonical = node[ci, cj].ravel()
        used, vertex_of = np.unique(canonical, return_inverse=True)
        uv = self.transform.to_surface(st[used])
        vertices = self.position(uv[:, 0], uv[:, 1])

        a, b = node[:-1, :-1].ravel(), node[1:, :-1].ravel()
        c, d = node[1:, 1:].ravel(), node[:-1, 1:].ravel()
        uv_faces = np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])
        faces = vertex_of.reshape(-1)[uv_faces]
        keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
        return Mesh(vertices, faces[keep], st, uv_faces[keep])


def _wrap_angle(angle: np.ndarray, sweep: float) -> np.ndarray:
    """atan2 angle into the sweep [0, sweep], points in the gap going to the nearer end."""
    a = np.mod(angle, _TAU)
    if sweep >= _TAU:
        return a
    # the gap (sweep, 2 pi) is split at its middle: beyond it, the point is nearer u = 0
    return np.where(a > sweep + (_TAU - sweep) / 2.0, a - _TAU, a)


@dataclass(frozen=True, kw_only=True)
class Plane(ParametricSurface):
    """The rectangle |x| <= width/2, |y| <= height/2 in the plane z = 0, normal +z.

    u = x, v = y; M_T: u = width s - width/2, v = height t - height/2.
    """

    width: float = 1.0
    height: float = 1.0

    def __post_init__(self) -> None:
        w, h = _positive("width", self.width), _positive("height", self.height)
        self._set(
            domain=((-w / 2, w / 2), (-h / 2, h / 2)), transform=TextureTransform.scale(w, h, offset=(-w / 2, -h / 2))
        )

    def position(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        u, v = _uv_pair(u, v)
        return np.stack([u, v, np.zeros_like(u)], axis=-1)

    def normal(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        u, _ = _uv_pair(u, v)
        return np.broadcast_to(np.array([0.0, 0.0, 1.0]), u.shape + (3,)).copy()

    def parameters(self, xyz: np.ndarray) -> np.ndarray:
        p = _points(xyz)
        return p[..., :2].copy()


@dataclass(frozen=True, kw_only=True)
class Cylinder(ParametricSurface):
    """The mantle x = r cos u, y = r sin u, z = v, u in [0, angle], v in [0, height]; no caps.

    M_T: u = angle s, v = height t (the textbook quarter cylinder has angle pi/2).
    A full cylinder (angle 2 pi) wraps in u; its two ends stay open.
    """

    radius: float = 1.0
    height: float = 1.0
    angle: float = _TAU

    def __post_init__(self) -> None:
        _positive("radius", self.radius)
        h = _positive("height", self.height)
        a = float(self.angle)
        if not 0 < a <= _TAU + 1e-12:
            raise InputError(f"angle must be in (0, 2 pi] radians, got {a}")
        full = abs(a - _TAU) < 1e-12
        self._set(domain=((0.0, a), (0.0, h)), transform=TextureTransform.scale(a, h), wrap_u=full)
        object.__setattr__(self, "angle", _TAU if full else a)

    def position(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        u, v = _uv_pair(u, v)
        return np.stack([self.radius * np.cos(u), self.radius * np.sin(u), v], axis=-1)

    def normal(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        u, _ = _uv_pair(u, v)
        return np.stack([np.cos(u), np.sin(u), np.zeros_like(u)], axis=-1)

    def parameters(self, xyz: np.ndarray) -> np.ndarray:
        """u = atan2(y, x) (equal to the textbook acos(x / r) on the quarter cylinder's surface), v = z."""
        p = _points(xyz)
        return np.stack([_wrap_angle(np.arctan2(p[..., 1], p[..., 0]), self.angle), p[..., 2]], axis=-1)


@dataclass(frozen=True, kw_only=True)
class Sphere(ParametricSurface):
    """x = r sin v cos u, y = r sin v sin u, z = -r cos v; u in [0, 2 pi], v in [0, pi].

    u is the longitude, v the polar angle from the south pole (z = -r) so that
    t = v / pi grows upwards like image v. M_T: u = 2 pi s, v = pi t.
    """

    radius: float = 1.0

    def __post_init__(self) -> None:
        _positive("radius", self.radius)
        self._set(
            domain=((0.0, _TAU), (0.0, math.pi)),
            transform=TextureTransform.scale(_TAU, math.pi),
            wrap_u=True,
            pole_v0=True,
            pole_v1=True,
        )

    def normal(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        u, v = _uv_pair(u, v)
        sv = np.sin(v)
        return np.stack([sv * np.cos(u), sv * np.sin(u), -np.cos(v)], axis=-1)

    def position(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.radius * self.normal(u, v)

    def parameters(self, xyz: np.ndarray) -> np.ndarray:
        p = _points(xyz)
        rho = np.linalg.norm(p, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos_v = np.where(rho > 0, -p[..., 2] / np.where(rho > 0, rho, 1.0), 1.0)
        return np.stack(
            [_wrap_angle(np.arctan2(p[..., 1], p[..., 0]), _TAU), np.arccos(np.clip(cos_v, -1, 1))], axis=-1
        )


@dataclass(frozen=True, kw_only=True)
class Torus(ParametricSurface):
    """The donut (torus): x = (R + r cos v) cos u, y = (R + r cos v) sin u, z = r sin v.

    u goes around the z axis, v around the tube (v = 0 on the outer equator),
    both in [0, 2 pi]; M_T: u = 2 pi s, v = 2 pi t. Requires r < R.
    """

    major_radius: float = 1.0
    minor_radius: float = 0.25

    def __post_init__(self) -> None:
        big, small = _positive("major_radius", self.major_radius), _positive("minor_radius", self.minor_radius)
        if small >= big:
            raise InputError(f"minor_radius ({small}) must be smaller than major_radius ({big}) for a ring torus")
        self._set(
            domain=((0.0, _TAU), (0.0, _TAU)), transform=TextureTransform.scale(_TAU, _TAU), wrap_u=True, wrap_v=True
        )

    def position(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        u, v = _uv_pair(u, v)
        ring = self.major_radius + self.minor_radius * np.cos(v)
        return np.stack([ring * np.cos(u), ring * np.sin(u), self.minor_radius * np.sin(v)], axis=-1)

    def normal(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        u, v = _uv_pair(u, v)
        cv = np.cos(v)
        return np.stack([cv * np.cos(u), cv * np.sin(u), np.sin(v)], axis=-1)

    def parameters(self, xyz: np.ndarray) -> np.ndarray:
        p = _points(xyz)
        u = _wrap_angle(np.arctan2(p[..., 1], p[..., 0]), _TAU)
        v = _wrap_angle(np.arctan2(p[..., 2], np.hypot(p[..., 0], p[..., 1]) - self.major_radius), _TAU)
        return np.stack([u, v], axis=-1)


# -- convenience constructors ---------------------------------------------------------------
def plane(*, width: float = 1.0, height: float = 1.0) -> Plane:
    """A ``width`` x ``height`` rectangle centred at the origin in z = 0 (see :class:`Plane`)."""
    return Plane(width=width, height=height)


def cylinder(*, radius: float = 1.0, height: float = 1.0, angle: float = _TAU) -> Cylinder:
    """An open cylinder mantle around the z axis from z = 0 to ``height`` (see :class:`Cylinder`)."""
    return Cylinder(radius=radius, height=height, angle=angle)


def quarter_cylinder(*, radius: float = 1.0, height: float = 1.0) -> Cylinder:
    """The textbook quarter cylinder: u = s pi/2, v = t h; inverse s = 2u/pi, t = v/h.

    Examples
    --------
    >>> qc = quarter_cylinder(radius=2.0, height=3.0)
    >>> qc.texture_coordinates(np.array([[0.0, 2.0, 1.5]])).round(12)  # u = acos(0) = pi/2, v = 1.5
    array([[1. , 0.5]])
    >>> mesh = qc.tessellate(16, 4)  # UVs (s, t) in [0, 1]^2, open (no seams)
    >>> mesh.n_vertices, mesh.n_faces
    (85, 128)
    """
    return Cylinder(radius=radius, height=height, angle=math.pi / 2)


def sphere(*, radius: float = 1.0) -> Sphere:
    """A UV sphere centred at the origin (see :class:`Sphere`)."""
    return Sphere(radius=radius)


def torus(*, major_radius: float = 1.0, minor_radius: float = 0.25) -> Torus:
    """The donut around the z axis (see :class:`Torus`)."""
    return Torus(major_radius=major_radius, minor_radius=minor_radius)
