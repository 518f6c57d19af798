"""Tiled bakes: tiles stitched into byte-identical maps, row splits, and the checks on tiles."""

from __future__ import annotations

import json
import warnings

from pathlib import Path

import numpy as np
import pytest

from reliefkit import InputError, save_mesh
from reliefkit.bake import BakeSettings, bake, bake_files, bake_tile_files, stitch_tiles, tile_rows
from reliefkit.textures import load_texture

# the requirement of issue 3/6: spot displaced at level 2 (HIGH) onto spot (LOW), 256^2,
# normal + height + bump, padding 4, 2 jittered samples with a fixed seed
OPTIONS = dict(maps="normal,height,bump", size=256, padding=4, samples=2, seed=7, front=0.02, rear=0.02)


@pytest.fixture(scope="module")
def pair(tmp_path_factory, spot, spot_path):
    import skimage.data

    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.textures import Texture

    brick = Texture(skimage.data.brick().astype(np.float32)[..., None] / 255.0)
    high = displace(spot, height=brick, settings=DisplaceSettings(scale=0.01, scheme="midpoint", level=2)).mesh
    d = tmp_path_factory.mktemp("tiles_pair")
    save_mesh(high, d / "high.ply")
    return d / "high.ply", spot_path


def _quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # spot's UVs reach slightly outside [0, 1]: bake warns
        return fn(*args, **kw)


@pytest.fixture(scope="module")
def whole(pair, tmp_path_factory):
    high, low = pair
    out = tmp_path_factory.mktemp("whole")
    return _quiet(bake_files, high, low, out, settings=BakeSettings(**OPTIONS)), out


def _tiles(pair, folder, bands, **options):
    high, low = pair
    paths = []
    for r0, r1 in bands:
        path = folder / f"tile-{r0}-{r1}.npz"
        summary = _quiet(bake_tile_files, high, low, path, rows=(r0, r1), settings=BakeSettings(**(OPTIONS | options)))
        assert summary["rows"] == [r0, r1] and path.is_file()
        json.dumps(summary)  # JSON-ready
        paths.append(path)
    return paths


def test_stitch_tiles_equals_whole_bake_byte_for_byte(pair, whole, tmp_path):
    whole_summary, whole_out = whole
    paths = _tiles(pair, tmp_path / "tiles", tile_rows(256, 3))
    out = tmp_path / "stitched"
    summary = _quiet(stitch_tiles, paths[::-1], pair[1], out, settings=BakeSettings(**OPTIONS))  # any order
    names = sorted(p.name for p in whole_out.iterdir())
    assert sorted(p.name for p in out.iterdir()) == names
    for name in ("normal.png", "bump.png", "coverage.png"):
        assert (out / name).read_bytes() == (whole_out / name).read_bytes(), name
    assert np.array_equal(load_texture(out / "height.exr").data, load_texture(whole_out / "height.exr").data)
    assert set(summary) == set(whole_summary)
    assert summary["encodings"] == whole_summary["encodings"]
    for key in ("rays", "misses", "miss_rate", "ranges", "covered_texels", "uv_overlap_texels", "warnings"):
        assert summary["stats"][key] == whole_summary["stats"][key], key
    assert set(whole_summary["timings"]) <= set(summary["timings"])
    assert json.loads((out / "bake.json").read_text())["stats"]["rays"] == whole_summary["stats"]["rays"]


def test_bake_jittered_samples_do_not_depend_on_the_band_size(spot):
    # per-texel seeding: 16-row bands and one 64-row band draw the same jitter
    settings = dict(maps=("normal", "height", "bump"), size=64, padding=2, samples=4, seed=3)
    whole = _quiet(bake, spot, spot, settings=BakeSettings(**settings))
    banded = _quiet(bake, spot, spot, settings=BakeSettings(**settings, tile=1024))
    for name in settings["maps"]:
        assert np.array_equal(whole.maps[name], banded.maps[name])
    other_seed = _quiet(bake, spot, spot, settings=BakeSettings(**(settings | {"seed": 4})))
    assert not np.array_equal(whole.maps["height"], other_seed.maps["height"])


