# cython: language_level=3
"""The renderer's per-ray loops, compiled and free of the GIL.

Why compiled: a render of a detailed mesh is Open3D's work -- building Embree's
index (on *one* core, holding the GIL, ~0.5 s for 1.5M triangles) and casting
the primary and shadow rays (on every core) -- plus what the renderer does per
ray in between: interpolating the hit, turning it to the viewer, the cosines,
the spawned shadow rays, the local model, the buffers. As numpy that is some
sixty passes over arrays of a band's rays, each with its temporaries, which
cost as much as the casting; here it is two loops per band (:func:`surface`
before the shadow rays, :func:`radiance` after them), and what a mesh needs
before any ray (its vertex normals and the rest of ``_shading.PreparedMesh``)
runs on the idle core *during* the index build (:func:`prepare_mesh_arrays`,
see ``_world.World``).

:func:`surface` and :func:`radiance` are the plain path of ``_plain``: scenes
whose every surface shades with its smooth normal, one colour and the
Blinn-Phong lobes. Each float32 and float64 step of their formulas is the step
of the numpy code of ``_shading``, ``_surface``, ``_integrator`` and ``_bsdf``,
in the same order (and numpy's order of a three-term ``einsum``: left to right
in float32, (x0 + x2) + x1 in float64), so that an image is the same whichever
path made it (tests/render/test_plain.py). Compiled when reliefkit is installed
(``setup.py``); the Python callers check shapes and dtypes and own the arrays,
the loops do not bounds-check.
"""

from libc.math cimport INFINITY, NAN, fabsf, powf, sqrt, sqrtf
from libc.stdint cimport int32_t, int64_t, uint8_t, uint32_t
from libc.stdlib cimport free, malloc

import numpy as np

from ..mesh._kernels cimport angle_weighted_normals_into

# a * b + c must round twice, as numpy's separate passes do: no fused multiply-add (arm64's GCC would
# contract by default; x86-64 without -march has no FMA anyway)
cdef extern from *:
    """
    #if defined(__clang__)
    #pragma STDC FP_CONTRACT OFF
    #elif defined(__GNUC__)
    #pragma GCC optimize ("fp-contract=off")
    #endif
    """

__all__ = ["fill", "prepare_mesh_arrays", "primary_rays", "surface", "radiance", "DIRECTIONAL", "POINT"]

DIRECTIONAL = 0
POINT = 1


cdef struct MeshArrays:
    const float* vertices  # (V, 3)
    const long long* faces  # (m, 3)
    const float* magnitude  # (V,)
    const float* vertex_normals  # (V, 3), or NULL
    const float* corner_normals  # (m, 3, 3), or NULL
    const float* corner_uvs  # (m, 3, 2), or NULL
    int32_t object_id
    bint receives


cdef struct Light:
    int kind
    float direction[3]  # directional: unit, towards the light (float32 of the float64 one)
    double position[3]  # point
    float position32[3]  # point, for its shadow rays
    float color[3]
    float scale  # directional: the intensity in float32
    double intensity  # point
    int slot  # row of its shadow rays, -1 without shadows


cdef struct Lobes:
    float albedo[3]
    float diffuse
    float specular
    float shininess


