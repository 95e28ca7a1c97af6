"""The root of a problem file, :class:`Problem`, and its validation against a document.

A problem file holds one grasp -- ``hand`` (optional: without one the contacts
alone make an analysis grasp with ``J_h = I``), ``object``, ``contacts``,
``configuration`` -- the named ``tasks``, the ``analyses`` to run, an optional
``sweep`` that turns the file into many jobs, and ``outputs`` (which files to
write besides ``result.json``).

:func:`validate_data` checks the data of a parsed :class:`~gforce.spec.loader.Document`
in two passes and reports **every** problem at once as
:class:`~gforce.spec.issues.SpecErrors`: the schema (types, ranges, unknown and
missing keys, poses that are not rigid transforms, ...), then the relations
between sections (one contact per finger, planar sizes, task names and
dimensions, ``q``'s length, sweep and planning paths).
"""

from __future__ import annotations

import difflib
from typing import Annotated, Any, Literal

from pydantic import Field
from pydantic import ValidationError as PydanticValidationError

from .analyses import (
    AllocateAnalysis,
    Analysis,
    PlanGraspAnalysis,
    QualityAnalysis,
    SimulateAnalysis,
)
from .body import Configuration, ContactSpec, ObjectSpec
from .hand import HandSpec
from .issues import SpecErrors, SpecIssue, format_path
from .loader import Document
from .paths import PathError, expand_path, get_value, parse_path
from .rolling import ChowAnalysis, RollingPlanAnalysis, RollingSpec
from .simulation import ControllerSpec, SimulationSpec, Trajectory
from .sweep import Sweep
from .tasks import TaskSpec
from .types import Spec

__all__ = ["Outputs", "Problem", "validate_data", "pydantic_issues", "relation_issues"]

Path_ = tuple[str | int, ...]


class Outputs(Spec):
    """Which files a run writes besides ``result.json``: CSV time series, PNG plots and
    (simulations) an animated GIF."""

    csv: bool = True
    plots: bool = True
    animation: bool = True


class Problem(Spec):
    """A problem file (module docstring)."""

    gforce: Literal[1] = Field(1, description="format version of the problem file")
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")] | None = None
    description: str = ""
    hand: HandSpec | None = None
    object: ObjectSpec
    contacts: Annotated[list[ContactSpec], Field(min_length=1)]
    configuration: Configuration = Field(default_factory=Configuration)
    tasks: dict[str, TaskSpec] = Field(default_factory=dict)
    trajectories: dict[str, Trajectory] = Field(default_factory=dict)
    controllers: dict[str, ControllerSpec] = Field(default_factory=dict)
    simulation: SimulationSpec | None = None
    rolling: RollingSpec | None = None
    analyses: Annotated[list[Analysis], Field(min_length=1)]
    sweep: Sweep | None = None
    outputs: Outputs = Field(default_factory=Outputs)

    @property
    def planar(self) -> bool:
        """True for a planar problem (wrenches ``(f_x, f_y, m_z)``)."""
        return self.object.planar

    @property
    def d(self) -> int:
        """Wrench and twist dimension: 3 planar, 6 spatial."""
        return 3 if self.planar else 6


# --------------------------------------------------------------------------- #
# Pass 1: the schema                                                           #
# --------------------------------------------------------------------------- #

def _field_names() -> set[str]:
    names: set[str] = set()
    stack: list[type] = [Spec]
    while stack:
        cls = stack.pop()
        names.update(getattr(cls, "model_fields", {}))
        stack.extend(cls.__subclasses__())
    return names


def _data_path(data: Any, loc: tuple[Any, ...]) -> tuple[Path_, Path_]:
    """``(shown, found)``: the loc without pydantic's union tags, and its longest prefix
    that exists in ``data``."""
    shown: list[str | int] = []
    found: list[str | int] = []
    node = data
    exists = True
    for comp in loc:
        if exists and isinstance(node, dict) and isinstance(comp, str) and comp in node:
            node = node[comp]
            shown.append(comp)
            found.append(comp)
        elif exists and isinstance(node, list) and isinstance(comp, int) and \
                0 <= comp < len(node):
            node = node[comp]
            shown.append(comp)
            found.append(comp)
        elif isinstance(comp, int) or (isinstance(comp, str) and isinstance(node, dict)
                                       and exists and _is_name(comp)):
            shown.append(comp)       # a missing key or index: shown, not located
            exists = False
        # anything else is a union member or tag name: skipped
    return tuple(shown), tuple(found)