def test_stitch_tiles_ao_equals_whole_bake(pair, tmp_path):
    # AO's hemisphere rays are hashed per texel sample too
    options = dict(maps="ao,height", size=48, samples=2, ao_rays=4, padding=2)
    high, low = pair
    whole = _quiet(bake_files, high, low, tmp_path / "whole", settings=BakeSettings(**(OPTIONS | options)))
    paths = _tiles(pair, tmp_path / "tiles", tile_rows(48, 2), **options)
    _quiet(stitch_tiles, paths, low, tmp_path / "stitched")  # options may be left out: the tiles have them
    assert (tmp_path / "stitched" / "ao.png").read_bytes() == (tmp_path / "whole" / "ao.png").read_bytes()
    assert whole["stats"]["ranges"]["ao"][0] < 1.0


@pytest.mark.parametrize(("size", "n"), [(256, 3), (10, 3), (7, 7), (8192, 5), (5, 1)])
def test_tile_rows_split_evenly(size, n):
    bands = tile_rows(size, n)
    assert len(bands) == n and bands[0][0] == 0 and bands[-1][1] == size
    assert all(a[1] == b[0] for a, b in zip(bands, bands[1:]))
    heights = [r1 - r0 for r0, r1 in bands]
    assert max(heights) - min(heights) <= 1 and min(heights) >= 1


@pytest.mark.parametrize("n", [0, 11])
def test_tile_rows_rejects_bad_counts(n):
    with pytest.raises(InputError, match="n_tiles must be 1 to 10"):
        tile_rows(10, n)


def test_stitch_tiles_names_gaps_and_overlaps(pair, tmp_path):
    options = dict(size=32, samples=1)
    a, b, c = _tiles(pair, tmp_path, [(0, 10), (8, 20), (20, 32)], **options)
    out = tmp_path / "out"
    with pytest.raises(InputError, match=r"rows \[10, 20\) of the 32-row map are in no tile"):
        stitch_tiles([a, c], pair[1], out)
    with pytest.raises(InputError, match=r"rows \[8, 10\) are in two tiles"):
        stitch_tiles([a, b, c], pair[1], out)
    with pytest.raises(InputError, match=r"rows \[10, 32\) of the 32-row map are in no tile"):
        stitch_tiles([a], pair[1], out)
    assert not out.exists()


def test_stitch_tiles_rejects_contradicting_options_and_foreign_tiles(pair, tmp_path, flat_low):
    options = dict(size=32, samples=1)
    a, b = _tiles(pair, tmp_path, tile_rows(32, 2), **options)
    (c,) = _tiles(pair, tmp_path / "other", [(16, 32)], size=32, samples=1, padding=2)
    out = tmp_path / "out"
    with pytest.raises(InputError, match="options padding differ"):
        stitch_tiles([a, b], pair[1], out, settings=BakeSettings(**(OPTIONS | options | {"padding": 3})))
    with pytest.raises(InputError, match=r"other settings .*\(padding\)"):
        stitch_tiles([a, c], pair[1], out)
    save_mesh(flat_low, tmp_path / "flat.obj")
    with pytest.raises(InputError, match="another LOW"):
        stitch_tiles([a, b], tmp_path / "flat.obj", out)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a readable bake tile"):
        stitch_tiles([a, bad], pair[1], out)
    with pytest.raises(InputError, match="needs at least one tile"):
        stitch_tiles([], pair[1], out)
    assert not out.exists()


def test_bake_tile_files_rejects_bad_rows_before_writing(pair, tmp_path):
    high, low = pair
    for rows in [(0, 0), (-1, 4), (0, 33), (5,)]:
        with pytest.raises(InputError, match="rows must"):
            bake_tile_files(high, low, tmp_path / "t.npz", rows=rows, settings=BakeSettings(size=32))
    assert not any(tmp_path.iterdir())