def fill(uint8_t[::1] started, list words, list values, Py_ssize_t step=1):
    """Set every ``step``-th element of each array of ``words`` (uint32 views, 1-D) to its ``values`` bit pattern,
    without the GIL.

    ``started[0]`` turns 1 once the loop runs (as :func:`prepare_mesh_arrays`).
    ``render`` fills its buffers so (NaN, inf, -1, 0 as bits) beside the index
    build, or, where the plain path writes every element itself, touches one
    word of each page (``step`` 1024) so that the pages are mapped by then.
    """
    cdef Py_ssize_t k, i, n_arrays = len(words)
    if len(values) != n_arrays:
        raise ValueError("one value per array")
    if step < 1:
        raise ValueError(f"step must be >= 1, got {step}")
    cdef uint32_t** ptr = <uint32_t**>malloc(max(n_arrays, 1) * sizeof(uint32_t*))
    cdef Py_ssize_t* size = <Py_ssize_t*>malloc(max(n_arrays, 1) * sizeof(Py_ssize_t))
    cdef uint32_t* value = <uint32_t*>malloc(max(n_arrays, 1) * sizeof(uint32_t))
    cdef uint32_t[::1] mv
    cdef uint32_t x
    cdef uint32_t* q
    if ptr == NULL or size == NULL or value == NULL:
        free(ptr); free(size); free(value)
        raise MemoryError()
    try:
        for k in range(n_arrays):
            mv = words[k]
            size[k] = mv.shape[0]
            ptr[k] = &mv[0] if mv.shape[0] else NULL
            value[k] = values[k]
        started[0] = 1
        with nogil:
            for k in range(n_arrays):
                q = ptr[k]
                x = value[k]
                i = 0
                while i < size[k]:
                    q[i] = x
                    i += step
    finally:
        free(ptr)
        free(size)
        free(value)


def prepare_mesh_arrays(
    uint8_t[::1] started,
    const double[:, ::1] vertices,
    const long long[:, ::1] faces,
    const float[:, ::1] vertices32,
    float[::1] magnitude,
    double[:, ::1] normals64,
    float[:, ::1] normals32,
    const double[:, ::1] uvs,
    const long long[:, ::1] uv_faces,
    float[:, :, ::1] corner_uvs,
):
    """A mesh's arrays of ``_shading.PreparedMesh``, filled in one call that holds no GIL.

    ``started[0]`` turns 1 once the loops run, i.e. once the caller may let
    Open3D take the GIL. ``magnitude`` (V,) gets each vertex's largest
    absolute float32 coordinate; ``normals64`` (V, 3) float64 and/or
    ``normals32`` (V, 3) float32 the angle-weighted vertex normals of
    :func:`reliefkit.mesh.vertex_normals` (the float32 ones are the float64
    ones rounded); ``corner_uvs`` (m, 3, 2) float32 ``uvs[uv_faces]``. A None
    output is skipped (``uvs`` and ``uv_faces`` may then be None). The caller
    checks the face indices (a Mesh has).
    """
    cdef bint n64 = normals64 is not None, n32 = normals32 is not None, has_uv = corner_uvs is not None
    cdef double[:, ::1] acc = np.zeros((vertices.shape[0], 3)) if (n64 or n32) else None
    cdef Py_ssize_t v, f, j, nv = vertices32.shape[0], m = faces.shape[0]
    cdef float a, b, c
    cdef long long k
    if magnitude.shape[0] != nv or vertices.shape[0] != nv:
        raise ValueError("magnitude, vertices and vertices32 must have one row per vertex")
    if (n64 and normals64.shape[0] != nv) or (n32 and normals32.shape[0] != nv):
        raise ValueError("the normals must have one row per vertex")
    if has_uv and (uvs is None or uv_faces is None or corner_uvs.shape[0] != m or uv_faces.shape[0] != m):
        raise ValueError("corner_uvs needs uvs and uv_faces of one row per face")
    started[0] = 1
    with nogil:
        for v in range(nv):
            a = fabsf(vertices32[v, 0])
            b = fabsf(vertices32[v, 1])
            c = fabsf(vertices32[v, 2])
            if b > a:
                a = b
            if c > a:
                a = c
            magnitude[v] = a
        if n64:
            angle_weighted_normals_into(vertices, faces, acc, normals64)
            if n32:
                for v in range(nv):
                    normals32[v, 0] = <float>normals64[v, 0]
                    normals32[v, 1] = <float>normals64[v, 1]
                    normals32[v, 2] = <float>normals64[v, 2]
        elif n32:
            angle_weighted_normals_into(vertices, faces, acc, normals32)
        if has_uv:
            for f in range(m):
                for j in range(3):
                    k = uv_faces[f, j]
                    corner_uvs[f, j, 0] = <float>uvs[k, 0]
                    corner_uvs[f, j, 1] = <float>uvs[k, 1]


