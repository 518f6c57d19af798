"""RenderSettings and check_render_options: render's option values refused before any work, by render itself
and by batch dry runs."""

from __future__ import annotations

import math

import pytest

from reliefkit.batch import JobFileError, load_jobfile
from reliefkit.errors import InputError
from reliefkit.render import RenderSettings, check_render_options, quick_scene, render_files

# (options, a fragment of the one-line refusal): every value quick_scene or render_files refuses
BAD = [
    ({"up": "w"}, "up must be three finite numbers x,y,z or an axis (x, y, z, -x, -y, -z); got 'w'"),
    ({"up": [0, 0, 0]}, "up must not be the zero vector"),
    ({"up": [0, 1]}, "up must be three finite numbers"),
    ({"fov": 200}, "camera fov is the vertical angle in degrees, in (0, 180); got 200"),
    ({"fov": math.nan}, "camera fov must be a finite number, got nan"),
    ({"width": 0}, "image width must be a whole number of pixels in 1..32768, got 0"),
    ({"height": 40000}, "image height must be a whole number of pixels in 1..32768, got 40000"),
    ({"azimuth": math.inf}, "view azimuth (degrees) must be a finite number"),
    ({"elevation": "high"}, "view elevation (degrees) must be a number, got 'high'"),
    ({"lights": [[30]]}, "lights entry 0 must be [azimuth, elevation]"),
    ({"lights": "30,45"}, "lights must be a list of [azimuth, elevation] pairs"),
    ({"lights": [[30, 45], [10, math.nan]]}, "lights entry 1 elevation (degrees) must be a finite number, got nan"),
    ({"ambient": -0.5}, "ambient must be >= 0, got -0.5"),
    ({"ground": "yes"}, "ground must be true or false, got 'yes'"),
    ({"bump_scale": math.inf}, "bump_scale must be a finite number, got inf"),
    ({"normal_map_y": "up"}, "unknown normal_map_y 'up': use one of opengl, directx"),
    ({"normal_map": "n.gif"}, "normal_map n.gif: unsupported image format '.gif'"),
    ({"normal_map": "n.png", "height_map": "h.png"}, "give either a normal map or a height/bump map, not both"),
    ({"base_color": [1, 2]}, "base_color must be three finite numbers (r, g, b)"),
    ({"base_color": [-1, 0, 0]}, "base_color must be non-negative"),
    ({"base_color": 3}, "base_color must be [r, g, b] (linear), a Texture or an image path, got int 3"),
    ({"supersample": 0}, "supersample must be a whole number in 1..64"),
    ({"supersample": "4"}, "supersample must be a whole number in 1..64"),
    ({"exposure": 0}, "exposure must be > 0, got 0"),
    ({"env_filter": "box"}, "unknown environment filter 'box': use one of"),
    ({"out": "x.jpg"}, "output x.jpg must end in one of"),
    ({"scene_or_mesh": "a.txt"}, "a.txt is neither a scene (.toml, .json) nor a mesh"),
    (
        {"scene_or_mesh": "s.toml", "fov": 30},
        "options ['fov'] apply to the quick form (a mesh file), not to a scene file",
    ),
]


@pytest.mark.parametrize("options, message", BAD)
def test_check_render_options_refuses_in_one_line(options, message):
    with pytest.raises(InputError) as info:
        check_render_options(options)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_check_render_options_accepts_the_defaults_and_good_values():
    check_render_options({})
    check_render_options(
        dict(
            scene_or_mesh="spot.obj",
            out="r.png",
            up=[0, 1, 0],
            fov=30,
            width=64,
            height=48,
            azimuth=-20,
            elevation=85,
            lights=[[30, 45], (200, 10)],
            ambient=0,
            ground=True,
            bump_scale=0.02,
            normal_map_y="directx",
            normal_map="bake/normal.png",
            base_color="albedo.jpg",
            supersample=4,
            exposure=1.5,
            env_filter="bilinear",
        )
    )
    # width/height re-frame a scene too: they are not quick-form options
    check_render_options(dict(scene_or_mesh="s.json", width=64, height=64, supersample=2))
    # an up axis is a direction, as everywhere: an axis name, text or three numbers
    for up in ("y", "-y", "0,1,0", [0, 2, 0]):
        check_render_options(dict(scene_or_mesh="spot.obj", up=up))
    assert RenderSettings(up="-y").up == (0.0, -1.0, 0.0) and RenderSettings(up="0,0,2").up == (0.0, 0.0, 1.0)


_MAPS = ("normal_map", "height_map", "bump_map")


def _call_form(options: dict) -> tuple[dict, dict]:
    """The maps (data arguments) and the settings fields among flat options."""
    return ({k: v for k, v in options.items() if k in _MAPS}, {k: v for k, v in options.items() if k not in _MAPS})


@pytest.mark.parametrize(
    "options, message",
    [b for b in BAD if not {"out", "scene_or_mesh", "supersample", "exposure", "env_filter"} & set(b[0])],
)
def test_quick_scene_refuses_the_same_values_before_reading_the_mesh(tmp_path, options, message):
    # the mesh does not exist: a refusal of the value shows that the check ran first
    maps, fields = _call_form(options)
    with pytest.raises(InputError) as info:
        quick_scene(tmp_path / "missing.obj", **maps, settings=RenderSettings(**fields))
    assert message in str(info.value)


