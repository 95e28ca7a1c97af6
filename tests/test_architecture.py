"""The dependency rules of ``docs/architecture.md``, checked on the imports of every module.

The imports are read with :mod:`ast`, never by importing anything, so a room that
does not exist yet (``gforce.spec``, ``gforce.batch``, ``gforce.cli``, ...) is
checked the moment its first file appears.  What counts as an import:

* every ``import`` / ``from ... import`` statement anywhere in a module -- at
  top level, inside functions and methods, under ``if TYPE_CHECKING:``;
* ``importlib.import_module("gforce.x")`` and ``__import__("gforce.x")`` with a
  literal name;
* relative imports, resolved against the importing module's package
  (``from . import x``, ``from ..sim import plant``);
* ``from gforce import x`` / ``from .. import x`` is an import of the module
  ``gforce.x`` when such a module (or a room named in the rules) exists, and
  otherwise an import from the package face (``gforce/__init__.py``).

A module breaks a rule if it reaches a forbidden room directly or through other
gforce modules (the chain is reported).  The implicit import of parent packages
(``import gforce.cones`` runs ``gforce/__init__.py`` first) does not count:
the rules are about what a module names.  A module outside every room named in
the rules counts as part of the mathematics core, the most restricted layer.

The rule table below is the one place the rules live in code; a test keeps it
equal to the table in ``docs/architecture.md``.
"""

from __future__ import annotations

import ast
import re
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "gforce"
FACE = PACKAGE  # the package face: the namespace of gforce/__init__.py
DOC = ROOT / "docs" / "architecture.md"

# --------------------------------------------------------------------------- #
# The rule table (mirrors docs/architecture.md, "Dependency rules")           #
# --------------------------------------------------------------------------- #

# The rooms above the mathematics core.  Everything else in gforce -- named or
# not, existing or future -- is core, except the face and ``gforce.__main__``.
APPLICATION = ("gforce.control", "gforce.sim", "gforce.spec", "gforce.batch", "gforce.cli")
NOT_CORE = (*APPLICATION, "gforce.__main__")
GRASP_ROOM = ("gforce.grasp", "gforce.closure")


@dataclass(frozen=True)
class Rule:
    """``sources`` (rooms; None = the core) never import ``forbidden`` (rooms).

    A room ``gforce.x`` holds the module ``gforce.x`` and everything below it;
    the room ``gforce`` (:data:`FACE`) holds only the package face itself.
    """

    name: str
    sources: tuple[str, ...] | None
    forbidden: tuple[str, ...]
    why: str


RULES = (
    Rule("core", None, APPLICATION,
         "the mathematics runs without controllers, simulator, problem files or command line"),
    Rule("control", ("gforce.control",),
         ("gforce.sim", "gforce.spec", "gforce.batch", "gforce.cli"),
         "control laws run on a real robot: the simulator is never inside them"),
    Rule("forces", ("gforce.forces",), (*GRASP_ROOM, FACE),
         "force allocation sits below the grasp model (grasp builds on forces, not the reverse)"),
)

# Imports that break a rule today, each with its reason.  They are left out of
# the graph (so they do not hide or cause other reports); a separate test fails
# once one no longer occurs, so the list cannot go stale.
KNOWN_VIOLATIONS: dict[tuple[str, str], str] = {}


# --------------------------------------------------------------------------- #
# The checker                                                                 #
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class Source:
    """One module's text: ``name`` (dotted), whether it is a package ``__init__``."""

    name: str
    text: str
    is_package: bool = False
    path: str = ""


@dataclass(frozen=True)
class Import:
    target: str   # dotted module name (a gforce module, or the face)
    line: int


@dataclass(frozen=True)
class Violation:
    rule: str
    module: str
    chain: tuple[tuple[str, int], ...]   # (module, line of its import) ... up to the target
    target: str

    def __str__(self) -> str:
        hops = " -> ".join(f"{m} (line {ln})" for m, ln in self.chain)
        return f"[{self.rule}] {hops} -> {self.target}"


