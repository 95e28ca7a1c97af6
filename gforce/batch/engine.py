"""The batch engine: jobs on a Dask cluster (or serially), results on disk as they finish.

:func:`run_batch` runs jobs on a local ``dask.distributed`` cluster (one
single-threaded worker process per core by default), on an existing cluster
given by its scheduler address (the way past one machine), or serially in this
process.  Each finished job's folder is written at once and atomically
(:func:`~gforce.batch.outputs.write_output`) -- by the worker itself on a local
cluster, by this process for a remote one -- so a batch that is interrupted loses
no finished result, and ``resume=True`` skips every
job whose successful ``result.json`` is already there (job ids are content
hashes, so a changed job is a new job).  A failed job records its error and the
batch goes on.  At the end ``summary.csv`` holds one row per job.

On Dask the jobs go in guided chunks, several jobs per task
(:mod:`~gforce.batch.chunks`): a task costs the engine some 15-20 ms of CPU, a
chunk of up to 8 jobs shares that cost; each job's folder is still written the
moment the job finishes.  Progress advances job by job on a local cluster (the
engine watches the folders of the jobs in flight), chunk by chunk on a remote one.

The output directory is checked writable before any job runs
(:func:`~gforce.batch.outputs.prepare_output_dir`), and an unreachable scheduler
fails within ``connect_timeout`` seconds (:class:`SchedulerUnreachable`).
"""

from __future__ import annotations

import glob
import itertools
import logging
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import GforceError
from ..spec import Job
from .chunks import (
    MAX_CHUNK,
    chunk_sizes,
    failed_output,
    result_stamp,
    run_chunk,
    split_jobs,
    written_output,
)
from .outputs import (
    JobOutput,
    is_finished,
    prepare_output_dir,
    read_result,
    write_atomic,
    write_output,
)
from .runner import run_job
from .summary import summary_csv, summary_row

__all__ = ["BatchReport", "BatchError", "SchedulerUnreachable", "connect", "run_batch",
           "default_workers", "warm_worker", "process_cpu"]

#: what each local worker process's environment gets (one BLAS thread: the workers are
#: the parallelism)
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "MPLBACKEND": "Agg"}

#: Dask settings of a local cluster (its scheduler, nannies and workers).  Dask's
#: defaults wake every process every 20 ms (the event-loop watchdog), sample each
#: worker's stack every 10 ms (the profiler), poll memory every 100 ms and system
#: metrics every 500 ms: measured idle, about 0.14 of a core on a 2-worker cluster --
#: 7 % of a 2-core machine taken from the jobs.  These make it about 0.02.  Work
#: stealing (the scheduler balancing every 100 ms) has nothing to do here: the
#: scheduler queues the chunks and hands each worker the next as it frees up.
LOCAL_CLUSTER_CONFIG = {
    "distributed.scheduler.work-stealing": False,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


class BatchError(GforceError):
    """The batch engine could not run (a cluster that does not start)."""


class SchedulerUnreachable(BatchError):
    """The Dask scheduler given by ``--scheduler`` cannot be reached."""


@dataclass
class BatchReport:
    """How a batch went: job counts, the summary rows, the wall time and the jobs' summed
    compute time (s); ``startup`` and ``shutdown`` the Dask cluster's (in the wall time).

    ``job_cpu_s`` is the jobs' summed CPU time and ``engine_cpu_s`` the CPU time the
    engine spent besides (s) while the jobs ran -- this process's (scheduler, client,
    progress, writing) and, on a cluster, the workers' processes' (Dask's machinery,
    pickling, writing): unlike wall times, these hardly change with the machine's load.
    ``tasks`` is the number of Dask tasks the jobs went in (their chunks; 0 serially).
    """

    out_dir: str
    total: int
    ran: int
    skipped: int
    failed: int
    rows: list[dict[str, Any]]
    wall_s: float
    compute_s: float
    engine: str
    workers: int
    startup_s: float = 0.0
    shutdown_s: float = 0.0
    job_ids: list[str] = field(default_factory=list)
    job_cpu_s: float = 0.0
    engine_cpu_s: float = 0.0
    tasks: int = 0

    @property
    def ok(self) -> bool:
        """True if no job failed."""
        return self.failed == 0


def _said(exc: BaseException) -> str:
    """``Type: first line of the message``."""
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0]}" if text else type(exc).__name__


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def connect(scheduler: str | None = None, workers: int | None = None, *,
            connect_timeout: float = 5.0) -> tuple[Any, Any]:
    """``(client, cluster)``: a client of the scheduler at ``scheduler`` (cluster None),
    or of a new local cluster of ``workers`` single-threaded processes."""
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{connect_timeout}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerUnreachable(
                f"cannot reach the Dask scheduler at {scheduler!r} within {connect_timeout:g} "
                f"s ({_said(exc)}); "
                "check the address (tcp://host:8786) and that the scheduler is running") \
                from None
        try:
            client.wait_for_workers(1, timeout=connect_timeout)
            client.run(warm_worker)
        except Exception as exc:  # noqa: BLE001 - a cluster that cannot run gforce jobs
            client.close()
            raise BatchError(f"the Dask cluster at {scheduler!r} cannot run gforce jobs "
                             f"({_said(exc)}); its workers need gforce installed, and at "
                             "least one worker") from None
        return client, None
    import dask

    n = default_workers() if workers is None else workers
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   env=WORKER_ENV)
        except Exception as exc:  # noqa: BLE001 - Dask's start-up errors, said plainly
            raise BatchError(f"could not start a local Dask cluster of {n} workers "
                             f"({_said(exc)}); a script that calls run_batch "
                             "needs the `if __name__ == '__main__':` guard") from None
        client = Client(cluster)
    client.run(warm_worker)
    return client, cluster


