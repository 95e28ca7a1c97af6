"""The hostile-input suite: generated bad and extreme inputs for the public entry points.

Every public function and constructor is called as a careless or hostile user would
call it -- wrong shapes and types, ``None``, strings, complex numbers, NaN and
infinities, empty and ragged arrays, huge and tiny magnitudes, non-rigid
transforms -- with one argument corrupted at a time (the others valid).  The
property (:func:`outcome`): the call either raises a
:class:`~gforce.errors.GforceError` subclass, or returns a result whose own
``check()`` passes (or, without one, whose numbers are all finite); a complex
argument is always refused.  Never another exception, never a NaN or an infinity
in a returned number.

This module holds the machinery (the hostile values, the property, the entry
table type) and the entry points of the mathematics core: ``gforce.lie``,
``gforce.chain``, ``gforce.cones``, ``gforce.surfaces``, ``gforce.contact``,
``gforce.hand`` / ``gforce.grasp`` / ``gforce.closure``.  The force allocation,
the quality measures and planning are in ``test_hostile_forces.py``; rolling,
control and the simulator's argument checks in ``test_hostile_motion.py``; the
issue's reproducers and the scale and certificate properties in
``test_hostile_regressions.py``.

Hypothesis runs derandomised (the same examples on every run) with a fixed budget
per entry point; ``HOSTILE_EXAMPLES`` scales the budget (default 1).
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gforce import lie
from gforce.chain import Chain, joint_type, prismatic_twist, revolute_twist, spatial_inertia
from gforce.closure import force_closure
from gforce.cones import ConeStack, ContactCone, ContactModel
from gforce.conic_forms import conic_form, pyramid_form
from gforce.contact import (
    ContactCoordinates,
    R_psi,
    angle_of_contact,
    contact_equations,
    contact_frame_rotation,
    contact_pose,
    contact_rates,
    relative_body_twist,
    relative_curvature,
)
from gforce.errors import GforceError
from gforce.grasp import Grasp
from gforce.hand import Contact, Finger, Hand, Object, as_pose, contact_frame
from gforce.subspaces import left_null_basis, null_basis, range_basis
from gforce.surfaces import Cylinder, Ellipsoid, Plane, Sphere

#: Examples per entry point (times HOSTILE_EXAMPLES).
SCALE = float(os.environ.get("HOSTILE_EXAMPLES", "1"))


def hostile_settings(n: int) -> settings:
    """Derandomised settings with ``n`` examples (scaled), no deadline."""
    return settings(max_examples=max(1, int(n * SCALE)), deadline=None, derandomize=True,
                    database=None, suppress_health_check=list(HealthCheck))


# --------------------------------------------------------------------------- #
# The property                                                                #
# --------------------------------------------------------------------------- #

#: Result fields that document an infinite value (an unconstrained direction).
_INF_FIELDS = {"per_direction"}
#: Result fields that are complex by nature (a closed loop's poles): finite, not real.
_COMPLEX_FIELDS = {"poles"}
#: Attribute names of results that are not numbers of the result (back references).
_SKIP_FIELDS = {"problem", "tick", "grasp", "hand", "obj", "system", "pair", "surface",
                "cones", "chain", "fingers", "contacts", "family", "space", "trajectory",
                "sweep", "build", "layout", "backend", "controller", "reference", "path"}


def finite_numbers(value: Any, where: str = "result", depth: int = 0) -> None:
    """Assert every number reachable in ``value`` is finite (arrays, tuples, dataclasses...)."""
    if depth > 6 or value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        return
    if isinstance(value, (int, np.integer)):
        return
    if isinstance(value, (float, np.floating)):
        assert math.isfinite(float(value)), f"{where} = {value}"
        return
    if isinstance(value, complex):
        raise AssertionError(f"{where} is complex: {value}")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            assert value.dtype.kind == "f", f"{where} has dtype {value.dtype}"
            assert np.all(np.isfinite(value)), f"{where} holds a non-finite number"
        elif value.dtype.kind == "O":
            for i, v in enumerate(value.reshape(-1)[:50]):
                finite_numbers(v, f"{where}[{i}]", depth + 1)
        return
    if isinstance(value, dict):
        for k, v in list(value.items())[:50]:
            finite_numbers(v, f"{where}[{k!r}]", depth + 1)
        return
    if isinstance(value, (tuple, list)):
        for i, v in enumerate(value[:50]):
            finite_numbers(v, f"{where}[{i}]", depth + 1)
        return
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            if f.name in _SKIP_FIELDS or f.name.startswith("_"):
                continue
            v = getattr(value, f.name, None)
            if f.name in _COMPLEX_FIELDS:
                assert np.all(np.isfinite(v)), f"{where}.{f.name} is not finite"
                continue
            if f.name in _INF_FIELDS:
                assert not np.any(np.isnan(v)), f"{where}.{f.name} holds NaN"
                continue
            finite_numbers(v, f"{where}.{f.name}", depth + 1)


def outcome(call: Callable[[], Any], check: Callable[[Any], Any] | None = None,
            *, complex_input: bool = False) -> str:
    """Run ``call``: ``"error"`` for a :class:`GforceError`, ``"ok"`` for a sane result.

    A sane result passes ``check(result)`` if given, else its own ``check()`` (when it
    has one taking no argument), and holds only finite numbers.  Any other exception
    propagates (the test fails).  With ``complex_input`` the call must raise.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", category=RuntimeWarning)
        warnings.filterwarnings("ignore", category=UserWarning)
        try:
            result = call()
        except GforceError:
            return "error"
    assert not complex_input, f"a complex argument was accepted: {result!r:.200}"
    if check is not None:
        check(result)
    else:
        own = getattr(result, "check", None)
        if callable(own):
            try:
                own()
            except TypeError:      # a check() that needs arguments: the caller passes it
                pass
    finite_numbers(result)
    return "ok"


