"""Serial chains (a finger or an arm): product-of-exponentials kinematics and
rigid-body dynamics (thesis §2.3-2.4).

A :class:`Chain` of ``n`` joints is given by its joint twists ``xi_i = (v, w)``
(shape (n, 6), translation first) at the home configuration ``q = 0`` and the
tool pose ``g(0)`` (4, 4).  Forward kinematics is the product of exponentials
(eq. 2.28)

    ``g(q) = exp(xi_1 q_1) ... exp(xi_n q_n) g(0)``,

the body Jacobian is Algorithm 2.1 (eqs. 2.32-2.36), and the dynamics
``tau = M(q) ddq + N(q, dq) + J_b(q)^T f_tip`` (eqs. 2.44-2.56 and 2.64) are
computed by a recursive Newton-Euler pass and the composite-rigid-body
algorithm, both written in base (spatial) coordinates so that every link is
handled in one vectorised NumPy operation.

Conventions (docs/conventions.md): active ``g_ab``; twists ``(v, w)``; wrenches
``(f, m)``; ``Ad_g = [[R, hat(p) R], [0, R]]``; revolute twist ``(-w x q, w)``
with ``|w| = 1``, prismatic ``(v, 0)`` with ``|v| = 1``.  Joint positions are
in rad (revolute) or m (prismatic); torques in N m or N.

``f_tip`` is the wrench ``(f, m)`` (N, N m) exerted **by the tool on the
environment**, expressed in the tool frame (the thesis' ``(f_ext, n_ext)`` of
eq. 2.51); holding it costs ``J_b^T f_tip`` of joint effort.

Thesis slips met while implementing §2.4.2 (the code follows the corrected
forms): eq. (2.47) prints ``w_i + I_i w_i`` for the gyroscopic term
``w_i x I_i w_i``; eqs. (2.49)-(2.50) drop the factor ``dtheta_i`` of the
velocity-product term ``ad_{-xi_i^i dtheta_i}(...)``; eqs. (2.52), (2.54),
(2.56) project only the moment on the axis, ``tau_i = <e_i^i, N_i>``, which is
right only when the joint axis passes through the origin of ``C_i``; in
general ``tau_i = <xi_i^i, (F_i, N_i)>`` (the twist-wrench pairing).

Joints and link inertias come from :mod:`gforce.joints` (re-exported here).
Two engines compute the same numbers (to round-off; tested to 1e-12): the
NumPy functions of :mod:`gforce._chain_numpy`, the reference, and the compiled
C kernel of :mod:`gforce._chain_kernel` (the same algorithms), which a chain uses when it
is available (a C compiler or a cached build; :attr:`Chain.engine`,
:meth:`Chain.set_engine`).  :meth:`Chain.kinematics` gives a control tick's
pose, Jacobians, ``M`` and ``N`` in one call into reusable buffers.

>>> import numpy as np
>>> finger = Chain.planar([1.0, 1.0], masses=[1.0, 1.0])
>>> finger.n, finger.joint_types, finger.is_planar
(2, ('R', 'R'), True)
>>> np.round(finger.fk([0.0, np.pi / 2])[:3, 3], 12)
array([1., 1., 0.])
>>> finger.planar_jacobian([0.0, np.pi / 2], frame="space").round(12) + 0.0
array([[ 0.,  0.],
       [ 0., -1.],
       [ 1.,  1.]])
>>> M = finger.mass_matrix([0.3, 0.4])
>>> bool(np.allclose(M, M.T))
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import _chain_kernel, lie
from . import _chain_numpy as _np
from ._validate import as_array, as_float_array, check_finite
from .errors import (
    BackendUnavailable,
    InvalidTwist,
    NonFiniteError,
    NotARigidTransform,
    ShapeError,
    ValidationError,
)
from .joints import (
    PRISMATIC,
    REVOLUTE,
    _rigid_body_parts,
    joint_type,
    prismatic_twist,
    revolute_twist,
    spatial_inertia,
)

__all__ = [
    "Chain",
    "ChainKinematics",
    "REVOLUTE",
    "PRISMATIC",
    "revolute_twist",
    "prismatic_twist",
    "joint_type",
    "spatial_inertia",
    "GRAVITY",
]

GRAVITY = (0.0, 0.0, -9.81)  # m/s^2, base frame, the default of the dynamics methods
_DEFAULT_GRAVITY = GRAVITY
_DEFAULT_GRAVITY_ARRAY = np.array(GRAVITY)
_DEFAULT_GRAVITY_ARRAY.setflags(write=False)
_EYE3 = np.eye(3)
_F64 = np.dtype(np.float64)



# --------------------------------------------------------------------------- #
# Small pure functions                                                         #
# --------------------------------------------------------------------------- #


def _as_stack(x: Any, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """``x`` as a finite float array of ``shape`` whose first axis is the joint
    index; a non-finite entry raises :class:`NonFiniteError` naming ``name`` and
    the joint (``twists[1]: ...``)."""
    try:
        return as_array(x, name, shape)
    except NonFiniteError:  # the shape was right: as_array checks it first
        a = as_float_array(x, name)
        bad = np.argwhere(~np.isfinite(a))[0]
        raise NonFiniteError(
            name,
            f"holds a non-finite value at entry {tuple(int(k) for k in bad[1:])}",
            index=int(bad[0]),
        ) from None


def _check_pose(g: Any, name: str, index: int | None = None) -> np.ndarray:
    """``g`` as a (4, 4) rigid transform; errors name ``name`` and ``index``."""
    where = name if index is None else f"{name}[{index}]"
    g = as_array(g, where, (4, 4))
    try:
        lie.check_transform(g, where)
    except NotARigidTransform as exc:
        msg = str(exc).split(": ", 1)[-1]
        raise NotARigidTransform(name, msg, index=index) from None
    return g


class _Kinematics:
    """Everything that depends on q only (cached per q by :class:`Chain`)."""

    __slots__ = ("key", "T", "Js", "Jsr", "g", "Jb", "Gs", "M")

    def __init__(self, key: bytes, T: np.ndarray, Jsr: np.ndarray, g: np.ndarray) -> None:
        self.key = key
        self.T = T  # (n + 1, 4, 4): T[i] = exp(xi_1 q_1) ... exp(xi_i q_i)
        self.Jsr = Jsr  # (n, 6): row i = spatial joint twist xi_i'(q)
        self.Js = Jsr.T  # (6, n) view
        self.g = g  # (4, 4) tool pose
        self.Jb: np.ndarray | None = None  # (6, n) body Jacobian
        self.Gs: np.ndarray | None = None  # (n, 6, 6) link inertias in base coords
        self.M: np.ndarray | None = None  # (n, n) mass matrix


class ChainKinematics:
    """Everything a control tick needs from one chain at one ``(q, dq)``, in buffers
    it owns -- made and filled by :meth:`Chain.kinematics`; pass it back as ``out=``
    to overwrite it in place (copy an array to keep it past the next call).

    Attributes
    ----------
    pose:
        (4, 4) tool pose ``g(q)`` (eq. 2.28).
    J_space, J_body:
        (6, n) spatial and body Jacobians (Algorithm 2.1).
    M:
        (n, n) mass matrix (eq. 2.62); None for a chain without link inertias.
    N:
        (n,) bias forces ``N(q, dq)`` (eq. 2.64) under the call's gravity; None
        without link inertias or when the call had no ``dq``.
    """

    __slots__ = ("pose", "J_space", "J_body", "M", "N", "_chain", "_buf", "_views", "_kernel",
                 "_ptrs")

    def __init__(self, chain: Chain) -> None:
        n = chain.n
        self._chain = chain
        self._buf = _chain_kernel.out_buffer(n)
        self._kernel: _chain_kernel.ChainKernel | None = None   # whose pointers _ptrs holds
        self._ptrs: Any = None
        g, Jb, Js, M, tau = self._views = _chain_kernel.out_views(self._buf, n)
        self.pose, self.J_body, self.J_space = g, Jb, Js
        self.M = M if chain.has_inertias else None
        self.N: np.ndarray | None = None

    def __repr__(self) -> str:
        return f"ChainKinematics(n={self._chain.n})"


# --------------------------------------------------------------------------- #
# The chain                                                                    #
# --------------------------------------------------------------------------- #


class Chain:
    """A serial chain of revolute and prismatic joints (thesis §2.3-2.4).

    Parameters
    ----------
    twists:
        (n, 6) joint twists ``(v, w)`` at ``q = 0``: in the base frame
        (``frame="space"``, the form of eq. 2.29) or in the tool frame at home
        (``frame="body"``, the ``xi_bar_i(0)`` of eqs. 2.33-2.35).  Each must be a
        unit revolute twist (``|w| = 1``, ``w . v = 0``) or a unit prismatic
        one (``w = 0``, ``|v| = 1``); the joint type follows from it.
    home:
        (4, 4) tool pose ``g(0)`` in the base frame.
    link_frames:
        n poses (4, 4): the home pose in the base frame of the frame ``C_ir``
        attached to link i (the thesis' inertia reference frame, §2.4.2).
        Default: every link frame coincides with the base frame at home.
    link_inertias:
        n spatial inertias (6, 6), ``(v, w)`` order, of link i in its link frame:
        ``diag(m I3, I_c)`` for a frame at the centre of mass, or generally
        ``[[m I3, -m hat(c)], [m hat(c), I_c - m hat(c)^2]]`` (see
        :func:`spatial_inertia`).  Needed by the dynamics methods only.

    Everything structural is computed once here; the per-q forward pass
    (joint exponentials, their products, the spatial Jacobian, the link
    inertias in base coordinates) is cached for the last q, so ``fk``,
    ``jacobian``, ``mass_matrix`` and ``bias_forces`` at the same q share it.

    Examples
    --------
    A planar 2R finger of unit links and unit masses (CoM at mid-link):

    >>> import numpy as np
    >>> f = Chain.planar([1.0, 1.0], masses=[1.0, 1.0], inertias=[0.1, 0.1])
    >>> q, dq = np.array([0.2, 0.5]), np.array([1.0, -1.0])
    >>> tau = f.inverse_dynamics(q, dq, np.zeros(2), gravity=(0.0, -9.81, 0.0))
    >>> bool(np.allclose(f.forward_dynamics(q, dq, tau, gravity=(0.0, -9.81, 0.0)), 0.0))
    True
    >>> f.jacobian(q).shape, f.planar_jacobian(q).shape
    ((6, 2), (3, 2))
    """

    def __init__(
        self,
        twists: Any,
        home: Any,
        *,
        frame: str = "space",
        link_frames: Any = None,
        link_inertias: Any = None,
    ) -> None:
        S = _as_stack(twists, "twists", (None, 6))
        n = S.shape[0]
        if n < 1:
            raise ShapeError("twists", "a chain needs at least one joint, got shape (0, 6)")
        g0 = _check_pose(home, "home")
        if frame not in ("space", "body"):
            raise ValidationError("frame", f"must be 'space' or 'body', got {frame!r}")
        types = tuple(joint_type(S[i], index=i) for i in range(n))
        if frame == "body":
            S = (lie.adjoint(g0) @ S.T).T
        S = np.ascontiguousarray(S)
        self._n = n
        self._types = types
        self._S = S
        self._S.setflags(write=False)
        self._home = g0.copy()
        self._home.setflags(write=False)

        # Joint exponentials: the top 3x4 block of exp(xi q) is
        # coef @ B with coef = (1, sin q, 1 - cos q, q) (Rodrigues: eq. 2.23 in closed form;
        # the sin/cos rows of B vanish for prismatic joints, the q row for revolute):
        #   R = I + s W + (1 - c) W^2,  p = -(s W + (1 - c) W^2) x0 + v q (prismatic),
        # where x0 = w x v is the foot of the axis' perpendicular from the origin.
        B = np.zeros((n, 4, 3, 4))
        for i in range(n):
            v, w = S[i, :3], S[i, 3:]
            B[i, 0, :, :3] = _EYE3
            if types[i] == REVOLUTE:
                W = lie.hat(w)
                W2 = W @ W
                x0 = np.cross(w, v)
                B[i, 1, :, :3] = W
                B[i, 1, :, 3] = -W @ x0
                B[i, 2, :, :3] = W2
                B[i, 2, :, 3] = -W2 @ x0
            else:
                B[i, 3, :, 3] = v
        self._B = B.reshape(n, 4, 12)
        self._VW = np.ascontiguousarray(np.stack([S[:, :3], S[:, 3:]], axis=2))  # (n, 3, 2)
        self._lower = np.tril(np.ones((n, n), dtype=bool))
        self._T0 = np.zeros((n + 1, 4, 4))
        self._T0[0] = np.eye(4)
        self._E0 = np.zeros((n, 4, 4))
        self._E0[:, 3, 3] = 1.0
        self._coef0 = np.ones((n, 1, 4))

        # Link frames.
        if link_frames is None:
            L = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        else:
            L = _as_stack(link_frames, "link_frames", (None, 4, 4))
            if L.shape[0] != n:
                raise ShapeError(
                    "link_frames", f"expected {n} link frames (one per joint), got {L.shape[0]}"
                )
            for i in range(n):
                _check_pose(L[i], "link_frames", i)
            L = L.copy()
        self._L = L
        self._L.setflags(write=False)

        # Inertias: split into mass, CoM frame and rotational inertia about the CoM.
        self._has_inertia = link_inertias is not None
        if self._has_inertia:
            G = _as_stack(link_inertias, "link_inertias", (None, 6, 6))
            if G.shape[0] != n:
                raise ShapeError(
                    "link_inertias", f"expected {n} inertias (one per link), got {G.shape[0]}"
                )
            masses = np.empty(n)
            Ic = np.empty((n, 3, 3))
            Lc = L.copy()
            for i in range(n):
                m, c, I_c = _rigid_body_parts(G[i], i)
                masses[i] = m
                Ic[i] = I_c
                Lc[i, :3, 3] = L[i, :3, :3] @ c + L[i, :3, 3]
            self._G = G.copy()
            self._G.setflags(write=False)
            self._m = masses
            self._Lc = Lc  # home CoM frames (axes of the link frames) in base
            self._Ic = Ic  # rotational inertia about the CoM in those axes
            self._mI = masses[:, None, None] * _EYE3
        self._cache: _Kinematics | None = None
        self._attach(_chain_kernel.default_engine())

    # ------------------------------------------------------------------ #
    # Constructors                                                        #
    # ------------------------------------------------------------------ #

    @classmethod
    def from_joints(
        cls,
        types: Sequence[str] | str,
        axes: Any,
        points: Any = None,
        home: Any = None,
        *,
        link_frames: Any = None,
        link_inertias: Any = None,
    ) -> Chain:
        """Chain from joint types (``"R"``/``"P"`` each, or a string ``"RRP"``),
        axes (n, 3) (normalised) and points (n, 3) m on the revolute axes
        (ignored for prismatic joints), all in the base frame at home.
        ``home`` (4, 4) defaults to the identity.

        >>> c = Chain.from_joints("RP", [[0, 0, 1], [1, 0, 0]], [[0, 0, 0], [0, 0, 0]])
        >>> c.joint_types
        ('R', 'P')
        """
        axes = _as_stack(axes, "axes", (None, 3))
        n = axes.shape[0]
        if isinstance(types, str):
            kinds = [t.upper() for t in types]
        elif isinstance(types, (list, tuple)) and all(isinstance(t, str) and t for t in types):
            kinds = [t.upper()[:1] for t in types]
        else:
            raise ValidationError("types", f"expected a string of joint types ('RRP') or a "
                                  f"sequence of them, got {types!r:.60}", value=types)
        if len(kinds) != n:
            raise ShapeError("types", f"expected {n} joint types (one per axis), got {len(kinds)}")
        pts = np.zeros((n, 3)) if points is None else _as_stack(points, "points", (n, 3))
        rows = []
        for i, k in enumerate(kinds):
            nrm = math.sqrt(float(axes[i] @ axes[i]))
            if nrm < 1e-12:
                raise InvalidTwist("axes", "joint axis must be non-zero", index=i)
            if k == REVOLUTE:
                rows.append(revolute_twist(axes[i], pts[i]))
            elif k == PRISMATIC:
                rows.append(prismatic_twist(axes[i]))
            else:
                raise ValidationError("types", f"joint type must be 'R' or 'P', got {types[i]!r}",
                                      index=i)
        return cls(
            np.array(rows),
            np.eye(4) if home is None else home,
            link_frames=link_frames,
            link_inertias=link_inertias,
        )

    @classmethod
    def revolute(
        cls,
        axes: Any,
        points: Any,
        home: Any = None,
        *,
        link_frames: Any = None,
        link_inertias: Any = None,
    ) -> Chain:
        """All-revolute chain: axes (n, 3) and points on them (n, 3) m, base frame at home."""
        n = _as_stack(axes, "axes", (None, 3)).shape[0]
        return cls.from_joints(
            "R" * n, axes, points, home, link_frames=link_frames, link_inertias=link_inertias
        )

    @classmethod
    def planar(
        cls,
        link_lengths: Any,
        masses: Any = None,
        inertias: Any = None,
        *,
        com: Any = None,
        base: Any = None,
    ) -> Chain:
        """Planar nR chain (a finger of §5.3.3): links along x at home, axes along z.

        ``link_lengths`` (n,) m; joint i sits at ``x = l_1 + ... + l_{i-1}`` and
        the tool frame at the tip ``x = sum(l)``, axes aligned with the base.
        ``masses`` (n,) kg enable the dynamics; ``com`` (n,) m is the distance
        ``h_i`` from joint i to the centre of mass of link i along the link
        (default ``l_i / 2``); ``inertias`` (n,) kg m^2 is ``I_zz`` about the
        CoM (default the slender rod ``m l^2 / 12``; the thesis' radius of
        gyration d gives ``m d^2``).  Only ``I_zz`` acts in planar motion; the
        full rotational inertia is set to ``I_zz * I3``.  ``base`` (4, 4) is
        the pose of the chain's base frame in the world (default identity);
        keep it a rotation about z and a shift to stay planar.

        The dynamics methods default to gravity along -z, i.e. *normal* to the
        plane of motion, where it does no work: a finger moving in a vertical
        plane needs ``gravity=(0.0, -9.81, 0.0)`` (or whichever in-plane
        direction is down) passed to ``gravity_torques``, ``bias_forces``,
        ``inverse_dynamics`` and ``forward_dynamics``.
        """
        lengths = as_array(link_lengths, "link_lengths", (None,))
        n = lengths.shape[0]
        if n < 1:
            raise ShapeError("link_lengths", "need at least one link")
        x = np.concatenate([[0.0], np.cumsum(lengths)])
        S = np.zeros((n, 6))
        S[:, 1] = -x[:n]  # -e_z x (x_i e_x) = -x_i e_y
        S[:, 5] = 1.0
        home = np.eye(4)
        home[0, 3] = x[n]
        g_base = np.eye(4) if base is None else _check_pose(base, "base")
        L = None
        G = None
        if masses is not None:
            m = as_array(masses, "masses", (n,))
            if np.any(m <= 0.0):
                raise ValidationError("masses", "must be positive", index=int(np.argmin(m)))
            h = 0.5 * lengths if com is None else as_array(com, "com", (n,))
            if inertias is None:
                izz = m * lengths**2 / 12.0
            else:
                izz = as_array(inertias, "inertias", (n,))
            if np.any(izz <= 0.0):
                raise ValidationError("inertias", "must be positive", index=int(np.argmin(izz)))
            L = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
            L[:, 0, 3] = x[:n] + h
            L = g_base @ L
            G = np.array([spatial_inertia(m[i], izz[i]) for i in range(n)])
        S = (lie.adjoint(g_base) @ S.T).T
        return cls(S, g_base @ home, link_frames=L, link_inertias=G)

    # ------------------------------------------------------------------ #
    # Properties                                                          #
    # ------------------------------------------------------------------ #

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def joint_types(self) -> tuple[str, ...]:
        """``"R"`` (revolute) or ``"P"`` (prismatic) per joint."""
        return self._types

    @property
    def twists(self) -> np.ndarray:
        """(n, 6) joint twists ``(v, w)`` at home in the base frame (read-only)."""
        return self._S

    @property
    def body_twists(self) -> np.ndarray:
        """(n, 6) joint twists at home in the tool frame, ``Ad_{g(0)^-1} xi_i``."""
        return _np.inv_adjoint_apply(self._home, self._S.T).T

    @property
    def home(self) -> np.ndarray:
        """(4, 4) tool pose at q = 0 (read-only)."""
        return self._home

    @property
    def link_frames(self) -> np.ndarray:
        """(n, 4, 4) home poses of the link frames in base (read-only)."""
        return self._L

    @property
    def link_inertias(self) -> np.ndarray | None:
        """(n, 6, 6) spatial inertias in the link frames (read-only), or None."""
        return self._G if self._has_inertia else None

    @property
    def has_inertias(self) -> bool:
        """True if the dynamics methods can be used."""
        return self._has_inertia

    @property
    def is_planar(self) -> bool:
        """True if all joint axes are along z and all motion is in the xy-plane.

        Revolute twists have ``w = (0, 0, +-1)``, prismatic ones ``v_z = 0``,
        every ``v_z = 0``, and the tool's z axis is parallel to the base z axis,
        so rows (2, 3, 4) of both Jacobians vanish identically.
        """
        S = self._S
        tol = 1e-9
        if np.any(np.abs(S[:, [2, 3, 4]]) > tol):
            return False
        return abs(abs(float(self._home[2, 2])) - 1.0) <= tol

    def __repr__(self) -> str:
        return f"Chain(n={self._n}, joints={''.join(self._types)!r})"

    # ------------------------------------------------------------------ #
    # Engine: the compiled kernel or NumPy                                #
    # ------------------------------------------------------------------ #

    @property
    def engine(self) -> str:
        """How this chain computes: ``"compiled"`` (the C kernel of
        :mod:`gforce._chain_kernel`) or ``"numpy"`` (the reference implementation)."""
        return "numpy" if self._engine is None else "compiled"

    def set_engine(self, engine: str = "auto") -> Chain:
        """Choose the engine: ``"compiled"`` (raises
        :class:`~gforce.errors.BackendUnavailable` when the C kernel cannot be built),
        ``"numpy"``, or ``"auto"`` (compiled when available: the default of a new
        chain, unless ``$GFORCE_CHAIN_ENGINE`` says otherwise).  Both engines give
        the same numbers to round-off (tested to 1e-12).  Returns the chain.

        >>> c = Chain.planar([1.0, 1.0], masses=[1.0, 1.0]).set_engine("numpy")
        >>> c.engine
        'numpy'
        """
        if engine not in _chain_kernel.ENGINES:
            raise ValidationError("engine", f"must be one of {', '.join(_chain_kernel.ENGINES)}"
                                  f", got {engine!r}", value=engine)
        self._attach(engine)
        return self

    def _attach(self, engine: str) -> None:
        """Bind the compiled kernel (``engine`` "auto" or "compiled") or drop it."""
        lib = None if engine == "numpy" else _chain_kernel.library()
        if lib is None and engine == "compiled":       # (nothing changed)
            raise BackendUnavailable("the compiled chain kernel is unavailable: "
                                     f"{_chain_kernel.unavailable_reason()}")
        self._engine_choice = engine
        self._engine: _chain_kernel.ChainKernel | None = None
        self._ckin: _Kinematics | None = None
        self._cache = None
        if lib is None:
            return
        if self._has_inertia:
            rec = _chain_kernel.joint_records(self._S, self._Lc, self._m, self._Ic)
        else:
            rec = _chain_kernel.joint_records(self._S)
        eng = self._engine = _chain_kernel.ChainKernel(lib, self._types, self._home, rec)
        kin = self._ckin = _Kinematics(b"", eng.T, eng.xi, eng.g)
        kin.Jb = eng.Jb

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.update(_engine=None, _ckin=None, _cache=None)   # buffers and C pointers
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._attach(self._engine_choice)

    # ------------------------------------------------------------------ #
    # Input checking                                                      #
    # ------------------------------------------------------------------ #

    def _vec(self, x: Any, name: str) -> np.ndarray:
        """``x`` (n,) checked: real, finite and ``|x| <= 1e100`` (one dot product)."""
        a = x if type(x) is np.ndarray and x.dtype == np.float64 else as_float_array(x, name)
        if a.shape != (self._n,):
            raise ShapeError(name, f"expected shape ({self._n},) (one per joint), got {a.shape}")
        if not float(a @ a) <= 1e200:
            check_finite(a, name)
            raise ValidationError(name, "joint values beyond 1e100 (rad, m, or their rates) "
                                  "are not physical", value=a)
        return a

    @staticmethod
    def _vec3(x: Any, name: str) -> np.ndarray:
        return as_array(x, name, (3,))

    def _need_inertia(self) -> None:
        if not self._has_inertia:
            raise ValidationError(
                "link_inertias",
                "this chain was built without link inertias; pass link_inertias "
                "(and link_frames) to Chain to use its dynamics",
            )

    # ------------------------------------------------------------------ #
    # Kinematics                                                          #
    # ------------------------------------------------------------------ #

    def _poe_structure(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Internal, read-only: ``(B (n, 4, 12), VW (n, 3, 2), home (4, 4))`` of :meth:`_kin`,
        for kernels that run the forward pass of several chains at once (the grasp state)."""
        return self._B, self._VW, self._home

    def _kin(self, q: Any) -> _Kinematics:
        """Forward pass at q (cached for the last q), by the chain's engine."""
        eng = self._engine
        if eng is None:
            return self._kin_numpy(q)
        if type(q) is not np.ndarray or q.dtype is not _F64 or q.shape != eng.shape:
            q = self._vec(q, "q")
        key = q.tobytes()
        kin = self._ckin
        if kin.key == key:
            return kin
        eng.q[:] = q
        if eng.run(_chain_kernel.FORWARD):        # q is not finite: nothing was written
            kin.key = b""
            self._vec(q, "q")                     # raises, naming q and the joint
        kin.key = key
        kin.M = None
        return kin

    def _kin_numpy(self, q: Any) -> _Kinematics:
        """:meth:`_kin` in NumPy (the reference the compiled kernel is tested against)."""
        q = self._vec(q, "q")
        key = q.tobytes()
        cache = self._cache
        if cache is not None and cache.key == key:
            return cache
        n = self._n
        T, Jsr = _np.forward_pass(q, self._coef0, self._B, self._E0, self._T0, self._VW)
        kin = _Kinematics(key, T, Jsr, T[n] @ self._home)
        self._cache = kin
        return kin

    def fk(self, q: Any) -> np.ndarray:
        """Tool pose ``g(q) = exp(xi_1 q_1) ... exp(xi_n q_n) g(0)`` (4, 4) (eq. 2.28).

        ``q`` (n,) rad or m.
        """
        return self._kin(q).g.copy()

    def link_poses(self, q: Any) -> np.ndarray:
        """(n, 4, 4) poses in base of the link frames at q (eqs. 2.41-2.43):
        ``exp(xi_1 q_1) ... exp(xi_i q_i) L_i(0)``."""
        kin = self._kin(q)
        return kin.T[1:] @ self._L

    def jacobian(self, q: Any, frame: str = "body") -> np.ndarray:
        """Manipulator Jacobian (6, n) at q (Algorithm 2.1, eqs. 2.32-2.36).

        ``frame="body"``: column i is ``Ad_{F_i(q)^-1} xi_i`` in the tool frame,
        so ``J_b dq`` is the body velocity ``g^-1 g_dot`` (eq. 2.9).
        ``frame="space"``: column i is ``Ad_{exp(xi_1 q_1)...exp(xi_{i-1} q_{i-1})} xi_i``,
        the spatial velocity ``g_dot g^-1``; ``J_s = Ad_g J_b``.
        Units: rows (v; w) in m/s and rad/s per unit joint rate.
        """
        kin = self._kin(q)
        if frame == "body":
            if kin.Jb is None:
                kin.Jb = _np.inv_adjoint_apply(kin.g, kin.Js)
            return kin.Jb.copy()
        if frame == "space":
            return kin.Js.copy()
        raise ValidationError("frame", f"must be 'body' or 'space', got {frame!r}")

    def jacobian_dot(self, q: Any, dq: Any, frame: str = "body") -> np.ndarray:
        """Time derivative (6, n) of :meth:`jacobian` along ``dq`` (n,).

        Space: column i is ``[V_i, xi_i']`` with ``V_i = sum_{j<=i} xi_j' dq_j``
        (thesis eq. 2.26).  Body: ``Ad_{g^-1} (dJ_s - ad_{V_s} J_s)`` with the tool's
        spatial velocity ``V_s = J_s dq``.
        """
        kin = self._kin(q)
        dq = self._vec(dq, "dq")
        dJsr, V = _np.spatial_jacobian_dot(kin.Jsr, dq)
        if frame == "space":
            return np.ascontiguousarray(dJsr.T)
        if frame == "body":
            adT = (V[-1] @ _np.AD36).reshape(6, 6)
            return _np.inv_adjoint_apply(kin.g, dJsr.T - adT @ kin.Js)
        raise ValidationError("frame", f"must be 'body' or 'space', got {frame!r}")

    def planar_fk(self, q: Any) -> np.ndarray:
        """Planar tool pose (3, 3) of a planar chain (see :attr:`is_planar`):
        ``[[R, p], [0, 1]]`` with the tool's in-plane rotation R (2, 2) and
        position p (2,) m in base coordinates.  In SE(2) when the tool z axis is
        the base z axis; if it is flipped (a tool frame turned half a turn about
        an in-plane axis) R is a reflection."""
        self._need_planar()
        g = self._kin(q).g
        return np.array([[g[0, 0], g[0, 1], g[0, 3]], [g[1, 0], g[1, 1], g[1, 3]],
                         [0.0, 0.0, 1.0]])

    def planar_jacobian(self, q: Any, frame: str = "body") -> np.ndarray:
        """Planar Jacobian (3, n), rows ``(v_x, v_y, w_z)``: rows (0, 1, 5) of
        :meth:`jacobian` for a planar chain (chapters 4-5).

        Raises :class:`~gforce.errors.ValidationError` for a non-planar chain.
        """
        self._need_planar()
        return self.jacobian(q, frame)[[0, 1, 5]]

    def _need_planar(self) -> None:
        if not self.is_planar:
            raise ValidationError(
                "chain",
                "not a planar chain (joint axes must be along z, motion in the xy-plane, "
                "tool z axis along base z)",
            )

    # ------------------------------------------------------------------ #
    # Dynamics                                                            #
    # ------------------------------------------------------------------ #

    def _inertias(self, kin: _Kinematics) -> np.ndarray:
        """Link spatial inertias (n, 6, 6) in base coordinates at q (cached).

        ``G_i^s = Ad_{g_i^-1}^T G_i Ad_{g_i^-1}`` for the link frame pose
        ``g_i(q)``: ``[[m I3, -m hat(c)], [m hat(c), R I_c R^T - m hat(c)^2]]``.
        """
        if kin.Gs is not None:
            return kin.Gs
        Gs = _np.spatial_link_inertias(kin.T, self._Lc, self._m, self._mI, self._Ic)
        kin.Gs = Gs
        return Gs

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Inertia matrix ``M(q)`` (n, n) of eq. (2.62), kg m^2 / kg.

        Composite rigid bodies in base coordinates:
        ``M_jk = xi_j'^T (sum_{i >= max(j, k)} G_i^s) xi_k'``, which equals the
        thesis' ``m_ij`` (§2.4.3) and ``sum_i J_i^T M_i J_i``.
        """
        self._need_inertia()
        kin = self._kin(q)
        if kin.M is None:
            kin.M = self._crba(kin)
        return kin.M.copy()

    def _crba(self, kin: _Kinematics) -> np.ndarray:
        """Composite rigid bodies: ``M`` (n, n) at ``kin`` (see :meth:`mass_matrix`)."""
        eng = self._engine
        if eng is not None:
            eng.run(_chain_kernel.MASS)
            return eng.M
        return _np.composite_mass_matrix(self._inertias(kin), kin.Jsr, self._lower)

    def _gravity(self, gravity: Any) -> np.ndarray:
        if gravity is _DEFAULT_GRAVITY:
            return _DEFAULT_GRAVITY_ARRAY
        return as_array(gravity, "gravity", (3,))

    def _ftip_spatial(self, kin: _Kinematics, f_tip: Any) -> np.ndarray:
        """Tool wrench (f, m) in the tool frame -> base coordinates, ``Ad_{g^-1}^T F``."""
        return _np.tool_wrench_in_base(kin.g, as_array(f_tip, "f_tip", (6,)))

    def _rnea(
        self, kin: _Kinematics, dq: np.ndarray, ddq: np.ndarray | None, g: np.ndarray,
        f_tip: Any,
    ) -> np.ndarray:
        """Recursive Newton-Euler in base coordinates (eqs. 2.44-2.56 for n links).

        Outward: spatial velocities ``V_i = V_{i-1} + xi_i' dq_i`` and accelerations
        ``A_i = A_{i-1} + xi_i' ddq_i + [V_i, xi_i'] dq_i`` with ``A_0 = (-gravity, 0)``.
        Link wrenches ``F_i = G_i^s A_i - ad_{V_i}^T G_i^s V_i`` (eq. 2.47 in base
        coordinates).  Inward: ``tau_j = <xi_j', sum_{i >= j} F_i + F_tip>``.
        """
        eng = self._engine
        if eng is not None:
            return self._rnea_compiled(eng, dq, ddq, g, f_tip)
        F_tip = None if f_tip is None else self._ftip_spatial(kin, f_tip)
        return _np.newton_euler(kin.Jsr, self._inertias(kin), dq, ddq, g, F_tip)

    @staticmethod
    def _write_gravity(eng: _chain_kernel.ChainKernel, g: np.ndarray) -> None:
        """``g`` (3,) into the kernel's input (skipped for the default, already there)."""
        if g is not eng.gravity_of:
            eng.gravity[:] = g
            eng.gravity_of = g if g is _DEFAULT_GRAVITY_ARRAY else None

    def _rnea_compiled(self, eng: _chain_kernel.ChainKernel, dq: np.ndarray,
                       ddq: np.ndarray | None, g: np.ndarray, f_tip: Any) -> np.ndarray:
        """:meth:`_rnea` by the kernel, at the q of its last forward pass."""
        what = _chain_kernel.RNEA
        eng.dq[:] = dq
        self._write_gravity(eng, g)
        if ddq is not None:
            eng.ddq[:] = ddq
            what |= _chain_kernel.DDQ
        if f_tip is not None:
            eng.ftip[:] = as_array(f_tip, "f_tip", (6,))
            what |= _chain_kernel.FTIP
        eng.run(what)                             # inputs checked finite by the callers
        return eng.tau.copy()

    def inverse_dynamics(
        self,
        q: Any,
        dq: Any,
        ddq: Any,
        gravity: Any = GRAVITY,
        f_tip: Any = None,
    ) -> np.ndarray:
        """Joint torques/forces (n,) ``tau = M ddq + N(q, dq) + J_b^T f_tip`` (eq. 2.64).

        ``q``, ``dq``, ``ddq`` (n,) in rad, rad/s, rad/s^2 (m, m/s, m/s^2 for
        prismatic joints); ``gravity`` (3,) m/s^2 in the base frame; ``f_tip``
        (6,) ``(f, m)`` in N, N m: the wrench exerted **by the tool on the
        environment**, in the tool frame (thesis eq. 2.51), or None.
        """
        self._need_inertia()
        kin = self._kin(q)
        dq = self._vec(dq, "dq")
        ddq = self._vec(ddq, "ddq")
        return self._rnea(kin, dq, ddq, self._gravity(gravity), f_tip)

    def bias_forces(
        self, q: Any, dq: Any, gravity: Any = GRAVITY
    ) -> np.ndarray:
        """``N(q, dq)`` (n,) of eq. (2.64): Coriolis, centrifugal and gravity terms
        (``inverse_dynamics`` with ``ddq = 0`` and no tip wrench)."""
        self._need_inertia()
        kin = self._kin(q)
        dq = self._vec(dq, "dq")
        return self._rnea(kin, dq, None, self._gravity(gravity), None)

    def gravity_torques(self, q: Any, gravity: Any = GRAVITY) -> np.ndarray:
        """Gravity part of ``N`` (n,): the torques that hold the chain still at q."""
        self._need_inertia()
        kin = self._kin(q)
        return self._rnea(kin, np.zeros(self._n), None, self._gravity(gravity), None)

    def forward_dynamics(
        self,
        q: Any,
        dq: Any,
        tau: Any,
        gravity: Any = GRAVITY,
        f_tip: Any = None,
    ) -> np.ndarray:
        """Joint accelerations ``ddq = M^-1 (tau - N - J_b^T f_tip)`` (n,) (eq. 2.64).

        Same units and ``f_tip`` convention as :meth:`inverse_dynamics`.
        """
        self._need_inertia()
        kin = self._kin(q)
        dq = self._vec(dq, "dq")
        tau = self._vec(tau, "tau")
        rhs = tau - self._rnea(kin, dq, None, self._gravity(gravity), f_tip)
        M = self.mass_matrix(q)
        return np.linalg.solve(M, rhs)

    def kinetic_energy(self, q: Any, dq: Any) -> float:
        """``K = 0.5 dq^T M(q) dq`` (eq. 2.62), J."""
        dq = self._vec(dq, "dq")
        return 0.5 * float(dq @ self.mass_matrix(q) @ dq)

    def potential_energy(self, q: Any, gravity: Any = GRAVITY) -> float:
        """Gravitational potential ``-sum_i m_i gravity . c_i(q)`` (J), ``c_i`` the CoMs."""
        self._need_inertia()
        kin = self._kin(q)
        g = self._gravity(gravity)
        c = (kin.T[1:] @ self._Lc)[:, :3, 3]
        return -float(self._m @ (c @ g))

    # ------------------------------------------------------------------ #
    # The per-tick fast path                                              #
    # ------------------------------------------------------------------ #

    def kinematics(self, q: Any, dq: Any = None, gravity: Any = GRAVITY, *,
                   out: ChainKinematics | None = None) -> ChainKinematics:
        """Tool pose, both Jacobians and, with link inertias, ``M(q)`` and (given
        ``dq``) ``N(q, dq)`` in one pass -- one C call with the compiled engine.

        The same numbers as :meth:`fk`, :meth:`jacobian` (both frames),
        :meth:`mass_matrix` and :meth:`bias_forces`; ``q``, ``dq`` (n,) rad, rad/s
        (m, m/s), ``gravity`` (3,) m/s^2 in the base frame, checked as they are.
        ``out``: a :class:`ChainKinematics` this chain made, overwritten in place
        and returned (the per-tick form: nothing is allocated); else a new one.

        >>> import numpy as np
        >>> arm = Chain.planar([1.0, 1.0], masses=[1.0, 1.0])
        >>> k = arm.kinematics([0.1, 0.2], [0.0, 1.0])
        >>> bool(np.allclose(k.M, arm.mass_matrix([0.1, 0.2])))
        True
        >>> arm.kinematics([0.3, 0.4], out=k) is k, k.N is None
        (True, True)
        """
        if out is None:
            out = ChainKinematics(self)
        elif type(out) is not ChainKinematics or out._chain is not self:
            raise ValidationError("out", "expected a ChainKinematics made by this chain "
                                  "(chain.kinematics(q, ...) returns one)",
                                  value=type(out).__name__)
        dyn = self._has_inertia
        eng = self._engine
        if eng is None:
            return self._kinematics_numpy(q, dq, gravity, out)
        shape = eng.shape
        if type(q) is not np.ndarray or q.dtype is not _F64 or q.shape != shape:
            q = self._vec(q, "q")
        eng.q[:] = q
        what = _chain_kernel.FORWARD | _chain_kernel.SPACE
        if dyn:
            what |= _chain_kernel.MASS
            if dq is not None:
                if type(dq) is not np.ndarray or dq.dtype is not _F64 or dq.shape != shape:
                    dq = self._vec(dq, "dq")
                eng.dq[:] = dq
                self._write_gravity(eng, self._gravity(gravity))
                what |= _chain_kernel.RNEA
        self._ckin.key = b""                      # the kernel's state is this q's now
        if out._kernel is not eng:                # (once; kept alive by out)
            out._kernel, out._ptrs = eng, eng.pointers(out._buf)
        if eng.run(what, out._ptrs):
            self._vec(q, "q")                     # a non-finite q or dq: raise, naming it
            self._vec(dq, "dq")
        out.N = out._views[4] if dyn and dq is not None else None
        return out

    def _kinematics_numpy(self, q: Any, dq: Any, gravity: Any,
                          out: ChainKinematics) -> ChainKinematics:
        """:meth:`kinematics` by the NumPy engine."""
        kin = self._kin(q)
        np.copyto(out.pose, kin.g)
        np.copyto(out.J_space, kin.Js)
        if kin.Jb is None:
            kin.Jb = _np.inv_adjoint_apply(kin.g, kin.Js)
        np.copyto(out.J_body, kin.Jb)
        out.N = None
        if self._has_inertia:
            if kin.M is None:
                kin.M = self._crba(kin)
            np.copyto(out._views[3], kin.M)
            if dq is not None:
                dq = self._vec(dq, "dq")
                np.copyto(out._views[4], self._rnea(kin, dq, None, self._gravity(gravity),
                                                    None))
                out.N = out._views[4]
        return out


