"""A vectorised reader for the common case of PLY: triangles with fixed-size records.

trimesh's PLY loader spends seconds on a scan of a million triangles (per-element
Python bookkeeping and a float-rounding ``unique`` of every corner's UV). Most
scans and every file :func:`reliefkit.mesh.save_mesh` writes have records of one
fixed size: scalar vertex properties and faces that are all triangles. Such a
body is one structured numpy array per element (binary) or one token array
(ASCII), read in a single call.

:func:`read_ply` returns ``None`` for anything else -- polygons other than
triangles, list properties outside the face element, unknown types, a truncated
or malformed body -- and the caller falls back to trimesh, which reads (or
rejects, with its own message) everything PLY allows. Two faults it does report
itself, with :class:`~reliefkit.errors.InputError`, because trimesh would accept
them: a face index outside the vertex table (numpy would wrap a negative one to
another vertex) and an ASCII body with fewer records than its header declares.

What is read (the same as trimesh's loader):

- positions ``x, y, z``; faces ``vertex_indices`` or ``vertex_index``;
- normals ``nx, ny, nz`` per vertex;
- UVs per face corner (face property ``texcoord``, a list of 6: u0 v0 u1 v1 u2 v2),
  else per vertex, under the first present of ``texture_u/texture_v``, ``u/v``, ``s/t``.

Values are cast to the declared property type first (an ASCII ``float`` is
float32, as trimesh keeps it), then to float64.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["PlyTriangles", "read_ply", "check_face_indices"]

# PLY scalar type names (PLY 1.0 and the sized aliases in the wild) -> numpy kind
_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "int64": "i8",
    "uint64": "u8",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_INDEX_NAMES = ("vertex_indices", "vertex_index")
_UV_NAMES = (("texture_u", "texture_v"), ("u", "v"), ("s", "t"))
# fixed list lengths the fast path accepts in the face element: triangles and their corner UVs
_LIST_LENGTHS = {"vertex_indices": 3, "vertex_index": 3, "texcoord": 6}
_HEADER_LIMIT = 1 << 16  # bytes searched for end_header


@dataclass(frozen=True, kw_only=True)
class PlyTriangles:
    """The arrays of a triangle PLY, as stored (not welded).

    Attributes
    ----------
    vertices : ndarray of shape (n, 3), float64
        File positions, mesh units.
    faces : ndarray of shape (m, 3), int64
        Triangles indexing ``vertices``, file order and winding.
    uv : ndarray of shape (k, 2), float64, or None
        Texture coordinates, indexed per face corner by ``uv_index``.
    uv_index : ndarray of shape (m, 3), int64, or None
        ``faces`` for per-vertex UVs, ``arange(3 m)`` for per-corner ``texcoord``.
    normals : ndarray of shape (n, 3), float64, or None
        File normals per vertex.
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    uv_index: np.ndarray | None
    normals: np.ndarray | None


@dataclass(frozen=True)
class _Property:
    name: str
    dtype: str  # numpy kind without byte order, e.g. 'f4'
    count_dtype: str | None = None  # a list property's length type


@dataclass(frozen=True)
class _Element:
    name: str
    count: int
    properties: tuple[_Property, ...]


def read_ply(path: Path) -> PlyTriangles | None:
    """Read a triangle PLY whose records all have one size; ``None`` when it cannot.

    Parameters
    ----------
    path : Path
        A ``.ply`` file, ASCII or binary (either byte order).

    Returns
    -------
    PlyTriangles or None
        ``None`` for what this reader does not handle (see the module notes):
        the caller then uses the general loader, which also reports a corrupt file.

    Raises
    ------
    InputError
        A truncated ASCII body. (Face indices outside the vertex table are refused by
        ``load_mesh``, which checks them for every reader.)
    """
    data = path.read_bytes()
    parsed = _parse_header(data)
    if parsed is None:
        return None
    fmt, elements, body = parsed
    names = [e.name for e in elements]
    if "vertex" not in names or "face" not in names:
        return None
    if fmt == "ascii":
        arrays = _read_ascii(data[body:], elements, path)
    else:
        arrays = _read_binary(data, body, elements, "<" if fmt == "binary_little_endian" else ">")
    if arrays is None:
        return None
    return _triangles(arrays["vertex"], arrays["face"], path)


