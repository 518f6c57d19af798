"""The :class:`Texture` type and image file I/O.

Conventions (docs/conventions.md):

- Pixel data is float32 of shape (H, W, C), C in {1, 2, 3, 4}; integer files are
  scaled to [0, 1]; float files (EXR, .npy, float TIFF) keep their values.
- Row 0 is the *top* of the image. Texel (r, c) has its centre at
  ``u = (c + 0.5) / W``, ``v = 1 - (r + 0.5) / H`` (UV origin bottom-left, v up).
- The source bit depth (8, 16 or 32 for float) is remembered, so writing back
  loses nothing. Data maps are linear; nothing is ever sRGB-tagged.

Writers: PNG through imagecodecs (Pillow cannot write 16-bit RGB), TIFF through
tifffile, EXR through the OpenEXR bindings (a real EXR, not TIFF data with an
.exr name), .npy through numpy.

Readers refuse an image above a pixel limit (:data:`MAX_PIXELS`, raised or
lowered by ``load_texture(max_pixels=)`` or the environment variable
:data:`MAX_PIXELS_ENV`) from its header (:func:`image_size`), before any pixel
is decoded: a small compressed file can declare billions of pixels.
"""

from __future__ import annotations

import math
import os
import struct
import sys
import tempfile
import threading
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from .._choices import NORMAL_MAP_Y, TEXTURE_SUFFIXES  # declared once, numpy-free; TEXTURE_SUFFIXES re-exported
from ..errors import InputError

__all__ = [
    "Texture",
    "load_texture",
    "load_normal_map",
    "check_normal_map",
    "save_texture",
    "as_texture",
    "png_text",
    "png_add_text",
    "normal_map_convention",
    "TEXTURE_SUFFIXES",
    "MAX_PIXELS",
    "MAX_PIXELS_ENV",
    "ImageSize",
    "image_size",
    "pixel_limit",
]


#: Most pixels :func:`load_texture` reads by default: 16384 x 16384 = 268,435,456 (as float32 RGBA, 4 GiB).
MAX_PIXELS = 16384 * 16384

#: The environment variable that sets the pixel limit where no ``max_pixels`` is passed, so that CLI
#: commands and batch workers (which inherit the environment) read larger images: a whole number of pixels.
MAX_PIXELS_ENV = "RELIEFKIT_MAX_PIXELS"

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True, eq=False)
class Texture:
    """An image used as a texture or data map.

    Parameters
    ----------
    data : ndarray of shape (H, W, C), float32
        Values, [0, 1] for images read from integer files. Row 0 is the top.
    bit_depth : int
        8 or 16 for integer sources, 32 for float sources.
    """

    data: np.ndarray
    bit_depth: int = 32

    def __post_init__(self) -> None:
        d = np.asarray(self.data)
        if d.ndim == 2:
            d = d[:, :, None]
        if d.ndim != 3 or d.shape[2] not in (1, 2, 3, 4):
            raise InputError(f"texture data must have shape (H, W) or (H, W, C) with C in 1..4, got {d.shape}")
        if d.shape[0] < 1 or d.shape[1] < 1:
            raise InputError(f"texture is empty: shape {d.shape}")
        d = np.ascontiguousarray(d, dtype=np.float32)
        finite = np.isfinite(d)
        if not finite.all():
            bad = d.size - int(np.count_nonzero(finite))  # counted only on failure: the check stays one pass
            raise InputError(
                f"texture contains {bad} NaN or infinite value{'s' if bad != 1 else ''}: "
                "fix the image (replace them with finite values)"
            )
        if self.bit_depth not in (8, 16, 32):
            raise InputError(f"bit_depth must be 8, 16 or 32, got {self.bit_depth}")
        object.__setattr__(self, "data", d)

    @property
    def height(self) -> int:
        return self.data.shape[0]

    @property
    def width(self) -> int:
        return self.data.shape[1]

    @property
    def channels(self) -> int:
        return self.data.shape[2]

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.data.shape

    def channel(self, index: int = 0) -> "Texture":
        """One channel as a single-channel texture (height maps from RGB images)."""
        return Texture(self.data[:, :, index : index + 1], self.bit_depth)

    def luminance(self) -> "Texture":
        """Single-channel texture: the first channel of gray, Rec. 709 luma of RGB(A)."""
        if self.channels <= 2:
            return self.channel(0)
        w = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
        return Texture(self.data[:, :, :3] @ w, self.bit_depth)


