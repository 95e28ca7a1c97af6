"""Running problem files: one job (:func:`run_job`) or many on Dask (:func:`run_batch`).

Modules: :mod:`.runner` (a job start to finish, failures recorded), :mod:`.analyses`
(one function per analysis type), :mod:`.figures` (PNG plots and CSV tables as
bytes), :mod:`.outputs` (atomic job folders, versions), :mod:`.engine` (local or
remote Dask clusters, progress, resume), :mod:`.chunks` (several jobs per Dask task)
and :mod:`.summary` (the summary table).
"""

from __future__ import annotations

from .analyses import RUNNERS, AnalysisResult
from .engine import (
    BatchError,
    BatchReport,
    SchedulerUnreachable,
    connect,
    default_workers,
    run_batch,
)
from .outputs import JobOutput, OutputDirError, is_finished, prepare_output_dir, write_output
from .runner import run_job
from .summary import format_table, summary_csv, summary_row

__all__ = [
    "RUNNERS",
    "AnalysisResult",
    "BatchError",
    "BatchReport",
    "JobOutput",
    "OutputDirError",
    "SchedulerUnreachable",
    "connect",
    "default_workers",
    "format_table",
    "is_finished",
    "prepare_output_dir",
    "run_batch",
    "run_job",
    "summary_csv",
    "summary_row",
    "write_output",
]
