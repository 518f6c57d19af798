"""Scenes: objects with materials, a camera, lights, a ground plane, a background.

A scene is plain data (frozen dataclasses) and round-trips through a small
TOML or JSON file (:func:`load_scene`, :meth:`Scene.to_dict`,
:meth:`Scene.from_dict`); paths in a file are relative to the file. Example::

    ambient = 0.05
    background = [0.1, 0.1, 0.12]          # or {type = "equirect", path = "sky.exr", filter = "mipmap"}
    up = [0, 0, 1]                          # world up of [camera.frame], light angles and the ground

    [camera]                                # or [camera.frame] with azimuth, elevation, ...
    eye = [3, -3, 2]
    target = [0, 0, 0]
    fov = 40
    width = 512
    height = 512

    [[lights]]
    type = "directional"                    # or "point" with position = [...]
    azimuth = 30
    elevation = 45

    [[objects]]
    mesh = "spot.obj"
    name = "spot"
    [objects.material]
    shading = "normal_map"
    normal_map = "bake/normal.png"

    [ground]                                # optional; height/size default to "under the objects"
    [ground.material]
    base_color = [0.7, 0.7, 0.7]
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError, check_choice
from ..mesh import Mesh, load_mesh
from ._camera import Camera, _basis, _unit, frame_object
from ._envmap import ENV_FILTERS, CubeMap, EquirectMap, envmap_from_dict
from ._lights import DirectionalLight, PointLight, _colour, light_from_dict
from ._material import Layer, Material
from .._documents import check_nesting, nested_too_deeply
from ._tables import check_field_keys, check_keys, number, table, tables

__all__ = ["SceneObject", "GroundPlane", "Scene", "load_scene", "save_scene", "scene_file_paths"]


# an object's ray-visibility switches, all true by default (written to a scene file only when false)
_OBJECT_FLAGS = ("visible", "casts_shadows", "receives_shadows")


@dataclass(frozen=True, kw_only=True)
class SceneObject:
    """A mesh with a material.

    Parameters
    ----------
    mesh : Mesh or path
        The geometry (a path is loaded with :func:`reliefkit.load_mesh`).
    material : Material
    name : str
    source : str, optional
        The mesh file (set when ``mesh`` is a path; used by ``to_dict``).
    normals : {'smooth', 'mesh'}
        ``'smooth'`` (default): angle-weighted vertex normals of the welded mesh,
        the normals every stage bakes and shades with. ``'mesh'``: the mesh's own
        per-corner normals (``Mesh.corner_normals``, e.g. from the file, or
        :meth:`reliefkit.displace.DisplaceResult.relief_normals`).
    visible : bool
        Seen by camera (and mirror) rays. An invisible object can still cast
        shadows: a shadow proxy (e.g. the displaced mesh shadowing a bump-mapped
        coarse one).
    casts_shadows : bool
        Blocks shadow rays (its own included).
    receives_shadows : bool
        Its points test shadow rays; False lights it as a rasteriser without
        shadow maps would (every light reaches every point facing it).
    """

    mesh: object
    material: Material = field(default_factory=Material)
    name: str = "object"
    source: str | None = None
    normals: str = "smooth"
    visible: bool = True
    casts_shadows: bool = True
    receives_shadows: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.mesh, (str, os.PathLike)):
            object.__setattr__(self, "source", self.source or str(self.mesh))
            object.__setattr__(self, "mesh", load_mesh(self.mesh))
        if not isinstance(self.mesh, Mesh):
            raise InputError(
                f"object {self.name!r}: mesh must be a reliefkit Mesh or a mesh file path, "
                f"got {type(self.mesh).__name__}"
            )
        if self.mesh.n_faces == 0:
            raise InputError(f"object {self.name!r}: the mesh has no faces")
        # an in-memory mesh has not been through load_mesh's checks: a NaN vertex would silently vanish
        # from the ray-casting scene and its faces render as holes
        if not np.isfinite(self.mesh.vertices).all():
            bad = int((~np.isfinite(self.mesh.vertices).all(axis=1)).sum())
            raise InputError(
                f"object {self.name!r}: {bad} mesh vertices are not finite (NaN or inf): "
                "fix or remove them before rendering"
            )
        if self.normals not in ("smooth", "mesh"):
            raise InputError(f"object {self.name!r}: normals must be 'smooth' or 'mesh', got {self.normals!r}")
        for flag in ("visible", "casts_shadows", "receives_shadows"):
            if not isinstance(getattr(self, flag), bool):
                raise InputError(f"object {self.name!r}: {flag} must be true or false, got {getattr(self, flag)!r}")
        if self.normals == "mesh" and self.mesh.corner_normals is None:
            raise InputError(
                f"object {self.name!r}: normals = 'mesh' but the mesh carries no normals: "
                "use normals = 'smooth' or give the mesh corner normals"
            )
        if not isinstance(self.material, Material):
            raise InputError(f"object {self.name!r}: material must be a Material, got {type(self.material).__name__}")
        needs = self.material.uv_needs
        if needs and not self.mesh.has_uvs:
            raise InputError(
                f"object {self.name!r}: the material's {', '.join(needs)} {'needs' if len(needs) == 1 else 'need'} UV coordinates but the mesh has none: "
                "unwrap it (`relief unwrap MESH -o OUT.obj`) or drop the textures (shading = 'geometric')"
            )

    def to_dict(self) -> dict:
        if self.source is None:
            raise InputError(
                f"object {self.name!r} holds an in-memory mesh: save it (save_mesh) and pass its path "
                "to write the scene"
            )
        d = {"mesh": self.source, "name": self.name, "material": self.material.to_dict()}
        if self.normals != "smooth":
            d["normals"] = self.normals
        for flag in _OBJECT_FLAGS:
            if not getattr(self, flag):
                d[flag] = False
        return d


def _objects_bounds(objects) -> np.ndarray:
    """Bounds (2, 3), min and max corner, of the meshes of SceneObjects."""
    b = np.array([o.mesh.bounds() for o in objects])
    return np.stack([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])


@dataclass(frozen=True, kw_only=True)
class GroundPlane:
    """A square floor that receives shadows (two-sided).

    Parameters
    ----------
    height : float, optional
        Offset of the plane along ``normal`` (mesh units); default: the lowest
        point of the objects along ``normal``.
    size : float, optional
        Side of the square, mesh units; default: 20 times the objects' bounding
        diagonal (wide enough for the shadows of lights above 5 degrees).
    normal : tuple of 3 floats
        Its up direction (default +Z, Blender's world up; ``(0, 1, 0)`` for Y-up
        files such as most OBJs).
    material : Material
        Its UVs run over [0, 1]^2 across the square.
    """

    height: float | None = None
    size: float | None = None
    normal: tuple = (0.0, 0.0, 1.0)
    material: Material = field(default_factory=lambda: Material(base_color=(0.8, 0.8, 0.8)))

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", tuple(float(x) for x in _unit(self.normal, "ground normal")))
        if self.height is not None:
            object.__setattr__(self, "height", number(self.height, "ground height"))
        if self.size is not None:
            object.__setattr__(self, "size", number(self.size, "ground size (a length)", positive=True))
        if not isinstance(self.material, Material):
            raise InputError(f"ground material must be a Material, got {type(self.material).__name__}")
        if self.material.shading == "normal_map":
            raise InputError("the ground plane has no tangents for a normal map: use 'geometric' or 'bump'")

    def _placement(self, objects_bounds: np.ndarray) -> tuple[float, float]:
        """(height, size) of the plane: the given ones, else the defaults for ``objects_bounds``."""
        n = np.asarray(self.normal)
        corners = np.array(
            [
                [objects_bounds[i][0], objects_bounds[j][1], objects_bounds[k][2]]
                for i in (0, 1)
                for j in (0, 1)
                for k in (0, 1)
            ]
        )
        h = float(corners.dot(n).min()) if self.height is None else float(self.height)
        size = (
            float(self.size)
            if self.size is not None
            else 20.0 * max(float(np.linalg.norm(objects_bounds[1] - objects_bounds[0])), 1e-6)
        )
        return h, size

    def placed(self, objects_bounds: np.ndarray) -> "GroundPlane":
        """This plane with ``height`` and ``size`` fixed where they default.

        Parameters
        ----------
        objects_bounds : ndarray of shape (2, 3)
            Min and max corner of the objects it lies under (mesh units), e.g.
            :meth:`Scene.bounds`.

        Returns
        -------
        GroundPlane
            The same plane with explicit ``height`` and ``size``: the values
            :meth:`mesh` uses for these bounds, so that the floor stays where it
            is when the objects change (a hidden object, another mesh of the
            same scene). ``self`` when both are already given.
        """
        if self.height is not None and self.size is not None:
            return self
        h, size = self._placement(objects_bounds)
        return replace(self, height=h, size=size)

    def mesh(self, objects_bounds: np.ndarray) -> Mesh:
        """The plane as a two-triangle mesh with UVs, under ``objects_bounds``."""
        n = np.asarray(self.normal)
        h, size = self._placement(objects_bounds)
        centre = objects_bounds.mean(axis=0)
        centre = centre - centre.dot(n) * n + h * n
        e1, e2, _ = _basis(n)
        a, b = e2, -e1  # in-plane axes of u and v: the azimuth convention's e2 and -e1 about the normal
        half = size / 2
        v = np.array([centre + half * (sa * a + sb * b) for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
        f = np.array([[0, 1, 2], [0, 2, 3]])
        if np.cross(v[1] - v[0], v[2] - v[0]).dot(n) < 0:
            f = f[:, ::-1]
        return Mesh(v, f, uv, f.copy())

    def to_dict(self) -> dict:
        d: dict = {"material": self.material.to_dict(), "normal": list(self.normal)}
        for k in ("height", "size"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        return d

    @classmethod
    def from_dict(cls, d: dict, *, base_dir=None) -> "GroundPlane":
        """A floor from a scene file's ``[ground]`` table (keys: height, size, normal, material)."""
        d = table(d, "[ground]")
        check_field_keys(cls, d, "[ground]")
        if "material" in d:
            d["material"] = Material.from_dict(table(d["material"], "[ground.material]"), base_dir=base_dir)
        return cls(**d)


