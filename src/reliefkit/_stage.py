"""The shape every stage has: ``stage(inputs, settings=Settings()) -> Result`` and ``stage_files(paths, out, settings)``.

``displace``, ``bake``, ``render`` and ``compare`` each take their inputs
(meshes, textures, scenes) positionally, every option in one frozen settings
dataclass (whose fields declare their rules, ``reliefkit._settings``), and
return a result that holds the settings it used (its defaults filled in),
``timings`` (seconds per phase, floats) and ``summary()`` (a JSON-serialisable
dict of what a user reads: counts, ranges, outputs, timings). ``*_files`` takes
paths, the output, and the same settings, writes atomically and returns that
summary; batch jobs and the CLI call it.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

__all__ = ["StageResult"]


@runtime_checkable
class StageResult(Protocol):
    """What every stage returns (see the module notes)."""

    settings: Any
    timings: dict[str, float]

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable: the numbers a user reads, and ``timings``."""
        ...
