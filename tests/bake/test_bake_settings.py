"""The one stage shape for bake: BakeSettings' rules, defaults that depend on a cage, the result's timings and summary."""

from __future__ import annotations

import dataclasses
import inspect
import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from reliefkit import InputError, save_mesh
from reliefkit.bake import BakeSettings, BakeWarning, bake, bake_files, bake_tile_files, stitch_tiles


@pytest.fixture(scope="module")
def field_paths(tmp_path_factory, flat_low, field_high):
    d = tmp_path_factory.mktemp("settings_meshes")
    save_mesh(flat_low, d / "low.obj")
    save_mesh(field_high, d / "high.ply")
    return d / "high.ply", d / "low.obj"


def test_bake_settings_import_no_numpy():
    # `relief bake --help` builds its options from the settings: they must load nothing heavy
    code = (
        "import sys\n"
        "from reliefkit.bake import BakeSettings\n"
        "BakeSettings(maps='normal,ao', size='64,128', front='2%').to_dict()\n"
        "print('numpy' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


@pytest.mark.parametrize(
    "maps, expected",
    [
        ("normal,height", ("normal", "height")),
        (" Normal , ao,normal,coverage", ("normal", "ao")),  # any case, once each, coverage always made
        (["height", "bump"], ("height", "bump")),
    ],
)
def test_bake_settings_maps_as_text_or_list(maps, expected):
    assert BakeSettings(maps=maps).maps == expected


@pytest.mark.parametrize(
    "size, shape", [(64, (64, 64)), ("64,128", (64, 128)), ([32, 16], (32, 16)), (np.int64(48), (48, 48))]
)
def test_bake_settings_size_is_n_or_height_width(size, shape):
    assert BakeSettings(size=size).shape == shape


@pytest.mark.parametrize(
    "options, message",
    [
        ({"size": (8, 16, 32)}, "size must be one value or 2 separated by commas"),
        ({"size": "64,x"}, "size must be a whole number, got 'x'"),
        ({"size": 4}, "size must be between 8 and 16384"),
        ({"seed": -1}, "seed must be >= 0"),
        ({"rear": "-1%"}, "rear must be a length >= 0"),
        ({"miss": "skip"}, "miss must be one of closest, mark, got 'skip'"),
        ({"maps": (1,)}, "maps must be names separated by commas"),
    ],
)
def test_bake_settings_refuse_naming_the_field(options, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        BakeSettings(**options)


def test_bake_settings_front_depends_on_the_cage():
    assert BakeSettings().front is None
    assert BakeSettings().for_cage(False).front == "1%"
    assert BakeSettings(front=0.02).for_cage(False).front == 0.02
    assert BakeSettings().for_cage(True).front is None
    with pytest.raises(InputError, match="--front is not used with --cage"):
        BakeSettings(front="2%").for_cage(True)


def test_bake_settings_are_optional_everywhere():
    for func in (bake, bake_files, bake_tile_files, stitch_tiles):
        param = inspect.signature(func).parameters["settings"]
        assert param.kind is param.KEYWORD_ONLY and param.default in (None, BakeSettings()), func.__name__
    assert inspect.signature(bake).parameters["settings"].default == BakeSettings()


def test_bake_result_has_settings_timings_and_a_json_summary(field_high, flat_low):
    # the default front (1% of LOW's diagonal, 0.014) is below the field's crests (0.03): reported
    with pytest.warns(BakeWarning, match="at an end of the ray window"):
        result = bake(field_high, flat_low, settings=BakeSettings(maps=("height", "normal"), size=32, rear=0.05))
    assert result.settings.front == "1%"  # the default filled in
    assert result.settings == BakeSettings(maps=("height", "normal"), size=32, front="1%", rear=0.05)
    assert {"scene", "probe", "raster", "rays", "shade", "maps", "padding", "total"} <= set(result.timings)
    assert all(isinstance(v, float) for v in result.timings.values())
    assert "timings" not in result.stats
    summary = result.summary()
    assert json.loads(json.dumps(summary)) == summary  # plain JSON, no numpy scalars
    assert summary["stage"] == "bake" and summary["settings"] == result.settings.to_dict()
    assert summary["timings"] == result.timings and summary["stats"]["rays"] == result.stats["rays"]


def test_bake_with_a_cage_and_a_front_is_refused(field_high, flat_low):
    cage = flat_low.replace(vertices=flat_low.vertices + [0.0, 0.0, 0.05])
    with pytest.raises(InputError, match="--front is not used with --cage"):
        bake(field_high, flat_low, cage=cage, settings=BakeSettings(size=16, front=0.05))
    result = bake(field_high, flat_low, cage=cage, settings=BakeSettings(maps=("height",), size=16, rear=0.05))
    assert result.settings.front is None and result.stats["front"] is None


def test_bake_files_without_settings_bakes_the_defaults(field_paths, tmp_path, monkeypatch):
    # a 2048^2 bake is slow for a test: the settings are caught on their way to the baker
    from reliefkit.bake import _files

    seen = {}

    def fake_bake(high, low, *, settings, cage, progress):
        seen["settings"] = settings
        raise InputError("stop here")

    monkeypatch.setattr(_files, "bake", fake_bake)
    high, low = field_paths
    with pytest.raises(InputError, match="stop here"):
        bake_files(high, low, tmp_path / "out")
    assert seen["settings"] == BakeSettings().for_cage(False)


def test_bake_tile_and_stitch_take_the_same_settings_object(field_paths, tmp_path):
    high, low = field_paths
    settings = BakeSettings(maps=("height", "bump"), size=32, front=0.05, rear=0.05, padding=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        whole = bake_files(high, low, tmp_path / "whole", settings=settings)
        tiles = [tmp_path / "t0.npz", tmp_path / "t1.npz"]
        for path, rows in zip(tiles, [(0, 16), (16, 32)]):
            bake_tile_files(high, low, path, rows=rows, settings=settings)
        stitched = stitch_tiles(tiles, low, tmp_path / "stitched", settings=settings)
    assert stitched["settings"] == whole["settings"] == settings.to_dict()
    assert set(stitched["timings"]) >= {"stitch", "load", "write", "total"}
    assert (tmp_path / "whole" / "bump.png").read_bytes() == (tmp_path / "stitched" / "bump.png").read_bytes()
    with pytest.raises(InputError, match="options padding differ"):
        stitch_tiles(tiles, low, tmp_path / "other", settings=dataclasses.replace(settings, padding=3))
