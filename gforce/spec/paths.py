"""Dotted field paths into a problem's data: ``object.pose.position[1]``, ``contacts[*].mu``.

A path is keys joined by dots, list indices in brackets; ``[*]`` stands for every
element of a list.  Sweeps and grasp planning name the fields they vary this way.

>>> parse_path("contacts[*].mu")
('contacts', '*', 'mu')
>>> data = {"contacts": [{"mu": 0.5}, {"mu": 0.5}], "object": {"mass": 1.0}}
>>> expand_path(data, parse_path("contacts[*].mu"))
[('contacts', 0, 'mu'), ('contacts', 1, 'mu')]
>>> set_value(data, ("contacts", 1, "mu"), 0.8)["contacts"][1]["mu"], data["contacts"][1]["mu"]
(0.8, 0.5)
"""

from __future__ import annotations

import copy
import re
from typing import Any

__all__ = ["PathError", "parse_path", "expand_path", "get_value", "set_value"]

_TOKEN = re.compile(r"\s*(?:\.?\s*([A-Za-z_][A-Za-z0-9_\-]*)|\[\s*(\*|-?\d+)\s*\])")

Path_ = tuple[str | int, ...]


class PathError(ValueError):
    """A path that cannot be read, or that names nothing in the data."""


def parse_path(text: str) -> tuple[str | int, ...]:
    """The components of a dotted path (keys as str, indices as int, ``'*'`` wildcards)."""
    s = text.strip()
    out: list[str | int] = []
    pos = 0
    while pos < len(s):
        m = _TOKEN.match(s, pos)
        if not m or m.end() == pos or (not out and s[pos] == "."):
            raise PathError(f"cannot read the path {text!r} at character {pos + 1} (keys "
                            "joined by dots, list indices in brackets: a.b[0].c, a[*].b)")
        key, idx = m.group(1), m.group(2)
        if key is not None:
            if out and s[pos:m.start(1)].strip() != ".":
                raise PathError(f"cannot read the path {text!r}: keys are joined by dots")
            out.append(key)
        else:
            out.append("*" if idx == "*" else int(idx))
        pos = m.end()
    if not out:
        raise PathError("an empty path")
    return tuple(out)


def expand_path(data: Any, path: Path_, *, create: bool = False) -> list[Path_]:
    """The concrete paths ``path`` names in ``data`` (wildcards expanded, negative indices
    resolved).  The last key may be absent from its mapping (it is then set); every
    other component must exist -- or, with ``create``, missing mapping keys stand for
    empty mappings (:func:`set_value` creates them)."""
    found: list[Path_] = [()]
    for depth, comp in enumerate(path):
        last = depth == len(path) - 1
        nxt: list[Path_] = []
        for p in found:
            try:
                node = get_value(data, p)
            except KeyError:
                node = {}                    # created on the way (create=True)
            if comp == "*":
                if not isinstance(node, list):
                    raise PathError(f"{_show(p)} is not a list, so [*] names nothing")
                nxt.extend(p + (i,) for i in range(len(node)))
            elif isinstance(comp, int):
                if not isinstance(node, list):
                    raise PathError(f"{_show(p)} is not a list, so [{comp}] names nothing")
                i = comp + len(node) if comp < 0 else comp
                if not 0 <= i < len(node):
                    raise PathError(f"{_show(p)} has {len(node)} entries, no [{comp}]")
                nxt.append(p + (i,))
            else:
                if not isinstance(node, dict):
                    raise PathError(f"{_show(p)} is not a mapping, so .{comp} names nothing")
                if comp not in node and not last and not create:
                    raise PathError(f"{_show(p + (comp,))} is not in the file")
                nxt.append(p + (comp,))
        found = nxt
    return found


def get_value(data: Any, path: Path_) -> Any:
    """The value at a concrete path (``KeyError``/``IndexError`` if absent)."""
    node = data
    for comp in path:
        node = node[comp]
    return node


def set_value(data: Any, path: Path_, value: Any) -> Any:
    """A deep copy of ``data`` with the value at the concrete ``path`` set to ``value``."""
    out = copy.deepcopy(data)
    node = out
    for comp in path[:-1]:
        if isinstance(node, dict) and comp not in node:
            node[comp] = {}
        node = node[comp]
    node[path[-1]] = copy.deepcopy(value)
    return out


def _show(p: Path_) -> str:
    from .issues import format_path

    return format_path(p) if p else "the file"
