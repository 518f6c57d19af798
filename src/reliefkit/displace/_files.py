"""``displace_files``: paths in, displaced mesh out (used by the CLI and by batch)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from .._outputs import check_output_file
from .._progress import ProgressCallback, report
from ..errors import InputError
from ..mesh import MESH_SUFFIXES, Mesh, load_mesh, save_mesh
from ..textures import load_texture
from ._displace import DisplaceSettings, displace

__all__ = ["displace_files"]


def _decimate(mesh: Mesh, faces: int) -> Mesh:
    import fast_simplification

    if faces >= mesh.n_faces:
        return mesh
    v, f = fast_simplification.simplify(
        mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32), target_reduction=1.0 - faces / mesh.n_faces
    )
    return Mesh(v.astype(np.float64), f.astype(np.int64))


def displace_files(
    low: str | os.PathLike,
    out: str | os.PathLike,
    *,
    height: str | os.PathLike | None = None,
    solid: str | None = None,
    vector: str | os.PathLike | None = None,
    scale: float = 0.05,
    midlevel: float = 0.5,
    scheme: str = "loop",
    level: int | None = None,
    max_edge: float | str | None = None,
    normals: str = "low",
    frequency: float = 4.0,
    address_mode: str = "wrap",
    vector_space: str = "tangent",
    preview_faces: int | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Displace the mesh at ``low`` and write the result to ``out``.

    Parameters
    ----------
    low : path
        Coarse mesh (OBJ, PLY, GLB, OFF, STL).
    out : path
        Output mesh; its suffix picks the format. Written atomically; never the input.
    height, solid, vector :
        Exactly one displacement source (see :func:`reliefkit.displace.displace`).
    preview_faces : int, optional
        Also write ``<out stem>.preview<suffix>``, decimated to about this many faces
        (fast-simplification; UVs are not kept in the preview).
    Other parameters as :class:`DisplaceSettings`.

    Returns
    -------
    dict
        Summary: inputs, outputs, settings, faces in/out, max displacement,
        watertight, seconds.
    """
    t0 = time.perf_counter()
    low_path, out_path = Path(low), Path(out)
    if out_path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"output {out_path} must end in one of {', '.join(MESH_SUFFIXES)}")
    check_output_file(out_path, low_path, height, vector)
    if level is None and max_edge is None:
        max_edge = "auto" if (height is not None or vector is not None) else None
        if max_edge is None:
            level = 3
    settings = DisplaceSettings(scale=scale, midlevel=midlevel, scheme=scheme, level=level, max_edge=max_edge,
                                normals=normals, frequency=frequency, address_mode=address_mode,
                                vector_space=vector_space)
    mesh = load_mesh(low_path)
    height_tex = load_texture(height) if height is not None else None
    vector_tex = load_texture(vector) if vector is not None else None
    if solid is not None:
        from ..textures import procedural_names

        if solid not in procedural_names():
            raise InputError(f"unknown solid texture {solid!r}: use one of {', '.join(procedural_names())}")
    result = displace(mesh, height=height_tex, solid=solid, vector=vector_tex, settings=settings, progress=progress)
    t_write = time.perf_counter()
    save_mesh(result.mesh, out_path)
    outputs = [str(out_path)]
    if preview_faces:
        preview = out_path.with_name(f"{out_path.stem}.preview{out_path.suffix}")
        save_mesh(_decimate(result.mesh, preview_faces), preview)
        outputs.append(str(preview))
    seconds = dict(result.seconds)
    seconds["write"] = time.perf_counter() - t_write
    seconds["total"] = time.perf_counter() - t0
    report(progress, 3, 3, "written")
    summary = result.summary()
    summary.update({
        "input": str(low_path),
        "height": None if height is None else str(height),
        "solid": solid,
        "vector": None if vector is None else str(vector),
        "outputs": outputs,
        "settings": settings.to_dict(),
        "seconds": seconds,
    })
    return summary
