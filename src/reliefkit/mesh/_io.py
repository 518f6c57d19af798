"""Reading and writing meshes (OBJ, PLY, GLB/glTF, OFF, STL) through trimesh.

Triangle PLY with fixed-size records is read by our vectorised reader (``_ply.py``)
instead; trimesh reads everything else.

trimesh splits vertices wherever a position carries more than one UV (it must,
for GPU-style buffers); :func:`load_mesh` welds them back by exact position so
that :class:`~reliefkit.mesh.Mesh` holds both views. OBJ is written by our own
writer so that positions stay welded in the file (``v`` and ``vt`` indexed
separately), as Blender and MeshLab expect; the other formats go through trimesh.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..errors import InputError
from ._mesh import Mesh
from ._normals import vertex_normals
from ._ply import read_ply

__all__ = ["load_mesh", "save_mesh", "weld", "MESH_SUFFIXES"]

MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".off", ".stl")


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
        Missing or unreadable file, no triangles, NaN/inf coordinates.

    Notes
    -----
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
        raise InputError(f"cannot read mesh {path}: {type(exc).__name__}: {exc} (is the file complete and a valid {path.suffix} file?)") from None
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


def _assemble(path: Path, split_v: np.ndarray, split_f: np.ndarray, uv: np.ndarray | None,
              uv_index: np.ndarray | None, normals: np.ndarray | None) -> Mesh:
    """Check a loaded mesh and weld it into the two views of :class:`Mesh`.

    Parameters
    ----------
    split_v : (n, 3) positions as stored, possibly repeated at UV seams
    split_f : (m, 3) triangles indexing ``split_v``
    uv : (k, 2) texture coordinates or None; corner j of face i has ``uv[uv_index[i, j]]``
    normals : (n, 3) file normals per stored vertex or None; dropped unless finite
    """
    if not np.isfinite(split_v).all():
        bad = int((~np.isfinite(split_v)).any(axis=1).sum())
        raise InputError(f"{path} has {bad} vertices with NaN or infinite coordinates: fix or remove them")
    verts, remap = weld(split_v)
    faces = remap[split_f]
    uvs = uv_faces = None
    if uv is not None:
        uv = np.asarray(uv, dtype=np.float64)
        if not np.isfinite(uv).all():
            raise InputError(f"{path} has NaN or infinite texture coordinates: fix the UV map")
        uvs, uv_remap = weld(uv)
        uv_faces = uv_remap[uv_index]
    corner_normals = None
    if normals is not None and normals.shape == split_v.shape and np.isfinite(normals).all():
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
    normals = vertex_normals(mesh.vertices, mesh.faces)
    if mesh.uvs is None:
        return mesh.vertices, mesh.faces, None, normals
    vertex, uv, faces = mesh.split_at_seams()
    return mesh.vertices[vertex], faces, mesh.uvs[uv], normals[vertex]


def _write_rows(buf: io.BytesIO, fmt: str, rows: np.ndarray, chunk: int = 65536) -> None:
    """``np.savetxt`` without its per-row Python loop: one %-format per chunk of rows."""
    for start in range(0, len(rows), chunk):
        part = rows[start : start + chunk]
        buf.write(((fmt + "\n") * len(part) % tuple(part.ravel().tolist())).encode("ascii"))


def _obj_bytes(mesh: Mesh) -> bytes:
    normals = vertex_normals(mesh.vertices, mesh.faces)
    buf = io.BytesIO()
    buf.write(b"# written by reliefkit\n")
    _write_rows(buf, "v %.9g %.9g %.9g", mesh.vertices)
    if mesh.uvs is not None:
        _write_rows(buf, "vt %.9g %.9g", mesh.uvs)
    _write_rows(buf, "vn %.6f %.6f %.6f", normals)
    f = mesh.faces + 1
    if mesh.uvs is not None:
        t = mesh.uv_faces + 1
        rows = np.stack([f[:, 0], t[:, 0], f[:, 0], f[:, 1], t[:, 1], f[:, 1], f[:, 2], t[:, 2], f[:, 2]], axis=1)
        _write_rows(buf, "f %d/%d/%d %d/%d/%d %d/%d/%d", rows)
    else:
        rows = np.stack([f[:, 0], f[:, 0], f[:, 1], f[:, 1], f[:, 2], f[:, 2]], axis=1)
        _write_rows(buf, "f %d//%d %d//%d %d//%d", rows)
    return buf.getvalue()


def save_mesh(mesh: Mesh, path: str | os.PathLike) -> Path:
    """Write ``mesh`` atomically with fresh smooth normals.

    OBJ keeps positions welded (separate ``v``/``vt`` indices); PLY, GLB, OFF and
    STL split vertices at UV seams where the format has per-vertex UVs only.

    Returns
    -------
    Path
        The written file.
    """
    import trimesh

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"unsupported output format {suffix!r} for {path}: use one of {', '.join(MESH_SUFFIXES)}")
    with atomic_path(path) as tmp:
        if suffix == ".obj":
            tmp.write_bytes(_obj_bytes(mesh))
        else:
            v, f, uv, n = _split_for_export(mesh)
            visual = trimesh.visual.TextureVisuals(uv=uv) if uv is not None else None
            tm = trimesh.Trimesh(v, f, vertex_normals=n, visual=visual, process=False)
            data = tm.export(file_type=suffix.lstrip("."))
            tmp.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path
