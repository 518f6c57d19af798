"""Jobs feeding jobs: dependencies from inputs and ``after``, cycles, order, skips and reruns downstream.

The chain ``first -> second -> third`` of toy jobs (tests/batch/_batch_toy_jobs.py:
each writes its ``src``'s text, transformed, to ``out/<name>/out.txt``) is listed
in the job file in the reverse order, so a batch that ran it in plan order would
find ``second``'s input missing.
"""

from __future__ import annotations

import dataclasses
import json

import pytest
from _batch_outputs import TILED_CHAIN, load_jobs, tiled_chain_rows  # tests/batch is on sys.path (conftest.py)

from reliefkit.batch import JobFileError, Manifest, run_batch
from reliefkit.errors import InputError

CHAIN = """
output = "out"
[[jobs]]
type = "toy"
name = "third"
src = "out/second/out.txt"
[[jobs]]
type = "toy"
name = "second"
src = "out/first/out.txt"
repeat = 2
[[jobs]]
type = "toy"
name = "first"
src = "assets/a.txt"
mode = "upper"
{first}
"""


def _chain(tmp_path, first: str = ""):
    return load_jobs(tmp_path, CHAIN.format(first=first))


def _statuses(batch):
    return {r.name: r.status for r in batch.results}


def _text(plan, name: str) -> str:
    return (plan.output / name / "out.txt").read_text()


def test_plan_jobs_input_written_by_another_job_makes_it_wait(tmp_path, toy_type, toy_assets):
    plan = _chain(tmp_path)
    assert {j.name: j.after for j in plan.jobs} == {"third": ("second",), "second": ("first",), "first": ()}
    assert plan.waves() == [["first"], ["second"], ["third"]]
    assert plan.to_dict()["jobs"][0]["after"] == ["second"]
    # with the output folder elsewhere (relief batch -o), "{output}/..." still names first's output
    moved = load_jobs(
        tmp_path, CHAIN.format(first="").replace('src = "out/', 'src = "{output}/'), output=tmp_path / "moved"
    )
    assert {j.name: j.after for j in moved.jobs} == {j.name: j.after for j in plan.jobs}
    assert {j.name: j.inputs["src"] for j in moved.jobs}["second"] == str(tmp_path / "moved" / "first" / "out.txt")


def test_plan_jobs_input_inside_an_output_folder_and_after_key(tmp_path, toy_type, toy_rows_type, toy_assets):
    plan = load_jobs(
        tmp_path,
        """
output = "out"
[[jobs]]
type = "toy-rows"
name = "rows-{stem}"
src = "assets/*.txt"
[[jobs]]
type = "toy"
name = "read"
src = "out/rows-b/rows.txt"
[[jobs]]
type = "toy"
name = "late-{stem}"
src = "assets/c.txt"
after = ["rows-a", "read", "rows-{stem}"]
""",
    )
    after = {j.name: j.after for j in plan.jobs}
    assert after["read"] == ("rows-b",)  # a file inside rows-b's outdir
    assert after["late-c"] == ("rows-a", "rows-c", "read")  # plan order, the template filled
    assert plan.waves() == [["rows-a", "rows-b", "rows-c"], ["read"], ["late-c"]]


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        # a <-> b, and c waiting on that cycle: one problem, naming the cycle's jobs in order
        (
            '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "out/b/out.txt"\n'
            '[[jobs]]\ntype = "toy"\nname = "b"\nsrc = "out/a/out.txt"\n'
            '[[jobs]]\ntype = "toy"\nname = "c"\nsrc = "out/b/out.txt"\n',
            ["jobs 'a' -> 'b' -> 'a' form a cycle"],
        ),
        (
            '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "assets/a.txt"\nafter = ["c"]\n'
            '[[jobs]]\ntype = "toy"\nname = "b"\nsrc = "out/a/out.txt"\n'
            '[[jobs]]\ntype = "toy"\nname = "c"\nsrc = "out/b/out.txt"\n',
            ["jobs 'a' -> 'c' -> 'b' -> 'a' form a cycle"],
        ),
        (
            '[[jobs]]\ntype = "toy-rows"\nname = "r"\nsrc = "out/r/rows.txt"\n',
            ["job 'r': key 'src': the input", "is inside its own output folder"],
        ),
        (
            '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "assets/a.txt"\nafter = ["nobody"]\n',
            ["job 'a': key 'after': no job is named 'nobody'"],
        ),
        (
            '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "assets/a.txt"\nafter = ["a"]\n',
            ["job 'a': key 'after': a job cannot wait for itself"],
        ),
        (
            '[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "assets/a.txt"\nafter = "b"\n',
            ["job 1 ('a'): key 'after': expected a list of job names"],
        ),
        # a missing file that no job writes is still a problem (out/b is nobody's output)
        ('[[jobs]]\ntype = "toy"\nname = "a"\nsrc = "out/b/out.txt"\n', ["job 1 ('a'): key 'src': file not found"]),
    ],
)
def test_plan_jobs_dependency_problems_before_running(tmp_path, toy_type, toy_rows_type, toy_assets, body, expected):
    with pytest.raises(JobFileError) as info:
        load_jobs(tmp_path, 'output = "out"\n' + body)
    (problem,) = info.value.problems
    for fragment in expected:
        assert fragment in problem
    assert not (tmp_path / "out").exists()