def as_texture(image: "Texture | np.ndarray") -> Texture:
    """Accept a :class:`Texture` or an array; integer arrays are scaled to [0, 1]."""
    if isinstance(image, Texture):
        return image
    a = np.asarray(image)
    if a.dtype == np.uint8:
        return Texture(a.astype(np.float32) / 255.0, 8)
    if a.dtype == np.uint16:
        return Texture(a.astype(np.float32) / 65535.0, 16)
    if a.dtype == np.bool_:
        return Texture(a.astype(np.float32), 8)
    return Texture(a.astype(np.float32), 32)


def _from_int(a: np.ndarray, path: Path) -> Texture:
    if a.dtype == np.uint8:
        data, bits = a.astype(np.float32) / 255.0, 8
    elif a.dtype == np.uint16:
        data, bits = a.astype(np.float32) / 65535.0, 16
    elif a.dtype == np.bool_:
        data, bits = a.astype(np.float32), 8
    elif np.issubdtype(a.dtype, np.floating):
        data, bits = a.astype(np.float32), 32
    else:
        raise InputError(f"{path}: unsupported pixel type {a.dtype}; use 8/16-bit integer or float images")
    try:
        return Texture(data, bits)
    except InputError as exc:
        # Texture's checks (shape, NaN) do not know the file: name it, or the user cannot tell which input is bad
        raise InputError(f"{path}: {exc}") from None


_capture_lock = threading.Lock()


def _flush_c_stdio() -> None:
    """Flush the C library's stdio buffers (``fflush(NULL)``): C/C++ code may hold text not yet written."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except Exception:  # no libc by that name (Windows): nothing buffered we could flush anyway
        pass


@contextmanager
def _capture_fds() -> Iterator[list[str]]:
    """Send what C code writes to file descriptors 1 and 2 to a temporary file while the block runs.

    OpenEXR prints its errors (and the bindings their warnings) straight to the
    process's stdout/stderr, which no Python-level redirection catches; left alone
    they run into the CLI's one ``relief: error:`` line. The yielded list receives
    the captured text once the block ends. Both descriptors are restored in a
    ``finally``, also when the block raises. Where they cannot be duplicated
    (closed descriptors, no temporary folder) the block runs uncaptured. Output
    of other threads during the block is captured too, so keep the block to the
    library call alone (a read that succeeds writes what was captured back to
    stderr, where it was going).
    """
    text: list[str] = []
    with _capture_lock:
        for stream in (sys.stdout, sys.stderr):
            try:
                if stream is not None:
                    stream.flush()
            except Exception:
                pass
        _flush_c_stdio()
        saved: list[int] = []
        try:
            tmp = tempfile.TemporaryFile()
        except OSError:
            yield text
            return
        with tmp:
            try:
                for fd in (1, 2):
                    saved.append(os.dup(fd))
            except OSError:
                for fd in saved:
                    os.close(fd)
                yield text
                return
            try:
                os.dup2(tmp.fileno(), 1)
                os.dup2(tmp.fileno(), 2)
                try:
                    yield text
                finally:
                    _flush_c_stdio()
                    os.dup2(saved[0], 1)
                    os.dup2(saved[1], 2)
                    tmp.seek(0)
                    text.append(tmp.read(1 << 16).decode("utf-8", errors="replace"))
            finally:
                for fd in saved:
                    os.close(fd)


def _exr_said(text: str, path: Path) -> str:
    """The library's most specific line, shortened to one line without the file-name prefix."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines:
        return ""
    errs = [ln for ln in lines if "EXR_ERR" in ln]
    line = errs[-1] if errs else lines[-1]  # the last error names the chunk where reading stopped
    for prefix in (f"{path}:", f"{path.name}:"):
        if line.startswith(prefix):
            line = line[len(prefix) :].strip()
            break
    line = " ".join(line.split())
    return line if len(line) <= 160 else line[:157] + "..."


