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
    with pytest.raises(
        InputError, match=r"brick\.png: normal map has 1 channel; a normal map needs RGB \(3 channels\)"
    ):
        load_normal_map(path)


def test_load_normal_map_gives_the_tagged_convention_and_refuses_other_kinds(tmp_path):
    # one reader for every stage: a bump map or an object-space map given as a normal map is refused by all
    from reliefkit.textures import load_normal_map

    def tagged(name, **tags):
        return save_texture(
            np.full((4, 4, 3), 0.5, np.float32),
            tmp_path / name,
            bit_depth=16,
            metadata={f"reliefkit:{k}": v for k, v in tags.items()},
        )

    texture, convention = load_normal_map(tagged("n.png", map="normal", normal_space="tangent", y="directx"))
    assert texture.shape == (4, 4, 3) and convention == "directx"
    assert load_normal_map(tagged("plain.png"))[1] == "opengl"
    with pytest.raises(InputError, match=r"--normal-map .*bump\.png is a baked bump map \(its reliefkit:map tag\)"):
        load_normal_map(tagged("bump.png", map="bump"), what="--normal-map")
    with pytest.raises(InputError, match="is an object-space normal map"):
        load_normal_map(tagged("object.png", map="normal", normal_space="object"))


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
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "reliefkit.cli",
            "displace",
            str(spot_path),
            "--height",
            str(cut),
            "--level",
            "1",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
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


# -- the pixel limit: read from the header, refused before any pixel is decoded ------------------------------------

from _big_images import big_png as _big_png  # noqa: E402  (tests/textures is on sys.path, as for any test folder)


def test_big_png_helper_makes_a_png_that_decodes():
    import imagecodecs

    assert imagecodecs.png_decode(_big_png(300, 200)).shape == (200, 300)


