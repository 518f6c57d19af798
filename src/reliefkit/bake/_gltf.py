"""glTF 2.0 binary export of LOW with its baked tangent-space normal map and tangents.

glTF wants one vertex per distinct (position, UV, normal, tangent) corner; the
tangent is MikkTSpace's per corner with w = bitangent sign (glTF 2.0 spec,
"Meshes": TANGENT XYZW, bitangent = cross(normal, tangent.xyz) * tangent.w), and
the normal texture is tangent space with green up (OpenGL), which is what we bake
by default. trimesh writes the file (PBR material with ``normalTexture``); its
exporter only knows application attributes (``_NAME``), so the ``_TANGENT``
accessor is renamed ``TANGENT`` in the GLB's JSON chunk afterwards.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..mesh import Mesh, vertex_normals, weld
from ..textures import Texture, check_normal_map

__all__ = ["export_gltf"]


def _rename_tangent(glb: bytes) -> bytes:
    magic, version, _ = struct.unpack_from("<4sII", glb, 0)
    if magic != b"glTF" or version != 2:
        raise ValueError("trimesh did not write a glTF 2.0 binary")
    json_len, json_type = struct.unpack_from("<I4s", glb, 12)
    doc = json.loads(glb[20 : 20 + json_len])
    for mesh in doc.get("meshes", []):
        for prim in mesh["primitives"]:
            if "_TANGENT" in prim["attributes"]:
                prim["attributes"]["TANGENT"] = prim["attributes"].pop("_TANGENT")
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    rest = glb[20 + json_len :]
    total = 12 + 8 + len(text) + len(rest)
    return struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(text), json_type) + text + rest


def export_gltf(low: Mesh, normal_map: np.ndarray, corner_tangents: np.ndarray, path: str | os.PathLike) -> Path:
    """Write LOW, its normal map and MikkTSpace tangents as a ``.glb`` (atomic).

    Parameters
    ----------
    low : Mesh
        The mesh the map was baked on (with UVs).
    normal_map : ndarray of shape (H, W, 3)
        Tangent-space normal map in [0, 1], OpenGL green (glTF's convention).
    corner_tangents : ndarray of shape (m, 3, 4)
        MikkTSpace tangents and signs per face corner (:func:`reliefkit.mesh.tangents`).
    path : path-like
        Output ``.glb``.

    Returns
    -------
    Path
    """
    import trimesh
    from PIL import Image

    # a grey map (a height map by mistake) must fail here with a message, not as PIL's shape error
    normal_map = check_normal_map(Texture(normal_map), "the .glb's normal map").data[..., :3]
    normals = vertex_normals(low.vertices, low.faces)
    m = low.n_faces
    corners = np.concatenate(
        [
            low.faces.reshape(-1, 1).astype(np.float64),
            low.uv_faces.reshape(-1, 1).astype(np.float64),
            corner_tangents.reshape(-1, 4).astype(np.float32).astype(np.float64),
        ],
        axis=1,
    )
    uniq, inverse = weld(corners)
    vi, ti = uniq[:, 0].astype(np.int64), uniq[:, 1].astype(np.int64)
    image = Image.fromarray(np.round(np.clip(normal_map, 0, 1) * 255).astype(np.uint8), mode="RGB")
    material = trimesh.visual.material.PBRMaterial(
        name="baked", baseColorFactor=[200, 200, 200, 255], metallicFactor=0.0, roughnessFactor=0.6, normalTexture=image
    )
    visual = trimesh.visual.TextureVisuals(uv=low.uvs[ti], material=material)
    tm = trimesh.Trimesh(
        low.vertices[vi], inverse.reshape(m, 3), vertex_normals=normals[vi], visual=visual, process=False
    )
    tm.vertex_attributes["_TANGENT"] = uniq[:, 2:6].astype(np.float32)
    glb = tm.export(file_type="glb", include_normals=True)
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(_rename_tangent(glb))
    return path