def in_room(module: str, room: str) -> bool:
    """True if ``module`` belongs to ``room`` (the face room holds only the face)."""
    if room == FACE:
        return module == FACE
    return module == room or module.startswith(room + ".")


def is_core(module: str) -> bool:
    return module != FACE and not any(in_room(module, r) for r in NOT_CORE)


def resolve_relative(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute name of ``from <level dots><name> import ...`` inside ``module``."""
    parts = module.split(".") if is_package else module.split(".")[:-1]
    if level > len(parts):
        raise ValueError(f"{module}: relative import beyond the top-level package "
                         f"(level {level}, name {name!r})")
    base = parts[: len(parts) - level + 1]
    return ".".join(base + ([name] if name else []))


def _ours(name: str) -> bool:
    return name == PACKAGE or name.startswith(PACKAGE + ".")


def _literal_import_call(node: ast.Call) -> str | None:
    """``importlib.import_module("x")`` / ``import_module("x")`` / ``__import__("x")``."""
    f = node.func
    called = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    if called not in {"import_module", "__import__"} or not node.args:
        return None
    arg = node.args[0]
    if not (isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
        return None
    name = arg.value
    if name.startswith("."):  # relative: needs a literal package= argument
        pkg = next((k.value for k in node.keywords if k.arg == "package"), None)
        if not (isinstance(pkg, ast.Constant) and isinstance(pkg.value, str)):
            return None
        level = len(name) - len(name.lstrip("."))
        return resolve_relative(pkg.value, True, level, name.lstrip(".") or None)
    return name


def imports_of(src: Source, known: Iterable[str]) -> list[Import]:
    """Every gforce module ``src`` names in an import, with the line it does so."""
    known = set(known) | {r for rule in RULES for r in (*(rule.sources or ()), *rule.forbidden)}
    tree = ast.parse(src.text, filename=src.path or src.name)
    found: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [Import(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = resolve_relative(src.name, src.is_package, node.level, node.module)
            else:
                base = node.module or ""
            for a in node.names:
                sub = f"{base}.{a.name}"
                found.append(Import(sub if a.name != "*" and sub in known else base, node.lineno))
        elif isinstance(node, ast.Call):
            name = _literal_import_call(node)
            if name:
                found.append(Import(name, node.lineno))
    return [i for i in found if _ours(i.target)]


def import_graph(sources: Mapping[str, Source],
                 ignore: Iterable[tuple[str, str]] = ()) -> dict[str, list[Import]]:
    """Module -> its imports of gforce modules, without the ``ignore``d edges."""
    ignore = set(ignore)
    graph = {}
    for name, src in sources.items():
        graph[name] = [i for i in imports_of(src, sources) if (name, i.target) not in ignore
                       and i.target != name]
    return graph


def violations(sources: Mapping[str, Source],
               ignore: Iterable[tuple[str, str]] = ()) -> list[Violation]:
    """Every (rule, module, forbidden target) reached, with the shortest import chain."""
    graph = import_graph(sources, ignore)
    found = []
    for rule in RULES:
        for start in sorted(graph):
            applies = is_core(start) if rule.sources is None else any(
                in_room(start, r) for r in rule.sources)
            if not applies:
                continue
            # breadth first: the shortest chain to each module reached from start
            seen = {start: ()}
            queue = deque([start])
            while queue:
                here = queue.popleft()
                for imp in graph.get(here, ()):
                    if imp.target in seen:
                        continue
                    chain = (*seen[here], (here, imp.line))
                    seen[imp.target] = chain
                    if any(in_room(imp.target, f) for f in rule.forbidden):
                        found.append(Violation(rule.name, start, chain, imp.target))
                        continue   # report the forbidden room, do not walk through it
                    queue.append(imp.target)
    return found


def discover(root: Path = ROOT) -> dict[str, Source]:
    """Every Python module of the package under ``root`` (files are read, never imported)."""
    sources = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        parts = list(rel.parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        name = ".".join(parts)
        sources[name] = Source(name, path.read_text(encoding="utf-8"), is_package,
                               str(path.relative_to(root)))
    return sources


# --------------------------------------------------------------------------- #
# The repository obeys the rules                                              #
# --------------------------------------------------------------------------- #


@pytest.fixture(scope="module")
def tree() -> dict[str, Source]:
    return discover()


def test_the_scan_sees_the_package(tree):
    """Not vacuous: the core rooms are found and their imports are read."""
    for name in ("gforce", "gforce.errors", "gforce.cones", "gforce.grasp", "gforce.forces",
                 "gforce.forces.allocator"):
        assert name in tree, f"{name} not found under {ROOT / PACKAGE}"
    assert tree["gforce.forces"].is_package and not tree["gforce.cones"].is_package
    graph = import_graph(tree)
    assert sum(len(v) for v in graph.values()) > 3 * len(graph) // 2
    assert any(i.target == "gforce.errors" for i in graph["gforce.forces.allocator"])
    assert any(in_room(i.target, "gforce.forces") for m in graph for i in graph[m]
               if any(in_room(m, r) for r in GRASP_ROOM)), \
        "the grasp room builds on gforce.forces (Grasp.resist): a function-level import was missed"


def test_the_dependency_rules_hold(tree):
    found = violations(tree, ignore=KNOWN_VIOLATIONS)
    assert not found, ("imports that break the rules of docs/architecture.md:\n"
                       + "\n".join(map(str, found)))


def test_known_violations_are_still_real(tree):
    """Each listed exception still occurs; once fixed, its entry must go."""
    graph = import_graph(tree)
    for (module, target), why in KNOWN_VIOLATIONS.items():
        assert any(i.target == target for i in graph.get(module, ())), (
            f"{module} no longer imports {target} ({why}): remove it from KNOWN_VIOLATIONS "
            "and from docs/architecture.md")


# --------------------------------------------------------------------------- #
# The rule table is the one in docs/architecture.md                           #
# --------------------------------------------------------------------------- #


def _doc_rows() -> dict[str, list[str]]:
    """The rule table of the doc's "Dependency rules" section: name -> [applies, never]."""
    text = DOC.read_text(encoding="utf-8")
    assert "## Dependency rules" in text, f"{DOC.name} has no 'Dependency rules' section"
    section = text.split("## Dependency rules", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        m = re.match(r"\|\s*`(\w+)`\s*\|(.*)\|(.*)\|\s*$", line)
        if m:
            rows[m.group(1)] = [m.group(2), m.group(3)]
    return rows


def _names(cell: str) -> set[str]:
    return set(re.findall(r"`([\w.]+)`", cell))


def test_rule_table_matches_the_docs():
    rows = _doc_rows()
    assert set(rows) >= {r.name for r in RULES}, f"rules missing from {DOC.name}"
    for rule in RULES:
        applies, never = rows[rule.name]
        assert _names(never) == set(rule.forbidden), (rule.name, never)
        if rule.sources is not None:
            assert _names(applies) == set(rule.sources), (rule.name, applies)
        else:
            assert set(NOT_CORE) <= _names(applies), (rule.name, applies)


def test_known_violations_are_documented():
    text = DOC.read_text(encoding="utf-8")
    section = text.split("### Known exceptions", 1)
    assert len(section) == 2, f"{DOC.name} has no 'Known exceptions' section"
    for module, _ in KNOWN_VIOLATIONS:
        assert f"`{module}`" in section[1], module


def _test_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef | ast.ClassDef)}


