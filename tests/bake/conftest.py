"""Fixtures of the bake tests: an analytic height field over a flat LOW (the unit square).

The helpers live here, not in an importable module, so the tests work under any
pytest import mode; tests reach them through the ``field`` fixture.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from reliefkit import Mesh

AMPLITUDE = 0.03  # of the height field, mesh units (LOW is the unit square)


def height_field(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """g(x, y): a smooth bump pattern, two periods across the square."""
    return AMPLITUDE * np.sin(2 * np.pi * (x + 0.1)) * np.cos(2 * np.pi * (y - 0.2))


def height_field_gradient(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    gx = AMPLITUDE * 2 * np.pi * np.cos(2 * np.pi * (x + 0.1)) * np.cos(2 * np.pi * (y - 0.2))
    gy = -AMPLITUDE * 2 * np.pi * np.sin(2 * np.pi * (x + 0.1)) * np.sin(2 * np.pi * (y - 0.2))
    return gx, gy


def grid(n: int, z=None) -> Mesh:
    """The unit square [0, 1]^2 in z = 0 as an n x n grid, uv = (x, y), optionally lifted to z(x, y)."""
    t = np.linspace(0.0, 1.0, n + 1)
    x, y = np.meshgrid(t, t)
    zz = np.zeros_like(x) if z is None else z(x, y)
    v = np.stack([x.ravel(), y.ravel(), zz.ravel()], axis=1)
    i = np.arange(n * (n + 1)).reshape(n, n + 1)[:, :n].ravel()
    f = np.concatenate([np.stack([i, i + 1, i + n + 2], 1), np.stack([i, i + n + 2, i + n + 1], 1)])
    return Mesh(v, f, v[:, :2].copy(), f.copy())


@pytest.fixture(scope="session")
def field() -> SimpleNamespace:
    """The analytic height field: ``amplitude``, ``height(x, y)``, ``gradient(x, y)``, ``grid(n, z)``."""
    return SimpleNamespace(amplitude=AMPLITUDE, height=height_field, gradient=height_field_gradient, grid=grid)


@pytest.fixture(scope="session")
def flat_low() -> Mesh:
    return grid(4)


@pytest.fixture(scope="session")
def field_high() -> Mesh:
    return grid(200, height_field)
