"""run_batch on the local process pool with the toy job type: skip, rerun, fail, crash, interrupt."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys

import pytest
from _batch_outputs import load_jobs, temporaries  # tests/batch is on sys.path (conftest.py)

from reliefkit.batch import Manifest, plan_jobs, run_batch
from reliefkit.batch._manifest import collect_outputs
from reliefkit.errors import InputError

JOBS = """
[defaults.toy]
repeat = 2
[[jobs]]
type = "toy"
name = "{stem}"
src = "assets/*.txt"
"""


@pytest.fixture
def plan(tmp_path, toy_type, toy_assets):
    return load_jobs(tmp_path, JOBS)


def _statuses(batch):
    return {r.name: r.status for r in batch.results}


def test_run_batch_runs_every_job_and_records_it(plan):
    seen = []
    batch = run_batch(plan, processes=2, on_result=seen.append)
    assert _statuses(batch) == {"a": "done", "b": "done", "c": "done"}
    assert sorted(r.name for r in seen) == ["a", "b", "c"]
    assert (plan.output / "b" / "out.txt").read_text() == "asset b\nasset b\nscale=1.0 tags=\n"
    manifest = Manifest(plan.output)
    assert sorted(manifest.entries) == ["a", "b", "c"]
    record = manifest.entries["a"]["outputs"][0]
    assert record["path"] == os.path.join("a", "out.txt")
    assert record["size"] == (plan.output / "a" / "out.txt").stat().st_size
    report = json.loads((plan.output / "batch.json").read_text())
    assert report["counts"] == {"done": 3, "skipped": 0, "failed": 0, "interrupted": 0, "not run": 0, "pending": 0}
    assert [j["status"] for j in report["jobs"]] == ["done"] * 3
    assert report["jobs"][0]["outputs"] == [str(plan.output / "a" / "out.txt")]


def test_run_batch_rerun_skips_current_jobs(plan):
    run_batch(plan, processes=2)
    before = {n: (plan.output / n / "out.txt").stat().st_mtime_ns for n in "abc"}
    batch = run_batch(plan, processes=2)
    assert _statuses(batch) == {"a": "skipped", "b": "skipped", "c": "skipped"}
    assert before == {n: (plan.output / n / "out.txt").stat().st_mtime_ns for n in "abc"}
    assert _statuses(run_batch(plan, processes=2, force=True)) == {"a": "done", "b": "done", "c": "done"}


@pytest.mark.parametrize("damage", ["truncate", "same_size_edit", "delete"])
def test_run_batch_damaged_output_reruns_only_that_job(plan, damage):
    run_batch(plan, processes=2)
    target = plan.output / "b" / "out.txt"
    good = target.read_bytes()
    if damage == "truncate":
        target.write_bytes(good[:5])
    elif damage == "same_size_edit":  # the size check passes, the hash does not
        target.write_bytes(good.replace(b"asset", b"ASSET"))
    else:
        target.unlink()
    batch = run_batch(plan, processes=2)
    assert _statuses(batch) == {"a": "skipped", "b": "done", "c": "skipped"}
    assert target.read_bytes() == good


def test_run_batch_changed_input_or_option_reruns(plan, tmp_path, toy_assets):
    run_batch(plan, processes=2)
    (toy_assets / "c.txt").write_text("asset c, edited\n")
    assert _statuses(run_batch(plan, processes=2)) == {"a": "skipped", "b": "skipped", "c": "done"}
    replanned = load_jobs(tmp_path, JOBS.replace("repeat = 2", "repeat = 3"))
    assert _statuses(run_batch(replanned, processes=2)) == {"a": "done", "b": "done", "c": "done"}


def test_run_batch_failure_does_not_stop_the_others(tmp_path, toy_type, toy_assets):
    plan = load_jobs(tmp_path, JOBS + '[[jobs]]\ntype = "toy"\nname = "bad"\nsrc = "assets/a.txt"\nfail = true\n')
    batch = run_batch(plan, processes=2)
    assert _statuses(batch) == {"a": "done", "b": "done", "c": "done", "bad": "failed"}
    (failed,) = batch.failed
    assert failed.error == f"InputError: toy job asked to fail on {toy_assets / 'a.txt'}"
    assert failed.attempts == 1  # bad input is final: never retried
    assert "bad" not in Manifest(plan.output).entries
    report = json.loads((plan.output / "batch.json").read_text())
    assert report["jobs"][3]["error"] == failed.error
    # the re-run tries only the failed job again
    assert _statuses(run_batch(plan, processes=2))["bad"] == "failed"
    assert {r.status for r in run_batch(plan, processes=2).results if r.name != "bad"} == {"skipped"}


def test_run_batch_dead_worker_process_is_retried(tmp_path, toy_type, toy_assets):
    marker = tmp_path / "crashed.marker"
    plan = load_jobs(
        tmp_path, JOBS + f'[[jobs]]\ntype = "toy"\nname = "crashy"\nsrc = "assets/a.txt"\ncrash_once = "{marker}"\n'
    )
    batch = run_batch(plan, processes=2, retries=2)
    assert marker.exists()  # its worker process really died once
    assert _statuses(batch) == {"a": "done", "b": "done", "c": "done", "crashy": "done"}
    assert {r.name: r.attempts for r in batch.results}["crashy"] == 2
    assert (plan.output / "crashy" / "out.txt").is_file()


def test_run_batch_retries_are_bounded(tmp_path, toy_type, toy_assets):
    marker = tmp_path / "crashed.marker"
    plan = load_jobs(
        tmp_path, f'[[jobs]]\ntype = "toy"\nname = "crashy"\nsrc = "assets/a.txt"\ncrash_once = "{marker}"\n'
    )
    batch = run_batch(plan, processes=1, retries=0)
    (failed,) = batch.failed
    assert failed.error == "its worker process died (killed, or out of memory) (1 attempts)"


def test_run_batch_removes_leftovers_of_killed_writes(plan):
    # what atomic_path leaves after its process was SIGKILLed (a dead pid), and a user's look-alike
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    leftover = plan.output / "a" / f".out.{dead.pid}-0a1b2c3d.tmp.txt"
    leftover.parent.mkdir(parents=True)
    leftover.write_text("half")
    run_batch(plan, processes=2)
    assert not leftover.exists()
    assert sorted(os.listdir(plan.output / "a")) == ["out.txt"]


def test_run_batch_interrupt_keeps_finished_jobs(plan):
    def stop_after_first(result):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch(plan, processes=1, on_result=stop_after_first)
    manifest = Manifest(plan.output)  # still valid JSON
    assert len(manifest.entries) == 1
    report = json.loads((plan.output / "batch.json").read_text())
    # the one worker may have taken the next job already (interrupted) or not (not run); none failed
    counts = report["counts"]
    assert counts["done"] == 1 and counts["interrupted"] + counts["not run"] == 2 and counts["failed"] == 0
    assert temporaries(plan.output) == []
    batch = run_batch(plan, processes=2)
    assert sorted(r.status for r in batch.results) == ["done", "done", "skipped"]


def test_run_batch_interrupt_right_after_recording_a_job_reports_it_done(plan, monkeypatch):
    # the window a SIGTERM hit in CI: the job is hashed into the manifest, its result not yet reported
    record = Manifest.record

    def record_then_interrupt(self, *args, **kwargs):
        record(self, *args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(Manifest, "record", record_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_batch(plan, processes=1)
    recorded = set(Manifest(plan.output).entries)
    statuses = {j["name"]: j["status"] for j in json.loads((plan.output / "batch.json").read_text())["jobs"]}
    assert len(recorded) == 1
    assert {n for n, s in statuses.items() if s == "done"} == recorded
    # the other two: started by the one worker (interrupted) or not yet (not run); never failed
    assert sorted(statuses.values())[0] == "done" and set(sorted(statuses.values())[1:]) <= {"interrupted", "not run"}
    monkeypatch.undo()
    batch = run_batch(plan, processes=2)
    assert {r.name for r in batch.results if r.status == "skipped"} == recorded


def test_run_batch_stage_warnings_go_to_the_report(tmp_path, toy_type, toy_assets):
    plan = load_jobs(tmp_path, '[[jobs]]\ntype = "toy"\nname = "w"\nsrc = "assets/a.txt"\nwarn = "UVs overlap"\n')
    (result,) = run_batch(plan, processes=1).results
    assert result.status == "done" and result.warnings == ("UserWarning: UVs overlap",)
    assert json.loads((plan.output / "batch.json").read_text())["jobs"][0]["warnings"] == ["UserWarning: UVs overlap"]


def test_run_batch_render_and_compare_jobs_plan_and_render_runs(tmp_path, real_assets):
    """The other two stages map onto job types as well; a small real render runs."""
    spot, brick = str(real_assets["spot"]), str(real_assets["brick"])
    spec = {
        "jobs": [
            {"type": "render", "mesh": spot, "height_map": brick, "width": 48, "height": 48},
            {"type": "compare", "low": spot, "height": brick, "scale": 0.02, "width": 32, "height_px": 32},
        ]
    }
    plan = plan_jobs(spec, base=tmp_path, output=tmp_path / "out")
    render, compare = plan.jobs
    assert set(render.inputs) == {"scene_or_mesh", "height_map"}
    # the sidecar render_files writes beside the image is an output too
    assert render.outputs == {
        "out": str(tmp_path / "out" / "render-spot" / "render.png"),
        "out.json": str(tmp_path / "out" / "render-spot" / "render.json"),
    }
    assert set(compare.inputs) == {"low", "height"} and compare.args["height_px"] == 32
    batch = run_batch(dataclasses.replace(plan, jobs=(render,)), processes=1)
    (result,) = batch.results
    assert result.status == "done", result.error
    from reliefkit.textures import load_texture

    assert load_texture(render.outputs["out"]).data.shape[:2] == (48, 48)


def test_run_batch_unreadable_manifest_reruns_everything(plan):
    run_batch(plan, processes=2)
    (plan.output / "manifest.json").write_text("{ not json")  # a hand edit gone wrong
    batch = run_batch(plan, processes=2)
    assert _statuses(batch) == {"a": "done", "b": "done", "c": "done"}
    assert batch.notes == ("manifest.json was unreadable; every job was rerun",)
    assert sorted(Manifest(plan.output).entries) == ["a", "b", "c"]


def test_run_batch_refuses_to_overwrite_a_user_file_another_job_reads(tmp_path, toy_type, toy_assets):
    # job 'b' writes out/user.txt, the user's file that job 'a' reads: the plan would run b first and replace it
    user = tmp_path / "out" / "user.txt"
    user.parent.mkdir()
    user.write_text("the user's own text\n")
    plan = load_jobs(
        tmp_path,
        'output = "out"\n'
        '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "{output}/user.txt"\n'
        '[[jobs]]\ntype = "toy"\nname = "b"\nsrc = "assets/b.txt"\nout = "user.txt"\n',
    )
    assert plan.jobs[0].after == ("b",)
    with pytest.raises(
        InputError,
        match=r"job 'b': key 'out': .*user\.txt exists and this batch did not write it, "
        r"and job 'a' reads it",
    ):
        run_batch(plan, processes=1)
    assert user.read_text() == "the user's own text\n"
    assert sorted(os.listdir(plan.output)) == ["user.txt"]  # not even a lock or manifest was written


def test_run_batch_reads_a_file_it_wrote_itself_on_rerun(tmp_path, toy_type, toy_assets):
    # the same chain where the batch wrote the file (it is in the manifest as b's): no refusal
    plan = load_jobs(
        tmp_path,
        'output = "out"\n'
        '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "{output}/b/out.txt"\n'
        '[[jobs]]\ntype = "toy"\nname = "b"\nsrc = "assets/b.txt"\n',
    )
    assert _statuses(run_batch(plan, processes=1)) == {"a": "done", "b": "done"}
    assert _statuses(run_batch(plan, processes=1)) == {"a": "skipped", "b": "skipped"}


def test_collect_outputs_never_claims_the_batch_files_or_other_jobs_outputs(
    tmp_path, toy_type, toy_rows_type, toy_assets
):
    plan = load_jobs(
        tmp_path,
        'output = "out"\n'
        '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "assets/a.txt"\n'
        '[[jobs]]\ntype = "toy-rows"\nname = "r"\nsrc = "assets/b.txt"\n',
    )
    run_batch(plan, processes=1)
    manifest = Manifest(plan.output)
    # a folder output at the batch folder (which plan_jobs refuses) still must not claim what is there
    rows = dataclasses.replace(plan.jobs[1], outputs={"outdir": str(plan.output)})
    files = collect_outputs(
        rows, {"outputs": [str(plan.output / "a" / "out.txt")]}, exclude=manifest.not_outputs_of("r")
    )
    assert files == [str(plan.output / "r" / "rows.txt")]


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        ({"processes": 2, "workers": 2}, "give either processes (a local pool, -j) or a Dask cluster"),
        ({"processes": 2, "scheduler": "tcp://127.0.0.1:8786"}, "give either processes"),
        ({"scheduler": "nonsense"}, "scheduler address 'nonsense' is not of the form tcp://HOST:PORT"),
        ({"scheduler": "tcp://127.0.0.1"}, "is not of the form tcp://HOST:PORT"),
        ({"scheduler": "tcp://127.0.0.1:99999"}, "is not of the form tcp://HOST:PORT"),
    ],
)
def test_run_batch_refuses_bad_executor_options_before_anything(plan, options, fragment):
    with pytest.raises(InputError, match=re.escape(fragment)):
        run_batch(plan, **options)
    assert not plan.output.exists()


def test_check_scheduler_address_takes_host_and_port_forms():
    from reliefkit.batch._run import check_scheduler_address

    for address in ("tcp://127.0.0.1:8786", "tcp://scheduler.local:1", "tcp://[::1]:8786"):
        check_scheduler_address(address)


def test_run_batch_render_scene_reruns_when_a_file_it_names_changes(tmp_path, real_assets):
    """A scene's meshes and textures are hashed into a render job's key like its own inputs."""
    import shutil

    from reliefkit.batch import JobFileError

    scene_dir = tmp_path / "scene"
    scene_dir.mkdir()
    shutil.copy(real_assets["spot"], scene_dir / "spot.obj")
    shutil.copy(real_assets["brick"], scene_dir / "bumps.png")
    (scene_dir / "scene.toml").write_text(
        "[camera.frame]\nwidth = 32\nheight = 32\n\n[[lights]]\nazimuth = 30\nelevation = 45\n\n"
        '[[objects]]\nmesh = "spot.obj"\n[objects.material]\nshading = "bump"\nheight_map = "bumps.png"\n'
        "bump_scale = 0.01\n"
    )
    spec = {"jobs": [{"type": "render", "name": "r", "scene": "scene/scene.toml"}]}
    plan = plan_jobs(spec, base=tmp_path, output=tmp_path / "out")
    (job,) = plan.jobs
    assert job.inputs == {
        "scene_or_mesh": str(scene_dir / "scene.toml"),
        "scene_or_mesh: objects[0].mesh": str(scene_dir / "spot.obj"),
        "scene_or_mesh: objects[0].material.height_map": str(scene_dir / "bumps.png"),
    }
    assert _statuses(run_batch(plan, processes=1)) == {"r": "done"}
    assert _statuses(run_batch(plan, processes=1)) == {"r": "skipped"}
    shutil.copy(real_assets["gravel"], scene_dir / "bumps.png")  # the scene file itself is unchanged
    assert _statuses(run_batch(plan, processes=1)) == {"r": "done"}

    (scene_dir / "bumps.png").unlink()
    with pytest.raises(JobFileError, match=r"objects\[0\]\.material\.height_map.*file not found.*bumps\.png"):
        plan_jobs(spec, base=tmp_path, output=tmp_path / "out")
