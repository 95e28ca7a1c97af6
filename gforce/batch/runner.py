"""One job, start to finish: build the model, run its analyses, gather its files.

:func:`run_job` never raises for a failing job: the error is recorded in the
job's result (status ``"failed"``, the error's type and message) so a batch goes
on.  The result document holds the job (id, name, sweep point), the metrics of
every analysis, the settings (the job's full data), timings and the versions of
gforce, Python, the solvers and every dependency.
"""

from __future__ import annotations

import time
import traceback
from typing import Any

from ..errors import GforceError
from ..spec import Job
from .analyses import AnalysisResult, run_analysis
from .outputs import JobOutput, versions

__all__ = ["run_job", "analysis_names"]


def analysis_names(job: Job) -> list[str]:
    """Each analysis' name: its ``name``, else its type (numbered when repeated)."""
    types = [a.type for a in job.problem.analyses]
    out = []
    for i, a in enumerate(job.problem.analyses):
        base = a.name or a.type
        out.append(base if a.name or types.count(a.type) == 1 else f"{base}_{i}")
    return out


def run_job(job: Job) -> JobOutput:
    """Run every analysis of ``job``; a failure is recorded, never raised."""
    t0, c0 = time.perf_counter(), time.thread_time()
    results: list[AnalysisResult] = []
    error: dict[str, Any] | None = None
    build_s = 0.0
    try:
        model = job.build()
        build_s = time.perf_counter() - t0
        ctx = {"data": job.data, "base_dir": job.base_dir, "outputs": job.problem.outputs,
               "job": job}
        for name, a in zip(analysis_names(job), job.problem.analyses, strict=True):
            try:
                results.append(run_analysis(model, a, name, ctx))
            except GforceError as exc:
                error = {"analysis": name, "type": type(exc).__name__, "message": str(exc)}
                break
    except GforceError as exc:
        error = {"analysis": None, "type": type(exc).__name__, "message": str(exc)}
    except Exception as exc:  # noqa: BLE001 - any failure is the job's, recorded not raised
        tb = traceback.extract_tb(exc.__traceback__)
        where = f"{tb[-1].filename}:{tb[-1].lineno}" if tb else ""
        error = {"analysis": None, "type": type(exc).__name__, "message": str(exc),
                 "where": where}
    total, cpu = time.perf_counter() - t0, time.thread_time() - c0
    files: dict[str, bytes] = {}
    for r in results:
        files.update(r.files)
    status = "ok" if error is None else "failed"
    headline: dict[str, Any] = {}
    for r in results:
        for k, v in r.headline.items():
            headline[f"{r.name}.{k}"] = v
    result = {
        "status": status,
        "job": {"id": job.id, "name": job.name, "index": job.index, "source": job.source,
                "overrides": job.overrides},
        "error": error,
        "metrics": headline,
        "analyses": [{"name": r.name, "type": r.type, "metrics": r.metrics,
                      "files": sorted(r.files), "elapsed_s": r.elapsed, "summary": r.summary}
                     for r in results],
        "summary": [line for r in results for line in r.summary],
        "timing": {"build_s": build_s, "total_s": total, "cpu_s": cpu},
        "settings": job.data,
        "versions": versions(),
        "files": sorted(files),
    }
    return JobOutput(job.id, status, result, files)
