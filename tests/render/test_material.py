"""Materials: texture anti-aliasing, layers and blend modes, colour spaces, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.mesh import Mesh, plane
from reliefkit.render import Camera, DirectionalLight, Layer, Material, Scene, SceneObject, render
from reliefkit.textures import Texture, TextureTransform


def _render(mesh, material, camera, supersample=1):
    scene = Scene(
        objects=(SceneObject(mesh=mesh, material=material),),
        camera=camera,
        lights=(DirectionalLight(direction_to_light=(0, 0, 1), cast_shadows=False),),
    )
    return render(scene, supersample=supersample)


@pytest.fixture(scope="module")
def checker_plane():
    return plane(width=8, height=8).tessellate(4, 4)


@pytest.fixture(scope="module")
def checker():
    # 64 x 64 texels of 8 x 8 checks, tiled 8 times across the plane by M_T: 64 checks per side
    n = 64
    c = ((np.arange(n)[:, None] // 8 + np.arange(n)[None, :] // 8) % 2).astype(np.float32)
    return Texture(np.repeat(c[:, :, None], 3, axis=2))


@pytest.fixture(scope="module")
def grazing_camera():
    return Camera(eye=(0, -4.5, 0.8), target=(0, 1, 0), fov=50, width=96, height=96)


def _checker_material(checker, texture_filter):
    return Material(
        base_color=checker,
        texture_filter=texture_filter,
        color_space="linear",
        transform=TextureTransform.scale(1 / 8, 1 / 8),
    )


def test_render_texture_filters_beat_point_sampling(checker_plane, checker, grazing_camera):
    # reference: 8 x 8 = 64 bilinear samples per pixel; the filters must each come closer than one sample
    ref = _render(checker_plane, _checker_material(checker, "bilinear"), grazing_camera, supersample=8)
    cov = ref.coverage
    errors = {}
    for name in ("nearest", "bilinear", "mipmap", "sat"):
        image = _render(checker_plane, _checker_material(checker, name), grazing_camera).image
        errors[name] = float(np.sqrt(np.mean((image[cov] - ref.image[cov]) ** 2)))
    print("RMSE against the 64x supersampled reference:", {k: round(v, 4) for k, v in errors.items()})
    assert errors["mipmap"] < 0.7 * errors["nearest"]
    assert errors["sat"] < 0.7 * errors["nearest"]
    assert errors["mipmap"] < errors["bilinear"] and errors["sat"] < errors["bilinear"]


def test_render_mipmap_near_field_equals_bilinear(checker_plane, checker):
    # magnification (footprint < 1 texel) reads level 0 only, bilinearly
    cam = Camera(eye=(0, 0, 0.3), target=(0.01, 0.01, 0), up=(0, 1, 0), fov=30, width=32, height=32)
    a = _render(checker_plane, _checker_material(checker, "mipmap"), cam).image
    b = _render(checker_plane, _checker_material(checker, "bilinear"), cam).image
    np.testing.assert_allclose(a, b, atol=1e-6)


@pytest.fixture(scope="module")
def square():
    return plane(width=2, height=2).tessellate(2, 2)


@pytest.fixture(scope="module")
def top():
    return Camera(eye=(0, 0, 4), target=(0, 0, 0), up=(0, 1, 0), fov=25, width=32, height=32)


def _albedo(square, top, **material):
    result = _render(square, Material(color_space="linear", **material), top)
    return result.image[result.coverage]


@pytest.mark.parametrize(
    "blend, expected",
    [
        ("mix", [0.5, 0.3, 0.1]),
        ("multiply", [0.25, 0.09, 0.01]),
        ("add", [1.0, 0.6, 0.2]),
        ("subtract", [0.0, 0.0, 0.0]),
        ("screen", [0.75, 0.51, 0.19]),
        ("darken", [0.5, 0.3, 0.1]),
        ("lighten", [0.5, 0.3, 0.1]),
    ],
)
def test_layer_blend_modes_full_opacity(square, top, blend, expected):
    # base = layer = (0.5, 0.3, 0.1): the standard compositing formulas (e.g. screen 1 - (1 - a)(1 - b))
    got = _albedo(square, top, base_color=(0.5, 0.3, 0.1), layers=(Layer(texture=(0.5, 0.3, 0.1), blend=blend),))
    np.testing.assert_allclose(got, np.broadcast_to(expected, got.shape), atol=1e-6)


def test_layer_opacity_and_mask_scale_coverage(square, top):
    mask = Texture(np.full((4, 4), 0.5, np.float32))
    got = _albedo(
        square, top, base_color=(1.0, 1.0, 1.0), layers=(Layer(texture=(0.0, 0.0, 0.0), opacity=0.5, mask=mask),)
    )
    np.testing.assert_allclose(got, 0.75, atol=1e-6)


def test_layer_decal_border_leaves_outside_untouched(square, top):
    # a red decal placed on the quarter u, v in [0, 0.5] by M_T (u = s / 2, v = t / 2)
    decal = Texture(np.tile(np.array([1.0, 0.0, 0.0, 1.0], np.float32), (4, 4, 1)))
    result = _render(
        square,
        Material(
            base_color=(1, 1, 1),
            color_space="linear",
            layers=(
                Layer(
                    texture=decal,
                    address_mode="border",
                    transform=TextureTransform.scale(0.5, 0.5),
                    color_space="linear",
                ),
            ),
        ),
        top,
    )
    uv = result.uv[result.coverage]
    img = result.image[result.coverage]
    inside = (uv < 0.49).all(axis=1)
    outside = (uv > 0.51).any(axis=1)
    np.testing.assert_allclose(img[inside], np.broadcast_to([1, 0, 0], img[inside].shape), atol=1e-6)
    np.testing.assert_allclose(img[outside], 1.0, atol=1e-6)


def test_material_srgb_texture_is_decoded(square, top):
    # 8-bit colour textures are sRGB under 'auto': 0.5 encoded is 0.2140 linear (IEC 61966-2-1)
    tex = Texture(np.full((4, 4, 3), 0.5, np.float32), bit_depth=8)
    result = _render(square, Material(base_color=tex), top)
    np.testing.assert_allclose(result.image[result.coverage], 0.21404, atol=1e-4)


def test_material_missing_texture_raises(tmp_path):
    with pytest.raises(InputError, match=r"base_color.*not found"):
        Material(base_color=tmp_path / "missing.png")
    with pytest.raises(InputError, match="normal_map.*not found"):
        Material(shading="normal_map", normal_map=str(tmp_path / "nope.png"))


def test_material_normal_map_on_mesh_without_uvs_raises(square):
    nmap = Texture(np.full((4, 4, 3), 0.5, np.float32))
    with pytest.raises(InputError, match="normal_map needs UV coordinates"):
        SceneObject(mesh=Mesh(square.vertices, square.faces), material=Material(shading="normal_map", normal_map=nmap))


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"shading": "normal_map"}, "needs a normal_map"),
        ({"shading": "bump"}, "height_map, a bump_map"),
        ({"shading": "phong"}, "unknown shading"),
        ({"texture_filter": "anisotropic"}, "unknown texture filter"),
        ({"mirror": 1.5}, "mirror"),
        ({"bump_map": np.zeros((4, 4, 1), np.float32)}, "two channels"),
    ],
)
def test_material_bad_options_raise(kw, message):
    with pytest.raises(InputError, match=message):
        Material(**kw)


def test_layer_bad_blend_raises():
    with pytest.raises(InputError, match="blend"):
        Layer(texture=(1, 1, 1), blend="burn")


@pytest.mark.parametrize("texture_filter", ["mipmap", "sat"])
def test_layer_textures_use_the_pixel_footprint(checker_plane, checker, grazing_camera, texture_filter):
    # the checker as a 'mix' layer over a black base filters exactly like the checker as base colour
    as_base = _render(checker_plane, _checker_material(checker, texture_filter), grazing_camera).image
    layer = Layer(texture=checker, transform=TextureTransform.scale(1 / 8, 1 / 8), color_space="linear")
    as_layer = _render(
        checker_plane, Material(base_color=(0, 0, 0), layers=(layer,), texture_filter=texture_filter), grazing_camera
    ).image
    np.testing.assert_allclose(as_layer, as_base, atol=1e-6)


def test_bump_layer_equals_height_map_bump(brick):
    """A bump layer with the same height and scale perturbs normals exactly as the material's height map."""
    from reliefkit.mesh import plane
    from reliefkit.render import Camera, DirectionalLight, Layer, Material, Scene, SceneObject, render
    from reliefkit.textures import Texture

    mesh = plane().tessellate(4, 4)
    cam = Camera(eye=(0.5, -0.4, 1.2), target=(0.5, 0.5, 0), up=(0, 0, 1), fov=50, width=48, height=48)
    light = DirectionalLight.from_angles(30.0, 40.0)
    h = Texture(brick[:64, :64])

    def shade(material):
        return render(Scene(objects=(SceneObject(mesh=mesh, material=material),), camera=cam, lights=(light,)))

    ref = shade(Material(shading="bump", height_map=h, bump_scale=0.01))
    lay = shade(Material(shading="bump", layers=(Layer(texture=h, kind="bump", bump_scale=0.01),)))
    np.testing.assert_allclose(lay.shading_normal, ref.shading_normal, atol=1e-5)
    # two half layers add up to one
    two = shade(
        Material(
            shading="bump",
            layers=(Layer(texture=h, kind="bump", bump_scale=0.005), Layer(texture=h, kind="bump", bump_scale=0.005)),
        )
    )
    np.testing.assert_allclose(two.shading_normal, ref.shading_normal, atol=1e-5)
    # a zero mask removes the layer's bumps
    none = shade(
        Material(
            shading="bump",
            layers=(Layer(texture=h, kind="bump", bump_scale=0.01, mask=Texture(np.zeros((4, 4), np.float32))),),
        )
    )
    flat = shade(Material(shading="geometric"))
    np.testing.assert_allclose(none.shading_normal, flat.shading_normal, atol=1e-6)