def _parse_header(data: bytes) -> tuple[str, list[_Element], int] | None:
    """(format, elements, offset of the body), or None for a header this reader does not take."""
    end = data.find(b"end_header", 0, _HEADER_LIMIT)
    newline = data.find(b"\n", end)
    if not data.startswith(b"ply") or end < 0 or newline < 0:
        return None
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        return None
    fmt = None
    elements: list[_Element] = []
    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append(_Element(words[1], int(words[2]), ()))
        elif words[0] == "property" and elements and len(words) == 3 and words[1] in _TYPES:
            prop = _Property(words[2], _TYPES[words[1]])
            elements[-1] = _Element(elements[-1].name, elements[-1].count, elements[-1].properties + (prop,))
        elif (
            words[0] == "property"
            and elements
            and len(words) == 5
            and words[1] == "list"
            and words[2] in _TYPES
            and words[3] in _TYPES
        ):
            prop = _Property(words[4], _TYPES[words[3]], _TYPES[words[2]])
            elements[-1] = _Element(elements[-1].name, elements[-1].count, elements[-1].properties + (prop,))
        else:
            return None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        return None
    return fmt, elements, newline + 1


def _fields(element: _Element) -> list[tuple[str, str, int]] | None:
    """(field name, numpy kind, width) of each record column, lists expanded to count + items.

    None when the element has a list whose length this reader cannot know in advance.
    """
    out = []
    for p in element.properties:
        if p.count_dtype is None:
            out.append((p.name, p.dtype, 1))
            continue
        length = _LIST_LENGTHS.get(p.name) if element.name == "face" else None
        if length is None:
            return None
        out.append((f"{p.name}#count", p.count_dtype, 1))
        out.append((p.name, p.dtype, length))
    return out


def _read_binary(data: bytes, offset: int, elements: list[_Element], order: str) -> dict | None:
    """Each element up to the face element as a structured array (a view of ``data``)."""
    arrays = {}
    for element in elements:
        fields = _fields(element)
        if fields is None:
            return None
        dtype = np.dtype([(name, order + kind, (width,) if width > 1 else ()) for name, kind, width in fields])
        size = dtype.itemsize * element.count
        if offset + size > len(data):
            return None  # truncated: let the general loader say so
        arrays[element.name] = np.frombuffer(data, dtype=dtype, count=element.count, offset=offset)
        offset += size
        if "vertex" in arrays and "face" in arrays:
            return arrays
    return None


def _read_ascii(body: bytes, elements: list[_Element], path: Path) -> dict | None:
    """All tokens in one parse; each element is a block of equal-width rows.

    Raises :class:`InputError` for a body with fewer lines than the header
    declares records (ASCII PLY writes one record per line): trimesh would read
    the records present and silently drop the rest.
    """
    layouts = [_fields(e) for e in elements]
    if any(layout is None for layout in layouts):
        return None
    widths = [sum(w for _, _, w in layout) for layout in layouts]
    try:
        with warnings.catch_warnings():
            # a token that is not a number: numpy >= 2.3 raises, older ones warn and stop (the count check)
            warnings.simplefilter("ignore", DeprecationWarning)
            tokens = np.fromstring(body.decode("ascii", errors="replace"), dtype=np.float64, sep=" ")
    except ValueError:
        return None
    if len(tokens) != sum(e.count * w for e, w in zip(elements, widths)):
        if len(tokens) < sum(e.count * w for e, w in zip(elements, widths)):
            _check_complete(body, elements, path)
        return None  # lists of other lengths (quads, say): the general loader's case
    arrays = {}
    start = 0
    for element, layout, width in zip(elements, layouts, widths):
        rows = tokens[start : start + element.count * width].reshape(element.count, width)
        start += element.count * width
        dtype = np.dtype([(name, kind, (w,) if w > 1 else ()) for name, kind, w in layout])
        block = np.empty(element.count, dtype=dtype)
        col = 0
        for name, kind, w in layout:
            values = rows[:, col : col + w] if w > 1 else rows[:, col]
            block[name] = values.astype(kind)
            col += w
        arrays[element.name] = block
    return arrays


