"""Environment maps: lookup directions (hand-checked), rendered cube maps, reflections."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.render import (
    CUBE_FACES,
    Camera,
    CubeMap,
    EquirectMap,
    Material,
    Scene,
    SceneObject,
    render,
    render_cube_map,
)
from reliefkit.textures import Texture, sample


@pytest.fixture(scope="module")
def equirect():
    # every texel's colour is its own (u, v), so a lookup returns where it read
    h, w = 64, 128
    u = (np.arange(w) + 0.5) / w
    v = 1 - (np.arange(h) + 0.5) / h
    uu, vv = np.meshgrid(u, v)
    return EquirectMap(texture=Texture(np.stack([uu, vv, np.zeros_like(uu)], axis=-1).astype(np.float32)))


@pytest.mark.parametrize(
    "direction, uv",
    [
        ((1, 0, 0), (0.5, 0.5)),  # e1 = +x: the centre of the image
        ((0, 1, 0), (0.25, 0.5)),  # azimuth +90 degrees: a quarter to the left (Blender's convention)
        ((0, -1, 0), (0.75, 0.5)),
        ((1, 0, 1), (0.5, 0.75)),  # latitude 45 degrees: half way up
        ((0, 0, 1), (0.5, 1.0)),  # zenith: top row (longitude is arbitrary there)
        ((-1, 0, -1), (0.0, 0.25)),
    ],
)
def test_equirect_direction_to_uv_hand_checked(equirect, direction, uv):
    got = equirect.direction_to_uv(np.array([direction], float))[0]
    np.testing.assert_allclose(got[1], uv[1], atol=1e-12)
    if abs(uv[1] - 1.0) > 1e-9:
        assert min(abs(got[0] - uv[0]), 1 - abs(got[0] - uv[0])) < 1e-12


def test_equirect_uv_to_direction_inverts(equirect, rng):
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(equirect.uv_to_direction(equirect.direction_to_uv(d)), d, atol=1e-12)


def test_equirect_lookup_reads_the_texel_of_the_direction(equirect):
    got = equirect.lookup(np.array([[0.0, 1.0, 0.3]]))[0]
    expected = equirect.direction_to_uv(np.array([[0.0, 1.0, 0.3]]))[0]
    np.testing.assert_allclose(got[:2], expected, atol=1e-6)


def test_equirect_other_up_axis():
    m = EquirectMap(texture=Texture(np.zeros((4, 8, 3), np.float32)), up=(0, 1, 0))
    assert m.direction_to_uv(np.array([[0.0, 1.0, 0.0]]))[0, 1] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "direction, face, uv",
    [
        ((1, 0, 0), "+x", (0.5, 0.5)),
        ((1, 0, 0.5), "+x", (0.5, 0.75)),  # up on +x is +z
        ((1, 0.5, 0), "+x", (0.25, 0.5)),  # looking along +x with +z up, +y is on the left
        ((0, -2, 1), "-y", (0.5, 0.75)),
        ((0.5, 0, 1), "+z", (0.75, 0.5)),  # +z face: up -y, right = z x (-y) = +x
        ((0, 0.5, 1), "+z", (0.5, 0.25)),
        ((0, 0.5, -1), "-z", (0.5, 0.75)),  # -z face: up +y
    ],
)
def test_cube_direction_to_face_uv_hand_checked(direction, face, uv):
    f, got = CubeMap.direction_to_face_uv(np.array([direction], float))
    assert CUBE_FACES[f[0]][0] == face
    np.testing.assert_allclose(got[0], uv, atol=1e-12)


def test_cube_map_bad_faces_raise():
    with pytest.raises(InputError, match="six"):
        CubeMap(faces=(Texture(np.zeros((4, 4, 3), np.float32)),) * 5)
    with pytest.raises(InputError, match="square"):
        CubeMap(faces=(Texture(np.zeros((4, 8, 3), np.float32)),) * 6)


@pytest.fixture(scope="module")
def room(unit_sphere):
    # a red ball far along +x and a green one far along -z: seen from the origin, nearly point-like directions
    red = unit_sphere.replace(vertices=unit_sphere.vertices * 6 + [20.0, 0.0, 0.0])
    green = unit_sphere.replace(vertices=unit_sphere.vertices * 6 + [0.0, 0.0, -20.0])
    return (
        SceneObject(mesh=red, material=Material(base_color=(1, 0, 0)), name="red"),
        SceneObject(mesh=green, material=Material(base_color=(0, 1, 0)), name="green"),
    )


def test_render_cube_map_faces_see_the_scene(room):
    scene = Scene(
        objects=room, camera=Camera(eye=(0, -1, 0), target=(0, 0, 0)), ambient=1.0, background=(0.1, 0.1, 0.1)
    )
    cube = render_cube_map(scene, (0, 0, 0), size=32)
    np.testing.assert_allclose(cube.lookup(np.array([[1.0, 0.0, 0.0]]))[0], [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(cube.lookup(np.array([[0.0, 0.0, -1.0]]))[0], [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(cube.lookup(np.array([[0.0, 1.0, 0.0]]))[0], [0.1, 0.1, 0.1], atol=1e-6)
    # the red ball's angular radius asin(6/20): a direction 5 degrees off its centre still sees it
    off = math.radians(5)
    np.testing.assert_allclose(cube.lookup(np.array([[math.cos(off), math.sin(off), 0.0]]))[0], [1, 0, 0], atol=1e-6)


def test_render_envmap_reflection_matches_traced_reflection(room, unit_sphere):
    # a mirror ball at the map's centre: for a far environment, environment mapping and ray tracing agree
    camera = Camera(eye=(-5, -5, 1), target=(0, 0, 0), width=64, height=64)
    base = Scene(objects=room, camera=camera, ambient=1.0, background=(0.1, 0.1, 0.1))
    # bilinear: the traced bounce reads one unfiltered sample per pixel, so the map must too to agree texel for
    # texel (the default mip filter averages the ~9-degree spread of each pixel's reflections)
    cube = replace(render_cube_map(base, (0, 0, 0), size=64), filter="bilinear")
    traced = base.replace(objects=room + (SceneObject(mesh=unit_sphere, material=Material(mirror=1.0), name="ball"),))
    mapped = base.replace(
        objects=room + (SceneObject(mesh=unit_sphere, material=Material(mirror=1.0, environment=cube), name="ball"),)
    )
    a, b = render(traced), render(mapped)
    ball = a.object_id == 2
    close = np.abs(a.image[ball] - b.image[ball]).max(axis=1) < 0.05
    print(f"mirror ball: {close.mean():.1%} of {ball.sum()} pixels agree within 0.05")
    assert close.mean() > 0.97
    assert (a.image[ball][:, 0] > 0.9).sum() > 5  # the red ball is reflected (near the rim)


def test_render_equirect_background_along_rays(equirect, unit_sphere):
    scene = Scene(
        objects=(SceneObject(mesh=unit_sphere),),
        camera=Camera(eye=(0, -5, 0), target=(0, 0, 0), width=16, height=16),
        background=equirect,
    )
    result = render(scene)
    miss = ~result.coverage
    dirs = -result.view_dir[miss]
    np.testing.assert_allclose(result.image[miss], equirect.lookup(dirs), atol=1e-5)


def test_envmap_from_dict_equirect_file(tmp_path, unit_sphere):
    from reliefkit.render import envmap_from_dict
    from reliefkit.textures import save_texture

    sky = np.zeros((8, 16, 3), np.float32)
    sky[:4] = [0.2, 0.4, 0.9]  # upper hemisphere blue, lower black
    save_texture(sky, tmp_path / "sky.exr")
    env = envmap_from_dict({"type": "equirect", "path": "sky.exr", "intensity": 2.0}, base_dir=tmp_path)
    np.testing.assert_allclose(env.lookup(np.array([[0.3, 0.1, 0.9]]))[0], [0.4, 0.8, 1.8], atol=1e-6)
    np.testing.assert_allclose(env.lookup(np.array([[0.3, 0.1, -0.9]]))[0], 0.0, atol=1e-6)
    with pytest.raises(InputError, match="unknown equirect"):
        envmap_from_dict({"type": "equirect", "path": "sky.exr", "flip": True}, base_dir=tmp_path)
    with pytest.raises(InputError, match="not found"):
        envmap_from_dict({"type": "equirect", "path": "none.exr"}, base_dir=tmp_path)


# -- filtered lookups -----------------------------------------------------------------------------------------------


def _checker(h: int, w: int, k: int = 2) -> Texture:
    """Black and white squares of k x k texels: the finest pattern a map can hold, aliasing under one tap."""
    c = ((np.arange(h)[:, None] // k + np.arange(w)[None, :] // k) % 2).astype(np.float32)
    return Texture(np.repeat(c[:, :, None], 3, axis=2))


ENVMAPS = {
    "equirect": lambda: EquirectMap(texture=_checker(64, 128)),
    "cube": lambda: CubeMap(faces=tuple(_checker(32, 32) for _ in range(6))),
}


@pytest.fixture(params=sorted(ENVMAPS))
def checker_env(request):
    return ENVMAPS[request.param]()


def _directions(rng, n: int = 500) -> np.ndarray:
    """Random unit directions plus the axes and the cube's edge and corner diagonals (seams, poles)."""
    d = rng.normal(size=(n, 3))
    grid = (-1, 0, 1)
    special = np.array([(x, y, z) for x in grid for y in grid for z in grid if (x, y, z) != (0, 0, 0)], float)
    d = np.concatenate([d, special])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_envmap_bilinear_filter_ignores_footprints(checker_env, rng):
    d = _directions(rng)
    bilinear = replace(checker_env, filter="bilinear")
    wide = rng.normal(scale=0.3, size=d.shape)
    np.testing.assert_array_equal(bilinear.lookup(d, wide, wide), checker_env.lookup(d))