def test_bump_layer_needs_a_texture():
    from reliefkit.errors import InputError
    from reliefkit.render import Layer

    with pytest.raises(InputError, match="height map"):
        Layer(texture=(0.5, 0.5, 0.5), kind="bump")


def _flat_scene(material):
    from reliefkit.mesh import plane

    mesh = plane().tessellate(4, 4)
    cam = Camera(eye=(0.5, -0.4, 1.2), target=(0.5, 0.5, 0), up=(0, 0, 1), fov=50, width=40, height=40)
    return Scene(
        objects=(SceneObject(mesh=mesh, material=material),),
        camera=cam,
        lights=(DirectionalLight.from_angles(30.0, 40.0),),
    )


def test_rgb_height_map_is_read_as_luminance(rng):
    """render, displace and compare must see the same surface in an RGB height map: its luminance."""
    rgb = rng.random((32, 32, 3)).astype(np.float32)
    gray = Texture(rgb).luminance()
    a = render(_flat_scene(Material(shading="bump", height_map=Texture(rgb), bump_scale=0.02)))
    b = render(_flat_scene(Material(shading="bump", height_map=gray, bump_scale=0.02)))
    np.testing.assert_allclose(a.shading_normal, b.shading_normal, atol=1e-6)


def test_bump_map_under_texture_transform_matches_height_map(rng):
    """A derivative map is d h/d(s, t); under M_T it is chain-ruled like the height map's differences."""
    # a linear ramp h = 0.3 s + 0.7 t has exact derivatives everywhere (no texel error)
    st = np.stack(np.meshgrid((np.arange(32) + 0.5) / 32, 1 - (np.arange(32) + 0.5) / 32), -1)
    h = (0.3 * st[..., 0] + 0.7 * st[..., 1]).astype(np.float32)
    bump = np.zeros((32, 32, 2), np.float32) + np.array([0.3, 0.7], np.float32)
    mt = TextureTransform.scale(2.0, 2.0)  # (s, t) = (u, v) / 2 stays inside the ramp
    a = render(
        _flat_scene(
            Material(shading="bump", height_map=Texture(h), bump_scale=0.05, transform=mt, address_mode="clamp")
        )
    )
    b = render(_flat_scene(Material(shading="bump", bump_map=Texture(bump), bump_scale=0.05, transform=mt)))
    inside = a.object_id >= 0
    np.testing.assert_allclose(a.shading_normal[inside], b.shading_normal[inside], atol=2e-3)


