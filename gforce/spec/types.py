"""Building blocks of the problem-file schema: numbers, vectors, poses, inertias.

Every model derives from :class:`Spec`: strict types (a string is never read
as a number, a number never as a boolean), unknown keys rejected, no NaN or
infinity.  Units are SI (m, kg, s, N, N m, rad) everywhere.

A :class:`Pose` is a rigid transform written in one of these forms (palm or
parent frame; docs/conventions.md: active ``g_ab``):

* ``{position: [x, y, z], rpy: [roll, pitch, yaw]}`` -- ``R = Rz(yaw) Ry(pitch) Rx(roll)``
  (the URDF convention);
* ``{position: ..., rotation: [[...], [...], [...]]}`` -- a rotation matrix;
* ``{position: ..., axis_angle: [wx, wy, wz]}`` -- a rotation vector ``exp(hat(w))``;
* ``{position: [x, y], angle: a}`` -- planar: a rotation by ``a`` about z;
* ``{matrix: 4x4}`` -- the homogeneous matrix itself.

>>> p = Pose.model_validate({"position": [1.0, 2.0], "angle": 0.5})
>>> g = p.matrix4()
>>> g.shape, round(float(g[1, 0]), 6), g[:3, 3].tolist()
((4, 4), 0.479426, [1.0, 2.0, 0.0])
>>> from pydantic import ValidationError
>>> try:
...     Pose.model_validate({"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]})
... except ValidationError as e:
...     print(e.errors()[0]["loc"], e.errors()[0]["msg"][:60])
('rotation',) Value error, not a rotation matrix: |R^T R - I| = 3, det R =
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PlainValidator, WithJsonSchema, field_validator
from pydantic import model_validator as _model_validator

from .. import lie

__all__ = [
    "Spec",
    "Positive",
    "NonNegative",
    "Vec2",
    "Vec3",
    "Vec6",
    "Matrix3",
    "Matrix4",
    "Pose",
    "Inertia",
    "inertia_matrix",
    "model_validator",
]

model_validator = _model_validator

#: rotation and transform tolerance (as the core's pose checks)
RIGID_TOL = 1e-6


class Spec(BaseModel):
    """Base of every schema model: strict, closed, finite."""

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False,
                              validate_default=True)


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Vec2 = Annotated[list[float], Field(min_length=2, max_length=2)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec6 = Annotated[list[float], Field(min_length=6, max_length=6)]
Matrix3 = Annotated[list[Vec3], Field(min_length=3, max_length=3)]
Vec4 = Annotated[list[float], Field(min_length=4, max_length=4)]
Matrix4 = Annotated[list[Vec4], Field(min_length=4, max_length=4)]


def _rotation_defect(R: np.ndarray) -> str | None:
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    det = float(np.linalg.det(R))
    if err > RIGID_TOL or abs(det - 1.0) > RIGID_TOL:
        return (f"|R^T R - I| = {err:.3g}, det R = {det:.3g} (need R^T R = I, det R = +1)")
    return None


class Pose(Spec):
    """A rigid transform (module docstring for the forms); :meth:`matrix4` gives it (4, 4)."""

    position: Annotated[list[float], Field(min_length=2, max_length=3)] | None = Field(
        None, description="translation, m ([x, y] for planar poses)")
    rpy: Vec3 | None = Field(None, description="roll, pitch, yaw (rad): R = Rz Ry Rx")
    rotation: Matrix3 | None = Field(None, description="rotation matrix (3x3)")
    axis_angle: Vec3 | None = Field(None, description="rotation vector (rad)")
    angle: float | None = Field(None, description="planar rotation about z (rad)")
    matrix: Matrix4 | None = Field(None, description="homogeneous transform (4x4)")

    @field_validator("rotation")
    @classmethod
    def _is_rotation(cls, v: list[list[float]] | None) -> list[list[float]] | None:
        if v is not None:
            bad = _rotation_defect(np.array(v, dtype=float))
            if bad:
                raise ValueError(f"not a rotation matrix: {bad}")
        return v

    @field_validator("matrix")
    @classmethod
    def _is_rigid(cls, v: list[list[float]] | None) -> list[list[float]] | None:
        if v is not None:
            g = np.array(v, dtype=float)
            bottom = float(np.max(np.abs(g[3] - [0.0, 0.0, 0.0, 1.0])))
            if bottom > RIGID_TOL:
                raise ValueError(f"not a rigid transform: the last row must be [0, 0, 0, 1], "
                                 f"got {g[3].tolist()}")
            bad = _rotation_defect(g[:3, :3])
            if bad:
                raise ValueError(f"not a rigid transform: its rotation block has {bad}")
        return v

    @_model_validator(mode="after")
    def _one_rotation(self) -> Pose:
        given = [k for k in ("rpy", "rotation", "axis_angle", "angle") if getattr(self, k)
                 is not None]
        if self.matrix is not None and (given or self.position is not None):
            raise ValueError("give either 'matrix' alone or 'position' with one rotation, "
                             f"not 'matrix' with {', '.join(given or ['position'])}")
        if len(given) > 1:
            raise ValueError(f"give one rotation, not {' and '.join(given)}")
        return self

    def matrix4(self) -> np.ndarray:
        """The pose as a (4, 4) homogeneous matrix."""
        if self.matrix is not None:
            g = np.array(self.matrix, dtype=float)
            g[3] = [0.0, 0.0, 0.0, 1.0]
            return g
        R = np.eye(3)
        if self.rpy is not None:
            r, p, y = self.rpy
            R = lie.rot_z(y) @ lie.rot_y(p) @ lie.rot_x(r)
        elif self.rotation is not None:
            R = np.array(self.rotation, dtype=float)
        elif self.axis_angle is not None:
            R = lie.exp_so3(np.array(self.axis_angle, dtype=float))
        elif self.angle is not None:
            R = lie.rot_z(float(self.angle))
        p = np.zeros(3)
        if self.position is not None:
            p[: len(self.position)] = self.position
        return lie.transform(R, p)

    @property
    def planar(self) -> bool:
        """True if the pose keeps the xy-plane (a rotation about z, no z shift)."""
        g = self.matrix4()
        return bool(abs(g[2, 3]) <= RIGID_TOL and abs(g[2, 2] - 1.0) <= RIGID_TOL)


def inertia_matrix(v: Any) -> np.ndarray:
    """A rotational inertia from a scalar ``I`` (``I * I3``), a diagonal (3,) or a (3, 3)
    matrix, checked symmetric positive definite; kg m^2.

    >>> inertia_matrix([1.0, 2.0, 3.0]).diagonal().tolist()
    [1.0, 2.0, 3.0]
    """
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        a = float(a) * np.eye(3)
    elif a.shape == (3,):
        a = np.diag(a)
    return a


def _check_inertia(v: Any) -> Any:
    if isinstance(v, bool):
        raise ValueError("an inertia is a number, a diagonal [Ixx, Iyy, Izz] or a 3x3 matrix, "
                         f"got {v!r}")
    if isinstance(v, (int, float)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"must be a finite number > 0 kg m^2, got {v!r}")
        return float(v)
    ok_vec = isinstance(v, list) and len(v) == 3 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
    ok_mat = isinstance(v, list) and len(v) == 3 and all(
        isinstance(r, list) and len(r) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in r) for r in v)
    if not (ok_vec or ok_mat):
        raise ValueError("an inertia is a number, a diagonal [Ixx, Iyy, Izz] or a 3x3 matrix, "
                         f"got {v!r}")
    a = inertia_matrix(v)
    if not np.all(np.isfinite(a)):
        raise ValueError("must be finite")
    if float(np.max(np.abs(a - a.T))) > 1e-12 * (1.0 + float(np.max(np.abs(a)))):
        raise ValueError("an inertia matrix must be symmetric")
    if float(np.linalg.eigvalsh(a)[0]) <= 0.0:
        raise ValueError(f"an inertia must be positive definite, got eigenvalues "
                         f"{np.round(np.linalg.eigvalsh(a), 12).tolist()} kg m^2")
    return v


_INERTIA_SCHEMA = {
    "description": "kg m^2 about the centre of mass: a number I (I * identity), a diagonal "
                   "[Ixx, Iyy, Izz] or a symmetric positive definite 3x3 matrix",
    "anyOf": [
        {"type": "number", "exclusiveMinimum": 0},
        {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
        {"type": "array", "minItems": 3, "maxItems": 3,
         "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}},
    ],
}

#: a rotational inertia (validated by :func:`inertia_matrix`'s rules)
Inertia = Annotated[Any, PlainValidator(_check_inertia), WithJsonSchema(_INERTIA_SCHEMA)]
