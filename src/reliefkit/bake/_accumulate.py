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
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ProcessingError
from ._map_kernels import LANES, finish_map, valid_runs
from ._maps import _row_words, fill_from, height_gradient, pad_sources
from ._result import BakeResult
from ._settings import BakeSettings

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
    width : int
        W, texels per row.
    early : list of int
        Global flat indices (``r * W + c``) of texels with a sample whose first hit showed the
        ray starting inside HIGH (``_bake._note_early_hits``); ``info["early_hits"]`` when done.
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
    width: int = 0
    early: list = field(default_factory=list)
    info: dict = field(default_factory=dict)

    @classmethod
    def zeros(cls, settings: BakeSettings, rows: tuple[int, int]) -> "Accumulation":
        n = (rows[1] - rows[0]) * settings.shape[1]
        want = {"height"} | set(settings.maps)
        sums = {name: np.zeros((n, c) if c > 1 else n, np.float32) for name, c in SUM_CHANNELS.items() if name in want}
        return cls(
            rows=tuple(rows),
            sums=sums,
            n_valid=np.zeros(n, np.uint8),
            n_hit=np.zeros(n, np.uint8),
            n_cov=np.zeros(n, np.uint8),
            chart=np.full(n, -1, np.int32),
            width=settings.shape[1],
        )

    def to_npz_bytes(self, meta: dict) -> bytes:
        """The arrays and ``meta`` (JSON) as an uncompressed .npz."""
        buf = io.BytesIO()
        arrays = {f"sum_{k}": v for k, v in self.sums.items()}
        arrays |= {"n_valid": self.n_valid, "n_hit": self.n_hit, "n_cov": self.n_cov, "chart": self.chart}
        np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
        return buf.getvalue()


# Turning sums into maps is a few passes over ~16 bytes per texel; as numpy, masked copies, the
# +1 / *0.5 encoding and the masked min/max of the ranges were ~0.07 s at 2048^2. The compiled
# kernels (``_map_kernels``) walk the runs of valid texels (row-major, so a run is contiguous in
# every map) and do the encoding and the range of a run while it is in cache, the background fill
# of each gap once.
_NO_COUNTS = np.zeros(0, np.uint8)
_NO_CHART = np.zeros(0, np.int32)


def _valid_runs_of(valid: np.ndarray, chart: np.ndarray = _NO_CHART) -> np.ndarray:
    """The runs of valid texels of a flat mask, [s0, e0, s1, e1, ...] (int64).

    ``chart`` (int32, C-contiguous, one per texel) is set to -1 outside the runs on the way.
    """
    valid = np.ascontiguousarray(valid, dtype=np.bool_).reshape(-1)
    return valid_runs(valid, _row_words(valid.reshape(1, -1))[0], chart)


def _kernel_ready(a: np.ndarray) -> bool:
    """Whether the kernels take ``a`` as it is (float32, C-contiguous: their one type)."""
    return a.dtype == np.float32 and a.flags.c_contiguous


def _build(
    flat: np.ndarray,
    nch: int,
    runs: np.ndarray,
    n_valid: np.ndarray = _NO_COUNTS,
    *,
    normalise: bool = False,
    divide: bool = False,
    flip: bool = False,
    encode: bool = False,
    background: tuple | None = None,
) -> list[float] | None:
    """Run ``_map_kernels.finish_map`` on ``flat`` (float32, C-contiguous) and return its [min, max].

    None when no texel is valid; [nan, nan] when a valid texel is NaN (as numpy's min / max).
    """
    pattern = np.tile(np.asarray(background if background is not None else (0.0,) * nch, np.float32), LANES)
    lo, hi, bad = finish_map(
        flat.reshape(-1), int(nch), runs, n_valid, normalise, divide, flip, encode, background is not None, pattern
    )
    if bad:
        return [float("nan"), float("nan")]
    if not len(runs):
        return None
    return [float(lo), float(hi)]


