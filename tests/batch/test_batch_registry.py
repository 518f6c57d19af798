"""Job types from stage signatures, and TOML values checked against annotations."""

from __future__ import annotations

import os
import tomllib
from typing import Any, Literal

import pytest

from reliefkit.batch import get_job_type, job_types, register_job
from reliefkit.batch._registry import check_value
from reliefkit.errors import InputError


@pytest.mark.parametrize(
    ("value", "tp", "ok", "converted"),
    [
        (3, int, True, 3),
        (True, int, False, True),  # TOML true is not a count
        (3, float, True, 3.0),
        (2.5, int, False, 2.5),
        ("x", str, True, "x"),
        ("a.obj", str | os.PathLike, True, "a.obj"),
        (1, str | os.PathLike | None, False, 1),
        ("2%", float | str, True, "2%"),
        ("loop", Literal["loop", "midpoint"], True, "loop"),
        ("cubic", Literal["loop", "midpoint"], False, "cubic"),
        (1, Literal[True, 1], True, 1),
        (["a", "b"], tuple[str, ...], True, ("a", "b")),
        ([1, "b"], tuple[str, ...], False, [1, "b"]),
        ([64, 32], int | tuple[int, int], True, (64, 32)),
        ([64, 32, 1], tuple[int, int], False, [64, 32, 1]),
        ([1, 2], list[int], True, [1, 2]),
        ([0.1, 0.2], tuple, True, (0.1, 0.2)),
        ({"a": 1}, dict, True, {"a": 1}),
        ("anything", Any, True, "anything"),
    ],
)
def test_check_value_against_annotation(value, tp, ok, converted):
    assert check_value(value, tp) == (ok, converted)


def test_job_types_lists_the_stages():
    assert {"displace", "bake", "render", "compare"} <= set(job_types())


def test_get_job_type_displace_from_its_signature():
    job_type = get_job_type("displace")
    assert job_type.function_name == "reliefkit.displace._files:displace_files"
    assert job_type.required == {"low"}
    assert "progress" not in job_type.options
    assert {"low", "height"} <= set(job_type.inputs) and "out" not in job_type.inputs
    # not given: per displacement source; a number of mesh units or a share of the diagonal ("0.5%")
    assert job_type.options["scale"] == float | str | None


def test_get_job_type_bake_takes_bake_settings_fields():
    job_type = get_job_type("bake")
    # bake_files takes settings=BakeSettings(...): its fields are the options, beside its own (high, low, cage)
    from reliefkit.bake import BakeSettings

    assert set(BakeSettings.__dataclass_fields__) <= set(job_type.options)
    assert {"high", "low", "cage"} <= set(job_type.options)
    assert job_type.is_folder_output("outdir")


def test_get_job_type_unknown_lists_known():
    with pytest.raises(InputError, match="unknown job type 'bkae': use one of .*bake"):
        get_job_type("bkae")


def test_register_job_rejects_unknown_output_parameter():
    def stage(src: str, out: str, *, k: int = 1) -> dict:
        return {}

    with pytest.raises(InputError, match=r"\['dest'\] are not parameters"):
        register_job("bad-test-type", stage, outputs={"dest": "{name}/x.txt"})


@pytest.mark.parametrize(
    ("keys", "fragment"),
    [
        ('height = "{brick}"\nsweep = ["amplitude=0:1"]\n', "sweep"),
        ('height = "{brick}"\nmetrics = ["imagee"]\n', "unknown metric 'imagee'"),
        ('height = "{brick}"\nenvelope_metric = "image.nope"\n', "unknown metric key 'image.nope'"),
        ("scale = 0.01\n", "the bump path needs a height map (height = MAP) or a normal map"),
        ('normal_map = "{brick}"\n', "the displacement path needs a height map (height = MAP) or a displaced mesh"),
        (
            'height = "{brick}"\nscale = 0.06\nsweep = ["amplitude=0,0.04"]\n',
            "'scale' 0.06 and 'sweep' amplitude=0,0.04 both set the amplitude: the sweep replaces 'scale' at",
        ),
    ],
)
def test_compare_jobs_are_checked_by_compares_own_checks_at_plan_time(tmp_path, spot_path, real_assets, keys, fragment):
    from reliefkit.batch import JobFileError, plan_jobs

    text = f'[[jobs]]\ntype = "compare"\nname = "c"\nlow = "{spot_path}"\n' + keys.replace(
        "{brick}", str(real_assets["brick"])
    )
    with pytest.raises(JobFileError) as info:
        plan_jobs(tomllib.loads(text), base=tmp_path, output=tmp_path / "out")
    assert len(info.value.problems) == 1 and fragment in info.value.problems[0], info.value.problems
    assert not (tmp_path / "out").exists()


