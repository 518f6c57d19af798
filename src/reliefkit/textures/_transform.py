"""The texture-object transformation M_T: the surface's (u, v) from the texture's (s, t).

A texture is addressed with (s, t); the surface with its own parameters (u, v).
M_T is the affine map from texture to surface::

    u = a_u s + b_u t + c_u
    v = a_v s + b_v t + c_v

Sampling a texture at a surface point needs the inverse, (s, t) = M_T^-1 (u, v).
The textbook quarter cylinder of height h (u = theta in [0, pi/2], v = z in [0, h])
uses ``TextureTransform.scale(pi / 2, h)``: u = s pi/2, v = t h, so
s = 2u/pi, t = v/h.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["TextureTransform"]


@dataclass(frozen=True, kw_only=True)
class TextureTransform:
    """Affine texture-to-surface map M_T: (s, t) -> (u, v).

    Parameters
    ----------
    a_u, b_u, c_u, a_v, b_v, c_v : float
        Coefficients of u = a_u s + b_u t + c_u, v = a_v s + b_v t + c_v; the default is the identity.
    """

    a_u: float = 1.0
    b_u: float = 0.0
    c_u: float = 0.0
    a_v: float = 0.0
    b_v: float = 1.0
    c_v: float = 0.0
    _matrix: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        m = np.array([[self.a_u, self.b_u, self.c_u], [self.a_v, self.b_v, self.c_v]], dtype=np.float64)
        if not np.isfinite(m).all():
            raise InputError("texture transform coefficients must be finite")
        if abs(np.linalg.det(m[:, :2])) < 1e-15:
            raise InputError("texture transform is singular (a_u*b_v - b_u*a_v = 0): it has no inverse")
        object.__setattr__(self, "_matrix", m)

    # -- constructors ----------------------------------------------------------
    @classmethod
    def identity(cls) -> "TextureTransform":
        return cls()

    @classmethod
    def scale(cls, su: float, sv: float, *, offset: tuple[float, float] = (0.0, 0.0)) -> "TextureTransform":
        """u = su * s + offset[0], v = sv * t + offset[1] (tiling, the quarter cylinder)."""
        return cls(a_u=su, c_u=offset[0], b_v=sv, c_v=offset[1])

    @classmethod
    def from_matrix(cls, matrix: np.ndarray) -> "TextureTransform":
        """From a (2, 3) or (3, 3) affine matrix acting on (s, t, 1)."""
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape not in ((2, 3), (3, 3)):
            raise InputError(f"texture transform matrix must be 2x3 or 3x3, got {m.shape}")
        (a_u, b_u, c_u), (a_v, b_v, c_v) = m[:2]
        return cls(a_u=a_u, b_u=b_u, c_u=c_u, a_v=a_v, b_v=b_v, c_v=c_v)

    # -- use -------------------------------------------------------------------
    @property
    def matrix(self) -> np.ndarray:
        """The (2, 3) matrix acting on (s, t, 1)."""
        return self._matrix.copy()

    def is_identity(self) -> bool:
        return bool(np.array_equal(self._matrix, np.array([[1.0, 0, 0], [0, 1.0, 0]])))

    def to_surface(self, st: np.ndarray) -> np.ndarray:
        """(s, t) -> (u, v): M_T. ``st`` has shape (..., 2)."""
        st = np.asarray(st, dtype=np.float64)
        return st @ self._matrix[:, :2].T + self._matrix[:, 2]

    def to_texture(self, uv: np.ndarray) -> np.ndarray:
        """(u, v) -> (s, t): M_T^-1. ``uv`` has shape (..., 2)."""
        uv = np.asarray(uv, dtype=np.float64)
        inv = np.linalg.inv(self._matrix[:, :2])
        return (uv - self._matrix[:, 2]) @ inv.T

    def inverse(self) -> "TextureTransform":
        """The transform whose ``to_surface`` is this one's ``to_texture``."""
        inv = np.linalg.inv(self._matrix[:, :2])
        return TextureTransform.from_matrix(np.hstack([inv, (-inv @ self._matrix[:, 2])[:, None]]))

    def jacobian(self) -> np.ndarray:
        """d(s, t)/d(u, v), the (2, 2) matrix that maps surface derivatives to texture ones."""
        return np.linalg.inv(self._matrix[:, :2])

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("a_u", "b_u", "c_u", "a_v", "b_v", "c_v")}

    @classmethod
    def from_dict(cls, d: dict) -> "TextureTransform":
        return cls(**{k: float(v) for k, v in d.items()})
