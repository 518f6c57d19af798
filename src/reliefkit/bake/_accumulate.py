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
from ._maps import UVLayout, _row_words, height_gradient, pad_plan
from ._result import BakeResult
from ._settings import BakeSettings

__all__ = [
    "Accumulation",
    "finish",
    "SUM_CHANNELS",
    "COUNTS",
    "PER_TEXEL",
    "WINDOW_START",
    "WINDOW_END",
    "INWARD",
    "SKEWED",
]

#: Channels of the summed quantities, per map that needs them (``height`` is always summed).
SUM_CHANNELS = {"height": 1, "normal": 3, "ao": 1, "position": 3, "curvature": 1}
#: Per-texel counts: samples with a value, samples whose ray hit, samples on LOW's UVs.
COUNTS = ("n_valid", "n_hit", "n_cov")
#: Every per-texel array of an accumulation (what a tile file holds besides the sums).
PER_TEXEL = COUNTS + ("chart", "face", "flags")
#: Bits of ``Accumulation.flags``: a sample's hit at the start / the end of the ray window, a sample
#: whose HIGH normal points into LOW's surface, one whose tangent-space z < 0 though it does not.
WINDOW_START, WINDOW_END, INWARD, SKEWED = 1, 2, 4, 8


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
    face : ndarray of shape (n,), int32
        LOW face that covered the texel (its last sample's; -1: none), for padding by
        adjacent faces.
    flags : ndarray of shape (n,), uint8
        What was seen in the texel's samples, bits :data:`WINDOW_START` and :data:`WINDOW_END`
        (a hit within ``_bake._WINDOW_END`` of the window's start or end), :data:`INWARD`
        (HIGH's normal against LOW's) and :data:`SKEWED` (tangent-space z < 0 from a skewed
        tangent frame, the normal itself facing outwards).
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
    face: np.ndarray
    flags: np.ndarray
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
            face=np.full(n, -1, np.int32),
            flags=np.zeros(n, np.uint8),
            width=settings.shape[1],
        )

    def to_npz_bytes(self, meta: dict) -> bytes:
        """The arrays and ``meta`` (JSON) as an uncompressed .npz."""
        buf = io.BytesIO()
        arrays = {f"sum_{k}": v for k, v in self.sums.items()}
        arrays |= {name: getattr(self, name) for name in PER_TEXEL}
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


def finish(acc: Accumulation, *, settings: BakeSettings, tangent: bool, layout: UVLayout | None = None) -> BakeResult:
    """Maps, coverage and statistics from the sums of a whole map (``acc`` is consumed).

    ``layout``: LOW's UV layout at the map's size (:func:`._maps.uv_layout`), which padding
    by adjacent faces needs.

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
    # What padding fills and from where depends on the coverage (and LOW) only: on a big map it is
    # found on another core (the kernels hold no GIL) while this thread builds the maps.
    # timings["padding"] is then what is left of it: the wait, if any, and applying it.
    pool = plan = None
    plan_args = (valid.reshape(h, w), s.padding, s.padding_mode)
    plan_kw = {"face": acc.face, "layout": layout}
    if s.padding > 0 and h * w >= _PAD_ASIDE_TEXELS:
        pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="reliefkit-pad")
        plan = pool.submit(pad_plan, *plan_args, **plan_kw)
    try:
        kernel_chart = acc.chart.dtype == np.int32 and acc.chart.flags.c_contiguous
        runs = _valid_runs_of(valid, acc.chart if kernel_chart else _NO_CHART)  # chart -1 where invalid
        if not kernel_chart:
            np.copyto(acc.chart, np.int32(-1), where=~valid)
        maps, ranges = _maps_and_ranges(acc, runs, settings=s, tangent=tangent)
        timings["maps"] = timings.get("maps", 0.0) + time.perf_counter() - t0
        t0 = time.perf_counter()
        padded = None
        if s.padding > 0:
            padded = plan.result() if plan is not None else pad_plan(*plan_args, **plan_kw)
            # what a value read in another chart means: tangent-space normals and UV slopes turn with the chart
            kind_of = {"normal": "tangent" if tangent else "plain", "bump": "bump"}
            kinds = [kind_of.get(name, "plain") for name in maps]
            padded.apply(list(maps.values()), kinds, y=s.y)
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
    quality, advice = _quality(acc, maps, valid, settings=s, front=front, rear=rear)
    messages += advice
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
        "padding_texels": padded.counts if padded is not None else None,
        "early_hit_texels": early,
        **quality,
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


#: Charts listed per kind of suspect texel in the statistics (the ones holding the most).
_WHERE_CHARTS = 5


def _where(texels: np.ndarray, chart: np.ndarray, shape: tuple[int, int]) -> list[dict]:
    """The UV charts holding ``texels`` (flat indices), the most first: JSON-ready.

    Each entry: ``chart`` (its number, :func:`._maps.uv_charts`), ``texels`` (of ``texels`` in it),
    ``chart_texels`` (the chart's baked texels) and ``uv`` (the mean (u, v) of its ``texels``).
    """
    h, w = shape
    charts = chart[texels]
    count = np.bincount(charts, minlength=1)
    top = np.argsort(-count, kind="stable")[:_WHERE_CHARTS]
    top = top[count[top] > 0]
    size = np.bincount(chart[chart >= 0], minlength=len(count))
    rows, cols = np.divmod(texels, w)
    out = []
    for c in top:
        sel = charts == c
        u = float((cols[sel] + 0.5).mean() / w)
        v = float(1.0 - (rows[sel] + 0.5).mean() / h)
        out.append({"chart": int(c), "texels": int(count[c]), "chart_texels": int(size[c]), "uv": [u, v]})
    return out


def _in_charts(where: list[dict]) -> str:
    """``"most in UV chart 12 (40 of its 350 texels, around u, v = 0.412, 0.733)"``: where to look first."""
    top = where[0]
    return (
        f"the most in UV chart {top['chart']} ({top['texels']} of its {top['chart_texels']} texels, around "
        f"u, v = {top['uv'][0]:.3f}, {top['uv'][1]:.3f})"
    )


# Suspect texels are always counted in bake.json; a warning is printed only from this fraction of the baked
# texels up (1 in 10,000): a single suspect texel of a 1024^2 map is no advice worth a line, a ring around an eye is
_WARN_FRACTION = 1e-4


def _quality(
    acc: Accumulation, maps: dict, valid: np.ndarray, *, settings: BakeSettings, front: float | None, rear: float
) -> tuple[dict, list[str]]:
    """Statistics of the suspect texels (``flags``), and a one-line warning for each kind present.

    ``inward``: texels with a sample whose HIGH normal points into LOW's surface (their normal
    map texel tilts more than 90 degrees from LOW's normal), of them ``missed``: all of whose
    rays missed, the closest point of HIGH standing in. ``skewed_frame`` (tangent space): a
    tangent-space z < 0 though the normal faces outwards: LOW's tangent is nearly parallel to
    its normal there, which a renderer that orthonormalises the frame reads as inward.
    ``window_end``: a sample's hit within ``_bake._WINDOW_END`` of the window's ``start`` (height
    ~ front) or ``end`` (height ~ -rear), and the height range of the other texels. Each kind is
    warned of only from ``_WARN_FRACTION`` of the baked texels up.
    """
    s = settings
    shape = s.shape
    flags, chart = acc.flags, acc.chart
    suspect = np.flatnonzero(flags)
    suspect = suspect[valid[suspect]]
    bits = flags[suspect]
    stats: dict = {}
    messages: list[str] = []
    baked = max(int(np.count_nonzero(valid)), 1)
    loud = max(1, int(np.ceil(_WARN_FRACTION * baked)))
    if "normal" in s.maps:
        inward = suspect[(bits & INWARD) != 0]
        missed = int(np.count_nonzero(acc.n_hit[inward] == 0))
        stats["inward_texels"] = {
            "texels": len(inward),
            "fraction": len(inward) / baked,
            "missed": missed,
            "charts": _where(inward, chart, shape),
        }
        if len(inward) >= loud:
            if s.hit == "first":
                fix = "rays met the back of a thin part of HIGH or started inside it: try --hit nearest"
            else:
                fix = "HIGH turns away from LOW there (a thin or folded part LOW's few faces do not follow): give LOW more faces"
            if missed:
                fix += f"; {missed} of them are rays that missed, filled from the closest point of HIGH: widen --rear or use --miss mark"
            messages.append(
                f"{len(inward)} texels ({100 * len(inward) / baked:.2f}%) of the normal map point into LOW's surface "
                f"(more than 90 degrees from LOW's normal), {_in_charts(stats['inward_texels']['charts'])}: {fix}"
            )
        if s.normal_space == "tangent":
            skewed = suspect[(bits & (SKEWED | INWARD)) == SKEWED]
            stats["skewed_frame_texels"] = {
                "texels": len(skewed),
                "fraction": len(skewed) / baked,
                "charts": _where(skewed, chart, shape),
            }
            if len(skewed) >= loud:
                messages.append(
                    f"{len(skewed)} texels have tangent-space z < 0 although their normal faces outwards: LOW's "
                    f"tangent is nearly parallel to its normal there (faces whose vertex normals differ widely), "
                    f"{_in_charts(stats['skewed_frame_texels']['charts'])}; a renderer that "
                    "orthonormalises the tangent frame reads them as pointing inwards: give LOW more faces there"
                )
    start = suspect[(bits & WINDOW_START) != 0]
    end = suspect[(bits & WINDOW_END) != 0]
    ends = np.union1d(start, end)
    others = None
    if len(ends) and "height" in maps:
        keep = valid.copy()
        keep[ends] = False
        rest = maps["height"].reshape(-1)[keep]
        others = [float(rest.min()), float(rest.max())] if len(rest) else None
    stats["window_end_texels"] = {
        "start": len(start),
        "end": len(end),
        "height_range_of_others": others,
        "charts": _where(ends, chart, shape),
    }
    if len(ends) >= loud:
        window = (
            f"+{front:.4g} / -{rear:.4g}" if front is not None else f"the cage / -{rear:.4g}"
        )  # front is None with a cage
        spread = f" (the other texels span {others[0]:.4g} to {others[1]:.4g})" if others is not None else ""
        messages.append(
            f"{len(ends)} texels' hit lies at an end of the ray window ({len(start)} at its start, {len(end)} at its "
            f"end, {window} mesh units), {_in_charts(stats['window_end_texels']['charts'])}: HIGH reaches "
            f"beyond the window there, or the window reaches another part of HIGH; their heights set the height "
            f"range{spread}: widen --front / --rear if the relief is deeper, narrow them if it is not"
        )
    return stats, messages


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
