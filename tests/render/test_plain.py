"""The plain path (``_plain``, ``_kernels``) against the general numpy path: the same buffers for the same scenes."""

from __future__ import annotations

import platform

import numpy as np
import pytest

from reliefkit.mesh import sphere, vertex_normals
from reliefkit.render import (
    Camera,
    DirectionalLight,
    EquirectMap,
    GroundPlane,
    Material,
    PointLight,
    Scene,
    SceneObject,
    frame_object,
    render,
)
from reliefkit.render import _kernels, _plain
from reliefkit.render._shading import MeshPreparation, prepare_mesh
from reliefkit.textures import Texture

# On x86-64 numpy's three-term einsum and the float32 arithmetic have one order everywhere, and so the
# kernels give numpy's bits; specular highlights go through powf, which numpy may take from SVML on
# AVX-512 machines (an ulp apart). Elsewhere (arm64 fuses multiply-adds in numpy's loops) the paths
# agree to rounding.
EXACT = platform.machine().lower() in ("x86_64", "amd64")

UP = (0.0, 1.0, 0.0)


def _ball(offset=(0.6, 0.3, 0.3), radius=0.3):
    ball = sphere(radius=radius).tessellate(48, 24)
    return ball.replace(vertices=ball.vertices + np.asarray(offset))


def _scenes(spot) -> dict:
    cam = frame_object(spot, azimuth=-40, elevation=25, width=96, height=72, up=UP)
    sun = DirectionalLight.from_angles(60, 45, up=UP, intensity=0.8, color=(1.0, 0.9, 0.7))
    bulb = PointLight(position=(1.5, 2.0, 1.0), intensity=3.0)
    unshadowed = DirectionalLight.from_angles(-100, 20, up=UP, cast_shadows=False)
    shiny = Material(base_color=(0.7, 0.3, 0.2), specular=0.4, shininess=40)
    corner_normals = (spot.normals[spot.faces] * [1.0, 1.1, 0.9]).astype(np.float32)
    return {
        "three lights, specular, background": Scene(
            objects=(SceneObject(mesh=spot, material=shiny),),
            camera=cam,
            lights=(sun, bulb, unshadowed),
            ground=GroundPlane(normal=UP),
            ambient=0.1,
            background=(0.2, 0.3, 0.4),
        ),
        "mesh normals, a receiver of no shadows, odd shininess": Scene(
            objects=(
                SceneObject(
                    mesh=spot.replace(corner_normals=corner_normals),
                    normals="mesh",
                    material=Material(specular=0.2, shininess=1.0),
                ),
                SceneObject(
                    mesh=_ball(),
                    material=Material(base_color=(0.2, 0.8, 0.3), diffuse=0.7),
                    name="ball",
                    receives_shadows=False,
                ),
            ),
            camera=cam,
            lights=(sun, bulb),
            ground=GroundPlane(normal=UP),
            ambient=0.05,
        ),
        "hidden shadow caster": Scene(
            objects=(SceneObject(mesh=spot), SceneObject(mesh=_ball(), visible=False, name="ball")),
            camera=cam,
            lights=(sun,),
            ground=GroundPlane(normal=UP),
        ),
        "no ground, a non-caster, misses": Scene(
            objects=(SceneObject(mesh=spot, casts_shadows=False), SceneObject(mesh=_ball(), name="ball")),
            camera=cam,
            lights=(bulb,),
        ),
        "back faces": Scene(
            objects=(SceneObject(mesh=spot.replace(faces=spot.faces[::2], uv_faces=spot.uv_faces[::2])),),
            camera=cam,
            lights=(sun,),
            ground=GroundPlane(normal=UP),
            ambient=0.2,
        ),
        "no lights, Z up": Scene(
            objects=(SceneObject(mesh=_ball((0.0, 0.0, 0.0), 1.0)),),
            camera=Camera(eye=(0, -4, 1), target=(0, 0, 0), width=50, height=30),
            ground=GroundPlane(),
            ambient=0.5,
        ),
    }


def _render_both(scene, monkeypatch, **kw):
    plain = render(scene, **kw)
    with monkeypatch.context() as m:
        m.setattr(_plain, "ENABLED", False)
        general = render(scene, **kw)
    return plain, general


