"""compare(): both paths from one input; zero amplitude, parallax, other inputs and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _compare_shapes import grid_plane
from skimage.transform import resize

from reliefkit import save_mesh
from reliefkit.compare import CompareSettings, compare, compare_sweep, parse_sweep
from reliefkit.errors import InputError
from reliefkit.mesh import Mesh

SMALL = dict(width=96, height_px=96, level=2, max_edge=None)

# keys that measure an error: 0 means bump mapping matches displacement
ERROR_KEYS = {
    "silhouette": ("pixels", "one_minus_iou", "contour_mean_px", "contour_hausdorff_px", "share"),
    "cast_shadow": ("pixels", "one_minus_iou", "contour_mean_px", "contour_hausdorff_px", "roughness_excess"),
    "self_shadow": ("pixels", "rate", "radiance_rmse", "luminance_excess", "energy_share"),
    "averted": ("pixels", "rate", "coarse_pixels", "true_pixels", "leaked_energy"),
    "image": ("rmse", "dssim", "flip_mean", "flip_mean_image", "max_abs_error"),
    "grazing": ("curve_area_rmse", "uv_shift_mean_texels", "uv_shift_p95_texels", "parallax_mean_texels"),
}


@pytest.fixture(scope="module")
def brick_height(brick) -> np.ndarray:
    """scikit-image's brick photograph as a 96 x 96 height map."""
    return resize(brick, (96, 96), anti_aliasing=True).astype(np.float32)


def test_compare_zero_amplitude_gives_zero_on_every_metric(brick_height):
    res = compare(grid_plane(8), brick_height, settings=CompareSettings(amplitude=0.0, **SMALL))
    for group, keys in ERROR_KEYS.items():
        for key in keys:
            # uv shifts carry float32 interpolation noise of ~1e-5 texels; outline crossings are located to
            # 1/1331 px on each path's own triangles, which Embree may split one step apart at an edge
            tolerance = 2e-3 if key.startswith("contour_") else 1e-4
            assert res.metrics[group][key] == pytest.approx(0.0, abs=tolerance), (group, key)
    assert res.metrics["image"]["ssim"] == 1.0
    assert res.metrics["image"]["psnr_db"] == math.inf
    assert res.metrics["cast_shadow"]["border_roughness"] == 1.0
    assert res.to_dict()["metrics"]["image"]["psnr_db"] is None


def test_compare_nonzero_amplitude_gives_errors(brick_height):
    res = compare(
        grid_plane(8),
        brick_height,
        settings=CompareSettings(amplitude=0.15, light_elevation=25.0, light_azimuth=120.0, **SMALL),
    )
    m = res.metrics
    assert m["silhouette"]["pixels"] > 0 and m["image"]["rmse"] > 0 and m["self_shadow"]["pixels"] > 0
    assert 0 < m["image"]["ssim"] < 1
    att = m["attribution"]
    assert sum(att[k]["mse_share"] for k in att["order"]) == pytest.approx(100.0)


def test_grazing_metric_uv_shift_matches_parallax_prediction():
    # a smooth sine relief seen at 65 degrees from the normal: the uv shift between the paths is
    # h tan(theta) (Kaneko et al. 2001); the median ratio measured / predicted is 1 within 10%
    r, c = np.mgrid[0:64, 0:64]
    h = (0.5 + 0.5 * np.sin(2 * np.pi * 4 * c / 64) * np.sin(2 * np.pi * 4 * r / 64)).astype(np.float32)
    res = compare(
        grid_plane(16), h, settings=CompareSettings(amplitude=0.1, camera_elevation=25.0, **{**SMALL, "level": 3})
    )
    g = res.metrics["grazing"]
    assert g["uv_shift_median_texels"] > 0.5
    assert g["parallax_ratio"] == pytest.approx(1.0, abs=0.1)
    assert len(g["rmse_by_angle"]) == len(g["bin_edges_deg"]) - 1


def test_compare_sweep_one_result_per_point(brick_height):
    results = compare_sweep(
        grid_plane(8),
        brick_height,
        sweep=[parse_sweep("amplitude=0:0.1:3")],
        metrics=["silhouette", "image"],
        settings=CompareSettings(**SMALL),
    )
    assert [r.params["sweep"]["amplitude"] for r in results] == [0.0, 0.05, 0.1]
    rmse = [r.metrics["image"]["rmse"] for r in results]
    assert rmse[0] == 0 and rmse[0] < rmse[1] < rmse[2]
    assert results[2].params["settings"]["amplitude"] == 0.1


