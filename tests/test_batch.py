"""The batch engine: a Dask batch gives the serial run's results; a batch killed midway
and resumed loses no finished result and recomputes none; failures are recorded and the
batch goes on; job folders appear whole or not at all."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gforce.batch import run_batch
from gforce.batch.outputs import JobOutput, is_finished, write_output
from gforce.cli import EXIT_OK, main
from gforce.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "problems" / "friction_sweep.yaml"
TIMING = ("solve_time", "elapsed", "total_s", "build_s", "summary")


def _jobs(mu: int, squeeze: int, t_final: float = 0.05, plots: bool = False):
    return load_problem(str(SWEEP), overrides={
        "sweep.parameters[0].linspace": [0.1, 1.0, mu],
        "sweep.parameters[1].linspace": [0.0, 18.0, squeeze],
        "analyses[1].wrench.t_final": t_final,
        "outputs.plots": plots}).jobs


def _strip(v):
    """A result's numbers without its timings."""
    if isinstance(v, dict):
        return {k: _strip(x) for k, x in v.items() if not any(t in k for t in TIMING)}
    if isinstance(v, list):
        return [_strip(x) for x in v]
    return v


def _same(a, b, path="") -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), (path, a, b)
    else:
        assert a == b, (path, a, b)


def _csv(path: Path) -> list[list[str]]:
    """A CSV table without its timing column."""
    rows = [line.split(",") for line in path.read_text().splitlines()]
    keep = [i for i, c in enumerate(rows[0]) if c != "solve_time"]
    return [[r[i] for i in keep] for r in rows]


def _results(folder: Path) -> dict[str, dict]:
    return {d.name: json.loads((d / "result.json").read_text()) for d in folder.iterdir()
            if d.is_dir() and not d.name.startswith(".")}


@pytest.mark.slow
def test_dask_batch_equals_serial(tmp_path):
    jobs = _jobs(5, 5)
    assert len(jobs) == 25
    serial = run_batch(jobs, str(tmp_path / "serial"), serial=True, progress=False)
    dask = run_batch(jobs, str(tmp_path / "dask"), workers=2, progress=False)
    assert serial.engine == "serial" and dask.engine == "dask" and dask.workers == 2
    assert serial.ok and dask.ok and serial.ran == dask.ran == 25
    a, b = _results(tmp_path / "serial"), _results(tmp_path / "dask")
    assert set(a) == set(b) == {j.id for j in jobs}
    for jid in a:
        _same(_strip(a[jid]["analyses"]), _strip(b[jid]["analyses"]), jid)
        for name in a[jid]["files"]:
            assert _csv(tmp_path / "dask" / jid / name) == _csv(tmp_path / "serial" / jid / name)
    points = {tuple(r["job"]["overrides"].values()) for r in a.values()}
    assert len(points) == 25
    # more friction never needs more normal force for the same squeeze
    by = {tuple(r["job"]["overrides"].values()): r["metrics"]["hold.max_normal_force"]
          for r in a.values()}
    mus = sorted({m for m, _ in by})
    assert by[(mus[0], 0.0)] > by[(mus[-1], 0.0)]
    assert (tmp_path / "dask" / "summary.csv").read_text().count("\n") == 26
    # the CPU accounts: the jobs' own CPU time (each job's, summed), the engine's besides
    for rep, folder in ((serial, "serial"), (dask, "dask")):
        cpu = sum(r["timing"]["cpu_s"] for r in _results(tmp_path / folder).values())
        assert rep.job_cpu_s == pytest.approx(cpu, rel=1e-9) and 0.0 < cpu
        assert 0.0 <= rep.engine_cpu_s and math.isfinite(rep.engine_cpu_s)
    # serially the engine costs little beside 25 jobs (on Dask its idle cost grows with
    # the wall time, which machine load stretches: no bound there)
    assert serial.engine_cpu_s < serial.job_cpu_s


