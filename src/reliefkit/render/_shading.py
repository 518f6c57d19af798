"""Surface attributes at ray hits and the shading-normal math of the techniques (``_techniques``).

Open3D's ``cast_rays`` gives, per ray, the triangle (``primitive_ids``) and the
barycentrics (u, v) with P = v0 (1 - u - v) + v1 u + v2 v (docs/conventions.md);
its ``primitive_normals`` are face normals. Smooth normals, UVs and tangents are
interpolated here with the same weights.

Shading normals:

- ``geometric``: the interpolated angle-weighted vertex normal n.
- ``normal_map``: n' = normalize(x T + y B + z N) with the interpolated,
  unnormalised MikkTSpace tangent T, normal N and B = sign * cross(N, T), the
  map's rgb = (n_t + 1) / 2 (OpenGL green; DirectX flips it).
- ``bump`` (Blinn 1978): with P_u, P_v the face's position derivatives with
  respect to (u, v), the perturbed normal of P + h n is, to first order,
  N' = P_u x P_v + b_v (P_u x n) + b_u (n x P_v). We take the direction of the
  smooth normal for P_u x P_v, i.e. N' = |P_u x P_v| n + s (b_v (P_u x n) +
  b_u (n x P_v)), s = sign((P_u x P_v) . n) so that mirrored UVs still bump
  outwards. A zero derivative gives n exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh import Mesh, face_normals
from ..mesh import tangents as mikk_tangents

__all__ = [
    "PreparedMesh",
    "Surface",
    "prepare_mesh",
    "MeshPreparation",
    "surface_at",
    "shading_normals",
    "uv_footprints",
    "barycentric_steps",
    "reflection_differentials",
    "normal_map_normals",
    "bump_normals",
]


def _normalize(a: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("...i,...i->...", a, a))[..., None]
    return a / np.where(n > 0, n, 1.0)


@dataclass(frozen=True, kw_only=True, eq=False)
class PreparedMesh:
    """Per-mesh arrays the renderer reads at hits (built once per render).

    Hit attributes are interpolated in float32, the precision Embree
    intersects in; ``vertex_magnitude`` (each vertex's largest absolute
    coordinate) scales the rounding of an interpolated position, from which
    the renderer derives its shadow-ray offsets.
    """

    vertices: np.ndarray  # (n, 3) float64, for P_u / P_v
    vertices32: np.ndarray  # (n, 3) float32
    faces: np.ndarray  # (m, 3) int64
    vertex_normals: np.ndarray | None  # (n, 3) float32, unit; None when corner_normals is set
    corner_normals: np.ndarray | None  # (m, 3, 3) float32, unit; used instead of vertex_normals when set
    corner_uvs: np.ndarray | None  # (m, 3, 2) float32
    tangents: np.ndarray | None  # (m, 3, 4) float32, MikkTSpace xyz + sign
    vertex_magnitude: np.ndarray  # (n,) float32, max |coordinate| of each vertex


def prepare_mesh(
    mesh: Mesh, *, need_tangents: bool = False, flat: bool = False, mesh_normals: bool = False
) -> PreparedMesh:
    """Normals (and tangents for normal mapping) of one mesh; ``flat`` for the ground (one face normal).

    ``mesh_normals`` uses ``mesh.corner_normals`` (normalised) instead of the
    angle-weighted vertex normals, for shading and for the tangent frames.
    """
    if not (flat or mesh_normals):
        return MeshPreparation(mesh, need_tangents=need_tangents).result()
    if mesh_normals:
        vn, cn = None, _normalize(mesh.corner_normals.astype(np.float32))
    else:
        vn, cn = np.repeat(face_normals(mesh.vertices, mesh.faces[:1]), mesh.n_vertices, axis=0), None
    # the frames are orthogonalised against the very normals we shade with (computed once, here)
    tangents = np.asarray(mikk_tangents(mesh, vn if cn is None else cn), dtype=np.float32) if need_tangents else None
    v32 = mesh.vertices.astype(np.float32)
    return PreparedMesh(
        vertices=mesh.vertices,
        vertices32=v32,
        vertex_magnitude=np.abs(v32).max(axis=1),
        faces=mesh.faces,
        vertex_normals=None if vn is None else vn.astype(np.float32),
        corner_normals=cn,
        corner_uvs=mesh.corner_uvs().astype(np.float32) if mesh.has_uvs else None,
        tangents=tangents,
    )


class MeshPreparation:
    """:func:`prepare_mesh` of a mesh shaded with its angle-weighted vertex normals, able to run beside Open3D.

    Its loops (``_kernels.prepare_mesh_arrays``: the vertex normals, each
    vertex's magnitude, the corner UVs) hold no GIL, so that
    :meth:`start_and_wait` runs them on the idle core while Open3D builds the
    ray-casting index on the other (``_threads``); :meth:`result` waits for
    them, then adds the tangents (MikkTSpace, which needs the normals). Without
    a start, :meth:`result` runs them itself. The normals are the mesh's own
    :attr:`~reliefkit.mesh.Mesh.normals` (the same kernel), read when the mesh
    holds them already and kept on it otherwise, so that the next render or
    bake of the mesh has them.

    Parameters
    ----------
    mesh : Mesh
    need_tangents : bool
    vertices32 : ndarray of shape (n, 3), float32, optional
        ``mesh.vertices`` in float32, when the caller has them already (Open3D's copy).
    """

    def __init__(self, mesh: Mesh, *, need_tangents: bool = False, vertices32: np.ndarray | None = None) -> None:
        from . import _kernels
        from ._threads import KernelThread

        self.mesh, self.need_tangents = mesh, need_tangents
        nv = mesh.n_vertices
        self.vertices32 = mesh.vertices.astype(np.float32) if vertices32 is None else vertices32
        self.magnitude = np.empty(nv, np.float32)
        self.kept = mesh.cached_normals
        self.normals64 = np.empty((nv, 3)) if self.kept is None else None
        self.normals32 = np.empty((nv, 3), np.float32) if self.kept is None else self.kept.astype(np.float32)
        self.corner_uvs = np.empty((mesh.n_faces, 3, 2), np.float32) if mesh.has_uvs else None
        self.thread = KernelThread(
            _kernels.prepare_mesh_arrays,
            mesh.vertices,
            mesh.faces,
            self.vertices32,
            self.magnitude,
            self.normals64,
            None if self.kept is not None else self.normals32,
            mesh.uvs,
            mesh.uv_faces,
            self.corner_uvs,
            name="reliefkit-render-prepare",
        )

    def start_and_wait(self) -> "MeshPreparation":
        """Start the loops in their thread; return once they run."""
        self.thread.start_and_wait()
        return self

    def result(self) -> PreparedMesh:
        """The prepared mesh, once the loops are done."""
        self.thread.result()
        mesh = self.mesh
        normals = self.kept
        if normals is None:
            normals = self.normals64
            normals.flags.writeable = False
            mesh.keep_normals(normals)  # what Mesh.normals computes, by the same kernel
        tangents = None
        if self.need_tangents:
            # orthogonalised against the float64 normals, as prepare_mesh always did
            tangents = np.asarray(mikk_tangents(mesh, normals), dtype=np.float32)
        return PreparedMesh(
            vertices=mesh.vertices,
            vertices32=self.vertices32,
            vertex_magnitude=self.magnitude,
            faces=mesh.faces,
            vertex_normals=self.normals32,
            corner_normals=None,
            corner_uvs=self.corner_uvs,
            tangents=tangents,
        )


def _interp(corner_values: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Barycentric interpolation: corner_values (k, 3, C), w (k, 3) -> (k, C)."""
    return corner_values[:, 0] * w[:, 0:1] + corner_values[:, 1] * w[:, 1:2] + corner_values[:, 2] * w[:, 2:3]


def _interp_vertices(values: np.ndarray, tri: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Barycentric interpolation of per-vertex values (n, C) at triangles tri (k, 3)."""
    return values[tri[:, 0]] * w[:, 0:1] + values[tri[:, 1]] * w[:, 1:2] + values[tri[:, 2]] * w[:, 2:3]


@dataclass(frozen=True, kw_only=True, eq=False)
class Surface:
    """Attributes of k hits on one mesh (all arrays have k rows, float32)."""

    faces: np.ndarray  # (k,) primitive ids
    weights: np.ndarray  # (k, 3) barycentric weights of the corners
    position: np.ndarray  # (k, 3)
    normal: np.ndarray  # (k, 3) unit interpolated smooth normal
    normal_raw: np.ndarray  # (k, 3) interpolated, unnormalised
    face_normal: np.ndarray  # (k, 3) unit
    uv: np.ndarray | None  # (k, 2)
    # (k,) the hit triangle's largest absolute coordinate: the scale of the float32 rounding at the hit
    position_scale: np.ndarray


def surface_at(pm: PreparedMesh, prim: np.ndarray, bary: np.ndarray, face_normal: np.ndarray) -> Surface:
    """Interpolate position, smooth normal and UV at hits ``prim`` with Open3D barycentrics ``bary`` (k, 2)."""
    b = np.asarray(bary, dtype=np.float32)
    w = np.empty((len(b), 3), dtype=np.float32)
    w[:, 1:] = b
    w[:, 0] = 1.0 - b[:, 0] - b[:, 1]
    tri = pm.faces[prim]
    pos = _interp_vertices(pm.vertices32, tri, w)
    # the triangle's largest coordinate, not the barycentric blend of its corners': Embree's test of a
    # spawned ray reads every corner, so a hit on a vertex at the origin still gets its triangle's rounding
    scale = pm.vertex_magnitude[tri].max(axis=1)
    if pm.corner_normals is not None:
        n_raw = _interp(pm.corner_normals[prim], w)
    else:
        n_raw = _interp_vertices(pm.vertex_normals, tri, w)
    uv = _interp(pm.corner_uvs[prim], w) if pm.corner_uvs is not None else None
    return Surface(
        faces=prim,
        weights=w,
        position=pos,
        normal=_normalize(n_raw),
        normal_raw=n_raw,
        face_normal=face_normal,
        uv=uv,
        position_scale=scale,
    )


def position_derivatives(pm: PreparedMesh, prim: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P_u, P_v, valid) of the hit faces: [P_u P_v] = [e1 e2] [duv1 duv2]^-1."""
    p = pm.vertices[pm.faces[prim]]
    t = pm.corner_uvs[prim]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    valid = np.abs(det) > 1e-20
    inv = np.where(valid, 1.0 / np.where(valid, det, 1.0), 0.0)[:, None]
    pu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    pv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    return pu, pv, valid


def barycentric_steps(
    pm: PreparedMesh, s: Surface, origins: np.ndarray, ddir_dx: np.ndarray, ddir_dy: np.ndarray, directions: np.ndarray
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Where the neighbouring rays (direction + ddir) meet each hit face's plane, per pixel step x and y.

    Returns
    -------
    list of two (dw, t) pairs
        ``dw`` (k, 2): the change of the barycentrics (w1, w2) of P = v0 + w1 e1
        + w2 e2, the least-squares coordinates ([e1 e2]^T [e1 e2])^-1 [e1 e2]^T dP
        of the position step dP on the plane (not finite where the face is
        degenerate or the neighbouring ray is parallel to the plane); ``t`` (k,):
        the neighbouring ray's parameter at the plane (<= 0: the plane is behind).
    """
    p = pm.vertices[pm.faces[s.faces]]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    det = g11 * g22 - g12 * g12
    det = np.where(np.abs(det) > 1e-30, det, np.inf)
    n = s.face_normal
    plane = np.einsum("kc,kc->k", s.position - origins, n)
    out = []
    for dd in (ddir_dx, ddir_dy):
        nd = directions + dd
        denom = np.einsum("kc,kc->k", nd, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = plane / denom
        dp = origins + tt[:, None] * nd - s.position
        a1, a2 = (dp * e1).sum(1), (dp * e2).sum(1)
        c1 = (g22 * a1 - g12 * a2) / det
        c2 = (g11 * a2 - g12 * a1) / det
        out.append((np.stack([c1, c2], axis=1), tt))
    return out


def uv_footprints(
    pm: PreparedMesh,
    s: Surface,
    origins: np.ndarray,
    ddir_dx: np.ndarray,
    ddir_dy: np.ndarray,
    directions: np.ndarray,
    *,
    steps=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Screen-space UV derivatives (duv/dx, duv/dy), each (k, 2), from ray differentials.

    The neighbouring rays (direction + ddir) are intersected with the hit
    face's plane (:func:`barycentric_steps`); the barycentric steps are mapped
    to UV by the face's affine UV map, i.e. [duv1 duv2] ([e1 e2]^T [e1 e2])^-1
    [e1 e2]^T dP. Rays almost parallel to the plane get a footprint of the
    whole texture. ``steps``: :func:`barycentric_steps` of these rays, when the
    caller has them already (a mirror needs them for its reflections too).
    """
    t = pm.corner_uvs[s.faces]
    d = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], axis=2)  # (k, 2, 2): columns duv1, duv2
    out = []
    if steps is None:
        steps = barycentric_steps(pm, s, origins, ddir_dx, ddir_dy, directions)
    for dw, tt in steps:
        duv = d[:, :, 0] * dw[:, 0:1] + d[:, :, 1] * dw[:, 1:2]
        bad = ~np.isfinite(duv).all(axis=1) | (tt <= 0) | (np.abs(duv) > 1.0).any(axis=1)
        duv[bad] = 1.0
        out.append(duv)
    return out[0], out[1]


def reflection_differentials(
    pm: PreparedMesh,
    s: Surface,
    material,
    shading: np.ndarray,
    flip: np.ndarray,
    origins: np.ndarray,
    ddir_dx: np.ndarray,
    ddir_dy: np.ndarray,
    directions: np.ndarray,
    *,
    steps=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Change of the unit mirror direction per pixel step (dr/dx, dr/dy), each (k, 3) float64.

    Finite differences through the shading normal: each neighbouring ray
    (direction + ddir) meets the hit face's plane (:func:`barycentric_steps`),
    the shading normal is evaluated there (interpolated normal, tangents and
    maps extrapolated along the face; ``flip`` (k, 1) turns it to the viewer's
    side like the hit's own ``shading`` normal (k, 3), already flipped), and the
    difference of the two reflections is the differential. A bump or normal map that varies within a pixel makes it as
    wide as the reflections really spread -- the quantity an environment
    lookup must average over. Where the neighbour misses the plane, only the
    ray's own change is kept (the normal is taken as constant). ``material``:
    a Material or a technique, whose ``shade_normal`` makes the neighbours'
    normals (:func:`shading_normals`); ``steps`` as :func:`uv_footprints`.
    """
    n0 = np.asarray(shading, dtype=np.float64)
    d0 = np.asarray(directions, dtype=np.float64)
    r0 = _normalize(d0 - 2.0 * np.einsum("kc,kc->k", d0, n0)[:, None] * n0)
    bary = s.weights[:, 1:].astype(np.float64)
    out = []
    if steps is None:
        steps = barycentric_steps(pm, s, origins, ddir_dx, ddir_dy, directions)
    for (dw, tt), ddir in zip(steps, (ddir_dx, ddir_dy)):
        ok = np.isfinite(dw).all(axis=1) & (tt > 0)
        moved = surface_at(pm, s.faces, bary + np.where(ok[:, None], dw, 0.0), s.face_normal)
        n1 = np.asarray(shading_normals(pm, moved, material), dtype=np.float64) * flip
        d1 = _normalize(d0 + ddir)
        r1 = _normalize(d1 - 2.0 * np.einsum("kc,kc->k", d1, n1)[:, None] * n1)
        out.append(r1 - r0)
    return out[0], out[1]


def _height_derivatives(material, st_uv: np.ndarray) -> np.ndarray:
    """(b_u, b_v) per hit from the material's bump or height map and its bump layers, (k, 2)."""
    b = _map_derivatives(material, st_uv)
    for layer in material.layers:
        if layer.kind == "bump":
            b = b + layer.height_derivatives(st_uv, material.midlevel)
    return b


def _map_derivatives(material, st_uv: np.ndarray) -> np.ndarray:
    """(b_u, b_v) per hit from the material's bump or height map, (k, 2), mesh units per UV unit."""
    if material.bump_map is None and material.height_map is None:
        return np.zeros((len(st_uv), 2))
    if material.bump_map is not None:
        raw = material.read_map("bump_map", st_uv)[:, :2].astype(np.float64)
        if material.bump_map.bit_depth != 32:  # relief bake's bump.png: rgb = b / (2 scale) + 0.5
            raw = 2.0 * (raw - 0.5)
        if material.transform is not None:
            # the map stores d h/d(s, t); the surface needs d h/d(u, v), as for the height map
            raw = raw @ material.transform.jacobian()
        return material.bump_scale * raw
    return material.height_map_derivatives(st_uv)


def shading_normals(pm: PreparedMesh, s: Surface, material) -> np.ndarray:
    """Unit shading normals (k, 3) float32 at ``s``, on the mesh's outward side.

    ``material`` is a :class:`~reliefkit.render.Material` (its shading mode's
    technique makes the normals) or a technique itself
    (``reliefkit.render._techniques``).
    """
    from ._techniques import Technique, technique_for

    technique = material if isinstance(material, Technique) else technique_for(material)
    return technique.shade_normal(pm, s)


def normal_map_normals(pm: PreparedMesh, s: Surface, material) -> np.ndarray:
    """Unit normals (k, 3) float64 decoded from ``material.normal_map`` in the mesh's tangent frames."""
    rgb = material.read_map("normal_map", s.uv)[:, :3].astype(np.float64)
    nt = 2.0 * rgb - 1.0
    if material.normal_map_y == "directx":
        nt[:, 1] = -nt[:, 1]
    tan = _interp(pm.tangents[s.faces], s.weights)
    return decode_tangent_space(nt, tan, s.normal_raw)


def bump_normals(pm: PreparedMesh, s: Surface, material) -> np.ndarray:
    """Unit Blinn-bumped normals (k, 3) float64 from ``material``'s height or bump map and bump layers."""
    b = _height_derivatives(material, s.uv)
    pu, pv, valid = position_derivatives(pm, s.faces)
    n = s.normal
    cross = np.cross(pu, pv)
    area = np.linalg.norm(cross, axis=1, keepdims=True)
    orient = np.where(np.einsum("kc,kc->k", cross, n) < 0, -1.0, 1.0)[:, None]
    perturb = b[:, 1:2] * np.cross(pu, n) + b[:, 0:1] * np.cross(n, pv)
    bumped = area * n + orient * perturb
    return np.where(valid[:, None], _normalize(bumped), n)


def decode_tangent_space(nt: np.ndarray, tan: np.ndarray, n_raw: np.ndarray) -> np.ndarray:
    """n = normalize(x T + y B + z N), B = sign cross(N, T): the mesh core's shared MikkTSpace decoder.

    ``tan`` (k, 4) is the interpolated tangent T (xyz, not renormalised) and the
    sign in its fourth component (negative meaning -1).
    """
    from ..mesh import bitangents, tangent_to_world

    b = bitangents(n_raw, tan.astype(np.float64))  # in float64, like the rest of the decode (nt is float64)
    return np.asarray(tangent_to_world(nt, tan[:, :3], b, n_raw), dtype=np.float64)
