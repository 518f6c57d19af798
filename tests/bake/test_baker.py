"""The baker on real ray casting: analytic height fields, self-bakes, round trip, bad inputs."""

from __future__ import annotations

import inspect
import warnings

import numpy as np
import pytest

from reliefkit import InputError, Mesh
from reliefkit.bake import BakeSettings, BakeWarning, bake
from reliefkit.bake._maps import height_gradient
from reliefkit.textures import Texture, sample, texel_centers

EIGHT_BIT = 1.0 / 255.0


def _bake_field(flat_low, field_high, **kw):
    settings = BakeSettings(
        **({"maps": ("normal", "height", "bump"), "size": 64, "front": 0.05, "rear": 0.05, "padding": 0} | kw)
    )
    return bake(field_high, flat_low, settings=settings)


def test_bake_height_field_matches_analytic_height_normal_bump(flat_low, field_high, field):
    # LOW is the unit square with uv = (x, y): T = +x, B = +y, N = +z, so the exact maps are
    # height g(u, v), tangent normal normalize(-g_x, -g_y, 1) and bump (g_x, g_y).
    result = _bake_field(flat_low, field_high)
    uv = texel_centers(64, 64)
    g = field.height(uv[..., 0], uv[..., 1])
    gx, gy = field.gradient(uv[..., 0], uv[..., 1])
    assert result.stats["miss_rate"] == 0.0
    assert np.all(result.coverage == 1.0)
    # HIGH is piecewise linear on a 200^2 grid: its error is ~A (2 pi)^2 h^2 / 8 = 1e-4 A
    assert np.abs(result.maps["height"][..., 0] - g).max() < 2e-3 * field.amplitude
    n = np.stack([-gx, -gy, np.ones_like(gx)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    baked = 2.0 * result.maps["normal"] - 1.0
    angle = np.degrees(np.arccos(np.clip((baked * n).sum(-1), -1, 1)))
    assert np.median(angle) < 0.2 and angle.max() < 1.0
    bump = result.maps["bump"]
    inner = (slice(2, -2), slice(2, -2))  # central differences: O(h^2) = 0.3% of the slope
    slope = field.amplitude * 2 * np.pi
    assert np.abs(bump[inner][..., 0] - gx[inner]).max() < 0.01 * slope
    assert np.abs(bump[inner][..., 1] - gy[inner]).max() < 0.01 * slope
    # the chart's border ring and the ring inside it difference the interior only (one-sided: O(h),
    # h |g''| = 10% of the slope at 64^2)
    error = np.abs(bump - np.stack([gx, gy], -1)).max()
    assert error < 0.12 * slope


def test_bake_bump_is_finite_differences_of_height(flat_low, field_high):
    result = _bake_field(flat_low, field_high, maps=("height", "bump"))
    h = result.maps["height"][..., 0].astype(np.float64)
    w = 64
    bump = result.maps["bump"]
    b_u = (h[:, 2:] - h[:, :-2]) * w / 2  # du = 1/W per column
    b_v = (h[:-2, :] - h[2:, :]) * w / 2  # dv = -1/H per row down
    # central inside the chart (the texels of its border ring, the map's edge here, are no partners)
    assert np.allclose(bump[1:-1, 2:-2, 0], b_u[1:-1, 1:-1], atol=1e-4)
    assert np.allclose(bump[2:-2, 1:-1, 1], b_v[1:-1, 1:-1], atol=1e-4)
    # one-sided into the chart next to its border ring, and the border ring takes that derivative
    assert np.allclose(bump[1:-1, 1, 0], (h[1:-1, 2] - h[1:-1, 1]) * w, atol=1e-4)
    assert np.allclose(bump[1:-1, 0, 0], bump[1:-1, 1, 0])


def test_bake_directx_flips_green_only(flat_low, field_high):
    gl = _bake_field(flat_low, field_high, maps=("normal",)).maps["normal"]
    dx = _bake_field(flat_low, field_high, maps=("normal",), y="directx").maps["normal"]
    assert np.allclose(dx[..., 1], 1.0 - gl[..., 1], atol=1e-6)
    assert np.allclose(dx[..., [0, 2]], gl[..., [0, 2]])


def test_bake_object_space_normal_is_high_normal(flat_low, field_high):
    # LOW's frame is the identity here, so object and tangent space agree
    obj = _bake_field(flat_low, field_high, maps=("normal",), normal_space="object").maps["normal"]
    tan = _bake_field(flat_low, field_high, maps=("normal",)).maps["normal"]
    assert np.abs(obj - tan).max() < 1e-5


def test_bake_cage_equals_front_offset(flat_low, field_high):
    cage = flat_low.replace(vertices=flat_low.vertices + [0.0, 0.0, 0.05])
    with_cage = bake(
        field_high, flat_low, cage=cage, settings=BakeSettings(maps=("height",), size=32, rear=0.05, padding=0)
    ).maps["height"]
    front = _bake_field(flat_low, field_high, maps=("height",), size=32).maps["height"]
    assert np.abs(with_cage - front).max() < 1e-6


def test_bake_supersampling_averages_inside_the_texel(flat_low, field_high, field):
    one = _bake_field(flat_low, field_high, maps=("height",), size=32).maps["height"][..., 0]
    many = _bake_field(flat_low, field_high, maps=("height",), size=32, samples=16)
    # the box-filtered height differs from the centre value by ~ g'' / 24 texel^2: small, not zero
    diff = np.abs(many.maps["height"][..., 0] - one)
    assert 0 < diff.max() < 0.02 * field.amplitude
    assert many.stats["rays"] == 16 * 32 * 32


def test_bake_low_onto_itself_gives_flat_tangent_normals(spot):
    with pytest.warns(BakeWarning, match="outside the \\[0, 1\\] UV square"):
        result = bake(
            spot, spot, settings=BakeSettings(maps=("normal", "height"), size=128, front="0.3%", rear="0.3%", padding=2)
        )
    covered = result.uv_coverage > 0
    assert covered.mean() > 0.45
    flat = np.abs(result.maps["normal"] - [0.5, 0.5, 1.0]).max(-1)
    assert flat.max() <= EIGHT_BIT  # every texel, padding included
    assert np.abs(result.maps["height"][covered]).max() < 1e-5
    assert result.stats["miss_rate"] == 0.0


def test_bake_round_trip_displaced_height(spot):
    """Displace spot by a known height map, bake its height back: within 1% of the amplitude on >= 99%."""
    from reliefkit.displace import DisplaceSettings, displace

    size, scale = 512, 0.02
    with pytest.warns(BakeWarning):
        pos = bake(
            spot, spot, settings=BakeSettings(maps=("position",), size=size, front="0.2%", rear="0.2%", padding=8)
        ).maps["position"]
    # a height defined on the surface (seam-consistent), written through spot's own UV layout
    p = pos.astype(np.float64)
    h = 0.5 + 0.5 * np.sin(2 * np.pi * p[..., 0] / 0.8 + 0.3) * np.cos(2 * np.pi * p[..., 1] / 0.9) * np.cos(
        2 * np.pi * p[..., 2] / 1.1 + 1.0
    )
    texture = Texture(h[..., None].astype(np.float32))
    high = displace(
        spot, height=texture, settings=DisplaceSettings(scale=scale, midlevel=0.5, scheme="midpoint", level=3)
    ).mesh
    with pytest.warns(BakeWarning):
        result = bake(high, spot, settings=BakeSettings(maps=("height",), size=256, front=0.015, rear=0.015, padding=0))
    covered = result.uv_coverage > 0
    expected = scale * (sample(texture, texel_centers(256, 256))[..., 0] - 0.5)
    amplitude = scale * 0.5
    error = np.abs(result.maps["height"][..., 0] - expected)[covered]
    assert np.mean(error <= 0.01 * amplitude) >= 0.99
    assert result.stats["miss_rate"] < 0.001


def test_bake_ao_open_plane_is_unoccluded(flat_low):
    result = bake(flat_low, flat_low, settings=BakeSettings(maps=("ao",), size=16, ao_rays=8))
    assert np.all(result.maps["ao"] == 1.0)


def test_bake_ao_inside_a_box_is_occluded(flat_low):
    lid = flat_low.replace(vertices=flat_low.vertices * [3, 3, 1] + [-1, -1, 0.02], faces=flat_low.faces[:, ::-1])
    both = Mesh(
        np.concatenate([flat_low.vertices, lid.vertices]),
        np.concatenate([flat_low.faces, lid.faces + flat_low.n_vertices]),
    )
    result = bake(
        both,
        flat_low,
        settings=BakeSettings(maps=("ao",), size=16, ao_rays=16, front=0.005, rear=0.005, ao_distance=1.0),
    )
    assert result.maps["ao"].max() < 0.2


def test_bake_curvature_matches_height_field(flat_low, field_high, field):
    result = _bake_field(flat_low, field_high, maps=("curvature",), size=32)
    uv = texel_centers(32, 32)
    x, y = uv[..., 0], uv[..., 1]
    k = (2 * np.pi) ** 2
    g = field.height(x, y)
    gx, gy = field.gradient(x, y)
    gxx = gyy = -k * g
    gxy = -field.amplitude * k * np.cos(2 * np.pi * (x + 0.1)) * np.sin(2 * np.pi * (y - 0.2))
    # mean curvature of the graph z = g(x, y), positive where convex (at the peaks)
    mean = -((1 + gy**2) * gxx - 2 * gx * gy * gxy + (1 + gx**2) * gyy) / (2 * (1 + gx**2 + gy**2) ** 1.5)
    baked = result.maps["curvature"][..., 0]
    inner = (slice(2, -2), slice(2, -2))  # the cotangent Laplacian is not curvature at the border
    assert np.abs(baked[inner] - mean[inner]).max() < 0.05 * np.abs(mean).max()


def test_bake_miss_mark_leaves_texels_uncovered(flat_low, field_high):
    half = Mesh(field_high.vertices, field_high.faces[: len(field_high.faces) // 2 + 200])
    result = bake(
        half, flat_low, settings=BakeSettings(maps=("height",), size=32, front=0.05, rear=0.05, miss="mark", padding=0)
    )
    assert 0.3 < result.stats["miss_rate"] < 0.5
    assert np.isclose(1 - result.coverage.mean(), result.stats["miss_rate"])
    closest = bake(half, flat_low, settings=BakeSettings(maps=("height",), size=32, front=0.05, rear=0.05, padding=0))
    assert np.array_equal(closest.coverage, result.coverage)


def test_bake_padding_fills_around_islands(spot):
    with pytest.warns(BakeWarning):
        result = bake(
            spot, spot, settings=BakeSettings(maps=("height", "normal"), size=64, padding=3, normal_space="object")
        )
    from scipy.ndimage import distance_transform_edt

    covered = result.uv_coverage > 0
    filled = np.any(result.maps["normal"] != 0.5, axis=-1)
    assert np.array_equal(filled | covered, filled)
    assert (filled & ~covered).sum() > 0
    assert distance_transform_edt(~covered)[filled].max() <= 3.0  # Euclidean texels


def test_bake_rejects_low_without_uvs(spot):
    with pytest.raises(InputError, match="relief unwrap"):
        bake(spot, spot.without_uvs(), settings=BakeSettings())


def test_bake_rejects_unreachable_high_with_suggestion(spot):
    far = spot.replace(vertices=spot.vertices * 1.2)
    with pytest.raises(InputError, match=r"miss HIGH.*--front .* --rear"):
        bake(far, spot, settings=BakeSettings(size=64, front="0.1%", rear="0.1%"))


def test_bake_rejects_cage_with_other_topology(spot, flat_low):
    with pytest.raises(InputError, match="cage must have LOW's topology"):
        bake(spot, spot, cage=flat_low, settings=BakeSettings(size=16))


@pytest.mark.parametrize(
    "options",
    [
        {"size": 0},
        {"size": 100000},
        {"samples": 0},
        {"maps": ("shiny",)},
        {"normal_space": "world"},
        {"y": "up"},
        {"padding": -1},
    ],
)
def test_bake_settings_reject_absurd_values(options):
    with pytest.raises(InputError):
        BakeSettings(**options)


def test_bake_settings_default_size_is_the_cli_default():
    # the library defaulted to 1024 while `relief bake` used 2048: one default now, taken by the CLI
    from dataclasses import fields

    from reliefkit.bake._settings import DEFAULT_SIZE
    from reliefkit.cli._bake import bake_command

    assert BakeSettings().shape == (DEFAULT_SIZE, DEFAULT_SIZE) == (2048, 2048)
    # each option is None unless typed (the settings' default then), and its help states that default
    params = inspect.signature(bake_command).parameters
    options = {name: p.default for name, p in params.items() if name in {f.name for f in fields(BakeSettings)}}
    assert all(o.default is None for o in options.values())
    assert f"(default: {DEFAULT_SIZE})" in options["size"].help
    assert f"(default: {','.join(BakeSettings().maps)})" in options["maps"].help
    for f in fields(BakeSettings):
        if f.name in params and f.name not in ("maps", "size", "front"):
            assert f"(default: {f.default})" in options[f.name].help, f.name
    # --front is None on the command line (so that it can be refused with --cage) and then BakeSettings' default
    front_help = options["front"].help
    assert options["front"].default is None and f"default: {BakeSettings().for_cage(False).front}" in front_help


@pytest.mark.parametrize(
    "options",
    [{"size": 64.5}, {"size": (64, 64.5)}, {"size": "64.5"}, {"samples": 2.5}, {"padding": 1.5}, {"size": True}],
)
def test_bake_settings_refuse_non_integer_counts(options):
    # 64.5 was silently truncated to 64
    name = next(iter(options))
    with pytest.raises(InputError, match=f"{name} must be a whole number"):
        BakeSettings(**options)


def test_bake_settings_accept_whole_floats_and_strings():
    s = BakeSettings(size=64.0, samples=4.0)
    assert s.shape == (64, 64) and s.samples == 4 and isinstance(s.samples, int)
    assert BakeSettings(size="32").shape == (32, 32)


@pytest.mark.parametrize("maps", ["", ",", (), ("coverage",)])
def test_bake_settings_no_maps_says_so(maps):
    with pytest.raises(InputError, match="^no maps given: choose from normal, height"):
        BakeSettings(maps=maps)


def test_bake_self_first_hit_warns_of_rays_starting_inside_high(spot):
    # spot's snout folds closer than front (1% of the diagonal): from LOW pushed out by front, a few
    # rays start inside another part of spot and Blender's rule takes that part's back face
    with pytest.warns(BakeWarning) as record:
        first = bake(spot, spot, settings=BakeSettings(maps=("height",), size=256, padding=0))
    messages = [str(w.message) for w in record]
    spikes = int((np.abs(first.maps["height"]) > 0.5 * first.stats["front"]).sum())
    assert spikes == first.stats["early_hit_texels"] == 5
    assert any(m.startswith("5 texels' first hit lies at the very start") and "--hit nearest" in m for m in messages), (
        messages
    )
    with pytest.warns(BakeWarning, match="outside the") as record:
        nearest = bake(spot, spot, settings=BakeSettings(maps=("height",), size=256, padding=0, hit="nearest"))
    assert not any("first hit" in str(w.message) for w in record)
    assert nearest.stats["early_hit_texels"] == 0
    assert np.abs(nearest.maps["height"]).max() < 1e-5


def test_bake_settings_round_trip_dict():
    s = BakeSettings(maps=("normal", "ao"), size=(64, 128), front="2%", samples=4)
    assert BakeSettings.from_dict(s.to_dict()) == s
    with pytest.raises(InputError, match="unknown bake setting"):
        BakeSettings.from_dict({"colour": 1})


def test_bake_warns_on_overlapping_uvs(flat_low, field_high):
    uv = flat_low.uvs * 0.5 + 0.25
    doubled = flat_low.replace(
        uvs=np.concatenate([uv, uv]),
        uv_faces=np.where(
            np.arange(flat_low.n_faces)[:, None] % 2 == 0, flat_low.uv_faces, flat_low.uv_faces + len(uv)
        ),
    )
    shifted = doubled.replace(uvs=np.concatenate([uv, uv + [0.1, 0.0]]))
    with pytest.warns(BakeWarning, match=r"overlap on \d+ texels \(\d+\.\d+% of the UV square\)"):
        bake(field_high, shifted, settings=BakeSettings(maps=("height",), size=32, front=0.05, rear=0.05))


def test_height_gradient_respects_charts():
    h = np.tile(np.arange(6, dtype=np.float64), (3, 1))  # dh/dcolumn = 1, so dh/du = W = 6
    chart = np.zeros((3, 6), np.int32)
    chart[:, 3:] = 1
    b = height_gradient(h, chart)
    assert np.allclose(b[..., 0], 6.0)  # one-sided at chart borders keeps the slope
    assert np.allclose(b[..., 1], 0.0)
    chart[:, 5] = -1
    assert height_gradient(h, chart)[0, 5, 0] == 0.0


def test_bake_tiles_do_not_change_the_result(spot):
    settings = dict(maps=("normal", "height", "bump"), size=64, padding=2, front="0.5%", rear="0.5%")
    with pytest.warns(BakeWarning):
        whole = bake(spot, spot, settings=BakeSettings(**settings))
    with pytest.warns(BakeWarning):
        tiled = bake(spot, spot, settings=BakeSettings(**settings, tile=1024))  # 16 rows per tile
    for name in settings["maps"]:
        assert np.array_equal(whole.maps[name], tiled.maps[name])
    assert np.array_equal(whole.coverage, tiled.coverage)


def test_bake_warns_about_uvs_outside_the_square_with_their_area(spot, flat_low, field_high):
    # spot's atlas pokes 10 faces, 0.44% of its UV area, over the edge
    with pytest.warns(BakeWarning, match=r"10 of 5856 LOW faces \(0\.44% of the UV area\) reach outside"):
        small = bake(spot, spot, settings=BakeSettings(maps=("height",), size=32, padding=0))
    assert small.stats["uv_outside"]["faces"] == 10
    assert small.stats["uv_outside"]["area_fraction"] == pytest.approx(0.0044, abs=5e-4)
    assert len(small.stats["warnings"]) == 1
    shifted = flat_low.replace(uvs=flat_low.uvs + [0.25, 0.0])
    with pytest.warns(BakeWarning, match=r"\(\d+\.\d+% of the UV area\) reach outside the \[0, 1\] UV square"):
        loud = bake(field_high, shifted, settings=BakeSettings(maps=("height",), size=32, front=0.05, rear=0.05))
    assert loud.stats["uv_outside"]["area_fraction"] > 0.2
    assert loud.uv_coverage.mean() == 25 / 32  # columns u >= 0.25, one conservative column included


def test_encode_tangent_equals_world_to_tangent(rng):
    # the closed form is reliefkit.mesh.world_to_tangent with B = s cross(N, T) substituted
    from reliefkit.bake._bake import encode_tangent
    from reliefkit.mesh import bitangents, world_to_tangent

    k = 1000
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.concatenate([rng.normal(size=(k, 3)), rng.choice([-1.0, 1.0], (k, 1))], axis=1).astype(np.float32)
    normal = rng.normal(size=(k, 3)).astype(np.float32)
    t[:5, :3] = normal[:5] * 2.0  # singular frames: T parallel to N
    expected = world_to_tangent(n.astype(np.float32), t[:, :3], bitangents(normal, t), normal)
    got = encode_tangent(n, t, normal)
    assert got.dtype == np.float32
    assert np.allclose(got, expected, atol=2e-5)
    assert np.array_equal(got[:5], np.tile([0.0, 0.0, 1.0], (5, 1)))


def test_pad_blocks_fill_from_a_nearest_valid_texel(rng):
    # blocks of 16 texels with padding 5: each filled texel takes the value of a valid texel at
    # exactly the Euclidean distance of the nearest one (scipy's whole-image transform; ties may differ)
    from scipy.ndimage import binary_dilation, distance_transform_edt

    from reliefkit.bake._maps import pad

    valid = binary_dilation(rng.random((70, 90)) < 0.004, iterations=4)
    h, w = valid.shape
    ident = np.stack(np.mgrid[0:h, 0:w], axis=-1).astype(np.float32)
    image = np.where(valid[..., None], ident, -1.0).astype(np.float32)
    pad([image], valid, 5, block=16)
    dist = distance_transform_edt(~valid)
    filled = ~valid & (dist <= 5)
    assert np.all(image[~valid & (dist > 5)] == -1.0)
    src = image[filled].astype(int)
    assert valid[src[:, 0], src[:, 1]].all()
    rr, cc = np.nonzero(filled)
    assert np.allclose(np.hypot(src[:, 0] - rr, src[:, 1] - cc), dist[filled])


def test_bake_progress_moves_within_a_band_and_ends_at_the_total(spot):
    calls = []
    settings = BakeSettings(maps=("normal", "height"), size=256, samples=2, front=0.01, rear=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BakeWarning)  # spot's UVs reach slightly outside [0, 1]
        bake(spot, spot, settings=settings, progress=lambda done, total, label: calls.append((done, total, label)))
    done = [c[0] for c in calls]
    assert len(calls) > 2  # one band (256^2 < settings.tile) but several chunks and samples
    assert done == sorted(done)
    assert calls[-1][:2] == (256 * 2, 256 * 2) and {c[2] for c in calls} == {"baking"}
