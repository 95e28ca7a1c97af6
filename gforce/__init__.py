"""gforce: mechanics, planning and control of multi-fingered robot hands.

After Z. Li, *Kinematics, Planning and Control of Dextrous Robot Hands*
(UCB/ERL M89/127, 1989).  Conventions: ``docs/conventions.md``.
"""

from __future__ import annotations

from . import chain, cones, contact, errors, grasp, interop, lie, models, surfaces
from .chain import Chain
from .cones import ContactCone, ContactModel
from .errors import (
    GforceError,
    InfeasibleWrench,
    SolverError,
    ValidationError,
)
from .grasp import Contact, Finger, Grasp, Hand, Object

__all__ = [
    "chain",
    "cones",
    "contact",
    "errors",
    "grasp",
    "interop",
    "lie",
    "models",
    "surfaces",
    "Chain",
    "ContactCone",
    "ContactModel",
    "Contact",
    "Finger",
    "Grasp",
    "Hand",
    "Object",
    "GforceError",
    "ValidationError",
    "InfeasibleWrench",
    "SolverError",
]

__version__ = "0.1.0"
