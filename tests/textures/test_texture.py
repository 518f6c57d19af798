"""Tests for the Texture type and image file I/O (reliefkit.textures._texture)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.textures import Texture, as_texture, load_texture, save_texture


def _ints(rng, shape, bits):
    return rng.integers(0, 1 << bits, size=shape).astype(np.uint8 if bits == 8 else np.uint16)


@pytest.mark.parametrize("suffix", [".png", ".tif"])
@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_save_texture_integer_round_trip_exact(tmp_path, rng, suffix, bits, channels):
    tex = as_texture(_ints(rng, (13, 17, channels), bits))
    assert tex.bit_depth == bits
    back = load_texture(save_texture(tex, tmp_path / f"img{suffix}"))
    assert back.bit_depth == bits and back.shape == (13, 17, channels)
    np.testing.assert_array_equal(back.data, tex.data)


def test_save_texture_png16_rgb_is_real_16_bit(tmp_path, rng):
    import imagecodecs

    data = _ints(rng, (9, 11, 3), 16)
    path = save_texture(as_texture(data), tmp_path / "rgb16.png")
    raw = path.read_bytes()
    # IHDR: bit depth at byte 24, colour type at 25 (2 = truecolour) -- PNG spec, section 11.2.2
    assert raw[:8] == b"\x89PNG\r\n\x1a\n" and raw[24] == 16 and raw[25] == 2
    np.testing.assert_array_equal(imagecodecs.png_decode(raw), data)


def test_save_texture_brick_png_round_trip(brick, tmp_path):
    back = load_texture(save_texture(as_texture((brick * 255).round().astype(np.uint8)), tmp_path / "brick.png"))
    np.testing.assert_array_equal(back.data[:, :, 0], brick)


@pytest.mark.parametrize("bits", [8, 16])
def test_save_texture_quantisation_within_half_step(tmp_path, rng, bits):
    data = rng.random((20, 20, 3)).astype(np.float32)
    back = load_texture(save_texture(data, tmp_path / "q.png", bit_depth=bits))
    assert np.abs(back.data - data).max() <= 0.5 / ((1 << bits) - 1) + 1e-7


@pytest.mark.parametrize("suffix", [".exr", ".npy", ".tif"])
@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_save_texture_float_round_trip_exact(tmp_path, rng, suffix, channels):
    # float data outside [0, 1] (a signed height map) must survive unchanged
    data = (rng.random((8, 10, channels)) * 4 - 2).astype(np.float32)
    back = load_texture(save_texture(data, tmp_path / f"f{suffix}", bit_depth=32))
    assert back.bit_depth == 32 and back.shape == (8, 10, channels)
    np.testing.assert_array_equal(back.data, data)


def test_save_texture_exr_is_openexr(tmp_path, rng):
    path = save_texture(rng.random((4, 4, 1)).astype(np.float32), tmp_path / "h.exr")
    assert path.read_bytes()[:4] == b"\x76\x2f\x31\x01"  # OpenEXR magic number


def test_save_texture_metadata_kept(tmp_path, rng):
    import OpenEXR
    import tifffile
    from PIL import Image

    meta = {"height_min": "-0.25", "height_max": "1.5"}
    data = rng.random((6, 6, 1)).astype(np.float32)
    with Image.open(save_texture(data, tmp_path / "m.png", bit_depth=16, metadata=meta)) as im:
        assert im.text == meta
    with OpenEXR.File(str(save_texture(data, tmp_path / "m.exr", metadata=meta))) as f:
        assert {k: f.header()[k] for k in meta} == meta
    with tifffile.TiffFile(save_texture(data, tmp_path / "m.tif", metadata=meta)) as tif:
        assert {k: v for k, v in json.loads(tif.pages[0].description).items() if k in meta} == meta
    # the pixels are untouched by the text chunks
    np.testing.assert_allclose(load_texture(tmp_path / "m.png").data, data, atol=0.5 / 65535)


def test_save_texture_default_bit_depth_follows_source(tmp_path, rng):
    tex16 = as_texture(_ints(rng, (4, 4, 3), 16))
    assert load_texture(save_texture(tex16, tmp_path / "a.png")).bit_depth == 16
    tex_float = Texture(rng.random((4, 4, 1)).astype(np.float32), 32)
    assert load_texture(save_texture(tex_float, tmp_path / "b.png")).bit_depth == 16  # PNG cannot hold float


def test_load_texture_jpeg(tmp_path):
    from PIL import Image

    Image.fromarray(np.full((8, 8, 3), 200, dtype=np.uint8)).save(tmp_path / "c.jpg", quality=95)
    tex = load_texture(tmp_path / "c.jpg")
    assert tex.bit_depth == 8 and tex.shape == (8, 8, 3)
    np.testing.assert_allclose(tex.data, 200 / 255, atol=2 / 255)


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("missing.png", None, "not found"),
        ("corrupt.png", b"\x89PNG\r\n\x1a\nthis is not a png", "cannot read image"),
        ("corrupt.exr", b"\x76\x2f\x31\x01broken", "cannot read image"),
        ("image.gif", b"GIF89a", "unsupported image format"),
    ],
)
def test_load_texture_bad_file_raises(tmp_path, name, content, match):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=match):
        load_texture(path)


def test_save_texture_bad_request_writes_nothing(tmp_path):
    data = np.zeros((4, 4), dtype=np.float32)
    with pytest.raises(InputError, match="PNG holds 8 or 16"):
        save_texture(data, tmp_path / "x.png", bit_depth=32)
    with pytest.raises(InputError, match="cannot write images"):
        save_texture(data, tmp_path / "x.gif")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("data", [np.zeros((4, 4, 5)), np.zeros((0, 4)), np.full((2, 2), np.nan), np.zeros(4)])
def test_texture_bad_data_raises(data):
    with pytest.raises(InputError):
        Texture(data)


def test_texture_bad_bit_depth_raises():
    with pytest.raises(InputError, match="bit_depth"):
        Texture(np.zeros((2, 2)), 12)


def test_as_texture_scales_integers():
    assert as_texture(np.array([[255]], dtype=np.uint8)).data[0, 0, 0] == 1.0
    assert as_texture(np.array([[65535]], dtype=np.uint16)).data[0, 0, 0] == 1.0
    assert as_texture(np.array([[True]])).data[0, 0, 0] == 1.0


def test_texture_luminance_and_channel(rng):
    data = rng.random((3, 3, 4)).astype(np.float32)
    tex = Texture(data)
    # Rec. 709 luma weights
    np.testing.assert_allclose(tex.luminance().data[:, :, 0], data[:, :, :3] @ [0.2126, 0.7152, 0.0722], rtol=1e-6)
    np.testing.assert_array_equal(tex.channel(2).data[:, :, 0], data[:, :, 2])
    assert (tex.height, tex.width, tex.channels) == (3, 3, 4)


def test_load_texture_nan_names_the_file(tmp_path):
    # the bad value was reported without the file: with several maps the user could not tell which one
    path = tmp_path / "hnan.npy"
    np.save(path, np.array([[0.1, np.nan], [0.2, 0.3]], np.float32))
    with pytest.raises(InputError, match=r"hnan\.npy: texture contains 1 NaN or infinite value"):
        load_texture(path)


def test_load_normal_map_refuses_a_grey_image_naming_it(tmp_path):
    from reliefkit.textures import load_normal_map

    path = save_texture(np.full((6, 5), 0.5, np.float32), tmp_path / "brick.png", bit_depth=8)
    with pytest.raises(InputError, match=r"brick\.png: normal map has 1 channel; a normal map needs RGB \(3 channels\)"):
        load_normal_map(path)


def test_check_normal_map_passes_rgb_rgba_and_none():
    from reliefkit.textures import check_normal_map

    assert check_normal_map(None, "x.png") is None
    for channels in (3, 4):
        tex = Texture(np.full((2, 2, channels), 0.5, np.float32))
        assert check_normal_map(tex, "n.png") is tex
    with pytest.raises(InputError, match="^normal map has 2 channels"):
        check_normal_map(Texture(np.zeros((2, 2, 2), np.float32)))


def test_load_texture_truncated_exr_is_one_error_line(tmp_path, spot_path):
    # OpenEXR's C library prints its own errors to fds 1 and 2; they must end up in our one line, not beside it
    import subprocess
    import sys

    import OpenEXR

    path = save_texture(np.linspace(0, 1, 96 * 64 * 3, dtype=np.float32).reshape(96, 64, 3), tmp_path / "full.exr")
    with OpenEXR.File(str(path)) as f:  # the complete file reads back: the truncation below is what breaks it
        assert f.channels()
    raw = path.read_bytes()
    cut = tmp_path / "cut.exr"
    cut.write_bytes(raw[: len(raw) * 2 // 3])  # into the pixel data: the header and chunk table are intact
    out = tmp_path / "d.ply"
    proc = subprocess.run([sys.executable, "-m", "reliefkit.cli", "displace", str(spot_path), "--height", str(cut),
                           "--level", "1", "-o", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and proc.stderr.endswith("\n"), proc.stderr
    assert lines[0].startswith(f"relief: error: cannot read image {cut}: OpenEXR:")
    assert "EXR_ERR" in lines[0] and "is the file complete?" in lines[0]
    assert not out.exists()
    # in-process: the same message, and fds 1 and 2 are back where they were
    import os

    before = [(os.fstat(fd).st_dev, os.fstat(fd).st_ino) for fd in (1, 2)]
    with pytest.raises(InputError, match=r"cut\.exr: OpenEXR: .*is the file complete\?"):
        load_texture(cut)
    assert [(os.fstat(fd).st_dev, os.fstat(fd).st_ino) for fd in (1, 2)] == before
    assert load_texture(path).shape == (96, 64, 3)