def _is_name(comp: str) -> bool:
    return comp.replace("_", "a").isalnum() and comp in _FIELDS


def _message(err: dict[str, Any]) -> str:
    kind = err.get("type", "")
    msg = str(err.get("msg", "invalid value"))
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
    if kind == "extra_forbidden":
        key = err["loc"][-1] if err.get("loc") else "?"
        close = difflib.get_close_matches(str(key), sorted(_FIELDS), n=1, cutoff=0.75)
        return f"unknown field {key!r}" + (f" (did you mean {close[0]!r}?)" if close else "")
    if kind == "missing":
        return "required field missing"
    if kind == "union_tag_not_found":
        ctx = err.get("ctx") or {}
        return f"needs a {ctx.get('discriminator', 'type')} key saying what it is"
    inp = err.get("input")
    if kind not in ("value_error", "assertion_error") and _small(inp):
        msg += f", got {inp!r}"
    return msg


def _small(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float)) or (isinstance(v, str) and len(v) < 60)


def pydantic_issues(doc: Document, data: Any, exc: PydanticValidationError) -> list[SpecIssue]:
    """The issues of a pydantic validation error, located in ``doc``."""
    out = []
    for err in exc.errors():
        loc = tuple(err.get("loc", ()))
        shown, found = _data_path(data, loc)
        if err.get("type") == "union_tag_invalid" and found == shown:
            tag = str((err.get("ctx") or {}).get("discriminator", "'type'")).strip("'")
            node = get_value(data, found)
            if isinstance(node, dict) and tag in node:
                shown = found = found + (tag,)
        at_key = err.get("type") == "extra_forbidden" and found == shown
        line, col = doc.key_mark(found) if at_key else doc.value_mark(found)
        out.append(SpecIssue(doc.file, line, col, format_path(shown), _message(err)))
    return out


# --------------------------------------------------------------------------- #
# Pass 2: relations between sections                                          #
# --------------------------------------------------------------------------- #

def _n_fingers(p: Problem) -> int | None:
    if p.hand is None:
        return None
    if p.hand.fingers is not None:
        return len(p.hand.fingers)
    assert p.hand.urdf is not None
    return len(p.hand.urdf.fingertips)