def test_equirect_bilinear_is_the_plain_texture_read(equirect, rng):
    # the lookup before filtering existed: one bilinear read, u wrapping, v clamped to the first/last row centres
    d = _directions(rng)
    uv = equirect.direction_to_uv(d)
    uv[:, 1] = np.clip(uv[:, 1], 0.5 / 64, 1 - 0.5 / 64)
    expected = sample(equirect.texture, uv, filter="bilinear", address_mode="wrap")
    np.testing.assert_array_equal(replace(equirect, filter="bilinear").lookup(d, d, d), expected)


def test_cube_bilinear_is_the_plain_face_read(rng):
    faces = tuple(Texture(rng.random((8, 8, 3)).astype(np.float32)) for _ in range(6))
    cube = CubeMap(faces=faces, filter="bilinear")
    d = _directions(rng)
    face, uv = cube.direction_to_face_uv(d)
    expected = np.stack([sample(faces[f], uv[i], filter="bilinear", address_mode="clamp") for i, f in enumerate(face)])
    np.testing.assert_allclose(cube.lookup(d), expected, atol=1e-6)


@pytest.mark.parametrize("kind", sorted(ENVMAPS))
def test_envmap_zero_footprint_is_the_bilinear_lookup(kind, rng):
    # random maps, so that any interpolation difference shows (a checker is constant over most texels)
    env = (
        EquirectMap(texture=Texture(rng.random((16, 32, 3)).astype(np.float32)), intensity=1.7)
        if kind == "equirect"
        else CubeMap(faces=tuple(Texture(rng.random((8, 8, 3)).astype(np.float32)) for _ in range(6)), intensity=1.7)
    )
    d = _directions(rng)
    zero = np.zeros_like(d)
    assert env.filter == "mipmap"
    np.testing.assert_array_equal(env.lookup(d, zero, zero), replace(env, filter="bilinear").lookup(d))
    # a sub-texel footprint still reads level 0
    tiny = np.cross(d, [0.3, 0.5, 0.8]) * 1e-4
    np.testing.assert_array_equal(env.lookup(d, tiny, tiny), env.lookup(d, zero, zero))


