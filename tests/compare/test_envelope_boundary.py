"""The validity envelope finds a boundary known on paper.

A plane rippled by a 1D sine of amplitude a and wavelength lambda, lit across
the ripples at elevation e: a ridge shadows the next trough exactly when the
light is flatter than the steepest slope, tan(e) < 2 pi a / lambda. Bump
mapping has no self-shadowing at all, so its self-shadow error is zero if and
only if tan(e) >= 2 pi a / lambda. The envelope over amplitude x elevation with
a zero self-shadow budget must put its boundary there, within one grid cell.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.compare import CompareSettings, compare_sweep, parse_budget, parse_sweep, validity_envelope
from reliefkit.mesh import Plane

PERIODS = 8
WAVELENGTH = 2.0 / PERIODS  # 8 periods across the 2 x 2 plane
AMPLITUDES = (0.0, 0.01, 0.02, 0.03, 0.04, 0.05)  # the compare amplitude: displacement = amplitude (h - 0.5)
ELEVATIONS = (8.0, 14.0, 20.0, 26.0, 32.0, 38.0)


@pytest.mark.slow
def test_envelope_boundary_matches_the_sine_planes_self_shadow_condition():
    n = 512
    s = (np.arange(n) + 0.5) / n
    height = np.tile((0.5 + 0.5 * np.sin(2 * np.pi * PERIODS * s))[None, :], (n, 1)).astype(np.float32)
    settings = CompareSettings(
        width=96,
        height_px=96,
        light_azimuth=0.0,
        camera_azimuth=-90.0,
        camera_elevation=60.0,
        ground=False,
        max_edge=None,
        level=5,
    )
    axes = (
        parse_sweep("amplitude=" + ",".join(map(str, AMPLITUDES))),
        parse_sweep("light_elevation=" + ",".join(map(str, ELEVATIONS))),
    )
    results = compare_sweep(
        Plane(width=2, height=2).tessellate(8, 8), height, sweep=axes, settings=settings, metrics=["self_shadow"]
    )
    envelope = validity_envelope(
        [r.to_dict() for r in results], peak_to_peak=1.0, wavelength=WAVELENGTH, budget=parse_budget("self-shadow=0%")
    )
    assert envelope.angle_name == "light_elevation" and list(envelope.angles) == list(ELEVATIONS)
    step = AMPLITUDES[1] - AMPLITUDES[0]
    for elevation, found in zip(envelope.angles, envelope.max_valid_amplitude):
        # the sine's amplitude is amplitude / 2: no ridge shadows while pi amplitude / lambda <= tan(e)
        exact = WAVELENGTH * math.tan(math.radians(elevation)) / math.pi
        expected = max((a for a in AMPLITUDES if a <= exact), default=None)
        assert found is not None and expected is not None
        assert abs(found - expected) <= step + 1e-9, (elevation, found, exact)
