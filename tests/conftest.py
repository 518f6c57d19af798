"""Shared fixtures: real test data (see tests/data/README.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def sample_mesh_path():
    """``sample_mesh_path(name)``: a mesh from pymeshlab's bundled samples (bunny.obj, bunny10k_textured.obj, ...).

    A fixture rather than a function because tests in folders with their own
    conftest.py cannot import this one.
    """
    import pymeshlab

    folder = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"

    def path(name: str) -> Path:
        return folder / name

    return path


@pytest.fixture(scope="session")
def spot_path() -> Path:
    return DATA / "spot.obj"


@pytest.fixture(scope="session")
def spot(spot_path):
    from reliefkit import load_mesh

    return load_mesh(spot_path)


@pytest.fixture(scope="session")
def brick() -> np.ndarray:
    """scikit-image's brick photograph, 512x512, float32 in [0, 1]."""
    import skimage.data

    return skimage.data.brick().astype(np.float32) / 255.0


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items):
    """Modules holding a ``slow`` test run first, each module's tests staying together and in order.

    Under xdist the run ends when the busiest worker does: a long test started
    last keeps one worker busy while the other waits. Started first, the slow
    modules leave the short tests to fill both workers at the end. Sorting by
    module keeps module-scoped fixtures to one setup per worker.
    """
    slow = {item.nodeid.split("::")[0] for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.nodeid.split("::")[0] not in slow)  # stable: the rest keep their order
