"""Job files: expansion (defaults, overrides, globs, templates) and one clear line per problem."""

from __future__ import annotations

import pytest
from _batch_outputs import load_jobs  # tests/batch is on sys.path (conftest.py)

from reliefkit.batch import JobFileError, plan_jobs
from reliefkit.errors import InputError


def test_load_jobfile_defaults_overrides_and_globs(tmp_path, toy_type, toy_assets):
    plan = load_jobs(
        tmp_path,
        """
output = "results"
[defaults]
repeat = 2
[defaults.toy]
mode = "upper"
tags = ["x", "y"]
[[jobs]]
type = "toy"
name = "{stem}"
src = "assets/*.txt"
[[jobs]]
type = "toy"
src = "assets/a.txt"
repeat = 5
mode = "copy"
out = "single/a-copy.txt"
""",
    )
    assert plan.output == (tmp_path / "results").resolve()
    names = [j.name for j in plan.jobs]
    # sorted glob matches, then the explicit job with the default name "{type}-{stem}"
    assert names == ["a", "b", "c", "toy-a"]
    globbed = plan.jobs[0]
    assert globbed.args["repeat"] == 2 and globbed.args["mode"] == "upper"
    assert globbed.args["tags"] == ("x", "y")  # a TOML list becomes the annotated tuple
    assert globbed.inputs == {"src": str((toy_assets / "a.txt").resolve())}
    assert globbed.outputs == {"out": str(plan.output / "a" / "out.txt")}
    single = plan.jobs[3]
    assert single.args["repeat"] == 5 and single.args["mode"] == "copy"
    assert single.outputs["out"] == str(plan.output / "single" / "a-copy.txt")


def test_load_jobfile_glob_fields_name_other_inputs(tmp_path, toy_type, toy_assets):
    (toy_assets / "a.txt").rename(toy_assets / "a_high.txt")
    plan = load_jobs(
        tmp_path,
        """
[[jobs]]
type = "toy"
src = "assets/*_high.txt"
out = "{name}/{stem}.out.txt"
""",
        output=tmp_path / "o",
    )
    assert [j.name for j in plan.jobs] == ["toy-a_high"]
    assert plan.jobs[0].outputs["out"].endswith("toy-a_high/a_high.out.txt")


def test_load_jobfile_int_accepted_for_float(tmp_path, toy_type, toy_assets):
    plan = load_jobs(tmp_path, '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nscale = 2\n')
    assert plan.jobs[0].args["scale"] == 2.0 and isinstance(plan.jobs[0].args["scale"], float)


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ('[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nrepaet = 2\n', ["job 1: unknown key 'repaet'"]),
        (
            '[[jobs]]\ntype = "toy"\nname = "t"\nsrc = "assets/a.txt"\nrepeat = "two"\n',
            ["job 1 ('t'): key 'repeat': expected an integer, got 'two' (str)"],
        ),
        (
            '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nrepeat = true\n',
            ["key 'repeat': expected an integer, got True (bool)"],
        ),
        (
            '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nmode = "lower"\n',
            ["key 'mode': expected one of 'copy', 'upper'"],
        ),
        ('[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\ntags = [1]\n', ["key 'tags': expected a list of strings"]),
        (
            '[[jobs]]\ntype = "toy"\nsrc = "assets/*.png"\n',
            ["job 1: key 'src': the glob 'assets/*.png' matches no file"],
        ),
        ('[[jobs]]\ntype = "toy"\nsrc = "assets/nope.txt"\n', ["job 1: key 'src': file not found"]),
        ('[[jobs]]\ntype = "toy"\n', ["job 1: missing key 'src'"]),
        ('[[jobs]]\ntype = "tyop"\nsrc = "assets/a.txt"\n', ["job 1: key 'type': unknown job type 'tyop'"]),
        ('[defaults]\nrepaet = 1\n[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\n', ["defaults: unknown key 'repaet'"]),
        (
            '[defaults]\nrepeat = 1.5\n[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\n',
            ["defaults key 'repeat': expected an integer"],
        ),
        (
            '[defaults.toy]\nmood = "x"\n[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\n',
            ["defaults.toy: unknown key 'mood'"],
        ),
        (
            '[[jobs]]\ntype = "toy"\nname = "same"\nsrc = "assets/*.txt"\n',
            ["job 'same': key 'name': two jobs have this name"],
        ),
        ('jobz = []\n[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\n', ["top level: unknown key 'jobz'"]),
        (
            '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nout = "{nmae}.txt"\n',
            ["job 1: key 'out': bad template '{nmae}.txt'"],
        ),
        ("[[jobs]\n", ["not valid TOML"]),
    ],
)
def test_load_jobfile_bad_file_names_job_and_key(tmp_path, toy_type, toy_assets, body, expected):
    with pytest.raises(JobFileError) as info:
        load_jobs(tmp_path, body)
    assert len(info.value.problems) == len(expected), info.value.problems
    for problem, fragment in zip(info.value.problems, expected):
        assert fragment in problem
        assert "\n" not in problem
    assert isinstance(info.value, InputError)  # the CLI exits 2