# --------------------------------------------------------------------------- #
# Hostile values                                                              #
# --------------------------------------------------------------------------- #

NON_NUMBERS = [None, "x", "1.0", b"1", [], [[]], {}, {"a": 1}, object(), (1, "a"),
               [None, None, None], lambda: 1]
NON_FINITE = [math.nan, math.inf, -math.inf, np.float32("nan")]
EXTREMES = [0, 0.0, -0.0, -1, -1e-300, 1e308, -1e308, 5e-324, 1e200, -1e200, 1e-200,
            10**400, True, False, 2.5, np.float32(0.5), np.int64(3), np.float64(-7.0)]
COMPLEX = [1 + 2j, np.complex128(1.0), 1j]


@dataclass(frozen=True)
class Kind:
    """What an argument is, for generating hostile values of it.

    ``shape`` of an array (None: a scalar); ``role``: ``"array"``, ``"real"``,
    ``"positive"``, ``"int"``, ``"bool"``, ``"rotation"``, ``"transform"``, ``"object"``
    (only junk and wrong types are tried), ``"str"``.
    """

    role: str
    shape: tuple[int, ...] | None = None


def vec(n: int) -> Kind:
    return Kind("array", (n,))


def mat(r: int, c: int) -> Kind:
    return Kind("array", (r, c))


REAL, POS, INT, BOOL, OBJ, STR = (Kind("real"), Kind("positive"), Kind("int"), Kind("bool"),
                                  Kind("object"), Kind("str"))
ROT, TF = Kind("rotation", (3, 3)), Kind("transform", (4, 4))


def _with_entry(a: np.ndarray, i: int, v: Any) -> Any:
    out = a.astype(object) if not isinstance(v, (float, int)) else a.astype(float)
    out.reshape(-1)[i % max(out.size, 1)] = v
    return out


