"""Per-tick contact-force allocation (the design card; thesis Problem 3.1(a), eq. 3.63).

Every control tick a controller needs contact forces ``x`` with ``G x = w``,
inside the friction cones (with margin), within normal-force and torque
limits, in ``R(J_h)``, and near the squeeze it asks for.  Build the problem
once from the grasp's structure, then solve per tick with new numbers:

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces import ForceProblem, ForceAllocator
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
...                         [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
>>> alloc = ForceAllocator(ForceProblem.from_grasp(g, "track", squeeze=3.0, f_max=20.0))
>>> for w in ([0, 0, -1.0, 0, 0, 0], [0, 0, -1.2, 0.1, 0, 0]):   # two ticks
...     sol = alloc.solve(g.G, w)
...     assert sol.wrench_residual < 1e-6 and sol.min_margin > -1e-6
>>> sol.status
'optimal'

Modules: :mod:`.problem` (structure, options, per-tick data), :mod:`.layout`
(the canonical conic form), :mod:`.backend` (the backend protocol),
:mod:`.solution`, :mod:`.allocator` (registry, :class:`ForceAllocator`),
:mod:`.certificate` (checked infeasibility certificates), :mod:`.batch` (many
ticks at once, ``ForceAllocator.solve_many``), and one module per backend:
:mod:`.clarabel_backend`, :mod:`.cvxpy_backend`, :mod:`.qp_backend`,
:mod:`.codegen`, :mod:`.fast` (the default where its compiled library loads).
"""

from __future__ import annotations

from .allocator import (
    BACKENDS,
    ForceAllocator,
    allocate,
    available_backends,
    backend_class,
)
from .backend import Backend, RawResult
from .problem import OBJECTIVES, ForceProblem, TickData
from .solution import ForceSolution


def __getattr__(name: str) -> str:
    """``DEFAULT_BACKEND``, resolved when first read (:func:`.allocator.default_backend`)."""
    if name == "DEFAULT_BACKEND":
        from .allocator import default_backend

        return default_backend()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "BACKENDS",
    "DEFAULT_BACKEND",
    "OBJECTIVES",
    "Backend",
    "RawResult",
    "ForceProblem",
    "TickData",
    "ForceSolution",
    "ForceAllocator",
    "allocate",
    "available_backends",
    "backend_class",
]