def test_docs_name_tests_that_exist():
    """Every ``test_x.py::name`` in docs/ (a bare ``::name`` continues the last file
    named) is a test or fixture defined at the top level of ``tests/test_x.py``."""
    ref = re.compile(r"(test_\w+\.py)?::(\w+)")
    missing, seen = [], 0
    for doc in sorted((ROOT / "docs").glob("*.md")):
        current = None
        for lineno, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1):
            for m in ref.finditer(line):
                current = m.group(1) or current
                assert current, f"{doc.name}:{lineno}: '::{m.group(2)}' names no test file"
                path = ROOT / "tests" / current
                seen += 1
                if not path.is_file() or m.group(2) not in _test_names(path):
                    missing.append(f"{doc.name}:{lineno}: {current}::{m.group(2)}")
    assert seen > 20, "the errata's test references were not found"
    assert not missing, "docs name tests that do not exist:\n" + "\n".join(missing)


# --------------------------------------------------------------------------- #
# The checker itself, on synthetic modules                                    #
# --------------------------------------------------------------------------- #


def _tree(**modules: str) -> dict[str, Source]:
    """Synthetic sources: ``gforce__forces__problem="..."`` is the module
    ``gforce.forces.problem``; a key ending in ``__init`` is a package's ``__init__``."""
    out = {}
    for key, text in modules.items():
        is_package = key.endswith("__init")
        name = key.removesuffix("__init").replace("__", ".")
        out[name] = Source(name, text, is_package)
    out.setdefault(FACE, Source(FACE, "", True))
    return out