def process_cpu() -> float:
    """This process's CPU time (s, every thread, user and system)."""
    return time.process_time()


def _workers_cpu(client: Any) -> float:
    """The summed :func:`process_cpu` of the client's workers (s); NaN if a worker
    does not answer (the batch's accounting is then unknown, the batch goes on)."""
    try:
        return float(sum(client.run(process_cpu).values()))
    except Exception:  # noqa: BLE001 - a lost worker: no CPU figure, no failure
        return float("nan")


def warm_worker() -> None:
    """Import what every job needs (the solvers, the plots) and draw one plot (fonts,
    the reused figure), once per worker process before its first job -- so that the
    first jobs' timings are the jobs' and the cluster's start-up is its own."""
    import numpy as np

    from ..forces import ForceAllocator  # noqa: F401
    from . import analyses, figures  # noqa: F401

    t = np.linspace(0.0, 1.0, 11)
    figures.panel_plot(t, [("y", {"a": t, "b": t}), ("z", {"c": t, "d": -t})], "t (s)",
                       "warm-up", zero=True)


#: how often (s) the engine looks for results: chunks come back, and on a local cluster
#: the folders of the jobs in flight (the progress bar advances per job)
POLL_S = 0.05
#: how often (s) the folders of the jobs in flight are looked at
PROGRESS_S = 0.25


def _run_chunks(client: Any, todo: Sequence[Job], out: str | None, workers: int,
                max_chunk: int, finish: Callable[[JobOutput, bool], None],
                advance: Callable[[str], None]) -> int:
    """Run ``todo`` on ``client`` in guided chunks, largest first; ``finish(output,
    written)`` for each job as its chunk comes back.  ``out`` is the output directory
    the workers write to (a local cluster), None for a remote one (the outputs come back
    whole).  On a local cluster ``advance(job_id)`` is called as each job's folder
    appears, before its chunk is back.  A chunk whose worker was lost for good fails
    only its jobs that had not finished: the others' folders are there, written during
    this batch.  Returns the number of chunks."""
    import uuid

    from dask.distributed import as_completed

    chunks = split_jobs(todo, workers, max_chunk)
    # each folder's identity now: a folder written later was written by this batch
    stamps = [[result_stamp(out, j.id) for j in c] if out is not None else [None] * len(c)
              for c in chunks]
    token = uuid.uuid4().hex[:12]
    # one graph, its tasks run in the order given (largest chunks first)
    futures = client.map(run_chunk, chunks, [out] * len(chunks), stamps, pure=False,
                         key=[f"gforce-{token}-{i:06d}" for i in range(len(chunks))])
    index = {f.key: i for i, f in enumerate(futures)}
    waiting = dict.fromkeys(range(len(chunks)))     # the chunks not back, in their order
    noticed: set[str] = set()
    # the results come with the futures (gathered on Dask's event loop, no round trip
    # from this thread per chunk); a chunk that failed (its worker lost) comes as its
    # error, a cancelled one as the CancelledError
    ac = as_completed(futures, with_results=True, raise_errors=False)
    looked = time.monotonic()
    while not ac.is_empty():
        ready = ac.next_batch(block=False)
        if not ready:
            if out is not None and time.monotonic() - looked >= PROGRESS_S:
                # the chunks running are among the first not back (they run in order)
                for i in itertools.islice(waiting, 2 * workers + 1):
                    for j, s in zip(chunks[i], stamps[i], strict=True):
                        if j.id not in noticed and result_stamp(out, j.id) != s:
                            noticed.add(j.id)
                            advance(j.id)
                looked = time.monotonic()
            time.sleep(POLL_S)
            continue
        for fut, done in ready:
            i = index[fut.key]
            if fut.status != "finished":
                exc = done if isinstance(done, BaseException) else fut.exception()
                done = _recovered(chunks[i], stamps[i], out, exc)
            fut.release()
            del waiting[i]
            for o, written in done:
                finish(o, written)
    return len(chunks)