def test_normal_map_convention_read_from_bake_tag(tmp_path):
    """relief bake tags normal.png with reliefkit:y; the CLI picks the convention from it."""
    from reliefkit.textures import normal_map_convention, png_text, save_texture

    p = save_texture(np.full((4, 4, 3), 0.5, np.float32), tmp_path / "n.png", metadata={"reliefkit:y": "directx"})
    assert png_text(p)["reliefkit:y"] == "directx"
    assert normal_map_convention(p) == "directx"
    assert normal_map_convention(save_texture(np.zeros((4, 4, 3)), tmp_path / "plain.png")) == "opengl"
    assert normal_map_convention(None) == "opengl"


def test_copies_of_srgb_materials_and_layers_decode_once(rng):
    import dataclasses

    from reliefkit.render import srgb_to_linear

    texture = Texture(rng.integers(0, 256, (8, 8, 3)).astype(np.uint8))
    uv = rng.random((50, 2))
    material = Material(base_color=texture, color_space="srgb", texture_filter="nearest")
    layer = Layer(texture=texture, color_space="srgb")
    # copying (as compare does with a scene template's material) must not decode sRGB again
    for copy in (
        dataclasses.replace(material, specular=0.1),
        Material(**{f.name: getattr(material, f.name) for f in dataclasses.fields(material) if f.init}),
    ):
        assert np.array_equal(copy.albedo(uv, None, None, len(uv)), material.albedo(uv, None, None, len(uv)))
    base = np.zeros((len(uv), 3), np.float32)
    again = dataclasses.replace(layer, opacity=1.0)
    assert np.array_equal(again.apply(base, uv, None, None, "nearest"), layer.apply(base, uv, None, None, "nearest"))
    # and the one decoding is sRGB's
    texel = np.floor(uv * 8).astype(int).clip(0, 7)
    expected = srgb_to_linear(texture.data[7 - texel[:, 1], texel[:, 0]])
    assert np.allclose(material.albedo(uv, None, None, len(uv)), expected, atol=1e-6)


