"""Fixtures of the batch tests: the toy job type, small real assets, job files."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # so pool processes find _batch_toy_jobs too

from _batch_toy_jobs import toy_files  # noqa: E402


@pytest.fixture
def toy_type():
    """Register the ``toy`` job type for one test."""
    from reliefkit.batch import register_job

    return register_job("toy", toy_files, outputs={"out": "{name}/out.txt"})


@pytest.fixture
def toy_assets(tmp_path) -> Path:
    """A folder with three small text assets."""
    folder = tmp_path / "assets"
    folder.mkdir()
    for name in ("a", "b", "c"):
        (folder / f"{name}.txt").write_text(f"asset {name}\n")
    return folder


def write_jobfile(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def real_assets(tmp_path_factory) -> dict[str, Path]:
    """Small real inputs: spot, pymeshlab's textured bunny, skimage textures at 64 px."""
    import pymeshlab
    import skimage.data

    from reliefkit.textures import save_texture

    folder = tmp_path_factory.mktemp("real-assets")
    textures = {}
    for name in ("brick", "gravel", "grass"):
        image = getattr(skimage.data, name)()[::8, ::8].astype(np.float32) / 255.0
        textures[name] = folder / f"{name}.png"
        save_texture(image, textures[name])
    return {
        "spot": Path(__file__).parents[1] / "data" / "spot.obj",
        # as tests/conftest.py's pymeshlab_sample (a conftest cannot import another)
        "bunny": Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny10k_textured.obj",
        **textures,
        "folder": folder,
    }
