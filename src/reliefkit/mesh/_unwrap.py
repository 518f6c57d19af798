"""UV unwrapping with xatlas.

xatlas cuts the surface into charts, flattens and packs them, and returns a
mesh split at the chart seams together with ``vmapping`` (new vertex -> input
vertex). We keep only what a :class:`Mesh` needs: the welded positions and
faces stay exactly as given, the new UVs become face-corner UVs
(``uv_faces``), so seams split UVs and never positions (docs/conventions.md).

xatlas checks a chart's flattening for flipped faces and for crossings of its
boundary, but not for faces folded over one another inside the chart (LSCM
does that around the sharp cones that decimating a noisy scan leaves, e.g.
faces sharing one vertex overlapping by tens of texels). :func:`unwrap` looks
for such pairs, cuts one face of each out of its chart and packs the charts
again (translations only), so no two faces overlap in UV.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._progress import ProgressCallback, report
from ..errors import InputError, ProcessingError
from ._checks import check_float32_range
from ._mesh import Mesh, require_mesh

__all__ = ["unwrap", "uv_summary", "UVSummary", "signed_uv_areas"]

# how much to shrink xatlas's texel density each time the charts do not fit one
# square atlas of the requested resolution, and how often to try
_SHRINK = 0.95
_TRIES = 12
# UV faces whose interiors overlap by more than this (UV units, 1/1000 of a
# texel at 1M texels) count as folded over one another
_FOLD_EPS = 1e-9


def _atlas(vertices: np.ndarray, faces: np.ndarray, *, resolution: int, padding: int, texels_per_unit: float):
    import xatlas

    atlas = xatlas.Atlas()
    atlas.add_mesh(vertices, faces)
    charts = xatlas.ChartOptions()
    charts.fix_winding = True
    pack = xatlas.PackOptions()
    pack.resolution = resolution
    pack.padding = padding
    pack.texels_per_unit = texels_per_unit
    # xatlas's packing rotations can mirror a chart (about half of spot's
    # charts), which would flip MikkTSpace signs and any pattern mapped on it
    pack.rotate_charts = False
    atlas.generate(chart_options=charts, pack_options=pack)
    return atlas


def _pack_uvs(uvs: np.ndarray, uv_faces: np.ndarray, *, resolution: int, padding: int, texels_per_unit: float):
    import xatlas

    atlas = xatlas.Atlas()
    atlas.add_uv_mesh(uvs.astype(np.float32), uv_faces.astype(np.uint32))
    pack = xatlas.PackOptions()
    pack.resolution = resolution
    pack.padding = padding
    pack.texels_per_unit = texels_per_unit
    pack.rotate_charts = False  # as in _atlas: no mirrored charts
    atlas.generate(pack_options=pack)
    return atlas


def _uv_charts(uv_faces: np.ndarray, n_uvs: int) -> np.ndarray:
    """Chart label of each face: components of the faces joined where they share UV indices."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([uv_faces[:, 0], uv_faces[:, 1]])
    cols = np.concatenate([uv_faces[:, 1], uv_faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_uvs, n_uvs))
    return connected_components(graph, directed=False)[1][uv_faces[:, 0]]


def _folded_face_pairs(uvs: np.ndarray, uv_faces: np.ndarray) -> np.ndarray:
    """Pairs ``(f, g)``, ``f < g``, of faces of one UV chart whose interiors overlap in UV, shape (k, 2)."""
    tri = np.ascontiguousarray(uvs[uv_faces], dtype=np.float64)
    chart = np.ascontiguousarray(_uv_charts(uv_faces, len(uvs)), dtype=np.int64)
    from ._kernels import overlapping_uv_pairs

    pairs = overlapping_uv_pairs(tri, chart, _FOLD_EPS)
    return np.array(sorted(set(pairs)), dtype=np.int64).reshape(-1, 2)