def _array_hostiles(good: Any, shape: tuple[int, ...]) -> st.SearchStrategy:
    a = np.asarray(good, dtype=float)
    n = max(a.size, 1)
    wrong = [s for s in ({tuple(max(0, d + k) if j == i else d for j, d in enumerate(shape))
                          for i in range(len(shape)) for k in (-1, 1)} | {(), (0,), (2, 2, 2)})
             if s != tuple(shape)]
    strategies = [
        st.sampled_from(NON_NUMBERS + NON_FINITE + EXTREMES),
        st.builds(lambda i, v: _with_entry(a, i, v), st.integers(0, n - 1),
                  st.sampled_from(NON_FINITE + [1e308, -1e308, 1e200, 5e-324])),
        st.builds(lambda i, v: _with_entry(a, i, v), st.integers(0, n - 1),
                  st.sampled_from(["x", None, [1.0], object()])),
        st.sampled_from(wrong).map(lambda s: np.ones(s)),
        st.sampled_from([1e-300, 1e-150, 1e-12, 1e12, 1e150, 1e300, -1.0, 0.0]).map(
            lambda s: a * s),
        st.just(a.tolist()),
        st.just(a.astype(int) if a.size and np.all(np.abs(a) < 1e9) else a),
    ]
    if a.ndim >= 1 and a.size:
        strategies.append(st.just([a.reshape(-1).tolist()[:-1], [1.0]]))   # ragged
    return st.one_of(*strategies)


def _complex_of(good: Any) -> Any:
    a = np.asarray(good, dtype=float)
    return a + 1j if a.ndim else complex(float(a), 1.0)


def _rotation_hostiles() -> st.SearchStrategy:
    R = lie.rot_z(0.3) @ lie.rot_x(-1.1)
    return st.one_of(
        _array_hostiles(R, (3, 3)),
        st.sampled_from([np.diag([1.0, 1.0, -1.0]), 2 * np.eye(3), np.zeros((3, 3)),
                         np.ones((3, 3)), R * (1 + 1e-3), R + 1e-4, -R,
                         np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), 1e300 * R,
                         R * np.array([1, 1, 1e-300])]),
    )


def _transform_hostiles() -> st.SearchStrategy:
    g = lie.exp_se3([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])

    def with_block(R: np.ndarray) -> np.ndarray:
        out = g.copy()
        out[:3, :3] = R
        return out

    bottom = g.copy()
    bottom[3] = [0.1, 0.0, 0.0, 1.0]
    far = g.copy()
    far[:3, 3] = 1e300
    return st.one_of(
        _array_hostiles(g, (4, 4)),
        _rotation_hostiles().filter(lambda R: isinstance(R, np.ndarray) and R.shape == (3, 3)
                                    and R.dtype.kind == "f").map(with_block),
        st.sampled_from([bottom, far, 2 * np.eye(4), np.zeros((4, 4)), np.diag([1, 1, -1, 1.0])]),
    )


def hostile(kind: Kind, good: Any) -> st.SearchStrategy:
    """Hostile values of an argument of ``kind`` whose valid value is ``good``."""
    junk = st.sampled_from(NON_NUMBERS + NON_FINITE + EXTREMES)
    if kind.role == "array":
        return _array_hostiles(good, kind.shape)
    if kind.role == "rotation":
        return _rotation_hostiles()
    if kind.role == "transform":
        return _transform_hostiles()
    if kind.role in ("real", "positive", "int"):
        return st.one_of(junk, st.sampled_from([-1, 0, -0.5, 1e-300, 1e300, 2.7, -3,
                                                np.array(2.0), np.array([1.0, 2.0])]))
    if kind.role == "bool":
        return st.sampled_from(NON_NUMBERS + [0, 1, 2.0, math.nan, "True", np.array([True])])
    if kind.role == "str":
        return st.sampled_from(NON_NUMBERS + NON_FINITE + ["", "nope", "  ", "\x00", "x" * 500,
                                                           1, 2.0])
    return junk


@dataclass(frozen=True)
class Entry:
    """One public entry point: ``fn(**args)`` with valid ``args`` and their kinds.

    ``check(result)`` replaces the result's own check (for checks that need arguments).
    ``examples``: the hypothesis budget.  ``fixed``: arguments that are never corrupted.
    ``predicate``: the function answers a yes/no question (``is_rotation``), so a
    complex or malformed argument may be answered ``False`` instead of raising.
    """

    name: str
    fn: Callable[..., Any]
    args: dict[str, Any]
    kinds: dict[str, Kind]
    check: Callable[[Any], Any] | None = None
    examples: int = 25
    fixed: tuple[str, ...] = field(default=())
    predicate: bool = False      # a yes/no question: bad input may answer False


