"""What rays meet: the ray-casting scenes of a render, the meshes behind their geometry ids, and each one's technique.

Every visible object and the ground plane is one Open3D geometry in the scene
that camera and mirror rays are cast into; shadow rays test a second scene of
what casts shadows when that differs (hidden shadow casters, objects that cast
none). A :class:`GeometryCache` keeps both, and the prepared meshes, across
renders of the same meshes; the materials, and so the techniques, are always
the scene's own.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ._envmap import CubeMap, EquirectMap
from ._scene import Scene
from ._shading import MeshPreparation, PreparedMesh, prepare_mesh
from ._techniques import CASTERS, Technique, technique_class, technique_for

__all__ = ["GeometryCache", "World", "Entry", "GROUND_ID", "BACKGROUND_ID"]

BACKGROUND_ID = -1
GROUND_ID = -2


class GeometryCache:
    """The ray-casting index and per-mesh arrays of recent renders, reused by renders of the same geometry.

    Building Embree's index of a mesh is most of a render's cost on a
    detailed mesh (0.3-0.6 s for a million triangles here): the points of a
    sweep over view or light angles render the same meshes again and again.
    Given to :func:`render`, a cache reuses what an earlier render built when
    the scene has the very same :class:`~reliefkit.mesh.Mesh` objects (by
    identity: change a mesh and it is a new object) with the same visibility,
    normals and tangent needs, and the same ground plane; the camera, the
    lights and the materials may differ. It keeps the ``size`` most recent
    geometries (and holds their meshes while it does).
    """

    def __init__(self, size: int = 4) -> None:
        self.size = int(size)
        self._items: dict[tuple, dict] = {}

    def get(self, key: tuple) -> dict | None:
        item = self._items.pop(key, None)
        if item is not None:
            self._items[key] = item  # most recent last
        return item

    def put(self, key: tuple, item: dict) -> None:
        self._items[key] = item
        while len(self._items) > self.size:
            self._items.pop(next(iter(self._items)))


def _geometry_key(scene: Scene) -> tuple:
    """What the ray-casting index and the prepared meshes of ``scene`` depend on (see `GeometryCache`)."""
    objects = tuple(
        (
            id(o.mesh),
            o.visible,
            o.casts_shadows,
            o.receives_shadows,
            o.normals,
            technique_class(o.material).needs_tangents,
        )
        for o in scene.objects
    )
    g = scene.ground
    ground = None if g is None else (g.height, g.size, tuple(g.normal))
    return objects, ground


class Entry(NamedTuple):
    """One geometry that rays can meet: an object (or the ground) with its mesh arrays and its technique."""

    object_id: int  # index into scene.objects, or GROUND_ID
    mesh: PreparedMesh
    technique: Technique
    receives_shadows: bool  # its points test shadow rays


def filtered_environment(env) -> bool:
    """Whether an environment map (or None, or a colour) reads direction differentials."""
    return isinstance(env, (EquirectMap, CubeMap)) and env.needs_footprints


class World:
    """The ray-casting scenes of one render and what each geometry id means (``entries``)."""

    def __init__(self, scene: Scene, cache: GeometryCache | None = None) -> None:
        self.scene = scene
        key = _geometry_key(scene) if cache is not None else None
        built = cache.get(key) if cache is not None else None
        if built is None:
            built = self._build(scene)
            if cache is not None:
                cache.put(key, built)
        self.o3d, self.rc = built["o3d"], built["rc"]
        # what each Technique.shadow_geometry tests (a shadow proxy would add its own scene here)
        self.shadow_scenes = {CASTERS: built["shadow_rc"]}
        self.diagonal, self.gid_to_entry = built["diagonal"], built["gid_to_entry"]
        # the materials are this scene's: only the geometry came from the cache
        materials = [o.material for o in scene.objects]
        ground = scene.ground.material if scene.ground is not None else None
        self.entries: list[Entry] = [
            Entry(oid, pm, technique_for(ground if oid == GROUND_ID else materials[oid]), bool(receives))
            for (oid, pm), receives in zip(built["prepared"], built["receives"])
        ]

    @staticmethod
    def _build(scene: Scene) -> dict:
        import open3d as o3d

        def triangles(rc, mesh, vertices32=None) -> int:
            return rc.add_triangles(
                o3d.core.Tensor(
                    vertices32 if vertices32 is not None else np.ascontiguousarray(mesh.vertices, dtype=np.float32)
                ),
                o3d.core.Tensor(np.ascontiguousarray(mesh.faces, dtype=np.uint32)),
            )

        rc = o3d.t.geometry.RaycastingScene()
        # shadow rays meet what casts shadows; a second scene only when that differs from what is seen
        split = any(not (o.visible and o.casts_shadows) for o in scene.objects)
        shadow_rc = o3d.t.geometry.RaycastingScene() if split else rc
        prepared: list[tuple[int, object]] = []  # a PreparedMesh, or the MeshPreparation running it
        receives = []  # per entry: its points test shadow rays
        gid_to_entry = []

        def add(mesh, pm, object_id, vertices32=None) -> None:
            gid = triangles(rc, mesh, vertices32)
            while len(gid_to_entry) <= gid:
                gid_to_entry.append(-1)
            gid_to_entry[gid] = len(prepared)
            prepared.append((object_id, pm))

        for index, obj in enumerate(scene.objects):
            if split and obj.casts_shadows:
                triangles(shadow_rc, obj.mesh)
            if not obj.visible:
                continue
            need_tangents = technique_class(obj.material).needs_tangents
            if obj.normals == "mesh":
                add(obj.mesh, prepare_mesh(obj.mesh, need_tangents=need_tangents, mesh_normals=True), index)
            else:
                # the mesh's normals and the rest are computed on the other core while Open3D builds
                # the index (below), from the float32 vertices Open3D is given
                v32 = np.ascontiguousarray(obj.mesh.vertices, dtype=np.float32)
                job = MeshPreparation(obj.mesh, need_tangents=need_tangents, vertices32=v32).start_and_wait()
                add(obj.mesh, job, index, v32)
            receives.append(obj.receives_shadows)
        bounds = scene.bounds()
        if scene.ground is not None:
            gmesh = scene.ground.mesh(bounds)
            add(gmesh, prepare_mesh(gmesh, flat=True), GROUND_ID)
            receives.append(True)
            if split:
                triangles(shadow_rc, gmesh)
        if any(isinstance(pm, MeshPreparation) for _, pm in prepared):
            # Embree builds the index on the first ray cast (one core, holding the GIL): now, while the
            # preparations run beside it, rather than at the first band
            rc.cast_rays(o3d.core.Tensor(np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 1.0]], np.float32)))
            prepared = [(oid, pm.result() if isinstance(pm, MeshPreparation) else pm) for oid, pm in prepared]
        return {
            "o3d": o3d,
            "rc": rc,
            "shadow_rc": shadow_rc,
            "prepared": prepared,
            "diagonal": float(np.linalg.norm(bounds[1] - bounds[0])) or 1.0,
            "gid_to_entry": np.asarray(gid_to_entry, dtype=np.int64),
            "receives": np.asarray(receives, dtype=bool),
            "meshes": [o.mesh for o in scene.objects],
        }  # held, so that their ids stay theirs

    @staticmethod
    def _rays(origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        rays = np.empty((len(directions), 6), dtype=np.float32)
        rays[:, :3] = origins
        rays[:, 3:] = directions
        return rays

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> dict:
        """Open3D's ``cast_rays`` answer (t_hit, geometry_ids, primitive_ids, primitive_uvs, primitive_normals)."""
        ans = self.rc.cast_rays(self.o3d.core.Tensor.from_numpy(self._rays(origins, directions)))
        return {
            k: ans[k].numpy() for k in ("t_hit", "geometry_ids", "primitive_ids", "primitive_uvs", "primitive_normals")
        }

    def cast_rays(self, rays: np.ndarray) -> dict:
        """:meth:`cast` of rays packed as Open3D takes them: (n, 6) float32, origin then direction."""
        ans = self.rc.cast_rays(self.o3d.core.Tensor.from_numpy(rays))
        return {
            k: ans[k].numpy() for k in ("t_hit", "geometry_ids", "primitive_ids", "primitive_uvs", "primitive_normals")
        }

    def occluded_rays(self, rays: np.ndarray, tfar: float, geometry: str = CASTERS) -> np.ndarray:
        """:meth:`occluded` of rays packed as Open3D takes them: (k, 6) float32, origin then direction."""
        tensor = self.o3d.core.Tensor.from_numpy(rays)
        return self.shadow_scenes[geometry].test_occlusions(tensor, tfar=tfar).numpy().view(bool)

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar: float, geometry: str = CASTERS) -> np.ndarray:
        """Whether each ray meets ``geometry`` (a ``Technique.shadow_geometry``) before ``tfar``, (k,) bool."""
        rays = self.o3d.core.Tensor.from_numpy(self._rays(origins, directions))
        return self.shadow_scenes[geometry].test_occlusions(rays, tfar=tfar).numpy().view(bool)

    def object_ids(self, entry: np.ndarray) -> np.ndarray:
        """The object id (or GROUND_ID) of each entry index in ``entry``, int64."""
        return np.array([e.object_id for e in self.entries], dtype=np.int64)[entry]

    def needs_ray_differentials(self) -> bool:
        """Whether a texture or an environment map is filtered over a footprint (rays carry differentials)."""
        return (
            any(e.technique.needs_footprints for e in self.entries)
            or filtered_environment(self.scene.background)
            or any(e.technique.bsdf.mirror > 0 and filtered_environment(e.technique.environment) for e in self.entries)
        )

    def background(self, directions: np.ndarray, ddx=None, ddy=None) -> np.ndarray:
        """Radiance (k, 3) of rays that hit nothing; ``ddx``, ``ddy`` their direction differentials (or None)."""
        bg = self.scene.background
        if isinstance(bg, (EquirectMap, CubeMap)):
            return bg.lookup(directions, ddx, ddy)
        return np.broadcast_to(np.asarray(bg, dtype=np.float32), (len(directions), 3))

    def check_view(self, viewpoint: str = "camera eye") -> None:
        """Raise when the eye is inside an object (26 rays from the eye all meet back faces of it)."""
        scene = self.scene
        g = np.array(
            [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)],
            dtype=np.float64,
        )
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        eye = np.broadcast_to(np.asarray(scene.camera.eye), g.shape)
        cast = self.cast(eye, g)
        hit = np.isfinite(cast["t_hit"])
        if hit.sum() < 0.9 * len(g):
            return
        entry = self.gid_to_entry[cast["geometry_ids"][hit].astype(np.int64)]
        back = np.einsum("kc,kc->k", g[hit], cast["primitive_normals"][hit]) > 0
        for e in np.unique(entry):
            object_id = self.entries[e].object_id
            if object_id >= 0 and np.sum(back & (entry == e)) >= 0.9 * len(g):
                name = scene.objects[object_id].name
                raise InputError(
                    f"the {viewpoint} {tuple(round(c, 4) for c in scene.camera.eye)} is inside object "
                    f"{name!r}: move it outside (e.g. with frame_object) or flip the mesh's faces"
                )