def test_equirect_footprint_widens_with_latitude(equirect):
    # a step of a radians along a parallel covers a W / (2 pi) / cos(latitude) texels, along a meridian a H / pi
    a = 1e-4
    for lat in (0.0, 60.0):
        t = math.radians(lat)
        d = np.array([[math.cos(t), 0.0, math.sin(t)]])
        along_parallel = np.array([[0.0, a * math.cos(t), 0.0]])  # angle a cos(t) along the parallel of latitude t
        fp = equirect.footprint(d, along_parallel, np.zeros((1, 3)))
        np.testing.assert_allclose(fp, a * 128 / (2 * math.pi), rtol=1e-3)
        meridian = np.array([[-a * math.sin(t), 0.0, a * math.cos(t)]])
        np.testing.assert_allclose(equirect.footprint(d, np.zeros((1, 3)), meridian), a * 64 / math.pi, rtol=1e-3)


def test_cube_footprint_hand_checked():
    cube = ENVMAPS["cube"]()
    # at the centre of +x a step a along +y moves x by tan(a) ~ a, i.e. a / 2 in u: 32 a / 2 texels
    a = 1e-4
    fp = cube.footprint(np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, a, 0.0]]), np.zeros((1, 3)))
    np.testing.assert_allclose(fp, 16 * a, rtol=1e-6)
    # a step that turns the direction past 90 degrees leaves the face: the whole map
    d = np.array([[0.0, 0.0, 1.0]])
    assert cube.footprint(d, -2 * d, np.zeros((1, 3)))[0] > 1e20
    np.testing.assert_allclose(cube.lookup(d, -2 * d, np.zeros((1, 3)))[0], 0.5, atol=1e-6)  # the face's mean