def _cut_folds(uvs: np.ndarray, uv_faces: np.ndarray, side: int, *, resolution: int | None, padding: int):
    """Cut one face of each folded pair out of its chart and re-pack; ``side`` is the atlas's texels."""
    pairs = _folded_face_pairs(uvs, uv_faces)
    if len(pairs) == 0:
        return uvs, uv_faces
    # greedily cut the faces in most pairs until every pair has one cut
    count = np.bincount(pairs.ravel(), minlength=len(uv_faces))
    cut: set[int] = set()
    for f, g in pairs[np.argsort(-np.maximum(count[pairs[:, 0]], count[pairs[:, 1]]), kind="stable")]:
        if f not in cut and g not in cut:
            cut.add(int(f) if count[f] >= count[g] else int(g))
    cut_faces = np.array(sorted(cut))
    # fresh UVs for each cut face, moved apart (xatlas joins charts at coincident UVs); packing
    # only translates charts, at the same texel density (texel units, one texel per unit)
    moved = (
        uvs[uv_faces[cut_faces]]
        + np.stack([2.0 + 2.0 * np.arange(len(cut_faces)), np.zeros(len(cut_faces))], axis=1)[:, None, :]
    )
    uv_faces = uv_faces.copy()
    uv_faces[cut_faces] = len(uvs) + np.arange(3 * len(cut_faces)).reshape(-1, 3)
    uvs = np.vstack([uvs, moved.reshape(-1, 2)])
    used, remap = np.unique(uv_faces, return_inverse=True)
    uvs, uv_faces = uvs[used] * side, remap.reshape(-1, 3)
    density = 1.0
    for _ in range(_TRIES):
        atlas = _pack_uvs(uvs, uv_faces, resolution=resolution or 0, padding=padding, texels_per_unit=density)
        if atlas.atlas_count == 1:
            break
        density *= _SHRINK
    if atlas.atlas_count != 1:
        raise ProcessingError(
            f"xatlas needed {atlas.atlas_count} atlases at resolution {resolution}: use a larger --resolution"
        )
    vmapping, indices, packed = atlas[0]
    if not np.array_equal(vmapping[indices], uv_faces):
        raise ProcessingError("xatlas changed the UV faces while packing (please report this with the mesh)")
    packed = packed.astype(np.float64) * np.array([atlas.width, atlas.height]) / max(atlas.width, atlas.height)
    return packed, indices.astype(np.int64)


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def check_unwrap_options(*, resolution: int | None, padding: int) -> None:
    """Raise :class:`InputError` for options :func:`unwrap` would refuse (cheap; callers validate first)."""
    if resolution is not None and (not _is_int(resolution) or not 16 <= resolution <= 65536):
        raise InputError(f"resolution must be an integer number of texels in 16..65536, got {resolution!r}")
    if not _is_int(padding) or not 0 <= padding <= 64:
        raise InputError(f"padding must be an integer number of texels in 0..64, got {padding!r}")


