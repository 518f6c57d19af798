"""The shading interface: techniques per material, their hooks, the surface records and the integrator."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from reliefkit.mesh import plane
from reliefkit.render import SHADING_MODES, Camera, DirectionalLight, Layer, Material, Scene, SceneObject, render
from reliefkit.render._integrator import shade
from reliefkit.render._shading import prepare_mesh, shading_normals, surface_at
from reliefkit.render._surface import Rays
from reliefkit.render._techniques import TECHNIQUES, BumpMapping, GeometricShading, technique_for
from reliefkit.render._world import World
from reliefkit.textures import Texture

# two squares facing +z: the top one at z = 0 over the bottom one at z = -1, lit from straight above
_TOP = plane(width=2.0, height=2.0).tessellate(8, 8)
_BOTTOM = _TOP.replace(vertices=_TOP.vertices * [2.0, 2.0, 1.0] - [0.0, 0.0, 1.0])
_EYE = np.array([0.0, 0.0, 3.0])


def _scene(**top) -> Scene:
    return Scene(
        objects=(
            SceneObject(mesh=_TOP, material=Material(**top), name="top"),
            SceneObject(mesh=_BOTTOM, material=Material(base_color=(0.2, 0.4, 0.6)), name="bottom"),
        ),
        camera=Camera(eye=tuple(_EYE), target=(0, 0, 0), up=(0, 1, 0), width=16, height=16, fov=30),
        lights=(DirectionalLight(direction_to_light=(0.0, 0.0, 1.0)),),
        ambient=0.1,
    )


def _rays(n: int = 8) -> Rays:
    """Rays from the eye through an n x n grid of points of the top square, |x|, |y| <= 0.7.

    Beyond the top square they meet the bottom one within |x|, |y| <= 0.94, under the top one. An even
    ``n`` keeps them off the vertex at the origin, where the spawn offset's rounding bound is 0.
    """
    g = np.linspace(-0.7, 0.7, n)
    targets = np.stack([*np.meshgrid(g, g, indexing="ij"), np.zeros((n, n))], axis=-1).reshape(-1, 3)
    d = targets - _EYE
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return Rays(origins=np.broadcast_to(_EYE.astype(np.float32), d.shape), directions=d.astype(np.float32))


def _with_technique(world: World, object_id: int, technique) -> World:
    """``world`` with the entry of ``object_id`` shaded by ``technique`` instead of its material's own."""
    world.entries = [e._replace(technique=technique) if e.object_id == object_id else e for e in world.entries]
    return world


class _Discard(GeometricShading):
    """Discards every hit with x > 0: the rays go on, as relief mapping's silhouettes will."""

    moves_hits = True

    def resolve(self, mesh, surface, direction):
        return surface, surface.position[:, 0] <= 0.0


class _ShiftUV(GeometricShading):
    """Moves every hit's uv by a constant, as parallax mapping will."""

    moves_hits = True

    def resolve(self, mesh, surface, direction):
        return replace(surface, uv=surface.uv + np.float32(0.25)), None


class _SelfShadowed(GeometricShading):
    """Its own relief shadows every hit, as POM's march towards the light will."""

    self_shadowing = True

    def self_shadow(self, record, light_dir):
        return np.ones(len(record.ray), bool)


class _NoShadowRays(GeometricShading):
    shadow_geometry = None


def test_every_shading_mode_has_a_technique():
    assert tuple(TECHNIQUES) == SHADING_MODES
    for mode, cls in TECHNIQUES.items():
        assert cls.name == mode
    assert (
        technique_for(Material(shading="bump", height_map=Texture(np.zeros((4, 4, 1), np.float32)))).__class__
        is BumpMapping
    )


def test_technique_lobes_are_named_from_the_material():
    t = technique_for(Material(diffuse=0.5, specular=0.25, shininess=12.0, mirror=0.3, terminator_fix=True))
    assert (t.bsdf.diffuse, t.bsdf.specular, t.bsdf.shininess, t.bsdf.mirror) == (0.5, 0.25, 12.0, 0.3)
    assert t.terminator_fix and t.environment is None and not t.moves_hits and t.shadow_geometry == "casters"


def test_shade_matches_render_and_records_cover_the_hits():
    scene = _scene()
    rays = _rays()
    shaded = shade(World(scene), rays, bounce=True)
    hits = shaded.hits
    assert len(hits.index) == len(rays.directions)  # every ray meets the top square
    assert sum(len(r.ray) for _, r in hits.records) == len(hits.index)
    assert (hits.object_id == 0).all()
    np.testing.assert_allclose(hits.normal, [[0, 0, 1]] * len(hits.index), atol=1e-6)
    np.testing.assert_allclose(hits.t, np.linalg.norm(hits.position - _EYE, axis=1), rtol=1e-5)
    # nothing shadows the top square: lit straight on, radiance = albedo (ambient + 1)
    np.testing.assert_allclose(shaded.radiance, np.full(shaded.radiance.shape, 0.8 * 1.1), rtol=1e-6)
    # the render of the same scene agrees where it sees the top square
    result = render(scene)
    top = result.object_id == 0
    assert top.any()
    np.testing.assert_allclose(result.image[top], np.full(result.image[top].shape, 0.8 * 1.1), rtol=1e-6)


