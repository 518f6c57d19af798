"""MikkTSpace tangents, bitangents and the tangent-space normal transform.

Reference values: Blender 3.4.1's ``mesh.calc_tangents()`` on the same meshes,
stored by tests/data/blender/make_tangent_fixtures.py (see its README.md).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.mesh import (
    Mesh,
    bitangents,
    tangent_to_world,
    tangents,
    vertex_normals,
    world_to_tangent,
)

BLENDER = Path(__file__).resolve().parents[1] / "data" / "blender"
FIXTURES = ("spot", "spot_mirrored", "spot_degenerate", "bunny10k")

# Tolerance: Blender and we both run MikkTSpace in float32 on the same float32
# inputs, so the only difference left is rounding (the measured maximum is
# 0.004 degrees; see README.md). 0.1 degree is 25x that and still far below
# anything visible in an 8-bit normal map (one step is ~0.45 degree).
ANGLE_TOL_DEG = 0.1
SHARE_WITHIN = 0.999


def _fixture_module():
    spec = importlib.util.spec_from_file_location("make_tangent_fixtures", BLENDER / "make_tangent_fixtures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reference():
    """name -> (Mesh exactly as given to Blender, fixture arrays)."""
    meshes = {name: mesh for name, mesh, _ in _fixture_module().reference_meshes()}
    return {name: (meshes[name], dict(np.load(BLENDER / f"blender_tangents_{name}.npz"))) for name in FIXTURES}


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, np.einsum("...i,...i->...", a, b)))


def _grid(n: int = 4, *, mirror_u: bool = False) -> Mesh:
    """A flat n x n grid in z = 0 with u = x, v = y (u = -x when mirrored)."""
    xs, ys = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    vertices = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    i = np.arange(n)
    a = (i[None, :] + (n + 1) * i[:, None]).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)])
    uvs = vertices[:, :2] * ([-1, 1] if mirror_u else [1, 1])
    return Mesh(vertices, faces, uvs, faces)


@pytest.mark.parametrize("name", FIXTURES)
def test_tangents_blender_normals_match_blender(reference, name):
    mesh, fx = reference[name]
    assert np.array_equal(fx["faces"], mesh.faces), "fixture corners no longer match the mesh"
    frames = tangents(mesh, normals=fx["normal"])
    angles = _angles_deg(frames[..., :3], fx["tangent"])
    print(f"{name}: median {np.median(angles):.2e} deg, max {angles.max():.2e} deg")
    assert np.mean(angles < ANGLE_TOL_DEG) >= SHARE_WITHIN
    assert np.array_equal(frames[..., 3], fx["sign"].astype(np.float32))


@pytest.mark.parametrize("name", ["spot", "spot_mirrored", "bunny10k"])
def test_tangents_default_normals_match_blender(reference, name):
    # our welded angle-weighted normals agree with Blender's to ~1e-3 degree on
    # these meshes, so the default call must give Blender's tangents as well
    mesh, fx = reference[name]
    frames = tangents(mesh)
    angles = _angles_deg(frames[..., :3], fx["tangent"])
    print(f"{name}: median {np.median(angles):.2e} deg, max {angles.max():.2e} deg")
    assert np.mean(angles < ANGLE_TOL_DEG) >= SHARE_WITHIN
    assert np.mean(frames[..., 3] == fx["sign"]) >= SHARE_WITHIN


def test_tangents_fixture_is_spot(reference, spot):
    # the fixture was made from tests/data/spot.obj as load_mesh reads it
    mesh, _ = reference["spot"]
    assert np.array_equal(mesh.faces, spot.faces)
    assert np.array_equal(mesh.corner_uvs(), spot.corner_uvs())


def test_tangents_unit_and_orthogonal_to_normal(spot):
    frames = tangents(spot)
    assert frames.shape == (spot.n_faces, 3, 4) and frames.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(frames[..., :3], axis=-1), 1, atol=1e-5)
    normals = vertex_normals(spot.vertices, spot.faces)[spot.faces]
    assert np.abs(np.einsum("...i,...i->...", frames[..., :3], normals)).max() < 1e-4
    assert set(np.unique(frames[..., 3])) <= {-1.0, 1.0}


def test_tangents_sign_follows_uv_orientation(reference):
    # MikkTSpace's sign is the orientation of the face in UV (its bOrient flag):
    # clockwise (mirrored) faces get -1
    mesh, _ = reference["spot_mirrored"]
    cu = mesh.corner_uvs()
    e1, e2 = cu[:, 1] - cu[:, 0], cu[:, 2] - cu[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    frames = tangents(mesh)
    clear = np.abs(area) > 1e-8
    assert (area < 0).sum() > 1000  # the fixture really mirrors a large part
    assert np.array_equal(frames[clear, :, 3], np.repeat(np.where(area[clear] < 0, -1.0, 1.0)[:, None], 3, 1))


@pytest.mark.parametrize("mirror", [False, True])
def test_tangents_flat_grid_along_u(mirror):
    mesh = _grid(mirror_u=mirror)
    frames = tangents(mesh)
    expected_t = [-1.0, 0, 0] if mirror else [1.0, 0, 0]
    np.testing.assert_allclose(frames[..., :3].reshape(-1, 3), np.tile(expected_t, (frames[..., 0].size, 1)), atol=1e-6)
    np.testing.assert_array_equal(frames[..., 3], -1.0 if mirror else 1.0)
    # the bitangent follows +v (= +y) in both cases
    b = bitangents(np.array([0.0, 0, 1]), frames)
    np.testing.assert_allclose(b.reshape(-1, 3), np.tile([0.0, 1, 0], (b[..., 0].size, 1)), atol=1e-6)


def test_tangents_isolated_zero_uv_area_falls_back():
    # mikktspace.c's default frame where a group has no usable UV derivative
    mesh = Mesh(np.eye(3), [[0, 1, 2]], np.full((1, 2), 0.3), [[0, 0, 0]])
    np.testing.assert_array_equal(tangents(mesh), np.tile([1.0, 0, 0, -1], (1, 3, 1)))


def test_tangents_rotate_with_the_mesh(spot, rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation = q * np.sign(np.linalg.det(q))  # proper rotation
    rotated = spot.replace(vertices=spot.vertices @ rotation.T)
    a, b = tangents(spot), tangents(rotated)
    angles = _angles_deg(a[..., :3] @ rotation.T, b[..., :3])
    assert np.mean(angles < ANGLE_TOL_DEG) >= SHARE_WITHIN
    assert np.mean(a[..., 3] == b[..., 3]) >= SHARE_WITHIN


def test_tangents_per_vertex_normals_equal_per_corner(spot):
    vn = vertex_normals(spot.vertices, spot.faces)
    np.testing.assert_array_equal(tangents(spot, vn), tangents(spot, vn[spot.faces]))
    np.testing.assert_array_equal(tangents(spot), tangents(spot, vn))


def test_tangents_no_uvs_raises(spot):
    with pytest.raises(InputError, match="relief unwrap"):
        tangents(spot.without_uvs())


@pytest.mark.parametrize("shape", [(5, 3), (10, 3, 2)])
def test_tangents_bad_normals_shape_raises(spot, shape):
    with pytest.raises(InputError, match="normals must be per vertex"):
        tangents(spot, np.ones(shape))


def test_tangents_nan_normals_raise(spot):
    normals = vertex_normals(spot.vertices, spot.faces)
    normals[3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        tangents(spot, normals)


def test_bitangents_perpendicular_to_tangent_and_normal(spot):
    frames = tangents(spot)
    normals = vertex_normals(spot.vertices, spot.faces)[spot.faces].astype(np.float32)
    b = bitangents(normals, frames)
    assert b.dtype == np.float32
    assert np.abs(np.einsum("...i,...i->...", b, frames[..., :3])).max() < 1e-5
    assert np.abs(np.einsum("...i,...i->...", b, normals)).max() < 1e-5
    # handedness: det(T, B, N) has the sign of the stored sign
    det = np.einsum("...i,...i->...", frames[..., :3], np.cross(b, normals))
    assert np.array_equal(np.sign(det), frames[..., 3])


def _random_frames(rng, n=1000, dtype=np.float64):
    """Unnormalised, non-orthogonal frames like interpolated MikkTSpace ones."""
    t = rng.normal(size=(n, 3))
    nrm = rng.normal(size=(n, 3))
    b = np.cross(nrm, t) + 0.3 * rng.normal(size=(n, 3))
    return t.astype(dtype), b.astype(dtype), nrm.astype(dtype)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_world_to_tangent_inverts_tangent_to_world(rng, dtype):
    t, b, n = _random_frames(rng, dtype=dtype)
    world = rng.normal(size=(len(t), 3))
    world /= np.linalg.norm(world, axis=1, keepdims=True)
    world = world.astype(dtype)
    encoded = world_to_tangent(world, t, b, n)
    assert encoded.dtype == dtype
    np.testing.assert_allclose(np.linalg.norm(encoded, axis=1), 1, atol=1e-5)
    decoded = tangent_to_world(encoded, t, b, n)
    tol = 1e-3 if dtype == np.float32 else 1e-9
    # well-conditioned frames only: the inverse of a nearly flat frame amplifies rounding
    det = np.abs(np.einsum("ij,ij->i", t, np.cross(b, n))) / np.prod(
        [np.linalg.norm(x, axis=1) for x in (t, b, n)], axis=0
    )
    good = det > 0.05
    assert good.mean() > 0.5
    np.testing.assert_allclose(decoded[good], world[good], atol=tol)
    # and the other way round: a unit tangent-space normal survives decode + encode
    again = world_to_tangent(tangent_to_world(encoded, t, b, n), t, b, n)
    np.testing.assert_allclose(again[good], encoded[good], atol=tol)


def test_tangent_to_world_flat_normal_is_normal(rng):
    t, b, n = _random_frames(rng)
    out = tangent_to_world(np.array([0.0, 0, 1]), t, b, n)
    np.testing.assert_allclose(out, n / np.linalg.norm(n, axis=1, keepdims=True), atol=1e-12)


def test_world_to_tangent_singular_frame_gives_flat():
    t = np.zeros((2, 3))
    b = np.array([[0.0, 1, 0], [0, 1, 0]])
    n = np.array([[0.0, 0, 1], [0, 0, 1]])
    np.testing.assert_array_equal(world_to_tangent(np.array([0.6, 0, 0.8]), t, b, n), [[0, 0, 1], [0, 0, 1]])


def test_world_to_tangent_bad_shape_raises():
    with pytest.raises(InputError, match=r"\(\.\.\., 3\)"):
        world_to_tangent(np.zeros((4, 2)), np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)))