def primary_rays(
    float[:, ::1] rays,
    Py_ssize_t row0,
    Py_ssize_t row1,
    Py_ssize_t width,
    const float[::1] eye,
    const double[::1] forward,
    const double[::1] right,
    const double[::1] up,
    double pixel,
    double half_width,
    double half_height,
):
    """The camera rays of image rows ``row0`` .. ``row1`` - 1 through the pixel centres, into ``rays`` (n, 6).

    Origin ``eye`` and the unit direction in float32, each the float64 value of
    ``Camera.directions`` normalised and rounded: ``forward + x right + y up``
    with ``x = (col + 0.5 - half_width) pixel``, ``y = (half_height - row - 0.5)
    pixel``.
    """
    cdef Py_ssize_t n = (row1 - row0) * width
    if rays.shape[0] < n or rays.shape[1] != 6:
        raise ValueError(f"rays must have shape ({n}, 6) at least")
    cdef Py_ssize_t r, c, i = 0
    cdef double x, y, d0, d1, d2, norm
    cdef float e0 = eye[0], e1 = eye[1], e2 = eye[2]
    with nogil:
        for r in range(row0, row1):
            y = (half_height - (<double>r + 0.5)) * pixel
            for c in range(width):
                x = ((<double>c + 0.5) - half_width) * pixel
                d0 = (forward[0] + x * right[0]) + y * up[0]
                d1 = (forward[1] + x * right[1]) + y * up[1]
                d2 = (forward[2] + x * right[2]) + y * up[2]
                norm = sqrt((d0 * d0 + d2 * d2) + d1 * d1)
                rays[i, 0] = e0
                rays[i, 1] = e1
                rays[i, 2] = e2
                rays[i, 3] = <float>(d0 / norm)
                rays[i, 4] = <float>(d1 / norm)
                rays[i, 5] = <float>(d2 / norm)
                i += 1


cdef int _lights(list lights, Light* out) except -1:
    cdef Py_ssize_t k
    cdef int c
    for k, spec in enumerate(lights):
        kind, direction, position, color, intensity, slot = spec
        out[k].kind = kind
        out[k].slot = slot
        out[k].intensity = intensity
        out[k].scale = <float>intensity
        for c in range(3):
            out[k].direction[c] = <float>direction[c]
            out[k].position[c] = <double>position[c]
            out[k].position32[c] = <float>position[c]
            out[k].color[c] = <float>color[c]
    return 0


cdef inline float _towards(const Light* light, const float* p, float* L) noexcept nogil:
    # Light.towards at p in float64, rounded to float32 as the integrator rounds it; returns the
    # light's radiance scale in float32
    cdef double o0, o1, o2, d2, norm
    if light.kind == 0:
        L[0] = light.direction[0]
        L[1] = light.direction[1]
        L[2] = light.direction[2]
        return light.scale
    o0 = light.position[0] - <double>p[0]
    o1 = light.position[1] - <double>p[1]
    o2 = light.position[2] - <double>p[2]
    d2 = (o0 * o0 + o2 * o2) + o1 * o1
    if not d2 >= 1e-30:
        d2 = 1e-30
    norm = sqrt(d2)
    L[0] = <float>(o0 / norm)
    L[1] = <float>(o1 / norm)
    L[2] = <float>(o2 / norm)
    return <float>(light.intensity / d2)


cdef inline float _dot3(const float* a, const float* b) noexcept nogil:
    return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]