def run_entry(entry: Entry, data: st.DataObject) -> str:
    """Corrupt one argument of ``entry`` (drawn from ``data``) and check the outcome."""
    names = [k for k in entry.kinds if k not in entry.fixed]
    arg = data.draw(st.sampled_from(names), label="argument")
    kind = entry.kinds[arg]
    is_complex = data.draw(st.booleans(), label="complex") and kind.role in (
        "array", "real", "positive", "rotation", "transform") and entry.args[arg] is not None
    if is_complex:
        value = _complex_of(entry.args[arg])
    else:
        value = data.draw(hostile(kind, entry.args[arg]), label=f"{arg}")
    args = dict(entry.args)
    args[arg] = value
    if entry.predicate:
        result = outcome(lambda: entry.fn(**args), lambda r: isinstance(r, bool))
        if is_complex:
            assert entry.fn(**args) is False
        return result
    return outcome(lambda: entry.fn(**args), entry.check, complex_input=is_complex)


def assert_valid_call(entry: Entry) -> None:
    """The valid call itself returns a sane result (so the corruption is what is tested)."""
    assert outcome(lambda: entry.fn(**entry.args), entry.check) == "ok", entry.name


def entry_test(entries: list[Entry]) -> Callable:
    """A parametrised hypothesis test over ``entries`` (one test id per entry point)."""

    @pytest.mark.parametrize("entry", entries, ids=[e.name for e in entries])
    def test(entry: Entry) -> None:
        assert_valid_call(entry)

        @hostile_settings(entry.examples)
        @given(st.data())
        def inner(data: st.DataObject) -> None:
            run_entry(entry, data)

        inner()

    return test


# --------------------------------------------------------------------------- #
# Entry points of the mathematics core                                        #
# --------------------------------------------------------------------------- #

_R = lie.rot_z(0.3) @ lie.rot_x(-1.1)
_G = lie.exp_se3([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
_XI = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])


def _rotation_check(R: np.ndarray) -> None:
    assert lie.is_rotation(R, 1e-9)


def _transform_check(g: np.ndarray) -> None:
    assert lie.is_transform(g, 1e-9)


LIE = [
    Entry("lie.hat", lie.hat, {"w": [1.0, 2.0, 3.0]}, {"w": vec(3)}),
    Entry("lie.vee", lie.vee, {"W": lie.hat([1.0, 2.0, 3.0])}, {"W": mat(3, 3)}),
    Entry("lie.twist_hat", lie.twist_hat, {"xi": _XI}, {"xi": vec(6)}),
    Entry("lie.twist_vee", lie.twist_vee, {"X": lie.twist_hat(_XI)}, {"X": mat(4, 4)}),
    Entry("lie.exp_so3", lie.exp_so3, {"w": [0.1, 0.2, 0.3]}, {"w": vec(3)},
          check=_rotation_check),
    Entry("lie.log_so3", lie.log_so3, {"R": _R, "tol": 1e-6}, {"R": ROT, "tol": POS}),
    Entry("lie.exp_se3", lie.exp_se3, {"xi": _XI}, {"xi": vec(6)}, check=_transform_check),
    Entry("lie.log_se3", lie.log_se3, {"g": _G, "tol": 1e-6}, {"g": TF, "tol": POS}),
    Entry("lie.transform", lie.transform, {"R": _R, "p": [1.0, 2.0, 3.0]},
          {"R": ROT, "p": vec(3)}, check=_transform_check),
    Entry("lie.inverse", lie.inverse, {"g": _G}, {"g": TF}, check=_transform_check),
    Entry("lie.adjoint", lie.adjoint, {"g": _G}, {"g": TF}),
    Entry("lie.ad", lie.ad, {"xi": _XI}, {"xi": vec(6)}),
    Entry("lie.is_rotation", lie.is_rotation, {"R": _R}, {"R": ROT}, predicate=True),
    Entry("lie.is_transform", lie.is_transform, {"g": _G}, {"g": TF}, predicate=True),
    Entry("lie.check_rotation", lie.check_rotation, {"R": _R}, {"R": ROT},
          check=_rotation_check),
    Entry("lie.check_transform", lie.check_transform, {"g": _G}, {"g": TF},
          check=_transform_check),
    Entry("lie.rot_x", lie.rot_x, {"t": 0.4}, {"t": REAL}, check=_rotation_check),
    Entry("lie.exp_se2", lie.exp_se2, {"xi": [0.1, 0.2, 0.3]}, {"xi": vec(3)}),
    Entry("lie.adjoint_se2", lie.adjoint_se2, {"g": lie.exp_se2([0.1, 0.2, 0.3])},
          {"g": mat(3, 3)}),
]

