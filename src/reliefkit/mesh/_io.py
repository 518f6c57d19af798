"""Reading and writing meshes (OBJ, PLY, GLB/glTF, OFF, STL).

OBJ is read by our strict reader (``_obj.py``), triangle PLY with fixed-size
records by our vectorised reader (``_ply.py``); trimesh reads everything else.

trimesh splits vertices wherever a position carries more than one UV (it must,
for GPU-style buffers); :func:`load_mesh` welds them back by exact position so
that :class:`~reliefkit.mesh.Mesh` holds both views. OBJ is written by our own
writer so that positions stay welded in the file (``v`` and ``vt`` indexed
separately), as Blender and MeshLab expect. PLY is written by our own writer too:
welded positions with per-face-corner ``texcoord`` (MeshLab's layout, read by
trimesh, MeshLab and our reader), or split per-vertex ``s, t`` on request. GLB
and glTF go through trimesh and must split vertices at UV seams (glTF has only
per-vertex attributes); OFF and STL cannot hold UVs at all.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..errors import InputError, check_choice
from ._checks import check_float32_range
from ._mesh import Mesh
from ._obj import read_obj
from ._ply import check_face_indices, read_ply

__all__ = ["load_mesh", "save_mesh", "weld", "check_mesh_output", "MESH_SUFFIXES", "UV_SUFFIXES", "PLY_UV_LAYOUTS"]

MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".off", ".stl")
# the formats that can store texture coordinates (OFF and STL cannot)
UV_SUFFIXES = (".obj", ".ply", ".glb", ".gltf")
PLY_UV_LAYOUTS = ("corner", "vertex")


def check_mesh_output(path: str | os.PathLike, *, uvs: bool) -> Path:
    """Refuse, before any work, an output mesh path whose format cannot hold the result.

    Parameters
    ----------
    path : path-like
        The output file; its suffix picks the format.
    uvs : bool
        Whether the mesh to be written has UVs; OFF and STL would silently drop them.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        An unknown suffix, or a UV-less format for a mesh with UVs.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"unsupported output format {path.suffix!r} for {path}: use one of {', '.join(MESH_SUFFIXES)}")
    if uvs and suffix not in UV_SUFFIXES:
        raise InputError(
            f"output {path}: {suffix} cannot store the result's UVs: use one of "
            f"{', '.join(s.lstrip('.') for s in UV_SUFFIXES)}"
        )
    return path