def _bumpy_mirror_scene(uv_sphere, env, filter: str) -> Scene:
    rng = np.random.default_rng(7)
    bumps = Texture(rng.random((128, 256, 1)).astype(np.float32))  # ~2 bumps per pixel across the ball
    material = Material(
        mirror=1.0,
        diffuse=0.0,
        shading="bump",
        height_map=bumps,
        bump_scale=0.02,
        environment=replace(env, filter=filter),
    )
    return Scene(
        objects=(SceneObject(mesh=uv_sphere, material=material),),
        camera=Camera(eye=(0, -4, 0.5), target=(0, 0, 0), width=48, height=48, fov=35),
    )


def test_render_mipmap_env_is_closer_to_supersampled_truth(uv_sphere, checker_env):
    # a bump-mapped mirror reflecting a fine checker: one bilinear tap per pixel is noise, the mip-map the average
    reference = render(_bumpy_mirror_scene(uv_sphere, checker_env, "bilinear"), supersample=4)  # 16 taps / pixel
    ball = reference.coverage
    errors = {}
    for filter in ("bilinear", "mipmap"):
        image = render(_bumpy_mirror_scene(uv_sphere, checker_env, filter)).image
        errors[filter] = float(np.sqrt(((image[ball] - reference.image[ball]) ** 2).mean()))
    print(f"{type(checker_env).__name__}: RMSE vs 4x4 bilinear {errors}")
    # measured 0.35 vs 0.09 (equirect and cube alike)
    assert errors["mipmap"] < 0.5 * errors["bilinear"]


