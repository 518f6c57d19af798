"""Displacement mapping: move the vertices of a refined mesh by a height or vector map.

Scalar displacement (docs/conventions.md)::

    P' = P + scale * (h(u, v) - midlevel) * n

with ``h`` sampled bilinearly (wrap addressing) from a height map at the vertex's
UV, or evaluated from a solid texture at the vertex position. By default ``n`` is
LOW's smooth (angle-weighted) vertex normal interpolated linearly over each LOW
face and normalised -- the very normal field the bump path shades with, so the two
paths differ only by what bump mapping fakes. ``normals="subdivided"`` uses the
refined mesh's own smooth normals instead.

No cracks: a vertex on a UV seam has one position and two (or more) UVs. It is
moved once, by the mean of the heights sampled on each side (one sample per
distinct UV), so a watertight input stays watertight.

Vector displacement reads an RGB(A) map: object space ``d = scale * (rgb - midlevel)``
or tangent space ``d = scale * (x T + y B + z N)`` with LOW's MikkTSpace frame.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .._progress import ProgressCallback, report
from .._units import parse_length, parse_signed_length
from ..errors import InputError
from ..mesh import Mesh, MeshWarning, check_mesh, is_watertight, unit_rows, vertex_normals, warn_misoriented
from ..textures import Texture, procedural, procedural_dims, sample
from ._adaptive import refine_adaptive
from ._kernels import (
    accumulate_normals,
    bilinear_heights,
    faces_touching,
    mark_vertices,
    offset_vertices,
    take_marked_rows,
    unit_rows_into,
    uv_owners,
    vertex_normals_into,
)
from ._settings import NORMAL_SOURCES, DisplaceSettings
from ._subdivide import Refined, refine_uniform
from ._threads import concurrently, parallel

__all__ = ["DisplaceSettings", "DisplaceResult", "displace", "corner_heights", "transport_normals", "NORMAL_SOURCES"]


@dataclass(frozen=True, kw_only=True)
class DisplaceResult:
    """What :func:`displace` made.

    Attributes
    ----------
    mesh : Mesh
        The displaced mesh (welded, with face-corner UVs where LOW had them); its
        smooth normals (:attr:`Mesh.normals`) are computed already.
    base : Mesh
        The refined mesh before displacement (same topology as ``mesh``).
    directions : ndarray of shape (n, 3)
        Unit displacement directions per vertex (scalar displacement).
    offsets : ndarray of shape (n, 3)
        Displacement vector per vertex, mesh units.
    faces_in, faces_out : int
    max_displacement : float
        Largest offset length, mesh units.
    watertight : bool
        Whether the result is closed and consistently oriented.
    timings : dict
        Seconds: ``{"subdivide": s, "displace": s, "normals": s}`` (``normals``: the
        displaced mesh's smooth normals).
    settings : DisplaceSettings
        The settings used, with the source's defaults filled in.
    """

    mesh: Mesh
    base: Mesh
    directions: np.ndarray
    offsets: np.ndarray
    faces_in: int
    faces_out: int
    max_displacement: float
    watertight: bool
    timings: dict
    settings: DisplaceSettings = field(default_factory=DisplaceSettings)

    @property
    def seconds(self) -> dict:
        """``timings`` (the name of earlier versions)."""
        return self.timings

    @cached_property
    def base_normals(self) -> np.ndarray:
        """The refined base's own smooth normals, shape (n, 3) (computed once)."""
        return vertex_normals(self.base.vertices, self.base.faces)

    def relief_normals(self, vertices: np.ndarray | None = None) -> np.ndarray:
        """Normals of the displaced surface over LOW's *smooth* base, shape (n, 3).

        The displaced mesh's own normals include the facets of the refined base
        (flat LOW triangles for midpoint, Loop's shape for loop), which the bump
        path never sees: it shades LOW's interpolated smooth normals. Rotating each
        displaced normal by the rotation that takes the base's own normal to the
        displacement direction keeps exactly the relief's tilt and drops the facets,
        so zero height gives LOW's smooth normal field and the two paths differ only
        by what bump mapping fakes.

        Parameters
        ----------
        vertices : ndarray of shape (n, 3), optional
            Displaced positions over the same base, e.g. ``base.vertices + a * offsets``
            for another amplitude ``a``; default: this result's mesh.
        """
        own = self.mesh.normals if vertices is None else vertex_normals(vertices, self.mesh.faces)
        return transport_normals(own, self.base_normals, self.directions)

    def summary(self) -> dict:
        """Faces in and out, vertices out, the largest offset (mesh units), watertightness, timings (s)."""
        return {
            "faces_in": self.faces_in,
            "faces_out": self.faces_out,
            "vertices_out": self.mesh.n_vertices,
            "max_displacement": self.max_displacement,
            "watertight": self.watertight,
            "timings": dict(self.timings),
        }


def transport_normals(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Apply to ``v`` the smallest rotation taking unit ``a`` to unit ``b`` (row-wise).

    R v = v + w x v + w x (w x v) / (1 + a.b) with w = a x b (Rodrigues); rows
    with a = -b (undefined rotation) are left unchanged.
    """
    w = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    ok = c > -1 + 1e-9
    wv = np.cross(w, v)
    out = v + wv + np.cross(w, wv) / np.where(ok, 1 + c, 1.0)[:, None]
    out = np.where(ok[:, None], out, v)
    return unit_rows(out)[0]


def vertex_uv_pairs(mesh: Mesh) -> np.ndarray:
    """Distinct (welded vertex, uv index) pairs of a mesh, shape (p, 2)."""
    vertex, uv, _ = mesh.split_at_seams()
    return np.stack([vertex, uv], axis=1)


def _mean_by(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Mean of ``values`` (p,) or (p, c) over the rows sharing each ``index`` in [0, n); 0 where none do."""
    count = np.maximum(np.bincount(index, minlength=n), 1)
    if values.ndim == 1:
        return np.bincount(index, weights=values, minlength=n) / count
    return (
        np.stack([np.bincount(index, weights=values[:, c], minlength=n) for c in range(values.shape[1])], axis=1)
        / count[:, None]
    )


def corner_heights(mesh: Mesh, height: Texture, *, settings: DisplaceSettings) -> np.ndarray:
    """One agreed height per welded vertex, sampled at every distinct UV it carries.

    Returns
    -------
    ndarray of shape (n,), float64
        Mean over the vertex's distinct (vertex, uv) pairs of the sampled height.

    Notes
    -----
    The bilinear filter without a texture transform (the defaults) runs as one
    compiled pass (``_kernels.bilinear_heights``: :func:`reliefkit.textures.sample`'s
    float32 steps, the mean's sums in UV order), the same bits as the general path
    below, which every other filter and transform takes.
    """
    mesh.require_uvs("splitting at UV seams")
    tex = _height_channel(height, settings)
    mode = _ADDRESS_CODES.get(settings.address_mode)
    identity = settings.transform is None or settings.transform.is_identity()
    if settings.filter == "bilinear" and identity and mode is not None:
        owner = np.empty(len(mesh.uvs), np.int64)
        if uv_owners(mesh.faces, mesh.uv_faces, owner):  # else a UV of two positions: pair them by sorting
            out = np.empty(mesh.n_vertices)
            if not bilinear_heights(tex.data[:, :, 0], mesh.uvs, owner, mode, out):
                raise InputError(_NONFINITE_UV)
            return out
    pairs = vertex_uv_pairs(mesh)
    h = _scalar_samples(tex, mesh.uvs[pairs[:, 1]], settings)
    return _mean_by(pairs[:, 0], h, mesh.n_vertices)


# reliefkit.textures.address's modes as the height kernel numbers them
_ADDRESS_CODES = {"wrap": 0, "clamp": 1, "mirror": 2}
_NONFINITE_UV = "uv contains NaN or infinite values: drop missed rays or unmapped points before sampling"


def _height_channel(height: Texture, settings: DisplaceSettings) -> Texture:
    """The one channel of ``height`` that displaces: ``settings.channel``, else the luminance."""
    if height.channels > 1:
        return height.channel(settings.channel) if settings.channel is not None else height.luminance()
    return height


def _scalar_samples(height: Texture, uv: np.ndarray, settings: DisplaceSettings) -> np.ndarray:
    return sample(
        _height_channel(height, settings),
        uv,
        filter=settings.filter,
        address_mode=settings.address_mode,
        transform=settings.transform,
    )[:, 0].astype(np.float64)


def _resolve_max_edge(low: Mesh, height: Texture | None, settings: DisplaceSettings) -> tuple[str, float]:
    """(metric, bound): 'texels' with the bound in texels, or 'length' in mesh units."""
    if settings.max_edge == "auto":
        if height is None:
            # a solid texture has no texel; resolve its finest octave instead
            return "length", low.diagonal() * 0.0025
        return "texels", 1.0
    return "length", parse_length(settings.max_edge, low.diagonal(), name="max_edge")


def displace(
    low: Mesh,
    *,
    height: Texture | None = None,
    solid: str | None = None,
    vector: Texture | None = None,
    settings: DisplaceSettings = DisplaceSettings(),
    progress: ProgressCallback | None = None,
) -> DisplaceResult:
    """Subdivide ``low`` and move its vertices by a height map, solid texture or vector map.

    Parameters
    ----------
    low : Mesh
        Coarse mesh. Needs UVs for ``height`` and ``vector`` maps.
    height : Texture, optional
        Height map (values in [0, 1] for integer images; ``midlevel`` does not move).
    solid : str, optional
        Name of a procedural solid texture (``reliefkit.textures.procedural_names()``),
        evaluated at ``frequency * position``; needs no UVs and has no seams.
    vector : Texture, optional
        RGB(A) vector displacement map (``settings.vector_space``).
    settings : DisplaceSettings
        Unset ``scale``, ``midlevel``, ``level`` and ``max_edge`` take the
        source's defaults (:meth:`DisplaceSettings.for_source`); the result's
        ``settings`` holds the values used.
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    DisplaceResult

    Raises
    ------
    InputError
        No or several sources, a map without UVs on the mesh, bad settings, a
        degenerate or NaN mesh, too many output faces.

    Warns
    -----
    reliefkit.mesh.MeshWarning
        When ``low``'s faces are not coherently oriented (an edge traversed
        twice in the same direction): its smooth normals, and so the
        displacement, are wrong there.
    """
    sources = [s for s in (height, solid, vector) if s is not None]
    if len(sources) != 1:
        raise InputError(
            "give exactly one of a height map (--height), a solid texture (--solid) or a vector map (--vector)"
        )
    if solid is not None:
        procedural_dims(solid)  # an unknown name fails here, not after the subdivision
    settings = settings.for_source("height" if height is not None else "solid" if solid is not None else "vector")
    check_mesh(low)
    if isinstance(settings.scale, str):  # "2%" of LOW's diagonal: in mesh units from here on
        settings = dataclasses.replace(
            settings, scale=parse_signed_length(settings.scale, low.diagonal(), name="scale")
        )
    settings.check_face_count(low.n_faces)  # before the normals, tangent frames and splits
    # a face wound the wrong way flips its contribution to the smooth normals it
    # shares, so the displacement direction is wrong around it: say so, with the fix
    warn_misoriented(low.faces, "the coarse mesh")
    if height is not None or vector is not None:
        low.require_uvs("a height or vector map")
    if vector is not None and vector.channels < 3:
        raise InputError(f"a vector displacement map needs 3 channels (RGB), got {vector.channels}")
    report(progress, 0, 3, "subdivide")
    t0 = time.perf_counter()
    # LOW's smooth normal rides along linearly: the direction field
    domain = vertex_normals(low.vertices, low.faces)
    uv_frames = None
    if vector is not None and settings.vector_space == "tangent":
        uv_frames = _low_tangent_frames(low)
    refined = _refine(low, domain, height if height is not None else vector, settings, uv_frames)
    mesh = refined.mesh
    t1 = time.perf_counter()
    report(progress, 1, 3, "displace")

    found = {}

    def find_directions() -> None:
        if settings.normals == "low":
            # unit_rows(domain)[0], in place: the interpolated normals are this run's own array
            found["directions"] = np.ascontiguousarray(refined.domain)
            unit_rows_into(found["directions"], found["directions"])
        else:
            found["directions"] = vertex_normals(mesh.vertices, mesh.faces)

    def find_heights() -> None:
        if height is not None:
            found["h"] = corner_heights(mesh, height, settings=settings)

    # a height map's samples and the directions are independent: one core each on a large mesh
    concurrently(find_directions, find_heights, threads=height is not None and parallel(mesh.n_faces))
    directions = found["directions"]
    if vector is None:
        if height is not None:
            h = found["h"]
        else:
            params = {"frequency": settings.frequency, **settings.solid_params}
            _warn_if_aliased(mesh, settings.frequency, low.diagonal())
            h = np.ascontiguousarray(procedural(solid, mesh.vertices, **params), dtype=np.float64)
        # offsets = scale (h - midlevel) n and the moved positions in one pass, with the checks' figures
        offsets = np.empty_like(directions)
        moved = np.empty_like(directions)
        longest, finite = offset_vertices(
            mesh.vertices, h, directions, float(settings.scale), float(settings.midlevel), offsets, moved
        )
    else:
        offsets = _vector_offsets(mesh, refined, vector, directions, settings)
        moved = mesh.vertices + offsets
        finite = bool(np.isfinite(moved).all())
        longest = float(np.linalg.norm(offsets, axis=1).max(initial=0.0)) if finite else 0.0
    report(progress, 2, 3, "check")
    if not finite:
        raise InputError("displacement produced non-finite positions: check the scale and the map for NaNs")
    displaced = mesh.replace(vertices=moved)
    t2 = time.perf_counter()
    # the displaced surface's own smooth normals, which every writer and renderer asks for: computed
    # here with the faces known in range, and kept on the mesh (Mesh.normals)
    _keep_normals(displaced, _smooth_normals(moved, displaced.faces))
    t3 = time.perf_counter()
    watertight = _uniform_watertight(low, displaced) if settings.max_edge is None else is_watertight(displaced.faces)
    report(progress, 3, 3, "done")
    return DisplaceResult(
        mesh=displaced,
        base=mesh,
        directions=directions,
        offsets=offsets,
        faces_in=low.n_faces,
        faces_out=displaced.n_faces,
        max_displacement=float(longest),
        watertight=watertight,
        timings={"subdivide": t1 - t0, "displace": t2 - t1, "normals": t3 - t2},
        settings=settings,
    )


def _smooth_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """:func:`reliefkit.mesh.vertex_normals` of int64 ``faces`` known to be in range: the same bits, on two cores.

    The kernel sums each vertex's face contributions in face order. Each half of the
    faces is summed on its own core; a vertex used by both halves then gets the
    second half's contributions added to the first half's sum, again in face order,
    so every sum is the one a single pass makes (the same rounding, not just ~1e-16).
    """
    n, m = len(vertices), len(faces)
    out = np.empty((n, 3))
    if not parallel(m):
        vertex_normals_into(vertices, faces, out)
        return out
    first, second = faces[: m // 2], faces[m // 2 :]
    in_first = np.zeros(n, np.uint8)
    mark_vertices(first, in_first)
    sums, second_sums, spare = np.zeros((n, 3)), np.zeros((n, 3)), np.empty((n, 3))
    concurrently(
        lambda: accumulate_normals(vertices, first, sums, out),
        lambda: accumulate_normals(vertices, second, second_sums, spare),
    )
    # the shared vertices: the first half's sums continued over the second half's faces that use them
    # (their other corners' sums are garbage here, and not taken)
    accumulate_normals(vertices, np.ascontiguousarray(second[faces_touching(second, in_first)]), sums, spare)
    take_marked_rows(in_first, sums, second_sums)
    accumulate_normals(vertices, faces[:0], second_sums, out)  # no faces: normalise only
    return out


def _keep_normals(mesh: Mesh, normals: np.ndarray) -> None:
    """Store ``normals`` as ``mesh.normals`` (what :attr:`Mesh.normals` would compute, by the same kernel)."""
    normals.flags.writeable = False  # ours alone: keep_normals then stores it without a copy
    mesh.keep_normals(normals)


def _uniform_watertight(low: Mesh, refined: Mesh) -> bool:
    """:func:`is_watertight` of ``refined``, a uniform subdivision of ``low``, decided on ``low``'s faces.

    A 1-to-4 split maps each directed edge a -> b of a face to a -> m_ab and
    m_ab -> b, and adds inside each face three edges with both directions. When no
    face of ``low`` repeats an index and no two faces share their three vertices
    (so no two faces share two edges), the inner edges of different faces are
    distinct, the children have distinct indices, and so the children's directed
    edges are distinct and closed under reversal exactly when ``low``'s are; the
    children keep both properties, so this holds for every level. Otherwise (rare,
    e.g. two triangles glued along all three edges) the refined faces are tested.
    """
    f = low.faces
    distinct = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    if distinct.all() and len(np.unique(np.sort(f, axis=1), axis=0)) == len(f):
        return is_watertight(f)
    return is_watertight(refined.faces)


def _warn_if_aliased(mesh: Mesh, frequency: float, diagonal: float) -> None:
    """Warn when a solid texture's period is shorter than two of the refined mesh's edges (Nyquist).

    Its frequency is in cycles per mesh unit, whatever the mesh's size: 4 cycles per
    unit on a mesh 658 units across puts ~2600 cycles along it, which the vertices
    sample as noise. The warning says what frequency would fit.
    """
    corners = mesh.vertices[mesh.faces]
    edge = float(np.median(np.linalg.norm(corners[:, 1] - corners[:, 0], axis=1)))
    period = 1.0 / frequency
    if edge > 0 and period < 2.0 * edge:
        fit = 1.0 / (8.0 * edge)  # 4 edges per half period: the pattern still reads
        warnings.warn(
            f"the solid texture repeats every {period:.3g} mesh units but the refined mesh's edges are {edge:.3g} "
            f"long ({diagonal:.3g} across): its vertices sample it as noise (aliasing); use --frequency "
            f"{fit:.3g} or less (cycles per mesh unit), or subdivide more (--level)",
            MeshWarning,
            stacklevel=3,
        )


def _refine(
    low: Mesh, domain: np.ndarray, texture: Texture | None, settings: DisplaceSettings, uv_domain: np.ndarray | None
) -> Refined:
    if settings.max_edge is None:
        level = 0 if settings.level is None else int(settings.level)
        refined = refine_uniform(
            low, domain, scheme=settings.scheme, level=level, uv_domain=uv_domain, max_faces=settings.max_faces
        )
    else:
        metric, bound = _resolve_max_edge(low, texture, settings)
        shape = None if texture is None else (texture.height, texture.width)
        refined = refine_adaptive(
            low,
            domain,
            metric=metric,
            bound=bound,
            texture_shape=shape,
            max_faces=settings.max_faces,
            uv_domain=uv_domain,
            scheme=settings.scheme,
            smooth_levels=settings.smooth_levels,
        )
    return refined


def _low_tangent_frames(low: Mesh) -> np.ndarray:
    """LOW's MikkTSpace tangent (xyz) and sign per UV index, shape (k, 4).

    MikkTSpace gives one frame per face corner; corners sharing a UV index share
    position, normal and UV, so MikkTSpace gives them the same frame (we average
    the few it splits by angle, then interpolate linearly like any UV attribute).
    """
    from ..mesh import tangents  # MikkTSpace, per face corner

    t = tangents(low).reshape(-1, 4).astype(np.float64)
    out = _mean_by(low.uv_faces.ravel(), t, len(low.uvs))
    out[:, 3] = np.where(out[:, 3] < 0, -1.0, 1.0)
    return out


def _vector_offsets(
    mesh: Mesh, refined: Refined, vector: Texture, directions: np.ndarray, settings: DisplaceSettings
) -> np.ndarray:
    pairs = vertex_uv_pairs(mesh)
    rgb = sample(
        vector,
        mesh.uvs[pairs[:, 1]],
        filter=settings.filter,
        address_mode=settings.address_mode,
        transform=settings.transform,
    )[:, :3].astype(np.float64)
    d = settings.scale * (rgb - settings.midlevel)
    if settings.vector_space == "tangent":
        # d = x T + y B + z N in LOW's frame at this UV, as a tangent-space normal map
        # is decoded (docs/conventions.md): T interpolated and not renormalised, N the
        # displacement direction, B = sign * cross(N, T) per point (MikkTSpace)
        from ..mesh import bitangents

        frame = refined.uv_domain[pairs[:, 1]]
        n = directions[pairs[:, 0]]
        b = bitangents(n, frame)
        d = d[:, :1] * frame[:, :3] + d[:, 1:2] * b + d[:, 2:3] * n
    return _mean_by(pairs[:, 0], d, mesh.n_vertices)
