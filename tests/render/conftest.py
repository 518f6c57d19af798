"""Small scenes shared by the render tests."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from reliefkit.mesh import Mesh


@pytest.fixture(scope="session")
def unit_sphere() -> Mesh:
    """Icosphere of radius 1, 20,480 faces: its silhouette radius is within 0.02% of 1."""
    s = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    return Mesh(np.asarray(s.vertices), np.asarray(s.faces))


@pytest.fixture(scope="session")
def uv_sphere():
    """reliefkit's UV sphere (exact UVs and MikkTSpace-ready), radius 1."""
    from reliefkit.mesh import sphere

    return sphere(radius=1.0).tessellate(64, 32)