def relation_issues(p: Problem, data: dict[str, Any]) -> list[tuple[Path_, str]]:
    """``(path, message)`` for every relation between sections that does not hold."""
    out: list[tuple[Path_, str]] = []
    dim = 2 if p.planar else 3
    k = _n_fingers(p)
    if k is not None and len(p.contacts) != k:
        out.append((("contacts",), f"one contact per finger: the hand has {k} fingers, "
                    f"the file {len(p.contacts)} contacts"))
    if p.hand is not None and p.hand.fingers is not None:
        for i, f in enumerate(p.hand.fingers):
            if f.planar is not None and not p.planar:
                out.append((("hand", "fingers", i, "planar"), "a planar finger needs a planar "
                            "object (object.planar: true)"))
            if f.base is not None and p.planar and not f.base.planar:
                out.append((("hand", "fingers", i, "base"), "a planar problem needs finger "
                            "bases in the xy-plane (a rotation about z)"))
        m = sum(f.n for f in p.hand.fingers)
        q = p.configuration.q
        if q is not None and len(q) != m:
            out.append((("configuration", "q"), f"the hand has {m} joints, q has {len(q)}"))
    if p.hand is not None and p.hand.urdf is not None and p.planar:
        out.append((("hand", "urdf"), "a URDF hand is spatial: object.planar must be false"))
    if p.hand is None and p.configuration.q is not None:
        out.append((("configuration", "q"), "a configuration needs a hand"))
    for i, c in enumerate(p.contacts):
        for name in ("point", "normal"):
            v = getattr(c, name)
            if v is not None and len(v) != dim:
                out.append((("contacts", i, name), f"a {'planar' if p.planar else 'spatial'} "
                            f"contact's {name} has {dim} coordinates, got {len(v)}"))
        if c.at == "fingertip" and p.hand is None:
            out.append((("contacts", i, "at"), "a contact at the fingertip needs a hand"))
        if p.hand is None and c.point is None:
            out.append((("contacts", i), "without a hand a contact needs its point (and "
                        "normal, unless the object has a surface)"))
        if c.normal is None and c.at == "point" and p.object.shape.type in ("none", "box"):
            out.append((("contacts", i, "normal"), f"required: a {p.object.shape.type!r} "
                        "object gives no surface normal"))
        if c.at == "point" and c.point is None and c.u is None:
            out.append((("contacts", i), "a contact needs point, u (surface coordinates) or "
                        "at: fingertip"))
        if c.u is not None and p.object.shape.type in ("none", "box"):
            out.append((("contacts", i, "u"), f"surface coordinates need a curved object "
                        f"surface, not {p.object.shape.type!r}"))
        if c.rolling and (p.object.shape.type in ("none", "box") or p.hand is None):
            out.append((("contacts", i, "rolling"), "a rolling contact needs a hand and an "
                        "object surface (sphere, ellipsoid or cylinder)"))
    if p.hand is not None and p.configuration.q is None and not p.configuration.ik:
        out.append((("configuration",), "give the joint angles q, or ik: true"))
    if p.hand is not None and p.configuration.ik and any(c.at == "fingertip"
                                                         for c in p.contacts):
        out.append((("configuration", "ik"), "inverse kinematics puts fingertips on given "
                    "contact points; contacts at: fingertip take theirs from q"))
    for name, t in p.tasks.items():
        if len(t.weights) != p.d:
            out.append((("tasks", name, "weights"), f"a {'planar' if p.planar else 'spatial'} "
                        f"task has {p.d} weights, got {len(t.weights)}"))
    for i, a in enumerate(p.analyses):
        base: Path_ = ("analyses", i)
        if isinstance(a, (QualityAnalysis, PlanGraspAnalysis)):
            for key, space in (("wrench_task", "wrench"), ("twist_task", "twist")):
                ref = getattr(a, key)
                if ref is None:
                    continue
                if ref not in p.tasks:
                    known = ", ".join(sorted(p.tasks)) or "none defined"
                    out.append((base + (key,), f"no task named {ref!r} in tasks ({known})"))
                elif p.tasks[ref].space != space:
                    out.append((base + (key,), f"task {ref!r} is a {p.tasks[ref].space} task, "
                                f"{key} needs a {space} task"))
        if isinstance(a, AllocateAnalysis) and a.wrench.dim != p.d:
            out.append((base + ("wrench",), f"the wrench has {a.wrench.dim} components; this "
                        f"{'planar' if p.planar else 'spatial'} problem needs {p.d}"))
        if isinstance(a, SimulateAnalysis):
            out.extend(_simulate_issues(p, a, base))
        if isinstance(a, (ChowAnalysis, RollingPlanAnalysis)):
            if p.rolling is None:
                out.append((base, "a rolling analysis needs the rolling section (what the "
                            "object rolls on)"))
            if p.planar or p.object.shape.type not in ("sphere", "ellipsoid", "cylinder"):
                out.append((("object", "shape"), "a rolling analysis needs a spatial object "
                            "with a curved surface (sphere, ellipsoid or cylinder)"))
            if isinstance(a, RollingPlanAnalysis) and a.method == "algorithm_4_3" and (
                    p.object.shape.type != "sphere" or p.rolling is None
                    or p.rolling.surface.type != "plane"):
                out.append((base + ("method",), "Algorithm 4.3 plans a sphere on a plane; "
                            "use method: numerical for other pairs"))
        if isinstance(a, PlanGraspAnalysis):
            for j, par in enumerate(a.parameters):
                out.extend(_numeric_path_issues(data, par.path, base + ("parameters", j,
                                                                          "path")))
    if p.sweep is not None:
        named: list[tuple[Path_, str]] = [(("sweep", "parameters", j, "path"), par.path)
                                          for j, par in enumerate(p.sweep.parameters)]
        for k, case in enumerate(p.sweep.cases or []):
            named.extend((("sweep", "cases", k, key), key) for key in case)
        for where, path in named:
            try:
                concrete = expand_path(data, parse_path(path), create=True)
            except PathError as exc:
                out.append((where, str(exc)))
                continue
            if not concrete:
                out.append((where, f"{path!r} names nothing in the file"))
            if path.startswith("sweep"):
                out.append((where, "a sweep cannot vary itself"))
    return out


