"""A job file never touches what is outside its output folder or what the batch did not write.

Each case is one a careful user or an attacker tried: outputs aimed outside ``-o``,
job files over a user's files and folders, format-string tricks in templates,
globs through link loops, a second batch on the same folder, and the recoveries
(a Ctrl-C in a ``--force`` run, a damaged or deleted manifest).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from _batch_outputs import load_jobs  # tests/batch is on sys.path (conftest.py)

from reliefkit.batch import JobFileError, Manifest, check_plan, run_batch
from reliefkit.batch._lock import FolderBusy, batch_lock
from reliefkit.batch._paths import GlobError, glob_files
from reliefkit.errors import InputError

TOY = '[[jobs]]\ntype = "toy"\nname = "{name}"\nsrc = "assets/{src}.txt"\n'


def _tree(folder) -> dict[str, bytes]:
    """Every file under ``folder`` and its bytes (relative paths)."""
    return {
        os.path.relpath(os.path.join(r, n), folder): Path(r, n).read_bytes()
        for r, _, names in os.walk(folder)
        for n in names
    }


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ('out = "../../x.obj"', "out"),
        ('out = "{abs}/x.obj"', "out"),
        ('name = "../../../x"', "name"),
        ('name = "a/b"', "name"),
        ('name = ".."', "name"),
        ('out = "{output}/../escape.txt"', "out"),
    ],
)
def test_outputs_outside_the_output_folder_are_refused_at_plan_time(tmp_path, toy_type, toy_assets, extra, key):
    before = _tree(tmp_path)
    text = '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\n' + extra.replace("{abs}", str(tmp_path / "elsewhere")) + "\n"
    with pytest.raises(JobFileError) as info:
        load_jobs(tmp_path, text)  # what --dry-run runs
    (problem,) = info.value.problems
    assert f"key {key!r}" in problem and problem.startswith("job 1")
    assert _tree(tmp_path) == {**before, "jobs.toml": (tmp_path / "jobs.toml").read_bytes()}


def test_a_folder_output_outside_is_refused_too(tmp_path, toy_rows_type, toy_assets):
    with pytest.raises(JobFileError, match=r"key 'outdir': .* is outside the batch output folder"):
        load_jobs(tmp_path, f'[[jobs]]\ntype = "toy-rows"\nsrc = "assets/a.txt"\noutdir = "{tmp_path / "x"}"\n')


def test_an_output_through_a_link_leading_outside_is_refused(tmp_path, toy_type, toy_assets):
    outside = tmp_path / "outside"
    outside.mkdir()
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "link").symlink_to(outside)
    with pytest.raises(JobFileError, match=r"key 'out': .*outside.* is outside the batch output folder"):
        load_jobs(tmp_path, 'output = "out"\n[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nout = "link/x.txt"\n')


def test_inputs_may_live_anywhere(tmp_path, toy_type, toy_assets):
    plan = load_jobs(
        tmp_path / "assets", f'[[jobs]]\ntype = "toy"\nsrc = "{toy_assets / "a.txt"}"\n', output=tmp_path / "o"
    )
    assert run_batch(plan, processes=1).results[0].status == "done"


@pytest.mark.parametrize(
    "template",
    [
        "{stem.__class__.__mro__}",
        "{stem:>400000000}",
        "{stem:>5000}",
        "{stem!r}",
        "{stem[0]}",
        "{0}",
        "{}",
        "{nosuch}",
        "x}",
        "{stem",
    ],
)
def test_name_templates_allow_only_the_documented_fields(tmp_path, toy_type, toy_assets, template):
    with pytest.raises(JobFileError) as info:
        load_jobs(tmp_path, f'[[jobs]]\ntype = "toy"\nname = "{template}"\nsrc = "assets/*.txt"\n')
    (problem,) = info.value.problems
    assert "key 'name': bad template" in problem and len(problem) < 400


def test_path_templates_allow_only_their_fields(tmp_path, toy_type, toy_assets):
    with pytest.raises(JobFileError, match=r"key 'out': bad template '\{name\.__len__\}/x.txt'"):
        load_jobs(tmp_path, '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nout = "{name.__len__}/x.txt"\n')
    plan = load_jobs(
        tmp_path,
        '[[jobs]]\ntype = "toy"\nname = "{stem}-{type}"\nsrc = "assets/*.txt"\nout = "{name}/{stem}{{1}}.txt"\n',
    )
    assert [j.name for j in plan.jobs] == ["a-toy", "b-toy", "c-toy"]
    assert plan.jobs[0].outputs["out"].endswith("a-toy/a{1}.txt")


def test_a_name_too_long_for_a_file_system_is_refused_before_running(tmp_path, toy_type, toy_assets):
    with pytest.raises(JobFileError, match="300 bytes long; file names hold at most 255"):
        load_jobs(tmp_path, f'[[jobs]]\ntype = "toy"\nname = "{"n" * 300}"\nsrc = "assets/a.txt"\n')


def test_a_glob_through_a_link_loop_ends(tmp_path, toy_type, toy_assets):
    (toy_assets / "loop").symlink_to(toy_assets)  # assets/loop/loop/loop/... for ever
    (toy_assets / "sub").mkdir()
    (toy_assets / "sub" / "d.txt").write_text("asset d\n")
    plan = load_jobs(tmp_path, '[[jobs]]\ntype = "toy"\nname = "{stem}"\nsrc = "assets/**/*.txt"\n')
    assert [j.name for j in plan.jobs] == ["a", "b", "c", "d"]  # links to folders are not followed


def test_a_glob_stops_at_its_limits(tmp_path):
    for i in range(30):
        (tmp_path / f"d{i}").mkdir()
        (tmp_path / f"d{i}" / "x.obj").write_text("")
    assert len(glob_files("**/*.obj", tmp_path)) == 30
    with pytest.raises(GlobError, match=r"looked at more than 40 files and folders"):
        glob_files("**/*.obj", tmp_path, max_entries=40)
    with pytest.raises(GlobError, match=r"matches more than 10 files \(one job each\)"):
        glob_files("**/*.obj", tmp_path, max_matches=10)


def test_glob_files_agrees_with_glob_on_a_tree(tmp_path):
    import glob

    for rel in ("a.obj", "b.ply", "x/c.obj", "x/y/d.obj", ".hidden/e.obj", "x/.f.obj", "[x].obj"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("")
    for pattern in ("*.obj", "**/*.obj", "x/**", "x/*/*.obj", "**", "?.obj", "[ab].*", "x/**/d.obj", ".hidden/*"):
        expected = sorted(p for p in glob.glob(str(tmp_path / pattern), recursive=True) if os.path.isfile(p))
        assert glob_files(pattern, tmp_path) == expected, pattern


def test_an_output_over_a_users_file_is_refused_and_the_file_kept(tmp_path, toy_type, toy_assets):
    precious = tmp_path / "out" / "precious.obj"
    precious.parent.mkdir()
    precious.write_text("mine\n")
    plan = load_jobs(tmp_path, 'output = "out"\n[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nout = "precious.obj"\n')
    for refuse in (check_plan, lambda p: run_batch(p, processes=1)):  # the dry run and the run
        with pytest.raises(InputError, match=r"precious\.obj exists and this batch did not write it"):
            refuse(plan)
    assert _tree(tmp_path / "out") == {"precious.obj": b"mine\n"}


def test_a_folder_output_into_a_users_folder_is_refused_and_nothing_touched(tmp_path, toy_rows_type, toy_assets):
    folder = tmp_path / "out" / "mine"
    folder.mkdir(parents=True)
    for name, text in (("normal.png", b"users map"), ("keep.txt", b"keep"), (".notes.tmp.txt", b"notes")):
        (folder / name).write_bytes(text)
    plan = load_jobs(tmp_path, 'output = "out"\n[[jobs]]\ntype = "toy-rows"\nsrc = "assets/a.txt"\noutdir = "mine"\n')
    with pytest.raises(
        InputError,
        match=r"the folder .*mine holds files this batch did not write "
        r"\(\.notes\.tmp\.txt, keep\.txt, normal\.png\)",
    ):
        run_batch(plan, processes=1)
    assert _tree(tmp_path / "out") == {
        "mine/normal.png": b"users map",
        "mine/keep.txt": b"keep",
        "mine/.notes.tmp.txt": b"notes",
    }


@pytest.mark.parametrize("name", ["manifest.json", "batch.json"])
def test_an_output_folder_holding_another_tools_batch_files_is_refused(tmp_path, toy_type, toy_assets, name):
    theirs = tmp_path / "out" / name
    theirs.parent.mkdir()
    theirs.write_text('{"their": "data"}\n')
    plan = load_jobs(tmp_path, 'output = "out"\n' + TOY.format(name="a", src="a"))
    with pytest.raises(InputError, match=f"the output folder holds a {name} that relief batch did not write"):
        run_batch(plan, processes=1)
    assert _tree(tmp_path / "out") == {name: b'{"their": "data"}\n'}


def test_a_job_may_not_write_the_batchs_own_files(tmp_path, toy_type, toy_assets):
    with pytest.raises(JobFileError, match="manifest.json in the batch output folder is the batch's own file"):
        load_jobs(tmp_path, '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\nout = "manifest.json"\n')


def test_interrupted_force_run_then_rerun_force_and_dry_run_recover(tmp_path, toy_type, toy_assets):
    plan = load_jobs(tmp_path, 'output = "out"\n' + "".join(TOY.format(name=n, src=n) for n in "abc"))
    assert [r.status for r in run_batch(plan, processes=1).results] == ["done"] * 3

    def stop(result):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch(plan, processes=1, force=True, on_result=stop)
    # the jobs the interrupt cut off left the manifest; their old outputs are still the batch's own
    assert len(Manifest(plan.output).entries) == 1
    check_plan(plan)  # the dry run
    assert sorted(r.status for r in run_batch(plan, processes=1).results) == ["done", "done", "skipped"]
    assert sorted(r.status for r in run_batch(plan, processes=1, force=True).results) == ["done"] * 3


@pytest.mark.parametrize("damage", ["delete", "garble"])
def test_a_damaged_or_deleted_manifest_reruns_every_job_over_its_own_outputs(tmp_path, toy_type, toy_assets, damage):
    plan = load_jobs(tmp_path, 'output = "out"\n' + "".join(TOY.format(name=n, src=n) for n in "ab"))
    run_batch(plan, processes=1)
    manifest = plan.output / "manifest.json"
    if damage == "delete":
        manifest.unlink()
    else:
        manifest.write_text('{"version": 1, "jobs": {"a": ')
    check_plan(plan)
    batch = run_batch(plan, processes=1)
    assert [r.status for r in batch.results] == ["done", "done"]
    assert json.loads(manifest.read_text())["jobs"].keys() == {"a", "b"}


def test_a_second_batch_on_one_folder_is_refused_naming_the_first(tmp_path, toy_type, toy_assets):
    plan = load_jobs(tmp_path, 'output = "out"\n' + TOY.format(name="a", src="a"))
    with batch_lock(plan.output):
        with pytest.raises(FolderBusy, match=rf"is in use by another relief batch \(pid {os.getpid()} on "):
            run_batch(plan, processes=1)
    assert run_batch(plan, processes=1).results[0].status == "done"  # free again once the first ended
    assert not (plan.output / ".relief-batch.lock").exists()


def test_a_preview_over_another_jobs_output_is_caught_at_plan_time(tmp_path, toy_type, toy_assets, spot_path):
    text = (
        'output = "out"\n'
        f'[[jobs]]\ntype = "displace"\nname = "d"\nlow = "{spot_path}"\nsolid = "marble"\nlevel = 1\n'
        'out = "shared/m.obj"\npreview = 100\n'
        '[[jobs]]\ntype = "toy"\nname = "t"\nsrc = "assets/a.txt"\nout = "shared/m.preview.obj"\n'
    )
    with pytest.raises(JobFileError, match=r"job 't': its output .*m\.preview\.obj is also job 'd''s"):
        load_jobs(tmp_path, text)


def test_a_render_jobs_sidecar_is_recorded_in_the_manifest(tmp_path, spot_path):
    plan = load_jobs(
        tmp_path,
        f'output = "out"\n[[jobs]]\ntype = "render"\nname = "r"\nmesh = "{spot_path}"\n'
        "width = 32\nheight = 32\nup = [0.0, 1.0, 0.0]\n",
    )
    (result,) = run_batch(plan, processes=1).results
    assert result.status == "done", result.error
    recorded = {os.path.basename(p) for p in Manifest(plan.output).outputs_of("r")}
    assert recorded == {"render.png", "render.json"}


def test_a_job_file_nested_too_deeply_is_one_problem(tmp_path):
    (tmp_path / "deep.toml").write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    (tmp_path / "deep2.toml").write_text("x = " + "[" * 40 + "1" + "]" * 40 + "\n")
    from reliefkit.batch import load_jobfile

    for name in ("deep.toml", "deep2.toml"):
        with pytest.raises(JobFileError, match="is nested too deeply"):
            load_jobfile(tmp_path / name)