def test_tile_and_stitch_never_write_over_an_input(pair, tmp_path):
    high, low = pair
    before = (Path(high).read_bytes(), Path(low).read_bytes())
    with pytest.raises(InputError, match="is an input"):
        bake_tile_files(high, low, high, rows=(0, 16), settings=BakeSettings(size=32))
    with pytest.raises(InputError, match="is an input"):
        bake_tile_files(high, low, low, rows=(0, 16), settings=BakeSettings(size=32))
    assert (Path(high).read_bytes(), Path(low).read_bytes()) == before
    paths = _tiles(pair, tmp_path / "tiles", tile_rows(32, 2), size=32)
    with pytest.raises(InputError, match="existing file"):  # a tile given as the output folder
        stitch_tiles(paths, low, paths[0])
    assert paths[0].is_file()


def test_stitch_tiles_hit_nearest_equals_whole_bake(pair, tmp_path):
    # the hit mode is a setting like any other: recorded in the tiles, stitched byte for byte
    options = dict(maps="height,normal", size=48, samples=1, padding=2, hit="nearest")
    high, low = pair
    whole = _quiet(bake_files, high, low, tmp_path / "whole", settings=BakeSettings(**(OPTIONS | options)))
    assert whole["settings"]["hit"] == "nearest"
    paths = _tiles(pair, tmp_path / "tiles", tile_rows(48, 2), **options)
    _quiet(stitch_tiles, paths, low, tmp_path / "stitched")
    assert (tmp_path / "stitched" / "normal.png").read_bytes() == (tmp_path / "whole" / "normal.png").read_bytes()
    assert np.array_equal(
        load_texture(tmp_path / "stitched" / "height.exr").data, load_texture(tmp_path / "whole" / "height.exr").data
    )
    with pytest.raises(InputError, match="hit"):
        _quiet(
            stitch_tiles,
            paths,
            low,
            tmp_path / "other",
            settings=BakeSettings(**(OPTIONS | options | {"hit": "first"})),
        )


def test_stitch_tiles_counts_early_hits_of_every_tile(spot_path, tmp_path):
    # each tile finds its own rays that start inside HIGH; the stitched bake reports them all, as a whole one
    options = dict(maps="height", size=256, padding=0, samples=1, front="1%", rear="1%")
    whole = _quiet(bake_files, spot_path, spot_path, tmp_path / "whole", settings=BakeSettings(**(OPTIONS | options)))
    paths = _tiles((spot_path, spot_path), tmp_path / "tiles", tile_rows(256, 3), **options)
    stitched = _quiet(stitch_tiles, paths, spot_path, tmp_path / "stitched")
    assert stitched["stats"]["early_hit_texels"] == whole["stats"]["early_hit_texels"] == 5
    assert stitched["stats"]["warnings"] == whole["stats"]["warnings"]


def test_batch_tiled_bake_gets_the_jobs_flat_settings(pair, tmp_path):
    # a job spells the settings flat (padding = 2): the tile and stitch tasks get them folded into settings=,
    # so the stitched maps are those of the untiled job (byte for byte) and record the same settings
    from reliefkit.batch import load_jobfile, run_batch

    high, low = pair
    job = (
        f'type = "bake"\nhigh = "{high}"\nlow = "{low}"\nsize = 32\npadding = 2\nmaps = ["height", "bump"]\n'
        'front = "2%"\nrear = "2%"\n'
    )
    path = tmp_path / "jobs.toml"
    path.write_text(f'[[jobs]]\nname = "whole"\n{job}\n[[jobs]]\nname = "tiled"\ntiles = 2\n{job}')
    plan = load_jobfile(path, output=tmp_path / "out")
    results = run_batch(plan, processes=1).results
    assert [r.status for r in results] == ["done", "done"], [r.error for r in results]
    whole, tiled = (plan.output / name for name in ("whole", "tiled"))
    for name in ("height.exr", "bump.png", "coverage.png"):
        assert (tiled / name).read_bytes() == (whole / name).read_bytes(), name
    recorded = [json.loads((folder / "bake.json").read_text())["settings"] for folder in (whole, tiled)]
    assert recorded[0] == recorded[1] and recorded[0]["padding"] == 2 and recorded[0]["size"] == [32, 32]
