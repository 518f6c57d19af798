"""Benchmark: ``reliefkit.render.render`` against the bare Open3D ray casts of the same rays.

Scene: spot (tests/data/spot.obj) subdivided 4 times with ``igl.upsample`` (5,856 x 4^4 = 1.5M
triangles), 1024 x 1024 pixels, one directional light with shadows, a ground plane.

"Bare" is what any ray caster must do for this image: build the Embree scene, ``cast_rays`` the
primary rays, and ``test_occlusions`` one shadow ray from every hit -- in the same run, on the same
machine, each repeat timing ours then bare back to back (best of ``--repeat``). The target is ours
within 1.5x of bare. ``ours_first_seconds`` is the first render of the process (Open3D's first use).

Run: ``python benchmarks/render.py [--size 1024] [--levels 4] [--repeat 3] [--out render_bench.png]``

``--envmap`` instead times environment-map filtering: spot with scikit-image's brick as a bump map,
a full mirror, reflecting a fine checker (2-texel squares) as an equirect (1024 x 512) and as a cube
map (6 x 256^2). For each map it renders ``filter = "bilinear"`` (the lookup before mip filtering)
and ``"mipmap"`` at ``--size``, and a 4 x 4 supersampled bilinear reference; it prints the seconds and
the RMSE of each against the reference over the object's pixels (and the reference's seconds).

``--demo DIR`` instead writes the README pictures: spot displaced by scikit-image's brick (the
displacement path) beside spot with the normal map and the bump map baked from it (the bump path),
same camera, light and ground, plus the per-pixel difference.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def demo(folder: Path, *, size: int = 512, scale: float = 0.03, level: int = 3) -> dict:
    """Render the displacement path and the bump paths of spot + brick side by side into ``folder``."""
    import warnings

    import skimage.data

    from reliefkit.bake import BakeSettings, bake
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.mesh import load_mesh
    from reliefkit.render import (
        DirectionalLight,
        GroundPlane,
        Material,
        Scene,
        SceneObject,
        frame_object,
        render,
        save_image,
    )
    from reliefkit.textures import Texture

    t0 = time.perf_counter()
    spot = load_mesh(Path(__file__).resolve().parents[1] / "tests" / "data" / "spot.obj")
    brick = Texture(skimage.data.brick().astype(np.float32) / 255.0, 8)
    high = displace(spot, height=brick, settings=DisplaceSettings(scale=scale, level=level)).mesh
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        baked = bake(high, spot, settings=BakeSettings(maps=("normal", "bump"), size=1024))
    up = (0.0, 1.0, 0.0)
    camera = frame_object(spot, azimuth=25, elevation=15, width=size, height=size, up=up, margin=1.05)
    lights = (DirectionalLight.from_angles(70, 35, up=up),)
    ground = GroundPlane(normal=up)
    variants = {
        "displaced": (high, Material()),
        "normal_map": (spot, Material(shading="normal_map", normal_map=Texture(baked.maps["normal"]))),
        "bump_map": (spot, Material(shading="bump", bump_map=Texture(baked.maps["bump"]))),
        "height_bump": (spot, Material(shading="bump", height_map=brick, bump_scale=scale)),
    }
    folder.mkdir(parents=True, exist_ok=True)
    images = {}
    for name, (mesh, material) in variants.items():
        scene = Scene(
            objects=(SceneObject(mesh=mesh, material=material),),
            camera=camera,
            lights=lights,
            ground=ground,
            ambient=0.08,
            background=(0.85, 0.88, 0.92),
        )
        images[name] = render(scene).image
        save_image(images[name], folder / f"spot_brick_{name}.png")
    row = np.concatenate([images["displaced"], images["normal_map"]], axis=1)
    save_image(row, folder / "spot_brick_displaced_vs_normal_map.png")
    diff = np.abs(images["displaced"] - images["normal_map"]).mean(axis=2, keepdims=True)
    save_image(np.repeat(np.clip(diff * 4, 0, 1), 3, axis=2), folder / "spot_brick_difference_x4.png")
    _mirror_demo(folder)
    return {
        "folder": str(folder),
        "high_faces": high.n_faces,
        "scale": scale,
        "mean_abs_difference": float(diff.mean()),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def _mirror_demo(folder: Path) -> None:
    """A mirror ball on a checkerboard: ray-traced reflections beside cube-map environment mapping."""
    from reliefkit.mesh import sphere
    from reliefkit.render import (
        Camera,
        DirectionalLight,
        GroundPlane,
        Material,
        Scene,
        SceneObject,
        envmap_files,
        envmap_from_dict,
        render,
        save_image,
    )
    from reliefkit.textures import Texture, TextureTransform

    ball = sphere(radius=1.0).tessellate(64, 32)
    n = 64
    checks = ((np.arange(n)[:, None] // 8 + np.arange(n)[None, :] // 8) % 2).astype(np.float32) * 0.7 + 0.2
    floor = Material(
        base_color=Texture(np.repeat(checks[:, :, None], 3, axis=2)),
        color_space="linear",
        transform=TextureTransform.scale(0.1, 0.1),
    )
    mirror = dict(base_color=(0.9, 0.9, 0.9), mirror=0.8, specular=0.5, shininess=80)
    red = SceneObject(
        mesh=ball.replace(vertices=ball.vertices + [2.5, 0.5, 0.0]),
        material=Material(base_color=(0.8, 0.2, 0.1), specular=0.4, shininess=40),
        name="red",
    )
    scene = Scene(
        objects=(SceneObject(mesh=ball, material=Material(**mirror), name="mirror"), red),
        camera=Camera(eye=(0, -7, 2.5), target=(1, 0, 0), width=480, height=360, fov=45),
        lights=(DirectionalLight.from_angles(-40, 50),),
        ground=GroundPlane(material=floor),
        ambient=0.1,
        background=(0.5, 0.6, 0.8),
    )
    traced = render(scene, supersample=2).image
    envmap_files(scene, folder / "mirror_cube", position=(0, 0, 0), size=128, hide=("mirror",))
    cube = envmap_from_dict({"type": "cube", "path": str(folder / "mirror_cube")})
    mapped_scene = scene.replace(
        objects=(SceneObject(mesh=ball, material=Material(**mirror, environment=cube), name="mirror"), red)
    )
    mapped = render(mapped_scene, supersample=2).image
    save_image(np.concatenate([traced, mapped], axis=1), folder / "mirror_traced_vs_envmap.png")


def envmap_bench(*, size: int = 512, repeat: int = 2) -> dict:
    """Time and error of bilinear vs mip-mapped environment lookups on a bump-mapped mirror (module notes)."""
    from dataclasses import replace

    import skimage.data

    from reliefkit.mesh import load_mesh
    from reliefkit.render import CubeMap, EquirectMap, Material, Scene, SceneObject, frame_object, render
    from reliefkit.textures import Texture

    spot = load_mesh(Path(__file__).resolve().parents[1] / "tests" / "data" / "spot.obj")
    brick = Texture(skimage.data.brick().astype(np.float32)[:, :, None] / 255.0, 8)
    camera = frame_object(spot, azimuth=25, elevation=15, width=size, height=size, up=(0.0, 1.0, 0.0))

    def checker(h: int, w: int) -> Texture:
        c = ((np.arange(h)[:, None] // 2 + np.arange(w)[None, :] // 2) % 2).astype(np.float32)
        return Texture(np.repeat(c[:, :, None], 3, axis=2))

    maps = {
        "equirect": EquirectMap(texture=checker(512, 1024), up=(0.0, 1.0, 0.0)),
        "cube": CubeMap(faces=tuple(checker(256, 256) for _ in range(6))),
    }
    out = {"pixels": size * size}
    for name, env in maps.items():

        def scene(filter: str) -> Scene:
            material = Material(
                mirror=1.0,
                diffuse=0.0,
                shading="bump",
                height_map=brick,
                bump_scale=0.01,
                environment=replace(env, filter=filter),
            )
            return Scene(objects=(SceneObject(mesh=spot, material=material),), camera=camera)

        t0 = time.perf_counter()
        reference = render(scene("bilinear"), supersample=4)
        mask = reference.coverage
        row = {"object_pixels": int(mask.sum()), "reference_4x4_seconds": round(time.perf_counter() - t0, 3)}
        for filter in ("bilinear", "mipmap"):
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                image = render(scene(filter)).image
                times.append(time.perf_counter() - t0)
            rmse = float(np.sqrt(((image[mask] - reference.image[mask]) ** 2).mean()))
            row[filter] = {"seconds": round(min(times), 3), "rmse_vs_4x4": round(rmse, 4)}
        row["time_ratio"] = round(row["mipmap"]["seconds"] / row["bilinear"]["seconds"], 2)
        out[name] = row
    return out


def main() -> None:
    import igl
    import open3d as o3d

    from reliefkit.mesh import Mesh, load_mesh
    from reliefkit.render import DirectionalLight, GroundPlane, Scene, SceneObject, frame_object, render, save_image

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--levels", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--demo", type=Path, default=None, help="write the README pictures into this folder instead")
    ap.add_argument("--envmap", action="store_true", help="time bilinear vs mip-mapped environment lookups instead")
    args = ap.parse_args()
    if args.demo is not None:
        print(json.dumps(demo(args.demo), indent=2))
        return
    if args.envmap:
        print(json.dumps(envmap_bench(size=args.size if args.size != 1024 else 512, repeat=args.repeat), indent=2))
        return

    spot = load_mesh(Path(__file__).resolve().parents[1] / "tests" / "data" / "spot.obj")
    v, f = igl.upsample(spot.vertices, spot.faces, args.levels)
    mesh = Mesh(v, f)
    up = (0.0, 1.0, 0.0)
    camera = frame_object(mesh, azimuth=30, elevation=20, width=args.size, height=args.size, up=up)
    light = DirectionalLight.from_angles(60, 45, up=up)
    scene = Scene(
        objects=(SceneObject(mesh=mesh),), camera=camera, lights=(light,), ground=GroundPlane(normal=up), ambient=0.05
    )

    # bare: the same primary rays and one shadow ray per hit, straight through Open3D
    ground = scene.ground.mesh(scene.bounds())
    rows, cols = np.meshgrid(np.arange(args.size) + 0.5, np.arange(args.size) + 0.5, indexing="ij")
    d = camera.directions(rows, cols).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.concatenate([np.broadcast_to(camera.eye, d.shape), d], axis=1).astype(np.float32)

    def bare_render() -> tuple[float, float]:
        """Seconds of the whole bare render, and of its index (Embree builds it on the first cast)."""
        t0 = time.perf_counter()
        rc = o3d.t.geometry.RaycastingScene()
        for m in (mesh, ground):
            rc.add_triangles(o3d.core.Tensor(m.vertices.astype(np.float32)), o3d.core.Tensor(m.faces.astype(np.uint32)))
        rc.cast_rays(o3d.core.Tensor(rays[:1]))
        t1 = time.perf_counter()
        ans = rc.cast_rays(o3d.core.Tensor(rays))
        t_hit = ans["t_hit"].numpy()
        hit = np.isfinite(t_hit)
        p = rays[hit, :3] + rays[hit, 3:] * t_hit[hit, None]
        n = ans["primitive_normals"].numpy()[hit]
        origin = p + 1e-4 * n
        shadow_rays = np.concatenate(
            [origin, np.broadcast_to(np.float32(light.direction_to_light), origin.shape)], axis=1
        ).astype(np.float32)
        rc.test_occlusions(o3d.core.Tensor(shadow_rays)).numpy()
        t2 = time.perf_counter()
        return t2 - t0, t1 - t0

    ours, ours_build, bare, bare_build = [], [], [], []
    for _ in range(args.repeat):  # back to back, so that the machine's load weighs on both alike
        t0 = time.perf_counter()
        result = render(scene)
        ours.append(time.perf_counter() - t0)
        ours_build.append(result.timings["build"])
        whole, build = bare_render()
        bare.append(whole)
        bare_build.append(build)

    best, best_bare = int(np.argmin(ours)), int(np.argmin(bare))
    ours_s, bare_s = ours[best], bare[best_bare]
    summary = {
        "triangles": mesh.n_faces,
        "pixels": args.size**2,
        "hits": int(result.coverage.sum()),
        "ours_seconds": round(ours_s, 3),
        "ours_first_seconds": round(ours[0], 3),
        "ours_build_seconds": round(ours_build[best], 3),
        "bare_seconds": round(bare_s, 3),
        "bare_build_seconds": round(bare_build[best_bare], 3),
        "ratio": round(ours_s / bare_s, 2),
        "ratio_after_build": round((ours_s - ours_build[best]) / (bare_s - bare_build[best_bare]), 2),
        "all_ours_seconds": [round(t, 3) for t in ours],
        "all_bare_seconds": [round(t, 3) for t in bare],
        "target_ratio": 1.5,
    }
    print(json.dumps(summary, indent=2))
    if args.out:
        save_image(result.image, args.out)


if __name__ == "__main__":
    main()