@dataclass(frozen=True, kw_only=True)
class Scene:
    """Everything :func:`reliefkit.render.render` needs.

    Parameters
    ----------
    objects : tuple of SceneObject
    camera : Camera
    lights : tuple of DirectionalLight or PointLight
    ground : GroundPlane, optional
    background : tuple of 3 floats, EquirectMap or CubeMap
        Linear radiance of rays that hit nothing (an environment map is looked
        up along the ray's direction).
    ambient : float
        Constant ambient term, a fraction of each surface's albedo, >= 0.
    frame : dict, optional
        The ``[camera.frame]`` table the camera was framed with (set by
        :meth:`from_dict`): :meth:`with_size` frames the objects again for a
        new image size instead of cropping the old view.
    up : tuple of 3 floats
        The scene's world up (the file's ``up``): the axis of ``[camera.frame]``,
        the light angles and the ground. Recorded (render summaries, ``to_dict``);
        the camera, lights and ground already hold what it set.
    base_dir : str, optional
        The folder the relative file paths of the scene are relative to (set by
        :func:`load_scene` to the scene file's folder; default: the working
        folder). :func:`save_scene` rebases them onto the folder it writes to.
    """

    objects: tuple
    camera: Camera
    lights: tuple = ()
    ground: GroundPlane | None = None
    background: object = (0.0, 0.0, 0.0)
    ambient: float = 0.0
    up: tuple = (0.0, 0.0, 1.0)
    frame: dict | None = field(default=None, compare=False, repr=False)
    base_dir: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        objects = (self.objects,) if isinstance(self.objects, SceneObject) else tuple(self.objects)
        # without objects only an environment map is seen: a background preview, or a cube map of it
        if not objects and not isinstance(self.background, (EquirectMap, CubeMap)):
            raise InputError(
                "the scene has no objects: add at least one mesh (or an environment-map background to preview it alone)"
            )
        if not all(isinstance(o, SceneObject) for o in objects):
            raise InputError("scene objects must be SceneObject instances")
        object.__setattr__(self, "objects", objects)
        lights = tuple(self.lights)
        if not all(isinstance(light, (DirectionalLight, PointLight)) for light in lights):
            raise InputError("scene lights must be DirectionalLight or PointLight instances")
        object.__setattr__(self, "lights", lights)
        if not isinstance(self.camera, Camera):
            raise InputError(f"scene camera must be a Camera, got {type(self.camera).__name__}")
        if not isinstance(self.background, (EquirectMap, CubeMap)):
            object.__setattr__(self, "background", _colour(self.background, "background"))
        object.__setattr__(self, "ambient", number(self.ambient, "ambient", minimum=0.0))
        object.__setattr__(self, "up", tuple(float(x) for x in _unit(self.up, "scene up")))

    def bounds(self) -> np.ndarray:
        """Bounds (2, 3) of all objects (not the ground); the camera's eye, as a point, when there are none."""
        if not self.objects:
            return np.array([self.camera.eye, self.camera.eye], dtype=np.float64)
        return _objects_bounds(self.objects)

    def replace(self, **changes) -> "Scene":
        return replace(self, **changes)

    def with_size(self, width: int | None = None, height: int | None = None) -> "Scene":
        """This scene rendered at ``width`` x ``height`` pixels (None keeps the camera's).

        A camera framed from ``[camera.frame]`` is framed again at the new
        size, so that the objects stay in view whatever the aspect; a camera
        given by eye and target keeps its view and field of view.
        """
        cam = self.camera
        w = cam.width if width is None else width
        h = cam.height if height is None else height
        if self.frame is not None and self.objects:
            camera = frame_object(
                _objects_bounds(self.objects), **{"up": self.up, **self.frame, "width": w, "height": h}
            )
        else:
            camera = replace(cam, width=w, height=h)
        return replace(self, camera=camera)

    def with_env_filter(self, filter: str) -> "Scene":
        """This scene with every environment map (the background, mirrors' ``environment``) read with ``filter``.

        Parameters
        ----------
        filter : {'mipmap', 'bilinear'}
            See ``reliefkit.render._envmap``; ``bilinear`` reproduces lookups without footprints.

        Returns
        -------
        Scene
            A copy; maps that already use ``filter``, colours and objects without
            an environment are kept as they are.
        """
        check_choice("environment filter", filter, ENV_FILTERS)

        def env(e):
            return replace(e, filter=filter) if isinstance(e, (EquirectMap, CubeMap)) and e.filter != filter else e

        def material(m: Material) -> Material:
            return m if env(m.environment) is m.environment else replace(m, environment=env(m.environment))

        objects = tuple(
            o if material(o.material) is o.material else replace(o, material=material(o.material)) for o in self.objects
        )
        ground = self.ground
        if ground is not None and material(ground.material) is not ground.material:
            ground = replace(ground, material=material(ground.material))
        return replace(self, objects=objects, ground=ground, background=env(self.background))

    def to_dict(self) -> dict:
        d: dict = {
            "camera": self.camera.to_dict(),
            "lights": [light.to_dict() for light in self.lights],
            "objects": [o.to_dict() for o in self.objects],
            "ambient": self.ambient,
            "up": list(self.up),
        }
        d["background"] = (
            self.background.to_dict() if isinstance(self.background, (EquirectMap, CubeMap)) else list(self.background)
        )
        if self.ground is not None:
            d["ground"] = self.ground.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict, *, base_dir: str | os.PathLike = ".") -> "Scene":
        """A scene from its dict; paths are relative to ``base_dir``.

        Every table and value is checked before anything is built, so that a
        wrong type or a typo gives an ``InputError`` naming the key.
        """
        d = table(d, "a scene")
        check_keys(d, ("camera", "lights", "objects", "ground", "background", "ambient", "up"), "scene")
        base = Path(base_dir)
        background = d.get("background", (0.0, 0.0, 0.0))
        if isinstance(background, dict):
            background = envmap_from_dict(background, base_dir=base)
        has_env = isinstance(background, (EquirectMap, CubeMap))
        raw_objects = tables(d.get("objects", []), "objects")
        if not raw_objects and not has_env:
            raise InputError(
                "the scene has no [[objects]]: add at least one mesh (or an environment-map "
                "background to preview it alone)"
            )
        objects = []
        for i, o in enumerate(raw_objects):
            what = f"scene object {i}"
            check_keys(o, ("mesh", "name", "material", "normals", *_OBJECT_FLAGS), what)
            if not isinstance(o.get("mesh"), str):
                raise InputError(f"{what} needs a 'mesh' path (a string), got {o.get('mesh')!r}")
            src = o.pop("mesh")
            path = base / src
            if not path.is_file():
                raise InputError(f"{what}: mesh file not found: {path} (paths are relative to the scene file)")
            material = Material.from_dict(table(o.pop("material", {}), f"{what} material"), base_dir=base)
            name = o.pop("name", Path(src).stem)
            if not isinstance(name, str):
                raise InputError(f"{what}: name must be a string, got {name!r}")
            objects.append(
                SceneObject(
                    mesh=load_mesh(path),
                    material=material,
                    name=name,
                    source=str(src),
                    normals=o.pop("normals", "smooth"),
                    **{flag: o.pop(flag) for flag in _OBJECT_FLAGS if flag in o},
                )
            )
        names = [o.name for o in objects]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            # names select objects (envmap --hide, summaries): a repeated name would select several. Only
            # files are checked: scenes built in code often leave every object at the default name
            raise InputError(
                f"scene object names must be unique, {repeated} repeated (an object without a name "
                "is named after its mesh file): give each [[objects]] its own name"
            )
        up = tuple(float(x) for x in _unit(d.get("up", (0.0, 0.0, 1.0)), "scene up"))
        cam = table(d.get("camera", {"frame": {}}), "[camera]")
        frame = None
        if "frame" in cam:
            frame = table(cam.pop("frame"), "[camera.frame]")
            keys = ("azimuth", "elevation", "fov", "width", "height", "margin", "up")
            check_keys(frame, keys, "[camera.frame]")
            if cam:
                raise InputError(
                    f"[camera] has both a [camera.frame] table and {sorted(cam)}: give eye and target, "
                    "or frame the objects, not both"
                )
            if not objects:
                raise InputError(
                    "[camera.frame] frames the objects but the scene has none: give [camera] eye and target"
                )
            camera = frame_object(_objects_bounds(objects), **{"up": up, **frame})
        else:
            camera = Camera.from_dict(cam)
        lights = tuple(light_from_dict(x, up=up) for x in tables(d.get("lights", []), "lights"))
        ground = None
        if d.get("ground") is not None:
            ground = GroundPlane.from_dict({"normal": up, **table(d["ground"], "[ground]")}, base_dir=base)
        return cls(
            objects=tuple(objects),
            camera=camera,
            lights=lights,
            ground=ground,
            background=background,
            ambient=d.get("ambient", 0.0),
            up=up,
            frame=frame,
            base_dir=str(base),
        )


