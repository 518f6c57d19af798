"""Library warnings that are advice to the user (overlapping UVs, ...) become ``relief: warning:`` lines."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

from ._progress import console


@contextlib.contextmanager
def advice_warnings(*categories: type[Warning]) -> Iterator[None]:
    """Collect warnings of ``categories`` while the block runs and print each as one line after it.

    Other warnings are re-issued unchanged, so test suites that turn warnings
    into errors still see them.
    """
    with warnings.catch_warnings(record=True) as caught:
        for category in categories:
            warnings.simplefilter("always", category)
        yield
    for w in caught:
        if issubclass(w.category, categories):
            console.print(f"relief: warning: {w.message}", highlight=False)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
