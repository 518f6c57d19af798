"""Convenience entry point to subdivision without displacement."""

from __future__ import annotations

import numpy as np

from .._units import parse_length
from ..errors import InputError
from ..mesh import Mesh
from ._adaptive import refine_adaptive
from ._settings import MAX_FACES, check_max_edge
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
    smooth_levels: int = 1,
    max_faces: int = MAX_FACES,
) -> Mesh:
    """Subdivide uniformly (``level``) or adaptively (``max_edge`` / ``max_edge_texels``).

    Adaptive refinement follows exactly the policy of :func:`~reliefkit.displace.displace`
    with the same settings (one implementation, :func:`refine_adaptive`), so
    ``subdivide(mesh, max_edge=x)`` has the topology of ``displace`` with
    ``DisplaceSettings(max_edge=x)``.

    Parameters
    ----------
    mesh : Mesh
    scheme : {'loop', 'midpoint'}
        Adaptive refinement is always midpoint (flat) bisection; with ``'loop'``,
        ``smooth_levels`` uniform Loop levels smooth the surface first.
    level : int, optional
        Uniform 1-to-4 splits.
    max_edge : float or str, optional
        Bound on 3D edge length: mesh units, or ``'N%'`` of the bounding-box
        diagonal of ``mesh`` as given (not of its Loop-smoothed version).
    max_edge_texels : float, optional
        Bound on UV edge length in texels of a ``texture_shape`` (H, W) image.
    smooth_levels : int, optional
        Uniform Loop levels before adaptive refinement (``scheme='loop'`` only);
        1 by default, as :class:`~reliefkit.displace.DisplaceSettings`.
    max_faces : int, optional
        Refuse, before any work, a subdivision that would make more faces
        (``reliefkit.displace.MAX_FACES``, 40M, by default): ``level`` by
        faces x 4**level, ``max_edge`` by an estimate from the surface area.

    Returns
    -------
    Mesh

    Raises
    ------
    InputError
        Not exactly one of the bounds, a bad bound, or more faces than ``max_faces``.
    """
    given = sum(x is not None for x in (level, max_edge, max_edge_texels))
    if given != 1:
        raise InputError("give exactly one of level, max_edge or max_edge_texels")
    domain = np.zeros((mesh.n_vertices, 0))
    if level is not None:
        return refine_uniform(mesh, domain, scheme=scheme, level=level, max_faces=max_faces).mesh
    if max_edge is not None:
        check_max_edge(max_edge)
        metric, bound = "length", parse_length(max_edge, mesh.diagonal(), name="max_edge")
    elif texture_shape is None:
        raise InputError("max_edge_texels needs texture_shape=(H, W)")
    else:
        metric, bound = "texels", max_edge_texels
    return refine_adaptive(
        mesh,
        domain,
        metric=metric,
        bound=bound,
        texture_shape=texture_shape,
        scheme=scheme,
        smooth_levels=smooth_levels,
        max_faces=max_faces,
    ).mesh