def load_scene(path: str | os.PathLike) -> Scene:
    """Read a scene from a ``.toml`` or ``.json`` file (paths inside are relative to it).

    Raises
    ------
    InputError
        A missing, unreadable or malformed file, one nested deeper than
        :data:`~reliefkit._documents.MAX_NESTING` tables and lists, or a bad scene (``Scene.from_dict``).
    """
    path = Path(path)
    return Scene.from_dict(_read_scene_dict(path), base_dir=path.parent)


def scene_file_paths(path: str | os.PathLike) -> dict[str, str]:
    """The files a scene file names (meshes, maps, layers, environments), without reading them.

    Parameters
    ----------
    path : path
        A ``.toml`` or ``.json`` scene file.

    Returns
    -------
    dict of str to str
        Where each file is named in the scene (``objects[0].material.normal_map``)
        and its absolute path (relative paths are relative to the scene file's
        folder), in the order of the file. A batch hashes them into a render
        job's key, so that a changed texture reruns the job.

    Raises
    ------
    InputError
        The scene file cannot be read or parsed (as `load_scene`).
    """
    path = Path(path)
    d = _read_scene_dict(path)
    base = path.parent.resolve()
    return {label: str(base / value) for label, value, _ in _scene_paths(d)}


def _read_scene_dict(path: Path) -> dict:
    if not path.is_file():
        raise InputError(f"scene file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
        if path.suffix.lower() == ".json":
            d = json.loads(text)
        elif path.suffix.lower() == ".toml":
            import tomllib

            d = tomllib.loads(text)
        else:
            raise InputError(f"scene files are .toml or .json, got {path.name}")
    except RecursionError:  # both parsers recurse per level: thousands of nested lists exhaust the stack
        raise nested_too_deeply(f"scene file {path}") from None
    except (ValueError, UnicodeDecodeError) as exc:  # tomllib.TOMLDecodeError and JSONDecodeError are ValueErrors
        if isinstance(exc, InputError):
            raise
        if isinstance(exc, UnicodeDecodeError):
            raise InputError(
                f"cannot read scene {path}: it is not UTF-8 text ({exc.reason} at byte {exc.start}); save it as UTF-8"
            ) from None
        raise InputError(f"cannot parse scene {path}: {exc}") from None
    except OSError as exc:
        raise InputError(f"cannot read scene {path}: {exc.strerror}") from None
    check_nesting(d, f"scene file {path}")
    if not isinstance(d, dict):
        raise InputError(f"scene file {path} must hold a table of objects, camera and lights")
    return d


def _scene_paths(d: dict):
    """Each file path of a scene dict: ``(label, path, setter)``, where ``setter(new)`` replaces it.

    The one list of where a scene names files, read by `save_scene` (to rebase
    them) and `scene_file_paths` (to list them). Entries of the wrong shape are
    skipped: `Scene.from_dict` reports them.
    """

    def entry(table: object, key: str, label: str):
        if isinstance(table, dict) and isinstance(table.get(key), str):
            yield label, table[key], lambda new, t=table, k=key: t.__setitem__(k, new)

    def material(m: object, label: str):
        if not isinstance(m, dict):
            return
        for key in Material.PATH_FIELDS:
            yield from entry(m, key, f"{label}.{key}")
        layers = m.get("layers", ())
        for i, layer in enumerate(layers if isinstance(layers, list) else ()):
            for key in Layer.PATH_FIELDS:
                yield from entry(layer, key, f"{label}.layers[{i}].{key}")
        yield from entry(m.get("environment"), "path", f"{label}.environment")

    objects = d.get("objects", ())
    for i, o in enumerate(objects if isinstance(objects, list) else ()):
        yield from entry(o, "mesh", f"objects[{i}].mesh")
        if isinstance(o, dict):
            yield from material(o.get("material"), f"objects[{i}].material")
    if isinstance(d.get("ground"), dict):
        yield from material(d["ground"].get("material"), "ground.material")
    yield from entry(d.get("background"), "path", "background")


def _rebased(d: dict, old: Path, new: Path) -> dict:
    """The scene dict ``d`` with its relative paths (relative to ``old``) made relative to ``new``."""
    for _, value, set_path in list(_scene_paths(d)):
        if not Path(value).is_absolute():
            set_path(Path(os.path.relpath(os.path.abspath(old / value), os.path.abspath(new))).as_posix())
    return d


def save_scene(scene: Scene, path: str | os.PathLike) -> Path:
    """Write ``scene`` as TOML or JSON (atomically).

    Relative mesh, texture and environment paths are rewritten relative to the
    folder of ``path`` (from ``scene.base_dir``, the folder they were relative
    to), so that the saved scene loads wherever it is written; absolute paths
    are kept.
    """
    from .._atomic import atomic_write_text

    path = Path(path)
    d = _rebased(scene.to_dict(), Path(scene.base_dir or "."), path.parent)
    if path.suffix.lower() == ".json":
        return atomic_write_text(path, json.dumps(d, indent=2))
    import tomli_w

    def drop_none(x):
        if isinstance(x, dict):
            return {k: drop_none(v) for k, v in x.items() if v is not None}
        if isinstance(x, list):
            return [drop_none(v) for v in x]
        return x

    return atomic_write_text(path, tomli_w.dumps(drop_none(d)))
