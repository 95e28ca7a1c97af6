"""Jobs in chunks on Dask: a chunked batch gives the serial run's results; a batch killed
inside a chunk and resumed loses no finished job and recomputes none; a failing job does
not take its chunk-mates down; a worker lost midway fails only its chunk's unfinished
jobs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import dask
import psutil
import pytest
import tqdm
from test_batch import _csv, _results, _same, _strip

from gforce.batch import run_batch
from gforce.batch.chunks import (
    MAX_CHUNK,
    chunk_sizes,
    result_stamp,
    run_chunk,
    split_jobs,
)
from gforce.errors import ValidationError
from gforce.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "problems" / "friction_sweep.yaml"
SETS = {"sweep.parameters[0].linspace": [0.1, 1.0, 4],
        "sweep.parameters[1].linspace": [0.0, 18.0, 5],
        "analyses[1].wrench.t_final": 0.3}


def _sweep(**over):
    return load_problem(str(SWEEP), overrides={**SETS, **over}).jobs


def _folders(out: Path) -> list[Path]:
    return [d for d in out.glob("friction_sweep-*") if d.is_dir()] if out.exists() else []


@pytest.mark.parametrize("n,workers", [(0, 1), (1, 4), (7, 1), (20, 2), (100, 2), (1000, 8)])
def test_the_chunk_plan_shrinks_to_single_jobs(n, workers):
    sizes = chunk_sizes(n, workers)
    assert sum(sizes) == n
    assert all(1 <= s <= MAX_CHUNK for s in sizes)
    assert sizes == sorted(sizes, reverse=True)
    if n:   # the last job of every worker goes alone, so the workers finish together
        assert sizes[-min(n, workers):] == [1] * min(n, workers)


@pytest.mark.parametrize("args,name", [((-1, 2), "n"), ((5, 0), "workers"),
                                       ((5, 2, 0), "max_chunk"), ((5, 2.5), "workers")])
def test_a_bad_chunk_plan_names_its_argument(args, name):
    with pytest.raises(ValidationError, match=name):
        chunk_sizes(*args)


def test_a_bad_max_chunk_is_said_before_any_job_runs(tmp_path):
    with pytest.raises(ValidationError, match="max_chunk"):
        run_batch(_sweep(), str(tmp_path / "o"), workers=1, progress=False, max_chunk=0)
    assert not (tmp_path / "o").exists()


def test_a_chunk_runs_its_jobs_in_order_and_a_failed_write_is_that_jobs_only(tmp_path):
    jobs = _sweep(**{"sweep.parameters[0].linspace": [0.1, 1.0, 2],
                     "sweep.parameters[1].linspace": [0.0, 18.0, 1],
                     "analyses[1].wrench.t_final": 0.02, "outputs.plots": False})
    done = run_chunk(jobs, str(tmp_path))
    assert [o.job_id for o, _ in done] == [j.id for j in jobs]
    assert all(w and o.status == "ok" and not o.files for o, w in done)
    # a job whose folder changed since the batch began (a chunk run again after its
    # worker was lost) is not run again; one whose folder is as it was is
    kept = result_stamp(str(tmp_path), jobs[0].id)
    stamps = [None, result_stamp(str(tmp_path), jobs[1].id)]
    again = run_chunk(jobs, str(tmp_path), stamps)
    assert again[0][0].result == json.loads((tmp_path / jobs[0].id / "result.json").read_text())
    assert result_stamp(str(tmp_path), jobs[0].id) == kept
    assert result_stamp(str(tmp_path), jobs[1].id) != stamps[1]      # run and written anew
    # an output path that is a file: each job fails on its own, the chunk goes on
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    bad = run_chunk(jobs, str(blocked))
    assert [(o.status, w) for o, w in bad] == [("failed", False)] * 2
    assert "could not write its folder" in bad[0][0].result["error"]["message"]
    # a remote worker's chunk brings the files back
    remote = run_chunk(jobs, None)
    assert all(not w and o.status == "ok" and o.files
               and set(o.files) == set(o.result["files"]) for o, w in remote)


@pytest.mark.slow
def test_a_chunked_dask_batch_equals_serial_and_shows_progress_per_job(tmp_path,
                                                                       monkeypatch):
    jobs = _sweep()
    plan = chunk_sizes(len(jobs), 1)
    assert len(jobs) == 20 and plan[0] == MAX_CHUNK and len(plan) < len(jobs)
    serial = run_batch(jobs, str(tmp_path / "serial"), serial=True, progress=False)
    seen: list[str] = []
    events: list[str] = []       # the bar's steps and the outputs handed back, in order
    step = tqdm.tqdm.update

    def update(bar, n=1):
        events.append("bar")
        return step(bar, n)

    def on_output(o, folder):
        events.append("out")
        seen.append(o.job_id)

    monkeypatch.setattr(tqdm.tqdm, "update", update)
    dask_ = run_batch(jobs, str(tmp_path / "dask"), workers=1, progress=True,
                      on_output=on_output)
    assert serial.ok and dask_.ok and dask_.engine == "dask" and dask_.ran == 20
    assert sorted(seen) == sorted(j.id for j in jobs)          # every job reported once
    a, b = _results(tmp_path / "serial"), _results(tmp_path / "dask")
    assert set(a) == set(b) == {j.id for j in jobs}
    for jid in a:
        _same(_strip(a[jid]["analyses"]), _strip(b[jid]["analyses"]), jid)
        for name in a[jid]["files"]:
            if name.endswith(".csv"):
                assert _csv(tmp_path / "dask" / jid / name) == \
                    _csv(tmp_path / "serial" / jid / name)
    # the bar moved job by job while the first chunk ran, not only when it came back
    assert events.count("bar") == 20 and events.index("out") >= 2, events


@pytest.mark.slow
def test_a_batch_killed_inside_a_chunk_resumes_without_loss_or_recomputation(tmp_path):
    out = tmp_path / "out"
    jobs = _sweep()
    first = chunk_sizes(len(jobs), 1)[0]
    assert first == MAX_CHUNK
    sets = [a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]
    exe = Path(sys.executable).with_name("gforce")
    proc = subprocess.Popen([str(exe), "batch", str(SWEEP), "--out", str(out), "--workers",
                             "1", "--no-progress", *sets], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if len(_folders(out)) >= 3:
                break
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)      # the batch and its worker
        proc.wait(timeout=60)
    before = {d.name: ((d / "result.json").stat().st_mtime_ns, (d / "result.json").read_text())
              for d in _folders(out)}
    # killed inside the first chunk: some of its jobs finished, not all
    assert 3 <= len(before) < first, f"{len(before)} jobs had finished when killed"
    assert {j.id for j in jobs[:len(before)]} == set(before)   # the chunk's first jobs
    assert all(json.loads(t)["status"] == "ok" for _, t in before.values())
    report = run_batch(jobs, str(out), resume=True, serial=True, progress=False)
    assert report.skipped == len(before) and report.ran == 20 - len(before) and report.ok
    for name, (mtime, text) in before.items():      # not one finished result recomputed
        f = out / name / "result.json"
        assert f.stat().st_mtime_ns == mtime and f.read_text() == text
    assert not list(out.glob(".tmp-*"))


def _worker_pids() -> list[int]:
    """This process's Dask worker processes (spawned children)."""
    pids = []
    for p in psutil.Process().children(recursive=True):
        try:
            cmd = " ".join(p.cmdline())
        except psutil.Error:
            continue
        if "spawn_main" in cmd and "resource_tracker" not in cmd:
            pids.append(p.pid)
    return pids


