"""``relief render`` and ``relief envmap`` through the real entry point."""

from __future__ import annotations

import json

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
        '[camera.frame]\nwidth = 32\nheight = 32\n\n[[lights]]\nazimuth = 30\nelevation = 45\n\n'
        '[[objects]]\nmesh = "ball.obj"\nname = "ball"\n[objects.material]\nmirror = 0.3\n\n[ground]\n')
    return folder


def test_cli_render_scene_with_aovs(assets, tmp_path, capsys):
    main(["render", str(assets / "scene.toml"), "-o", str(tmp_path / "out.png"), "--aov", str(tmp_path / "aov"),
          "--supersample", "2"])
    assert load_texture(tmp_path / "out.png").shape == (32, 32, 3)
    index = json.loads((tmp_path / "aov" / "aovs.json").read_text())
    assert index["info"]["supersample"] == 2
    assert "out.png" in capsys.readouterr().err.replace("\n", "")


@pytest.mark.parametrize("maps", [["--normal-map", "n.png"], ["--height", "h.png", "--bump-scale", "0.02"], [],
                                  ["--texture", "h.png"]])
def test_cli_render_quick_form(assets, tmp_path, maps):
    args = [a if not a.endswith(".png") else str(assets / a) for a in maps]
    main(["render", str(assets / "ball.obj"), *args, "--light", "30,45", "--light", "120,10", "--width", "24",
          "--up", "z", "--ground", "-o", str(tmp_path / "q.exr")])
    img = load_texture(tmp_path / "q.exr")
    assert img.shape == (24, 24, 3) and img.bit_depth == 32


def test_cli_render_missing_map_exits_2(assets, tmp_path, capsys, relief_exit):
    code = relief_exit(["render", str(assets / "ball.obj"), "--normal-map", str(assets / "none.png"), "-o",
                 str(tmp_path / "x.png")])
    assert code == 2
    err = capsys.readouterr().err
    assert "not found" in err and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("argv, message", [
    (["--light", "30"], "--light takes 2"),
    (["--up", "w"], "--up must be"),
])
def test_cli_render_bad_options_exit_2(assets, tmp_path, capsys, argv, message, relief_exit):
    assert relief_exit(["render", str(assets / "ball.obj"), *argv, "-o", str(tmp_path / "x.png")]) == 2
    assert message in capsys.readouterr().err


def test_cli_render_scene_rejects_quick_options(assets, tmp_path, relief_exit):
    assert relief_exit(["render", str(assets / "scene.toml"), "--normal-map", str(assets / "n.png"),
                 "-o", str(tmp_path / "x.png")]) == 2


def test_cli_envmap_writes_six_faces(assets, tmp_path):
    main(["envmap", str(assets / "scene.toml"), "-o", str(tmp_path / "cube"), "--size", "8", "--position", "0,0,3",
          "--format", "png"])
    assert sorted(p.name for p in (tmp_path / "cube").iterdir()) == sorted(
        f"{s}.png" for s in ("px", "nx", "py", "ny", "pz", "nz"))


def test_cli_render_env_filter_overrides_the_scene(assets, tmp_path, capsys, relief_exit):
    # a full mirror over a bumpy ball reflecting a 2-texel checker: the filter must show in the pixels
    check = ((np.indices((64, 128)).sum(axis=0) // 2) % 2).astype(np.float32)
    save_texture(np.repeat(check[..., None], 3, axis=2), tmp_path / "env.png", bit_depth=16)
    scene = tmp_path / "mirror.toml"
    scene.write_text(
        '[camera.frame]\nwidth = 48\nheight = 48\n\n[[lights]]\nazimuth = 30\nelevation = 45\n\n'
        f'[[objects]]\nmesh = "{assets / "ball.obj"}"\n[objects.material]\nmirror = 1.0\nshading = "bump"\n'
        f'height_map = "{assets / "h.png"}"\nbump_scale = 0.05\n'
        f'environment = {{type = "equirect", path = "{tmp_path / "env.png"}", filter = "mipmap"}}\n')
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
