"""A job's files and how they reach the disk: complete, at once, atomically.

A :class:`JobOutput` is everything a finished job leaves behind -- its
``result.json`` document and the other files (CSV time series, PNG plots, GIF
animations) as bytes -- so a worker on another machine can hand it back whole.
:func:`write_output` puts it in ``<out>/<job-id>/`` by writing a hidden sibling
folder first and renaming it into place (one ``rename``, atomic on a POSIX file
system): a reader, or ``--resume`` after a crash, sees a job's folder complete
or not at all.

>>> import tempfile, os
>>> with tempfile.TemporaryDirectory() as d:
...     o = JobOutput("demo-0123", "ok", {"status": "ok"}, {"a.csv": b"t\\n0\\n"})
...     folder = write_output(d, o)
...     sorted(os.listdir(folder)), is_finished(d, "demo-0123")
(['a.csv', 'result.json'], True)
"""

from __future__ import annotations

import functools
import json
import math
import os
import platform
import shutil
import tempfile
import uuid
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np

from ..errors import GforceError

__all__ = ["JobOutput", "OutputDirError", "jsonable", "versions", "write_output",
           "is_finished", "read_result", "prepare_output_dir", "write_atomic"]

RESULT = "result.json"

#: distributions whose versions every result records
DISTRIBUTIONS = ("numpy", "scipy", "cvxpy", "clarabel", "osqp", "qpsolvers", "daqp", "quadprog",
                 "pydantic", "pyyaml", "dask", "distributed", "yourdfpy", "matplotlib")


class OutputDirError(GforceError):
    """The output directory cannot be created or written."""


@dataclass
class JobOutput:
    """A finished job: ``job_id``, ``status`` (``"ok"`` or ``"failed"``), the
    ``result`` document (``result.json``) and the other ``files`` (name -> bytes)."""

    job_id: str
    status: str
    result: dict[str, Any]
    files: dict[str, bytes] = field(default_factory=dict)


def jsonable(v: Any) -> Any:
    """``v`` with numpy types as Python ones and NaN/inf as None (strict JSON).

    >>> jsonable({"a": np.float64(1.5), "b": [np.nan, np.int64(2)], "c": np.eye(2)})
    {'a': 1.5, 'b': [None, 2], 'c': [[1.0, 0.0], [0.0, 1.0]]}
    """
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    if v is None or isinstance(v, str):
        return v
    return str(v)


def versions() -> dict[str, str]:
    """gforce's, Python's and every dependency's version (solvers included)."""
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    from .. import __version__

    out = {"gforce": __version__, "python": platform.python_version()}
    for name in DISTRIBUTIONS:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return tuple(out.items())


def write_atomic(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_output(out_dir: str, output: JobOutput) -> str:
    """Write ``output`` to ``<out_dir>/<job-id>/`` atomically; returns that folder."""
    final = os.path.join(out_dir, output.job_id)
    tmp = os.path.join(out_dir, f".tmp-{output.job_id}-{uuid.uuid4().hex[:8]}")
    os.makedirs(tmp)
    try:
        for name, data in output.files.items():
            with open(os.path.join(tmp, name), "wb") as fh:
                fh.write(data)
        text = json.dumps(jsonable(output.result), indent=2, allow_nan=False)
        with open(os.path.join(tmp, RESULT), "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        if os.path.isdir(final):
            old = final + f".old-{uuid.uuid4().hex[:8]}"
            os.rename(final, old)
            os.rename(tmp, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def read_result(out_dir: str, job_id: str) -> dict[str, Any] | None:
    """The ``result.json`` of a job, or None if there is none (or it is unreadable)."""
    try:
        with open(os.path.join(out_dir, job_id, RESULT), encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def is_finished(out_dir: str, job_id: str) -> bool:
    """True if the job has a complete, successful result in ``out_dir``."""
    r = read_result(out_dir, job_id)
    return r is not None and r.get("status") == "ok"


def prepare_output_dir(out_dir: str) -> str:
    """Create ``out_dir`` if needed and prove it writable (a probe file written and
    removed), before any job runs; raises :class:`OutputDirError` saying why not."""
    path = os.path.abspath(out_dir)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise OutputDirError(f"cannot create the output directory {out_dir}: "
                             f"{exc.strerror or exc}") from None
    if not os.path.isdir(path):
        raise OutputDirError(f"the output path {out_dir} is not a directory")
    probe = os.path.join(path, f".gforce-probe-{uuid.uuid4().hex[:8]}")
    try:
        with open(probe, "wb") as fh:
            fh.write(b"probe")
        os.unlink(probe)
    except OSError as exc:
        raise OutputDirError(f"the output directory {out_dir} is not writable: "
                             f"{exc.strerror or exc}") from None
    return path