_TW = np.array([revolute_twist([0, 0, 1.0], [0, 0, 0]), revolute_twist([0, 0, 1.0], [1, 0, 0]),
                prismatic_twist([1.0, 0, 0])])
_HOME = lie.transform(p=[2.0, 0.0, 0.0])
_CHAIN = Chain(_TW, _HOME)

CHAIN = [
    Entry("chain.revolute_twist", revolute_twist, {"axis": [0, 0, 1.0], "point": [1.0, 0, 0]},
          {"axis": vec(3), "point": vec(3)}),
    Entry("chain.prismatic_twist", prismatic_twist, {"axis": [0, 1.0, 0]}, {"axis": vec(3)}),
    Entry("chain.joint_type", joint_type, {"xi": _TW[0]}, {"xi": vec(6)}),
    Entry("chain.spatial_inertia", spatial_inertia,
          {"mass": 1.5, "inertia": np.diag([0.1, 0.2, 0.3]), "com": [0.1, 0, 0]},
          {"mass": POS, "inertia": mat(3, 3), "com": vec(3)}),
    Entry("chain.Chain", Chain, {"twists": _TW, "home": _HOME},
          {"twists": mat(3, 6), "home": TF}),
    Entry("Chain.fk", _CHAIN.fk, {"q": [0.1, 0.2, 0.3]}, {"q": vec(3)},
          check=_transform_check),
    Entry("Chain.jacobian", _CHAIN.jacobian, {"q": [0.1, 0.2, 0.3], "frame": "body"},
          {"q": vec(3), "frame": STR}),
    Entry("Chain.jacobian_dot", _CHAIN.jacobian_dot,
          {"q": [0.1, 0.2, 0.3], "dq": [1.0, -1.0, 0.5], "frame": "space"},
          {"q": vec(3), "dq": vec(3), "frame": STR}),
    Entry("Chain.link_poses", _CHAIN.link_poses, {"q": [0.1, 0.2, 0.3]}, {"q": vec(3)}),
    Entry("Chain.from_joints", Chain.from_joints,
          {"types": "RR", "axes": [[0, 0, 1.0], [0, 0, 1.0]],
           "points": [[0, 0, 0.0], [1.0, 0, 0]], "home": _HOME},
          {"types": STR, "axes": mat(2, 3), "points": mat(2, 3), "home": TF}),
    Entry("Chain.revolute", Chain.revolute,
          {"axes": [[0, 0, 1.0], [0, 0, 1.0]], "points": [[0, 0, 0.0], [1.0, 0, 0]]},
          {"axes": mat(2, 3), "points": mat(2, 3)}),
    Entry("Chain.planar", Chain.planar, {"link_lengths": [1.0, 0.5], "masses": [1.0, 2.0]},
          {"link_lengths": vec(2), "masses": vec(2)}),
    Entry("Chain.mass_matrix", Chain.planar([1.0, 0.5], masses=[1.0, 2.0]).mass_matrix,
          {"q": [0.1, 0.2]}, {"q": vec(2)}),
    Entry("Chain.inverse_dynamics", Chain.planar([1.0, 0.5], masses=[1.0, 2.0]).inverse_dynamics,
          {"q": [0.1, 0.2], "dq": [0.3, -0.1], "ddq": [1.0, 0.5]},
          {"q": vec(2), "dq": vec(2), "ddq": vec(2)}),
    Entry("Chain.forward_dynamics",
          Chain.planar([1.0, 0.5], masses=[1.0, 2.0]).forward_dynamics,
          {"q": [0.1, 0.2], "dq": [0.3, -0.1], "tau": [1.0, 0.5]},
          {"q": vec(2), "dq": vec(2), "tau": vec(2)}),
]

