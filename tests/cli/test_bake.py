"""``relief bake`` through reliefkit.cli.main: files, exit codes, one-line errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from reliefkit import Mesh, save_mesh
from reliefkit.cli import main


@pytest.fixture(scope="module")
def plane_pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli_bake")
    t = np.linspace(0, 1, 9)
    x, y = np.meshgrid(t, t)
    i = np.arange(8 * 9).reshape(8, 9)[:, :8].ravel()
    f = np.concatenate([np.stack([i, i + 1, i + 10], 1), np.stack([i, i + 10, i + 9], 1)])
    flat = np.stack([x.ravel(), y.ravel(), np.zeros(81)], 1)
    bumpy = flat + [0, 0, 0] + np.stack([np.zeros(81), np.zeros(81), 0.02 * np.sin(6 * x.ravel())], 1)
    save_mesh(Mesh(flat, f, flat[:, :2].copy(), f.copy()), d / "low.obj")
    save_mesh(Mesh(bumpy, f), d / "high.obj")
    save_mesh(Mesh(flat, f), d / "nouv.obj")
    return d


def test_bake_cli_writes_outputs(plane_pair, tmp_path, capsys):
    out = tmp_path / "maps"
    main(
        [
            "bake",
            "--high",
            str(plane_pair / "high.obj"),
            "--low",
            str(plane_pair / "low.obj"),
            "--maps",
            "normal,height,bump",
            "--size",
            "32",
            "--front",
            "0.05",
            "--rear",
            "0.05",
            "--padding",
            "2",
            "--gltf",
            str(tmp_path / "low.glb"),
            "-o",
            str(out),
        ]
    )
    sidecar = json.loads((out / "bake.json").read_text())
    assert sidecar["settings"]["maps"] == ["normal", "height", "bump"]
    assert sidecar["settings"]["padding"] == 2
    assert (tmp_path / "low.glb").is_file()
    assert "miss rate 0.00%" in " ".join(capsys.readouterr().err.split())


def test_bake_cli_low_without_uvs_exits_2_with_hint(plane_pair, tmp_path, capsys, relief_exit):
    assert (
        relief_exit(
            [
                "bake",
                "--high",
                str(plane_pair / "high.obj"),
                "--low",
                str(plane_pair / "nouv.obj"),
                "--size",
                "32",
                "-o",
                str(tmp_path / "maps"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "relief unwrap" in err and "Traceback" not in err
    assert not (tmp_path / "maps").exists()


def test_bake_cli_absurd_size_exits_2(plane_pair, tmp_path, capsys, relief_exit):
    assert (
        relief_exit(
            [
                "bake",
                "--high",
                str(plane_pair / "high.obj"),
                "--low",
                str(plane_pair / "low.obj"),
                "--size",
                "999999",
                "-o",
                str(tmp_path / "maps"),
            ]
        )
        == 2
    )
    assert "size must be between" in capsys.readouterr().err


def test_bake_cli_missing_high_exits_2(plane_pair, tmp_path, relief_exit):
    assert (
        relief_exit(
            [
                "bake",
                "--high",
                str(tmp_path / "none.obj"),
                "--low",
                str(plane_pair / "low.obj"),
                "-o",
                str(tmp_path / "maps"),
            ]
        )
        == 2
    )
    assert not (tmp_path / "maps").exists()


def test_bake_cli_hit_nearest_is_recorded(plane_pair, tmp_path):
    out = tmp_path / "maps"
    main(
        [
            "bake",
            "--high",
            str(plane_pair / "high.obj"),
            "--low",
            str(plane_pair / "low.obj"),
            "--maps",
            "height",
            "--size",
            "16",
            "--front",
            "0.05",
            "--rear",
            "0.05",
            "--hit",
            "nearest",
            "-o",
            str(out),
        ]
    )
    assert json.loads((out / "bake.json").read_text())["settings"]["hit"] == "nearest"


def test_bake_cli_unknown_hit_exits_2(plane_pair, tmp_path, capsys, relief_exit):
    assert (
        relief_exit(
            [
                "bake",
                "--high",
                str(plane_pair / "high.obj"),
                "--low",
                str(plane_pair / "low.obj"),
                "--size",
                "16",
                "--hit",
                "last",
                "-o",
                str(tmp_path / "maps"),
            ]
        )
        == 2
    )
    assert "hit must be one of first, nearest" in capsys.readouterr().err
    assert not (tmp_path / "maps").exists()


@pytest.mark.parametrize(
    "args, pattern",
    [
        (["--size", "64.5"], "size must be a whole number, got '64.5'"),
        (["--maps", ""], "no maps given: choose from normal, height"),
    ],
)
def test_bake_cli_bad_size_or_no_maps_is_one_line(plane_pair, tmp_path, relief, one_error_line, args, pattern):
    code, err = relief(
        [
            "bake",
            "--high",
            str(plane_pair / "high.obj"),
            "--low",
            str(plane_pair / "low.obj"),
            *args,
            "-o",
            str(tmp_path / "maps"),
        ]
    )
    assert code == 2
    one_error_line(err, pattern)
    assert not (tmp_path / "maps").exists()


def test_bake_cli_default_size_is_the_documented_2048(plane_pair, tmp_path, monkeypatch, relief_exit):
    # the command and the library had different defaults (2048 and 1024); a 2048^2 bake is slow for a
    # test, so the command's options are caught on their way to the library
    import reliefkit.bake
    from reliefkit import InputError
    from reliefkit.bake import BakeSettings

    seen = {}

    def fake_bake_files(high, low, out, *, cage, gltf, settings, progress):
        seen.update({f.name: getattr(settings, f.name) for f in dataclasses.fields(settings)})
        raise InputError("stop here")

    # the command imports bake_files from reliefkit.bake when it runs (not with its module)
    monkeypatch.setattr(reliefkit.bake, "bake_files", fake_bake_files)
    assert (
        relief_exit(
            [
                "bake",
                "--high",
                str(plane_pair / "high.obj"),
                "--low",
                str(plane_pair / "low.obj"),
                "-o",
                str(tmp_path / "maps"),
            ]
        )
        == 2
    )
    assert BakeSettings(**seen).shape == BakeSettings().shape == (2048, 2048)


def test_bake_cli_front_with_cage_is_refused(plane_pair, tmp_path, relief, one_error_line):
    high, low = plane_pair / "high.obj", plane_pair / "low.obj"
    code, err = relief(
        [
            "bake",
            "--high",
            str(high),
            "--low",
            str(low),
            "--cage",
            str(low),
            "--front",
            "2%",
            "--size",
            "16",
            "-o",
            str(tmp_path / "b"),
        ]
    )
    assert code == 2
    one_error_line(err, "--front is not used with --cage")
    assert not (tmp_path / "b").exists()


def test_bake_cli_options_are_the_settings_rules(plane_pair, tmp_path, capsys, relief_exit, monkeypatch):
    # --size takes HEIGHT,WIDTH as the settings do; the options are listed in panels with units and defaults
    out = tmp_path / "maps"
    main(
        [
            "bake",
            "--high",
            str(plane_pair / "high.obj"),
            "--low",
            str(plane_pair / "low.obj"),
            "--maps",
            "height",
            "--size",
            "16,32",
            "--front",
            "0.05",
            "--rear",
            "0.05",
            "-o",
            str(out),
        ]
    )
    assert json.loads((out / "bake.json").read_text())["settings"]["size"] == [16, 32]
    capsys.readouterr()
    monkeypatch.setenv("COLUMNS", "200")  # one line per option
    assert relief_exit(["bake", "--help"]) == 0
    text = capsys.readouterr().out
    for panel in ("Inputs and outputs", "Maps", "Rays", "Ambient occlusion"):
        assert panel in text, panel
    assert "texels; between 8 and 16384 (default: 2048)" in text
    assert "(default: 1%; not with --cage)" in text
