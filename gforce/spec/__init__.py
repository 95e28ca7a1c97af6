"""Problem files: the YAML schema (pydantic), safe loading with exact error positions,
sweeps into jobs, and the model each job builds.

``load_problem(path)`` reads a file with the safe loader (:mod:`.loader`), validates
it against :class:`Problem` (:mod:`.problem`; the sections in :mod:`.hand`,
:mod:`.body`, :mod:`.tasks`, :mod:`.analyses`, :mod:`.sweep`), expands its sweep into
:class:`Job` s (:mod:`.jobs`) and builds each job's :class:`Model` once
(:mod:`.build`, URDF hands through :mod:`.urdf`).  Every problem is reported at once
as :class:`SpecErrors`, one ``file:line:column: field.path: message`` a line.
:func:`json_schema` is the schema as JSON Schema (``gforce schema``).
"""

from __future__ import annotations

from typing import Any

from .build import BuildError, Model, build_model
from .issues import SpecErrors, SpecIssue, format_path
from .jobs import Job, LoadedProblem, job_id, load_problem, parse_overrides
from .loader import Document, parse_yaml, read_document
from .problem import Problem, validate_data
from .urdf import URDFError, read_urdf

__all__ = [
    "BuildError",
    "Document",
    "Job",
    "LoadedProblem",
    "Model",
    "Problem",
    "SpecErrors",
    "SpecIssue",
    "URDFError",
    "build_model",
    "format_path",
    "job_id",
    "json_schema",
    "load_problem",
    "parse_overrides",
    "parse_yaml",
    "read_document",
    "read_urdf",
    "validate_data",
]


def json_schema() -> dict[str, Any]:
    """The problem-file schema as a JSON Schema (draft 2020-12) document.

    >>> s = json_schema()
    >>> s["title"], sorted(s["required"])
    ('gforce problem file', ['analyses', 'contacts', 'object'])
    """
    s = Problem.model_json_schema()
    s["title"] = "gforce problem file"
    s["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return s
