"""The compiled loops of uniform subdivision and displacement against the numpy they replaced.

Integer results (faces, UV faces, the numbering) must be identical. The float
steps are numpy's, in numpy's order, so on x86-64 the floats are the same bits
too; the tests allow a few ulps, which a compiler that contracts ``a * b + c``
into one rounding (an FMA) may change.
"""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.displace import DisplaceSettings, corner_heights, displace, refine_uniform
from reliefkit.displace import _displace, _threads
from reliefkit.mesh import Mesh, is_watertight, vertex_normals
from reliefkit.textures import as_texture, sample


def _close(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


def _open_strip() -> Mesh:
    # an open, UV-mapped strip of four triangles with a seam in its UVs (boundary rules, two UVs per vertex)
    v = np.array([[0, 0, 0], [1, 0, 0.2], [2, 0, 0], [0, 1, 0.1], [1, 1, 0], [2, 1, 0.3]], float)
    f = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]])
    uv = np.array([[0, 0], [0.5, 0], [0, 1], [0.5, 1], [0.6, 0], [1, 0], [0.6, 1], [1, 1]], float)
    uf = np.array([[0, 1, 3], [0, 3, 2], [4, 5, 7], [4, 7, 6]])
    return Mesh(v, f, uv, uf)


@pytest.mark.parametrize("scheme", ["midpoint", "loop"])
@pytest.mark.parametrize("level", [1, 2, 3])
@pytest.mark.parametrize("which", ["spot", "strip"])
def test_refine_uniform_matches_the_numpy_reference(spot, numpy_refine, scheme, level, which):
    mesh = spot if which == "spot" else _open_strip()
    rng = np.random.default_rng(level)
    domain = rng.standard_normal((mesh.n_vertices, 4))
    uv_domain = rng.standard_normal((len(mesh.uvs), 2))
    r = refine_uniform(mesh, domain, scheme=scheme, level=level, uv_domain=uv_domain)
    v, f, uv, uf, dom = numpy_refine(
        mesh.vertices, mesh.faces, np.hstack([mesh.uvs, uv_domain]), mesh.uv_faces, domain, scheme, level
    )
    np.testing.assert_array_equal(r.mesh.faces, f)
    np.testing.assert_array_equal(r.mesh.uv_faces, uf)
    _close(r.mesh.vertices, v)
    _close(r.mesh.uvs, uv[:, :2])
    _close(r.uv_domain, uv[:, 2:])
    _close(r.domain, dom)


def test_refine_uniform_without_uvs_or_domain(numpy_refine):
    mesh = _open_strip().without_uvs()
    r = refine_uniform(mesh, np.zeros((mesh.n_vertices, 0)), scheme="loop", level=2)
    v, f, *_ = numpy_refine(mesh.vertices, mesh.faces, None, None, np.zeros((mesh.n_vertices, 0)), "loop", 2)
    np.testing.assert_array_equal(r.mesh.faces, f)
    _close(r.mesh.vertices, v)
    assert r.mesh.uvs is None and r.domain.shape == (len(v), 0)


def _general_heights(mesh: Mesh, height, settings: DisplaceSettings) -> np.ndarray:
    # corner_heights' general path: pairs by split_at_seams, textures.sample, the mean by np.bincount
    vertex, uv, _ = mesh.split_at_seams()
    h = sample(height, mesh.uvs[uv], filter=settings.filter, address_mode=settings.address_mode)[:, 0]
    count = np.maximum(np.bincount(vertex, minlength=mesh.n_vertices), 1)
    return np.bincount(vertex, weights=h.astype(np.float64), minlength=mesh.n_vertices) / count


@pytest.mark.parametrize("mode", ["wrap", "clamp", "mirror"])
def test_corner_heights_kernel_is_textures_sample(spot, brick, mode):
    # UVs well outside [0, 1] and on texel centres and edges, where addressing and rounding matter
    r = refine_uniform(spot, np.zeros((spot.n_vertices, 0)), scheme="midpoint", level=2).mesh
    rng = np.random.default_rng(3)
    uvs = r.uvs * 3.0 - 1.0
    uvs[::7] = np.round(uvs[::7] * 512) / 512
    mesh = r.replace(uvs=uvs)
    settings = DisplaceSettings(address_mode=mode)
    height = as_texture(brick + rng.random(brick.shape).astype(np.float32) * 1e-3)
    ours = corner_heights(mesh, height, settings=settings)
    np.testing.assert_allclose(ours, _general_heights(mesh, height, settings), rtol=0, atol=1e-6)
    # seam vertices take the mean of their UVs' heights: more distinct UVs than positions here
    assert len(mesh.uvs) > mesh.n_vertices


