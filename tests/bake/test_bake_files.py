"""bake_files: the files written, their encodings and metadata, glTF export, nothing on bad input."""

from __future__ import annotations

import json
import struct
import warnings

import numpy as np
import pytest

from reliefkit import InputError, save_mesh
from reliefkit.bake import BakeSettings, BakeWarning, bake, bake_files
from reliefkit.textures import load_texture


@pytest.fixture(scope="module")
def field_paths(tmp_path_factory, flat_low, field_high):
    d = tmp_path_factory.mktemp("meshes")
    save_mesh(flat_low, d / "low.obj")
    save_mesh(field_high, d / "high.ply")
    return d / "high.ply", d / "low.obj"


def _png_chunks(path):
    data = path.read_bytes()
    pos, chunks = 8, {}
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos : pos + 8])
        chunks.setdefault(kind.decode(), []).append(data[pos + 8 : pos + 8 + n])
        pos += 12 + n
    return chunks


def test_bake_files_writes_maps_and_sidecar(field_paths, tmp_path):
    high, low = field_paths
    out = tmp_path / "out"
    summary = bake_files(
        high, low, out, settings=BakeSettings(maps="normal,height,bump,ao", size=32, front=0.05, rear=0.05, ao_rays=4)
    )
    names = sorted(p.name for p in out.iterdir())
    assert names == ["ao.png", "bake.json", "bump.png", "coverage.png", "height.exr", "normal.png"]
    sidecar = json.loads((out / "bake.json").read_text())
    assert sidecar == json.loads(json.dumps(summary))
    assert sidecar["settings"]["size"] == [32, 32] and sidecar["stats"]["miss_rate"] == 0.0
    assert {"raster", "rays", "total", "write", "load"} <= set(sidecar["timings"])
    for name in ("normal.png", "bump.png", "ao.png"):
        chunks = _png_chunks(out / name)
        ihdr = chunks["IHDR"][0]
        assert ihdr[8] == 16  # bit depth
        assert not {"sRGB", "gAMA", "iCCP", "cHRM"} & set(chunks)  # never colour-tagged


def test_bake_files_maps_decode_to_the_library_result(field_paths, flat_low, field_high, tmp_path):
    high, low = field_paths
    out = tmp_path / "out"
    summary = bake_files(
        high,
        low,
        out,
        settings=BakeSettings(maps=("normal", "height", "bump"), size=32, front=0.05, rear=0.05, height_format="png"),
    )
    direct = bake(
        field_high, flat_low, settings=BakeSettings(maps=("normal", "height", "bump"), size=32, front=0.05, rear=0.05)
    )
    enc = summary["encodings"]
    h = load_texture(out / "height.png").data[..., 0]
    decoded = enc["height"]["scale"] * (h - enc["height"]["midlevel"])
    step = enc["height"]["scale"] / 65535
    assert np.abs(decoded - direct.maps["height"][..., 0]).max() <= step
    b = load_texture(out / "bump.png").data[..., :2]
    bump = (b - 0.5) * 2 * enc["bump"]["bump_scale"]
    assert np.abs(bump - direct.maps["bump"]).max() <= 2 * enc["bump"]["bump_scale"] / 65535
    n = load_texture(out / "normal.png").data
    assert np.abs(n - direct.maps["normal"]).max() <= 1 / 65535
    chunks = _png_chunks(out / "height.png")
    text = dict(c.split(b"\0", 1) for c in chunks["tEXt"])
    assert float(text[b"reliefkit:scale"]) == pytest.approx(enc["height"]["scale"])


def test_bake_files_height_exr_round_trips_floats(field_paths, tmp_path):
    high, low = field_paths
    out = tmp_path / "out"
    bake_files(high, low, out, settings=BakeSettings(maps="height", size=16, front=0.05, rear=0.05))
    exr = load_texture(out / "height.exr")
    assert exr.bit_depth == 32
    assert (out / "height.exr").read_bytes()[:4] == b"\x76\x2f\x31\x01"  # OpenEXR magic, not TIFF
    assert exr.data.min() < -0.01 and exr.data.max() > 0.01


def test_bake_files_gltf_loads_back_with_tangents(tmp_path, spot_path, spot):
    import trimesh

    glb = tmp_path / "spot.glb"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # spot's UVs reach slightly outside [0, 1]
        bake_files(spot_path, spot_path, tmp_path / "out", gltf=glb, settings=BakeSettings(maps="normal", size=64))
    raw = glb.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20 : 20 + n])
    prim = doc["meshes"][0]["primitives"][0]
    assert {"POSITION", "NORMAL", "TEXCOORD_0", "TANGENT"} <= set(prim["attributes"])
    assert doc["accessors"][prim["attributes"]["TANGENT"]]["type"] == "VEC4"
    assert "normalTexture" in doc["materials"][0]
    scene = trimesh.load(glb)
    mesh = next(iter(scene.geometry.values()))
    assert len(mesh.faces) == spot.n_faces
    assert mesh.visual.material.normalTexture.size == (64, 64)