def test_compare_given_high_mesh_equals_displacing_low(tmp_path, brick_height):
    from reliefkit.displace import DisplaceSettings, displace

    low = grid_plane(8)
    from reliefkit.textures import as_texture

    high = displace(
        low, height=as_texture(brick_height), settings=DisplaceSettings(scale=0.1, scheme="midpoint", level=2)
    ).mesh
    save_mesh(high, tmp_path / "high.obj")
    a = compare(low, brick_height, metrics=["silhouette"], settings=CompareSettings(amplitude=0.1, **SMALL)).metrics[
        "silhouette"
    ]
    b = compare(
        low,
        brick_height,
        high=tmp_path / "high.obj",
        metrics=["silhouette"],
        settings=CompareSettings(amplitude=0.1, **SMALL),
    ).metrics["silhouette"]
    assert abs(a["pixels"] - b["pixels"]) <= 2


def test_compare_missing_maps_raises():
    with pytest.raises(InputError, match="height map"):
        compare(grid_plane(4), settings=CompareSettings(**SMALL))


def test_compare_missing_height_file_raises(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        compare(grid_plane(4), tmp_path / "nope.png", settings=CompareSettings(**SMALL))


def test_compare_mesh_without_uvs_raises(brick_height):
    p = grid_plane(4)
    with pytest.raises(InputError, match="no UV coordinates") as info:
        compare(Mesh(p.vertices, p.faces), brick_height, settings=CompareSettings(**SMALL))
    # the fix compare can use: it has no --solid
    assert "relief unwrap" in str(info.value) and "--solid" not in str(info.value)


def test_compare_unknown_option_raises(brick_height):
    with pytest.raises(InputError, match="unknown compare options"):
        compare(grid_plane(4), brick_height, settings=CompareSettings.from_dict({"wobble": 3}))


def test_compare_camera_sees_nothing_raises(tmp_path, brick_height):
    scene = tmp_path / "away.toml"
    scene.write_text(
        "[camera]\neye = [0, 0, 10]\ntarget = [0, 0, 20]\nup = [0, 1, 0]\nfov = 30\nwidth = 32\nheight = 32\n"
        "[[lights]]\ntype = 'directional'\nazimuth = 0\nelevation = 45\n"
        "[[objects]]\nmesh = 'unused.obj'\n"
    )
    save_mesh(grid_plane(4), tmp_path / "unused.obj")
    with pytest.raises(InputError, match="sees nothing|sees neither"):
        compare(grid_plane(4), brick_height, scene=scene, settings=CompareSettings(level=2, max_edge=None))


def test_compare_scene_template_camera_and_lights_are_used(tmp_path, brick_height):
    scene = tmp_path / "s.toml"
    scene.write_text(
        "ambient = 0.1\n[camera]\neye = [0, -3, 3]\ntarget = [0, 0, 0]\nfov = 40\nwidth = 48\nheight = 40\n"
        "[[lights]]\ntype = 'directional'\nazimuth = 90\nelevation = 30\n"
        "[[objects]]\nmesh = 'unused.obj'\n[objects.material]\nbase_color = [0.5, 0.6, 0.7]\n"
    )
    save_mesh(grid_plane(4), tmp_path / "unused.obj")
    res = compare(
        grid_plane(4), brick_height, scene=scene, settings=CompareSettings(amplitude=0.05, level=1, max_edge=None)
    )
    assert res.bump.image.shape == (40, 48, 3)
    assert res.params["camera"]["eye"] == [0.0, -3.0, 3.0]
    assert len(res.params["lights"]) == 1


def test_compare_scene_template_terminator_fix_is_not_inherited(tmp_path, brick_height):
    # the fix is the comparison's setting: a template material asking for it changes neither path,
    # and --terminator-fix on such a template fixes the bump path once, not twice
    scene = (
        "ambient = 0.1\n[camera]\neye = [0, -3, 3]\ntarget = [0, 0, 0]\nfov = 40\nwidth = 48\nheight = 40\n"
        "[[lights]]\ntype = 'directional'\nazimuth = 90\nelevation = 10\n[[objects]]\nmesh = 'unused.obj'\n"
    )
    (tmp_path / "plain.toml").write_text(scene)
    (tmp_path / "asks.toml").write_text(scene + "[objects.material]\nterminator_fix = true\n")
    save_mesh(grid_plane(4), tmp_path / "unused.obj")

    def run(name, **kw):
        return compare(
            grid_plane(4),
            brick_height,
            scene=tmp_path / name,
            metrics=["averted"],
            settings=CompareSettings(amplitude=0.1, level=1, max_edge=None, **kw),
        )

    plain, asks = run("plain.toml"), run("asks.toml")
    assert np.array_equal(asks.bump.image, plain.bump.image)
    assert "fix_removed_share" not in asks.metrics["averted"]
    fixed, asks_fixed = run("plain.toml", terminator_fix=True), run("asks.toml", terminator_fix=True)
    assert not np.array_equal(fixed.context.image_b, plain.context.image_b)
    assert np.array_equal(asks_fixed.context.image_b, fixed.context.image_b)
    assert np.array_equal(asks_fixed.bump.image, plain.bump.image)


def test_compare_flat_normal_map_against_same_plane_gives_zero(tmp_path):
    # a flat tangent-space normal map (rgb = (0.5, 0.5, 1), OpenGL) leaves the coarse normal unchanged,
    # and HIGH = LOW: bump path and displacement path are the same picture
    flat = np.zeros((16, 16, 3), np.float32)
    flat[...] = (0.5, 0.5, 1.0)
    low = grid_plane(4)
    save_mesh(low, tmp_path / "low.obj")
    res = compare(
        low,
        normal_map=flat,
        high=tmp_path / "low.obj",
        settings=CompareSettings(width=48, height_px=48),
        metrics=["silhouette", "image", "averted"],
    )
    assert res.params["bump_path"]["shading"] == "normal_map"
    assert res.metrics["silhouette"]["pixels"] == 0
    assert res.metrics["image"]["rmse"] == pytest.approx(0.0, abs=2e-3)
    assert res.metrics["averted"]["pixels"] == 0


def test_compare_amplitude_sweep_with_normal_map_and_high_raises(tmp_path):
    flat = np.full((8, 8, 3), 0.5, np.float32)
    save_mesh(grid_plane(4), tmp_path / "low.obj")
    with pytest.raises(InputError, match="amplitude sweep needs a height map"):
        compare_sweep(grid_plane(4), normal_map=flat, high=tmp_path / "low.obj", sweep=[parse_sweep("amplitude=0:1:3")])


def test_compare_sweep_with_scene_keeps_unswept_light_azimuth(tmp_path, brick_height):
    scene = tmp_path / "s.toml"
    scene.write_text(
        "[camera]\neye = [0, -3, 3]\ntarget = [0, 0, 0]\nfov = 40\nwidth = 32\nheight = 32\n"
        "[[lights]]\ntype = 'directional'\nazimuth = 75\nelevation = 30\n"
        "[[objects]]\nmesh = 'unused.obj'\n"
    )
    save_mesh(grid_plane(4), tmp_path / "unused.obj")
    res = compare_sweep(
        grid_plane(4),
        brick_height,
        scene=scene,
        sweep=[parse_sweep("light_elevation=20,50")],
        settings=CompareSettings(level=1, max_edge=None),
        metrics=["image"],
    )
    for r, el in zip(res, (20.0, 50.0)):
        assert r.params["settings"]["light_azimuth"] == pytest.approx(75.0)
        d = np.asarray(r.params["lights"][0]["direction_to_light"])
        assert math.degrees(math.asin(d[2])) == pytest.approx(el)


def test_compare_zero_amplitude_on_curved_mesh_gives_zero_with_relief_normals(spot, brick_height):
    # the displacement path shades with relief normals over LOW's smooth field, so the
    # refined base's facets are not counted as bump-mapping error (docs/metrics.md)
    res = compare(spot, brick_height, settings=CompareSettings(amplitude=0.0, up=(0.0, 1.0, 0.0), **SMALL))
    assert res.metrics["image"]["rmse"] == pytest.approx(0.0, abs=1e-4)
    assert res.metrics["silhouette"]["pixels"] == 0
    geo = compare(
        spot,
        brick_height,
        settings=CompareSettings(amplitude=0.0, up=(0.0, 1.0, 0.0), disp_normals="geometric", **SMALL),
    )
    assert geo.metrics["image"]["rmse"] > 10 * max(res.metrics["image"]["rmse"], 1e-6)


def test_compare_baked_normal_map_path_beats_a_flat_map(spot, brick_height):
    """The whole pipeline: displace spot, bake its normal map onto spot, compare that bump path with the
    displaced mesh. The baked map must explain most of the shading error a flat (no relief) map leaves."""
    import warnings

    from reliefkit.bake import BakeSettings, bake
    from reliefkit.displace import DisplaceSettings, displace

    from reliefkit.textures import Texture

    high = displace(
        spot, height=Texture(brick_height), settings=DisplaceSettings(scheme="midpoint", level=3, scale=0.06)
    ).mesh
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # spot's UVs poke 0.4% outside [0, 1]: BakeWarning, expected
        baked = bake(high, spot, settings=BakeSettings(maps=("normal",), size=256, front="1%", rear="1%", padding=4))
    normal = baked.maps["normal"]  # colour-encoded, rgb = (n + 1) / 2
    flat = np.zeros_like(normal) + np.array([0.5, 0.5, 1.0], np.float32)
    opts = dict(up=(0.0, 1.0, 0.0), width=96, height_px=96)  # no scale: it has no effect in this form
    with_map = compare(spot, normal_map=normal, high=high, settings=CompareSettings(**opts))
    without = compare(spot, normal_map=flat, high=high, settings=CompareSettings(**opts))

    # per-pixel shading-normal angle between the paths where both see the object: the baked map
    # must recover most of the relief's normals (image RMSE is dominated by silhouettes and shadows)
    def median_angle(res):
        both = (res.bump.object_id >= 0) & (res.disp.object_id >= 0)
        cos = np.clip((res.bump.shading_normal[both] * res.disp.shading_normal[both]).sum(-1), -1, 1)
        return float(np.degrees(np.median(np.arccos(cos))))

    a_map, a_flat = median_angle(with_map), median_angle(without)
    print(f"median normal angle with the baked normal map {a_map:.2f} deg, with a flat map {a_flat:.2f} deg")
    assert a_map < 0.5 * a_flat
    assert with_map.metrics["image"]["rmse"] < without.metrics["image"]["rmse"]
    # geometry errors do not depend on the shading: silhouettes are LOW's in both
    assert with_map.metrics["silhouette"]["pixels"] == without.metrics["silhouette"]["pixels"]


def test_reliefkit_compare_module_gives_compare(brick_height):
    import reliefkit

    res = reliefkit.compare.compare(grid_plane(8), brick_height, settings=CompareSettings(amplitude=0.0, **SMALL))
    assert isinstance(res, reliefkit.compare.ComparisonResult)
    assert res.to_dict()["metrics"]["silhouette"]["pixels"] == 0


def test_every_declared_metric_key_is_returned_and_every_returned_scalar_declared(brick_height):
    # the declared keys are what --envelope-metric is checked against before any render
    from reliefkit.compare import metric_keys

    res = compare(
        grid_plane(4),
        brick_height,
        settings=CompareSettings(amplitude=0.05, terminator_fix=True, width=32, height_px=32, level=1, max_edge=None),
    )
    returned = {
        f"{g}.{k}"
        for g, values in res.metrics.items()
        for k, v in values.items()
        if v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
    }
    assert returned == set(metric_keys())


def test_check_metric_key_lists_the_valid_keys():
    from reliefkit.compare import check_metric_key

    assert check_metric_key("image.flip_mean") == "image.flip_mean"
    with pytest.raises(InputError, match=r"unknown metric key 'image.flipmean'.*image\.flip_mean"):
        check_metric_key("image.flipmean")
    with pytest.raises(InputError, match="unknown metric key 'image.rmse'"):
        check_metric_key("image.rmse", ["silhouette"])  # only the metrics that are run


def test_scale_without_a_height_map_is_refused_and_not_recorded(tmp_path):
    flat = np.zeros((8, 8, 3), np.float32) + np.array([0.5, 0.5, 1.0], np.float32)
    save_mesh(grid_plane(4), tmp_path / "low.obj")
    with pytest.raises(InputError, match="--scale .* has no effect"):
        compare(
            grid_plane(4),
            normal_map=flat,
            high=tmp_path / "low.obj",
            settings=CompareSettings(amplitude=0.3, width=32, height_px=32),
        )
    res = compare(
        grid_plane(4),
        normal_map=flat,
        high=tmp_path / "low.obj",
        settings=CompareSettings(width=32, height_px=32),
        metrics=["image"],
    )
    assert res.params["settings"]["amplitude"] is None


def test_key_light_other_than_0_without_scene_is_refused(brick_height):
    with pytest.raises(InputError, match="only light is the key light, index 0"):
        compare(grid_plane(4), brick_height, settings=CompareSettings(key_light=1, **SMALL))


def test_zero_amplitude_is_exact_on_a_flat_mesh_and_geometrically_exact_on_spot(spot, brick_height):
    # docs/metrics.md, "The zero-amplitude baseline": exact where LOW's normals agree; on a curved
    # mesh only the renormalised normals at the added vertices differ, by a fraction of a degree
    flat = compare(grid_plane(8), brick_height, metrics=["image"], settings=CompareSettings(amplitude=0.0, **SMALL))
    assert flat.metrics["image"]["rmse"] == 0.0 and flat.metrics["image"]["psnr_db"] == math.inf
    res = compare(
        spot,
        brick_height,
        settings=CompareSettings(amplitude=0.0, up=(0.0, 1.0, 0.0), **SMALL),
        metrics=["silhouette", "cast_shadow", "self_shadow", "averted", "image"],
    )
    for group in ("silhouette", "cast_shadow", "self_shadow", "averted"):
        assert res.metrics[group]["pixels"] == 0, group
    both = (res.bump.object_id >= 0) & (res.disp.object_id >= 0)
    cos = np.clip((res.bump.shading_normal[both] * res.disp.shading_normal[both]).sum(-1), -1, 1)
    assert np.degrees(np.arccos(cos)).max() < 0.5
    assert res.metrics["image"]["rmse"] < 1e-4
