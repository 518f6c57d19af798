"""UV unwrapping with xatlas.

xatlas cuts the surface into charts, flattens and packs them, and returns a
mesh split at the chart seams together with ``vmapping`` (new vertex -> input
vertex). We keep only what a :class:`Mesh` needs: the welded positions and
faces stay exactly as given, the new UVs become face-corner UVs
(``uv_faces``), so seams split UVs and never positions (CONVENTIONS.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._progress import ProgressCallback, report
from ..errors import InputError, ProcessingError
from ._mesh import Mesh, require_mesh

__all__ = ["unwrap", "uv_summary", "UVSummary", "signed_uv_areas"]

# how much to shrink xatlas's texel density each time the charts do not fit one
# square atlas of the requested resolution, and how often to try
_SHRINK = 0.95
_TRIES = 12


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
        If ``resolution`` or ``padding`` is not a sensible integer.
    ProcessingError
        If xatlas fails or the charts never fit one atlas.

    Notes
    -----
    With ``resolution`` given, xatlas packs at an exact ``resolution`` x
    ``resolution`` atlas; where its texel-density estimate needs more than one
    atlas, the density is lowered by 5 % and the charts are packed again.
    Faces with zero area get all three UVs at one point.
    """
    require_mesh(mesh)
    check_unwrap_options(resolution=resolution, padding=padding)
    if mesh.n_faces == 0:
        raise InputError("the mesh has no faces to unwrap")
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
                atlas = _atlas(vertices, faces, resolution=int(resolution), padding=int(padding), texels_per_unit=density)
                if atlas.atlas_count == 1:
                    break
                density *= _SHRINK
    except (RuntimeError, ValueError) as exc:
        raise ProcessingError(f"xatlas could not unwrap the mesh: {exc} (look for non-manifold or degenerate faces with reliefkit.mesh.check_mesh)") from None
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
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    mesh.require_uvs("a UV summary")
    uf = mesh.uv_faces
    k = len(mesh.uvs)
    # join the corners of each face; components of the UV graph are the charts
    rows = np.concatenate([uf[:, 0], uf[:, 1]])
    cols = np.concatenate([uf[:, 1], uf[:, 2]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(k, k))
    _, labels = connected_components(graph, directed=False)
    charts = len(np.unique(labels[uf[:, 0]]))
    areas = signed_uv_areas(mesh.corner_uvs())
    used = mesh.uvs[np.unique(uf)]
    return UVSummary(
        charts=int(charts),
        uv_area=float(np.abs(areas).sum()),
        mirrored_faces=int((areas < 0).sum()),
        in_unit_square=bool(((used >= 0) & (used <= 1)).all()),
    )
