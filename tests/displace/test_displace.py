"""Displacement: the formula by hand and independently, seams, invariants."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from scipy.ndimage import map_coordinates

from reliefkit.displace import DisplaceSettings, corner_heights, displace, refine_uniform
from reliefkit.errors import InputError
from reliefkit.mesh import Mesh, is_watertight, vertex_normals
from reliefkit.textures import Texture


def unit_square() -> Mesh:
    """Two triangles covering [0,1]^2 in the z = 0 plane, UV = (x, y)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return Mesh(v, f, v[:, :2].copy(), f.copy())


def test_displace_zero_height_leaves_surface_unchanged(spot):
    flat = Texture(np.full((8, 8), 0.5, np.float32))
    r = displace(spot, height=flat, settings=DisplaceSettings(scheme="midpoint", level=2, scale=0.3))
    base = refine_uniform(spot, np.zeros((spot.n_vertices, 0)), scheme="midpoint", level=2).mesh
    np.testing.assert_array_equal(r.mesh.vertices, base.vertices)
    assert r.max_displacement == 0.0


def test_displace_constant_height_offsets_by_constant(spot):
    c, scale, mid = 0.8, 0.05, 0.5
    r = displace(
        spot,
        height=Texture(np.full((4, 4), c, np.float32)),
        settings=DisplaceSettings(scheme="loop", level=2, scale=scale, midlevel=mid),
    )
    moved = np.linalg.norm(r.mesh.vertices - r.base.vertices, axis=1)
    np.testing.assert_allclose(moved, scale * (c - mid), rtol=1e-6)


def test_displace_constant_height_plane_is_offset_plane():
    r = displace(
        unit_square(),
        height=Texture(np.full((4, 4), 0.9, np.float32)),
        settings=DisplaceSettings(scheme="midpoint", level=3, scale=0.5),
    )
    np.testing.assert_allclose(r.mesh.vertices[:, 2], 0.5 * 0.4, atol=1e-12)


def test_displace_height_matches_hand_computed_bilinear():
    # 2x2 image: rows top->bottom [[0, 1], [0.5, 0.25]]; texel centres at u = 0.25, 0.75 and
    # v = 0.75 (top row), 0.25 (bottom row). At uv (0.5, 0.5) bilinear = mean of all four.
    img = np.array([[0.0, 1.0], [0.5, 0.25]], np.float32)
    r = displace(
        unit_square(),
        height=Texture(img),
        settings=DisplaceSettings(scheme="midpoint", level=2, scale=1.0, midlevel=0.0, address_mode="clamp"),
    )
    v = r.mesh.vertices

    def at(x, y):
        i = np.flatnonzero((np.abs(v[:, 0] - x) < 1e-12) & (np.abs(v[:, 1] - y) < 1e-12))
        assert len(i) == 1
        return v[i[0], 2]

    assert at(0.5, 0.5) == pytest.approx((0 + 1 + 0.5 + 0.25) / 4)
    assert at(0.25, 0.75) == pytest.approx(0.0)  # top-left texel centre
    assert at(0.75, 0.75) == pytest.approx(1.0)  # top-right
    assert at(0.25, 0.25) == pytest.approx(0.5)  # bottom-left
    assert at(0.75, 0.25) == pytest.approx(0.25)  # bottom-right
    assert at(0.5, 0.75) == pytest.approx(0.5)  # between the top two
    assert at(0.0, 0.0) == pytest.approx(0.5)  # clamp: corner texel


def test_displace_wrap_addressing_at_border():
    img = np.array([[0.0, 1.0], [0.0, 1.0]], np.float32)
    r = displace(
        unit_square(),
        height=Texture(img),
        settings=DisplaceSettings(scheme="midpoint", level=1, scale=1.0, midlevel=0.0, address_mode="wrap"),
    )
    v = r.mesh.vertices
    edge = np.abs(v[:, 0]) < 1e-12  # u = 0 lies midway between the last and the first column
    np.testing.assert_allclose(v[edge, 2], 0.5)