def weld(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge rows with exactly equal coordinates.

    Returns
    -------
    unique : ndarray of shape (n, d)
        Distinct rows, in order of first appearance (so welding a welded mesh is
        the identity).
    inverse : ndarray of shape (len(points),)
        ``unique[inverse] == points``.

    Notes
    -----
    Rows are grouped by a 64-bit hash of their bits, sorted once (a 1-D sort:
    ~6x faster than a lexicographic sort of the columns on a million rows, and
    ``np.unique(axis=0)`` is slower still); rows of one hash are then checked
    equal, and on a collision (two different rows with one hash) the
    lexicographic sort decides instead.
    """
    pts = np.ascontiguousarray(points)
    if len(pts) == 0:
        return pts.copy(), np.zeros(0, dtype=np.int64)
    # +0.0 turns -0.0 into 0.0 so that equal coordinates compare equal bitwise too
    cols = np.ascontiguousarray(pts + 0.0, dtype=np.float64)
    if len(cols) >= _COMPILED_WELD_ROWS:
        from ._kernels import weld_bits

        first, inverse = weld_bits(cols.view(np.uint64).reshape(cols.shape))
        return points[first], inverse
    key = _row_hash(cols)
    order = np.argsort(key, kind="stable")
    sorted_pts = cols[order]
    differ = np.any(sorted_pts[1:] != sorted_pts[:-1], axis=1)
    same_key = key[order[1:]] == key[order[:-1]]
    if (differ & same_key).any():  # a collision: equal rows may not be neighbours in this order
        order = np.lexsort(cols.T[::-1])
        sorted_pts = cols[order]
        differ = np.any(sorted_pts[1:] != sorted_pts[:-1], axis=1)
    new_group = np.empty(len(pts), dtype=bool)
    new_group[0] = True
    new_group[1:] = differ
    first = order[new_group]  # both sorts are stable: each group starts at its first appearance
    is_first = np.zeros(len(pts), dtype=bool)
    is_first[first] = True
    rank = (np.cumsum(is_first) - 1)[first]  # of each group, in order of first appearance
    inverse = np.empty(len(pts), dtype=np.int64)
    inverse[order] = rank[np.cumsum(new_group) - 1]
    return points[is_first], inverse


# from this many rows up weld runs the compiled hash table (reliefkit.mesh._kernels.weld_bits): the same result,
# ~10x faster on millions of rows (below it the sort is as fast)
_COMPILED_WELD_ROWS = 200_000


def _row_hash(cols: np.ndarray) -> np.ndarray:
    """A 64-bit hash of each row's float64 bits (multiply-xorshift per column; wraps by design)."""
    bits = cols.view(np.uint64).reshape(cols.shape)
    h = np.full(len(cols), 0x9E3779B97F4A7C15, dtype=np.uint64)
    for j in range(bits.shape[1]):
        h ^= bits[:, j]
        h *= np.uint64(0xBF58476D1CE4E5B9)
        h ^= h >> np.uint64(31)
    return h


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Read a triangle mesh, keeping face-corner UVs and file normals.

    Parameters
    ----------
    path : path-like
        ``.obj``, ``.ply``, ``.glb``, ``.gltf``, ``.off`` or ``.stl``. Quads are
        split (0, 1, 2), (0, 2, 3). A multi-object file (glTF scene) is merged.

    Returns
    -------
    Mesh

    Raises
    ------
    InputError
        Missing or unreadable file, no triangles, NaN/inf coordinates, geometry
        float32 cannot hold (:func:`~reliefkit.mesh.check_float32_range`); for OBJ,
        a damaged file (see Notes).

    Warns
    -----
    MeshWarning
        An OBJ whose faces use fewer than half of its vertices (it may be truncated),
        or whose texture coordinates or normals are on only some faces (dropped).

    Notes
    -----
    OBJ is read by a strict reader of our own (``reliefkit.mesh._obj``, one compiled
    pass: 1.5M triangles with UVs and normals in ~0.9 s where trimesh takes ~10 s). It
    refuses, naming the line, a malformed record (too few numbers, text that is not a
    number, a face of fewer than 3 corners, a line cut in half), an index outside the
    file's ``v``/``vt``/``vn``, and a face mixing corners with and without ``vt`` or
    ``vn``; polygons are fan-split (0, 1, 2), (0, 2, 3), ... in file order. It gives
    trimesh's arrays (vertices used by faces, in file order; the same faces, corner
    UVs and corner normals) except that the UV table keeps the file's order (trimesh's
    follows its vertex split, from an unstable sort), and a file with several
    materials keeps its face order (trimesh groups faces by material).

    A PLY of triangles with fixed-size records (what :func:`save_mesh` and most
    scanners write) is read by a vectorised reader (``reliefkit.mesh._ply``), about
    3x faster than trimesh on 1.5M triangles; anything else falls back to trimesh.
    Both give the same arrays, except that the fast path keeps file normals and
    unreferenced vertices that trimesh drops when a PLY's UVs make it re-split
    vertices, and keeps UVs exactly as stored (trimesh merges those within 1e-8).
    With per-corner ``texcoord`` the UV table's order may differ (trimesh's comes
    from an unstable sort); the corner UVs are the same.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"mesh file not found: {path} (check the path)")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"unsupported mesh format {path.suffix!r} for {path}: use one of {', '.join(MESH_SUFFIXES)}")
    if path.suffix.lower() == ".obj":
        obj = read_obj(path)
        return _assemble(path, obj.vertices, obj.faces, obj.uv, obj.uv_index, None, corner_normals=obj.corner_normals)
    if path.suffix.lower() == ".ply":
        # fixed-size triangle records are read in one numpy call; the rest goes through trimesh
        ply = read_ply(path)
        if ply is not None:
            return _assemble(path, ply.vertices, ply.faces, ply.uv, ply.uv_index, ply.normals)
    return _load_trimesh(path)


def _load_trimesh(path: Path) -> Mesh:
    """The general path: any format and any PLY, through trimesh."""
    import trimesh

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(path, process=False, force=None)
    except Exception as exc:  # trimesh raises many kinds on corrupt input
        raise InputError(
            f"cannot read mesh {path}: {type(exc).__name__}: {exc} (is the file complete and a valid {path.suffix} file?)"
        ) from None
    if isinstance(loaded, trimesh.Scene):
        geoms = _scene_geometry(loaded)
        if not geoms:
            raise InputError(f"{path} contains no triangle mesh")
        loaded = geoms[0] if len(geoms) == 1 else trimesh.util.concatenate(geoms)
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(f"{path} contains no triangles (is it a point cloud or empty?)")
    split_v = np.asarray(loaded.vertices, dtype=np.float64)
    split_f = np.asarray(loaded.faces, dtype=np.int64)
    uv = getattr(loaded.visual, "uv", None)
    if uv is not None and len(uv) != len(split_v):
        uv = None
    normals = None
    if "vertex_normals" in loaded._cache or getattr(loaded, "_vertex_normals_from_file", False):
        normals = np.asarray(loaded.vertex_normals)
    return _assemble(path, split_v, split_f, uv, None if uv is None else split_f, normals)