def test_run_batch_runs_prerequisites_first_and_skips_all_on_rerun(tmp_path, toy_type, toy_assets):
    plan = _chain(tmp_path)
    order = []
    batch = run_batch(plan, processes=2, on_result=lambda r: order.append(r.name))
    assert _statuses(batch) == {"third": "done", "second": "done", "first": "done"}
    assert order == ["first", "second", "third"]
    suffix = "scale=1.0 tags=\n"
    assert _text(plan, "first") == "ASSET A\n" + suffix
    assert _text(plan, "second") == 2 * _text(plan, "first") + suffix
    assert _text(plan, "third") == _text(plan, "second") + suffix
    rerun = run_batch(plan, processes=2)
    assert _statuses(rerun) == {"third": "skipped", "second": "skipped", "first": "skipped"}
    assert rerun.executor == "none (every job was current)"  # no pool was even started


@pytest.mark.parametrize(
    ("first", "reran"),
    [
        ("sleep = 0.01", {"first"}),  # a new key, the same bytes: nothing downstream reruns
        ('tags = ["v2"]', {"first", "second", "third"}),  # new bytes rerun everything downstream
    ],
)
def test_run_batch_upstream_change_reruns_downstream_only_if_its_bytes_changed(
    tmp_path, toy_type, toy_assets, first, reran
):
    run_batch(_chain(tmp_path), processes=2)
    plan = _chain(tmp_path, first)
    batch = run_batch(plan, processes=2)
    assert {n for n, s in _statuses(batch).items() if s == "done"} == reran
    assert {n for n, s in _statuses(batch).items() if s == "skipped"} == {"first", "second", "third"} - reran
    assert ("tags=v2" in _text(plan, "third")) == ("v2" in first)  # third read the new bytes


def test_run_batch_failed_prerequisite_blocks_its_dependents(tmp_path, toy_type, toy_assets):
    text = CHAIN.format(first="fail = true") + '[[jobs]]\ntype = "toy"\nname = "alone"\nsrc = "assets/b.txt"\n'
    plan = load_jobs(tmp_path, text)
    batch = run_batch(plan, processes=2)
    assert _statuses(batch) == {"third": "failed", "second": "failed", "first": "failed", "alone": "done"}
    errors = {r.name: r.error for r in batch.results}
    assert errors["second"] == "not run: prerequisite 'first' failed"
    assert errors["third"] == "not run: prerequisite 'second' failed"
    assert {r.name: r.attempts for r in batch.results}["second"] == 0
    report = json.loads((plan.output / "batch.json").read_text())
    assert report["counts"] == {"done": 1, "skipped": 0, "failed": 3, "interrupted": 0, "not run": 0, "pending": 0}
    assert sorted(Manifest(plan.output).entries) == ["alone"]
    assert not (plan.output / "second").exists()


def test_run_batch_interrupt_in_a_wave_leaves_later_waves_not_run(tmp_path, toy_type, toy_assets):
    plan = _chain(tmp_path)

    def stop(result):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch(plan, processes=1, on_result=stop)
    report = json.loads((plan.output / "batch.json").read_text())
    # never started: "not run", not "failed" or "interrupted"
    assert {j["name"]: j["status"] for j in report["jobs"]} == {
        "third": "not run",
        "second": "not run",
        "first": "done",
    }
    assert sorted(Manifest(plan.output).entries) == ["first"]
    assert _statuses(run_batch(plan, processes=2)) == {"third": "done", "second": "done", "first": "skipped"}


def test_run_batch_tiled_job_between_two_dependent_jobs(tmp_path, toy_type, toy_rows_type, toy_assets):
    # and a job reading a file inside rows' folder, so it waits for rows, which never writes it
    stray = '[[jobs]]\ntype = "toy"\nname = "stray"\nsrc = "out/rows/no-such-map.txt"\n'
    plan = load_jobs(tmp_path, TILED_CHAIN.format(size=6, tiles=3) + stray)
    batch = run_batch(plan, processes=2)
    assert _statuses(batch) == {"last": "done", "rows": "done", "first": "done", "stray": "failed"}
    stray = {r.name: r for r in batch.results}["stray"]
    assert stray.error.startswith("cannot read input: ") and stray.error.endswith("(not written by 'rows')")
    assert len({r.name: r for r in batch.results}["rows"].tiles) == 3
    rows = (plan.output / "rows" / "rows.txt").read_text()
    assert rows == tiled_chain_rows(6)  # the stitched tiles of first's text
    assert _text(plan, "last") == rows + "scale=1.0 tags=\n"
    assert _statuses(run_batch(plan, processes=2)) == {
        "last": "skipped",
        "rows": "skipped",
        "first": "skipped",
        "stray": "failed",
    }


def test_run_batch_hand_made_cycle_is_refused_before_running(tmp_path, toy_type, toy_assets):
    plan = _chain(tmp_path)
    first = next(j for j in plan.jobs if j.name == "first")
    cyclic = dataclasses.replace(
        plan, jobs=tuple(dataclasses.replace(j, after=("third",)) if j is first else j for j in plan.jobs)
    )
    with pytest.raises(InputError, match="wait for each other in a cycle"):
        run_batch(cyclic, processes=1)
    assert not plan.output.exists()
