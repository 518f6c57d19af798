"""Scene files: TOML/JSON loading, round trips, bad descriptions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.mesh import save_mesh, sphere
from reliefkit.render import GroundPlane, Scene, load_scene, render, save_scene
from reliefkit.textures import save_texture


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scene")
    save_mesh(sphere(radius=1.0).tessellate(32, 16), folder / "ball.obj")
    rng = np.random.default_rng(3)
    save_texture(rng.random((32, 32)).astype(np.float32), folder / "height.png", bit_depth=16)
    save_texture(np.tile(np.array([0.5, 0.5, 1.0], np.float32), (8, 8, 1)), folder / "flat_normal.png", bit_depth=16)
    return folder


SCENE_TOML = """
ambient = 0.1
background = [0.2, 0.2, 0.25]

[camera.frame]
azimuth = 20
elevation = 30
width = 48
height = 40

[[lights]]
type = "directional"
azimuth = 30
elevation = 45

[[lights]]
type = "point"
position = [2.0, -3.0, 3.0]
intensity = 10.0
cast_shadows = false

[[objects]]
mesh = "ball.obj"
name = "ball"
[objects.material]
shading = "bump"
height_map = "height.png"
bump_scale = 0.02
specular = 0.3
shininess = 20

[ground]
[ground.material]
base_color = [0.6, 0.6, 0.6]
"""


def test_load_scene_toml_builds_everything(assets):
    (assets / "scene.toml").write_text(SCENE_TOML)
    scene = load_scene(assets / "scene.toml")
    assert scene.camera.width == 48 and scene.camera.height == 40
    assert len(scene.lights) == 2 and scene.objects[0].name == "ball"
    assert scene.objects[0].material.shading == "bump"
    assert isinstance(scene.ground, GroundPlane)
    result = render(scene)
    assert result.shadow.shape == (40, 48, 2) and result.coverage.any()
    assert (result.object_id == -2).any()


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_save_scene_round_trip_renders_identically(assets, suffix):
    (assets / "scene.toml").write_text(SCENE_TOML)
    scene = load_scene(assets / "scene.toml")
    save_scene(scene, assets / f"copy{suffix}")
    again = load_scene(assets / f"copy{suffix}")
    assert again.to_dict() == scene.to_dict()
    np.testing.assert_array_equal(render(again).image, render(scene).image)


def test_scene_to_dict_is_json_serialisable(assets):
    (assets / "scene.toml").write_text(SCENE_TOML)
    json.dumps(load_scene(assets / "scene.toml").to_dict())


@pytest.mark.parametrize(
    "patch, message",
    [
        ({"objects": []}, "no"),
        ({"objects": [{"mesh": "missing.obj"}]}, "mesh file not found"),
        (
            {"objects": [{"mesh": "ball.obj", "material": {"normal_map": "nothing.png", "shading": "normal_map"}}]},
            "not found",
        ),
        ({"objects": [{"mesh": "ball.obj", "colour": 1}]}, r"unknown scene object 0 keys \['colour'\]"),
        ({"lights": [{"type": "area"}]}, "unknown light type"),
        ({"lights": [{"type": "point", "power": 3}]}, r"unknown point light keys \['power'\]: use \['cast_shadows'"),
        ({"camera": {"eye": [0, 0, 5], "target": [0, 0, 0], "zoom": 2}}, r"unknown \[camera\] keys"),
        # typos in every table name the valid keys instead of an __init__ TypeError
        (
            {"lights": [{"azimuth": 30, "colour": [1, 1, 1]}]},
            r"unknown directional light keys \['colour'\]: use .*'color'",
        ),
        ({"ground": {"hight": 0}}, r"unknown \[ground\] keys \['hight'\]: use \['height', 'material'"),
        ({"camera": {"frame": {"azimut": 3}}}, r"unknown \[camera.frame\] keys \['azimut'\]: use \['azimuth'"),
        # wrong types name the key
        ({"camera": {"eye": [0, 0, 5]}}, r"\[camera\] needs target"),
        ({"ambient": "x"}, "ambient must be a number, got 'x'"),
        ({"lights": [{"azimuth": "a"}]}, "azimuth .* must be a number, got 'a'"),
        ({"objects": 3}, "objects must be a list of tables"),
        ({"lights": 5}, "lights must be a list of tables"),
        ({"ground": 5}, r"\[ground\] must be a table"),
        ({"camera": {"frame": {"fov": 0}}}, r"fov is the vertical angle in degrees, in \(0, 180\); got 0"),
        ({"camera": {"frame": {"width": 0}}}, "camera width must be a whole number of pixels in 1..32768, got 0"),
        ({"camera": {"eye": [0, 0, 5], "target": [0, 0, 0], "width": 0}}, "camera width must be a whole number"),
        ({"background": [1, 2]}, r"background must be three finite numbers \(r, g, b\)"),
        ({"background": {"path": "x.exr", "intensity": -2}}, "environment intensity must be >= 0"),
        ({"fog": 1}, "unknown scene keys"),
        ({"background": {"type": "sphere", "path": "x.exr"}}, "unknown environment map type"),
    ],
)
def test_scene_from_dict_bad_input_raises(assets, patch, message):
    d = {"objects": [{"mesh": "ball.obj"}], "camera": {"frame": {}}}
    d.update(patch)
    with pytest.raises(InputError, match=message):
        Scene.from_dict(d, base_dir=assets)


def test_load_scene_bad_files_raise(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_scene(tmp_path / "none.toml")
    (tmp_path / "broken.toml").write_text("[camera\n")
    with pytest.raises(InputError, match="cannot parse"):
        load_scene(tmp_path / "broken.toml")
    (tmp_path / "scene.yaml").write_text("a: 1")
    with pytest.raises(InputError, match=".toml or .json"):
        load_scene(tmp_path / "scene.yaml")


def test_scene_in_memory_mesh_cannot_be_written(uv_sphere, tmp_path):
    from reliefkit.render import Camera, SceneObject

    scene = Scene(objects=(SceneObject(mesh=uv_sphere),), camera=Camera(eye=(0, -4, 0), target=(0, 0, 0)))
    with pytest.raises(InputError, match="save it"):
        save_scene(scene, tmp_path / "s.toml")


def test_scene_up_key_orients_frame_lights_and_ground(assets):
    d = {
        "up": [0, 1, 0],
        "objects": [{"mesh": "ball.obj"}],
        "camera": {"frame": {"elevation": 30}},
        "lights": [{"azimuth": 0, "elevation": 90}],
        "ground": {},
    }
    scene = Scene.from_dict(d, base_dir=assets)
    np.testing.assert_allclose(scene.lights[0].direction_to_light, [0, 1, 0], atol=1e-12)
    assert scene.ground.normal == (0.0, 1.0, 0.0)
    eye = np.subtract(scene.camera.eye, scene.camera.target)
    assert np.degrees(np.arcsin(eye[1] / np.linalg.norm(eye))) == pytest.approx(30.0)


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.3, -0.2, 1.0)])
def test_ground_placed_fixes_the_defaults_where_mesh_puts_them(normal):
    bounds = np.array([[-1.0, -2.0, 0.5], [3.0, 1.0, 2.0]])
    ground = GroundPlane(normal=normal)
    placed = ground.placed(bounds)
    assert placed.height is not None and placed.size is not None
    np.testing.assert_allclose(placed.mesh(bounds).vertices, ground.mesh(bounds).vertices, atol=1e-12)
    # the floor keeps its height and size for other objects (e.g. some hidden): only its centre follows them
    v = placed.mesh(np.array([[0.0, 0.0, 1.0], [0.5, 0.5, 1.5]])).vertices
    assert v @ np.asarray(placed.normal) == pytest.approx(np.full(4, placed.height))
    assert np.linalg.norm(v[2] - v[0]) == pytest.approx(placed.size * np.sqrt(2))
    given = GroundPlane(height=1.0, size=2.0)
    assert given.placed(bounds) is given


def test_scene_object_with_a_nan_vertex_raises(uv_sphere):
    from reliefkit.render import SceneObject

    v = uv_sphere.vertices.copy()
    v[5] = np.nan
    with pytest.raises(InputError, match="1 mesh vertices are not finite"):
        SceneObject(mesh=uv_sphere.replace(vertices=v))


def test_load_scene_not_utf8_raises(tmp_path):
    (tmp_path / "s.toml").write_bytes(b"# \xff\xfe\n")
    with pytest.raises(InputError, match="not UTF-8 text"):
        load_scene(tmp_path / "s.toml")


def test_save_scene_elsewhere_rebases_relative_paths(assets, tmp_path):
    (assets / "scene.toml").write_text(SCENE_TOML)
    scene = load_scene(assets / "scene.toml")
    saved = save_scene(scene, tmp_path / "sub" / "moved.toml")
    again = load_scene(saved)  # failed with "mesh file not found" when the paths were written as given
    np.testing.assert_array_equal(render(again).image, render(scene).image)


# -- QA pass 2: resizing a framed camera, repeated names, a cube map given as a file --------------------------------


@pytest.fixture
def ball_dir(tmp_path):
    from reliefkit.mesh import save_mesh, sphere

    save_mesh(sphere(radius=1.0).tessellate(16, 8), tmp_path / "ball.obj")
    return tmp_path


def test_a_new_size_frames_a_framed_camera_again(ball_dir):
    from reliefkit.render import RenderSettings, render_files

    (ball_dir / "s.toml").write_text('[camera.frame]\nwidth = 8\nheight = 8\n[[objects]]\nmesh = "ball.obj"\n')
    (ball_dir / "wide.toml").write_text('[camera.frame]\nwidth = 16\nheight = 4\n[[objects]]\nmesh = "ball.obj"\n')
    resized = render_files(ball_dir / "s.toml", ball_dir / "r.png", settings=RenderSettings(width=16, height=4))[
        "camera"
    ]
    assert resized == load_scene(ball_dir / "wide.toml").camera.to_dict()
    # a camera given by eye and target keeps its view
    scene = load_scene(ball_dir / "s.toml")
    fixed = scene.replace(frame=None).with_size(16, 4).camera
    assert (fixed.eye, fixed.target, fixed.fov, fixed.width, fixed.height) == (
        scene.camera.eye,
        scene.camera.target,
        scene.camera.fov,
        16,
        4,
    )


def test_repeated_object_names_in_a_scene_file_are_refused(ball_dir):
    (ball_dir / "s.toml").write_text('[[objects]]\nmesh = "ball.obj"\n[[objects]]\nmesh = "ball.obj"\n')
    with pytest.raises(InputError, match=r"scene object names must be unique, \['ball'\] repeated"):
        load_scene(ball_dir / "s.toml")


def test_a_cube_map_given_as_a_file_says_it_must_be_a_folder_of_six_faces(ball_dir):
    from reliefkit.textures import save_texture

    save_texture(np.zeros((4, 8, 3), np.float32), ball_dir / "x.png", bit_depth=8)
    (ball_dir / "s.toml").write_text('background = {type = "cube", path = "x.png"}\n[[objects]]\nmesh = "ball.obj"\n')
    with pytest.raises(InputError, match="is a file: a cube map is a folder of six faces"):
        load_scene(ball_dir / "s.toml")


AWKWARD_TOML = """
ambient = 0.1
up = [0.3, 1.0, 0.2]
background = [0.1, 0.7, 0.3]

