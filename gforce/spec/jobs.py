"""Problem files to jobs: :func:`load_problem` reads, validates, expands and builds.

A :class:`Job` is one point of a file's sweep (or the file itself): its data
(the file's, with the sweep's fields set), the validated
:class:`~gforce.spec.problem.Problem`, and an **id from a hash of its content**
-- the canonical JSON of the data plus the SHA-256 of every file it refers to
(a URDF) -- so the same job always gets the same id, and ``--resume`` can tell
what is done.  gforce's own version is not part of the id (each ``result.json``
records it): after an upgrade, recompute into a new ``--out`` rather than resume.

:func:`load_problem` reports every problem at once (:class:`SpecErrors`): the
file's own, then those of the sweep's jobs (located at the sweep parameter that
set the offending value), then what building each job's model finds.

>>> import os, tempfile, textwrap
>>> text = textwrap.dedent('''
...     name: demo
...     object: {mass: 1.0}
...     contacts:
...       - {model: point, mu: 0.5, point: [1, 0, 0], normal: [1, 0, 0]}
...       - {model: point, mu: 0.5, point: [-1, 0, 0], normal: [-1, 0, 0]}
...     analyses: [{type: force_closure}]
...     sweep: {parameters: [{path: "contacts[*].mu", values: [0.3, 0.6]}]}
... ''')
>>> with tempfile.TemporaryDirectory() as d:
...     path = os.path.join(d, "demo.yaml")
...     _ = open(path, "w").write(text)
...     loaded = load_problem(path)
>>> [j.overrides for j in loaded.jobs]
[{'contacts[*].mu': 0.3}, {'contacts[*].mu': 0.6}]
>>> loaded.jobs[0].id.startswith("demo-"), loaded.jobs[0].id != loaded.jobs[1].id
(True, True)
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from typing import Any

from .build import BuildError, Model, build_model
from .issues import SpecErrors, SpecIssue, format_path
from .loader import Document, parse_yaml, read_document
from .paths import PathError, expand_path, parse_path, set_value
from .problem import Problem, validate_data
from .sweep import combinations

__all__ = ["Job", "LoadedProblem", "load_problem", "job_id", "parse_overrides"]


@dataclass(frozen=True)
class Job:
    """One job: ``id`` (content hash), ``name`` (the problem's), ``index`` in its file,
    ``source`` (the file), ``base_dir`` (for the file's relative paths), ``data`` (JSON
    ready), ``overrides`` (the sweep point, ``{path: value}``) and ``problem``."""

    id: str
    name: str
    index: int
    source: str
    base_dir: str
    data: dict[str, Any]
    overrides: dict[str, Any]
    problem: Problem

    def build(self) -> Model:
        """The job's model (:func:`gforce.spec.build.build_model`)."""
        return build_model(self.problem, self.base_dir)


@dataclass(frozen=True)
class LoadedProblem:
    """A validated file: its :class:`~gforce.spec.loader.Document`, the base
    :class:`Problem` and its jobs."""

    source: str
    document: Document
    problem: Problem
    jobs: list[Job]


def _referenced_files(p: Problem, base_dir: str) -> dict[str, str]:
    out = {}
    if p.hand is not None and p.hand.urdf is not None:
        f = p.hand.urdf.file
        path = f if os.path.isabs(f) else os.path.join(base_dir, f)
        try:
            out[f] = hashlib.sha256(open(path, "rb").read()).hexdigest()  # noqa: SIM115
        except OSError:
            out[f] = "unreadable"
    return out


def job_id(name: str, data: dict[str, Any], files: dict[str, str]) -> str:
    """``name-<12 hex digits>``: the SHA-256 of the job's canonical JSON and its files.

    >>> job_id("p", {"a": 1, "b": [1.0, 2]}, {}) == job_id("p", {"b": [1.0, 2], "a": 1}, {})
    True
    """
    blob = json.dumps({"data": data, "files": files}, sort_keys=True, separators=(",", ":"),
                      allow_nan=False)
    return f"{name}-{hashlib.sha256(blob.encode()).hexdigest()[:12]}"


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["path=value", ...]`` (values in YAML: numbers, lists, ...) to ``{path: value}``."""
    out: dict[str, Any] = {}
    for k, item in enumerate(items):
        if "=" not in item:
            raise SpecErrors([SpecIssue("--set", k + 1, 1, item, "expected PATH=VALUE")])
        path, text = item.split("=", 1)
        try:
            parse_path(path)
        except PathError as exc:
            raise SpecErrors([SpecIssue("--set", k + 1, 1, path, str(exc))]) from None
        doc = parse_yaml(text if text.strip() else "null", f"--set {path}")
        out[path.strip()] = doc.data
    return out


def _apply(data: dict[str, Any], overrides: dict[str, Any], where: str
           ) -> tuple[dict[str, Any], dict[str, str]]:
    """``data`` with ``overrides`` set; returns it and ``{concrete path: source path}``."""
    out = data
    touched: dict[str, str] = {}
    for path, value in overrides.items():
        try:
            concrete = expand_path(out, parse_path(path), create=True)
        except PathError as exc:
            raise SpecErrors([SpecIssue(where, 1, 1, path, str(exc))]) from None
        for c in concrete:
            out = set_value(out, c, value)
            touched[format_path(c)] = path
    return out, touched


def _relocate(exc: SpecErrors, doc: Document, touched: dict[str, str], index: int,
              overrides: dict[str, Any], params: dict[str, tuple[str | int, ...]]
              ) -> list[SpecIssue]:
    out = []
    for issue in exc.issues:
        hit = next((src for c, src in touched.items()
                    if issue.field == c or issue.field.startswith((c + ".", c + "["))), None)
        point = ", ".join(f"{k} = {v!r}" for k, v in overrides.items())
        if hit is not None and hit in params:
            line, col = doc.value_mark(params[hit])
            out.append(SpecIssue(doc.file, line, col, issue.field,
                                 f"{issue.message} (sweep job {index}: {point})"))
        else:
            out.append(SpecIssue(issue.file, issue.line, issue.column, issue.field,
                                 f"{issue.message} (sweep job {index}: {point})"
                                 if overrides else issue.message))
    return out


def load_problem(path: str, *, overrides: dict[str, Any] | None = None, build: bool = True,
                 shown: str | None = None) -> LoadedProblem:
    """Read, validate and expand the problem file at ``path``; with ``build`` also build
    every job's model once.  ``overrides`` (``{path: value}``, as ``--set``) are set
    before validation.  Raises :class:`SpecErrors` with every issue found."""
    name_shown = shown if shown is not None else str(path)
    doc = read_document(path, name_shown)
    data = doc.data
    if overrides and isinstance(data, dict):
        data, _ = _apply(data, overrides, "--set")
    problem = validate_data(doc, data)
    base_dir = os.path.dirname(os.path.abspath(path))
    name = problem.name or os.path.splitext(os.path.basename(path))[0]
    safe = "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in name) or "problem"
    base = {k: v for k, v in data.items() if k != "sweep"}
    points = [{}] if problem.sweep is None else combinations(problem.sweep)
    params: dict[str, tuple[str | int, ...]] = {}
    if problem.sweep is not None:
        for k, case in enumerate(problem.sweep.cases or []):
            for key in case:
                params.setdefault(key, ("sweep", "cases", k, key))
        for j, par in enumerate(problem.sweep.parameters):
            params[par.path] = ("sweep", "parameters", j)
    issues: list[SpecIssue] = []
    jobs: list[Job] = []
    for k, point in enumerate(points):
        jd, touched = _apply(base, point, name_shown)
        try:
            jp = validate_data(doc, jd)
        except SpecErrors as exc:
            issues.extend(_relocate(exc, doc, touched, k, point, params))
            continue
        jid = job_id(safe, jd, _referenced_files(jp, base_dir))
        job = Job(jid, safe, k, str(path), base_dir, jd, dict(point), jp)
        if build:
            try:
                job.build()
            except BuildError as exc:
                issue = doc.issue(exc.path, exc.message)
                issues.extend(_relocate(SpecErrors([issue]), doc, touched, k, point, params))
                continue
        jobs.append(job)
    if issues:
        raise SpecErrors(issues)
    return LoadedProblem(str(path), doc, problem, jobs)