VIOLATING = {
    "core imports the simulator (relative)": (
        _tree(gforce__grasp="from .sim import plant\n", gforce__sim__init="",
              gforce__sim__plant=""),
        ("core", "gforce.grasp", "gforce.sim.plant")),
    "core imports a future room inside a function": (
        _tree(gforce__quality__pm="def f():\n    import gforce.spec.schema\n"),
        ("core", "gforce.quality.pm", "gforce.spec.schema")),
    "core imports control under TYPE_CHECKING": (
        _tree(gforce__quality__pm=("from typing import TYPE_CHECKING\n"
                                   "if TYPE_CHECKING:\n    from ..control import state\n")),
        ("core", "gforce.quality.pm", "gforce.control")),
    "core imports the command line by importlib": (
        _tree(gforce__planning="import importlib\nimportlib.import_module('gforce.cli')\n"),
        ("core", "gforce.planning", "gforce.cli")),
    "an unlisted room counts as core": (
        _tree(gforce__newroom="from . import batch\n"),
        ("core", "gforce.newroom", "gforce.batch")),
    "core reaches the simulator through another module": (
        _tree(gforce__cones="from . import models\n",
              gforce__models="from .sim import plant\n", gforce__sim__plant=""),
        ("core", "gforce.cones", "gforce.sim.plant")),
    "control imports the simulator": (
        _tree(gforce__control__laws="from ..sim.plant import Plant\n", gforce__sim__plant=""),
        ("control", "gforce.control.laws", "gforce.sim.plant")),
    "control imports the simulator as a name of the face": (
        _tree(gforce__control__laws="from .. import sim\n"),
        ("control", "gforce.control.laws", "gforce.sim")),
    "control reaches the simulator through the face": (
        _tree(gforce__control__laws="from gforce import simulate\n",
              gforce__init="from .sim import simulate\n", gforce__sim__init=""),
        ("control", "gforce.control.laws", "gforce.sim")),
    "forces imports grasp": (
        _tree(gforce__forces__problem="from ..grasp import Grasp\n", gforce__grasp=""),
        ("forces", "gforce.forces.problem", "gforce.grasp")),
    "forces imports force closure": (
        _tree(gforce__forces__certificate="def f():\n    from gforce.closure import x\n",
              gforce__closure=""),
        ("forces", "gforce.forces.certificate", "gforce.closure")),
    "forces imports a name of the face": (
        _tree(gforce__forces__problem="from .. import Grasp\n"),
        ("forces", "gforce.forces.problem", "gforce")),
    "forces imports the face absolutely": (
        _tree(gforce__forces__problem="from gforce import __version__\n"),
        ("forces", "gforce.forces.problem", "gforce")),
    "forces imports the face by name": (
        _tree(gforce__forces__problem="import gforce\n"),
        ("forces", "gforce.forces.problem", "gforce")),
    "a backend sub-package reaches up three levels": (
        _tree(gforce__forces__backends__fast="from ... import grasp\n", gforce__grasp=""),
        ("forces", "gforce.forces.backends.fast", "gforce.grasp")),
    "forces imports grasp by importlib with a package": (
        _tree(gforce__forces__allocator=(
            "import importlib\nimportlib.import_module('..grasp', package='gforce.forces')\n"),
              gforce__grasp=""),
        ("forces", "gforce.forces.allocator", "gforce.grasp")),
}


