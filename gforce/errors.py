"""gforce's exception hierarchy.

Every error gforce raises derives from :class:`GforceError`.  Errors caused by
bad input also derive from :class:`ValueError` (through
:class:`ValidationError`), so ``except ValueError`` keeps working for callers
that do not know gforce.  Each carries the name of the offending argument and,
where it applies, the index (joint, contact, row) and the value, so that the
message says *what* was wrong and *where*.

>>> try:
...     raise ShapeError("q", "expected shape (3,), got (2,)")
... except ValueError as e:
...     print(e)
q: expected shape (3,), got (2,)
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "GforceError",
    "ValidationError",
    "ShapeError",
    "NonFiniteError",
    "NotARigidTransform",
    "InvalidTwist",
    "ContactError",
    "SurfaceError",
    "SingularContactGeometry",
    "ZeroHandJacobian",
    "BackendError",
    "UnknownBackend",
    "BackendUnavailable",
    "CompilerUnavailable",
    "SolverError",
    "InfeasibleWrench",
    "SpecError",
    "spec_message",
]


class GforceError(Exception):
    """Root of every exception raised by gforce."""


class ValidationError(GforceError, ValueError):
    """Bad input: names the argument, and the index and value where they apply.

    Parameters
    ----------
    argument:
        Name of the offending argument or field (``"q"``, ``"normals"``).
    message:
        What was wrong.
    index:
        Joint, contact or row index the problem is at, if any.
    value:
        The offending value, if it is small enough to print.
    """

    def __init__(
        self,
        argument: str,
        message: str,
        *,
        index: int | None = None,
        value: Any = None,
    ) -> None:
        self.argument = argument
        self.index = index
        self.value = value
        where = argument if index is None else f"{argument}[{index}]"
        super().__init__(f"{where}: {message}")


class ShapeError(ValidationError):
    """An array argument has the wrong shape or length."""


class NonFiniteError(ValidationError):
    """An array argument holds NaN or infinity."""


class NotARigidTransform(ValidationError):
    """A 4x4 matrix is not in SE(3) (or a 3x3 matrix not in SO(3))."""


class InvalidTwist(ValidationError):
    """A joint twist is neither a unit revolute nor a unit prismatic twist."""


class ContactError(ValidationError):
    """A contact is ill-specified (normal, friction coefficient, location...)."""


class SurfaceError(ValidationError):
    """A surface is evaluated outside its charts or is ill-specified."""


class SingularContactGeometry(GforceError, ValueError):
    """Contact geometry where the thesis' equations need an invertible matrix
    (for example a singular relative curvature form in Theorem 3.1).

    ``index`` is the contact index where it is known.
    """

    def __init__(self, message: str, *, index: int | None = None) -> None:
        self.index = index
        super().__init__(message if index is None else f"contact {index}: {message}")


class ZeroHandJacobian(ValidationError):
    """The hand Jacobian ``J_h`` is zero where a measure divides by its size.

    The task-oriented measure ``mu_w`` (eq. 4.11), for one, divides by
    ``sigma_max(J_h)``.  ``argument`` names the Jacobian (``"J_h"``,
    ``"grasp.J_h"``), ``index`` the grasp in a batch, if any; ``reason`` says
    what needs it non-zero.

    >>> print(ZeroHandJacobian("grasp.J_h"))
    grasp.J_h: hand Jacobian is zero: mu_w (eq. 4.11) divides by sigma_max(J_h)
    """

    def __init__(self, argument: str = "J_h",
                 reason: str = "mu_w (eq. 4.11) divides by sigma_max(J_h)", *,
                 index: int | None = None, value: Any = None) -> None:
        self.reason = reason
        super().__init__(argument, f"hand Jacobian is zero: {reason}", index=index, value=value)


class BackendError(GforceError):
    """Base of solver-backend errors."""


class UnknownBackend(BackendError, ValueError):
    """A backend name that is not registered; the message lists the known ones."""


class BackendUnavailable(BackendError):
    """A registered backend whose optional dependency is not installed."""


class CompilerUnavailable(BackendUnavailable):
    """A code-generating backend found no working C compiler."""


class SolverError(BackendError):
    """A numerical solver failed; ``status`` holds the solver's own status."""

    def __init__(self, message: str, *, solver: str = "", status: Any = None) -> None:
        self.solver = solver
        self.status = status
        super().__init__(message)


class InfeasibleWrench(GforceError):
    """A wrench cannot be resisted by admissible contact forces.

    Attributes
    ----------
    wrench:
        The wrench that was asked for, shape (d,).
    certificate:
        Unit direction ``y`` (shape (d,)) such that ``y . w`` exceeds
        ``sup { y . G x : x admissible }`` (reported as ``support``); it proves
        infeasibility independently of the solver.
    support:
        ``sup { y . G x }`` over admissible forces (``-inf``... ``+inf``; a
        finite number or 0 for a cone).
    contacts:
        Indices of the contacts that constrain most (largest dual weight).
    problem:
        The problem object that was being solved, if any.
    """

    def __init__(
        self,
        message: str,
        *,
        wrench: Any = None,
        certificate: Any = None,
        support: float | None = None,
        contacts: tuple[int, ...] = (),
        problem: Any = None,
    ) -> None:
        self.wrench = wrench
        self.certificate = certificate
        self.support = support
        self.contacts = tuple(contacts)
        self.problem = problem
        super().__init__(message)


class SpecError(ValidationError):
    """A problem file is invalid: names the file, line, column and field.

    ``line`` and ``column`` are 1-based; the message reads
    ``file:line:column: field.path: message`` (the parts that are known).

    >>> print(SpecError("must be > 0 kg, got -1", file="p.yaml", line=3, column=7,
    ...                 field="object.mass"))
    p.yaml:3:7: object.mass: must be > 0 kg, got -1
    >>> print(SpecError("not found", file="p.yaml"))
    p.yaml: not found
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        column: int | None = None,
        field: str = "",
        value: Any = None,
    ) -> None:
        self.file = file
        self.line = line
        self.column = column
        self.field = field
        self.message = message
        ValueError.__init__(self, spec_message(message, file, line, column, field))
        self.argument = field
        self.index = None
        self.value = value


def spec_message(message: str, file: str | None = None, line: int | None = None,
                 column: int | None = None, field: str = "") -> str:
    """``file:line:column: field: message``, leaving out the parts not known (a
    column without a line, or a line without a file, is left out too).

    >>> spec_message("bad", "p.yaml", 2, None, "mu")
    'p.yaml:2: mu: bad'
    """
    loc = ""
    if file is not None:
        loc = file
        if line is not None:
            loc += f":{line}" + (f":{column}" if column is not None else "")
        loc += ": "
    return f"{loc}{field}: {message}" if field else f"{loc}{message}"