@pytest.mark.slow
def test_killed_batch_resumes_without_loss_or_recomputation(tmp_path):
    out = tmp_path / "out"
    sets = ["--set", "sweep.parameters[0].linspace=[0.1, 1.0, 6]",
            "--set", "sweep.parameters[1].linspace=[0.0, 18.0, 6]",
            "--set", "analyses[1].wrench.t_final=0.3"]
    exe = Path(sys.executable).with_name("gforce")
    proc = subprocess.Popen([str(exe), "batch", str(SWEEP), "--out", str(out), "--workers",
                             "2", "--no-progress", *sets], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    done: list[Path] = []
    try:
        while time.monotonic() < deadline:
            done = [d for d in out.glob("friction_sweep-*") if d.is_dir()] \
                if out.exists() else []
            if len(done) >= 6 or proc.poll() is not None:
                break
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)      # the batch and its worker processes
        proc.wait(timeout=60)
    assert 6 <= len(done) < 36, f"{len(done)} jobs had finished when the batch was killed"
    before = {d.name: ((d / "result.json").stat().st_mtime_ns, (d / "result.json").read_text())
              for d in out.iterdir() if d.is_dir() and not d.name.startswith(".")}
    assert all(json.loads(t)["status"] == "ok" for _, t in before.values())  # whole folders
    jobs = load_problem(str(SWEEP), overrides={
        "sweep.parameters[0].linspace": [0.1, 1.0, 6],
        "sweep.parameters[1].linspace": [0.0, 18.0, 6],
        "analyses[1].wrench.t_final": 0.3}).jobs
    report = run_batch(jobs, str(out), resume=True, workers=2, progress=False)
    assert report.skipped == len(before) and report.ran == 36 - len(before) and report.ok
    for name, (mtime, text) in before.items():      # not one finished result recomputed
        f = out / name / "result.json"
        assert f.stat().st_mtime_ns == mtime and f.read_text() == text
    assert all(is_finished(str(out), j.id) for j in jobs)
    assert not list(out.glob(".tmp-*"))


def test_a_failed_job_is_recorded_and_the_batch_goes_on(tmp_path):
    src = (ROOT / "problems" / "peg_in_hole_grasp.yaml").read_text()
    bad = tmp_path / "p.yaml"
    bad.write_text(src.replace("bounds: [0.2, 1.98]", "bounds: [0.2, 1.98]\n"
                               "    # the second job's bounds are out of reach\n")
                   + "sweep:\n  parameters:\n    - {path: 'analyses[1].parameters[0].bounds', "
                     "values: [[0.2, 1.98], [4.0, 5.0]]}\n")
    jobs = load_problem(str(bad), overrides={"analyses[1].n_sweep": 5}).jobs
    report = run_batch(jobs, str(tmp_path / "o"), serial=True, progress=False)
    assert report.total == 2 and report.failed == 1 and not report.ok
    statuses = sorted(r["status"] for r in report.rows)
    assert statuses == ["failed", "ok"]
    # a resumed batch retries the failed job only
    again = run_batch(jobs, str(tmp_path / "o"), serial=True, progress=False, resume=True)
    assert again.skipped == 1 and again.ran == 1


def test_job_folders_are_written_whole(tmp_path):
    o = JobOutput("j-1", "ok", {"status": "ok", "metrics": {"x": float("nan")}},
                  {"a.csv": b"t\n"})
    folder = write_output(str(tmp_path), o)
    assert json.loads(Path(folder, "result.json").read_text())["metrics"]["x"] is None
    o2 = JobOutput("j-1", "ok", {"status": "ok", "metrics": {"x": 2.0}}, {})
    write_output(str(tmp_path), o2)                # replacing an old folder whole
    assert sorted(os.listdir(folder)) == ["result.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["j-1"]


def test_batch_command_prints_the_summary(tmp_path, capsys):
    code = main(["batch", str(ROOT / "problems" / "peg_in_hole_grasp.yaml"), "--serial",
                 "--out", str(tmp_path), "--no-progress", "--set", "analyses[1].n_sweep=5"])
    out = capsys.readouterr().out
    assert code == EXIT_OK
    assert "1 jobs: 1 run, 0 already finished, 0 failed (serial" in out
    assert "plan_grasp.value" in out and (tmp_path / "summary.csv").exists()