def test_load_jobfile_collects_every_problem(tmp_path, toy_type, toy_assets):
    with pytest.raises(JobFileError) as info:
        load_jobs(
            tmp_path,
            """
[[jobs]]
type = "toy"
name = "one"
src = "assets/a.txt"
repeat = "x"
[[jobs]]
type = "toy"
name = "two"
src = "missing/*.txt"
[[jobs]]
type = "toy"
name = "three"
src = "assets/b.txt"
colour = "red"
""",
        )
    problems = info.value.problems
    assert len(problems) == 3
    assert "('one'): key 'repeat'" in problems[0]
    assert "('two'): key 'src'" in problems[1]
    assert "('three'): unknown key 'colour'" in problems[2]
    assert "3 problem(s), nothing was run" in str(info.value)


def test_load_jobfile_same_output_twice(tmp_path, toy_type, toy_assets):
    with pytest.raises(JobFileError, match="also job 'x''s"):
        load_jobs(
            tmp_path,
            """
[[jobs]]
type = "toy"
name = "x"
src = "assets/a.txt"
out = "o.txt"
[[jobs]]
type = "toy"
name = "y"
src = "assets/b.txt"
out = "o.txt"
""",
        )


def test_load_jobfile_output_over_an_input_is_a_problem_before_running(tmp_path, toy_type, toy_assets):
    with pytest.raises(JobFileError) as info:
        load_jobs(
            tmp_path,
            """
[[jobs]]
type = "toy"
name = "x"
src = "assets/a.txt"
out = "assets/a.txt"
[[jobs]]
type = "toy"
name = "y"
src = "assets/c.txt"
out = "assets/b.txt"
[[jobs]]
type = "toy"
name = "z"
src = "assets/b.txt"
out = "z.txt"
""",
            output=tmp_path,
        )
    # y writing z's input is a dependency now (tests/batch/test_batch_depends.py), not a problem
    (problem,) = info.value.problems
    assert "job 'x': key 'out'" in problem and "is its own input" in problem
    assert (toy_assets / "a.txt").read_text() == "asset a\n"  # nothing ran


def test_plan_jobs_displace_options_from_its_signature(tmp_path, real_assets):
    spec = {
        "defaults": {"scale": 0.02, "level": 1},
        "jobs": [
            {
                "type": "displace",
                "low": str(real_assets["spot"]),
                "height": str(real_assets["brick"]),
                "scheme": "midpoint",
            }
        ],
    }
    plan = plan_jobs(spec, base=tmp_path, output=tmp_path / "out")
    (job,) = plan.jobs
    assert job.name == "displace-spot"
    assert set(job.inputs) == {"low", "height"}  # path-annotated parameters are hashed inputs
    assert job.args["scale"] == 0.02 and job.args["scheme"] == "midpoint"
    with pytest.raises(JobFileError, match="key 'level': expected an integer, got 'one'"):
        plan_jobs({"jobs": [{**spec["jobs"][0], "level": "one"}]}, base=tmp_path, output=tmp_path / "out")
    with pytest.raises(JobFileError, match="unknown key 'progress'"):
        plan_jobs({"jobs": [{**spec["jobs"][0], "progress": 1}]}, base=tmp_path, output=tmp_path / "out")