@pytest.mark.parametrize(
    "cls, table, message",
    [
        (Material, {"height": "h.png"}, "unknown material keys ['height']: use ["),
        (Layer, {"heigt": 1.0}, "unknown layer keys ['heigt']: use ["),
    ],
)
def test_scene_table_with_a_typo_names_the_keys_it_has(cls, table, message):
    with pytest.raises(InputError) as info:
        cls.from_dict(table)
    assert str(info.value).startswith(message) and "__init__" not in str(info.value)
    assert ("'height_map'" if cls is Material else "'opacity'") in str(info.value)


def test_material_grey_normal_map_is_named_as_a_height_map_mistake():
    grey = Texture(np.full((8, 8, 1), 0.5, np.float32))
    with pytest.raises(InputError, match="normal map has 1 channel; a normal map needs RGB"):
        Material(shading="normal_map", normal_map=grey)


# -- QA pass 2: every field's type checked at construction, naming the key ---------------------------------------


@pytest.fixture
def brick_dir(tmp_path):
    from reliefkit.textures import save_texture

    save_texture(np.random.default_rng(3).random((8, 8)).astype(np.float32), tmp_path / "brick.png", bit_depth=16)
    return tmp_path


@pytest.mark.parametrize(
    "material, message",
    [
        ({"terminator_fix": "yes"}, "material terminator_fix must be true or false, got 'yes'"),
        ({"transform": {"scal": 2}}, "unknown material transform keys ['scal']"),
        ({"transform": [1, 2]}, "material transform must be a table"),
        ({"transform": {"a_u": "2"}}, "material transform a_u must be a number, got '2'"),
        (
            {"shading": "bump", "layers": [{"kind": "bump", "texture": "brick.png", "transform": [1, 2]}]},
            "layer transform must be a table",
        ),
        ({"layers": {"texture": "brick.png"}}, "layers must be a list of tables"),
        (
            {"shading": "bump", "layers": [{"kind": "bump", "texture": "brick.png", "bump_scale": "0.01"}]},
            "layer bump_scale must be a number, got '0.01'",
        ),
        (
            {"shading": "bump", "layers": [{"kind": "bump", "texture": "brick.png", "opacity": "0.5"}]},
            "layer opacity must be a number, got '0.5'",
        ),
        ({"layers": [{"texture": "brick.png", "opacity": "1"}]}, "layer opacity must be a number, got '1'"),
        ({"shading": "bump", "layers": [{"kind": "bump"}]}, "a layer needs a 'texture'"),
    ],
)
def test_material_from_dict_refuses_wrong_types_naming_the_key(brick_dir, material, message):
    with pytest.raises(InputError) as info:
        Material.from_dict(material, base_dir=brick_dir)
    assert message in str(info.value)


