"""What a bake returns: the maps, the coverage, the statistics, the settings used and the timings."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._settings import BakeSettings

__all__ = ["BakeResult"]


@dataclass(frozen=True, kw_only=True)
class BakeResult:
    """The baked maps and what happened.

    Every map is float32 of shape (H, W, C), row 0 at the top (docs/conventions.md),
    already padded by ``settings.padding`` texels.

    Attributes
    ----------
    maps : dict of str to ndarray
        ``normal`` (H, W, 3) colour-encoded in [0, 1] (``rgb = (n + 1) / 2``,
        green per ``settings.y``); ``height`` (H, W, 1) signed distance from LOW
        to HIGH along LOW's normal, mesh units (0 where nothing was baked);
        ``bump`` (H, W, 2) (b_u, b_v) = dh/du, dh/dv, mesh units per UV unit;
        ``ao`` (H, W, 1) unoccluded fraction in [0, 1]; ``position`` (H, W, 3)
        object-space point on HIGH, mesh units; ``curvature`` (H, W, 1) mean
        curvature of HIGH, 1 / mesh units (positive where convex).
    uv_coverage : ndarray of shape (H, W), float32
        Fraction of each texel's samples that fall on LOW's UV layout.
    coverage : ndarray of shape (H, W), float32
        Fraction of each texel's samples whose ray hit HIGH inside the window.
    stats : dict
        JSON-ready facts: size, the resolved ``front``/``rear``/``ao_distance``
        (mesh units; ``front`` None with a cage, whose distances are in
        ``cage``), rays, miss rate, covered texels, ranges per map, UV overlap
        and texels outside [0, 1], early hits, warnings, HIGH's and LOW's sizes.
    settings : BakeSettings
        The settings used, their defaults filled in (:meth:`BakeSettings.for_cage`).
    timings : dict of str to float
        Seconds per phase (``scene``, ``probe``, ``raster``, ``rays``, ``shade``,
        ``maps``, ``padding``, ... and ``total``).
    """

    maps: dict = field(repr=False)
    uv_coverage: np.ndarray = field(repr=False)
    coverage: np.ndarray = field(repr=False)
    stats: dict
    settings: BakeSettings
    timings: dict = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """``stage``, ``settings`` (as :meth:`BakeSettings.to_dict`), ``stats`` and ``timings``: JSON-ready.

        What ``bake.json`` holds besides the files (``inputs``, ``outputs``, ``encodings``).
        """
        return {
            "stage": "bake",
            "settings": self.settings.to_dict(),
            "stats": copy.deepcopy(self.stats),
            "timings": dict(self.timings),
        }
