"""gforce: mechanics, planning and control of multi-fingered robot hands.

After Z. Li, *Kinematics, Planning and Control of Dextrous Robot Hands*
(UCB/ERL M89/127, 1989).  Conventions: ``docs/conventions.md``; the rooms and
their dependency rules: ``docs/architecture.md``.

The mathematics core is imported with the package; the rooms built on it
(``control``, ``sim``, ``rolling``, ``spec``, ``batch``, ``cli``) are imported
on first use, so ``import gforce`` stays light for a controller.

>>> import gforce
>>> gforce.Grasp.__name__, gforce.control.CoordinatedController.__name__
('Grasp', 'CoordinatedController')
"""

from __future__ import annotations

import importlib
from typing import Any

from . import (
    chain,
    closure,
    cones,
    contact,
    errors,
    forces,
    grasp,
    hand,
    interop,
    lie,
    models,
    planning,
    quality,
    subspaces,
    surfaces,
)
from .chain import Chain
from .closure import ForceClosure, force_closure
from .cones import ConeStack, ContactCone, ContactModel
from .errors import (
    GforceError,
    InfeasibleWrench,
    SolverError,
    SpecError,
    ValidationError,
)
from .forces import ForceAllocator, ForceProblem, ForceSolution
from .grasp import Grasp, GraspState, GraspStructure
from .hand import Contact, Finger, Hand, Object

#: rooms imported on first attribute access (PEP 562)
_LAZY = ("control", "sim", "rolling", "spec", "batch", "cli")

__all__ = [
    # modules
    "chain",
    "closure",
    "cones",
    "contact",
    "errors",
    "forces",
    "grasp",
    "hand",
    "interop",
    "lie",
    "models",
    "planning",
    "quality",
    "subspaces",
    "surfaces",
    *_LAZY,
    # the model
    "Chain",
    "ContactCone",
    "ContactModel",
    "ConeStack",
    "Contact",
    "Finger",
    "Hand",
    "Object",
    "Grasp",
    "GraspStructure",
    "GraspState",
    "ForceClosure",
    "force_closure",
    # force allocation
    "ForceProblem",
    "ForceAllocator",
    "ForceSolution",
    # errors
    "GforceError",
    "ValidationError",
    "InfeasibleWrench",
    "SolverError",
    "SpecError",
]

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module = importlib.import_module(f".{name}", __name__)
        globals()[name] = module
        return module
    raise AttributeError(f"module 'gforce' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
