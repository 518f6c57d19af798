"""docs/options.md is what the settings' rules say today (regenerate: python docs/make_options.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_docs_options_md_matches_the_settings_rules():
    spec = importlib.util.spec_from_file_location("make_options", ROOT / "docs" / "make_options.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert (ROOT / "docs" / "options.md").read_text(encoding="utf-8") == module.options_markdown(), (
        "docs/options.md is stale: run python docs/make_options.py"
    )