def surface(
    const float[:, ::1] rays,
    const float[::1] t_hit,
    const uint32_t[::1] geometry_ids,
    const uint32_t[::1] primitive_ids,
    const float[:, ::1] primitive_uvs,
    const float[:, ::1] primitive_normals,
    const int64_t[::1] gid_to_entry,
    list meshes,
    list lights,
    const float[::1] eye,
    float offset_scale,
    int32_t[::1] entry_of,
    int32_t[::1] object_id,
    float[::1] depth,
    float[:, ::1] position,
    float[:, ::1] uv,
    float[:, ::1] normal,
    float[:, ::1] shading,
    float[:, ::1] view_dir,
    float[:, ::1] n_dot_l_geometric,
    float[:, ::1] n_dot_l_shading,
    float[:, :, ::1] shadow_rays,
    int32_t[:, ::1] shadow_index,
):
    """The surface records of a band's ``cast_rays`` answer, written straight into the image's buffers.

    Per ray i of ``rays`` (n, 6): on a hit, the entry (``gid_to_entry`` of its
    geometry id) into ``entry_of``, and its buffers -- object id, depth,
    position, uv (NaN without UVs), the smooth normal (``normal``, also the
    shading normal) turned to the viewer, the direction to the eye, both
    cosines per light; on a miss -1, inf, NaN and the reversed ray. The shadow
    rays of light l (``lights[l]`` with slot s >= 0) from the hits it lights
    and that receive shadows go to ``shadow_rays[s]`` (m, 6), their ray rows to
    ``shadow_index[s]``, in ray order; they start at P + eps n_f, eps =
    ``offset_scale`` times the hit triangle's largest coordinate (see ``_surface``).

    ``meshes``: per entry ``(vertices32, faces, magnitude, vertex_normals or
    None, corner_normals or None, corner_uvs or None, object_id, receives)``
    (``_shading.PreparedMesh``'s arrays); ``lights``: per light ``(kind,
    direction, position, color, intensity, slot)``.

    Returns
    -------
    counts : list of int
        Shadow rays written per slot.
    hits, backfaces : int
        Rays that met an object (not the ground), and those of them on a face's back.
    """
    cdef Py_ssize_t n = rays.shape[0], n_entries = len(meshes), n_lights = len(lights)
    cdef Py_ssize_t n_slots = shadow_rays.shape[0]
    for name, a in (("t_hit", t_hit), ("geometry_ids", geometry_ids), ("primitive_ids", primitive_ids),
                    ("primitive_uvs", primitive_uvs), ("primitive_normals", primitive_normals),
                    ("entry_of", entry_of), ("object_id", object_id), ("depth", depth),
                    ("position", position), ("uv", uv), ("normal", normal), ("shading", shading),
                    ("view_dir", view_dir), ("n_dot_l_geometric", n_dot_l_geometric),
                    ("n_dot_l_shading", n_dot_l_shading)):
        if a.shape[0] != n:
            raise ValueError(f"{name} must have {n} rows, got {a.shape[0]}")
    if n_dot_l_geometric.shape[1] != n_lights or n_dot_l_shading.shape[1] != n_lights:
        raise ValueError("the cosine buffers need one column per light")
    if n_slots and (shadow_rays.shape[1] < n or shadow_index.shape[1] < n or shadow_index.shape[0] != n_slots):
        raise ValueError("shadow_rays and shadow_index need room for every ray of each slot")
    cdef MeshArrays* ent = <MeshArrays*>malloc(max(n_entries, 1) * sizeof(MeshArrays))
    cdef Light* light = <Light*>malloc(max(n_lights, 1) * sizeof(Light))
    cdef Py_ssize_t* count = <Py_ssize_t*>malloc(max(n_slots, 1) * sizeof(Py_ssize_t))
    if ent == NULL or light == NULL or count == NULL:
        free(ent); free(light); free(count)
        raise MemoryError()
    cdef const float[:, ::1] mv3
    cdef const long long[:, ::1] mf
    cdef const float[::1] mv1
    cdef const float[:, :, ::1] mc
    cdef Py_ssize_t k, i, s, g, n_geometries = gid_to_entry.shape[0]
    cdef Py_ssize_t hits = 0, backfaces = 0, n_vertices
    cdef int64_t e
    cdef long long f, t0, t1, t2
    cdef int c, li
    cdef const MeshArrays* p
    cdef float b0, b1, w0, t, len_, flip, offset, scale, dn, ndl
    cdef float one = 1.0, zero = 0.0, nan = NAN, inf = INFINITY
    cdef float pos[3]
    cdef float nr[3]
    cdef float nn[3]
    cdef float fn[3]
    cdef float d[3]
    cdef float sp[3]
    cdef float vd[3]
    cdef float L[3]
    try:
        for k in range(n_entries):
            vertices32, faces, magnitude, vertex_normals, corner_normals, corner_uvs, oid, receives = meshes[k]
            mv3 = vertices32
            n_vertices = mv3.shape[0]
            ent[k].vertices = &mv3[0, 0]
            mf = faces
            ent[k].faces = &mf[0, 0]
            mv1 = magnitude
            if mv1.shape[0] != n_vertices:
                raise ValueError("magnitude must have one row per vertex")
            ent[k].magnitude = &mv1[0]
            ent[k].vertex_normals = NULL
            ent[k].corner_normals = NULL
            ent[k].corner_uvs = NULL
            if corner_normals is not None:
                mc = corner_normals
                if mc.shape[0] != mf.shape[0] or mc.shape[2] != 3:
                    raise ValueError("corner_normals must have shape (m, 3, 3)")
                ent[k].corner_normals = &mc[0, 0, 0]
            else:
                if vertex_normals is None:
                    raise ValueError("a mesh needs vertex_normals or corner_normals")
                mv3 = vertex_normals
                if mv3.shape[0] != n_vertices:
                    raise ValueError("vertex_normals must have one row per vertex")
                ent[k].vertex_normals = &mv3[0, 0]
            if corner_uvs is not None:
                mc = corner_uvs
                if mc.shape[0] != mf.shape[0] or mc.shape[2] != 2:
                    raise ValueError("corner_uvs must have shape (m, 3, 2)")
                ent[k].corner_uvs = &mc[0, 0, 0]
            ent[k].object_id = oid
            ent[k].receives = receives
        _lights(lights, light)
        for s in range(n_slots):
            count[s] = 0
        with nogil:
            for i in range(n):
                d[0] = rays[i, 3]
                d[1] = rays[i, 4]
                d[2] = rays[i, 5]
                t = t_hit[i]
                e = -1
                if t == t and t != inf and t != -inf:
                    g = geometry_ids[i]
                    if g < n_geometries:
                        e = gid_to_entry[g]
                if e < 0 or e >= n_entries:
                    entry_of[i] = -1
                    object_id[i] = -1
                    depth[i] = inf
                    for c in range(3):
                        position[i, c] = nan
                        normal[i, c] = nan
                        shading[i, c] = nan
                        view_dir[i, c] = -d[c]
                    uv[i, 0] = nan
                    uv[i, 1] = nan
                    for li in range(n_lights):
                        n_dot_l_geometric[i, li] = nan
                        n_dot_l_shading[i, li] = nan
                    continue
                p = &ent[e]
                entry_of[i] = <int32_t>e
                b0 = primitive_uvs[i, 0]
                b1 = primitive_uvs[i, 1]
                w0 = (one - b0) - b1
                f = primitive_ids[i]
                t0 = p.faces[3 * f]
                t1 = p.faces[3 * f + 1]
                t2 = p.faces[3 * f + 2]
                for c in range(3):
                    pos[c] = (p.vertices[3 * t0 + c] * w0 + p.vertices[3 * t1 + c] * b0) + p.vertices[3 * t2 + c] * b1
                scale = p.magnitude[t0]
                if p.magnitude[t1] > scale:
                    scale = p.magnitude[t1]
                if p.magnitude[t2] > scale:
                    scale = p.magnitude[t2]
                if p.corner_normals != NULL:
                    for c in range(3):
                        nr[c] = (p.corner_normals[9 * f + c] * w0 + p.corner_normals[9 * f + 3 + c] * b0) + \
                            p.corner_normals[9 * f + 6 + c] * b1
                else:
                    for c in range(3):
                        nr[c] = (p.vertex_normals[3 * t0 + c] * w0 + p.vertex_normals[3 * t1 + c] * b0) + \
                            p.vertex_normals[3 * t2 + c] * b1
                len_ = sqrtf(_dot3(nr, nr))
                if not len_ > zero:
                    len_ = one
                for c in range(3):
                    fn[c] = primitive_normals[i, c]
                flip = -one if _dot3(d, fn) > zero else one
                for c in range(3):
                    nn[c] = (nr[c] / len_) * flip
                    fn[c] = fn[c] * flip
                offset = scale * offset_scale
                for c in range(3):
                    sp[c] = pos[c] + offset * fn[c]
                    position[i, c] = pos[c]
                    normal[i, c] = nn[c]
                    shading[i, c] = nn[c]
                    vd[c] = eye[c] - pos[c]
                len_ = sqrtf(_dot3(vd, vd))
                for c in range(3):
                    view_dir[i, c] = vd[c] / len_
                if p.corner_uvs != NULL:
                    for c in range(2):
                        uv[i, c] = (p.corner_uvs[6 * f + c] * w0 + p.corner_uvs[6 * f + 2 + c] * b0) + \
                            p.corner_uvs[6 * f + 4 + c] * b1
                else:
                    uv[i, 0] = nan
                    uv[i, 1] = nan
                object_id[i] = p.object_id
                depth[i] = t
                if p.object_id >= 0:
                    hits += 1
                    if flip < zero:
                        backfaces += 1
                for li in range(n_lights):
                    _towards(&light[li], pos, L)
                    dn = _dot3(nn, L)
                    n_dot_l_geometric[i, li] = dn
                    n_dot_l_shading[i, li] = dn
                    s = light[li].slot
                    if s >= 0 and dn > zero and p.receives:
                        k = count[s]
                        count[s] = k + 1
                        shadow_index[s, k] = <int32_t>i
                        for c in range(3):
                            shadow_rays[s, k, c] = sp[c]
                            if light[li].kind == 0:
                                shadow_rays[s, k, 3 + c] = light[li].direction[c]
                            else:
                                shadow_rays[s, k, 3 + c] = light[li].position32[c] - sp[c]
        return [count[s] for s in range(n_slots)], hits, backfaces
    finally:
        free(ent)
        free(light)
        free(count)


