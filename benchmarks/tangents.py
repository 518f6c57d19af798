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

from reliefkit.displace import refine_uniform
from reliefkit.mesh import load_mesh, simplify, tangents, unwrap, vertex_normals

SPOT = Path(__file__).resolve().parents[1] / "tests" / "data" / "spot.obj"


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
        big = refine_uniform(mesh, np.zeros((mesh.n_vertices, 0)), scheme="midpoint", level=level).mesh
        t_tan = best_of(args.repeat, lambda: tangents(big))
        t_nrm = best_of(args.repeat, lambda: vertex_normals(big.vertices, big.faces))
        print(f"tangents: {big.n_faces:>7,d} triangles  {t_tan:.3f} s  (of which smooth normals {t_nrm:.3f} s)")
    t_simp = best_of(1, lambda: simplify(big, faces=5000))
    low = simplify(big, faces=5000)
    t_unwrap = best_of(1, lambda: unwrap(low))
    print(f"simplify {big.n_faces:,d} -> {low.n_faces:,d} triangles  {t_simp:.3f} s; unwrap (xatlas) {t_unwrap:.3f} s")


if __name__ == "__main__":
    main()