def test_envmap_filter_in_dicts(tmp_path, unit_sphere):
    from reliefkit.render import envmap_from_dict
    from reliefkit.textures import save_texture

    save_texture(np.full((8, 16, 3), 0.5, np.float32), tmp_path / "sky.exr")
    env = envmap_from_dict({"type": "equirect", "path": "sky.exr"}, base_dir=tmp_path)
    assert env.filter == "mipmap" and env.to_dict()["filter"] == "mipmap"
    env = envmap_from_dict({"type": "equirect", "path": "sky.exr", "filter": "bilinear"}, base_dir=tmp_path)
    assert env.to_dict()["filter"] == "bilinear"
    with pytest.raises(InputError, match="unknown environment filter 'sat'"):
        envmap_from_dict({"type": "equirect", "path": "sky.exr", "filter": "sat"}, base_dir=tmp_path)
    scene = Scene(
        objects=(SceneObject(mesh=unit_sphere, material=Material(mirror=0.5, environment=env)),),
        camera=Camera(eye=(0, -5, 0), target=(0, 0, 0)),
        background=env,
    )
    mip = scene.with_env_filter("mipmap")
    assert mip.background.filter == mip.objects[0].material.environment.filter == "mipmap"
    assert scene.with_env_filter("bilinear").background is env


def _hits(mesh, eye, targets):
    """Real Open3D hits of rays from ``eye`` towards ``targets``: (prepared mesh, surface, unit directions)."""
    import open3d as o3d

    from reliefkit.render._shading import prepare_mesh, surface_at

    d = targets - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    rays = np.concatenate([np.broadcast_to(eye, d.shape), d], axis=1).astype(np.float32)
    ans = rc.cast_rays(o3d.core.Tensor(rays))
    assert np.isfinite(ans["t_hit"].numpy()).all()
    pm = prepare_mesh(mesh, need_tangents=False)
    s = surface_at(
        pm,
        ans["primitive_ids"].numpy().astype(np.int64),
        ans["primitive_uvs"].numpy(),
        ans["primitive_normals"].numpy(),
    )
    return pm, s, d


def _reflection_spread(mesh, material, eye, targets, step: float, rng):
    from reliefkit.render._shading import reflection_differentials, shading_normals

    pm, s, d = _hits(mesh, eye, targets)
    flip = np.where(np.einsum("kc,kc->k", d, s.face_normal) > 0, -1.0, 1.0)[:, None]
    ddx = np.cross(d, rng.normal(size=d.shape)) * step
    ddy = np.cross(d, ddx)
    ns = shading_normals(pm, s, material) * flip
    dr = reflection_differentials(pm, s, material, ns, flip, np.broadcast_to(eye, d.shape), ddx, ddy, d)
    return d, ddx, ddy, dr


def test_reflection_differentials_of_a_flat_mirror_reflect_the_ray_differentials(rng):
    from reliefkit.mesh import plane

    mesh = plane(width=4.0, height=4.0).tessellate(4, 4)  # z = 0, normal +z
    eye = np.array([0.3, -0.2, 4.0])
    targets = np.concatenate([rng.uniform(-1.5, 1.5, size=(50, 2)), np.zeros((50, 1))], axis=1)
    d, ddx, ddy, dr = _reflection_spread(mesh, Material(), eye, targets, 1e-3, rng)
    # r = d - 2 (d.n) n is linear in d, so the differential is the reflected change of the unit direction
    mirror = np.array([1.0, 1.0, -1.0])
    for dd, got in zip((ddx, ddy), dr):
        moved = (d + dd) / np.linalg.norm(d + dd, axis=1, keepdims=True)
        np.testing.assert_allclose(got, (moved - d) * mirror, atol=1e-6)