def radiance(
    const float[:, ::1] rays,
    const int32_t[::1] entry_of,
    list lobes,
    list lights,
    const float[:, ::1] position,
    const float[:, ::1] shading,
    const float[:, ::1] n_dot_l_shading,
    list blocked,
    const float[::1] background,
    float ambient,
    uint8_t[:, ::1] shadow,
    float[:, ::1] image,
):
    """The radiance of a band's rays after its shadow rays, into ``image`` (n, 3); the shadow flags into ``shadow``.

    ``blocked``: per slot (as :func:`surface`) the ray rows it tested and
    Open3D's answers ``(index (m,) int32, occluded (m,) uint8)``; ``lobes``: per
    entry ``(albedo, diffuse, specular, shininess)``. A hit's radiance is
    ``albedo ambient + sum_l V I c f_l`` (``_integrator``, ``_bsdf``); a miss's
    the ``background`` colour.
    """
    cdef Py_ssize_t n = rays.shape[0], n_entries = len(lobes), n_lights = len(lights), n_slots = len(blocked)
    for name, a in (("entry_of", entry_of), ("position", position), ("shading", shading),
                    ("n_dot_l_shading", n_dot_l_shading), ("shadow", shadow), ("image", image)):
        if a.shape[0] != n:
            raise ValueError(f"{name} must have {n} rows, got {a.shape[0]}")
    if shadow.shape[1] != n_lights or n_dot_l_shading.shape[1] != n_lights:
        raise ValueError("shadow and n_dot_l_shading need one column per light")
    cdef Lobes* lobe = <Lobes*>malloc(max(n_entries, 1) * sizeof(Lobes))
    cdef Light* light = <Light*>malloc(max(n_lights, 1) * sizeof(Light))
    if lobe == NULL or light == NULL:
        free(lobe); free(light)
        raise MemoryError()
    cdef const int32_t[::1] index
    cdef const uint8_t[::1] occluded
    cdef Py_ssize_t k, i, j, s, li_of_slot
    cdef int c, li
    cdef int32_t e
    cdef const Lobes* q
    cdef float local[3]
    cdef float term[3]
    cdef float half[3]
    cdef float d[3]
    cdef float L[3]
    cdef float ndl, dm, ndh, hl, weight, scale, spec
    cdef float zero = 0.0, tiny = 1e-12
    cdef float bg0 = background[0], bg1 = background[1], bg2 = background[2]
    try:
        for k in range(n_entries):
            albedo, diffuse, specular, shininess = lobes[k]
            for c in range(3):
                lobe[k].albedo[c] = <float>albedo[c]
            lobe[k].diffuse = diffuse
            lobe[k].specular = specular
            lobe[k].shininess = shininess
        _lights(lights, light)
        for i in range(n):
            for li in range(n_lights):
                shadow[i, li] = 0
        for li in range(n_lights):
            s = light[li].slot
            if s < 0 or s >= n_slots or blocked[s] is None:
                continue
            index, occluded = blocked[s]
            if index.shape[0] != occluded.shape[0]:
                raise ValueError("each slot needs one answer per ray it tested")
            for j in range(index.shape[0]):
                if index[j] < 0 or index[j] >= n:
                    raise IndexError("a shadow ray's row is out of range")
            with nogil:
                for j in range(index.shape[0]):
                    shadow[index[j], li] = 1 if occluded[j] else 0
        with nogil:
            for i in range(n):
                e = entry_of[i]
                if e < 0 or e >= n_entries:
                    image[i, 0] = bg0
                    image[i, 1] = bg1
                    image[i, 2] = bg2
                    continue
                q = &lobe[e]
                d[0] = rays[i, 3]
                d[1] = rays[i, 4]
                d[2] = rays[i, 5]
                for c in range(3):
                    local[c] = q.albedo[c] * ambient
                for li in range(n_lights):
                    scale = _towards(&light[li], &position[i, 0], L)
                    ndl = n_dot_l_shading[i, li]
                    dm = ndl if ndl >= zero else zero
                    for c in range(3):
                        term[c] = (q.diffuse * q.albedo[c]) * dm
                    if q.specular > zero:
                        for c in range(3):
                            half[c] = L[c] - d[c]
                        hl = sqrtf(_dot3(half, half))
                        if not hl >= tiny:
                            hl = tiny
                        for c in range(3):
                            half[c] = half[c] / hl
                        ndh = _dot3(&shading[i, 0], half)
                        if not ndh >= zero:
                            ndh = zero
                        spec = q.specular * powf(ndh, q.shininess)
                        for c in range(3):
                            term[c] = term[c] + spec
                    weight = scale if (ndl > zero and not shadow[i, li]) else zero
                    for c in range(3):
                        local[c] = local[c] + (weight * light[li].color[c]) * term[c]
                image[i, 0] = local[0]
                image[i, 1] = local[1]
                image[i, 2] = local[2]
    finally:
        free(lobe)
        free(light)
