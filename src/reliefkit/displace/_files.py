"""``displace_files``: paths in, displaced mesh out (used by the CLI and by batch)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from .._outputs import check_output_file
from .._progress import ProgressCallback
from ..errors import InputError
from ..mesh import MESH_SUFFIXES, load_mesh, save_mesh, simplify
from ..mesh._simplify import check_face_count
from ..textures import load_texture
from ._displace import DisplaceSettings, displace

__all__ = ["displace_files"]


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
        (:func:`reliefkit.mesh.simplify`; UVs are not kept in the preview).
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
    if preview_faces:
        check_face_count(preview_faces)  # before the work, not after the main output is written
    if level is None and max_edge is None:
        # a map is refined to its texels; a solid texture has none, so a fixed uniform level
        if height is None and vector is None:
            level = 3
        else:
            max_edge = "auto"
    settings = DisplaceSettings(scale=scale, midlevel=midlevel, scheme=scheme, level=level, max_edge=max_edge,
                                normals=normals, frequency=frequency, address_mode=address_mode,
                                vector_space=vector_space)
    mesh = load_mesh(low_path)
    height_tex = load_texture(height) if height is not None else None
    vector_tex = load_texture(vector) if vector is not None else None
    result = displace(mesh, height=height_tex, solid=solid, vector=vector_tex, settings=settings, progress=progress)
    t_write = time.perf_counter()
    save_mesh(result.mesh, out_path)
    outputs = [str(out_path)]
    if preview_faces:
        preview = out_path.with_name(f"{out_path.stem}.preview{out_path.suffix}")
        save_mesh(simplify(result.mesh, faces=preview_faces), preview)
        outputs.append(str(preview))
    seconds = dict(result.seconds)
    seconds["write"] = time.perf_counter() - t_write
    seconds["total"] = time.perf_counter() - t0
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
