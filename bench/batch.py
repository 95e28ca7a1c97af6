"""Benchmark of the batch engine: ``problems/friction_sweep.yaml`` (100 jobs) on a local
Dask cluster of 2 workers against the serial run of the same jobs in the same session.

Run from the repository root: ``python -m bench.batch`` (or ``invoke bench --only batch``).

Printed: the wall time of each engine (median of ``--rounds`` rounds, interleaved), the
Dask cluster's start-up and shut-down times (reported apart), the speed-up (target >=
1.6x on 2 cores: the median of each round's serial / dask ratio, the two run back to
back; also the ratio of the medians and the speed-up with start-up), the per-job compute
time (median and p99, measured inside each job) and the engine's per-job overhead --
wall time x workers minus the jobs' own compute time, per job: for the serial engine
writing the job's folder and the summary, for Dask also scheduling, pickling, shipping
the results back and the idle tail of the last jobs.  Dask runs the jobs in guided
chunks (several jobs per task, single jobs at the end; ``gforce.batch.chunks``): the
number of tasks is printed with the plan.

Wall times on a shared machine follow its load; the engine's CPU time per job (this
process's and the workers' processes' CPU while the jobs ran, minus the jobs' own CPU
time) hardly does, and is printed too, with the load average at the start and end of
each round.  Linux gives each session (autogroup) a fair share of the cores, and the
workers of a local cluster are in the session of the process that starts them: on a
machine busy with other sessions a batch's workers share one session's CPU, and no
number of workers beats the serial run by much.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from bench.harness import Timing
from gforce.batch import run_batch
from gforce.batch.chunks import chunk_sizes
from gforce.spec import load_problem

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "problems" / "friction_sweep.yaml"
TARGET_SPEEDUP = 1.6


def _round(jobs, folder: Path, serial: bool, workers: int
           ) -> tuple[float, float, float, list, float, int]:
    """``(wall s without the cluster's start-up and shut-down, those two s, summed job
    compute s, per-job compute s, engine CPU s per job, Dask tasks)`` of one batch."""
    shutil.rmtree(folder, ignore_errors=True)
    rep = run_batch(jobs, str(folder), serial=serial, workers=workers, progress=False)
    assert rep.ok and rep.ran == len(jobs), "the benchmark batch failed"
    per_job = []
    import json

    for jid in rep.job_ids:
        r = json.loads((folder / jid / "result.json").read_text())
        per_job.append(float(r["timing"]["total_s"]))
    return rep.wall_s - rep.startup_s - rep.shutdown_s, rep.startup_s + rep.shutdown_s, \
        rep.compute_s, per_job, rep.engine_cpu_s / len(jobs), rep.tasks


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    jobs = load_problem(str(SWEEP)).jobs
    n = len(jobs)
    tmp = Path(tempfile.mkdtemp(prefix="gforce-bench-batch-"))
    serial, dask, startup, oh_s, oh_d, per_job = [], [], [], [], [], []
    cpu_s, cpu_d, loads = [], [], []
    try:
        for r in range(args.rounds):
            load0 = os.getloadavg()[0]
            w, _, comp, pj, c, _ = _round(jobs, tmp / "serial", True, 1)
            serial.append(w)
            oh_s.append((w - comp) / n)
            cpu_s.append(c)
            per_job += pj
            w, st, comp, _, c, tasks = _round(jobs, tmp / "dask", False, args.workers)
            dask.append(w)
            startup.append(st)
            oh_d.append((w * args.workers - comp) / n)
            cpu_d.append(c)
            loads.append((load0, os.getloadavg()[0]))
            print(f"round {r + 1}: serial {serial[-1]:.2f} s, dask {dask[-1]:.2f} s "
                  f"({serial[-1] / dask[-1]:.2f}x); load average {load0:.1f} -> "
                  f"{loads[-1][1]:.1f}", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    ts, td = float(np.median(serial)), float(np.median(dask))
    job = Timing("one job (compute)", float(np.median(per_job)),
                 float(np.percentile(per_job, 99)), len(per_job))
    print(f"\n== batch engine: {SWEEP.name}, {n} jobs, median of {args.rounds} rounds")
    print(f"{'serial (this process)':<36}{ts:9.2f} s")
    print(f"{f'dask local cluster, {args.workers} workers':<36}{td:9.2f} s   "
          f"(+ {np.median(startup):.2f} s cluster start-up and shut-down)")
    # each round runs serial and dask back to back: the median of the paired ratios is
    # the figure load drift between rounds disturbs least (the ratio of medians pairs
    # different rounds)
    paired = [a / b for a, b in zip(serial, dask, strict=True)]
    speedup = float(np.median(paired))
    print(f"{'speed-up (dask vs serial)':<36}{speedup:9.2f}x  median of the rounds' paired "
          f"ratios (target >= {TARGET_SPEEDUP}x); ratio of the medians {ts / td:.2f}x; "
          f"{ts / (td + float(np.median(startup))):.2f}x with start-up")
    print(f"{'job compute, median / p99':<36}{1e3 * job.median:9.1f} ms / "
          f"{1e3 * job.p99:.1f} ms")
    print(f"{'engine overhead per job, serial':<36}{1e3 * np.median(oh_s):9.2f} ms")
    print(f"{'engine overhead per job, dask':<36}{1e3 * np.median(oh_d):9.2f} ms")
    print(f"{'engine CPU per job, serial / dask':<36}{1e3 * np.median(cpu_s):9.2f} ms / "
          f"{1e3 * np.median(cpu_d):.2f} ms")
    print(f"{'dask tasks (guided chunks)':<36}{tasks:9d}    for {n} jobs: "
          f"{chunk_sizes(n, args.workers)}")
    print(f"{'load average, each round':<36}"
          + ", ".join(f"{a:.1f}->{b:.1f}" for a, b in loads) + f"  on {os.cpu_count()} cores")
    if speedup < TARGET_SPEEDUP:
        print(f"NOTE: speed-up below the {TARGET_SPEEDUP}x target (a loaded machine?)")


if __name__ == "__main__":
    main()