@pytest.mark.parametrize(
    ("job", "fragment"),
    [
        ({"type": "bake", "maps": ["nromal"]}, "job 1: unknown map(s) ['nromal']"),
        ({"type": "bake", "size": 100000}, "job 1: size must be between 8 and"),
        ({"type": "displace", "scheme": "cubic"}, "job 1: unknown scheme 'cubic'"),
        ({"type": "displace", "level": 1, "max_edge": "1%"}, "job 1: give either level (uniform) or max_edge"),
    ],
)
def test_plan_jobs_stage_settings_checked_before_running(tmp_path, real_assets, job, fragment):
    """Values the types allow but the stage's settings class refuses fail at plan time."""
    spot = str(real_assets["spot"])
    paths = {"bake": {"high": spot, "low": spot}, "displace": {"low": spot, "height": str(real_assets["brick"])}}
    with pytest.raises(JobFileError) as info:
        plan_jobs({"jobs": [{**paths[job["type"]], **job}]}, base=tmp_path, output=tmp_path / "out")
    assert info.value.problems[0].startswith(fragment)


def test_typed_defaults_are_checked_without_a_job_of_that_type(tmp_path, toy_type, toy_rows_type, toy_assets):
    with pytest.raises(JobFileError) as info:
        load_jobs(
            tmp_path, '[defaults.toy]\nmood = "x"\nrepeat = "two"\n[[jobs]]\ntype = "toy-rows"\nsrc = "assets/a.txt"\n'
        )
    assert len(info.value.problems) == 2, info.value.problems
    assert "defaults.toy: unknown key 'mood' (toy takes" in info.value.problems[0]
    assert "defaults.toy key 'repeat': expected an integer, got 'two' (str)" in info.value.problems[1]


def test_list_types_are_named_in_the_plural():
    from reliefkit.batch._registry import describe_type

    assert describe_type(int | tuple[int, ...]) == "an integer or a list of integers"
    assert describe_type(tuple[str, ...]) == "a list of strings"
    assert describe_type(list[float]) == "a list of numbers"


@pytest.mark.parametrize(
    ("outdir", "fragment"),
    [
        (".", "is or holds the batch output folder"),
        ("..", "is outside the batch output folder"),
        ("{output}/a", "overlaps job 'a''s output"),
        ("a/out.txt/inner", "overlaps job 'a''s output"),
    ],
)
def test_folder_output_overlapping_the_batch_or_another_job_is_a_problem(
    tmp_path, toy_type, toy_rows_type, toy_assets, outdir, fragment
):
    with pytest.raises(JobFileError) as info:
        load_jobs(
            tmp_path,
            'output = "out"\n'
            '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "assets/a.txt"\n'
            f'[[jobs]]\ntype = "toy-rows"\nname = "r"\nsrc = "assets/b.txt"\noutdir = "{outdir}"\n',
        )
    # ('..' also holds job r's own input, a problem of its own)
    named = [p for p in info.value.problems if "'r'" in p.split(":")[0] and "key 'outdir'" in p]
    assert len(named) == 1 and fragment in named[0], info.value.problems


def test_nested_folder_outputs_of_two_jobs_are_named_once(tmp_path, toy_rows_type, toy_assets):
    with pytest.raises(JobFileError) as info:
        load_jobs(
            tmp_path,
            '[[jobs]]\ntype = "toy-rows"\nname = "r"\nsrc = "assets/a.txt"\n'
            '[[jobs]]\ntype = "toy-rows"\nname = "s"\nsrc = "assets/b.txt"\noutdir = "r/s"\n',
        )
    assert len(info.value.problems) == 1, info.value.problems
    assert "overlaps job 's''s output" in info.value.problems[0]


def test_output_folder_that_is_an_existing_file_is_a_problem(tmp_path, toy_type, toy_assets):
    taken = tmp_path / "taken.png"
    taken.write_bytes(b"not a folder")
    with pytest.raises(InputError, match="the output folder .*taken.png is an existing file"):
        load_jobs(tmp_path, '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\n', output=taken)
    with pytest.raises(JobFileError, match="the output folder .*taken.png is an existing file"):
        load_jobs(tmp_path, 'output = "taken.png"\n[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\n')
    assert taken.read_bytes() == b"not a folder"


def test_load_jobfile_amplitudes_as_a_share_of_the_diagonal(tmp_path, spot_path):
    # lengths and amplitudes take N% everywhere: a displace scale and a compare amplitude in a job file
    plan = load_jobs(
        tmp_path,
        f'[[jobs]]\ntype = "displace"\nname = "d"\nlow = "{spot_path}"\nsolid = "marble"\nscale = "0.5%"\nlevel = 1\n',
    )
    assert plan.jobs[0].args["scale"] == "0.5%"
