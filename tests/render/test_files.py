"""render_files / envmap_files / save_aovs: what lands on disk."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.mesh import save_mesh, sphere
from reliefkit.render import (
    Camera,
    CubeMap,
    DirectionalLight,
    RenderSettings,
    Scene,
    SceneObject,
    envmap_files,
    envmap_from_dict,
    render,
    render_files,
    save_image,
)
from reliefkit.textures import load_texture, save_texture


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    folder = tmp_path_factory.mktemp("files")
    save_mesh(sphere(radius=1.0).tessellate(32, 16), folder / "ball.obj")
    save_texture(np.tile(np.array([0.5, 0.5, 1.0], np.float32), (8, 8, 1)), folder / "n.png", bit_depth=16)
    return folder


def test_render_files_quick_form_writes_png_and_aovs(ball, tmp_path):
    summary = render_files(
        ball / "ball.obj",
        tmp_path / "out.png",
        aov_dir=tmp_path / "aov",
        normal_map=ball / "n.png",
        settings=RenderSettings(width=40, lights=((30, 45), (200, 20))),
    )
    img = load_texture(tmp_path / "out.png")
    assert img.shape == (40, 40, 3) and img.bit_depth == 8
    index = json.loads((tmp_path / "aov" / "aovs.json").read_text())
    assert set(index["buffers"]) >= {"image", "coverage", "object_id", "shadow", "n_dot_l_shading"}
    shadow = np.load(tmp_path / "aov" / "shadow.npy")
    assert shadow.shape == (40, 40, 2)
    for name in ("coverage.png", "image.exr", "shading_normal.png", "shadow_1.png", "depth.exr"):
        assert (tmp_path / "aov" / name).is_file()
    assert summary["input"] == "mesh" and summary["render"]["lights"] == 2
    json.dumps(summary)


def test_save_image_png_is_srgb_and_exr_linear(tmp_path):
    img = np.full((4, 4, 3), 0.2140, np.float32)
    save_image(img, tmp_path / "a.png")
    save_image(img, tmp_path / "a.exr")
    assert load_texture(tmp_path / "a.png").data[0, 0, 0] == pytest.approx(0.5, abs=1 / 255)
    np.testing.assert_array_equal(load_texture(tmp_path / "a.exr").data, img)
    with pytest.raises(InputError, match="cannot write a render"):
        save_image(img, tmp_path / "a.gif")


def test_render_files_bad_input_writes_nothing(ball, tmp_path):
    with pytest.raises(InputError, match="neither a scene"):
        render_files(ball / "n.png", tmp_path / "out.png")
    with pytest.raises(InputError, match="must end in"):
        render_files(ball / "ball.obj", tmp_path / "out.jpg")
    with pytest.raises(InputError, match="not found"):
        render_files(ball / "ball.obj", tmp_path / "out.png", height_map=ball / "missing.png")
    assert not any(tmp_path.iterdir())


def test_envmap_files_round_trip(ball, tmp_path):
    from reliefkit.mesh import load_mesh

    mesh = load_mesh(ball / "ball.obj")
    moved = mesh.replace(vertices=mesh.vertices + [5.0, 0.0, 0.0])
    scene = Scene(
        objects=(SceneObject(mesh=moved, name="ball"),),
        camera=Camera(eye=(0, -5, 0), target=(0, 0, 0)),
        lights=(DirectionalLight.from_angles(0, 60),),
        background=(0.1, 0.2, 0.3),
    )
    summary = envmap_files(scene, tmp_path / "cube", position=(0, 0, 0), size=16)
    assert sorted(p.split("/")[-1] for p in summary["files"]) == sorted(
        f"{s}.exr" for s in ("px", "nx", "py", "ny", "pz", "nz")
    )
    cube = envmap_from_dict({"type": "cube", "path": "cube"}, base_dir=tmp_path)
    assert isinstance(cube, CubeMap) and cube.size == 16
    np.testing.assert_allclose(cube.lookup(np.array([[0.0, 1.0, 0.0]]))[0], [0.1, 0.2, 0.3], atol=1e-6)
    direct = render(scene.replace(camera=Camera(eye=(0, 0, 0), target=(1, 0, 0), fov=90, width=16, height=16)))
    np.testing.assert_allclose(cube.faces[0].data, direct.image, atol=1e-6)
    with pytest.raises(InputError, match="cannot hide"):
        envmap_files(scene, tmp_path / "cube2", hide=("nobody",))


def test_render_files_env_filter_override(ball, tmp_path):
    # a scene file with a mip-filtered sky; --env-filter bilinear renders it as the plain lookup did
    save_texture(np.random.default_rng(3).random((128, 256, 3)).astype(np.float32), tmp_path / "sky.exr")
    (tmp_path / "scene.toml").write_text(
        f'background = {{type = "equirect", path = "sky.exr"}}\n'
        f"[camera]\neye = [0, -5, 0]\ntarget = [0, 0, 0]\nfov = 100\nwidth = 24\nheight = 24\n"
        f'[[objects]]\nmesh = "{(ball / "ball.obj").as_posix()}"\nname = "ball"\n'
        "[objects.material]\nmirror = 1.0\n"
        'environment = {type = "equirect", path = "sky.exr", filter = "bilinear"}\n'
    )
    default = render_files(tmp_path / "scene.toml", tmp_path / "a.exr")
    assert default["env_filters"] == {"background": "mipmap", "objects": {"ball": "bilinear"}}
    plain = render_files(tmp_path / "scene.toml", tmp_path / "b.exr", settings=RenderSettings(env_filter="bilinear"))
    assert plain["env_filters"] == {"background": "bilinear", "objects": {"ball": "bilinear"}}
    a, b = load_texture(tmp_path / "a.exr").data, load_texture(tmp_path / "b.exr").data
    assert not np.array_equal(a, b)  # 100 degrees over 24 pixels of a 256-texel-wide sky: ~3 texels a pixel
    with pytest.raises(InputError, match="unknown environment filter"):
        render_files(tmp_path / "scene.toml", tmp_path / "c.exr", settings=RenderSettings(env_filter="sat"))
    assert not (tmp_path / "c.exr").exists()