@pytest.mark.parametrize("options, message", [b for b in BAD if not {"out", "scene_or_mesh"} & set(b[0])])
def test_render_files_refuses_the_same_values_before_any_work(spot_path, tmp_path, options, message):
    maps, fields = _call_form(options)
    with pytest.raises(InputError) as info:
        render_files(spot_path, tmp_path / "r.png", **maps, settings=RenderSettings(**fields))
    assert message in str(info.value)
    assert list(tmp_path.iterdir()) == []


def _jobfile(tmp_path, spot_path, jobs: str):
    path = tmp_path / "jobs.toml"
    path.write_text(f'output = "out"\n{jobs}'.replace("{spot}", spot_path.as_posix()))
    return path


def test_batch_dry_run_refuses_bad_render_values_naming_job_and_key(tmp_path, spot_path):
    path = _jobfile(
        tmp_path,
        spot_path,
        """
[[jobs]]
type = "render"
name = "upright"
mesh = "{spot}"
up = "w"

[[jobs]]
type = "render"
name = "wide"
mesh = "{spot}"
fov = 200

[[jobs]]
type = "render"
name = "fine"
mesh = "{spot}"
supersample = 0

[[jobs]]
type = "render"
name = "lit"
mesh = "{spot}"
lights = [[30]]

[[jobs]]
type = "render"
name = "sky"
mesh = "{spot}"
env_filter = "box"
""",
    )
    with pytest.raises(JobFileError) as info:
        load_jobfile(path)
    problems = info.value.problems
    assert len(problems) == 5, problems
    for job, fragment in [
        ("upright", "up must be three finite numbers x,y,z or an axis"),
        ("wide", "camera fov is the vertical angle"),
        ("fine", "supersample must be a whole number in 1..64"),
        ("lit", "lights entry 0 must be [azimuth, elevation]"),
        ("sky", "unknown environment filter 'box'"),
    ]:
        assert any(f"'{job}'" in p and fragment in p for p in problems), (job, problems)
    assert not (tmp_path / "out").exists()


def test_batch_dry_run_refuses_quick_options_for_a_scene_file(tmp_path, spot_path):
    (tmp_path / "scene.toml").write_text(f'[[objects]]\nmesh = "{spot_path.as_posix()}"\n[[lights]]\n')
    path = _jobfile(
        tmp_path, spot_path, '[[jobs]]\ntype = "render"\nname = "s"\nscene = "scene.toml"\nup = [0, 1, 0]\n'
    )
    with pytest.raises(JobFileError) as info:
        load_jobfile(path)
    assert len(info.value.problems) == 1
    assert "'s'" in info.value.problems[0] and "options ['up'] apply to the quick form" in info.value.problems[0]


def test_batch_dry_run_passes_good_render_values(tmp_path, spot_path):
    path = _jobfile(
        tmp_path,
        spot_path,
        """
[[jobs]]
type = "render"
name = "good"
mesh = "{spot}"
up = [0, 1, 0]
fov = 35
width = 64
height = 48
lights = [[30, 45], [200, 10]]
azimuth = -30
supersample = 2
exposure = 1.2
env_filter = "bilinear"
ground = true
""",
    )
    (job,) = load_jobfile(path).jobs
    assert job.name == "good" and job.args["up"] == [0, 1, 0] and job.args["supersample"] == 2


def test_quick_form_settings_and_maps_with_a_scene_are_refused_naming_them(tmp_path, spot_path):
    (tmp_path / "scene.toml").write_text(f'[[objects]]\nmesh = "{spot_path.as_posix()}"\n[[lights]]\n')
    with pytest.raises(InputError, match=r"options \['fov', 'ground'\] apply to the quick form"):
        render_files(tmp_path / "scene.toml", tmp_path / "r.png", settings=RenderSettings(fov=30, ground=True))
    with pytest.raises(InputError, match=r"options \['normal_map'\] apply to the quick form"):
        render_files(tmp_path / "scene.toml", tmp_path / "r.png", normal_map="n.png")
    # the defaults, and the options every render takes, are no quick-form options
    assert RenderSettings(fov=40.0, up="z", supersample=2, width=8).quick_options() == []
    assert not (tmp_path / "r.png").exists()


def test_envmap_files_refuses_settings_a_cube_map_does_not_use(tmp_path):
    from reliefkit.render import envmap_files

    with pytest.raises(InputError, match=r"options \['width'\] do not apply to a cube map"):
        envmap_files(tmp_path / "missing.toml", tmp_path / "cube", settings=RenderSettings(width=64))


def test_batch_dry_run_takes_an_up_axis_by_name(tmp_path, spot_path):
    path = _jobfile(tmp_path, spot_path, '[[jobs]]\ntype = "render"\nname = "y"\nmesh = "{spot}"\nup = "y"\n')
    (job,) = load_jobfile(path).jobs
    assert job.args["up"] == "y"