[camera]
eye = [2.1, 0.3, -3.7]
target = [0.1, 0.2, 0.3]
up = [0.3, 1.0, 0.2]
fov = 33.3
width = 24
height = 20

[[lights]]
direction_to_light = [1.0, 2.0, 3.0]
intensity = 0.7

[[lights]]
azimuth = 33.3
elevation = 12.7
color = [0.9, 0.8, 0.1]

[[lights]]
azimuth = -170.1
elevation = 71.9

[[objects]]
mesh = "ball.obj"
name = "ball"
[objects.material]
base_color = [0.1, 0.2, 0.3]
specular = 0.3
shininess = 20.1

[ground]
height = -1.1
"""


def _plain(value) -> bool:
    """Whether ``value`` holds only what TOML and JSON write as themselves (no numpy scalars)."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    return type(value) in (str, int, float, bool)


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_save_scene_round_trips_every_float_exactly(assets, suffix):
    # unit vectors normalised on load (a light's direction, up, the ground's normal) must not move again when
    # the saved file is read back: the second save is the same text as the first
    (assets / "awkward.toml").write_text(AWKWARD_TOML)
    scene = load_scene(assets / "awkward.toml")
    assert _plain(scene.to_dict()), scene.to_dict()
    first = save_scene(scene, assets / f"awkward1{suffix}").read_text()
    again = load_scene(assets / f"awkward1{suffix}")
    assert again.to_dict() == scene.to_dict()
    assert save_scene(again, assets / f"awkward2{suffix}").read_text() == first
    np.testing.assert_array_equal(render(again).image, render(scene).image)