def test_bake_files_gltf_needs_tangent_normals(field_paths, tmp_path):
    high, low = field_paths
    with pytest.raises(InputError, match="tangent-space normal map"):
        bake_files(
            high,
            low,
            tmp_path / "out",
            gltf=tmp_path / "x.glb",
            settings=BakeSettings(maps="normal", normal_space="object"),
        )
    assert not (tmp_path / "out").exists()


def test_bake_files_writes_nothing_on_bad_input(field_paths, tmp_path, spot_path):
    high, low = field_paths
    out = tmp_path / "out"
    with pytest.raises(InputError, match="unknown map"):
        bake_files(high, low, out, settings=BakeSettings(maps="normal,gloss"))
    with pytest.raises(InputError, match="size must be between"):
        bake_files(high, low, out, settings=BakeSettings(size=10**6))
    with pytest.raises(InputError, match="miss HIGH"):
        bake_files(spot_path, low, out, settings=BakeSettings(size=16, front=0.001, rear=0.001))
    with pytest.raises(InputError, match="not found"):
        bake_files(tmp_path / "nope.obj", low, out)
    assert not out.exists() or not any(out.iterdir())


def test_bake_files_flat_bake_writes_mid_level_height_and_bump(spot_path, tmp_path):
    # a self-bake's heights are float noise (+-1e-7): stretched to 0..1 they looked like relief
    import imagecodecs

    with pytest.warns(BakeWarning, match="outside the"):
        summary = bake_files(
            spot_path,
            spot_path,
            tmp_path / "out",
            settings=BakeSettings(maps="height,bump", size=32, hit="nearest", height_format="png", padding=2),
        )
    for name, channels in (("height", 1), ("bump", 3)):
        png = imagecodecs.png_decode((tmp_path / "out" / f"{name}.png").read_bytes())
        assert png.dtype == np.uint16 and np.unique(png).tolist() == [32768], name  # 0.5 in 16 bits
        enc = summary["encodings"][name]
        assert enc["flat"] is True
        lo, hi = summary["stats"]["ranges"][name]
        assert enc["range"][0] <= lo <= hi <= enc["range"][1] and hi - lo > 0  # the true range, kept
    assert summary["encodings"]["height"]["scale"] > 0
    # decoding the flat map gives h = 0 everywhere, whatever the scale
    assert summary["stats"]["low"]["diagonal"] == pytest.approx(2.588, abs=1e-3)


def test_bake_files_real_relief_is_not_flat(field_paths, tmp_path):
    high, low = field_paths
    summary = bake_files(
        high,
        low,
        tmp_path / "out",
        settings=BakeSettings(maps="height,bump", size=32, front=0.05, rear=0.05, height_format="png"),
    )
    assert summary["encodings"]["height"]["flat"] is False and summary["encodings"]["bump"]["flat"] is False
    h = load_texture(tmp_path / "out" / "height.png").data
    assert h.max() - h.min() > 0.9  # the full range, as before


def test_bake_files_records_absolute_input_paths(field_paths, tmp_path, monkeypatch):
    high, low = field_paths
    monkeypatch.chdir(high.parent)
    summary = bake_files(
        high.name, low.name, tmp_path / "out", settings=BakeSettings(maps="height", size=16, front=0.05, rear=0.05)
    )
    on_disk = json.loads((tmp_path / "out" / "bake.json").read_text())
    assert on_disk["inputs"] == summary["inputs"] == {"high": str(high), "low": str(low), "cage": None}


def test_bake_files_with_cage_records_the_cage_not_front(field_paths, tmp_path, flat_low):
    high, low = field_paths
    cage = tmp_path / "cage.obj"
    save_mesh(flat_low.replace(vertices=flat_low.vertices + [0.0, 0.0, 0.05]), cage)
    summary = bake_files(
        high, low, tmp_path / "out", cage=cage, settings=BakeSettings(maps="height", size=16, rear=0.05)
    )
    on_disk = json.loads((tmp_path / "out" / "bake.json").read_text())
    for doc in (summary, on_disk):
        assert doc["settings"]["front"] is None and doc["stats"]["front"] is None  # front was not used
        assert doc["settings"]["rear"] == 0.05 and doc["stats"]["rear"] == 0.05  # rear was
        assert doc["inputs"]["cage"] == str(cage)
        dist = doc["stats"]["cage"]
        assert dist["front_min"] == pytest.approx(0.05) and dist["front_max"] == pytest.approx(0.05)


def test_export_gltf_refuses_a_grey_normal_map(flat_low, tmp_path):
    from reliefkit.bake import export_gltf
    from reliefkit.mesh import tangents

    with pytest.raises(InputError, match="normal map has 1 channel; a normal map needs RGB"):
        export_gltf(flat_low, np.full((8, 8, 1), 0.5, np.float32), tangents(flat_low), tmp_path / "x.glb")
    assert not (tmp_path / "x.glb").exists()