_SPHERE = Sphere(0.5)
_CONE = ContactCone(ContactModel.POINT_WITH_FRICTION, mu=0.5)
_SOFT = ContactCone(ContactModel.SOFT_FINGER, mu=0.5, gamma=0.02)

CONES = [
    Entry("cones.ContactCone", ContactCone,
          {"model": "soft", "mu": 0.5, "gamma": 0.02, "elliptic": True},
          {"model": STR, "mu": POS, "gamma": POS, "elliptic": BOOL}),
    Entry("ContactCone.margin", _CONE.margin, {"x": [0.1, 0.2, 1.0]}, {"x": vec(3)}),
    Entry("ContactCone.project", _SOFT.project, {"x": [0.1, 0.2, 1.0, 0.3]}, {"x": vec(4)}),
    Entry("ContactCone.distance", _CONE.distance, {"x": [2.0, 0.2, 1.0]}, {"x": vec(3)}),
    Entry("ContactCone.contains", _CONE.contains, {"x": [0.1, 0.2, 1.0], "tol": 1e-9},
          {"x": vec(3), "tol": POS}),
    Entry("ContactCone.pyramid", _SOFT.pyramid, {"edges": 6}, {"edges": INT}),
    Entry("ConeStack.margins", ConeStack([_CONE, _SOFT]).margins,
          {"X": [0.1, 0.2, 1.0, 0.0, 0.1, 1.0, 0.01]}, {"X": vec(7)}),
    Entry("ConeStack.project", ConeStack([_CONE, _SOFT]).project,
          {"X": [0.1, 0.2, 1.0, 0.0, 0.1, 1.0, 0.01]}, {"X": vec(7)}),
    Entry("conic_forms.pyramid_form", pyramid_form, {"cones": [_CONE, _SOFT], "edges": 5},
          {"edges": INT}),
    Entry("conic_forms.conic_form", conic_form, {"cones": [_CONE, _SOFT]}, {"cones": OBJ}),
]

SURFACES = [
    Entry("surfaces.Sphere", Sphere, {"radius": 0.5}, {"radius": POS}),
    Entry("surfaces.Cylinder", Cylinder, {"radius": 0.5}, {"radius": POS}),
    Entry("surfaces.Ellipsoid", Ellipsoid, {"a": 1.0, "b": 0.5, "c": 0.25},
          {"a": POS, "b": POS, "c": POS}),
    Entry("Sphere.geometry", _SPHERE.geometry, {"u": [0.3, 0.2], "chart": None},
          {"u": vec(2), "chart": STR}),
    Entry("Sphere.point", _SPHERE.point, {"u": [0.3, 0.2]}, {"u": vec(2)}),
    Entry("Plane.geometry", Plane().geometry, {"u": [0.3, 0.2]}, {"u": vec(2)}),
    Entry("Ellipsoid.geometry", Ellipsoid(1.0, 0.5, 0.25).geometry, {"u": [0.3, 0.2]},
          {"u": vec(2)}),
    Entry("Sphere.locate", _SPHERE.locate, {"p": [0.0, 0.0, 0.5]}, {"p": vec(3)}),
    Entry("Sphere.fundamental_forms", _SPHERE.fundamental_forms, {"u": [0.3, 0.2]},
          {"u": vec(2)}),
    Entry("Cylinder.contact_frame", Cylinder(0.5).contact_frame, {"u": [0.3, 0.2]},
          {"u": vec(2)}, check=_transform_check),
]