def test_corner_heights_when_a_uv_index_is_shared_by_two_positions(brick):
    # a file may reuse one UV index at two positions: the kernel declines and the pairs are sorted out
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    uv = np.array([[0.1, 0.1], [0.9, 0.2], [0.3, 0.8]])
    uf = np.array([[0, 1, 2], [1, 0, 2]])  # UV 0 at vertices 0 and 3
    mesh = Mesh(v, f, uv, uf)
    settings = DisplaceSettings()
    height = as_texture(brick)
    np.testing.assert_allclose(
        corner_heights(mesh, height, settings=settings), _general_heights(mesh, height, settings), atol=1e-6
    )


def test_corner_heights_nonfinite_uv_is_refused(spot, brick):
    from reliefkit.errors import InputError

    uvs = spot.uvs.copy()
    uvs[5] = np.nan
    with pytest.raises(InputError, match="uv contains NaN"):
        corner_heights(spot.replace(uvs=uvs), as_texture(brick), settings=DisplaceSettings())


def test_displace_keeps_the_normals_of_its_result(spot, brick):
    r = displace(spot, height=as_texture(brick), settings=DisplaceSettings(level=2, scale=0.02))
    assert "normals" in r.mesh.__dict__  # computed by displace, not on first use
    np.testing.assert_array_equal(r.mesh.normals, vertex_normals(r.mesh.vertices, r.mesh.faces))
    assert not r.mesh.normals.flags.writeable
    assert {"subdivide", "displace", "normals"} <= set(r.timings)


@pytest.mark.parametrize("scheme", ["midpoint", "loop"])
def test_normals_on_two_cores_are_the_one_pass_bits(spot, monkeypatch, scheme):
    # the halves' sums are joined so that every vertex's sum is the single pass's: exactly equal
    monkeypatch.setattr(_threads, "PARALLEL_FACES", 0)
    r = refine_uniform(spot, np.zeros((spot.n_vertices, 0)), scheme=scheme, level=2).mesh
    v = r.vertices + 0.01 * np.sin(40 * r.vertices)
    np.testing.assert_array_equal(_displace._smooth_normals(v, r.faces), vertex_normals(v, r.faces))
    # a face order that scatters each vertex's faces over both halves
    f = r.faces[np.random.default_rng(0).permutation(r.n_faces)]
    np.testing.assert_array_equal(_displace._smooth_normals(v, f), vertex_normals(v, f))


def _meshes_for_watertightness():
    closed = Mesh(
        np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float),
        np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]),
    )
    flipped = Mesh(closed.vertices, np.vstack([closed.faces[:3], closed.faces[3:, ::-1]]))  # one face wound back
    pillow = Mesh(closed.vertices[:3], np.array([[0, 1, 2], [0, 2, 1]]))  # closed, but its split is not
    strip = _open_strip().without_uvs()
    return {"closed": closed, "flipped": flipped, "pillow": pillow, "strip": strip}


@pytest.mark.parametrize("name", ["closed", "flipped", "pillow", "strip"])
@pytest.mark.parametrize("level", [1, 2])
def test_uniform_watertight_decided_on_low_is_that_of_the_refined_faces(spot, name, level):
    low = _meshes_for_watertightness()[name]
    refined = refine_uniform(low, np.zeros((low.n_vertices, 0)), scheme="midpoint", level=level).mesh
    assert _displace._uniform_watertight(low, refined) == is_watertight(refined.faces)
    if name == "pillow":
        assert is_watertight(low.faces) and not is_watertight(refined.faces)


def test_uniform_watertight_of_spot(spot):
    refined = refine_uniform(spot, np.zeros((spot.n_vertices, 0)), scheme="loop", level=2).mesh
    assert _displace._uniform_watertight(spot, refined) and is_watertight(refined.faces)


@pytest.mark.parametrize("scheme", ["midpoint", "loop"])
def test_displace_on_two_cores_is_displace_on_one(spot, brick, monkeypatch, scheme):
    # the welded and UV levels, the heights and directions, the normals' halves: each thread its own arrays
    settings = DisplaceSettings(scheme=scheme, level=2, scale=0.02)
    monkeypatch.setattr(_threads, "PARALLEL_FACES", 10**12)
    one = displace(spot, height=as_texture(brick), settings=settings)
    monkeypatch.setattr(_threads, "PARALLEL_FACES", 0)
    two = displace(spot, height=as_texture(brick), settings=settings)
    for a, b in ((one.mesh, two.mesh), (one.base, two.base)):
        for name in ("vertices", "faces", "uvs", "uv_faces", "normals"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(one.directions, two.directions)
    np.testing.assert_array_equal(one.offsets, two.offsets)


def test_an_error_in_the_second_thread_is_raised_in_the_caller():
    def fails():
        raise ValueError("in the worker")

    with pytest.raises(ValueError, match="in the worker"):
        _threads.concurrently(lambda: None, fails)