@pytest.mark.parametrize("case", VIOLATING, ids=list(VIOLATING))
def test_checker_reports_a_violating_snippet(case):
    sources, (rule, module, target) = VIOLATING[case]
    found = violations(sources)
    assert any((v.rule, v.module, v.target) == (rule, module, target) for v in found), found


CLEAN = {
    "forces imports sibling core modules": _tree(
        gforce__forces__problem=("from ..cones import ContactCone\nfrom .. import cones, errors\n"
                                 "from .. import _validate\nimport gforce.cones\n"
                                 "from . import layout\nfrom .layout import X\n"),
        gforce__cones="", gforce__errors="", gforce___validate="", gforce__forces__layout="",
        gforce__forces__init="from .problem import ForceProblem\n"),
    "grasp builds on forces": _tree(
        gforce__grasp="def resist():\n    from .forces import ForceProblem\n",
        gforce__forces__init=""),
    "control builds on the core": _tree(
        gforce__control__coordinated=("from ..forces import ForceAllocator\n"
                                      "from ..grasp import Grasp\nfrom .. import lie\n"),
        gforce__forces__init="", gforce__grasp="", gforce__lie=""),
    "the simulator drives controllers": _tree(
        gforce__sim__plant="from ..control import state\nfrom .. import lie\n",
        gforce__control__state="", gforce__lie=""),
    "problem files build simulations": _tree(
        gforce__spec__schema="from ..sim import simulate\nfrom ..control import Controller\n"),
    "the face exports everything": _tree(
        gforce__init="from .control import CoordinatedController\nfrom .sim import simulate\n"),
    "imports in strings are not imports": _tree(
        gforce__grasp='"""\n>>> from gforce.sim import simulate\n"""\nx = "import gforce.cli"\n'),
    "non-literal importlib names are not followed": _tree(
        gforce__forces__allocator="import importlib\nname = 'x'\nimportlib.import_module(name)\n"),
}


@pytest.mark.parametrize("case", CLEAN, ids=list(CLEAN))
def test_checker_passes_a_clean_snippet(case):
    assert violations(CLEAN[case]) == []


def test_chain_and_ignore():
    """A violation reports its import chain; an ignored edge removes it."""
    sources = _tree(gforce__forces__problem="def f():\n    from .. import models\n",
                    gforce__models="x = 1\nfrom .grasp import Grasp\n", gforce__grasp="")
    (v,) = violations(sources)
    assert (v.rule, v.target) == ("forces", "gforce.grasp")
    assert v.chain == (("gforce.forces.problem", 2), ("gforce.models", 2))
    assert str(v) == ("[forces] gforce.forces.problem (line 2) -> gforce.models (line 2) "
                      "-> gforce.grasp")
    assert violations(sources, ignore={("gforce.models", "gforce.grasp")}) == []
    # a forbidden room is reported once, not walked through
    sources = _tree(gforce__forces__codegen="def key():\n    from .. import __version__\n",
                    gforce__init="from .grasp import Grasp\n", gforce__grasp="")
    assert [(v.target, v.chain) for v in violations(sources)] == [
        (FACE, (("gforce.forces.codegen", 2),))]
    assert violations(sources, ignore={("gforce.forces.codegen", FACE)}) == []


@pytest.mark.parametrize("module, is_package, level, name, want", [
    ("gforce.grasp", False, 1, "cones", "gforce.cones"),
    ("gforce.grasp", False, 1, None, "gforce"),
    ("gforce.forces", True, 1, "problem", "gforce.forces.problem"),
    ("gforce.forces", True, 2, None, "gforce"),
    ("gforce.forces.problem", False, 2, "cones", "gforce.cones"),
    ("gforce.forces.backends.fast", False, 3, None, "gforce"),
])
def test_resolve_relative(module, is_package, level, name, want):
    assert resolve_relative(module, is_package, level, name) == want


def test_resolve_relative_beyond_the_top():
    with pytest.raises(ValueError, match="beyond the top-level package"):
        resolve_relative("gforce.grasp", False, 2, None)