#: Maps of at least this many texels look for the padding sources on another thread (below, the
#: thread costs more than it saves).
_PAD_ASIDE_TEXELS = 1 << 18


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
        widen = (
            f"--front {2 * front:.3g} --rear {2 * rear:.3g}"
            if front is not None
            else f"a cage pushed out further, --rear {2 * rear:.3g}"
        )  # front is None with a cage
        raise ProcessingError(f"{100 * miss_rate:.1f}% of the rays missed HIGH: widen the window (e.g. {widen})")
    timings = dict(info.get("timings", {}))
    t0 = time.perf_counter()
    valid = acc.n_valid > 0
    # The texels padding fills and their sources depend on the coverage only: on a big map they
    # are found on another core (the kernel holds no GIL) while this thread builds the maps.
    # timings["padding"] is then what is left of it: the wait, if any, and the copies.
    pool = sources = None
    if s.padding > 0 and h * w >= _PAD_ASIDE_TEXELS:
        pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="reliefkit-pad")
        sources = pool.submit(pad_sources, valid.reshape(h, w), s.padding)
    try:
        kernel_chart = acc.chart.dtype == np.int32 and acc.chart.flags.c_contiguous
        runs = _valid_runs_of(valid, acc.chart if kernel_chart else _NO_CHART)  # chart -1 where invalid
        if not kernel_chart:
            np.copyto(acc.chart, np.int32(-1), where=~valid)
        maps, ranges = _maps_and_ranges(acc, runs, settings=s, tangent=tangent)
        timings["maps"] = timings.get("maps", 0.0) + time.perf_counter() - t0
        t0 = time.perf_counter()
        if s.padding > 0:
            dst, src = sources.result() if sources is not None else pad_sources(valid.reshape(h, w), s.padding)
            fill_from(list(maps.values()), dst, src)
    finally:
        if pool is not None:
            pool.shutdown(wait=True)
    timings["padding"] = timings.get("padding", 0.0) + time.perf_counter() - t0

    covered_texels = int(np.count_nonzero(acc.n_cov))
    messages = list(info.get("warnings", []))
    overlap = acc.overlap
    early = len(set(info.get("early_hits", ())))
    if early:
        # front is None with a cage: then the cage is what reaches too far
        start = (
            f"the front distance ({front:.4g} mesh units)"
            if front is not None
            else "the cage, where it lies that far from LOW,"
        )
        fix = "a smaller --front" if front is not None else "a cage closer to LOW"
        messages.append(
            f"{early} texels' first hit lies at the very start of the ray window, on the back of "
            f"HIGH: those rays started inside HIGH because {start} "
            "reaches another part of the surface (a fold), so they read height ~ front and that "
            f"part's normal: use --hit nearest or {fix}"
        )
    if overlap:
        messages.append(
            f"LOW's UVs overlap on {overlap} texels ({100 * overlap / (h * w):.3f}% of the UV square): "
            "overlapping texels hold one face's bake only; re-pack the UVs (`relief unwrap`)"
        )
    stats = {
        "size": [h, w],
        "front": front,
        "rear": rear,
        "cage": info.get("cage"),
        "ao_distance": info["ao_distance"] if "ao" in s.maps else None,
        "samples": s.samples,
        "rays": covered_samples,
        "covered_texels": covered_texels,
        "covered_fraction": covered_texels / (h * w),
        "miss_rate": miss_rate,
        "misses": covered_samples - hit_samples,
        "uv_overlap_texels": overlap,
        "early_hit_texels": early,
        "uv_outside": info["uv_outside"],
        "ranges": ranges,
        "warnings": messages,
        "high": info["high"],
        "low": info["low"],
    }
    return BakeResult(
        maps=maps,
        uv_coverage=np.divide(acc.n_cov, s.samples, dtype=np.float32).reshape(h, w),
        coverage=np.divide(acc.n_hit, s.samples, dtype=np.float32).reshape(h, w),
        stats=stats,
        settings=s,
        timings=timings,
    )


