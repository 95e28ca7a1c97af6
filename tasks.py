"""invoke tasks: thin calls into the package and its tools.

    invoke test     # the test suite (same as the README's `pytest`)
    invoke lint     # ruff
    invoke bench    # every benchmark in bench/, or `invoke bench --only chain`
    invoke run      # `gforce run` on a problem file (default: the two-finger hand)
    invoke batch    # `gforce batch` on problem files or a folder (default: problems/)
    invoke examples # every script in examples/
"""

from __future__ import annotations

import sys
from pathlib import Path

from invoke import task

ROOT = Path(__file__).parent
BENCHES = sorted(
    p.stem for p in (ROOT / "bench").glob("*.py") if p.stem not in {"__init__", "harness"}
)


@task(help={"args": "extra pytest arguments"})
def test(c, args=""):
    """Run the test suite."""
    c.run(f"{sys.executable} -m pytest {args}", pty=False)


@task(help={"fix": "apply ruff's safe fixes"})
def lint(c, fix=False):
    """Lint with ruff."""
    flags = "--fix " if fix else ""
    c.run(f"{sys.executable} -m ruff check {flags}gforce tests bench examples tasks.py")


@task(help={"only": f"one benchmark of {', '.join(BENCHES)}"})
def bench(c, only=""):
    """Run the benchmarks (median, p99 and the ratio to the peer in the same run)."""
    names = [only] if only else BENCHES
    for name in names:
        if name not in BENCHES:
            raise SystemExit(f"unknown benchmark {name!r}; known: {', '.join(BENCHES)}")
        c.run(f"{sys.executable} -m bench.{name}", pty=False)


@task(help={"file": "the problem file", "out": "output directory"})
def run(c, file="problems/two_finger_planar.yaml", out="results"):
    """Run one problem file (`gforce run`)."""
    c.run(f"{sys.executable} -m gforce.cli run {file} --out {out}", pty=False)


@task(help={"paths": "problem files or folders (space separated)", "out": "output directory",
            "workers": "local Dask workers (default: one per core)",
            "scheduler": "an existing Dask scheduler's address", "resume": "skip finished jobs"})
def batch(c, paths="problems", out="results", workers=0, scheduler="", resume=False):
    """Run problem files' jobs on Dask (`gforce batch`)."""
    flags = f" --out {out}"
    flags += f" --workers {workers}" if workers else ""
    flags += f" --scheduler {scheduler}" if scheduler else ""
    flags += " --resume" if resume else ""
    c.run(f"{sys.executable} -m gforce.cli batch {paths}{flags}", pty=False)


@task
def examples(c):
    """Run every script in examples/."""
    for script in sorted((ROOT / "examples").glob("*.py")):
        c.run(f"{sys.executable} {script}", pty=False)
