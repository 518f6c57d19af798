"""Image files that declare more pixels than they hold, for the pixel-limit tests (textures, CLI)."""

from __future__ import annotations

import struct
import zlib


def big_png(width: int, height: int, rows_per_block: int = 100) -> bytes:
    """A valid, all-black 8-bit grey PNG of ``width`` x ``height``, built without holding its pixels.

    The zlib stream is one block of ``rows_per_block`` rows (filter byte + zeros), full-flushed so that
    it leaves no state behind and can be repeated byte for byte, then an empty final block and the
    Adler-32 of all the zeros (a = 1, b = n mod 65521). 30000 x 30000 is 878 KB, made in 0.05 s.
    """

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    assert height % rows_per_block == 0
    c = zlib.compressobj(9)
    first = c.compress(bytes((1 + width) * rows_per_block)) + c.flush(zlib.Z_FULL_FLUSH)
    n = (1 + width) * height
    stream = (
        first[:2] + first[2:] * (height // rows_per_block) + b"\x03\x00" + struct.pack(">I", ((n % 65521) << 16) | 1)
    )
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")
