"""What is wrong with a problem file, and where: :class:`SpecIssue`, :class:`SpecErrors`.

Every problem found in a file is one :class:`SpecIssue` -- file, line and column
(1-based), the dotted field path (``hand.fingers[0].planar.lengths[1]``) and a
message -- and a file's issues are raised together as one :class:`SpecErrors`,
which prints them one a line as ``file:line:column: field.path: message``.

>>> e = SpecErrors([SpecIssue("p.yaml", 3, 7, "object.mass", "must be > 0 kg, got -1")])
>>> print(e)
p.yaml:3:7: object.mass: must be > 0 kg, got -1
>>> isinstance(e, ValueError), e.issues[0].line
(True, 3)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from ..errors import SpecError, spec_message

__all__ = ["SpecIssue", "SpecErrors", "format_path"]


def format_path(path: Sequence[str | int]) -> str:
    """A data path as users read it: keys joined by dots, list indices in brackets.

    >>> format_path(("hand", "fingers", 0, "lengths", 1))
    'hand.fingers[0].lengths[1]'
    >>> format_path(())
    '(file)'
    >>> format_path(("sweep", "my key"))
    'sweep["my key"]'
    """
    import json
    import re

    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        elif re.fullmatch(r"[A-Za-z_][A-Za-z0-9_\-]*", str(p)):
            out += ("." if out else "") + str(p)
        else:
            out += f"[{json.dumps(str(p))}]"
    return out or "(file)"


@dataclass(frozen=True)
class SpecIssue:
    """One problem in a problem file: where (``file``, 1-based ``line`` and ``column``,
    the ``field`` path) and what (``message``)."""

    file: str
    line: int
    column: int
    field: str
    message: str

    def __str__(self) -> str:
        return spec_message(self.message, self.file, self.line, self.column, self.field)


class SpecErrors(SpecError):
    """All the problems of one file at once (a :class:`~gforce.errors.SpecError`).

    ``issues`` is the list of :class:`SpecIssue`, sorted by position; ``str()``
    prints one a line.  ``file``, ``line``, ``column`` and ``field`` are the first issue's.
    """

    def __init__(self, issues: Iterable[SpecIssue]) -> None:
        found = sorted(set(issues), key=lambda i: (i.file, i.line, i.column, i.field, i.message))
        if not found:
            raise ValueError("SpecErrors needs at least one issue")
        self.issues: list[SpecIssue] = found
        first = found[0]
        super().__init__(first.message, file=first.file, line=first.line,
                         column=first.column, field=first.field)
        self.args = ("\n".join(str(i) for i in found),)

    def __str__(self) -> str:
        return "\n".join(str(i) for i in self.issues)