def test_material_and_layer_constructors_check_types():
    with pytest.raises(InputError, match="material terminator_fix must be true or false"):
        Material(terminator_fix="no")
    with pytest.raises(InputError, match="material transform must be a TextureTransform"):
        Material(transform={"a_u": 2.0})
    with pytest.raises(InputError, match="layer opacity must be a number"):
        Layer(texture=(1.0, 0.0, 0.0), opacity="0.5")
    with pytest.raises(InputError, match="a layer needs a 'texture'"):
        Layer(texture=None)


# -- the reliefkit tags of a normal map (relief bake) -------------------------------------------------------------


def _tagged_normal_map(path, **tags):
    from reliefkit.textures import save_texture

    save_texture(
        np.tile(np.array([0.5, 0.5, 1.0], np.float32), (4, 4, 1)),
        path,
        bit_depth=16,
        metadata={f"reliefkit:{k}": v for k, v in tags.items()},
    )
    return path


def test_scene_material_reads_the_normal_maps_y_tag_and_an_explicit_value_wins(tmp_path):
    _tagged_normal_map(tmp_path / "normal.png", map="normal", normal_space="tangent", y="directx")
    tagged = Material.from_dict({"shading": "normal_map", "normal_map": "normal.png"}, base_dir=tmp_path)
    assert tagged.normal_map_y == "directx"
    explicit = Material.from_dict(
        {"shading": "normal_map", "normal_map": "normal.png", "normal_map_y": "opengl"}, base_dir=tmp_path
    )
    assert explicit.normal_map_y == "opengl"
    assert Material.from_dict(tagged.to_dict(), base_dir=tmp_path).normal_map_y == "directx"


@pytest.mark.parametrize(
    "tags, message",
    [
        ({"map": "bump"}, "is a baked bump map"),
        ({"map": "normal", "normal_space": "object", "y": "opengl"}, "is an object-space normal map"),
    ],
)
def test_a_map_tagged_as_another_kind_is_refused_as_a_normal_map(tmp_path, tags, message):
    path = _tagged_normal_map(tmp_path / "m.png", **tags)
    with pytest.raises(InputError, match=message):
        Material.from_dict({"shading": "normal_map", "normal_map": "m.png"}, base_dir=tmp_path)
    with pytest.raises(InputError, match=message):
        Material(shading="normal_map", normal_map=str(path))


def test_an_untagged_normal_map_is_accepted_as_opengl(tmp_path):
    _tagged_normal_map(tmp_path / "n.png")
    assert (
        Material.from_dict({"shading": "normal_map", "normal_map": "n.png"}, base_dir=tmp_path).normal_map_y == "opengl"
    )
