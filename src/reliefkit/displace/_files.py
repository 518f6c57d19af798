"""``displace_files``: paths in, displaced mesh out (used by the CLI and by batch)."""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path

from .._atomic import atomic_paths, check_writable
from .._outputs import check_output_file
from .._progress import ProgressCallback
from ..errors import InputError
from ..mesh import MeshWarning, check_face_count, check_mesh_output, is_watertight, load_mesh, save_mesh, simplify
from ..textures import load_texture
from ._displace import DisplaceSettings, displace

__all__ = ["displace_files", "preview_output"]


def preview_output(out: Path) -> Path:
    """The decimated preview's path beside ``out``: ``<stem>.preview<suffix>``."""
    return out.with_name(f"{out.stem}.preview{out.suffix}")


def displace_files(
    low: str | os.PathLike,
    out: str | os.PathLike,
    *,
    height: str | os.PathLike | None = None,
    solid: str | None = None,
    vector: str | os.PathLike | None = None,
    settings: DisplaceSettings | None = None,
    preview_faces: int | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Displace the mesh at ``low`` and write the result to ``out``.

    Parameters
    ----------
    low : path
        Coarse mesh (OBJ, PLY, GLB, OFF, STL).
    out : path
        Output mesh; its suffix picks the format. Written atomically (with the
        preview, as one set: both or neither are replaced); never the input.
    height, solid, vector :
        Exactly one displacement source (see :func:`reliefkit.displace.displace`).
    settings : DisplaceSettings, optional
        Every option of :func:`reliefkit.displace.displace` (default
        ``DisplaceSettings()``; its source-dependent defaults are filled in,
        :meth:`DisplaceSettings.for_source`).
    preview_faces : int, optional
        Also write ``<out stem>.preview<suffix>``, decimated to about this many faces
        (:func:`reliefkit.mesh.simplify`; UVs are not kept in the preview); at least 4.
        Neither output may be an input; missing parent folders are created.

    Returns
    -------
    dict
        Summary: inputs, outputs, settings, faces in/out, max displacement,
        watertight (of the main output), ``timings`` in seconds: ``load`` (the
        checks and reading the inputs), those of :class:`DisplaceResult`, ``write``
        (the outputs, with the preview's decimation) and ``total``.

    Raises
    ------
    InputError
        Before anything is written: an output (``out`` or the preview) that is an
        input, a folder or in a folder that cannot be written, a format that
        cannot hold the result's UVs (OFF, STL for a mesh with UVs), a bad
        option or input file.
    ProcessingError
        Writing failed (no space left, the file-size limit): neither output was
        replaced and no temporary is left.

    Warns
    -----
    reliefkit.mesh.MeshWarning
        A coarse mesh with inconsistently oriented faces (see :func:`displace`);
        a preview that decimation left non-watertight although the result is.
    """
    t0 = time.perf_counter()
    low_path, out_path = Path(low), Path(out)
    check_mesh_output(out_path, uvs=False)  # the format now; whether it holds UVs once LOW is read
    preview_path = preview_output(out_path) if preview_faces is not None else None
    # every file this writes, not only -o: the preview could be an input (even a read-only one)
    for path in (out_path, preview_path):
        if path is not None:
            check_output_file(path, low_path, height, vector)
            check_writable(path)  # a read-only folder is refused now, not after the work
    if preview_faces is not None:
        check_face_count(preview_faces)  # 0 too: before the work, not after the main output is written
    sources = [name for name, given in (("height", height), ("solid", solid), ("vector", vector)) if given is not None]
    if len(sources) != 1:
        raise InputError(
            "give exactly one of a height map (--height), a solid texture (--solid) or a vector map (--vector)"
        )
    settings = (DisplaceSettings() if settings is None else settings).for_source(sources[0])
    mesh = load_mesh(low_path)
    # the result keeps LOW's UVs; the preview has none (simplify drops them)
    check_mesh_output(out_path, uvs=mesh.has_uvs)
    settings.check_face_count(mesh.n_faces)  # LOW's faces x 4**level: refused before the maps are read
    height_tex = load_texture(height) if height is not None else None
    vector_tex = load_texture(vector) if vector is not None else None
    t_load = time.perf_counter()
    result = displace(mesh, height=height_tex, solid=solid, vector=vector_tex, settings=settings, progress=progress)
    t_write = time.perf_counter()
    outputs = [str(out_path)]
    preview = None
    # the mesh and its preview are one set: both are renamed into place once both are written, so an
    # interrupted run leaves the previous run's pair (or nothing), never a new mesh beside an old preview
    with atomic_paths() as group:
        save_mesh(result.mesh, group.path(out_path))
        if preview_path is not None:
            preview = simplify(result.mesh, faces=preview_faces)
            save_mesh(preview, group.path(preview_path))
            outputs.append(str(preview_path))
    if preview is not None and result.watertight and not is_watertight(preview.faces):
        # fast-simplification's collapses can pinch edges (4 faces on one edge); the preview
        # is only a look, so say it rather than fail, and the summary's "watertight" is the main output's
        warnings.warn(
            f"the preview {preview_path.name} ({preview.n_faces:,} faces) is not watertight (decimation made "
            "non-manifold edges); the main output is: use it, or try another --preview count",
            MeshWarning,
            stacklevel=2,
        )
    timings = {"load": t_load - t0, **result.timings}
    timings["write"] = time.perf_counter() - t_write
    timings["total"] = time.perf_counter() - t0
    summary = result.summary()
    summary.update(
        {
            "input": str(low_path),
            "height": None if height is None else str(height),
            "solid": solid,
            "vector": None if vector is None else str(vector),
            "outputs": outputs,
            "settings": result.settings.to_dict(),
            "timings": timings,
        }
    )
    return summary