def _simulate_issues(p: Problem, a: SimulateAnalysis, base: Path_
                     ) -> list[tuple[Path_, str]]:
    out: list[tuple[Path_, str]] = []
    kind = "planar" if p.planar else "spatial"
    for key, section, table in (("trajectory", "trajectories", p.trajectories),
                                ("controller", "controllers", p.controllers)):
        ref = getattr(a, key)
        if ref not in table:
            known = ", ".join(sorted(table)) or "none defined"
            out.append((base + (key,), f"no {key} named {ref!r} in {section} ({known})"))
    if a.simulation is None and p.simulation is None:
        out.append((base + ("simulation",), "a simulation needs its settings (t_final, dt): "
                    "here or in the file's simulation section"))
    if p.hand is None:
        out.append((base, "a simulation needs a hand"))
    t = p.trajectories.get(a.trajectory)
    if t is not None:
        where: Path_ = ("trajectories", a.trajectory)
        if t.type == "circle" and not p.planar:
            out.append((where, "the circle of §5.3.3 is planar; use spatial_circle"))
        if t.type == "spatial_circle" and p.planar:
            out.append((where, "a spatial_circle needs a spatial problem; use circle"))
        n = {"sinusoid": len(getattr(t, "offset", [])),
             "waypoints": len(t.points[0]) if t.type == "waypoints" else 0}.get(t.type)
        if n and n != (3 if p.planar else 6):
            out.append((where, f"a {kind} trajectory has {3 if p.planar else 6} coordinates, "
                        f"got {n}"))
    sim = a.simulation or p.simulation
    if sim is not None:
        g = sim.gravity
        if p.planar and abs(g[2]) > 0:
            where = base + ("simulation",) if a.simulation else ("simulation",)
            out.append((where + ("gravity",), "a planar problem needs gravity in the xy-plane "
                        f"(g_z = 0), got {g}"))
        if sim.start_offset is not None and len(sim.start_offset) != (2 if p.planar else 3):
            where = base + ("simulation",) if a.simulation else ("simulation",)
            out.append((where + ("start_offset",), f"a {kind} offset has "
                        f"{2 if p.planar else 3} coordinates"))
    return out


def _numeric_path_issues(data: Any, path: str, where: Path_) -> list[tuple[Path_, str]]:
    try:
        concrete = expand_path(data, parse_path(path))
    except PathError as exc:
        return [(where, str(exc))]
    out = []
    for c in concrete:
        try:
            v = get_value(data, c)
        except (KeyError, IndexError, TypeError):
            out.append((where, f"{format_path(c)} is not in the file"))
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            out.append((where, f"{format_path(c)} is not a number (got {v!r})"))
    return out


def validate_data(doc: Document, data: Any = None) -> Problem:
    """Validate ``data`` (default ``doc.data``) as a :class:`Problem`; raise
    :class:`SpecErrors` with every issue found."""
    d = doc.data if data is None else data
    if not isinstance(d, dict):
        raise SpecErrors([SpecIssue(doc.file, *doc.value_mark(()), "(file)",
                                    f"a problem file is a mapping of fields (hand, object, "
                                    f"contacts, analyses, ...), got a {type(d).__name__}")])
    try:
        p = Problem.model_validate(d)
    except PydanticValidationError as exc:
        raise SpecErrors(pydantic_issues(doc, d, exc)) from None
    rel = relation_issues(p, d)
    if rel:
        raise SpecErrors([doc.issue(path, msg) for path, msg in rel])
    return p


_FIELDS = _field_names()