def _assert_same(plain, general):
    for name in plain.BUFFERS:
        a, b = getattr(plain, name), getattr(general, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        if EXACT and name != "image":
            assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), name  # the same bits, NaNs and zeros' signs
        elif a.dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6, equal_nan=True, err_msg=name)
        else:
            # a spawned ray an ulp apart may meet a grazing edge differently
            assert (a != b).mean() <= 1e-3, name
    assert plain.info["object_pixels"] == general.info["object_pixels"]
    assert plain.info["backface_pixels"] == general.info["backface_pixels"]


@pytest.mark.parametrize("split", [False, True], ids=["one piece", "halves"])
@pytest.mark.parametrize(
    "name",
    [
        "three lights, specular, background",
        "mesh normals, a receiver of no shadows, odd shininess",
        "hidden shadow caster",
        "no ground, a non-caster, misses",
        "back faces",
        "no lights, Z up",
    ],
)
def test_plain_path_gives_the_general_paths_buffers(spot, name, split, monkeypatch):
    # "halves": each band's loops in two halves, one in the worker thread (as big bands are)
    monkeypatch.setattr(_plain, "_MIN_SPLIT", 16 if split else 1 << 40)
    scene = _scenes(spot)[name]
    assert _plain.PlainPath.applies(scene, 1)  # these scenes do take the plain path
    plain, general = _render_both(scene, monkeypatch)
    _assert_same(plain, general)
    if name == "back faces":
        assert plain.info["backface_pixels"] > 0
    if name == "no ground, a non-caster, misses":
        assert not plain.coverage.all()


def test_plain_path_with_outline_refinement_and_small_bands(spot, monkeypatch):
    # bands of one row (instead of 2^18 rays) in halves, and the outline refinement, which probes with the
    # general path
    scene = _scenes(spot)["three lights, specular, background"]
    monkeypatch.setattr("reliefkit.render._render._RAYS_PER_BAND", 50)
    monkeypatch.setattr(_plain, "_MIN_SPLIT", 16)
    plain, general = _render_both(scene, monkeypatch, refine_outlines=True)
    _assert_same(plain, general)
    for a, b in zip(
        plain.object_crossings + plain.shadow_crossings, general.object_crossings + general.shadow_crossings
    ):
        np.testing.assert_array_equal(a, b)


def test_plain_path_is_taken_only_where_its_formulas_are_the_general_ones(spot, uv_sphere):
    cam = frame_object(spot, width=16, height=16, up=UP)
    checker = Texture(np.tile(np.eye(2, dtype=np.float32)[:, :, None], (1, 1, 3)))

    def path(material=Material(), supersample=1, **kw):
        scene = Scene(objects=(SceneObject(mesh=spot, material=material),), camera=cam, **kw)
        return _plain.PlainPath.applies(scene, supersample)

    assert path() and path(Material(specular=1.0, diffuse=0.3, base_color=(0.1, 0.2, 0.3)))
    assert not path(supersample=2)
    assert not path(Material(base_color=checker))
    assert not path(Material(mirror=0.5))
    assert not path(Material(terminator_fix=True))
    assert not path(Material(shading="bump", height_map=checker))
    assert not path(ground=GroundPlane(normal=UP, material=Material(base_color=checker)))
    sky = EquirectMap(texture=Texture(np.ones((4, 8, 3), np.float32)))
    assert not path(background=sky)
    # what rays cannot see does not count; with nothing to see, the general path says so
    hidden = SceneObject(mesh=spot, material=Material(base_color=checker), visible=False)
    assert _plain.PlainPath.applies(Scene(objects=(hidden,), camera=cam, ground=GroundPlane(normal=UP)), 1)
    assert not _plain.PlainPath.applies(Scene(objects=(hidden,), camera=cam), 1)


