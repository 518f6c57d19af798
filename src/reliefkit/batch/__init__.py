"""Batches of stage jobs, locally or on a Dask cluster, losing nothing.

A job file (TOML) lists displace / bake / render / compare jobs with the options
of their ``*_files`` functions (`load_jobfile`); `run_batch` runs them on a local
process pool or a Dask cluster, skipping jobs whose outputs are complete and
current according to the manifest in the output folder. A bake job with
``tiles = N`` runs as N tile tasks, on as many workers, and one stitch task
(`Tiling`, see ``reliefkit.batch._tiles``). A job whose input is another job's
output (or a file in its output folder), or that names it in ``after``, runs
once that job ended done or skipped (``reliefkit.batch._depends``), so one job
file can displace, bake the result and render it.
"""

from ._jobfile import BatchPlan, Job, JobFileError, load_jobfile, plan_jobs
from ._manifest import Manifest, file_digest, job_key
from ._registry import JobType, describe_job_type, get_job_type, job_types, register_job
from ._run import BatchResult, JobResult, check_plan, run_batch
from ._tiles import Tiling, tile_count_label

__all__ = [
    "load_jobfile",
    "plan_jobs",
    "run_batch",
    "check_plan",
    "register_job",
    "get_job_type",
    "job_types",
    "describe_job_type",
    "JobType",
    "Tiling",
    "tile_count_label",
    "Job",
    "BatchPlan",
    "BatchResult",
    "JobResult",
    "JobFileError",
    "Manifest",
    "job_key",
    "file_digest",
]