def _sum_array(sums: dict, name: str) -> np.ndarray:
    # the kernels' one argument type: float32 C-contiguous (Accumulation.zeros' own arrays are)
    a = sums.pop(name)
    return a if _kernel_ready(a) else np.ascontiguousarray(a, dtype=np.float32)


def _maps_and_ranges(
    acc: Accumulation, runs: np.ndarray, *, settings: BakeSettings, tangent: bool
) -> tuple[dict[str, np.ndarray], dict[str, list]]:
    """Sample sums to maps (H, W, C) in place, and each map's [min, max] over the valid texels.

    Parameters
    ----------
    acc : Accumulation
        The whole map's sums (consumed: the maps are its arrays).
    runs : ndarray of int64
        The runs of valid texels (``acc.n_valid > 0``), from :func:`_valid_runs_of`.
    settings : BakeSettings
    tangent : bool
        Tangent-space normals (background (0, 0, 1)) rather than object space ((0, 0, 0)).

    Returns
    -------
    maps : dict of str to ndarray of shape (H, W, C), float32
        Means of the valid samples; normals unit (several samples), in [-1, 1] then encoded
        (v + 1) / 2, green flipped for ``y="directx"``, the background on invalid texels; ao 1
        on invalid texels; bump from height (:func:`._maps.height_gradient`).
    ranges : dict of str to [float, float]
        Per map, [min, max] over valid texels and all channels, before padding; empty when no
        texel is valid.
    """
    s = settings
    h, w = s.shape
    want = set(s.maps)
    # with one sample a sum is its value and every normal already unit: x / 1 is x, skip those steps
    single = s.samples == 1
    sums = acc.sums
    n_valid = (
        acc.n_valid
        if acc.n_valid.dtype == np.uint8 and acc.n_valid.flags.c_contiguous
        else np.ascontiguousarray(acc.n_valid, dtype=np.uint8)
    )
    maps: dict[str, np.ndarray] = {}
    ranges: dict[str, list | None] = {}
    height = _sum_array(sums, "height")
    if "height" in want or not single:
        ranges["height"] = _build(height, 1, runs, n_valid, divide=not single)
    height = height.reshape(h, w)
    if "height" in want:
        maps["height"] = height[..., None]
    if "bump" in want:
        maps["bump"] = height_gradient(height, acc.chart.reshape(h, w))
        ranges["bump"] = _build(maps["bump"], 2, runs)
    if "normal" in want:
        nrm = _sum_array(sums, "normal")
        # the background as numpy encodes it: (b * (-1 on green for DirectX) + 1) * 0.5 in float32
        background = np.array([0.0, 0.0, 1.0] if tangent else [0.0, 0.0, 0.0], np.float32)
        if s.y == "directx":
            background[1] *= -1.0
        background += 1.0
        background *= 0.5
        ranges["normal"] = _build(
            nrm, 3, runs, normalise=not single, flip=s.y == "directx", encode=True, background=tuple(background)
        )
        maps["normal"] = nrm.reshape(h, w, 3)
    if "ao" in want:
        ao = _sum_array(sums, "ao")
        ranges["ao"] = _build(ao, 1, runs, n_valid, divide=not single, background=(1.0,))
        maps["ao"] = ao.reshape(h, w, 1)
    if "position" in want:
        position = _sum_array(sums, "position")
        ranges["position"] = _build(position, 3, runs, n_valid, divide=not single)
        maps["position"] = position.reshape(h, w, 3)
    if "curvature" in want:
        curvature = _sum_array(sums, "curvature")
        ranges["curvature"] = _build(curvature, 1, runs, n_valid, divide=not single)
        maps["curvature"] = curvature.reshape(h, w, 1)
    ordered = {name: maps[name] for name in s.maps}
    if not len(runs):
        return ordered, {}
    return ordered, {name: ranges[name] for name in s.maps}