def _exr_pixels(path: Path) -> dict[str, np.ndarray]:
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return {name: np.asarray(ch.pixels, dtype=np.float32) for name, ch in f.channels().items()}


def _exr_header_size(path: Path) -> tuple[int, int]:
    """(width, height) of the first part's data window, from the header alone (no pixel is read)."""
    import OpenEXR

    with OpenEXR.File(str(path), header_only=True) as f:
        low, high = f.header()["dataWindow"]
    return int(high[0]) - int(low[0]) + 1, int(high[1]) - int(low[1]) + 1


def _exr_call(path: Path, action):
    """``action()``, an OpenEXR read of ``path``, with what the C library prints turned into one InputError."""
    failure: Exception | None = None
    result = None
    with _capture_fds() as captured:
        try:
            result = action()
        except Exception as exc:  # reported below, with what the library printed, once the fds are back
            failure = exc
    text = "".join(captured)
    said = _exr_said(text, path)
    # the bindings only warn ("Exception raised reading pixel data ...") and return a file with no parts
    if failure is not None or "EXR_ERR" in text or "Exception raised" in text:
        detail = said or f"{type(failure).__name__}: {failure}"
        raise InputError(
            f"cannot read image {path}: OpenEXR: {detail} (is the file complete? "
            "it looks truncated or damaged: write or copy it again)"
        )
    if text:
        # no error: what was captured may be another thread's output (a progress bar) written during the read,
        # so it goes where it was headed rather than becoming a warning
        try:
            os.write(2, text.encode("utf-8", "replace"))
        except OSError:
            pass
    return result


def _read_exr(path: Path) -> np.ndarray:
    channels: dict[str, np.ndarray] = _exr_call(path, lambda: _exr_pixels(path))
    names = list(channels)
    order = [c for c in ("R", "G", "B", "A") if c in names]
    if "RGBA" in names or "RGB" in names:
        return channels["RGBA" if "RGBA" in names else "RGB"]
    # gray(+alpha) first: a (Y, A) file also matches the R/G/B/A test below and would lose Y
    if "Y" in names:
        gray = [c for c in ("Y", "A") if c in names]
        if len(gray) == 1:
            return channels["Y"]
        return np.stack([channels[c] for c in gray], axis=-1)
    if order:
        return np.stack([channels[c] for c in order], axis=-1)
    return np.stack([channels[c] for c in names], axis=-1)


@dataclass(frozen=True)
class ImageSize:
    """The size an image file declares in its header.

    Parameters
    ----------
    width, height : int
        Pixels.
    planes : int
        Images of that size the file holds beyond channels (the pages of a
        TIFF series, extra axes of an ``.npy`` array), all of which are read.
    """

    width: int
    height: int
    planes: int = 1

    @property
    def pixels(self) -> int:
        """``width * height * planes``: what the pixel limit counts."""
        return self.width * self.height * self.planes

    def __str__(self) -> str:
        return f"{self.width} x {self.height}" + (f" x {self.planes} planes" if self.planes != 1 else "")


def _shape_size(shape) -> ImageSize:
    """The size of an array shaped (H, W[, C[, ...]]) as ``load_texture`` reads it (axis 2 is channels)."""
    shape = tuple(int(n) for n in shape)
    if len(shape) < 2:
        return ImageSize(shape[0] if shape else 1, 1)
    return ImageSize(shape[1], shape[0], math.prod(shape[3:]))


def _png_size(path: Path) -> ImageSize:
    with open(path, "rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or head[:8] != _PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise InputError(
            f"cannot read image {path}: it does not start with a PNG signature and header "
            "(is it a complete, valid .png file?)"
        )
    width, height = struct.unpack(">II", head[16:24])
    return ImageSize(width, height)


def _tiff_size(path: Path) -> ImageSize:
    import tifffile

    with tifffile.TiffFile(path) as tif:  # reads the tags of the pages, not their strips or tiles
        series = tif.series[0]  # what tifffile.imread reads
        shape, axes = tuple(int(n) for n in series.shape), series.axes
    if "X" not in axes or "Y" not in axes:
        return _shape_size(shape)
    planes = math.prod(n for n, axis in zip(shape, axes) if axis not in "XYS")
    return ImageSize(shape[axes.index("X")], shape[axes.index("Y")], planes)


