"""A strict reader of Wavefront OBJ meshes: positions, texture coordinates, normals, polygons.

What is read:

- ``v x y z`` (a fourth ``w`` or ``r g b`` colour columns are ignored), ``vt u v [w]``,
  ``vn x y z``;
- ``f`` with corners ``v``, ``v/t``, ``v//n`` or ``v/t/n``, indices from 1 or negative
  (relative: -1 is the last record read before the face); polygons are split as a
  fan (0, 1, 2), (0, 2, 3), ... in file order;
- comments, blank lines, backslash line continuations, CRLF line ends, and the
  statements that do not describe triangles (``o g s usemtl mtllib l p``, free-form
  curves and surfaces, ...), which are skipped.

It is strict where a reader that skips what it does not understand would load a
damaged file silently: a record with too few numbers or with text that is not a
number (a line cut in half, say), a face with fewer than 3 corners, an index 0, a
statement that is not OBJ, an index outside the file's ``v``, ``vt`` or ``vn``
records, and a face whose corners differ in carrying a ``vt`` or ``vn`` are each
refused with :class:`~reliefkit.errors.InputError` naming the line. A file whose
faces leave vertices unused (what a file cut at a line end looks like) is read
with a :class:`~reliefkit.mesh.MeshWarning`.

When only some faces carry texture coordinates (or normals) a mesh cannot keep
them: they are dropped, with a :class:`~reliefkit.mesh.MeshWarning`.

The bytes are scanned by one compiled pass (``_obj_kernels.py``); every number
equals what ``float()`` makes of its text.
"""

from __future__ import annotations

import mmap
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._checks import MeshWarning

__all__ = ["ObjTriangles", "read_obj"]

# statements skipped: grouping, materials, smoothing, lines and points, and free-form geometry
_IGNORED = (
    "o",
    "g",
    "s",
    "usemtl",
    "mtllib",
    "l",
    "p",
    "mg",
    "lod",
    "bevel",
    "c_interp",
    "d_interp",
    "usemap",
    "maplib",
    "shadow_obj",
    "trace_obj",
    "vp",
    "cstype",
    "deg",
    "bmat",
    "step",
    "curv",
    "curv2",
    "surf",
    "parm",
    "trim",
    "hole",
    "scrv",
    "sp",
    "end",
    "con",
    "ctech",
    "stech",
    "call",
    "csh",
)
_WHAT = {0: "vertex", 1: "texture coordinate", 2: "normal"}
_RECORD = {"v": "vertex", "vt": "texture coordinate", "vn": "normal", "f": "face"}
_NEEDS = {"v": "3 numbers (x y z)", "vt": "2 or 3 numbers (u v [w])", "vn": "3 numbers (x y z)"}
# faces using fewer than this share of the vertices warn that faces may be missing (a file cut at a line end);
# real files leave some unused (MeshLab's airplane sample: 23%)
UNUSED_WARN_FRACTION = 0.5