def _assemble(
    path: Path,
    split_v: np.ndarray,
    split_f: np.ndarray,
    uv: np.ndarray | None,
    uv_index: np.ndarray | None,
    normals: np.ndarray | None,
    *,
    corner_normals: np.ndarray | None = None,
) -> Mesh:
    """Check a loaded mesh and weld it into the two views of :class:`Mesh`.

    Parameters
    ----------
    split_v : (n, 3) positions as stored, possibly repeated at UV seams
    split_f : (m, 3) triangles indexing ``split_v``
    uv : (k, 2) texture coordinates or None; corner j of face i has ``uv[uv_index[i, j]]``
    normals : (n, 3) file normals per stored vertex or None; dropped unless finite
    corner_normals : (m, 3, 3) file normals per face corner (OBJ's ``vn``), instead of ``normals``
    """
    if not np.isfinite(split_v).all():
        bad = int((~np.isfinite(split_v)).any(axis=1).sum())
        raise InputError(f"{path} has {bad} vertices with NaN or infinite coordinates: fix or remove them")
    check_float32_range(split_v, what=str(path))
    # before any fancy indexing: numpy would wrap a negative index to another vertex silently
    check_face_indices(path, split_f, len(split_v))
    verts, remap = weld(split_v)
    faces = remap[split_f]
    uvs = uv_faces = None
    if uv is not None:
        uv = np.asarray(uv, dtype=np.float64)
        if not np.isfinite(uv).all():
            raise InputError(f"{path} has NaN or infinite texture coordinates: fix the UV map")
        uvs, uv_remap = weld(uv)
        uv_faces = uv_remap[uv_index]
    if corner_normals is not None:
        corner_normals = corner_normals if np.isfinite(corner_normals).all() else None
    elif normals is not None and normals.shape == split_v.shape and np.isfinite(normals).all():
        # Mesh stores float32: cast before the per-corner gather, which is then half the bytes
        corner_normals = np.asarray(normals, dtype=np.float32)[split_f]
    return Mesh(verts, faces, uvs, uv_faces, corner_normals)


def _scene_geometry(scene) -> list:
    """The scene's triangle meshes in world space, keeping the normals read from the file.

    ``Scene.dump()`` copies each geometry without its cache, which is where trimesh
    keeps file normals, so GLB/glTF normals would be lost.
    """
    import trimesh

    geoms = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geom = scene.geometry.get(name)
        if isinstance(geom, trimesh.Trimesh):
            geom = geom.copy(include_cache=True)
            geom.apply_transform(transform)  # rotates cached normals too
            geoms.append(geom)
    return geoms


