"""Shading techniques: how a material makes its shading normal, what it reflects, what it asks of the integrator.

The renderer is split as Mitsuba 3 splits a BSDF from its integrator. The
geometry code (``_surface``) turns a batch of ray hits into one
:class:`~reliefkit.render._surface.SurfaceRecord` per mesh and material; a
*technique* (this module, one instance per material of a render, chosen by
``Material.shading``: :func:`technique_for`) says how those hits shade; the
integrator (``_integrator``) walks the lights, the ambient term and the mirror
bounce and never looks at a material's fields itself.

A technique is one subclass of :class:`Technique`, listed in
:data:`TECHNIQUES` (which makes its ``name`` a ``Material.shading`` mode); its
classmethod ``check(material)`` refuses a material that lacks what it reads.
What the renderer calls, per batch of hits on one mesh, in this order:

``resolve(mesh, surface, direction) -> (surface, keep)``
    Where the view ray *really* meets the surface, before anything is shaded
    (called only when the class sets ``moves_hits``). The default keeps the
    mesh's hit. Parallax mapping returns the surface with its ``uv`` moved
    along the view direction; parallax occlusion mapping moves it to where
    the ray marched through the height field meets it (and may move
    ``position`` and ``normal`` too); relief mapping with silhouettes returns
    ``keep`` False where the ray leaves the height field without meeting it,
    and the geometry code continues those rays from behind the face, so that
    they see what lies beyond (up to ``_surface.MAX_CONTINUATIONS`` times).
    Everything after this step (normals, textures, footprints, shadow rays)
    reads the surface it returns.
``shade_normal(mesh, surface) -> (k, 3)``
    The unit shading normal on the mesh's outward side (the geometry code
    turns it to the viewer's side with the hit's ``flip``). It must work at
    any point of a face, not only at hits: the mirror's reflection spread
    evaluates it at the neighbouring rays' points
    (:func:`~reliefkit.render._shading.reflection_differentials`).
``albedo(surface, duv_dx, duv_dy, filter) -> (k, 3)``
    The base colour after the layers, filtered over the texture footprint.
``eval(record, light_dir, n_dot_l) -> (k, 3)``
    Per light: the reflected radiance factor (the :class:`BlinnPhong` lobes
    by default).
``self_shadow(record, light_dir) -> (k,) bool or None``
    Per light with shadows (called only when the class sets
    ``self_shadowing``): hits the surface's own relief shadows, on top of
    the shadow rays (POM's march towards the light, a horizon map); it counts
    where the hit is lit and receives shadows. None: no such shadows.

What it declares for the integrator (typed attributes, read per technique):

- ``needs_tangents``: the mesh is prepared with MikkTSpace frames.
- ``moves_hits``, ``self_shadowing``: ``resolve``, ``self_shadow`` are called.
- ``shadow_geometry``: what its shadow rays test, a key of
  ``World.shadow_scenes``: :data:`CASTERS` (every object that casts shadows,
  and the ground), or None for no shadow rays (a technique whose
  ``self_shadow`` is its whole shadow test). A shadow proxy adds its own
  scene there under a new key and names it here.
- ``terminator_fix``: Chiang et al.'s shadow-terminator term scales its light.
- ``needs_footprints``: texture footprints from the ray differentials.
- ``bsdf.mirror``, ``environment``: the mirror bounce's share, and the map it
  reads instead of tracing a ray (None: traced).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..errors import InputError
from ._bsdf import BlinnPhong
from ._shading import PreparedMesh, Surface, bump_normals, normal_map_normals

if TYPE_CHECKING:
    from ._material import Material
    from ._surface import SurfaceRecord

__all__ = [
    "Technique",
    "GeometricShading",
    "NormalMapping",
    "BumpMapping",
    "TECHNIQUES",
    "CASTERS",
    "technique_for",
    "technique_class",
]

#: ``Technique.shadow_geometry`` of shadow rays tested against every object that casts shadows (and the ground)
CASTERS = "casters"


@dataclass(frozen=True, eq=False)
class Technique:
    """How one material shades its hits (see the module notes for the calls and the attributes).

    Parameters
    ----------
    material : Material
        The material it shades; its lobes are in ``bsdf``.
    """

    material: "Material"
    bsdf: BlinnPhong = field(init=False)

    name: ClassVar[str] = ""
    needs_tangents: ClassVar[bool] = False
    moves_hits: ClassVar[bool] = False
    self_shadowing: ClassVar[bool] = False
    shadow_geometry: ClassVar[str | None] = CASTERS

    def __post_init__(self) -> None:
        object.__setattr__(self, "bsdf", BlinnPhong.of(self.material))

    @classmethod
    def check(cls, material: "Material") -> None:
        """Raise `InputError` when ``material`` lacks what this technique reads (called as it is made)."""

    # -- what the integrator reads ---------------------------------------------
    @property
    def terminator_fix(self) -> bool:
        return self.material.terminator_fix

    @property
    def environment(self):
        """The environment map the mirror term reads instead of tracing a ray (None: traced)."""
        return self.material.environment

    @property
    def needs_footprints(self) -> bool:
        return self.material.needs_footprints

    # -- the calls, per batch of hits on one mesh -------------------------------
    def resolve(self, mesh: PreparedMesh, surface: Surface, direction: np.ndarray) -> tuple[Surface, np.ndarray | None]:
        """Where the view rays (unit ``direction`` (k, 3)) really meet the surface: (surface, keep or None)."""
        return surface, None

    def shade_normal(self, mesh: PreparedMesh, surface: Surface) -> np.ndarray:
        """Unit shading normals (k, 3) float32 at ``surface``, on the mesh's outward side."""
        raise NotImplementedError

    def albedo(
        self, surface: Surface, duv_dx: np.ndarray | None, duv_dy: np.ndarray | None, filter: str | None = None
    ) -> np.ndarray:
        """Linear base colour (k, 3) float32 at ``surface.uv`` over the footprint (``filter``: instead of the
        material's own)."""
        return self.material.albedo(surface.uv, duv_dx, duv_dy, len(surface.faces), filter)

    def eval(self, record: "SurfaceRecord", light_dir: np.ndarray, n_dot_l: np.ndarray) -> np.ndarray:
        """Reflected radiance factor (k, 3) float32 of a light in unit directions ``light_dir`` (k, 3)."""
        return self.bsdf.eval(record.albedo, record.shading_normal, record.direction, light_dir, n_dot_l)

    def self_shadow(self, record: "SurfaceRecord", light_dir: np.ndarray) -> np.ndarray | None:
        """Hits (k,) bool the surface's own relief shadows from a light in ``light_dir`` (k, 3); None: none."""
        return None