@dataclass(frozen=True, kw_only=True)
class ObjTriangles:
    """The triangles of an OBJ file over the records its faces use, in file order.

    Attributes
    ----------
    vertices : ndarray of shape (n, 3), float64
        The ``v`` records some face uses, mesh units.
    faces : ndarray of shape (m, 3), int64
        Triangles indexing ``vertices``, in file order (polygons fan-split in place).
    uv : ndarray of shape (k, 2), float64, or None
        The ``vt`` records some face uses.
    uv_index : ndarray of shape (m, 3), int64, or None
        Per face corner, an index into ``uv``.
    corner_normals : ndarray of shape (m, 3, 3), float32, or None
        Per face corner, its ``vn`` (float32, as :class:`~reliefkit.mesh.Mesh` keeps them).
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    uv_index: np.ndarray | None
    corner_normals: np.ndarray | None


def _scan(buf: np.ndarray) -> tuple[int, int, list[np.ndarray]]:
    """Run the compiled scanner, growing its output arrays until the file is read.

    Returns the status, the offending line's offset, and (v, vt, vn, corners, faces,
    others, slow, slow_text) as ``_obj_kernels.scan_obj`` fills them, trimmed.
    """
    from . import _obj_kernels as k

    n = len(buf)
    # guesses from the size (a big OBJ is ~30 bytes a vertex and ~20 a face corner); np.empty
    # pages cost nothing until written, and a guess too small costs one doubling
    arrays = [
        np.empty((n // 64 + 16, 3)),
        np.empty((n // 128 + 16, 2)),
        np.empty((n // 128 + 16, 3)),
        np.empty((3, n // 20 + 16), dtype=np.int64),
        np.empty((3, n // 60 + 16), dtype=np.int64),
        np.empty(1024, dtype=np.int64),
        np.empty((1024, 4), dtype=np.int64),
        np.empty(1 << 14, dtype=np.uint8),
    ]
    counts = np.zeros(len(arrays), dtype=np.int64)
    pos = 0
    while True:
        status, pos = k.scan_obj(buf, pos, *arrays, counts)
        if status < k.FULL:
            return status, pos, [a[:, :c] if i in (3, 4) else a[:c] for i, (a, c) in enumerate(zip(arrays, counts))]
        i = status - k.FULL
        old = arrays[i]
        if i in (3, 4):  # (3, capacity): one column per corner or face
            arrays[i] = np.empty((3, 2 * old.shape[1]), dtype=old.dtype)
            arrays[i][:, : counts[i]] = old[:, : counts[i]]
        else:
            arrays[i] = np.empty((2 * len(old),) + old.shape[1:], dtype=old.dtype)
            arrays[i][: counts[i]] = old[: counts[i]]


def _first_unknown(buf: np.ndarray, offsets: np.ndarray) -> int | None:
    """The offset of the first line in ``offsets`` whose statement is not one to skip, or None."""
    if len(offsets) == 0:
        return None
    width = max(len(k) for k in _IGNORED) + 1
    at = offsets[:, None] + np.arange(width)
    words = buf[np.minimum(at, len(buf) - 1)]
    end = (words <= 32) | (at >= len(buf))  # a statement ends at a blank, CR or newline
    words = np.where(np.arange(width) < end.argmax(axis=1)[:, None], words, 0)
    known = end.any(axis=1) & np.isin(words.view(f"S{width}").ravel(), np.array([k.encode() for k in _IGNORED]))
    return None if known.all() else int(offsets[np.argmin(known)])


def read_obj(path: Path) -> ObjTriangles:
    """Read the triangles of an OBJ file, refusing a damaged one.

    Parameters
    ----------
    path : Path
        A ``.obj`` file.

    Returns
    -------
    ObjTriangles
        Only the records faces use (as trimesh keeps them).

    Raises
    ------
    InputError
        A malformed record, an index out of range, a face mixing corners with and
        without ``vt`` or ``vn``, or no faces; each names the line (see the module notes).

    Warns
    -----
    MeshWarning
        When faces use fewer than half of the vertices (the file may be truncated), or
        texture coordinates or normals are on only some faces (they are dropped).
    """
    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size == 0:
            raise InputError(f"{path} contains no triangles (is it a point cloud or empty?)")
        # mapped rather than read: the scanner reads the page cache in place (a 170 MB file costs
        # ~0.15 s to copy into a bytes object)
        mapped = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    buf = None
    try:
        buf = np.frombuffer(mapped, dtype=np.uint8)
        if mapped.find(b"\n") < 0 and mapped.find(b"\r") >= 0:
            buf = np.frombuffer(mapped[:].replace(b"\r", b"\n"), dtype=np.uint8)  # classic Mac OS line ends
        return _read(path, buf)
    finally:
        del buf
        try:
            mapped.close()
        except BufferError:
            pass  # an error's traceback still holds a view: the map closes when that is collected


def _read(path: Path, buf: np.ndarray) -> ObjTriangles:
    from . import _obj_kernels as k

    status, offset, (v, vt, vn, corners, faces, others, slow, slow_text) = _scan(buf)
    # the first fault in the file: the scanner stops at its own, the others are found after it
    faults = [] if status == k.OK else [(offset, status)]
    unknown = _first_unknown(buf, others)
    not_number = _parse_slow((v, vt, vn), slow, slow_text)
    faults += [(unknown, k.UNKNOWN)] if unknown is not None else []
    faults += [(not_number, k.MALFORMED)] if not_number is not None else []
    if faults:
        raise _record_error(path, buf, *min(faults)[::-1])
    face_start = np.append(faces[0], corners.shape[1])
    face_offset, face_kind = faces[1], faces[2]
    if len(face_offset) == 0:
        raise InputError(f"{path} contains no triangles (is it a point cloud or empty?)")
    with_t = _attribute_faces(path, buf, face_kind, face_offset, k.HAS_T, "texture coordinates (vt)")
    with_n = _attribute_faces(path, buf, face_kind, face_offset, k.HAS_N, "normals (vn)")
    counts = (len(v), len(vt), len(vn))
    for column in (0, 1, 2) if with_t and with_n else (0, 1) if with_t else (0, 2) if with_n else (0,):
        _check_range(path, buf, corners[column], counts[column], column, face_start, face_offset)
    tri = _fan(face_start)
    used_v, tri_v = _compact(corners[0], len(v), tri)
    unused = len(v) - len(used_v)
    if unused > UNUSED_WARN_FRACTION * len(v):
        warnings.warn(
            f"{path}: {unused:,} of its {len(v):,} vertices are used by no face: the file may be truncated "
            "(faces missing at its end); re-export or re-download it if the mesh looks incomplete",
            MeshWarning,
            stacklevel=4,
        )
    uv = uv_index = corner_normals = None
    if with_t:
        used_t, uv_index = _compact(corners[1], len(vt), tri)
        uv = vt[used_t]
    if with_n:
        # Mesh keeps normals as float32: cast the table before the per-corner gather (half the bytes)
        corner_normals = _per_triangle(vn.astype(np.float32)[corners[2]], tri)
    return ObjTriangles(vertices=v[used_v], faces=tri_v, uv=uv, uv_index=uv_index, corner_normals=corner_normals)


def _fan(face_start: np.ndarray) -> np.ndarray | None:
    """Corner indices of the fan triangles (0, i, i + 1) of each polygon, shape (m, 3); None when all are triangles."""
    sizes = np.diff(face_start)
    if (sizes == 3).all():
        return None
    per_face = sizes - 2
    first = np.repeat(face_start[:-1], per_face)
    # i = 1 .. size - 2 within each polygon
    i = np.arange(len(first), dtype=np.int64) - np.repeat(np.cumsum(per_face) - per_face, per_face) + 1
    return np.stack([first, first + i, first + i + 1], axis=1)


def _per_triangle(per_corner: np.ndarray, tri: np.ndarray | None) -> np.ndarray:
    """Rows per face corner, grouped by triangle: shape (m, 3, ...)."""
    if tri is None:
        return per_corner.reshape(-1, 3, *per_corner.shape[1:])
    return per_corner[tri]


def _compact(index: np.ndarray, count: int, tri: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """The records ``index`` uses (in file order) and the triangles over them."""
    used = np.zeros(count, dtype=bool)
    used[index] = True
    rank = np.cumsum(used) - 1
    return np.flatnonzero(used), _per_triangle(rank[index], tri)


def _attribute_faces(
    path: Path, buf: np.ndarray, face_kind: np.ndarray, face_offset: np.ndarray, bit: int, what: str
) -> bool:
    """Whether every face carries the attribute; warn and say no when only some do."""
    has = (face_kind & bit) != 0
    if has.all():
        return True
    if has.any():
        first = int(np.flatnonzero(~has)[0])
        warnings.warn(
            f"{path}: {int(has.sum()):,} of its {len(has):,} faces have {what} and the rest do not "
            f"(first without: face {first + 1}, line {_line_number(buf, int(face_offset[first]))}): "
            f"the {what.split(' (')[0]} are dropped",
            MeshWarning,
            stacklevel=5,
        )
    return False


def _check_range(
    path: Path,
    buf: np.ndarray,
    index: np.ndarray,
    count: int,
    column: int,
    face_start: np.ndarray,
    face_offset: np.ndarray,
) -> None:
    """Refuse the first face corner indexing a ``v``/``vt``/``vn`` record the file does not have."""
    if len(index) == 0 or (index.min() >= 0 and index.max() < count):
        return
    corner = int(np.flatnonzero((index < 0) | (index >= count))[0])
    face = int(np.searchsorted(face_start, corner, side="right") - 1)
    start = int(face_offset[face])
    text = _line_text(buf, start)
    written = text.split()[1 + corner - int(face_start[face])].split("/")[column]
    what = _WHAT[column]
    plural = "vertices" if column == 0 else f"{what}s"
    where = f"face {face + 1} (line {_line_number(buf, start)})"
    if written.startswith("-"):
        before = int(index[corner]) - int(written)
        raise InputError(
            f"{path}: {where} uses {what} {written}, {-int(written)} back, but only {before} {plural} precede it: "
            "fix or remove that face (is the file damaged?)"
        )
    raise InputError(
        f"{path}: {where} uses {what} {written} but the file has {count}: fix or remove that face "
        "(is the file truncated or damaged?)"
    )


def _parse_slow(arrays: tuple[np.ndarray, ...], slow: np.ndarray, slow_text: np.ndarray) -> int | None:
    """Fill in the numbers the scanner left as text (many digits, large exponents, nan, inf).

    Returns the line offset of the first that is not a number (``1x``: letters the
    scanner could not judge), or None.
    """
    if len(slow) == 0:
        return None
    text = slow_text.tobytes()
    try:
        with warnings.catch_warnings():
            # a token that is not a number: numpy >= 2.3 raises, older ones warn and stop short
            warnings.simplefilter("ignore", DeprecationWarning)
            values = np.fromstring(text, dtype=np.float64, sep=" ")
    except ValueError:
        values = np.zeros(0)
    if len(values) != len(slow):  # one by one, to find the culprit
        parsed = []
        for token, (_, _, _, line) in zip(text.split(), slow):
            try:
                parsed.append(float(token))
            except ValueError:
                return int(line)
        values = np.array(parsed)
    for kind, array in enumerate(arrays):
        mine = slow[:, 0] == kind
        array[slow[mine, 1], slow[mine, 2]] = values[mine]
    return None


def _line_number(buf: np.ndarray, offset: int) -> int:
    return int(np.count_nonzero(buf[:offset] == 10)) + 1


def _line_text(buf: np.ndarray, offset: int) -> str:
    rest = buf[offset : offset + 4096]
    newline = np.flatnonzero(rest == 10)
    return rest[: newline[0] if len(newline) else len(rest)].tobytes().decode("ascii", errors="replace").strip()


def _record_error(path: Path, buf: np.ndarray, status: int, offset: int) -> InputError:
    """The one-line error for the record starting at byte ``offset``."""
    from . import _obj_kernels as k

    text = _line_text(buf, offset)
    shown = repr(text if len(text) <= 60 else text[:57] + "...")
    line = _line_number(buf, offset)
    words = text.split()
    keyword = words[0] if words else ""
    record = _RECORD.get(keyword, "record")
    where = f"{path}: line {line}: {record} {shown}"
    tail = buf[offset : offset + (1 << 16)]
    if offset + len(tail) == len(buf) and buf[-1] != 10 and not (tail == 10).any():
        return InputError(
            f"{where} is incomplete and the file ends there without a newline: the file is "
            "truncated (re-export or re-download it)"
        )
    damaged = "is the file truncated or damaged? (re-export or re-download it)"
    if status == k.UNKNOWN:
        return InputError(f"{path}: line {line}: {shown} is not an OBJ statement: {damaged}")
    if status == k.NO_CORNERS:
        return InputError(f"{where} has {len(words) - 1} corners, a face needs at least 3: {damaged}")
    if status == k.ZERO_INDEX:
        return InputError(f"{where} uses index 0, but OBJ indices start at 1 (negative ones count back): {damaged}")
    if status == k.MIXED:
        return InputError(
            f"{where} mixes corners with and without a texture coordinate or normal "
            f"(v, v/t, v//n, v/t/n): give every corner of a face the same form; {damaged}"
        )
    if keyword in _NEEDS:
        return InputError(f"{where} is malformed: a {record} needs {_NEEDS[keyword]}: {damaged}")
    return InputError(f"{where} is malformed (corners are v, v/t, v//n or v/t/n, indices integers): {damaged}")