def test_displace_seam_vertices_move_once(spot, brick):
    r = displace(spot, height=Texture(brick), settings=DisplaceSettings(scheme="midpoint", level=2, scale=0.05))
    assert r.watertight and is_watertight(r.mesh.faces)
    # every corner of a welded vertex sees the same position: corners share indices,
    # so check the stronger property that seam vertices took the mean of both sides
    m = r.base
    pairs = np.unique(np.stack([m.faces.ravel(), m.uv_faces.ravel()], 1), axis=0)
    seam = np.bincount(pairs[:, 0], minlength=m.n_vertices) > 1
    assert seam.sum() > 100
    h = corner_heights(m, Texture(brick), settings=DisplaceSettings())
    moved = np.einsum("ij,ij->i", r.mesh.vertices - m.vertices, r.directions)
    np.testing.assert_allclose(moved, 0.05 * (h - 0.5), atol=1e-12)


def test_displace_spot_brick_level4_matches_independent_formula(spot, brick):
    """The issue's acceptance check: 1,499,136 triangles, watertight, and each vertex where an
    independent computation (Open3D closest point on LOW -> barycentrics -> UV -> scipy bilinear
    with wrap -> libigl angle-weighted normals) puts it, mean error < 1e-4 of the diagonal."""
    import manifold3d

    scale = 0.03
    r = displace(spot, height=Texture(brick), settings=DisplaceSettings(scheme="midpoint", level=4, scale=scale))
    assert r.faces_out == 1_499_136
    assert r.watertight
    man = manifold3d.Manifold(manifold3d.Mesh(r.mesh.vertices.astype(np.float32), r.mesh.faces.astype(np.uint32)))
    assert man.status() == manifold3d.Error.NoError

    base = r.base.vertices
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(spot.vertices.astype(np.float32)), o3d.core.Tensor(spot.faces.astype(np.uint32))
    )
    q = scene.compute_closest_points(o3d.core.Tensor(base.astype(np.float32)))
    fid = q["primitive_ids"].numpy().astype(np.int64)
    bu, bv = q["primitive_uvs"].numpy().astype(np.float64).T
    w = np.stack([1 - bu - bv, bu, bv], axis=1)
    uv = np.einsum("ij,ijk->ik", w, spot.uvs[spot.uv_faces[fid]])
    h_img, w_img = brick.shape
    rows = (1 - uv[:, 1]) * h_img - 0.5
    cols = uv[:, 0] * w_img - 0.5
    h = map_coordinates(brick.astype(np.float64), [rows, cols], order=1, mode="grid-wrap")
    import igl

    n_low = igl.per_vertex_normals(spot.vertices, spot.faces, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE)
    n = np.einsum("ij,ijk->ik", w, n_low[spot.faces[fid]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    expected = base + scale * (h - 0.5)[:, None] * n
    err = np.linalg.norm(expected - r.mesh.vertices, axis=1)
    print(f"independent check: mean {err.mean():.3g}, p99 {np.quantile(err, 0.99):.3g}, diag {spot.diagonal():.3g}")
    assert err.mean() < 1e-4 * spot.diagonal()


def test_displace_subdivided_normals_option(spot, brick):
    r = displace(spot, height=Texture(brick), settings=DisplaceSettings(scheme="loop", level=1, normals="subdivided"))
    n = vertex_normals(r.base.vertices, r.base.faces)
    np.testing.assert_allclose(r.directions, n, atol=1e-12)


def test_displace_without_uvs_says_how_to_fix(spot, brick):
    with pytest.raises(InputError, match="unwrap|--solid"):
        displace(spot.without_uvs(), height=Texture(brick), settings=DisplaceSettings(level=1))


def test_displace_needs_exactly_one_source(spot, brick):
    with pytest.raises(InputError, match="exactly one"):
        displace(spot, settings=DisplaceSettings(level=1))


def test_displace_nan_vertices_raise(spot, brick):
    v = spot.vertices.copy()
    v[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        displace(spot.replace(vertices=v), height=Texture(brick), settings=DisplaceSettings(level=1))


def test_displace_zero_area_mesh_raises(brick):
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    m = Mesh(v, np.array([[0, 1, 2]]), np.zeros((3, 2)), np.array([[0, 1, 2]]))
    with pytest.raises(InputError, match="zero area"):
        displace(m, height=Texture(brick), settings=DisplaceSettings(level=1))


def test_displace_too_many_faces_refused(spot, brick):
    with pytest.raises(InputError, match="limit"):
        displace(spot, height=Texture(brick), settings=DisplaceSettings(level=9))


def test_displace_vector_object_space(spot):
    rgb = np.zeros((4, 4, 3), np.float32) + np.array([0.5, 0.5, 1.0], np.float32)
    # midlevel 0.5 given: a vector map's default is 0 (its values are offsets, as Blender's)
    r = displace(
        spot,
        vector=Texture(rgb),
        settings=DisplaceSettings(scheme="midpoint", level=1, scale=0.2, midlevel=0.5, vector_space="object"),
    )
    np.testing.assert_allclose(
        r.mesh.vertices - r.base.vertices, np.tile([0, 0, 0.1], (r.mesh.n_vertices, 1)), atol=1e-6
    )


@pytest.mark.parametrize(
    "bad",
    [
        dict(scheme="catmull"),
        dict(normals="face"),
        dict(level=2, max_edge=0.1),
        dict(scale=float("nan")),
        dict(level=-1),
    ],
)
def test_displace_settings_reject_bad_values(bad):
    with pytest.raises(InputError):
        DisplaceSettings(**bad)


def test_displace_vector_tangent_space_pure_normal_equals_scalar(spot):
    # (0.5, 0.5, 1) in tangent space is +N: the same as a scalar height of 1
    rgb = np.zeros((4, 4, 3), np.float32) + np.array([0.5, 0.5, 1.0], np.float32)
    vec = displace(
        spot, vector=Texture(rgb), settings=DisplaceSettings(scheme="midpoint", level=1, scale=0.2, midlevel=0.5)
    )
    sca = displace(
        spot,
        height=Texture(np.ones((4, 4), np.float32)),
        settings=DisplaceSettings(scheme="midpoint", level=1, scale=0.2),
    )
    np.testing.assert_allclose(vec.mesh.vertices, sca.mesh.vertices, atol=1e-9)
    assert vec.watertight


def test_displace_vector_tangent_space_follows_mikktspace_tangent(spot):
    from reliefkit.mesh import tangents

    # (1, 0.5, 0.5): move along +T only; at level 0 each vertex moves along its (mean) corner tangent
    rgb = np.zeros((4, 4, 3), np.float32) + np.array([1.0, 0.5, 0.5], np.float32)
    r = displace(
        spot, vector=Texture(rgb), settings=DisplaceSettings(scheme="midpoint", level=0, scale=0.2, midlevel=0.5)
    )
    moved = r.mesh.vertices - spot.vertices
    t = tangents(spot)[:, :, :3].reshape(-1, 3)
    tv = np.zeros((spot.n_vertices, 3))
    np.add.at(tv, spot.faces.ravel(), t)
    tv /= np.linalg.norm(tv, axis=1, keepdims=True)
    cos = np.einsum("ij,ij->i", moved / np.linalg.norm(moved, axis=1, keepdims=True), tv)
    assert np.median(cos) > 0.99


def test_displace_solid_texture_needs_no_uvs(spot):
    r = displace(
        spot.without_uvs(), solid="marble", settings=DisplaceSettings(scheme="loop", level=2, scale=0.02, frequency=3.0)
    )
    assert r.watertight and r.max_displacement > 0
    assert r.max_displacement <= 0.02 * 0.5 + 1e-12


def test_displace_solid_adaptive_auto(spot, mesh_edge_lengths):
    r = displace(spot, solid="fbm", settings=DisplaceSettings(scheme="midpoint", max_edge="auto", scale=0.01))
    assert mesh_edge_lengths(r.base, "length").max() <= 0.0025 * spot.diagonal()


def test_relief_normals_zero_height_are_low_smooth_normals(spot):
    r = displace(
        spot, height=Texture(np.full((4, 4), 0.5, np.float32)), settings=DisplaceSettings(scheme="midpoint", level=2)
    )
    np.testing.assert_allclose(r.relief_normals(), r.directions, atol=1e-9)


def test_relief_normals_keep_the_relief_tilt(spot, brick):
    r = displace(spot, height=Texture(brick), settings=DisplaceSettings(scheme="midpoint", level=2, scale=0.05))
    own = vertex_normals(r.mesh.vertices, r.mesh.faces)
    base = vertex_normals(r.base.vertices, r.base.faces)
    tilt_own = np.einsum("ij,ij->i", own, base)
    tilt_new = np.einsum("ij,ij->i", r.relief_normals(), r.directions)
    np.testing.assert_allclose(tilt_new, tilt_own, atol=1e-9)


def test_transport_normals_rotates_a_onto_b(rng):
    from reliefkit.displace import transport_normals

    a = rng.normal(size=(50, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = rng.normal(size=(50, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(transport_normals(a, a, b), b, atol=1e-12)


def test_displace_warns_about_inconsistently_oriented_faces(spot, brick):
    from reliefkit.mesh import MeshWarning

    faces = spot.faces.copy()
    faces[10] = faces[10, ::-1]
    uv_faces = spot.uv_faces.copy()
    uv_faces[10] = uv_faces[10, ::-1]
    flipped = spot.replace(faces=faces, uv_faces=uv_faces)
    with pytest.warns(MeshWarning, match=r"3 edges whose two faces are wound the same way.*Re-Orient all faces"):
        displace(flipped, height=Texture(brick), settings=DisplaceSettings(level=0))


def test_displace_refuses_a_level_above_the_face_limit_before_any_work(spot, brick):
    calls = []
    with pytest.raises(InputError, match=r"level 8 would make 383,778,816 faces \(5,856 x 4\^8\), above the limit"):
        displace(spot, height=Texture(brick), settings=DisplaceSettings(level=8), progress=lambda *a: calls.append(a))
    assert calls == []  # refused before the first stage reported (normals, tangent frames, splits)


def test_displace_files_refuses_a_level_before_reading_the_maps(spot_path, tmp_path, monkeypatch):
    import reliefkit.displace._files as files
    from reliefkit.displace import displace_files

    def no_read(path):
        raise AssertionError(f"{path} was read before the level was checked")

    monkeypatch.setattr(files, "load_texture", no_read)
    with pytest.raises(InputError, match="level 9 would make 1,535,115,264 faces"):
        displace_files(spot_path, tmp_path / "x.ply", height=tmp_path / "brick.png", settings=DisplaceSettings(level=9))
    assert list(tmp_path.iterdir()) == []


def test_displace_solid_warns_when_its_frequency_aliases_on_a_large_mesh(spot):
    from reliefkit.mesh import MeshWarning

    big = spot.replace(vertices=spot.vertices * 300.0)  # ~650 units across, as a scan in millimetres
    with pytest.warns(MeshWarning, match=r"aliasing\); use --frequency [0-9.e-]+ or less"):
        displace(big.without_uvs(), solid="marble", settings=DisplaceSettings(level=1, scheme="midpoint"))
    # the default frequency on spot itself (2.6 units across) reads as a pattern: no warning
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        displace(spot.without_uvs(), solid="marble", settings=DisplaceSettings(level=1, scheme="midpoint"))


def test_displace_scale_as_a_share_of_the_diagonal_and_negative(spot):
    brick = Texture(np.full((8, 8, 1), 1.0, np.float32))  # h = 1 everywhere: every vertex moves by scale / 2
    by_share = displace(spot, height=brick, settings=DisplaceSettings(scale="2%", scheme="midpoint", level=0))
    assert by_share.settings.scale == pytest.approx(0.02 * spot.diagonal())
    assert by_share.max_displacement == pytest.approx(0.5 * 0.02 * spot.diagonal(), rel=1e-6)
    inverted = displace(spot, height=brick, settings=DisplaceSettings(scale="-2%", scheme="midpoint", level=0))
    np.testing.assert_allclose(inverted.offsets, -by_share.offsets, atol=1e-12)
