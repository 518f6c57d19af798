"""The compiled OBJ formatter writes, byte for byte, what Python's ``%`` writes."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.mesh._obj_write import obj_text


def _python_text(header, vertices, uvs, normals, faces, uv_faces) -> bytes:
    lines = [header.decode()]
    lines += ["v %.9g %.9g %.9g\n" % tuple(row) for row in vertices.tolist()]
    if uvs is not None:
        lines += ["vt %.9g %.9g\n" % tuple(row) for row in uvs.tolist()]
    lines += ["vn %.6f %.6f %.6f\n" % tuple(row) for row in normals.tolist()]
    for i, f in enumerate((faces + 1).tolist()):
        if uvs is None:
            lines.append("f %d//%d %d//%d %d//%d\n" % (f[0], f[0], f[1], f[1], f[2], f[2]))
        else:
            t = (uv_faces[i] + 1).tolist()
            lines.append("f %d/%d/%d %d/%d/%d %d/%d/%d\n" % (f[0], t[0], f[0], f[1], t[1], f[1], f[2], t[2], f[2]))
    return "".join(lines).encode()


def _awkward_doubles(rng: np.random.Generator, n: int) -> np.ndarray:
    """Doubles from every decade, their neighbours, exact halves of the last digit, and the specials."""
    decades = rng.uniform(-1, 1, n) * 10.0 ** rng.integers(-320, 309, n)
    near_ints = np.round(rng.uniform(-1e9, 1e9, n)) + rng.choice([0.0, 0.5, -0.5, 1e-7, 0.4999999], n)
    # x.xxxxxxxx5 * 10**k: the 10th significant digit is a 5, where %.9g must round on the exact binary value
    ties = (np.round(rng.uniform(1e9, 1e10, n)) + 0.5) * 10.0 ** rng.integers(-20, 12, n).astype(float) / 1e9
    f6_ties = (np.round(rng.uniform(-1e9, 1e9, n)) + 0.5) / 1e6  # the 7th decimal a 5 (%.6f)
    specials = np.array(
        [
            0.0,
            -0.0,
            np.nan,
            np.inf,
            -np.inf,
            5e-324,
            -5e-324,
            2.2250738585072014e-308,
            1.7976931348623157e308,
            1e-5,
            9.9999999995e-5,
            1e-4,
            999999999.5,
            999999999.4,
            99999999.95,
            1e9,
            1e16,
            2.0**53,
            0.1,
            0.5,
            1.5,
            2.5,
            999.9999995,
            1e3,
            -1e3,
        ]
    )
    units = rng.normal(size=n)
    near_ulp = np.nextafter(ties, np.inf)
    return np.concatenate([decades, near_ints, ties, f6_ties, specials, units, near_ulp, decades * 1e-300])


def test_floats_match_python_percent_formatting():
    rng = np.random.default_rng(20261218)
    values = _awkward_doubles(rng, 40_000)
    values = values[: len(values) // 6 * 6]
    vertices = values.reshape(-1, 3)
    normals = np.roll(values, 1).reshape(-1, 3)
    uvs = values.reshape(-1, 2)
    faces = rng.integers(0, len(vertices), (500, 3))
    uv_faces = rng.integers(0, len(uvs), (500, 3))
    got = bytes(obj_text(b"# test\n", vertices, uvs, normals, faces, uv_faces))
    want = _python_text(b"# test\n", vertices, uvs, normals, faces, uv_faces)
    if got != want:
        for a, b in zip(got.split(b"\n"), want.split(b"\n")):
            assert a == b
    assert got == want


@pytest.mark.parametrize("with_uv", [True, False])
def test_indices_of_every_width(with_uv):
    # 1, 9, 10, 99, 100, 999, 1000, ... : the digit count of each, from 1 to 19 digits
    edges = np.array([v for k in range(19) for v in (10**k - 1, 10**k, 10**k + 1) if v >= 0] + [2**63 - 2])
    faces = edges[: len(edges) // 3 * 3].reshape(-1, 3)
    vertices = np.zeros((1, 3))
    uvs = np.zeros((1, 2)) if with_uv else None
    uv_faces = faces[::-1].copy() if with_uv else None
    got = bytes(obj_text(b"", vertices, uvs, vertices, faces, uv_faces))
    assert got == _python_text(b"", vertices, uvs, vertices, faces, uv_faces)


def test_empty_mesh_is_the_header():
    empty = np.zeros((0, 3))
    none = np.zeros((0, 3), dtype=np.int64)
    assert bytes(obj_text(b"# h\n", empty, None, empty, none, None)) == b"# h\n"


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="shape"):
        obj_text(b"", np.zeros((2, 2)), None, np.zeros((2, 2)), np.zeros((1, 3), dtype=np.int64), None)
