"""Convenience entry point to subdivision without displacement."""

from __future__ import annotations

import numpy as np

from .._units import parse_length
from ..errors import InputError
from ..mesh import Mesh
from ._adaptive import refine_adaptive
from ._subdivide import refine_uniform

__all__ = ["subdivide"]


def subdivide(
    mesh: Mesh,
    *,
    scheme: str = "loop",
    level: int | None = None,
    max_edge: float | str | None = None,
    max_edge_texels: float | None = None,
    texture_shape: tuple[int, int] | None = None,
) -> Mesh:
    """Subdivide uniformly (``level``) or adaptively (``max_edge`` / ``max_edge_texels``).

    Parameters
    ----------
    mesh : Mesh
    scheme : {'loop', 'midpoint'}
        Adaptive refinement is always midpoint (flat) bisection; with ``'loop'`` one
        uniform Loop level smooths the surface first.
    level : int, optional
        Uniform 1-to-4 splits.
    max_edge : float or str, optional
        Bound on 3D edge length (mesh units or ``'N%'`` of the diagonal).
    max_edge_texels : float, optional
        Bound on UV edge length in texels of a ``texture_shape`` (H, W) image.

    Returns
    -------
    Mesh
    """
    given = sum(x is not None for x in (level, max_edge, max_edge_texels))
    if given != 1:
        raise InputError("give exactly one of level, max_edge or max_edge_texels")
    domain = np.zeros((mesh.n_vertices, 0))
    if level is not None:
        return refine_uniform(mesh, domain, scheme=scheme, level=level).mesh
    if scheme == "loop":
        mesh = refine_uniform(mesh, domain, scheme="loop", level=1).mesh
        domain = np.zeros((mesh.n_vertices, 0))
    if max_edge is not None:
        bound = parse_length(max_edge, mesh.diagonal(), name="max_edge")
        return refine_adaptive(mesh, domain, metric="length", bound=bound).mesh
    if texture_shape is None:
        raise InputError("max_edge_texels needs texture_shape=(H, W)")
    return refine_adaptive(mesh, domain, metric="texels", bound=max_edge_texels, texture_shape=texture_shape).mesh