_COORDS = ContactCoordinates([0.1, 0.2], [0.3, -0.1], 0.4)
_M = np.eye(2)
_K = np.diag([2.0, 2.0])
_T = np.zeros((1, 2))

CONTACT = [
    Entry("contact.ContactCoordinates", ContactCoordinates,
          {"u_f": [0.1, 0.2], "u_o": [0.3, -0.1], "psi": 0.4},
          {"u_f": vec(2), "u_o": vec(2), "psi": REAL}),
    Entry("contact.R_psi", R_psi, {"psi": 0.3}, {"psi": REAL}),
    Entry("contact.contact_frame_rotation", contact_frame_rotation, {"psi": 0.3},
          {"psi": REAL}, check=_rotation_check),
    Entry("contact.relative_curvature", relative_curvature,
          {"K_f": _K, "K_o": np.diag([1.0, 3.0]), "psi": 0.3},
          {"K_f": mat(2, 2), "K_o": mat(2, 2), "psi": REAL}),
    Entry("contact.contact_equations", contact_equations,
          {"M_f": _M, "K_f": _K, "T_f": _T, "M_o": _M, "K_o": np.diag([1.0, 3.0]), "T_o": _T,
           "psi": 0.3, "twist": [0.1, 0.0, 0.0, 0.2, 0.1, 0.3]},
          {"M_f": mat(2, 2), "K_f": mat(2, 2), "T_f": mat(1, 2), "M_o": mat(2, 2),
           "K_o": mat(2, 2), "T_o": mat(1, 2), "psi": REAL, "twist": vec(6)}),
    Entry("contact.contact_rates", contact_rates,
          {"finger": _SPHERE, "obj": Sphere(1.0), "coords": _COORDS,
           "twist": [0.0, 0.0, 0.0, 0.2, 0.1, 0.3]},
          {"finger": OBJ, "obj": OBJ, "coords": OBJ, "twist": vec(6)}),
    Entry("contact.contact_pose", contact_pose,
          {"finger": _SPHERE, "obj": Sphere(1.0), "coords": _COORDS},
          {"finger": OBJ, "obj": OBJ, "coords": OBJ}, check=_transform_check),
    Entry("contact.angle_of_contact", angle_of_contact, {"frame_f": _R, "frame_o": _R.T},
          {"frame_f": ROT, "frame_o": ROT}),
    Entry("contact.relative_body_twist", relative_body_twist,
          {"g_f": _G, "V_f": _XI, "g_o": lie.inverse(_G), "V_o": -_XI},
          {"g_f": TF, "V_f": vec(6), "g_o": TF, "V_o": vec(6)}),
]

_P3 = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
_GRASP = Grasp.from_contacts(_P3, _P3, "point", mu=0.6)


def _finger() -> Finger:
    return Finger(Chain.planar([1.0, 1.0]), base=lie.transform(p=[-1.0, -1.0, 0.0]))


def _contact_check(c: Contact) -> None:
    """A contact is checked where the grasp is built: that either works or raises."""
    hand = Hand((Finger(Chain.revolute([[0, 0, 1.0]], [[0, 0, 0.0]], home=lie.transform(
        p=[0.5, 0.0, 0.0]))),))
    outcome(lambda: hand.grasp(Object(), [c], [0.0]))


