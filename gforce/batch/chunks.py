"""Chunks of jobs: several jobs per Dask task, each job's folder still written the moment
it finishes.

A Dask task costs the engine about 15-20 ms of CPU besides the job it runs (the
scheduler's transitions and the client's bookkeeping in the main process, the
messages and state machine in the worker) -- on a 2-core machine a tenth of a
150 ms job, taken from the jobs.  Running several jobs per task divides that cost
by the chunk's size.  :func:`chunk_sizes` plans *guided* chunks: large while many
jobs remain, single jobs at the end, so the workers finish together.

:func:`run_chunk` runs on a worker.  With an output directory (a worker that shares
this machine's file system) it writes each job's folder atomically as soon as that
job finishes, so an interrupted batch loses only the jobs in flight and a resumed
one recomputes none that finished; it returns the result documents only.  Without
one (a remote worker) it returns each job's files for the client to write.  A job
whose folder was written during this batch -- a chunk run again after its worker
was lost midway -- is not run again: its folder's :func:`result_stamp` differs from
the one taken when the batch started.

>>> chunk_sizes(20, 2)
[5, 3, 3, 2, 1, 1, 1, 1, 1, 1, 1]
>>> sum(chunk_sizes(100, 2)), chunk_sizes(100, 2)[:3], chunk_sizes(100, 2)[-1]
(100, [8, 8, 8], 1)
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from ..errors import ValidationError
from ..spec import Job
from .outputs import RESULT, JobOutput, read_result, versions, write_output
from .runner import run_job

__all__ = ["MAX_CHUNK", "Stamp", "chunk_sizes", "split_jobs", "result_stamp", "failed_output",
           "written_output", "run_chunk"]

#: the largest chunk: 8 jobs of ~150 ms keep the engine's cost per job near 2 ms, and
#: an interrupted batch loses at most one chunk per worker
MAX_CHUNK = 8

#: chunks are ``remaining // (GUIDE * workers)`` jobs: a worker's next chunk is at most
#: 1 / GUIDE of what is left per worker, so the last chunks are single jobs
GUIDE = 2

#: a ``result.json``'s identity: ``(inode, mtime in ns, size in bytes)``
Stamp = tuple[int, int, int]


def chunk_sizes(n: int, workers: int, max_chunk: int = MAX_CHUNK) -> list[int]:
    """Guided chunk sizes for ``n`` jobs on ``workers`` workers: each chunk
    ``clamp(remaining // (GUIDE * workers), 1, max_chunk)``, so the chunks shrink to
    single jobs at the end.  Sums to ``n``.

    >>> chunk_sizes(7, 1, max_chunk=4)
    [3, 2, 1, 1]
    >>> chunk_sizes(40, 1, max_chunk=4)
    [4, 4, 4, 4, 4, 4, 4, 4, 4, 2, 1, 1]
    """
    for name, v, least in (("n", n, 0), ("workers", workers, 1), ("max_chunk", max_chunk, 1)):
        if not isinstance(v, int) or isinstance(v, bool) or v < least:
            raise ValidationError(name, f"must be an integer >= {least}", value=v)
    sizes = []
    remaining = n
    while remaining > 0:
        size = max(1, min(max_chunk, remaining // (GUIDE * workers)))
        sizes.append(size)
        remaining -= size
    return sizes


def split_jobs(jobs: Sequence[Job], workers: int, max_chunk: int = MAX_CHUNK
               ) -> list[list[Job]]:
    """``jobs`` in order, cut into the chunks of :func:`chunk_sizes`."""
    out, start = [], 0
    for size in chunk_sizes(len(jobs), workers, max_chunk):
        out.append(list(jobs[start:start + size]))
        start += size
    return out


def result_stamp(out_dir: str, job_id: str) -> Stamp | None:
    """The identity of ``<out_dir>/<job_id>/result.json`` (None if there is none): a
    folder written anew (:func:`~gforce.batch.outputs.write_output` renames a new folder
    into place) has a new one."""
    try:
        st = os.stat(os.path.join(out_dir, job_id, RESULT))
    except OSError:
        return None
    return (st.st_ino, st.st_mtime_ns, st.st_size)


def written_output(out_dir: str, job_id: str, stamp0: Stamp | None) -> JobOutput | None:
    """The job's output as its folder holds it, if that folder was written since
    ``stamp0`` was taken (None otherwise)."""
    stamp = result_stamp(out_dir, job_id)
    if stamp is None or stamp == stamp0:
        return None
    r = read_result(out_dir, job_id)
    if r is None:
        return None
    return JobOutput(job_id, str(r.get("status", "failed")), r, {})


def failed_output(job: Job, message: str, kind: str = "BatchError") -> JobOutput:
    """A failed job's output when the job itself could not report (its worker lost, its
    folder not written): ``message`` says why."""
    result = {"status": "failed",
              "job": {"id": job.id, "name": job.name, "index": job.index, "source": job.source,
                      "overrides": job.overrides},
              "error": {"analysis": None, "type": kind, "message": message},
              "metrics": {}, "analyses": [], "summary": [], "settings": job.data,
              "versions": versions(), "files": [], "timing": {}}
    return JobOutput(job.id, "failed", result)


def run_chunk(jobs: Sequence[Job], out_dir: str | None,
              stamps: Sequence[Stamp | None] | None = None) -> list[tuple[JobOutput, bool]]:
    """Run ``jobs`` one after the other; ``[(output, written), ...]`` in their order.

    With ``out_dir`` each job's folder is written there the moment it finishes
    (``written`` True, the output without its files); a job whose folder changed since
    its ``stamps`` entry (taken at the batch's start) is not run again.  Without
    ``out_dir`` the outputs come back whole (``written`` False).  A job's failure,
    even to write its folder, is its own: its chunk-mates go on.
    """
    stamps = [None] * len(jobs) if stamps is None else list(stamps)
    out: list[tuple[JobOutput, bool]] = []
    for job, stamp0 in zip(jobs, stamps, strict=True):
        if out_dir is None:
            out.append((run_job(job), False))
            continue
        done = written_output(out_dir, job.id, stamp0)
        if done is not None:
            out.append((done, True))
            continue
        o = run_job(job)
        try:
            write_output(out_dir, o)
        except Exception as exc:  # noqa: BLE001 - recorded; the chunk goes on
            out.append((failed_output(job, f"its worker could not write its folder: "
                                           f"{type(exc).__name__}: {exc}", type(exc).__name__),
                        False))
            continue
        out.append((JobOutput(o.job_id, o.status, o.result, {}), True))
    return out
