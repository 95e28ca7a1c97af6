"""Safe YAML loading that remembers where every value came from.

:func:`parse_yaml` reads a problem file with PyYAML's **safe** loader only
(``yaml.compose`` with :class:`yaml.SafeLoader`: no Python tags, no object
construction) and turns the node tree into plain data -- dicts, lists, str,
int, float, bool, None -- together with the position (1-based line and
column) of every key and every value, so that a validation error deep inside
the data can be reported as ``file:line:column``.

Merge keys (``<<: *anchor``) are expanded, the keys given beside them winning.
Rejected, each with its position: YAML syntax errors, tags other than the
standard scalar ones, non-string or duplicate mapping keys, recursive
aliases, documents that expand to more than ``max_nodes`` values (alias
bombs), more than one document, and an empty file.

>>> doc = parse_yaml("object:\\n  mass: 2.0\\n  pose: {position: [0, 0, 1]}\\n", "p.yaml")
>>> doc.data["object"]["mass"]
2.0
>>> doc.value_mark(("object", "pose", "position", 2)), doc.key_mark(("object", "mass"))
((3, 27), (2, 3))
>>> try:
...     parse_yaml("a: [1, 2\\n", "bad.yaml")
... except SpecErrors as e:
...     print(e)
bad.yaml:1:9: yaml: expected ',' or ']', but got '<stream end>' (while parsing a flow sequence)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml

from .issues import SpecErrors, SpecIssue

__all__ = ["Document", "parse_yaml", "read_document"]

Path_ = tuple[str | int, ...]
Mark = tuple[int, int]

_SCALAR_TAGS = {
    "tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool", "tag:yaml.org,2002:null",
}
_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"


@dataclass
class Document:
    """A parsed problem file: ``data`` and the position of each value and key.

    ``values[path]`` is the ``(line, column)`` (1-based) where the value at
    ``path`` starts; ``keys[path]`` where its mapping key starts (mapping
    entries only).  ``file`` is the name used in messages.
    """

    file: str
    data: Any
    values: dict[Path_, Mark] = field(default_factory=dict)
    keys: dict[Path_, Mark] = field(default_factory=dict)

    def value_mark(self, path: Sequence[str | int]) -> Mark:
        """Position of the value at ``path``, or of its nearest existing ancestor."""
        p = tuple(path)
        while p and p not in self.values:
            p = p[:-1]
        return self.values.get(p, (1, 1))

    def key_mark(self, path: Sequence[str | int]) -> Mark:
        """Position of the key of the mapping entry at ``path`` (else its value's)."""
        p = tuple(path)
        return self.keys[p] if p in self.keys else self.value_mark(p)

    def has(self, path: Sequence[str | int]) -> bool:
        """True if ``path`` names a value of the document."""
        return tuple(path) in self.values

    def issue(self, path: Sequence[str | int], message: str, *, at_key: bool = False,
              shown: str | None = None) -> SpecIssue:
        """A :class:`SpecIssue` located at ``path`` (its key with ``at_key``)."""
        from .issues import format_path

        line, col = self.key_mark(path) if at_key else self.value_mark(path)
        return SpecIssue(self.file, line, col, shown if shown is not None else format_path(path),
                         message)


def _pos(mark: Any) -> Mark:
    return (int(mark.line) + 1, int(mark.column) + 1)


class _Builder:
    """Walks a composed node tree into plain data, recording positions."""

    def __init__(self, file: str, max_nodes: int) -> None:
        self.file = file
        self.max_nodes = max_nodes
        self.count = 0
        self.doc = Document(file, None)
        self.issues: list[SpecIssue] = []
        self.constructor = yaml.constructor.SafeConstructor()

    def fail(self, node: Any, path: Path_, message: str) -> None:
        from .issues import format_path

        line, col = _pos(node.start_mark)
        self.issues.append(SpecIssue(self.file, line, col, format_path(path), message))

    def build(self, node: Any, path: Path_, active: frozenset[int]) -> Any:
        self.count += 1
        if self.count > self.max_nodes:
            raise _TooBig(node)
        self.doc.values[path] = _pos(node.start_mark)
        if isinstance(node, yaml.ScalarNode):
            if node.tag not in _SCALAR_TAGS:
                self.fail(node, path, f"unsupported YAML tag {node.tag!r} (plain values only)")
                return None
            try:
                return self.constructor.construct_object(node, deep=True)
            except (yaml.YAMLError, ValueError, TypeError) as exc:
                self.fail(node, path, f"cannot read the value {node.value!r} ({exc})")
                return None
        if id(node) in active:
            self.fail(node, path, "recursive alias (a value that contains itself)")
            return None
        inner = active | {id(node)}
        if isinstance(node, yaml.SequenceNode):
            if node.tag != _SEQ_TAG:
                self.fail(node, path, f"unsupported YAML tag {node.tag!r} (plain lists only)")
                return None
            return [self.build(item, path + (i,), inner) for i, item in enumerate(node.value)]
        if isinstance(node, yaml.MappingNode):
            if node.tag != _MAP_TAG:
                self.fail(node, path, f"unsupported YAML tag {node.tag!r} (plain mappings only)")
                return None
            out: dict[str, Any] = {}
            for knode, vnode in node.value:      # '<<: *base' first: the keys given win
                if knode.tag != "tag:yaml.org,2002:merge":
                    continue
                sources = vnode.value if isinstance(vnode, yaml.SequenceNode) else [vnode]
                for src in sources:
                    if not isinstance(src, yaml.MappingNode) or id(src) in inner:
                        self.fail(knode, path, "a merge key ('<<') takes a mapping or a list "
                                  "of mappings")
                        continue
                    merged = self.build(src, path, inner)
                    if isinstance(merged, dict):
                        for key, value in merged.items():
                            out.setdefault(key, value)
            self.doc.values[path] = _pos(node.start_mark)
            given: set[str] = set()
            for knode, vnode in node.value:
                if knode.tag == "tag:yaml.org,2002:merge":
                    continue
                if not (isinstance(knode, yaml.ScalarNode)
                        and knode.tag == "tag:yaml.org,2002:str"):
                    shown = knode.value if isinstance(knode, yaml.ScalarNode) else "a collection"
                    self.fail(knode, path, f"mapping keys must be plain names, got {shown!r}")
                    continue
                key = str(knode.value)
                if key in given:
                    self.fail(knode, path + (key,), f"duplicate key {key!r} (first at line "
                              f"{self.doc.keys[path + (key,)][0]})")
                    continue
                given.add(key)
                if key in out:                   # a merged key given here: its own marks
                    sub = path + (key,)
                    for stale in [p for p in self.doc.values if p[:len(sub)] == sub]:
                        del self.doc.values[stale]
                self.doc.keys[path + (key,)] = _pos(knode.start_mark)
                out[key] = self.build(vnode, path + (key,), inner)
            return out
        self.fail(node, path, f"unsupported YAML node {type(node).__name__}")
        return None


class _TooBig(Exception):
    def __init__(self, node: Any) -> None:
        self.node = node


def parse_yaml(text: str, file: str = "<string>", *, max_nodes: int = 200_000) -> Document:
    """Parse ``text`` safely into a :class:`Document`; raise :class:`SpecErrors` listing
    every problem found (a syntax error stops the parse at its position)."""
    try:
        nodes = list(yaml.compose_all(text, Loader=yaml.SafeLoader))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = _pos(mark) if mark is not None else (1, 1)
        lines = text.splitlines() or [""]
        if line > len(lines):               # the end of the stream: the end of the last line
            line, col = len(lines), len(lines[-1]) + 1
        msg = exc.problem or exc.context or "invalid YAML"
        if exc.context and exc.problem:
            msg = f"{exc.problem} ({exc.context})"
        raise SpecErrors([SpecIssue(file, line, col, "yaml", msg)]) from None
    except yaml.YAMLError as exc:
        raise SpecErrors([SpecIssue(file, 1, 1, "yaml", str(exc).splitlines()[0])]) from None
    except RecursionError:
        raise SpecErrors([SpecIssue(file, 1, 1, "yaml", "nesting too deep")]) from None
    if not nodes:
        raise SpecErrors([SpecIssue(file, 1, 1, "(file)", "the file is empty (expected a "
                                    "mapping of problem fields)")])
    if len(nodes) > 1:
        line, col = _pos(nodes[1].start_mark)
        raise SpecErrors([SpecIssue(file, line, col, "yaml", "more than one YAML document "
                                    "('---'); a problem file holds one")])
    b = _Builder(file, max_nodes)
    try:
        data = b.build(nodes[0], (), frozenset())
    except _TooBig as big:
        line, col = _pos(big.node.start_mark)
        raise SpecErrors([SpecIssue(file, line, col, "yaml", f"the document expands to more "
                                    f"than {max_nodes} values (aliases?)")]) from None
    except RecursionError:
        raise SpecErrors([SpecIssue(file, 1, 1, "yaml", "nesting too deep")]) from None
    if b.issues:
        raise SpecErrors(b.issues)
    b.doc.data = data
    return b.doc


def read_document(path: str, shown: str | None = None) -> Document:
    """Read and parse the file at ``path`` (UTF-8); ``shown`` is its name in messages."""
    name = shown if shown is not None else str(path)
    try:
        raw = open(path, "rb").read()  # noqa: SIM115 - closed by refcount at once
    except OSError as exc:
        raise SpecErrors([SpecIssue(name, 1, 1, "(file)", f"cannot read the file "
                                    f"({exc.strerror or exc})")]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise SpecErrors([SpecIssue(name, line, col, "(file)", "not UTF-8 text")]) from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise SpecErrors([SpecIssue(name, line, 1, "(file)", "binary data (a NUL byte) in a "
                                    "YAML file")])
    return parse_yaml(text, name)
