"""Fixtures of the compare tests: small analytic scenes rendered once per module."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from _compare_shapes import bumpy_sphere as make_bumpy_sphere

from reliefkit.mesh import Mesh


@pytest.fixture(scope="session")
def icosphere():
    """A unit icosphere (10,242 vertices): its silhouette is within 5e-5 of the true sphere's."""
    ico = trimesh.creation.icosphere(subdivisions=5)
    return np.asarray(ico.vertices), np.asarray(ico.faces)


@pytest.fixture(scope="session")
def sphere_mesh(icosphere):
    def make(radius: float, centre=(0.0, 0.0, 0.0)) -> Mesh:
        v, f = icosphere
        return Mesh(v * radius + np.asarray(centre, float), f)

    return make


@pytest.fixture(scope="session")
def bumpy_sphere():
    """A unit sphere with strong egg-crate bumps (its mesh and height map, ``_compare_shapes.bumpy_sphere``)."""
    return make_bumpy_sphere()