GRASP = [
    Entry("Grasp.from_contacts", Grasp.from_contacts,
          {"points": _P3, "normals": _P3, "model": "point", "mu": 0.6},
          {"points": mat(3, 3), "normals": mat(3, 3), "model": STR, "mu": POS}),
    Entry("Grasp.from_contacts(planar)", Grasp.from_contacts,
          {"points": _P3[:, :2], "normals": _P3[:, :2], "model": "point", "mu": 0.6,
           "planar": True},
          {"points": mat(3, 2), "normals": mat(3, 2), "mu": POS, "planar": BOOL}),
    Entry("Grasp.with_hand_jacobian", _GRASP.with_hand_jacobian, {"J_h": np.eye(9)},
          {"J_h": mat(9, 9)}),
    Entry("closure.force_closure", force_closure, {"grasp": _GRASP, "tol": 1e-7},
          {"grasp": OBJ, "tol": POS}, examples=15),
    Entry("hand.contact_frame", contact_frame, {"normal": [0.0, 0.3, 1.0]},
          {"normal": vec(3)}, check=_rotation_check),
    Entry("hand.as_pose", as_pose, {"x": _G, "planar": False}, {"x": TF, "planar": BOOL}),
    Entry("hand.Finger", Finger, {"chain": Chain.planar([1.0, 1.0]),
                                  "base": lie.transform(p=[-1.0, -1.0, 0.0])},
          {"chain": OBJ, "base": TF}),
    Entry("hand.Hand", Hand, {"fingers": (_finger(),)}, {"fingers": OBJ}),
    Entry("hand.Object", Object, {"surface": Sphere(0.5), "mass": 2.0, "pose": _G},
          {"surface": OBJ, "mass": POS, "pose": TF}),
    Entry("hand.Contact", Contact,
          {"model": "point", "mu": 0.5, "point": [0.5, 0.0, 0.0], "normal": [1.0, 0.0, 0.0],
           "gamma": None, "elliptic": True, "rolling": False},
          {"model": STR, "mu": POS, "point": vec(3), "normal": vec(3), "gamma": POS,
           "elliptic": BOOL, "rolling": BOOL}, check=_contact_check),
    Entry("subspaces.null_basis", null_basis, {"A": np.ones((2, 3))}, {"A": mat(2, 3)}),
    Entry("subspaces.range_basis", range_basis, {"A": np.ones((2, 3))}, {"A": mat(2, 3)}),
    Entry("subspaces.left_null_basis", left_null_basis, {"A": np.ones((3, 2))},
          {"A": mat(3, 2)}),
]

test_lie = entry_test(LIE)
test_chain = entry_test(CHAIN)
test_cones = entry_test(CONES)
test_surfaces = entry_test(SURFACES)
test_contact = entry_test(CONTACT)
test_grasp = entry_test(GRASP)


# --------------------------------------------------------------------------- #
# Degenerate geometry                                                         #
# --------------------------------------------------------------------------- #

def _degenerate_points(kind: str, k: int, dim: int, scale: float, rng: np.random.Generator
                       ) -> np.ndarray:
    P = rng.normal(size=(k, dim))
    if kind == "coincident":
        P[:] = P[0]
    elif kind == "collinear":
        P = np.outer(rng.normal(size=k), rng.normal(size=dim))
    elif kind == "origin":
        P[:] = 0.0
    elif kind == "coplanar" and dim == 3:
        P[:, 2] = 0.0
    return P * scale


@hostile_settings(60)
@given(kind=st.sampled_from(["coincident", "collinear", "origin", "coplanar", "random"]),
       k=st.integers(1, 5), planar=st.booleans(),
       scale=st.sampled_from([1e-150, 1e-6, 1.0, 1e6, 1e150]),
       model=st.sampled_from(["point", "frictionless", "soft"]),
       mu=st.sampled_from([0.0, 1e-9, 0.5, 1e9]),
       seed=st.integers(0, 2 ** 16))
def test_degenerate_grasps(kind: str, k: int, planar: bool, scale: float, model: str, mu: float,
                           seed: int) -> None:
    """Degenerate contact sets (coincident, collinear, all at the origin, coplanar, tiny and
    huge) through grasp building, force closure and the closed-form quality measures."""
    from gforce.quality import TaskEllipsoid, mu_t, mu_w

    rng = np.random.default_rng(seed)
    dim = 2 if planar else 3
    P = _degenerate_points(kind, k, dim, scale, rng)
    N = rng.normal(size=(k, dim))
    kw = {"gamma": 0.01} if model == "soft" else {}

    def build() -> Grasp:
        return Grasp.from_contacts(P, N, model, mu=mu, planar=planar, **kw)

    if outcome(build) != "ok":
        return
    g = build()
    outcome(lambda: force_closure(g))
    task = TaskEllipsoid(np.eye(g.d))
    outcome(lambda: mu_t(g, task))
    outcome(lambda: mu_w(g, task))