@pytest.mark.parametrize(
    "suffix, text",
    [
        (".json", "[" * 100_000 + "]" * 100_000),
        (".toml", "objects = " + "[" * 100_000 + "]" * 100_000 + "\n"),
        (".toml", "a = " + "{b = " * 100_000 + "1" + "}" * 100_000 + "\n"),
        # deep enough to refuse, shallow enough that the parser copes: refused by the walk after parsing,
        # before a message's repr or the table checks could recurse through it
        (".json", '{"objects": ' + "[" * 500 + "]" * 500 + "}"),
    ],
    ids=["json-100k-lists", "toml-100k-arrays", "toml-100k-inline-tables", "json-500-lists"],
)
def test_load_scene_refuses_a_file_nested_too_deeply_in_one_line(tmp_path, suffix, text):
    path = tmp_path / f"deep{suffix}"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_scene(path)
    message = str(info.value)
    assert message.startswith(f"scene file {path} is nested too deeply: more than 32 levels") and "\n" not in message


def test_check_nesting_allows_the_depth_a_scene_needs(assets):
    from reliefkit._documents import MAX_NESTING, check_nesting

    (assets / "scene.toml").write_text(SCENE_TOML)  # written here too: no test relies on another having run
    check_nesting(load_scene(assets / "scene.toml").to_dict(), "scene")
    check_nesting({"a": [[[1]]]}, "x", limit=4)
    with pytest.raises(InputError, match="x is nested too deeply: more than 3 levels"):
        check_nesting({"a": [[[1]]]}, "x", limit=3)
    assert MAX_NESTING >= 8