def test_mesh_preparation_beside_the_build_equals_prepare_mesh(uv_sphere):
    from reliefkit.mesh import tangents

    expected_normals = vertex_normals(uv_sphere.vertices, uv_sphere.faces)
    expected_tangents = np.asarray(tangents(uv_sphere, expected_normals), dtype=np.float32)
    for need_tangents in (False, True):
        fresh = uv_sphere.replace(vertices=uv_sphere.vertices)  # a new Mesh: nothing kept on it yet
        assert "normals" not in vars(fresh)
        started = MeshPreparation(fresh, need_tangents=need_tangents).start_and_wait().result()
        # the normals are kept on the mesh, as Mesh.normals computes them, and read by the next preparation
        np.testing.assert_array_equal(fresh.normals, expected_normals)
        assert not fresh.normals.flags.writeable
        again = prepare_mesh(fresh, need_tangents=need_tangents)  # the kept normals, the loops run here
        for pm in (started, again):
            np.testing.assert_array_equal(pm.vertex_normals, expected_normals.astype(np.float32))
            np.testing.assert_array_equal(pm.vertices32, fresh.vertices.astype(np.float32))
            np.testing.assert_array_equal(pm.vertex_magnitude, np.abs(fresh.vertices.astype(np.float32)).max(axis=1))
            np.testing.assert_array_equal(pm.corner_uvs, fresh.corner_uvs().astype(np.float32))
            assert pm.corner_normals is None
            if need_tangents:
                np.testing.assert_array_equal(pm.tangents, expected_tangents)
            else:
                assert pm.tangents is None


def test_kernel_thread_reraises_what_the_kernel_raised():
    from reliefkit.render._threads import KernelThread

    bad = KernelThread(_kernels.fill, [np.zeros(3, np.uint32)], [1, 2]).start_and_wait()
    with pytest.raises(ValueError, match="one value per array"):
        bad.result()
    words = [np.zeros(5, np.uint32), np.zeros(0, np.uint32)]
    KernelThread(_kernels.fill, words, [7, 9]).result()  # not started: runs here
    assert words[0].tolist() == [7] * 5
    _kernels.fill(np.zeros(1, np.uint8), words, [3, 9], 2)  # every other word: a page of every 1024
    assert words[0].tolist() == [3, 7, 3, 7, 3]


def test_plain_kernels_check_their_arguments():
    rays = np.zeros((4, 6), np.float32)
    with pytest.raises(ValueError, match="rays must have shape"):
        _kernels.primary_rays(rays, 0, 2, 3, np.zeros(3, np.float32), *(np.zeros(3) for _ in range(3)), 1.0, 1.0, 1.0)
    n = 4
    f32 = np.float32
    args = dict(
        t_hit=np.full(n, np.inf, f32),
        geometry_ids=np.zeros(n, np.uint32),
        primitive_ids=np.zeros(n, np.uint32),
        primitive_uvs=np.zeros((n, 2), f32),
        primitive_normals=np.zeros((n, 3), f32),
    )
    out = dict(
        entry_of=np.zeros(n, np.int32),
        object_id=np.zeros(n, np.int32),
        depth=np.zeros(n, f32),
        position=np.zeros((n, 3), f32),
        uv=np.zeros((n, 2), f32),
        normal=np.zeros((n, 3), f32),
        shading=np.zeros((n, 3), f32),
        view_dir=np.zeros((n, 3), f32),
        n_dot_l_geometric=np.zeros((n, 0), f32),
        n_dot_l_shading=np.zeros((n, 0), f32),
    )

    def surface(**changes):
        a = {**args, **out, **changes}
        return _kernels.surface(
            rays, a["t_hit"], a["geometry_ids"], a["primitive_ids"], a["primitive_uvs"], a["primitive_normals"],
            np.zeros(1, np.int64), [], [], np.zeros(3, f32), 1.0, a["entry_of"], a["object_id"], a["depth"],
            a["position"], a["uv"], a["normal"], a["shading"], a["view_dir"], a["n_dot_l_geometric"],
            a["n_dot_l_shading"], np.zeros((0, n, 6), f32), np.zeros((0, n), np.int32),
        )  # fmt: skip

    assert surface() == ([], 0, 0)  # every ray missed
    assert (out["object_id"] == -1).all() and np.isinf(out["depth"]).all() and np.isnan(out["position"]).all()
    with pytest.raises(ValueError, match="depth must have 4 rows"):
        surface(depth=np.zeros(3, f32))
    with pytest.raises(ValueError, match="one column per light"):
        surface(n_dot_l_shading=np.zeros((n, 1), f32))