def _split_for_export(mesh: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """One vertex per distinct (position, uv) pair, as GPU formats need."""
    normals = mesh.normals
    if mesh.uvs is None:
        return mesh.vertices, mesh.faces, None, normals
    vertex, uv, faces = mesh.split_at_seams()
    return mesh.vertices[vertex], faces, mesh.uvs[uv], normals[vertex]


def _obj_bytes(mesh: Mesh) -> np.ndarray:
    """The OBJ text: ``v`` (``%.9g``), ``vt`` (``%.9g``), ``vn`` (smooth normals, ``%.6f``), ``f v/t/n`` or ``f v//n``.

    One ``vn`` per vertex, so a corner's normal index is its vertex index. Formatted by
    the compiled ``_obj_write.obj_text`` (the bytes Python's ``%`` gives, ~10x faster);
    returned as a uint8 array, which ``write_bytes`` takes like bytes.
    """
    from ._obj_write import obj_text

    return obj_text(b"# written by reliefkit\n", mesh.vertices, mesh.uvs, mesh.normals, mesh.faces, mesh.uv_faces)


def _ply_bytes(mesh: Mesh, uv_layout: str) -> bytes:
    """Binary little-endian PLY: double positions, float normals, triangles, UVs in ``uv_layout``.

    ``'corner'`` keeps positions welded (a watertight mesh stays watertight in
    the file) and stores the UVs per face corner as ``texcoord`` (a list of 6:
    u0 v0 u1 v1 u2 v2), MeshLab's layout; ``'vertex'`` splits vertices at UV
    seams and stores ``s, t`` per vertex, for readers that know only that.
    Positions are double so that no two distinct vertices merge on reading.
    """
    normals = mesh.normals
    v, f, uv = mesh.vertices, mesh.faces, None
    if mesh.uvs is not None and uv_layout == "vertex":
        vertex, uv_index, f = mesh.split_at_seams()
        v, normals, uv = v[vertex], normals[vertex], mesh.uvs[uv_index]
    vfields = [("xyz", "<f8", (3,)), ("n", "<f4", (3,))]
    vprops = [
        "property double x",
        "property double y",
        "property double z",
        "property float nx",
        "property float ny",
        "property float nz",
    ]
    if uv is not None:
        vfields.append(("st", "<f4", (2,)))
        vprops += ["property float s", "property float t"]
    vrec = np.empty(len(v), dtype=vfields)
    vrec["xyz"], vrec["n"] = v, normals
    if uv is not None:
        vrec["st"] = uv
    ffields = [("nv", "u1"), ("vi", "<i4", (3,))]
    fprops = ["property list uchar int vertex_indices"]
    corner = mesh.uvs is not None and uv_layout == "corner"
    if corner:
        ffields += [("nt", "u1"), ("tc", "<f4", (6,))]
        fprops.append("property list uchar float texcoord")
    frec = np.empty(len(f), dtype=ffields)
    frec["nv"], frec["vi"] = 3, f
    if corner:
        frec["nt"], frec["tc"] = 6, mesh.corner_uvs().reshape(-1, 6)
    header = (
        "\n".join(
            [
                "ply",
                "format binary_little_endian 1.0",
                "comment written by reliefkit",
                f"element vertex {len(v)}",
                *vprops,
                f"element face {len(f)}",
                *fprops,
                "end_header",
            ]
        )
        + "\n"
    )
    return header.encode("ascii") + vrec.tobytes() + frec.tobytes()


def save_mesh(mesh: Mesh, path: str | os.PathLike, *, ply_uvs: str = "corner") -> Path:
    """Write ``mesh`` atomically with fresh smooth normals.

    Parameters
    ----------
    mesh : Mesh
    path : path-like
        Its suffix picks the format: ``.obj``, ``.ply``, ``.glb``, ``.gltf``,
        ``.off`` or ``.stl``. Missing parent folders are created.
    ply_uvs : {'corner', 'vertex'}
        PLY only: UVs per face corner (``texcoord``, positions stay welded; read
        by trimesh, MeshLab and :func:`load_mesh`) or per vertex (``s, t``,
        vertices split at UV seams, for readers without ``texcoord``, e.g. Blender's).

    Returns
    -------
    Path
        The written file.

    Notes
    -----
    OBJ and PLY (by default) keep positions welded, so a watertight mesh is
    watertight in the file. GLB and glTF split vertices at UV seams: glTF has
    per-vertex attributes only, so a reader that does not weld by position sees
    the seams as boundaries. A ``.gltf`` is one self-contained file (its buffer
    embedded as a data URI). OFF and STL hold no UVs; they are dropped (the CLI
    refuses those formats for a mesh with UVs, see :func:`check_mesh_output`).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"unsupported output format {suffix!r} for {path}: use one of {', '.join(MESH_SUFFIXES)}")
    check_choice("PLY UV layout", ply_uvs, PLY_UV_LAYOUTS)
    with atomic_path(path) as tmp:
        if suffix == ".obj":
            tmp.write_bytes(_obj_bytes(mesh))
        elif suffix == ".ply":
            tmp.write_bytes(_ply_bytes(mesh, ply_uvs))
        else:
            import trimesh  # ~0.7 s to import: only the formats written through it pay

            v, f, uv, n = _split_for_export(mesh)
            visual = trimesh.visual.TextureVisuals(uv=uv) if uv is not None else None
            tm = trimesh.Trimesh(v, f, vertex_normals=n, visual=visual, process=False)
            if suffix == ".gltf":
                # trimesh returns {name: bytes} for glTF; an embedded buffer makes it one file,
                # so the write stays a single atomic rename and nothing is left beside it
                files = tm.export(file_type="gltf", embed_buffers=True)
                data = files["model.gltf"]
            else:
                data = tm.export(file_type=suffix.lstrip("."))
            tmp.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path