def test_a_good_compare_job_passes_the_plan_time_checks(tmp_path, spot_path, real_assets):
    from reliefkit.batch import plan_jobs

    text = (
        f'[[jobs]]\ntype = "compare"\nname = "c"\nlow = "{spot_path}"\nheight = "{real_assets["brick"]}"\n'
        'sweep = ["amplitude=0:0.02:3"]\nmetrics = ["image"]\nenvelope_metric = "image.flip_mean"\n'
    )
    (job,) = plan_jobs(tomllib.loads(text), base=tmp_path, output=tmp_path / "out").jobs
    assert job.args["sweep"] == ("amplitude=0:0.02:3",)


def test_compare_and_bake_jobs_take_the_clis_names(tmp_path, spot_path, real_assets):
    from reliefkit.batch import describe_job_type, plan_jobs

    brick = real_assets["brick"]
    text = (
        f'[[jobs]]\ntype = "compare"\nname = "c"\nbump_from = "{spot_path}"\nnormal_map = "{brick}"\n'
        f'disp_from = "{spot_path}"\nout = "report"\n'
        f'[[jobs]]\ntype = "bake"\nname = "b"\nhigh = "{spot_path}"\nlow = "{spot_path}"\nout = "maps"\n'
    )
    compare, bake = plan_jobs(tomllib.loads(text), base=tmp_path, output=tmp_path / "out").jobs
    # the stage's own parameters behind them: the manifest's keys do not change
    assert compare.args["low"] == compare.args["high"] == str(spot_path.resolve())
    assert compare.outputs == {"outdir": str(tmp_path / "out" / "report")}
    assert bake.outputs == {"outdir": str(tmp_path / "out" / "maps")}
    rows = {key: meaning for key, _, meaning in describe_job_type("compare")}
    assert rows["bump_from"] == "required (also: low)" and rows["disp_from"] == "optional (also: high)"
    assert "low" not in rows and "high" not in rows and "outdir" not in rows and "out" in rows


@pytest.mark.parametrize(
    ("keys", "fragment"),
    [
        # a missing input, as the job file wrote it
        ('disp_from = "nope.ply"\nnormal_map = "{brick}"\n', "key 'disp_from': file not found"),
        ('high = "nope.ply"\nnormal_map = "{brick}"\n', "key 'high': file not found"),
        ('normal_map = "{brick}"\n', "or a displaced mesh (disp_from = MESH)"),
        ('height = "{brick}"\nlow = "{spot}"\n', "keys 'bump_from' and 'low' are the same option; keep one"),
        ('height = "{brick}"\nmesh = "{spot}"\n', "unknown key 'mesh' (compare takes bump_from, out, height,"),
    ],
)
def test_compare_job_problems_name_the_keys_as_written(tmp_path, spot_path, real_assets, keys, fragment):
    from reliefkit.batch import JobFileError, plan_jobs

    text = f'[[jobs]]\ntype = "compare"\nname = "c"\nbump_from = "{spot_path}"\n' + keys.format(
        brick=real_assets["brick"], spot=spot_path
    )
    with pytest.raises(JobFileError) as info:
        plan_jobs(tomllib.loads(text), base=tmp_path, output=tmp_path / "out")
    assert len(info.value.problems) == 1 and fragment in info.value.problems[0], info.value.problems
    assert not any("high_path" in p or "outdir" in p for p in info.value.problems)


def test_a_displace_jobs_solid_texture_is_checked_at_plan_time_and_listed(tmp_path, spot_path):
    from reliefkit.batch import JobFileError, describe_job_type, plan_jobs
    from reliefkit.textures import procedural_names

    text = f'[[jobs]]\ntype = "displace"\nname = "d"\nlow = "{spot_path}"\nsolid = "lava"\n'
    with pytest.raises(JobFileError) as info:
        plan_jobs(tomllib.loads(text), base=tmp_path, output=tmp_path / "out")
    (problem,) = info.value.problems
    assert problem.startswith("job 1 ('d'): key 'solid': unknown procedural texture 'lava': use one of bricks,")
    rows = {key: meaning for key, _, meaning in describe_job_type("displace")}
    assert rows["solid"].endswith("one of " + ", ".join(procedural_names()))