def test_load_texture_refuses_a_png_declaring_30000_squared_before_decoding(tmp_path, monkeypatch):
    import tracemalloc
    import zlib

    monkeypatch.delenv("RELIEFKIT_MAX_PIXELS", raising=False)
    path = tmp_path / "big.png"
    path.write_bytes(_big_png(30000, 30000))
    assert path.stat().st_size < 900_000
    # the body is real: its first rows inflate to zeros (the whole of it would be 900 MB)
    assert zlib.decompressobj().decompress(path.read_bytes()[41:], 4 * 30001) == bytes(4 * 30001)
    tracemalloc.start()
    try:
        with pytest.raises(InputError) as info:
            load_texture(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert str(info.value) == (
        f"image {path} is 30000 x 30000 = 900.0 Mpx, above the limit of 268.4 Mpx; "
        "set RELIEFKIT_MAX_PIXELS=900000000 to allow it"
    )
    assert peak < 1 << 20  # decoding would take 900 MB for the pixels and 3.35 GiB for the float32 copy


def _declare_size(path, width: int, height: int) -> None:
    """Rewrite, in place, the size a small image file's header declares (its pixels stay as they were)."""
    import io
    import struct

    data = bytearray(path.read_bytes())
    suffix = path.suffix
    if suffix == ".png":  # IHDR after the 8-byte signature, its length and type: width, height
        data[16:24] = struct.pack(">II", width, height)
    elif suffix == ".bmp":  # BITMAPINFOHEADER: int32 width and height at bytes 18 and 22
        data[18:26] = struct.pack("<ii", width, height)
    elif suffix == ".jpg":  # SOF0 marker FFC0: length (2), precision (1), then height, width
        at = data.index(b"\xff\xc0")
        data[at + 5 : at + 9] = struct.pack(">HH", height, width)
    elif suffix == ".tif":  # the first IFD's tags 256 (ImageWidth) and 257 (ImageLength), SHORT or LONG
        (ifd,) = struct.unpack("<I", data[4:8])
        (count,) = struct.unpack("<H", data[ifd : ifd + 2])
        for i in range(count):
            at = ifd + 2 + 12 * i
            tag, kind = struct.unpack("<HH", data[at : at + 4])
            if tag in (256, 257):
                value = width if tag == 256 else height
                data[at + 8 : at + 12] = struct.pack("<HH", value, 0) if kind == 3 else struct.pack("<I", value)
    elif suffix == ".exr":  # attribute dataWindow, type box2i, size 16: xMin, yMin, xMax, yMax
        at = data.index(b"dataWindow\0box2i\0") + len(b"dataWindow\0box2i\0") + 4
        data[at : at + 16] = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    elif suffix == ".npy":  # a header alone, as a file cut after it
        fh = io.BytesIO()
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f4", "fortran_order": False, "shape": (height, width, 3)})
        data = bytearray(fh.getvalue())
    path.write_bytes(bytes(data))


def _small_image(folder, suffix: str, brick):
    """brick, 40 x 30 RGB, saved as ``suffix`` (Pillow writes the JPEG and BMP, which save_texture does not)."""
    image = np.repeat(brick[:30, :40, None], 3, axis=2)
    path = folder / f"brick{suffix}"
    if suffix in (".jpg", ".bmp"):
        from PIL import Image

        Image.fromarray(np.round(image * 255).astype(np.uint8)).save(path)
    else:
        save_texture(image, path)
    return path


FORMATS = [".png", ".tif", ".exr", ".npy", ".jpg", ".bmp"]


@pytest.mark.parametrize("suffix", FORMATS)
def test_image_size_reads_every_format_from_its_header(tmp_path, brick, suffix, monkeypatch):
    from reliefkit.textures import image_size

    monkeypatch.delenv("RELIEFKIT_MAX_PIXELS", raising=False)
    path = _small_image(tmp_path, suffix, brick)
    size = image_size(path)
    assert (size.width, size.height, size.pixels) == (40, 30, 1200)
    assert load_texture(path).shape == (30, 40, 3)
    _declare_size(path, 30000, 30000)
    assert (image_size(path).width, image_size(path).height) == (30000, 30000)
    with pytest.raises(
        InputError,
        match=r"is 30000 x 30000 = 900\.0 Mpx, above the limit of 268\.4 Mpx; "
        r"set RELIEFKIT_MAX_PIXELS=900000000 to allow it$",
    ):
        load_texture(path)


@pytest.mark.parametrize("suffix", FORMATS)
def test_max_pixels_keyword_and_environment_set_the_limit(tmp_path, brick, suffix, monkeypatch):
    path = _small_image(tmp_path, suffix, brick)  # 40 x 30 = 1,200 pixels
    monkeypatch.setenv("RELIEFKIT_MAX_PIXELS", "1199")
    with pytest.raises(
        InputError,
        match=r"is 40 x 30 = 1,200 px, above the limit of 1,199 px; "
        r"set RELIEFKIT_MAX_PIXELS=1200 to allow it",
    ):
        load_texture(path)
    monkeypatch.setenv("RELIEFKIT_MAX_PIXELS", "1200")
    assert load_texture(path).shape == (30, 40, 3)
    # the keyword wins over the environment, both ways
    with pytest.raises(InputError, match=r"above the limit of 1,199 px; pass max_pixels=1200 to allow it"):
        load_texture(path, max_pixels=1199)
    monkeypatch.setenv("RELIEFKIT_MAX_PIXELS", "10")
    assert load_texture(path, max_pixels=1200).shape == (30, 40, 3)


@pytest.mark.parametrize("value", ["lots", "0", "-5", "1.5", "nan"])
def test_a_bad_max_pixels_environment_value_is_refused_naming_it(tmp_path, brick, value, monkeypatch):
    path = _small_image(tmp_path, ".png", brick)
    monkeypatch.setenv("RELIEFKIT_MAX_PIXELS", value)
    with pytest.raises(InputError, match="RELIEFKIT_MAX_PIXELS must be a whole number of pixels >= 1, got"):
        load_texture(path)
    monkeypatch.setenv("RELIEFKIT_MAX_PIXELS", "1e9")
    assert load_texture(path).shape == (30, 40, 3)
    with pytest.raises(InputError, match="max_pixels must be a whole number of pixels >= 1, got True"):
        load_texture(path, max_pixels=True)


def test_pixel_limit_defaults_to_16384_squared(monkeypatch):
    from reliefkit.textures import MAX_PIXELS, pixel_limit

    monkeypatch.delenv("RELIEFKIT_MAX_PIXELS", raising=False)
    assert MAX_PIXELS == pixel_limit() == 16384 * 16384 == 268_435_456
    monkeypatch.setenv("RELIEFKIT_MAX_PIXELS", "1000000000")
    assert pixel_limit() == 1_000_000_000 and pixel_limit(5) == 5


def test_png_text_reads_tags_of_an_image_above_the_limit_without_decoding_it(tmp_path):
    import struct
    import tracemalloc
    import zlib

    from PIL import Image, PngImagePlugin

    from reliefkit.textures import png_text

    # a big normal map's tag must still be found (Pillow's Image.open refuses 900 Mpx outright)
    png = _big_png(30000, 30000)
    body = b"reliefkit:y\0directx"
    tag = struct.pack(">I", len(body)) + b"tEXt" + body + struct.pack(">I", zlib.crc32(b"tEXt" + body))
    (tmp_path / "big.png").write_bytes(png[:33] + tag + png[33:])
    tracemalloc.start()
    try:
        assert png_text(tmp_path / "big.png") == {"reliefkit:y": "directx"}
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20
    # every kind of text chunk reads as Pillow reads it: plain, zlib-compressed, international (both ways)
    info = PngImagePlugin.PngInfo()
    info.add_text("plain", "a")
    info.add_text("zipped", "b" * 500, zip=True)
    info.add_itxt("intl", "caf\u00e9", lang="fr", tkey="Caf\u00e9")
    info.add_itxt("intl-zipped", "\u00fcber" * 100, zip=True)
    Image.fromarray(np.zeros((4, 4), np.uint8)).save(tmp_path / "tags.png", pnginfo=info)
    with Image.open(tmp_path / "tags.png") as im:
        expected = {str(k): str(v) for k, v in im.text.items()}
    assert png_text(tmp_path / "tags.png") == expected and len(expected) == 4


def test_readme_states_the_pixel_limit_and_how_to_raise_it():
    from pathlib import Path

    from reliefkit.textures import MAX_PIXELS, MAX_PIXELS_ENV

    readme = (Path(__file__).parents[2] / "README.md").read_text(encoding="utf-8")
    conventions = readme.split("## Conventions")[1].split("\n## ")[0]
    side = int(MAX_PIXELS**0.5)
    assert f"{side} x {side} pixels ({MAX_PIXELS:,})" in conventions
    assert f"`{MAX_PIXELS_ENV}=N`" in conventions and "max_pixels=N" in conventions
