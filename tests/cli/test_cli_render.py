"""``relief render`` and ``relief envmap`` through the real entry point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from reliefkit.cli import main
from reliefkit.mesh import save_mesh, sphere
from reliefkit.textures import load_texture, save_texture


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli_render")
    save_mesh(sphere(radius=1.0).tessellate(32, 16), folder / "ball.obj")
    rng = np.random.default_rng(11)
    save_texture(rng.random((32, 32)).astype(np.float32), folder / "h.png", bit_depth=16)
    save_texture(np.tile(np.array([0.5, 0.5, 1.0], np.float32), (8, 8, 1)), folder / "n.png", bit_depth=16)
    (folder / "scene.toml").write_text(
        "[camera.frame]\nwidth = 32\nheight = 32\n\n[[lights]]\nazimuth = 30\nelevation = 45\n\n"
        '[[objects]]\nmesh = "ball.obj"\nname = "ball"\n[objects.material]\nmirror = 0.3\n\n[ground]\n'
    )
    return folder


def test_cli_render_scene_with_aovs(assets, tmp_path, capsys):
    main(
        [
            "render",
            str(assets / "scene.toml"),
            "-o",
            str(tmp_path / "out.png"),
            "--aov",
            str(tmp_path / "aov"),
            "--supersample",
            "2",
        ]
    )
    assert load_texture(tmp_path / "out.png").shape == (32, 32, 3)
    index = json.loads((tmp_path / "aov" / "aovs.json").read_text())
    assert index["info"]["supersample"] == 2
    assert "out.png" in capsys.readouterr().err.replace("\n", "")


@pytest.mark.parametrize(
    "maps", [["--normal-map", "n.png"], ["--height", "h.png", "--bump-scale", "0.02"], [], ["--texture", "h.png"]]
)
def test_cli_render_quick_form(assets, tmp_path, maps):
    args = [a if not a.endswith(".png") else str(assets / a) for a in maps]
    main(
        [
            "render",
            str(assets / "ball.obj"),
            *args,
            "--light",
            "30,45",
            "--light",
            "120,10",
            "--width",
            "24",
            "--up",
            "z",
            "--ground",
            "-o",
            str(tmp_path / "q.exr"),
        ]
    )
    img = load_texture(tmp_path / "q.exr")
    assert img.shape == (24, 24, 3) and img.bit_depth == 32


def test_cli_render_missing_map_exits_2(assets, tmp_path, capsys, relief_exit):
    code = relief_exit(
        ["render", str(assets / "ball.obj"), "--normal-map", str(assets / "none.png"), "-o", str(tmp_path / "x.png")]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "not found" in err and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--light", "30"], "--light takes 2"),
        (["--up", "w"], "--up must be"),
    ],
)
def test_cli_render_bad_options_exit_2(assets, tmp_path, capsys, argv, message, relief_exit):
    assert relief_exit(["render", str(assets / "ball.obj"), *argv, "-o", str(tmp_path / "x.png")]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("up", ["y", "-y", "0,1,0"])
def test_cli_render_up_is_an_axis_or_three_numbers(assets, tmp_path, up):
    main(["render", str(assets / "ball.obj"), "--up", up, "--width", "8", "-o", str(tmp_path / "u.png")])
    scene = json.loads((tmp_path / "u.json").read_text())["scene"]
    assert scene["up"] == [0.0, -1.0 if up == "-y" else 1.0, 0.0]


def test_cli_render_scene_rejects_quick_options(assets, tmp_path, relief_exit):
    assert (
        relief_exit(
            ["render", str(assets / "scene.toml"), "--normal-map", str(assets / "n.png"), "-o", str(tmp_path / "x.png")]
        )
        == 2
    )


def test_cli_envmap_writes_six_faces(assets, tmp_path):
    main(
        [
            "envmap",
            str(assets / "scene.toml"),
            "-o",
            str(tmp_path / "cube"),
            "--size",
            "8",
            "--position",
            "0,0,3",
            "--format",
            "png",
        ]
    )
    assert sorted(p.name for p in (tmp_path / "cube").iterdir()) == sorted(
        [f"{s}.png" for s in ("px", "nx", "py", "ny", "pz", "nz")] + ["envmap.json"]
    )
    summary = json.loads((tmp_path / "cube" / "envmap.json").read_text())
    assert summary["position"] == [0.0, 0.0, 3.0] and summary["size"] == 8 and len(summary["files"]) == 6
    assert str(assets / "scene.toml") in summary["inputs"]


def test_cli_render_env_filter_overrides_the_scene(assets, tmp_path, capsys, relief_exit):
    # a full mirror over a bumpy ball reflecting a 2-texel checker: the filter must show in the pixels
    check = ((np.indices((64, 128)).sum(axis=0) // 2) % 2).astype(np.float32)
    save_texture(np.repeat(check[..., None], 3, axis=2), tmp_path / "env.png", bit_depth=16)
    scene = tmp_path / "mirror.toml"
    scene.write_text(
        "[camera.frame]\nwidth = 48\nheight = 48\n\n[[lights]]\nazimuth = 30\nelevation = 45\n\n"
        f'[[objects]]\nmesh = "{assets / "ball.obj"}"\n[objects.material]\nmirror = 1.0\nshading = "bump"\n'
        f'height_map = "{assets / "h.png"}"\nbump_scale = 0.05\n'
        f'environment = {{type = "equirect", path = "{tmp_path / "env.png"}", filter = "mipmap"}}\n'
    )
    images = {}
    for name in ("mipmap", "bilinear"):
        main(["render", str(scene), "--env-filter", name, "-o", str(tmp_path / f"{name}.exr")])
        images[name] = load_texture(tmp_path / f"{name}.exr").data
    capsys.readouterr()
    # the filtered reflection averages the checker: less contrast between neighbouring pixels
    rough = {k: float(np.abs(np.diff(v, axis=1)).mean()) for k, v in images.items()}
    assert rough["mipmap"] < 0.8 * rough["bilinear"], rough
    assert relief_exit(["render", str(scene), "--env-filter", "box", "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "unknown environment filter 'box': use one of bilinear, mipmap" in err
    assert not (tmp_path / "x.png").exists()


# -- QA defects: outputs never overwrite inputs, one-line errors, checked values, the JSON sidecar -------------------


def _snapshot(folder) -> dict:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def test_cli_render_aov_folder_never_overwrites_an_input(assets, tmp_path, relief, one_error_line):
    # the texture is named like a buffer of the AOV folder, which is the texture's own folder
    (tmp_path / "image.png").write_bytes((assets / "h.png").read_bytes())
    (tmp_path / "ball.obj").write_bytes((assets / "ball.obj").read_bytes())
    before = _snapshot(tmp_path)
    code, err = relief(
        [
            "render",
            str(tmp_path / "ball.obj"),
            "--texture",
            str(tmp_path / "image.png"),
            "--aov",
            str(tmp_path),
            "-o",
            str(tmp_path / "r.png"),
            "--width",
            "8",
        ]
    )
    assert code == 2
    one_error_line(err, "is an input")
    assert _snapshot(tmp_path) == before  # nothing replaced, nothing added


def test_cli_envmap_never_overwrites_a_scene_texture(assets, tmp_path, relief, one_error_line):
    (tmp_path / "ball.obj").write_bytes((assets / "ball.obj").read_bytes())
    (tmp_path / "px.png").write_bytes((assets / "h.png").read_bytes())
    (tmp_path / "s.toml").write_text(
        '[camera.frame]\nwidth = 8\nheight = 8\n[[objects]]\nmesh = "ball.obj"\n'
        '[objects.material]\nbase_color = "px.png"\n'
    )
    before = _snapshot(tmp_path)
    code, err = relief(["envmap", str(tmp_path / "s.toml"), "-o", str(tmp_path), "--size", "4", "--format", "png"])
    assert code == 2
    one_error_line(err, "px.png is an input")
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize(
    "where, message",
    [
        (lambda a, t: ["-o", str(t / "x.png"), "--aov", str(a / "ball.obj" / "aov")], "is a file, not a folder"),
        (lambda a, t: ["-o", str(a / "ball.obj" / "x.png")], "is a file, not a folder"),
        (lambda a, t: ["-o", "/proc/reliefkit-test/x.png"], "is not writable"),
    ],
)
def test_cli_render_bad_output_paths_write_nothing(assets, tmp_path, relief, one_error_line, where, message):
    code, err = relief(["render", str(assets / "ball.obj"), "--width", "8", *where(assets, tmp_path)])
    assert code == 2
    one_error_line(err, message)
    assert list(tmp_path.iterdir()) == []


def test_cli_envmap_into_an_existing_file_exits_2(assets, tmp_path, relief, one_error_line):
    (tmp_path / "taken").write_text("x")
    code, err = relief(["envmap", str(assets / "scene.toml"), "-o", str(tmp_path / "taken"), "--size", "4"])
    assert code == 2
    one_error_line(err, "is an existing file")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--fov", "0"], "camera fov is the vertical angle in degrees, in (0, 180); got 0"),
        (["--fov", "nan"], "camera fov must be a finite number, got nan"),
        (["--width", "0"], "image width must be a whole number of pixels in 1..32768, got 0"),
        (["--exposure", "-1"], "exposure must be > 0, got -1"),
        (["--exposure", "nan"], "exposure must be a finite number, got nan"),
        (["--light", "30,nan"], "elevation (degrees) must be a finite number, got nan"),
    ],
)
def test_cli_render_bad_values_exit_2_with_the_right_message(assets, tmp_path, relief, one_error_line, argv, message):
    code, err = relief(["render", str(assets / "ball.obj"), *argv, "-o", str(tmp_path / "x.png")])
    assert code == 2
    one_error_line(err, message)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "text, message",
    [
        (b'[camera]\neye = [0, 0, 5]\n[[objects]]\nmesh = "ball.obj"\n', "[camera] needs target"),
        (b'ambient = "x"\n[[objects]]\nmesh = "ball.obj"\n', "ambient must be a number"),
        (b"objects = 3\n", "objects must be a list of tables"),
        (b'[[objects]]\nmesh = "ball.obj"\n[[lights]]\ncolour = [1, 1, 1]\n', "unknown directional light keys"),
        (b'[[objects]]\nmesh = "ball.obj"\n[camera.frame]\nwidth = 0\n', "camera width must be a whole number"),
        (b'# caf\xe9\n[[objects]]\nmesh = "ball.obj"\n', "is not UTF-8 text"),
    ],
)
def test_cli_render_bad_scene_files_exit_2(assets, tmp_path, relief, one_error_line, text, message):
    scene = tmp_path / "s.toml"
    scene.write_bytes(text.replace(b"ball.obj", str(assets / "ball.obj").encode()))
    code, err = relief(["render", str(scene), "-o", str(tmp_path / "x.png")])
    assert code == 2
    one_error_line(err, message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_cli_render_writes_a_json_sidecar(assets, tmp_path, relief):
    code, _ = relief(
        [
            "render",
            str(assets / "scene.toml"),
            "-o",
            str(tmp_path / "render.png"),
            "--exposure",
            "1.5",
            "--env-filter",
            "bilinear",
        ]
    )
    assert code == 0
    summary = json.loads((tmp_path / "render.json").read_text())
    assert summary["output"] == str(tmp_path / "render.png") and summary["exposure"] == 1.5
    assert summary["camera"]["width"] == 32 and len(summary["lights"]) == 1
    assert str(assets / "scene.toml") in summary["inputs"] and str(assets / "ball.obj") in summary["inputs"]


def test_cli_render_never_writes_the_sidecar_over_its_scene(assets, tmp_path, relief, one_error_line):
    scene = tmp_path / "render.json"
    scene.write_text(
        json.dumps({"objects": [{"mesh": str(assets / "ball.obj")}], "camera": {"frame": {"width": 8, "height": 8}}})
    )
    before = scene.read_bytes()
    code, err = relief(["render", str(scene), "-o", str(tmp_path / "render.png")])
    assert code == 2
    one_error_line(err, "is an input")
    assert scene.read_bytes() == before and not (tmp_path / "render.png").exists()


def test_cli_background_only_render_and_envmap_conversion(tmp_path, assets, relief):
    # an equirect panorama converted to a cube map by hiding every object, and previewed alone
    from reliefkit.render import EquirectMap, envmap_from_dict
    from reliefkit.textures import Texture, texel_centers

    # a smooth sky whose colour is its own direction, (d + 1) / 2: a lookup says which direction it read
    h, w = 32, 64
    grid = EquirectMap(texture=Texture(np.zeros((h, w, 3), np.float32)))
    dirs = grid.uv_to_direction(texel_centers(h, w).reshape(h, w, 2))
    save_texture(((dirs + 1) / 2).astype(np.float32), tmp_path / "sky.exr")
    (tmp_path / "s.toml").write_text(
        f'background = {{type = "equirect", path = "sky.exr", filter = "bilinear"}}\n'
        "[camera]\neye = [3, 0, 0]\ntarget = [4, 0, 0]\nwidth = 8\nheight = 8\n"
        f'[[objects]]\nmesh = "{assets / "ball.obj"}"\nname = "ball"\n'
    )
    code, err = relief(
        [
            "envmap",
            str(tmp_path / "s.toml"),
            "-o",
            str(tmp_path / "cube"),
            "--hide",
            "ball",
            "--size",
            "8",
            "--position",
            "0,0,0",
        ]
    )
    assert code == 0, err
    cube = envmap_from_dict({"type": "cube", "path": "cube", "filter": "bilinear"}, base_dir=tmp_path)
    sky = EquirectMap(texture=load_texture(tmp_path / "sky.exr"), filter="bilinear")
    # cube-face pixel centres: the converted map agrees with the panorama along them
    d = np.array([[1.0, 0.1, 0.05], [-0.2, 1.0, 0.3], [0.1, -0.3, -1.0]])
    np.testing.assert_allclose(cube.lookup(d), sky.lookup(d), atol=0.03)
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(cube.lookup(d), (unit + 1) / 2, atol=0.05)
    code, err = relief(["render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "bg.exr")])
    assert code == 0, err  # the ball is behind the eye: only the background is seen


# -- QA pass 2 -------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("aov", ["a.png", "a.json"])
def test_cli_render_aov_folder_on_the_image_or_its_sidecar_is_refused_before_work(
    assets, tmp_path, relief, one_error_line, aov
):
    code, err = relief(
        [
            "render",
            str(assets / "ball.obj"),
            "-o",
            str(tmp_path / "a.png"),
            "--aov",
            str(tmp_path / aov),
            "--width",
            "8",
        ]
    )
    assert code == 2
    one_error_line(err, "collide")
    assert list(tmp_path.iterdir()) == []


def test_cli_render_output_file_inside_another_output_is_refused(assets, tmp_path, relief, one_error_line):
    # the image would have to be a folder of the AOV folder's own files: aov/image.png/x.png
    code, err = relief(
        [
            "render",
            str(assets / "ball.obj"),
            "-o",
            str(tmp_path / "aov" / "image.png" / "x.png"),
            "--aov",
            str(tmp_path / "aov"),
            "--width",
            "8",
        ]
    )
    assert code == 2
    one_error_line(err, "would have to be the folder of output")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv",
    [
        ["--view", "30,20"],
        ["--fov", "0"],
        ["--up", "z"],
        ["--ground"],
        ["--no-ground"],
        ["--bump-scale", "1"],
        ["--normal-map-y", "opengl"],
    ],
)
def test_cli_render_scene_refuses_every_quick_form_option(assets, tmp_path, relief, one_error_line, argv):
    code, err = relief(["render", str(assets / "scene.toml"), *argv, "-o", str(tmp_path / "x.png")])
    assert code == 2
    one_error_line(err, f"{argv[0]} is for the quick form")
    assert list(tmp_path.iterdir()) == []


def _tagged(path, **tags):
    save_texture(
        np.tile(np.array([0.5, 0.5, 1.0], np.float32), (8, 8, 1)),
        path,
        bit_depth=16,
        metadata={f"reliefkit:{k}": v for k, v in tags.items()},
    )
    return path


@pytest.mark.parametrize(
    "tags, message",
    [({"map": "bump"}, "is a baked bump map"), ({"map": "normal", "normal_space": "object"}, "object-space")],
)
def test_cli_render_refuses_a_map_tagged_as_another_kind(assets, tmp_path, relief, one_error_line, tags, message):
    m = _tagged(tmp_path / "m.png", **tags)
    code, err = relief(
        ["render", str(assets / "ball.obj"), "--normal-map", str(m), "-o", str(tmp_path / "x.png"), "--width", "8"]
    )
    assert code == 2
    one_error_line(err, message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.png"]


def test_cli_render_scene_and_quick_form_both_read_the_y_tag(assets, tmp_path, relief):
    _tagged(tmp_path / "normal.png", map="normal", normal_space="tangent", y="directx")
    (tmp_path / "ball.obj").write_bytes((assets / "ball.obj").read_bytes())
    (tmp_path / "s.toml").write_text(
        '[camera.frame]\nwidth = 8\nheight = 8\n[[objects]]\nmesh = "ball.obj"\n'
        '[objects.material]\nshading = "normal_map"\nnormal_map = "normal.png"\n'
    )
    assert relief(["render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "s.png")])[0] == 0
    assert (
        relief(
            [
                "render",
                str(tmp_path / "ball.obj"),
                "--normal-map",
                str(tmp_path / "normal.png"),
                "-o",
                str(tmp_path / "q.png"),
                "--width",
                "8",
            ]
        )[0]
        == 0
    )
    for name in ("s.json", "q.json"):
        material = json.loads((tmp_path / name).read_text())["scene"]["objects"][0]["material"]
        assert material["normal_map_y"] == "directx"


def test_cli_render_scene_inputs_resolve_only_against_the_scene_folder(assets, tmp_path, relief, monkeypatch):
    (tmp_path / "scn").mkdir()
    (tmp_path / "scn" / "ball.obj").write_bytes((assets / "ball.obj").read_bytes())
    (tmp_path / "scn" / "tex.png").write_bytes((assets / "h.png").read_bytes())
    (tmp_path / "tex.png").write_bytes((assets / "h.png").read_bytes())  # same name in the working folder: unread
    (tmp_path / "scn" / "s.toml").write_text(
        '[camera.frame]\nwidth = 8\nheight = 8\n[[objects]]\nmesh = "ball.obj"\n'
        '[objects.material]\nbase_color = "tex.png"\n'
    )
    monkeypatch.chdir(tmp_path)
    assert relief(["render", "scn/s.toml", "-o", "out.png"])[0] == 0
    inputs = json.loads((tmp_path / "out.json").read_text())["inputs"]
    assert sorted(inputs) == sorted([str(Path("scn") / n) for n in ("ball.obj", "tex.png", "s.toml")])
    # the working folder's tex.png is no input: writing it is allowed (the scene's own tex.png is not)
    assert relief(["render", "scn/s.toml", "-o", "tex.png"])[0] == 0
    code, err = relief(["render", "scn/s.toml", "-o", "scn/tex.png"])
    assert code == 2 and "is an input" in err


def test_cli_render_exposure_scales_every_copy_of_the_image(assets, tmp_path, relief):
    assert (
        relief(
            [
                "render",
                str(assets / "scene.toml"),
                "-o",
                str(tmp_path / "r.exr"),
                "--aov",
                str(tmp_path / "aov"),
                "--exposure",
                "2",
            ]
        )[0]
        == 0
    )
    main_img = load_texture(tmp_path / "r.exr").data
    assert main_img.max() > 0
    np.testing.assert_array_equal(load_texture(tmp_path / "aov" / "image.exr").data, main_img)
    np.testing.assert_array_equal(np.load(tmp_path / "aov" / "image.npy"), main_img)


def test_cli_render_sidecar_records_what_reproduces_the_render(assets, tmp_path, relief):
    assert (
        relief(
            [
                "render",
                str(assets / "ball.obj"),
                "--height",
                str(assets / "h.png"),
                "--bump-scale",
                "0.02",
                "--up",
                "y",
                "--ground",
                "-o",
                str(tmp_path / "q.png"),
                "--width",
                "8",
            ]
        )[0]
        == 0
    )
    scene = json.loads((tmp_path / "q.json").read_text())["scene"]
    material = scene["objects"][0]["material"]
    assert material["shading"] == "bump" and material["bump_scale"] == 0.02
    assert material["height_map"] == str(assets / "h.png") and "normal_map" not in material
    assert scene["up"] == [0.0, 1.0, 0.0] and scene["ambient"] == 0.05
    assert scene["ground"]["normal"] == [0.0, 1.0, 0.0] and {"height", "size"} <= set(scene["ground"])
    # the recorded scene loads back and renders the same image
    from reliefkit.render import Scene, render_files

    d = json.loads((tmp_path / "q.json").read_text())
    back = Scene.from_dict({**d["scene"], "camera": d["camera"], "lights": d["lights"]}, base_dir=d["scene_dir"])
    render_files(back, tmp_path / "back.png")
    np.testing.assert_array_equal(load_texture(tmp_path / "back.png").data, load_texture(tmp_path / "q.png").data)


@pytest.mark.parametrize(
    "name, text",
    [("deep.json", "[" * 100_000 + "]" * 100_000), ("deep.toml", "objects = " + "[" * 100_000 + "]" * 100_000 + "\n")],
    ids=["json", "toml"],
)
def test_cli_render_a_scene_nested_too_deeply_exits_2_in_one_line(tmp_path, relief, one_error_line, name, text):
    (tmp_path / name).write_text(text)
    code, err = relief(["render", str(tmp_path / name), "-o", str(tmp_path / "out.png")])
    assert code == 2
    one_error_line(err, f"scene file {tmp_path / name} is nested too deeply")
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