def test_scene_file_paths_lists_every_file_a_scene_names(tmp_path):
    from reliefkit.render import scene_file_paths

    scene = tmp_path / "s.json"
    scene.write_text(
        json.dumps(
            {
                "objects": [
                    {
                        "mesh": "a.obj",
                        "material": {
                            "base_color": "c.png",
                            "layers": [{"texture": "t.png", "mask": "/abs/m.png"}],
                            "environment": {"type": "equirect", "path": "env.exr"},
                        },
                    },
                    {"mesh": "b.ply", "material": {"base_color": [1, 0, 0]}},
                    "not a table",  # skipped here; Scene.from_dict says what is wrong
                ],
                "ground": {"material": {"bump_map": "g.png"}},
                "background": {"type": "equirect", "path": "sky.hdr"},
            }
        )
    )
    base = tmp_path.resolve()
    assert scene_file_paths(scene) == {
        "objects[0].mesh": str(base / "a.obj"),
        "objects[0].material.base_color": str(base / "c.png"),
        "objects[0].material.layers[0].texture": str(base / "t.png"),
        "objects[0].material.layers[0].mask": "/abs/m.png",
        "objects[0].material.environment": str(base / "env.exr"),
        "objects[1].mesh": str(base / "b.ply"),
        "ground.material.bump_map": str(base / "g.png"),
        "background": str(base / "sky.hdr"),
    }