def _run_killing_the_worker(out: Path, jobs, **config) -> tuple:
    """``(report, first identities of the folders, jobs finished when the worker was
    killed)``: a 1-worker batch whose worker is killed once 3 jobs are in."""
    stamps: dict[str, tuple] = {}
    killed: list[int] = []
    stop = threading.Event()

    def watch() -> None:
        while not stop.is_set():
            for d in _folders(out):
                s = result_stamp(str(out), d.name)
                if s is not None:
                    stamps.setdefault(d.name, s)
            if not killed and len(stamps) >= 3:
                killed.append(len(stamps))
                for pid in _worker_pids():
                    os.kill(pid, signal.SIGKILL)
            time.sleep(0.01)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        with dask.config.set(config):
            report = run_batch(jobs, str(out), workers=1, progress=False)
    finally:
        stop.set()
        watcher.join(timeout=10)
    assert killed, "the worker was never killed"
    return report, stamps, killed[0]


@pytest.mark.slow
def test_a_lost_worker_loses_no_finished_job_and_recomputes_none(tmp_path):
    out = tmp_path / "out"
    jobs = _sweep()
    first = split_jobs(jobs, 1)[0]
    # Dask runs the lost worker's chunks again on its restarted successor
    report, stamps, at_kill = _run_killing_the_worker(out, jobs)
    assert at_kill < len(first) and report.ok and report.ran == 20
    for j in jobs:                  # every folder written once: none recomputed
        assert result_stamp(str(out), j.id) == stamps[j.id], j.index


@pytest.mark.slow
def test_a_lost_worker_fails_only_its_unfinished_jobs(tmp_path):
    out = tmp_path / "out"
    jobs = _sweep()
    chunks = split_jobs(jobs, 1)
    # no second try for a task whose worker died: its chunks come back lost (the one
    # running and the one waiting on that worker)
    report, stamps, at_kill = _run_killing_the_worker(
        out, jobs, **{"distributed.scheduler.allowed-failures": 0})
    assert at_kill < len(chunks[0])
    failed = {r["job"] for r in report.rows if r["status"] != "ok"}
    lost = {j.id for c in chunks[:2] for j in c}
    assert failed and failed <= lost and report.failed == len(failed)
    for jid in failed:
        r = json.loads((out / jid / "result.json").read_text())
        assert "did not come back from its worker" in r["error"]["message"]
    for j in chunks[0][:at_kill]:   # the lost chunk's finished jobs kept as they were
        assert j.id not in failed and result_stamp(str(out), j.id) == stamps[j.id]
    # a resumed batch recomputes the failed jobs only
    again = run_batch(jobs, str(out), resume=True, serial=True, progress=False)
    assert again.ran == len(failed) and again.skipped == 20 - len(failed) and again.ok


@pytest.mark.slow
def test_a_remote_cluster_sends_the_chunks_files_back_to_be_written_here(tmp_path):
    from dask.distributed import LocalCluster

    jobs = _sweep(**{"analyses[1].wrench.t_final": 0.05})
    serial = run_batch(jobs, str(tmp_path / "serial"), serial=True, progress=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        # an address, as from --scheduler: this process writes what the workers send
        remote = run_batch(jobs, str(tmp_path / "remote"), scheduler=cluster.scheduler_address,
                           progress=False)
    assert serial.ok and remote.ok and remote.engine == "dask" and remote.ran == 20
    a, b = _results(tmp_path / "serial"), _results(tmp_path / "remote")
    assert set(a) == set(b) == {j.id for j in jobs}
    for jid in a:
        _same(_strip(a[jid]["analyses"]), _strip(b[jid]["analyses"]), jid)
        assert a[jid]["files"] == b[jid]["files"]
        for name in a[jid]["files"]:
            assert (tmp_path / "remote" / jid / name).is_file()
            if name.endswith(".csv"):
                assert _csv(tmp_path / "remote" / jid / name) == \
                    _csv(tmp_path / "serial" / jid / name)