def unwrap(
    mesh: Mesh,
    *,
    resolution: int | None = None,
    padding: int = 2,
    progress: ProgressCallback | None = None,
) -> Mesh:
    """New UVs for ``mesh`` from xatlas; positions and faces are kept unchanged.

    Parameters
    ----------
    mesh : Mesh
        Any triangle mesh; existing UVs are replaced.
    resolution : int, optional
        Edge length, in texels, of the square texture the charts are packed
        for, so that ``padding`` texels of gutter separate them at that size.
        Default: xatlas's own estimate from the surface area (about 1000
        texels for most meshes), rescaled uniformly into the unit square.
    padding : int, default 2
        Texels between charts at ``resolution``.
    progress : callable, optional
        ``progress(done, total, label)``, see :mod:`reliefkit._progress`.

    Returns
    -------
    Mesh
        Same ``vertices``, ``faces`` and ``corner_normals``; new ``uvs`` and
        ``uv_faces``, with every chart inside [0, 1]^2, u right, v up, and the
        faces counter-clockwise in UV as in 3-D (xatlas's ``fix_winding``, and
        no chart rotation while packing, which can mirror charts), so no chart
        is mirrored and MikkTSpace signs are +1.

    Raises
    ------
    InputError
        If ``resolution`` or ``padding`` is not a sensible integer, or the geometry is
        out of float32's range (:func:`reliefkit.mesh.check_float32_range`).
    ProcessingError
        If xatlas fails or the charts never fit one atlas.

    Notes
    -----
    With ``resolution`` given, xatlas packs at an exact ``resolution`` x
    ``resolution`` atlas; where its texel-density estimate needs more than one
    atlas, the density is lowered by 5 % and the charts are packed again.
    Faces with zero area get all three UVs at one point. Where xatlas folds
    faces of one chart over one another (it does not check for that), one face
    of each such pair is cut out as a chart of its own and the charts are
    packed again at the same texel density, so the result has no overlaps.
    """
    require_mesh(mesh)
    check_unwrap_options(resolution=resolution, padding=padding)
    if mesh.n_faces == 0:
        raise InputError("the mesh has no faces to unwrap")
    # xatlas works in float32: geometry beyond it kept xatlas busy for minutes
    check_float32_range(mesh)
    vertices = mesh.vertices.astype(np.float32)
    faces = mesh.faces.astype(np.uint32)
    total = 1 if resolution is None else 2
    report(progress, 0, total, "xatlas charts")
    try:
        atlas = _atlas(vertices, faces, resolution=resolution or 0, padding=int(padding), texels_per_unit=0.0)
        if resolution is not None:
            report(progress, 1, total, "xatlas packing")
            density = atlas.texels_per_unit * resolution / max(atlas.width, atlas.height)
            for _ in range(_TRIES):
                atlas = _atlas(
                    vertices, faces, resolution=int(resolution), padding=int(padding), texels_per_unit=density
                )
                if atlas.atlas_count == 1:
                    break
                density *= _SHRINK
    except (RuntimeError, ValueError) as exc:
        raise ProcessingError(
            f"xatlas could not unwrap the mesh: {exc} (look for non-manifold or degenerate faces with reliefkit.mesh.check_mesh)"
        ) from None
    if atlas.atlas_count != 1:
        raise ProcessingError(
            f"xatlas needed {atlas.atlas_count} atlases at resolution {resolution}: use a larger --resolution"
        )
    vmapping, indices, uvs = atlas[0]
    if not np.array_equal(vmapping[indices], mesh.faces):
        raise ProcessingError("xatlas changed the faces of the mesh (please report this with the mesh)")
    # xatlas normalises u by the atlas width and v by its height; one common
    # scale keeps texels square when the atlas is not
    uvs = uvs.astype(np.float64) * np.array([atlas.width, atlas.height]) / max(atlas.width, atlas.height)
    uv_faces = indices.astype(np.int64)
    try:
        uvs, uv_faces = _cut_folds(
            uvs, uv_faces, max(atlas.width, atlas.height), resolution=resolution, padding=int(padding)
        )
    except (RuntimeError, ValueError) as exc:
        raise ProcessingError(f"xatlas could not re-pack the charts: {exc}") from None
    report(progress, total, total, "unwrapped")
    return Mesh(mesh.vertices, mesh.faces, uvs, uv_faces, mesh.corner_normals)


def signed_uv_areas(corner_uvs: np.ndarray) -> np.ndarray:
    """Signed area of each face in UV space, positive counter-clockwise (not mirrored).

    Parameters
    ----------
    corner_uvs : ndarray of shape (m, 3, 2)
        UVs per face corner, as :meth:`Mesh.corner_uvs` gives them.

    Returns
    -------
    ndarray of shape (m,), float64
        In units of the UV square (1 is the whole texture); ``np.abs`` of it
        is the area a face covers.
    """
    e1, e2 = corner_uvs[:, 1] - corner_uvs[:, 0], corner_uvs[:, 2] - corner_uvs[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


@dataclass(frozen=True, kw_only=True)
class UVSummary:
    """Facts about a mesh's UV layout (for summaries and checks).

    Attributes
    ----------
    charts : int
        Connected pieces of the UV layout (faces joined where they share UV
        indices).
    uv_area : float
        Total UV area of the faces, as a fraction of the unit square (the
        share of a texture the mesh uses; overlaps count twice).
    mirrored_faces : int
        Faces clockwise in UV (mirrored; MikkTSpace sign -1).
    in_unit_square : bool
        Whether every UV lies in [0, 1]^2.
    """

    charts: int
    uv_area: float
    mirrored_faces: int
    in_unit_square: bool

    def to_dict(self) -> dict:
        return {
            "charts": self.charts,
            "uv_area": self.uv_area,
            "mirrored_faces": self.mirrored_faces,
            "in_unit_square": self.in_unit_square,
        }


def uv_summary(mesh: Mesh) -> UVSummary:
    """Count charts, UV area and mirrored faces of ``mesh``'s UVs.

    Raises
    ------
    InputError
        If the mesh has no UVs.
    """
    mesh.require_uvs("a UV summary")
    uf = mesh.uv_faces
    charts = len(np.unique(_uv_charts(uf, len(mesh.uvs))))
    areas = signed_uv_areas(mesh.corner_uvs())
    used = mesh.uvs[np.unique(uf)]
    return UVSummary(
        charts=int(charts),
        uv_area=float(np.abs(areas).sum()),
        mirrored_faces=int((areas < 0).sum()),
        in_unit_square=bool(((used >= 0) & (used <= 1)).all()),
    )
