"""The ``sweep:`` section: one file, many jobs.

A sweep varies fields of the file named by dotted paths (:mod:`gforce.spec.paths`;
``[*]`` sets every element of a list at once):

* ``mode: grid`` (default) -- every combination of the parameters' ``values`` (or
  ``linspace: [start, stop, num]``);
* ``mode: random`` -- ``samples`` draws with the ``seed``, each parameter
  ``uniform: [lo, hi]``, ``loguniform: [lo, hi]`` or ``choice: [...]`` (or ``values``);
* ``cases`` -- a list of ``{path: value, ...}`` mappings set together (fields that go
  together, such as a controller's allocation and its margin); with parameters, every
  case is combined with every grid point or random draw.

Each combination is one job: the file's data with those fields replaced, validated
like a file of its own.

>>> s = Sweep.model_validate({"parameters": [{"path": "a", "values": [1, 2]},
...                                          {"path": "b", "linspace": [0, 1, 3]}]})
>>> [sorted(c.items()) for c in combinations(s)][:2]
[[('a', 1), ('b', 0.0)], [('a', 1), ('b', 0.5)]]
>>> len(combinations(s))
6
"""

from __future__ import annotations

import itertools
import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from .types import Spec, model_validator

__all__ = ["SweepParameter", "Sweep", "combinations", "MAX_JOBS"]

#: the most jobs a sweep may expand to
MAX_JOBS = 100_000


class SweepParameter(Spec):
    """One swept field: ``path`` and one of ``values``, ``linspace``, ``uniform``,
    ``loguniform``, ``choice``."""

    path: str = Field(min_length=1)
    values: Annotated[list[Any], Field(min_length=1)] | None = None
    linspace: Annotated[list[float], Field(min_length=3, max_length=3)] | None = None
    uniform: Annotated[list[float], Field(min_length=2, max_length=2)] | None = None
    loguniform: Annotated[list[float], Field(min_length=2, max_length=2)] | None = None
    choice: Annotated[list[Any], Field(min_length=1)] | None = None

    @model_validator(mode="after")
    def _one(self) -> SweepParameter:
        given = [k for k in ("values", "linspace", "uniform", "loguniform", "choice")
                 if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("a sweep parameter has exactly one of values, linspace, uniform, "
                             "loguniform or choice" + (f", not {' and '.join(given)}"
                                                       if given else ""))
        if self.linspace is not None:
            num = self.linspace[2]
            if not (float(num).is_integer() and 1 <= num <= MAX_JOBS):
                raise ValueError(f"linspace is [start, stop, num] with a whole num >= 1, got "
                                 f"num = {num}")
        for k in ("uniform", "loguniform"):
            v = getattr(self, k)
            if v is not None:
                if not v[0] < v[1]:
                    raise ValueError(f"{k} is [lower, upper] with lower < upper, got {v}")
                if k == "loguniform" and v[0] <= 0:
                    raise ValueError(f"loguniform needs lower > 0, got {v[0]}")
        return self

    def grid_values(self) -> list[Any]:
        """The values a grid takes (``values`` or ``linspace``)."""
        if self.linspace is not None:
            a, b, n = self.linspace
            return [float(x) for x in np.linspace(a, b, int(n))]
        assert self.values is not None
        return list(self.values)

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value."""
        if self.uniform is not None:
            return float(rng.uniform(*self.uniform))
        if self.loguniform is not None:
            lo, hi = (math.log(v) for v in self.loguniform)
            return float(math.exp(rng.uniform(lo, hi)))
        pool = self.choice if self.choice is not None else self.values
        assert pool is not None
        return pool[int(rng.integers(len(pool)))]


class Sweep(Spec):
    """A grid or a seeded random sweep over fields of the file (module docstring)."""

    mode: Literal["grid", "random"] = "grid"
    parameters: list[SweepParameter] = Field(default_factory=list)
    cases: Annotated[list[dict[str, Any]], Field(min_length=1)] | None = None
    samples: Annotated[int, Field(ge=1, le=MAX_JOBS)] | None = None
    seed: int | None = None

    @model_validator(mode="after")
    def _mode(self) -> Sweep:
        if not self.parameters and self.cases is None:
            raise ValueError("a sweep needs parameters, cases, or both")
        if self.cases is not None and any(not c for c in self.cases):
            raise ValueError("every case sets at least one path")
        if self.mode == "grid":
            if self.samples is not None or self.seed is not None:
                raise ValueError("samples and seed belong to mode: random")
            for p in self.parameters:
                if p.values is None and p.linspace is None:
                    raise ValueError(f"a grid parameter ({p.path}) takes values or linspace")
            total = math.prod(len(p.grid_values()) for p in self.parameters) * len(
                self.cases or [{}])
            if total > MAX_JOBS:
                raise ValueError(f"the grid has {total} combinations (at most {MAX_JOBS})")
        else:
            if self.samples is None or self.seed is None:
                raise ValueError("a random sweep needs samples and a seed (reproducible jobs)")
            for p in self.parameters:
                if p.linspace is not None:
                    raise ValueError(f"a random parameter ({p.path}) takes uniform, "
                                     "loguniform, choice or values, not linspace")
        return self


def combinations(sweep: Sweep) -> list[dict[str, Any]]:
    """Every job's ``{path: value}`` in order: cases outermost, then the grid (the last
    parameter varying fastest) or the random draws."""
    if sweep.mode == "grid":
        axes = [p.grid_values() for p in sweep.parameters]
        points = [{p.path: v for p, v in zip(sweep.parameters, combo, strict=True)}
                  for combo in itertools.product(*axes)]
    else:
        rng = np.random.default_rng(sweep.seed)
        assert sweep.samples is not None
        points = [{p.path: p.draw(rng) for p in sweep.parameters}
                  for _ in range(sweep.samples)]
    return [{**case, **pt} for case in (sweep.cases or [{}]) for pt in points]
