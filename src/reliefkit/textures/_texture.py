"""The :class:`Texture` type and image file I/O.

Conventions (CONVENTIONS.md):

- Pixel data is float32 of shape (H, W, C), C in {1, 2, 3, 4}; integer files are
  scaled to [0, 1]; float files (EXR, .npy, float TIFF) keep their values.
- Row 0 is the *top* of the image. Texel (r, c) has its centre at
  ``u = (c + 0.5) / W``, ``v = 1 - (r + 0.5) / H`` (UV origin bottom-left, v up).
- The source bit depth (8, 16 or 32 for float) is remembered, so writing back
  loses nothing. Data maps are linear; nothing is ever sRGB-tagged.

Writers: PNG through imagecodecs (Pillow cannot write 16-bit RGB), TIFF through
tifffile, EXR through the OpenEXR bindings (a real EXR, not TIFF data with an
.exr name), .npy through numpy.
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..errors import InputError

__all__ = ["Texture", "load_texture", "load_normal_map", "check_normal_map", "save_texture", "as_texture", "png_text",
           "normal_map_convention", "TEXTURE_SUFFIXES"]

TEXTURE_SUFFIXES = (".png", ".tif", ".tiff", ".exr", ".npy", ".jpg", ".jpeg", ".bmp")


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
            raise InputError(f"texture contains {bad} NaN or infinite value{'s' if bad != 1 else ''}: "
                             "fix the image (replace them with finite values)")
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
            line = line[len(prefix):].strip()
            break
    line = " ".join(line.split())
    return line if len(line) <= 160 else line[:157] + "..."


def _exr_pixels(path: Path) -> dict[str, np.ndarray]:
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return {name: np.asarray(ch.pixels, dtype=np.float32) for name, ch in f.channels().items()}


def _read_exr(path: Path) -> np.ndarray:
    failure: Exception | None = None
    channels: dict[str, np.ndarray] = {}
    with _capture_fds() as captured:
        try:
            channels = _exr_pixels(path)
        except Exception as exc:  # reported below, with what the library printed, once the fds are back
            failure = exc
    text = "".join(captured)
    said = _exr_said(text, path)
    # the bindings only warn ("Exception raised reading pixel data ...") and return a file with no parts
    if failure is not None or "EXR_ERR" in text or "Exception raised" in text:
        detail = said or f"{type(failure).__name__}: {failure}"
        raise InputError(f"cannot read image {path}: OpenEXR: {detail} (is the file complete? "
                         "it looks truncated or damaged: write or copy it again)")
    if text:
        # no error: what was captured may be another thread's output (a progress bar) written during the read,
        # so it goes where it was headed rather than becoming a warning
        try:
            os.write(2, text.encode("utf-8", "replace"))
        except OSError:
            pass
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


def load_texture(path: str | os.PathLike) -> Texture:
    """Read an image or data map as float32, remembering its bit depth.

    Parameters
    ----------
    path : path-like
        PNG (8/16-bit), TIFF, EXR (float), NPY, JPEG or BMP; gray or RGB(A).

    Returns
    -------
    Texture

    Raises
    ------
    InputError
        Missing, unreadable or unsupported file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"image file not found: {path} (check the path)")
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
        elif suffix in (".jpg", ".jpeg", ".bmp"):
            from PIL import Image

            with Image.open(path) as im:
                a = np.asarray(im)
        else:
            raise InputError(f"unsupported image format {suffix!r} for {path}: use one of {', '.join(TEXTURE_SUFFIXES)}")
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"cannot read image {path}: {type(exc).__name__}: {exc} (is it a complete, valid {suffix} file?)") from None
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
    raise InputError(f"{where}normal map has {n} channel{'s' if n != 1 else ''}; a normal map needs RGB "
                     "(3 channels): give the normal.png of `relief bake` (a grey image is a height map: "
                     "pass it as --height)")


def load_normal_map(path: str | os.PathLike) -> Texture:
    """:func:`load_texture` for a normal map: the same, plus :func:`check_normal_map` naming ``path``.

    Raises
    ------
    InputError
        Missing or unreadable file, or an image with fewer than 3 channels.
    """
    return check_normal_map(load_texture(path), path)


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
                png = _png_add_text(png, metadata)
            tmp.write_bytes(png)
        elif suffix in (".tif", ".tiff"):
            import tifffile

            arr = data if bits == 32 else _quantise(data, bits)
            # explicit photometric: tifffile's guess for float RGBA is deprecated (a warning, and
            # a different layout in future versions)
            channels = arr.shape[2]
            tifffile.imwrite(tmp, arr[:, :, 0] if channels == 1 else arr,
                             photometric="rgb" if channels >= 3 else "minisblack",
                             planarconfig="contig" if channels > 1 else None,
                             metadata={k: str(v) for k, v in (metadata or {}).items()} or None)
        elif suffix == ".exr":
            _write_exr(data, tmp, metadata)
        elif suffix == ".npy":
            with open(tmp, "wb") as fh:
                np.save(fh, data)
        else:
            raise InputError(f"cannot write images as {suffix!r} ({path}): use .png, .tif, .exr or .npy")
    return path


def _png_add_text(png: bytes, metadata: dict) -> bytes:
    """Insert tEXt chunks after IHDR (imagecodecs writes none)."""
    import struct
    import zlib

    chunks = b""
    for k, v in metadata.items():
        body = str(k).encode("latin-1")[:79] + b"\0" + str(v).encode("latin-1", "replace")
        chunks += struct.pack(">I", len(body)) + b"tEXt" + body + struct.pack(">I", zlib.crc32(b"tEXt" + body) & 0xFFFFFFFF)
    ihdr_end = 8 + 4 + 4 + 13 + 4
    return png[:ihdr_end] + chunks + png[ihdr_end:]


def png_text(path: str | os.PathLike) -> dict[str, str]:
    """The tEXt/iTXt chunks of a PNG file (``{}`` for other formats or unreadable files)."""
    path = Path(path)
    if path.suffix.lower() != ".png" or not path.is_file():
        return {}
    try:
        from PIL import Image

        with Image.open(path) as im:
            return {str(k): str(v) for k, v in getattr(im, "text", {}).items()}
    except Exception:
        return {}


def normal_map_convention(path: str | os.PathLike | None) -> str:
    """Green-channel convention of a normal map file: its ``reliefkit:y`` tag (``relief bake``), else ``'opengl'``."""
    if path is None:
        return "opengl"
    y = png_text(path).get("reliefkit:y", "opengl")
    return y if y in ("opengl", "directx") else "opengl"