def _recovered(jobs: list[Job], stamps: list[Any], out: str | None,
               exc: BaseException) -> list[tuple[JobOutput, bool]]:
    """A chunk that did not come back (``exc``): its jobs whose folders were written
    during this batch as they are, the others failed."""
    done = []
    for j, s in zip(jobs, stamps, strict=True):
        o = written_output(out, j.id, s) if out is not None else None
        done.append((o, True) if o is not None else (failed_output(
            j, f"the job did not come back from its worker: {exc}", type(exc).__name__),
            False))
    return done


def _clean_partial(out_dir: str) -> None:
    for tmp in glob.glob(os.path.join(out_dir, ".tmp-*")):
        if os.path.isdir(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def run_batch(jobs: Sequence[Job], out_dir: str, *, workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, serial: bool = False,
              progress: bool = True, connect_timeout: float = 5.0,
              on_output: Callable[[JobOutput, str], None] | None = None,
              max_chunk: int = MAX_CHUNK) -> BatchReport:
    """Run ``jobs`` (module docstring) and write their results under ``out_dir``.

    ``serial`` runs them in this process (no Dask); otherwise ``scheduler`` (an
    address) or a local cluster of ``workers`` processes.  ``on_output(output,
    folder)`` is called after each job's folder is written.  On Dask the jobs go in
    chunks of at most ``max_chunk`` (:mod:`~gforce.batch.chunks`).
    """
    t_start = time.perf_counter()
    chunk_sizes(0, 1, max_chunk)            # a bad max_chunk said before anything runs
    out = prepare_output_dir(out_dir)
    _clean_partial(out)
    unique: dict[str, Job] = {}
    for j in jobs:
        unique.setdefault(j.id, j)
    todo = [j for j in unique.values() if not (resume and is_finished(out, j.id))]
    skipped = len(unique) - len(todo)
    from tqdm import tqdm

    bar = tqdm(total=len(todo), desc="gforce", unit="job", disable=not progress or not todo,
               file=sys.stderr, dynamic_ncols=True)
    compute = job_cpu = 0.0
    failed = 0
    startup = shutdown = 0.0
    tasks = 0

    counted: set[str] = set()

    def advance(job_id: str) -> None:
        if job_id not in counted:
            counted.add(job_id)
            bar.update(1)

    def finish(o: JobOutput, written: bool = False) -> None:
        nonlocal compute, job_cpu, failed
        folder = os.path.join(out, o.job_id) if written else write_output(out, o)
        timing = o.result.get("timing", {})
        compute += float(timing.get("total_s") or 0.0)
        job_cpu += float(timing.get("cpu_s") or 0.0)
        failed += o.status != "ok"
        advance(o.job_id)
        if failed:
            bar.set_postfix(failed=failed)
        if on_output is not None:
            on_output(o, folder)

    engine, n_workers = "serial", 1
    cpu = 0.0
    try:
        if serial or not todo:
            c0 = process_cpu()
            for j in todo:
                finish(run_job(j))
            cpu = process_cpu() - c0
        else:
            t0 = time.perf_counter()
            client, cluster = connect(scheduler, workers, connect_timeout=connect_timeout)
            startup = time.perf_counter() - t0
            engine = "dask"
            try:
                n_workers = len(client.scheduler_info().get("workers", {})) or (workers or 0)
                # a local cluster shares this file system: its workers write their jobs'
                # folders themselves (atomically) and send back the result document only;
                # a remote cluster's workers send the files and this process writes them
                local = cluster is not None
                c0 = process_cpu() + _workers_cpu(client)
                tasks = _run_chunks(client, todo, out if local else None,
                                    max(1, n_workers), max_chunk, finish, advance)
                cpu = process_cpu() + _workers_cpu(client) - c0
            finally:
                t_close = time.perf_counter()
                client.close()
                if cluster is not None:
                    cluster.close()
                shutdown = time.perf_counter() - t_close
    finally:
        bar.close()
    rows = []
    for jid in unique:
        r = read_result(out, jid)
        rows.append(summary_row(r) if r is not None else {"job": jid, "status": "missing"})
    write_atomic(os.path.join(out, "summary.csv"), summary_csv(rows))
    failed_total = sum(r.get("status") != "ok" for r in rows)
    return BatchReport(out, len(unique), len(todo), skipped, failed_total, rows,
                       time.perf_counter() - t_start, compute, engine, n_workers, startup,
                       shutdown, list(unique), job_cpu,
                       math.nan if math.isnan(cpu) else max(0.0, cpu - job_cpu), tasks)