def _npy_size(path: Path) -> ImageSize:
    fmt = np.lib.format
    with open(path, "rb") as fh:
        version = fmt.read_magic(fh)
        # version 3 differs from 2 only in the header's text encoding, which the shape does not need
        read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
        shape, _, _ = read(fh)
    return _shape_size(shape)


def _pil_image(path: Path, suffix: str):
    """The JPEG or BMP file opened by its Pillow plugin: the header read, the pixels not yet decoded.

    Not ``Image.open``: that applies Pillow's own decompression-bomb limit (89
    Mpx warns, 179 Mpx fails), which would override :data:`MAX_PIXELS` and the
    user's choice of it.
    """
    from PIL import BmpImagePlugin, JpegImagePlugin

    plugin = JpegImagePlugin.JpegImageFile if suffix in (".jpg", ".jpeg") else BmpImagePlugin.BmpImageFile
    return plugin(str(path))


def image_size(path: str | os.PathLike) -> ImageSize:
    """The size an image file declares, read from its header without decoding any pixel.

    Parameters
    ----------
    path : path-like
        A file :func:`load_texture` reads (:data:`TEXTURE_SUFFIXES`). PNG: the
        IHDR chunk; TIFF: the tags of the first series (tifffile); EXR: the
        first part's data window (OpenEXR, header only); NPY: the array header;
        JPEG and BMP: Pillow's header parse.

    Returns
    -------
    ImageSize

    Raises
    ------
    InputError
        A missing file, an unsupported suffix or a header that cannot be read.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"image file not found: {path} (check the path)")
    suffix = path.suffix.lower()
    if suffix not in TEXTURE_SUFFIXES:
        raise InputError(f"unsupported image format {suffix!r} for {path}: use one of {', '.join(TEXTURE_SUFFIXES)}")
    try:
        if suffix == ".png":
            return _png_size(path)
        if suffix in (".tif", ".tiff"):
            return _tiff_size(path)
        if suffix == ".exr":
            return ImageSize(*_exr_call(path, lambda: _exr_header_size(path)))
        if suffix == ".npy":
            return _npy_size(path)
        with _pil_image(path, suffix) as im:
            return ImageSize(*im.size)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(
            f"cannot read image {path}: {type(exc).__name__}: {exc} (is it a complete, valid {suffix} file?)"
        ) from None


def _whole_pixels(value, name: str) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not math.isfinite(value)
        or int(value) != value
        or value < 1
    ):
        raise InputError(
            f"{name} must be a whole number of pixels >= 1, got {value!r}: e.g. {name}="
            f"{4 * MAX_PIXELS} for four times the default {MAX_PIXELS}"
        )
    return int(value)


def pixel_limit(max_pixels: int | None = None) -> int:
    """The most pixels an image may have: ``max_pixels``, else ``$RELIEFKIT_MAX_PIXELS``, else :data:`MAX_PIXELS`.

    Parameters
    ----------
    max_pixels : int, optional
        An explicit limit (pixels, >= 1); it wins over the environment.

    Returns
    -------
    int

    Raises
    ------
    InputError
        A ``max_pixels`` or an environment value that is not a whole number >= 1.
    """
    if max_pixels is not None:
        return _whole_pixels(max_pixels, "max_pixels")
    text = os.environ.get(MAX_PIXELS_ENV, "").strip()
    if not text:
        return MAX_PIXELS
    try:
        value = float(text) if any(c in text for c in ".eE") else int(text)
    except ValueError:
        value = text
    return _whole_pixels(value, MAX_PIXELS_ENV)


def _amount(pixels: int) -> str:
    """``900.0 Mpx`` for an image-sized count, ``1,200 px`` where megapixels would round to nothing."""
    return f"{pixels / 1e6:.1f} Mpx" if pixels >= 100_000 else f"{pixels:,} px"


def _check_pixels(path: Path, size: ImageSize, limit: int, explicit: bool) -> None:
    if size.pixels > limit:
        how = f"pass max_pixels={size.pixels}" if explicit else f"set {MAX_PIXELS_ENV}={size.pixels}"
        raise InputError(
            f"image {path} is {size} = {_amount(size.pixels)}, above the limit of {_amount(limit)}; {how} to allow it"
        )


def load_texture(path: str | os.PathLike, *, max_pixels: int | None = None) -> Texture:
    """Read an image or data map as float32, remembering its bit depth.

    Parameters
    ----------
    path : path-like
        PNG (8/16-bit), TIFF, EXR (float), NPY, JPEG or BMP; gray or RGB(A).
    max_pixels : int, optional
        Refuse an image with more pixels (width x height, x pages for a TIFF
        stack) than this. Default: the environment variable
        ``RELIEFKIT_MAX_PIXELS`` if set, else :data:`MAX_PIXELS` (16384 x 16384).
        The size comes from the file's header (:func:`image_size`): a refused
        image is never decoded.

    Returns
    -------
    Texture

    Raises
    ------
    InputError
        Missing, unreadable or unsupported file; an image above the pixel
        limit (naming its size, the limit and how to raise it); a bad
        ``max_pixels`` or ``RELIEFKIT_MAX_PIXELS``.
    """
    path = Path(path)
    limit = pixel_limit(max_pixels)
    size = image_size(path)  # also refuses a missing file and an unsupported suffix
    _check_pixels(path, size, limit, max_pixels is not None)
    suffix = path.suffix.lower()
    try:
        if suffix == ".png":
            import imagecodecs

            a = imagecodecs.png_decode(path.read_bytes())
        elif suffix in (".tif", ".tiff"):
            import tifffile

            a = tifffile.imread(path)
        elif suffix == ".exr":
            a = _read_exr(path)
        elif suffix == ".npy":
            a = np.load(path, allow_pickle=False)
        else:
            with _pil_image(path, suffix) as im:
                a = np.asarray(im)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(
            f"cannot read image {path}: {type(exc).__name__}: {exc} (is it a complete, valid {suffix} file?)"
        ) from None
    return _from_int(np.asarray(a), path)


def check_normal_map(texture: Texture | None, source: str | os.PathLike | None = None) -> Texture | None:
    """Return ``texture`` if it can be a normal map (3 or 4 channels), else raise InputError.

    A grey image (a height map given where a normal map is needed) would otherwise
    fail deep in the tangent-space decode with a shape error that names no file.

    Parameters
    ----------
    texture : Texture or None
        The loaded map; None passes through (an optional map left out).
    source : path-like or str, optional
        The file (or option) it came from, named in the message.

    Returns
    -------
    Texture or None
        ``texture`` itself.

    Raises
    ------
    InputError
        ``"SOURCE: normal map has 1 channel; a normal map needs RGB (3 channels) ..."``.
    """
    if texture is None or texture.channels >= 3:
        return texture
    n = texture.channels
    where = f"{os.fspath(source)}: " if source is not None else ""
    raise InputError(
        f"{where}normal map has {n} channel{'s' if n != 1 else ''}; a normal map needs RGB "
        "(3 channels): give the normal.png of `relief bake` (a grey image is a height map: "
        "pass it as --height)"
    )


def load_normal_map(
    path: str | os.PathLike, *, max_pixels: int | None = None, what: str = "normal_map"
) -> tuple[Texture, str]:
    """Read a tangent-space normal map and its green-channel convention: the one reader every stage uses.

    The tags are read first (:func:`normal_map_convention`, which refuses a map
    tagged as another kind or as object space), then the pixels
    (:func:`load_texture`, then :func:`check_normal_map`, which refuses a grey
    image).

    Parameters
    ----------
    path : path-like
        The image (``normal.png`` of ``relief bake``, or any RGB image).
    max_pixels : int, optional
        As in :func:`load_texture`.
    what : str
        The option the map was given as, for the messages (``"--normal-map"``).

    Returns
    -------
    texture : Texture
        The map, 3 or 4 channels, linear (rgb = (n + 1) / 2).
    convention : {'opengl', 'directx'}
        Its ``reliefkit:y`` tag, else ``'opengl'``. An explicit option wins over
        it; the caller decides.

    Raises
    ------
    InputError
        Missing or unreadable file, an image above the pixel limit, a map tagged
        as another kind or as object space, or an image with fewer than 3 channels.
    """
    convention = normal_map_convention(path, what=what)
    return check_normal_map(load_texture(path, max_pixels=max_pixels), path), convention


def _quantise(data: np.ndarray, bits: int) -> np.ndarray:
    scale = (1 << bits) - 1
    dtype = np.uint8 if bits == 8 else np.uint16
    return np.round(np.clip(data, 0.0, 1.0) * scale).astype(dtype)


def _write_exr(data: np.ndarray, path: Path, metadata: dict | None) -> None:
    import OpenEXR

    c = data.shape[2]
    names = {1: ["Y"], 2: ["Y", "A"], 3: ["R", "G", "B"], 4: ["R", "G", "B", "A"]}[c]
    channels = {n: np.ascontiguousarray(data[:, :, i], dtype=np.float32) for i, n in enumerate(names)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for k, v in (metadata or {}).items():
        header[str(k)] = str(v)
    with OpenEXR.File(header, channels) as f:
        f.write(str(path))


def save_texture(
    image: "Texture | np.ndarray",
    path: str | os.PathLike,
    *,
    bit_depth: int | None = None,
    metadata: dict | None = None,
) -> Path:
    """Write an image atomically, never sRGB-tagged.

    Parameters
    ----------
    image : Texture or ndarray of shape (H, W[, C])
        Float data in [0, 1] for integer formats (clipped), any float for EXR/NPY.
    path : path-like
        ``.png`` (8/16-bit), ``.tif``, ``.exr`` (float32), ``.npy``.
    bit_depth : {8, 16, 32}, optional
        Default: the texture's own bit depth for PNG/TIFF (16 when it was float),
        32 for EXR/NPY. PNG cannot hold 32.
    metadata : dict, optional
        Text chunks (PNG tEXt) or EXR header attributes, e.g. a height range.

    Returns
    -------
    Path
    """
    tex = as_texture(image)
    path = Path(path)
    suffix = path.suffix.lower()
    data = tex.data
    if suffix in (".png", ".tif", ".tiff"):
        bits = bit_depth or (tex.bit_depth if tex.bit_depth in (8, 16) else 16)
        if suffix == ".png" and bits not in (8, 16):
            raise InputError(f"PNG holds 8 or 16 bits per channel, not {bits}: use .exr or .npy for float data")
    with atomic_path(path) as tmp:
        if suffix == ".png":
            import imagecodecs

            q = _quantise(data, bits)
            q = q[:, :, 0] if q.shape[2] == 1 else q
            png = imagecodecs.png_encode(q, level=6)
            if metadata:
                png = png_add_text(png, metadata)
            tmp.write_bytes(png)
        elif suffix in (".tif", ".tiff"):
            import tifffile

            arr = data if bits == 32 else _quantise(data, bits)
            # explicit photometric: tifffile's guess for float RGBA is deprecated (a warning, and
            # a different layout in future versions)
            channels = arr.shape[2]
            tifffile.imwrite(
                tmp,
                arr[:, :, 0] if channels == 1 else arr,
                photometric="rgb" if channels >= 3 else "minisblack",
                planarconfig="contig" if channels > 1 else None,
                metadata={k: str(v) for k, v in (metadata or {}).items()} or None,
            )
        elif suffix == ".exr":
            _write_exr(data, tmp, metadata)
        elif suffix == ".npy":
            with open(tmp, "wb") as fh:
                np.save(fh, data)
        else:
            raise InputError(f"cannot write images as {suffix!r} ({path}): use .png, .tif, .exr or .npy")
    return path


def png_add_text(png: bytes, metadata: dict) -> bytes:
    """Insert tEXt chunks after IHDR (imagecodecs writes none)."""
    import struct
    import zlib

    chunks = b""
    for k, v in metadata.items():
        body = str(k).encode("latin-1")[:79] + b"\0" + str(v).encode("latin-1", "replace")
        chunks += (
            struct.pack(">I", len(body)) + b"tEXt" + body + struct.pack(">I", zlib.crc32(b"tEXt" + body) & 0xFFFFFFFF)
        )
    ihdr_end = 8 + 4 + 4 + 13 + 4
    return png[:ihdr_end] + chunks + png[ihdr_end:]


# the most text one compressed chunk may expand to: tags are short, a zip bomb is not
_MAX_TEXT_BYTES = 1 << 20


def _inflate_text(data: bytes) -> bytes:
    d = zlib.decompressobj()
    out = d.decompress(data, _MAX_TEXT_BYTES)
    if d.unconsumed_tail:
        raise ValueError("compressed text chunk too large")
    return out


def _text_chunk(kind: bytes, body: bytes) -> tuple[str, str]:
    """(keyword, text) of a tEXt, zTXt or iTXt chunk body (PNG specification, section 11.3.4)."""
    key, _, rest = body.partition(b"\0")
    keyword = key.decode("latin-1")
    if kind == b"tEXt":
        return keyword, rest.decode("latin-1")
    if kind == b"zTXt":  # compression method byte, then zlib data
        return keyword, _inflate_text(rest[1:]).decode("latin-1")
    compressed = rest[:1] == b"\1"
    _language, _, rest = rest[2:].partition(b"\0")
    _translated, _, text = rest.partition(b"\0")
    return keyword, (_inflate_text(text) if compressed else text).decode("utf-8", errors="replace")


def png_text(path: str | os.PathLike) -> dict[str, str]:
    """The tEXt/zTXt/iTXt chunks of a PNG file (``{}`` for other formats or unreadable files).

    The chunks are read by walking the file's chunk headers, seeking past the
    image data: no pixel is decoded, so a tag is found in an image of any size
    (above the pixel limit too, which :func:`load_texture` then refuses).
    """
    path = Path(path)
    if path.suffix.lower() != ".png" or not path.is_file():
        return {}
    text: dict[str, str] = {}
    try:
        with open(path, "rb") as fh:
            if fh.read(8) != _PNG_SIGNATURE:
                return {}
            while True:
                head = fh.read(8)
                if len(head) < 8:
                    break
                length, kind = struct.unpack(">I4s", head)
                if kind == b"IEND":
                    break
                if kind in (b"tEXt", b"zTXt", b"iTXt"):
                    key, value = _text_chunk(kind, fh.read(length))
                    text[key] = value  # a later chunk wins, as in Pillow's reader
                    fh.seek(4, os.SEEK_CUR)  # the CRC
                else:
                    fh.seek(length + 4, os.SEEK_CUR)
    except (OSError, ValueError, zlib.error):
        return text
    return text


def normal_map_convention(path: str | os.PathLike | None, *, what: str = "normal_map") -> str:
    """Green-channel convention of a normal map file from its ``relief bake`` tags, which are checked.

    A map tagged as another kind (``reliefkit:map`` other than ``normal``, e.g.
    ``bump.png``) or as an object-space normal map (``reliefkit:normal_space``)
    would be decoded as a tangent-space map and shade silently wrong, so it is
    refused. Untagged images (from other tools) are accepted as they are. No
    pixel is read (:func:`png_text`).

    Parameters
    ----------
    path : path-like or None
        The map; None (no map) gives ``'opengl'``.
    what : str
        The option the map was given as, for the messages.

    Returns
    -------
    str
        ``'opengl'`` or ``'directx'``: the ``reliefkit:y`` tag, else ``'opengl'``.

    Raises
    ------
    InputError
        ``"WHAT PATH is a baked bump map (its reliefkit:map tag), not a normal map: ..."``,
        or ``"... is an object-space normal map ..."``.
    """
    if path is None:
        return "opengl"
    tags = png_text(path)
    kind = tags.get("reliefkit:map")
    if kind is not None and kind != "normal":
        raise InputError(
            f"{what} {path} is a baked {kind} map (its reliefkit:map tag), not a normal map: "
            f"pass it as a {kind} map, or give the bake's normal.png"
        )
    space = tags.get("reliefkit:normal_space")
    if space is not None and space != "tangent":
        raise InputError(
            f"{what} {path} is an {space}-space normal map (its reliefkit:normal_space tag); the "
            "renderer reads tangent-space maps: bake with --normal-space tangent"
        )
    y = tags.get("reliefkit:y", "opengl")
    return y if y in NORMAL_MAP_Y else "opengl"