def test_a_discarded_hit_lets_its_ray_go_on_to_what_is_behind():
    rays = _rays()
    world = _with_technique(World(_scene()), 0, _Discard(Material()))
    shaded = shade(world, rays, bounce=True)
    hits = shaded.hits
    np.testing.assert_array_equal(hits.index, np.arange(len(rays.directions)))  # in ray order
    x = hits.position[:, 0]
    behind = hits.object_id == 1
    assert behind.any() and (~behind).any()
    # the rays whose top hit had x > 0 meet the bottom square, one unit further down, at the distance from the eye
    on_top = hits.object_id == 0
    assert (x[on_top] <= 0).all()
    np.testing.assert_allclose(hits.position[behind, 2], -1.0, atol=1e-6)
    np.testing.assert_allclose(hits.t[behind], np.linalg.norm(hits.position[behind] - _EYE, axis=1), rtol=1e-5)
    # the top square still casts its shadow there: shadow rays test the geometry, not a technique's silhouette
    assert shaded.shadow[behind, 0].all()
    ambient_only = np.broadcast_to(np.float32(0.1) * np.float32([0.2, 0.4, 0.6]), (int(behind.sum()), 3))
    np.testing.assert_allclose(shaded.radiance[hits.index[behind]], ambient_only, rtol=1e-6)


def test_a_moved_uv_is_what_textures_and_buffers_read():
    rays = _rays()
    plain = shade(World(_scene()), rays, bounce=False).hits
    moved = shade(_with_technique(World(_scene()), 0, _ShiftUV(Material())), rays, bounce=False).hits
    np.testing.assert_allclose(moved.uv, plain.uv + 0.25, atol=1e-6)
    np.testing.assert_array_equal(moved.position, plain.position)


def test_self_shadow_blocks_the_light_where_it_is_lit():
    rays = _rays()
    shaded = shade(_with_technique(World(_scene()), 0, _SelfShadowed(Material())), rays, bounce=False)
    assert shaded.shadow.all()
    np.testing.assert_allclose(shaded.radiance, np.full(shaded.radiance.shape, 0.8 * 0.1), rtol=1e-6)


def test_no_shadow_geometry_casts_no_shadow_rays():
    # the bottom square, seen past a discarded top, is shadowed by the top one unless its technique casts none
    rays = _rays()
    world = _with_technique(World(_scene()), 0, _Discard(Material()))
    world = _with_technique(world, 1, _NoShadowRays(Material(base_color=(0.2, 0.4, 0.6))))
    shaded = shade(world, rays, bounce=False)
    behind = shaded.hits.object_id == 1
    assert behind.any() and not shaded.shadow[behind].any()
    lit = np.broadcast_to(np.float32(1.1) * np.float32([0.2, 0.4, 0.6]), (int(behind.sum()), 3))
    np.testing.assert_allclose(shaded.radiance[shaded.hits.index[behind]], lit, rtol=1e-6)


def test_shading_normals_take_a_material_or_its_technique(uv_sphere):
    bumps = Texture(np.random.default_rng(1).random((32, 64, 1)).astype(np.float32))
    material = Material(shading="bump", height_map=bumps, bump_scale=0.05)
    pm = prepare_mesh(uv_sphere)
    prim = np.arange(0, uv_sphere.n_faces, 7)
    bary = np.full((len(prim), 2), 1.0 / 3.0, np.float32)
    s = surface_at(pm, prim, bary, np.zeros((len(prim), 3), np.float32))
    by_material = shading_normals(pm, s, material)
    np.testing.assert_array_equal(by_material, shading_normals(pm, s, technique_for(material)))
    assert by_material.dtype == np.float32
    assert not np.allclose(by_material, s.normal)


@pytest.mark.parametrize("shading", ["geometric", "bump"])
def test_a_technique_is_chosen_per_material_of_each_render(shading):
    extra = {"height_map": Texture(np.zeros((4, 4, 1), np.float32))} if shading == "bump" else {}
    world = World(_scene(shading=shading, **extra))
    assert [type(e.technique) for e in world.entries] == [TECHNIQUES[shading], GeometricShading]


def test_material_paths_list_the_texture_files_once(tmp_path):
    from reliefkit.textures import save_texture

    for name in ("albedo.png", "height.png", "decal.png", "mask.png"):
        save_texture(Texture(np.full((4, 4, 3), 0.5, np.float32)), tmp_path / name)
    layer = Layer(texture=str(tmp_path / "decal.png"), mask=str(tmp_path / "mask.png"))
    material = Material(
        base_color=str(tmp_path / "albedo.png"),
        shading="bump",
        height_map=str(tmp_path / "height.png"),
        layers=(layer, Layer(texture=(1.0, 0.0, 0.0))),
    )
    assert material.paths() == [str(tmp_path / n) for n in ("albedo.png", "height.png", "decal.png", "mask.png")]
    assert Material().paths() == []
    d = material.to_dict()
    assert [k for k in Material.PATH_FIELDS if isinstance(d.get(k), str)] == ["base_color", "height_map"]
    assert [k for k in Layer.PATH_FIELDS if k in d["layers"][0]] == ["texture", "mask"]