def _plural(name: str) -> str:
    """English plural of a PLY element name for messages (vertex -> vertices, face -> faces)."""
    return {"vertex": "vertices"}.get(name, f"{name}s")


def check_face_indices(path: Path, faces: np.ndarray, n_vertices: int) -> None:
    """Raise :class:`InputError` naming the first face that refers to a vertex the file lacks.

    Parameters
    ----------
    path : Path
        The file, for the message.
    faces : ndarray of shape (m, 3), int
        Vertex indices as stored (0-based).
    n_vertices : int
        How many vertices the file has.
    """
    bad = (faces < 0) | (faces >= n_vertices)
    if bad.any():
        face = int(np.flatnonzero(bad.any(axis=1))[0])
        index = int(faces[face][bad[face]][0])
        raise InputError(
            f"{path}: face {face} refers to vertex {index}, but the file has {n_vertices} vertices "
            f"(indices 0..{n_vertices - 1}): fix or remove that face"
        )


def _check_complete(body: bytes, elements: list[_Element], path: Path) -> None:
    """Raise :class:`InputError` when the ASCII body has fewer records (lines) than the header declares.

    Fewer tokens alone do not prove truncation (faces with fewer corners have
    fewer); fewer non-empty lines than records do.
    """
    present = sum(1 for line in body.split(b"\n") if line.strip())
    for element in elements:
        if present < element.count:
            raise InputError(
                f"{path} has {present} of the {element.count:,} {_plural(element.name)} its header declares: "
                "is the file complete? (re-export or re-download it)"
            )
        present -= element.count


def _triangles(vertex: np.ndarray, face: np.ndarray, path: Path) -> PlyTriangles | None:
    """Pick the known properties out of the vertex and face records."""
    vnames = vertex.dtype.names
    fnames = face.dtype.names
    index = next((n for n in _INDEX_NAMES if n in fnames), None)
    if index is None or not {"x", "y", "z"} <= set(vnames) or len(face) == 0:
        return None
    # every list must have the length assumed when the record size was fixed
    for name in fnames:
        if name.endswith("#count") and (face[name] != _LIST_LENGTHS[name[:-6]]).any():
            return None
    vertices = np.stack([vertex[c].astype(np.float64) for c in "xyz"], axis=1)
    faces = face[index].astype(np.int64)  # indices are checked in _io._assemble, as for every reader
    normals = None
    if {"nx", "ny", "nz"} <= set(vnames):
        normals = np.stack([vertex[c].astype(np.float64) for c in ("nx", "ny", "nz")], axis=1)
    uv = uv_index = None
    if "texcoord" in fnames:  # per face corner wins over per vertex, as in trimesh
        uv = face["texcoord"].astype(np.float64).reshape(-1, 2)
        uv_index = np.arange(3 * len(faces), dtype=np.int64).reshape(-1, 3)
    else:
        pair = next(((u, v) for u, v in _UV_NAMES if u in vnames and v in vnames), None)
        if pair is not None:
            uv = np.stack([vertex[pair[0]].astype(np.float64), vertex[pair[1]].astype(np.float64)], axis=1)
            uv_index = faces
    return PlyTriangles(vertices=vertices, faces=faces, uv=uv, uv_index=uv_index, normals=normals)
