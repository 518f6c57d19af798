"""Per-texel sums of a bake and how they become maps.

A bake (whole, or one tile of rows) accumulates, per texel, the sums of its
samples' values and three counts; :func:`finish` turns the sums of the *whole*
map into maps (means, colour-encoded normals, the bump derivative across every
row), pads them and gathers the statistics. Because everything that crosses rows
happens in :func:`finish`, a map stitched from tiles equals the whole bake.
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ProcessingError
from ._maps import height_gradient, pad
from ._settings import BakeResult, BakeSettings

__all__ = ["Accumulation", "finish", "SUM_CHANNELS", "COUNTS"]

#: Channels of the summed quantities, per map that needs them (``height`` is always summed).
SUM_CHANNELS = {"height": 1, "normal": 3, "ao": 1, "position": 3, "curvature": 1}
#: Per-texel counts: samples with a value, samples whose ray hit, samples on LOW's UVs.
COUNTS = ("n_valid", "n_hit", "n_cov")


@dataclass(kw_only=True)
class Accumulation:
    """Sums and counts for the texel rows ``[r0, r1)`` of an H x W map (flat, row-major).

    Attributes
    ----------
    rows : (int, int)
    sums : dict of str to ndarray of shape (n,) or (n, C), float32
        Per map in :data:`SUM_CHANNELS` that the bake needs.
    n_valid, n_hit, n_cov : ndarray of shape (n,), uint8
    chart : ndarray of shape (n,), int32
        UV chart of the face that covered the texel (-1: none).
    overlap : int
        Texels strictly inside several UV faces.
    info : dict
        JSON-ready facts of the bake that :func:`finish` reports (lengths in mesh
        units, UV checks, warnings, timings, mesh sizes).
    """

    rows: tuple[int, int]
    sums: dict
    n_valid: np.ndarray
    n_hit: np.ndarray
    n_cov: np.ndarray
    chart: np.ndarray
    overlap: int = 0
    info: dict = field(default_factory=dict)

    @classmethod
    def zeros(cls, settings: BakeSettings, rows: tuple[int, int]) -> "Accumulation":
        n = (rows[1] - rows[0]) * settings.shape[1]
        want = {"height"} | set(settings.maps)
        sums = {name: np.zeros((n, c) if c > 1 else n, np.float32) for name, c in SUM_CHANNELS.items() if name in want}
        return cls(rows=tuple(rows), sums=sums, n_valid=np.zeros(n, np.uint8), n_hit=np.zeros(n, np.uint8),
                   n_cov=np.zeros(n, np.uint8), chart=np.full(n, -1, np.int32))

    def to_npz_bytes(self, meta: dict) -> bytes:
        """The arrays and ``meta`` (JSON) as an uncompressed .npz."""
        buf = io.BytesIO()
        arrays = {f"sum_{k}": v for k, v in self.sums.items()}
        arrays |= {"n_valid": self.n_valid, "n_hit": self.n_hit, "n_cov": self.n_cov, "chart": self.chart}
        np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
        return buf.getvalue()


def _ranges(maps: dict, valid: np.ndarray, *, step: int = 1 << 22) -> dict:
    """[min, max] of each map over the valid texels (every channel together).

    Valid rows are gathered in slices of ``step`` texels and reduced plainly:
    ~1.7x faster than a masked reduction (``where=``), with bounded extra memory.
    """
    if not valid.any():
        return {}
    out = {}
    for name, m in maps.items():
        flat = m.reshape(len(valid), -1)
        lo, hi = np.inf, -np.inf
        for s0 in range(0, len(valid), step):
            idx = np.flatnonzero(valid[s0 : s0 + step])
            if len(idx):
                v = np.take(flat[s0 : s0 + step], idx, axis=0)
                lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
        out[name] = [lo, hi]
    return out


def finish(acc: Accumulation, *, settings: BakeSettings, tangent: bool) -> BakeResult:
    """Maps, coverage and statistics from the sums of a whole map (``acc`` is consumed).

    Raises
    ------
    InputError
        No texel was covered (UVs outside [0, 1]).
    ProcessingError
        More than half of the rays missed HIGH.
    """
    s = settings
    h, w = s.shape
    info = acc.info
    front, rear = info["front"], info["rear"]
    covered_samples = int(acc.n_cov.sum(dtype=np.int64))
    hit_samples = int(acc.n_hit.sum(dtype=np.int64))
    if covered_samples == 0:
        raise InputError("LOW's UVs cover no texel of the map: check that the UVs lie in [0, 1] (`relief unwrap`)")
    miss_rate = 1.0 - hit_samples / covered_samples
    if miss_rate > 0.5:
        raise ProcessingError(f"{100 * miss_rate:.1f}% of the rays missed HIGH: widen the window "
                              f"(e.g. --front {2 * front:.3g} --rear {2 * rear:.3g})")
    timings = dict(info.get("timings", {}))
    t0 = time.perf_counter()
    valid = acc.n_valid > 0
    np.copyto(acc.chart, np.int32(-1), where=~valid)  # 3x faster than boolean-mask assignment
    maps = _maps(acc, valid, settings=s, tangent=tangent)
    ranges = _ranges(maps, valid)
    timings["maps"] = timings.get("maps", 0.0) + time.perf_counter() - t0
    t0 = time.perf_counter()
    pad(list(maps.values()), valid.reshape(h, w), s.padding)
    timings["padding"] = timings.get("padding", 0.0) + time.perf_counter() - t0

    covered_texels = int(np.count_nonzero(acc.n_cov))
    messages = list(info.get("warnings", []))
    overlap = acc.overlap
    if overlap:
        messages.append(f"LOW's UVs overlap on {overlap} texels ({100 * overlap / (h * w):.3f}% of the UV square): "
                        "overlapping texels hold one face's bake only; re-pack the UVs (`relief unwrap`)")
    stats = {
        "size": [h, w],
        "front": front,
        "rear": rear,
        "ao_distance": info["ao_distance"] if "ao" in s.maps else None,
        "samples": s.samples,
        "rays": covered_samples,
        "covered_texels": covered_texels,
        "covered_fraction": covered_texels / (h * w),
        "miss_rate": miss_rate,
        "misses": covered_samples - hit_samples,
        "uv_overlap_texels": overlap,
        "uv_outside": info["uv_outside"],
        "ranges": ranges,
        "warnings": messages,
        "timings": timings,
        "high": info["high"],
        "low": info["low"],
    }
    return BakeResult(
        maps=maps,
        uv_coverage=np.divide(acc.n_cov, s.samples, dtype=np.float32).reshape(h, w),
        coverage=np.divide(acc.n_hit, s.samples, dtype=np.float32).reshape(h, w),
        stats=stats,
        settings=s,
    )


def _maps(acc: Accumulation, valid: np.ndarray, *, settings: BakeSettings, tangent: bool) -> dict[str, np.ndarray]:
    """Sample sums to maps (H, W, C): means, unit normals colour-encoded, bump from height (in place)."""
    s = settings
    h, w = s.shape
    n_tex = h * w
    want = set(s.maps)
    count = np.maximum(acc.n_valid, 1)
    # with one sample a sum is its value and every normal already unit: x / 1 is x, so skip the passes
    single = s.samples == 1
    sums = acc.sums
    maps: dict[str, np.ndarray] = {}
    height = sums.pop("height")
    if not single:
        height /= count
    height = height.reshape(h, w)
    if "height" in want:
        maps["height"] = height[..., None]
    if "bump" in want:
        maps["bump"] = height_gradient(height, acc.chart.reshape(h, w))
    if "normal" in want:
        nrm = sums.pop("normal")
        for s0 in range(0, n_tex if not single else 0, 1 << 22):  # in place, in slices: 8192^2 is 800 MB
            chunk = nrm[s0 : s0 + (1 << 22)]
            length = np.sqrt(np.einsum("ij,ij->i", chunk, chunk))[:, None]
            chunk /= np.where(length > 0, length, 1.0)
        background = np.array([0.0, 0.0, 1.0] if tangent else [0.0, 0.0, 0.0], np.float32)
        np.copyto(nrm, background, where=~valid[:, None])  # 3x faster than boolean-mask assignment
        if s.y == "directx":
            nrm[:, 1] *= -1.0
        nrm += 1.0
        nrm *= 0.5
        maps["normal"] = nrm.reshape(h, w, 3)
    if "ao" in want:
        ao = sums.pop("ao")
        ao /= count
        np.copyto(ao, np.float32(1.0), where=~valid)
        maps["ao"] = ao.reshape(h, w, 1)
    if "position" in want:
        position = sums.pop("position")
        position /= count[:, None]
        maps["position"] = position.reshape(h, w, 3)
    if "curvature" in want:
        curvature = sums.pop("curvature")
        curvature /= count
        maps["curvature"] = curvature.reshape(h, w, 1)
    return {name: maps[name] for name in s.maps}
