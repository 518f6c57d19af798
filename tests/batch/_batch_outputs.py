"""Comparing batch outputs across runs: file bytes, with JSON sidecars less what differs by nature."""

from __future__ import annotations

import json
from pathlib import Path


def normalised_bytes(path: Path, root: Path) -> bytes:
    """File bytes; for a JSON sidecar, less its timings and with the output folder ``root`` renamed."""
    if path.suffix != ".json":
        return path.read_bytes()

    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k not in ("timings", "seconds")}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value.replace(str(root), "<out>") if isinstance(value, str) else value

    return json.dumps(strip(json.loads(path.read_text())), sort_keys=True).encode()