def test_reflection_differentials_spread_on_a_bumpy_sphere(uv_sphere, rng):
    eye = np.array([0.0, -4.0, 0.5])
    targets = rng.uniform(-0.4, 0.4, size=(200, 3)) * [1, 0, 1]
    smooth = _reflection_spread(uv_sphere, Material(), eye, targets, 1e-3, rng)
    bumps = Texture(np.random.default_rng(7).random((128, 256, 1)).astype(np.float32))
    bumpy = _reflection_spread(
        uv_sphere, Material(shading="bump", height_map=bumps, bump_scale=0.02), eye, targets, 1e-3, rng
    )
    step = np.linalg.norm(smooth[1], axis=1)
    spread_smooth = np.linalg.norm(smooth[3][0], axis=1)
    spread_bumpy = np.linalg.norm(bumpy[3][0], axis=1)
    # a convex mirror diverges the rays (about 2 x distance / radius ~ 8 times near the centre); bumps add far more
    assert (spread_smooth > 2 * step).all()
    assert np.median(spread_bumpy) > 3 * np.median(spread_smooth)


# -- conventions and fixes found by QA --------------------------------------------------------------------------------


def test_equirect_panorama_is_not_mirrored_from_inside():
    # left half red, right half blue: from the centre, looking at the image's centre (e1 = +x, up +z), the
    # image's right half must be on the right of the render, as in Blender
    h, w = 32, 64
    img = np.zeros((h, w, 3), np.float32)
    img[:, : w // 2, 0] = 1.0
    img[:, w // 2 :, 2] = 1.0
    env = EquirectMap(texture=Texture(img), filter="bilinear")
    scene = Scene(
        objects=(), camera=Camera(eye=(0, 0, 0), target=(1, 0, 0), fov=60, width=16, height=8), background=env
    )
    image = render(scene).image
    assert (image[:, :6, 0] > 0.99).all() and (image[:, :6, 2] < 0.01).all()  # left of the render: red
    assert (image[:, -6:, 2] > 0.99).all() and (image[:, -6:, 0] < 0.01).all()  # right of the render: blue


def test_equirect_is_blenders_mapping(equirect, rng):
    # Cycles direction_to_equirectangular (z up): u = (atan2(y, x) - pi) / (-2 pi), v = (acos(z) - pi/2) / -pi + 0.5
    d = rng.normal(size=(100, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    u = np.mod((np.arctan2(d[:, 1], d[:, 0]) - math.pi) / (-2 * math.pi), 1.0)
    v = (np.arccos(d[:, 2]) - math.pi / 2) / -math.pi + 0.5
    np.testing.assert_allclose(equirect.direction_to_uv(d), np.stack([u, v], axis=1), atol=1e-12)


def test_background_only_needs_an_environment_map():
    with pytest.raises(InputError, match="no objects"):
        Scene(objects=(), camera=Camera(eye=(0, 0, 0), target=(1, 0, 0)))


def test_traced_mirror_reflecting_the_background_is_mip_filtered(uv_sphere, checker_env):
    # no material environment: the bounce escapes to the background, which must be read over the reflections'
    # footprint as the material's environment would be (QA: --env-filter made no difference here)
    def scene(filter: str) -> Scene:
        s = _bumpy_mirror_scene(uv_sphere, checker_env, filter)
        obj = s.objects[0]
        return s.replace(
            objects=(replace(obj, material=replace(obj.material, environment=None)),),
            background=replace(checker_env, filter=filter),
        )

    reference = render(scene("bilinear"), supersample=4)
    ball = reference.coverage
    errors = {
        f: float(np.sqrt(((render(scene(f)).image[ball] - reference.image[ball]) ** 2).mean()))
        for f in ("bilinear", "mipmap")
    }
    print(f"{type(checker_env).__name__}: traced bounce to the background, RMSE vs 4x4 bilinear {errors}")
    assert errors["mipmap"] < 0.5 * errors["bilinear"], errors


@pytest.mark.parametrize(
    "cls, kw",
    [
        (EquirectMap, {"texture": Texture(np.zeros((4, 8, 3), np.float32))}),
        (CubeMap, {"faces": (Texture(np.zeros((4, 4, 3), np.float32)),) * 6}),
    ],
)
def test_envmap_negative_intensity_raises(cls, kw):
    with pytest.raises(InputError, match="environment intensity must be >= 0, got -2"):
        cls(**kw, intensity=-2)
