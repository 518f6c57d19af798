"""Seconds for MikkTSpace tangents (reliefkit.mesh.tangents) on ~100k and ~375k triangles.

Spot (tests/data/spot.obj) is midpoint-subdivided, positions and UVs alike,
so the result keeps spot's UV seams and mirrored faces. Also prints the time
of the default smooth normals alone (part of the tangents call) and of
``simplify``/``unwrap`` back to 5,000 faces (the ``relief lowpoly`` path).

Run: ``python benchmarks/tangents.py [--repeat 3]``. Target: 100k triangles in
well under a second.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from reliefkit.mesh import Mesh, load_mesh, simplify, tangents, unwrap, vertex_normals

SPOT = Path(__file__).resolve().parents[1] / "tests" / "data" / "spot.obj"


def _midpoints(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points with one midpoint per distinct edge appended; (m, 3) midpoint ids per face edge."""
    edges = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    unique, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    mids = 0.5 * (points[unique[:, 0]] + points[unique[:, 1]])
    return np.concatenate([points, mids]), len(points) + inverse.reshape(-1, 3)


def _split(faces: np.ndarray, mid: np.ndarray) -> np.ndarray:
    a, b, c = faces.T
    ab, bc, ca = mid.T
    return np.concatenate([np.stack(x, 1) for x in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])


def subdivide(mesh: Mesh) -> Mesh:
    """One 1-to-4 midpoint subdivision of positions and face-corner UVs."""
    vertices, vmid = _midpoints(mesh.vertices, mesh.faces)
    uvs, uvmid = _midpoints(mesh.uvs, mesh.uv_faces)
    return Mesh(vertices, _split(mesh.faces, vmid), uvs, _split(mesh.uv_faces, uvmid))


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    mesh = load_mesh(SPOT)
    for level in (2, 3):
        big = mesh
        for _ in range(level):
            big = subdivide(big)
        t_tan = best_of(args.repeat, lambda: tangents(big))
        t_nrm = best_of(args.repeat, lambda: vertex_normals(big.vertices, big.faces))
        print(f"tangents: {big.n_faces:>7,d} triangles  {t_tan:.3f} s  (of which smooth normals {t_nrm:.3f} s)")
    t_simp = best_of(1, lambda: simplify(big, faces=5000))
    low = simplify(big, faces=5000)
    t_unwrap = best_of(1, lambda: unwrap(low))
    print(f"simplify {big.n_faces:,d} -> {low.n_faces:,d} triangles  {t_simp:.3f} s; unwrap (xatlas) {t_unwrap:.3f} s")


if __name__ == "__main__":
    main()
