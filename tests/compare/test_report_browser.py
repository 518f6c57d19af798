"""A real report.html in headless Chromium: every picture loads, the verdict comes first.

Spot (tests/data) with scikit-image's brick photograph at 128 x 128 texels, rendered at
96 x 96 px over a 2 x 2 sweep of amplitude and view angle, so that the page has every
kind of picture (renders, zooms, sweep plots, the envelope). Chromium runs twice: once
for a screenshot of the page as it is (kept in the test's folder), once with
``--dump-dom`` on a copy of the page whose small script writes what it found into the
DOM after the page has loaded.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from skimage.transform import resize

from reliefkit.compare import CompareSettings, compare_files
from reliefkit.textures import load_texture, save_texture

CHROMIUM = "/usr/bin/chromium"

# CI installs chromium (.ci/run), so there a missing browser is a failure, not a skip
pytestmark = pytest.mark.skipif(
    not os.path.exists(CHROMIUM) and not os.environ.get("CI"),
    reason=f"Debian's chromium is not installed at {CHROMIUM} (apt-get install chromium)",
)

WINDOW = (1280, 2000)

# run after the load event, when every <img> has been decoded or has failed
CHECKS = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                   .map(function (i) { return i.title || i.alt; });
  var verdict = document.getElementById('verdict'), table = document.querySelector('table');
  var before = !!(verdict && table &&
                  (verdict.compareDocumentPosition(table) & Node.DOCUMENT_POSITION_FOLLOWING));
  document.body.setAttribute('data-checks', JSON.stringify({
    images: imgs.length, broken: broken, before_table: before,
    verdict: verdict ? verdict.textContent : null,
    verdict_top: verdict ? verdict.getBoundingClientRect().top : null}));
});
</script>"""


def _chromium(profile: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        *args,
    ]
    return subprocess.run(cmd, check=True, timeout=120, capture_output=True, text=True)


@pytest.fixture(scope="module")
def spot_report(tmp_path_factory, spot_path, brick):
    d = tmp_path_factory.mktemp("spot_report")
    height = save_texture(
        resize(brick, (128, 128), anti_aliasing=True).astype(np.float32), d / "brick.png", bit_depth=16
    )
    out = d / "report"
    compare_files(
        spot_path,
        out,
        height=height,
        sweep=("amplitude=0:0.08:2", "view_angle=60,75"),
        settings=CompareSettings(up=(0.0, 1.0, 0.0), width=96, height_px=96, camera_azimuth=35.0, light_azimuth=70.0),
    )
    return out / "report.html"


@pytest.mark.slow
def test_report_in_headless_chromium_loads_every_picture_and_says_the_verdict_first(spot_report, tmp_path):
    profile = tmp_path / "profile"
    shot = tmp_path / "report_top.png"  # kept: what the page looks like
    _chromium(profile, f"--screenshot={shot}", f"--window-size={WINDOW[0]},{WINDOW[1]}", spot_report.as_uri())
    checked = tmp_path / "report_checked.html"  # beside the screenshot, not in the report folder
    checked.write_text(spot_report.read_text(encoding="utf-8").replace("</body>", CHECKS + "</body>"), encoding="utf-8")
    # the page's pictures are inlined (data: URIs), so the copy shows the same page from anywhere
    dom = _chromium(profile, f"--window-size={WINDOW[0]},{WINDOW[1]}", "--dump-dom", checked.as_uri()).stdout
    shutil.rmtree(profile, ignore_errors=True)

    found = re.search(r'data-checks="([^"]*)"', dom)
    assert found, "the check script did not run"
    checks = json.loads(html.unescape(found.group(1)))
    # renders, five zooms at most, sweep plots, angles, attribution, envelope and the hidden sweep points
    assert checks["images"] >= 4 * 5 + 5, checks["images"]
    assert checks["broken"] == []
    assert checks["before_table"]
    assert checks["verdict"].startswith("At amplitude 0.08 mesh units (")
    assert "Bump mapping stays within your budget (" in checks["verdict"]
    assert 0 <= checks["verdict_top"] < WINDOW[1] / 4  # at the top of the first screen
    img = load_texture(shot).data[..., :3]
    assert img.shape[:2] == (WINDOW[1], WINDOW[0])
    # not blank: the renders and heat maps give many distinct colours
    assert len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 200
