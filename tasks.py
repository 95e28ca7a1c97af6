"""invoke tasks: thin calls into the package and its tools.

    invoke test     # the test suite (same as the README's `pytest`)
    invoke lint     # ruff
    invoke bench    # every benchmark in bench/, or `invoke bench --only chain`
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