@dataclass(frozen=True, eq=False)
class GeometricShading(Technique):
    """The interpolated smooth normal of the mesh."""

    name: ClassVar[str] = "geometric"

    def shade_normal(self, mesh: PreparedMesh, surface: Surface) -> np.ndarray:
        return surface.normal


@dataclass(frozen=True, eq=False)
class NormalMapping(Technique):
    """A tangent-space normal map in the mesh's MikkTSpace frames."""

    name: ClassVar[str] = "normal_map"
    needs_tangents: ClassVar[bool] = True

    @classmethod
    def check(cls, material: "Material") -> None:
        if material.normal_map is None:
            raise InputError("shading 'normal_map' needs a normal_map (a tangent-space image from `relief bake`)")

    def shade_normal(self, mesh: PreparedMesh, surface: Surface) -> np.ndarray:
        return normal_map_normals(mesh, surface, self.material).astype(np.float32)


@dataclass(frozen=True, eq=False)
class BumpMapping(Technique):
    """Blinn's bump mapping from a height map, a baked derivative map and bump layers."""

    name: ClassVar[str] = "bump"

    @classmethod
    def check(cls, material: "Material") -> None:
        if (
            material.height_map is None
            and material.bump_map is None
            and not any(layer.kind == "bump" for layer in material.layers)
        ):
            raise InputError(
                "shading 'bump' needs a height_map, a bump_map (derivatives from `relief bake`) or a bump layer"
            )

    def shade_normal(self, mesh: PreparedMesh, surface: Surface) -> np.ndarray:
        return bump_normals(mesh, surface, self.material).astype(np.float32)


#: The technique of each ``Material.shading`` mode (read-only).
TECHNIQUES = MappingProxyType({t.name: t for t in (GeometricShading, NormalMapping, BumpMapping)})


def technique_class(material: "Material") -> type[Technique]:
    """The technique class of ``material``'s shading mode (its class attributes, without an instance)."""
    return TECHNIQUES[material.shading]


def technique_for(material: "Material") -> Technique:
    """The technique that shades ``material``."""
    return technique_class(material)(material)
