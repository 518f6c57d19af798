"""Sweep parsing, sweep grids, the height map wavelength and the validity envelope."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.compare import height_wavelength, parse_sweep, sweep_points, validity_envelope
from reliefkit.errors import InputError


def test_parse_sweep_start_stop_count_includes_ends():
    axis = parse_sweep("amplitude=0:0.05:11")
    assert axis.name == "amplitude"
    assert len(axis.values) == 11
    assert axis.values[0] == 0.0 and axis.values[-1] == pytest.approx(0.05)
    assert np.allclose(np.diff(axis.values), 0.005)


def test_parse_sweep_list_and_single_point():
    assert parse_sweep("view_angle=0,30,60").values == (0.0, 30.0, 60.0)
    assert parse_sweep("light_elevation=10:10:1").values == parse_sweep("light_elevation=10").values == (10.0,)


@pytest.mark.parametrize(
    "text, match",
    [
        ("amplitude=0:0.05:0", "no points"),
        ("amplitude=", "no points"),
        ("amplitude=0:1", "not understood"),
        ("amplitude=a:b:3", "not understood"),
        ("amplitude=0:1:2.5", "not understood"),
        ("amplitude", "not name=values"),
        ("wobble=0:1:3", "cannot sweep 'wobble'"),
        ("amplitude=0:0.1:1", "one point cannot include both ends"),
        ("amplitude=0.1,0.1", "repeats 0.1"),
        ("amplitude=nan,1", "not a finite number"),
    ],
)
def test_parse_sweep_bad_input_raises(text, match):
    with pytest.raises(InputError, match=match):
        parse_sweep(text)


def test_sweep_points_grid_last_axis_fastest():
    pts = sweep_points([parse_sweep("amplitude=0,1"), parse_sweep("view_angle=10,20,30")])
    assert len(pts) == 6
    assert pts[0] == {"amplitude": 0.0, "view_angle": 10.0}
    assert pts[1] == {"amplitude": 0.0, "view_angle": 20.0}
    assert sweep_points([]) == [{}]


def test_sweep_points_repeated_axis_raises():
    with pytest.raises(InputError, match="swept once"):
        sweep_points([parse_sweep("amplitude=0,1"), parse_sweep("amplitude=2")])


@pytest.mark.parametrize("period", [8, 16, 32])
def test_height_wavelength_sine_is_its_period(period):
    x = np.arange(128)
    h = 0.5 + 0.5 * np.sin(2 * np.pi * x / period)[None, :] * np.ones((64, 1))
    assert height_wavelength(h) == pytest.approx(period, rel=1e-6)
    assert height_wavelength(h, mesh_units_per_texel=0.5) == pytest.approx(period / 2, rel=1e-6)


def test_height_wavelength_constant_map_is_infinite():
    assert height_wavelength(np.full((8, 8), 0.3)) == float("inf")


def _record(amplitude, angle, flip):
    return {
        "params": {"sweep": {"amplitude": amplitude, "view_angle": angle}},
        "metrics": {"image": {"flip_mean": flip}},
    }


def test_validity_envelope_marks_cells_below_threshold():
    # synthetic error growing with amplitude and with the view angle
    records = [_record(a, v, a * (1 + v / 30)) for a in (0.0, 0.1, 0.2) for v in (0.0, 30.0, 60.0)]
    env = validity_envelope(records, peak_to_peak=1.0, wavelength=2.0, metric="image.flip_mean", threshold=0.15)
    assert env.angle_name == "view_angle"
    assert env.ratio == (0.0, 0.05, 0.1)
    assert env.angles == (0.0, 30.0, 60.0)
    assert env.valid == ((True, True, False), (True, False, False), (True, False, False))
    assert env.to_dict()["values"][2][1] == pytest.approx(0.3)


def test_validity_envelope_needs_amplitude_and_angle():
    records = [{"params": {"sweep": {"amplitude": a}}, "metrics": {}} for a in (0.0, 0.1)]
    assert validity_envelope(records, peak_to_peak=1.0, wavelength=1.0) is None


def test_validity_envelope_takes_the_worst_case_over_a_third_axis():
    # the error depends on the light azimuth too: a cell is valid only if it is valid at every azimuth,
    # whichever order the records come in
    def rec(a, v, az):
        return {
            "params": {"sweep": {"amplitude": a, "view_angle": v, "light_azimuth": az}},
            "metrics": {"image": {"flip_mean": a * (1 + v / 30) * (3.0 if az == 90.0 else 1.0)}},
        }

    records = [rec(a, v, az) for a in (0.0, 0.1) for v in (0.0, 60.0) for az in (90.0, 0.0)]
    env = validity_envelope(records, peak_to_peak=1.0, wavelength=1.0, metric="image.flip_mean", threshold=0.2)
    assert env.reduced_over == ("light_azimuth",)
    assert env.values[0][1] == pytest.approx(0.3) and env.values[1][1] == pytest.approx(0.9)
    assert env.valid == ((True, False), (True, False))
    assert env.to_dict()["reduced_over"] == ["light_azimuth"]


@pytest.mark.parametrize("key", ["image.ssim", "image.psnr_db", "image.region_pixels"])
def test_envelope_refuses_a_metric_where_larger_is_better(key):
    from reliefkit.compare import check_envelope_metric

    with pytest.raises(InputError, match="is not an error"):
        check_envelope_metric(key)
    assert check_envelope_metric("image.dssim") == "image.dssim"


@pytest.mark.parametrize("threshold", [-1.0, float("nan"), "x"])
def test_envelope_threshold_must_be_a_finite_error_bound(threshold):
    from reliefkit.compare import check_envelope_metric

    with pytest.raises(InputError, match="envelope_threshold must be a finite number >= 0"):
        check_envelope_metric("image.flip_mean", threshold=threshold)
    assert check_envelope_metric("image.flip_mean", threshold=0.0) == "image.flip_mean"


def test_parse_sweep_refuses_an_axis_above_the_render_limit_before_computing_it():
    import tracemalloc

    from reliefkit.compare import MAX_RENDERS

    assert MAX_RENDERS == 10_000  # the limit README's Compare section states
    assert len(parse_sweep(f"amplitude=0:0.1:{MAX_RENDERS // 2}").values) == MAX_RENDERS // 2  # 2 renders each
    with pytest.raises(InputError) as info:
        parse_sweep("amplitude=0:0.1:100000")
    assert str(info.value) == (
        "sweep amplitude=0:0.1:100000 has 100,000 points, 200,000 renders (bump and displacement path each), above "
        "the limit of 10,000 renders per comparison: use fewer points per axis (COUNT in NAME=START:STOP:COUNT, or "
        "fewer values) or fewer axes"
    )
    tracemalloc.start()
    try:
        with pytest.raises(InputError, match="has 1,000,000,000,000 points"):
            parse_sweep("amplitude=0:0.1:1e12")  # linspace would need 8 TB
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20
    with pytest.raises(InputError, match="not understood"):
        parse_sweep("amplitude=0:0.1:inf")  # int(inf) raises OverflowError, not ValueError


def test_check_sweep_size_counts_every_axis_and_path():
    from reliefkit.compare import check_sweep_size, count_renders

    axes = [parse_sweep("amplitude=0:0.1:50"), parse_sweep("view_angle=0:80:50")]
    assert count_renders(axes) == 5000 and count_renders(axes, terminator_fix=True) == 7500
    assert check_sweep_size(axes) == 5000 and count_renders([]) == 2
    three = axes + [parse_sweep("light_azimuth=0:350:36")]
    with pytest.raises(InputError) as info:
        check_sweep_size(three)
    assert str(info.value) == (
        "the sweep would make 180,000 renders (50 amplitude x 50 view_angle x 36 light_azimuth points x 2 paths), "
        "above the limit of 10,000 renders per comparison: use fewer points per axis (COUNT in "
        "NAME=START:STOP:COUNT, or fewer values) or fewer axes"
    )
    with pytest.raises(InputError, match=r"would make 10,002 renders \(3,334 amplitude points x 3 paths\)"):
        check_sweep_size([parse_sweep("amplitude=0:0.1:3334")], terminator_fix=True)
    # the grid is refused before it is built
    with pytest.raises(InputError, match="would make 180,000 renders"):
        sweep_points(three)


def test_compare_sweep_refuses_too_many_renders_before_loading_anything(tmp_path):
    from reliefkit.compare import CompareSettings, compare_sweep

    axes = [parse_sweep("amplitude=0:0.1:2000"), parse_sweep("view_angle=0,30,60")]
    calls = []
    # the inputs do not exist: the refusal comes first, with the count
    with pytest.raises(InputError, match=r"would make 12,000 renders \(2,000 amplitude x 3 view_angle points x 2 "):
        compare_sweep(tmp_path / "none.obj", tmp_path / "none.png", sweep=axes, progress=lambda *a: calls.append(a))
    # 4,000 points are 8,000 renders, under the limit; with the terminator-fixed bump path 12,000
    with pytest.raises(
        InputError, match=r"would make 12,000 renders \(2,000 amplitude x 2 view_angle points x 3 paths"
    ):
        compare_sweep(
            tmp_path / "none.obj",
            tmp_path / "none.png",
            sweep=axes[:1] + [parse_sweep("view_angle=0,30")],
            settings=CompareSettings(terminator_fix=True),
        )
    assert calls == []


@pytest.mark.parametrize("amplitude", [0.06, "2%", 0.0])
def test_an_amplitude_with_an_amplitude_sweep_is_refused_before_loading_anything(tmp_path, amplitude):
    from reliefkit.compare import CompareSettings, check_swept_settings, compare_files, compare_sweep

    axes = [parse_sweep("amplitude=0:0.08:5")]
    settings = CompareSettings(amplitude=amplitude)
    shown = f"{amplitude:g}" if isinstance(amplitude, float) else amplitude
    expected = (
        f"--scale {shown} and --sweep amplitude=0,0.02,0.04,... both set the amplitude: the sweep replaces "
        "--scale at every point, so leave --scale out (or sweep another parameter)"
    )
    # the inputs do not exist and nothing is written: the refusal comes first
    for call in (
        lambda: compare_sweep(tmp_path / "none.obj", tmp_path / "none.png", sweep=axes, settings=settings),
        lambda: compare_files(
            tmp_path / "none.obj", tmp_path / "out", height=tmp_path / "none.png", sweep=axes, settings=settings
        ),
    ):
        with pytest.raises(InputError) as info:
            call()
        assert str(info.value) == expected
    assert not (tmp_path / "out").exists()
    # another axis, or no amplitude given, is fine
    check_swept_settings([parse_sweep("view_angle=0,30")], 0.06)
    check_swept_settings(axes, None)


def test_batch_dry_run_refuses_a_compare_sweep_above_the_render_limit(tmp_path, spot_path, brick):
    from reliefkit.batch import JobFileError, load_jobfile
    from reliefkit.textures import save_texture

    save_texture(brick, tmp_path / "brick.png")
    (tmp_path / "jobs.toml").write_text(
        f'[[jobs]]\ntype = "compare"\nname = "huge"\nlow = "{spot_path.as_posix()}"\nheight = "brick.png"\n'
        'sweep = ["amplitude=0:0.1:100", "view_angle=0:80:100"]\n'
        f'[[jobs]]\ntype = "compare"\nname = "fixed"\nlow = "{spot_path.as_posix()}"\nheight = "brick.png"\n'
        'sweep = ["amplitude=0:0.1:4000"]\nterminator_fix = true\n'
        f'[[jobs]]\ntype = "compare"\nname = "fine"\nlow = "{spot_path.as_posix()}"\nheight = "brick.png"\n'
        'sweep = ["amplitude=0:0.1:4000"]\n'
    )
    with pytest.raises(JobFileError) as info:
        load_jobfile(tmp_path / "jobs.toml")
    problems = info.value.problems
    assert len(problems) == 2, problems
    assert "'huge'" in problems[0] and "would make 20,000 renders (100 amplitude x 100 view_angle points" in problems[0]
    assert "'fixed'" in problems[1] and "would make 12,000 renders (4,000 amplitude points x 3 paths)" in problems[1]


def test_readme_states_the_render_limit_compare_applies():
    from pathlib import Path

    from reliefkit.compare import MAX_RENDERS

    readme = (Path(__file__).parents[2] / "README.md").read_text(encoding="utf-8")
    assert f"{MAX_RENDERS:,} (`reliefkit.compare.MAX_RENDERS`)" in readme
