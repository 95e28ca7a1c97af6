"""The compiled plant kernel: the constrained hand + object dynamics and one RKMK step in C.

:class:`~gforce.sim.plant.Plant` evaluates its dynamics with the chains'
own NumPy methods (``Chain.mass_matrix``, ``bias_forces``, ``jacobian``, ...)
-- clear, checked, and about 0.3 ms per evaluation, most of it Python
overhead.  This module is the same mathematics written once more, in C, for
the simulator's inner loop:

* every finger in the **palm** frame: the product of exponentials of the
  palm-frame joint twists ``Ad_base xi_j`` (eq. 2.28), the spatial joint
  twists ``xi_j' = Ad_{T_{j-1}} xi_j``, link inertias in palm coordinates, the
  mass matrix by composite rigid bodies and ``N(q, q')`` (Coriolis,
  centrifugal, gravity) by a recursive Newton-Euler pass (eqs. 2.44-2.62);
* the fingertip material point's Jacobian and velocity-product acceleration,
  the object point's velocity and acceleration from the body twist (eq. 2.9),
  the Baumgarte-stabilised fixed-contact constraint (eqs. 3.57, 5.15);
* the object's Newton-Euler equation with gravity and an external wrench
  (eq. 5.17), and the KKT system solved by the Schur complement on the
  multipliers (block Cholesky of each finger's ``M_i``; the multipliers are
  the contact forces, eq. 5.18); the constraint Schur complement's Cholesky
  factor reports dependent constraints exactly as the NumPy path does;
* ``gfp_step``: one explicit Runge-Kutta-Munthe-Kaas step on ``R^m x R^m x
  SE(3) x R^d`` with the tableau of :data:`gforce.sim.integrator.METHODS`
  (``dexp^{-1}`` truncated after the second bracket, as
  :func:`gforce.sim.integrator.rkmk_step`), the external wrench given in the
  palm frame per stage and turned into the body frame at each stage's pose.

Nothing here depends on :mod:`gforce.control` (the controller's model): the
structure comes from the plant's ``Hand``, ``Object`` and contacts only, and
tests hold the kernel equal to the NumPy plant to round-off.

The C source is fixed (the structure is data, packed once by
:func:`pack_structure`); it is compiled once per machine by the project's
build helper (:func:`gforce._cbuild.build_library`, component ``"sim"``,
cached under ``$GFORCE_CACHE_DIR/sim``, default ``~/.cache/gforce/sim``; a
cached build loads without a compiler).  When a build is needed and there is
no C compiler, :func:`load_kernel` raises
:class:`~gforce.errors.CompilerUnavailable` and the plant stays on NumPy.
"""

from __future__ import annotations

import ctypes
from importlib import resources
from typing import Any

import numpy as np

from .. import lie
from ..errors import ValidationError
from .integrator import METHODS

__all__ = ["C_SOURCE", "KERNEL_ABI", "MAX_JOINTS", "MAX_FINGERS", "MAX_STAGES",
           "load_kernel", "pack_structure", "rigid_body_parts", "PlantKernel", "STATUS"]

#: Version of the kernel's C interface; part of the cache key.
KERNEL_ABI = 1
#: Most joints per finger, fingers and Runge-Kutta stages the kernel accepts.
MAX_JOINTS = 16
MAX_FINGERS = 8
MAX_STAGES = 4
_LIB = "libgforce_plant.so"
#: The kernel's return codes.
STATUS = {0: "ok", 1: "singular constraints", 2: "not finite", 3: "mass matrix not positive",
          4: "structure beyond the kernel's limits"}

#: The kernel's C source (package data ``_plant_kernel.c``, read once at import).
C_SOURCE = "\n" + resources.files(__package__).joinpath("_plant_kernel.c").read_text(
    encoding="utf-8")


def rigid_body_parts(G: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """``(m, c, I_c)`` of a spatial inertia ``G`` (6, 6) ``[[m I, -m hat(c)], [m hat(c),
    I_c - m hat(c)^2]]``: mass (kg), centre of mass (3,) m, inertia about it (3, 3) kg m^2.

    >>> from gforce.chain import spatial_inertia
    >>> m, c, Ic = rigid_body_parts(spatial_inertia(2.0, 0.5, [0.1, 0.0, 0.0]))
    >>> m, c.tolist(), Ic.diagonal().tolist()
    (2.0, [0.1, 0.0, 0.0], [0.5, 0.5, 0.5])
    """
    m = float(G[0, 0])
    c = lie.vee(G[3:, :3]) / m
    C = lie.hat(c)
    return m, c, G[3:, 3:] + m * (C @ C)


def pack_structure(plant: Any) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's integer and float structure arrays for a :class:`~gforce.sim.plant.Plant`.

    Layout in :data:`C_SOURCE` (``ip``, ``dp``).  Every finger is moved to the
    palm frame once here: joint twists ``Ad_base xi_j`` (6,), the link centre
    of mass frames ``base L_j (I, c_j)`` at home, the fingertip material point
    at home ``base g_0 p_tip``.  Raises :class:`~gforce.errors.ValidationError`
    beyond :data:`MAX_FINGERS` fingers or :data:`MAX_JOINTS` joints a finger.
    """
    hand = plant.hand
    k, m, d = plant.k, plant.m, plant.d
    if k > MAX_FINGERS:
        raise ValidationError("hand", f"the compiled plant holds at most {MAX_FINGERS} "
                              f"fingers, got {k}", value=k)
    osel = [0, 1, 5] if plant.planar else list(range(6))
    nj, jo, rev = [], [], []
    joints = []
    tips = []
    for i, f in enumerate(hand.fingers):
        ch = f.chain
        if ch.n > MAX_JOINTS:
            raise ValidationError("hand", f"the compiled plant holds at most {MAX_JOINTS} "
                                  f"joints a finger, got {ch.n}", index=i, value=ch.n)
        nj.append(ch.n)
        jo.append(int(hand.joint_offsets[i]))
        rev += [1 if t == "R" else 0 for t in ch.joint_types]
        S = (f.base_adjoint @ ch.twists.T).T
        for j in range(ch.n):
            mass, c, Ic = rigid_body_parts(ch.link_inertias[j])
            Lp = f.base @ ch.link_frames[j]
            joints.append(np.concatenate([S[j], Lp[:3, :3].ravel(), Lp[:3, :3] @ c + Lp[:3, 3],
                                          [mass], Ic.ravel()]))
        tool = f.base @ ch.home
        tips.append(tool[:3, :3] @ plant.tip_points[i] + tool[:3, 3])
    Io = np.zeros((3, 3))
    if plant.planar:
        Io[2, 2] = float(plant.inertia[0, 0])
    else:
        Io[:] = plant.inertia
    Mo = plant.M_o
    poc = np.zeros((k, 3))
    poc[:, :plant.pdim] = plant.p_oc
    Roc = np.zeros((k, 3, 3))
    Roc[:, :plant.pdim, :plant.pdim] = plant.R_oc
    if plant.planar:
        Roc[:, 2, 2] = 1.0
    ip = [k, m, int(plant.planar), d, *nj, *jo, *osel, *rev]
    dp = [plant.gravity, [plant.drift_omega, plant.mass], Io.ravel(), Mo.ravel(),
          np.linalg.inv(Mo).ravel(), poc.ravel(), Roc.ravel(), np.ravel(tips),
          np.ravel(joints)]
    return (np.ascontiguousarray(ip, dtype=np.intc),
            np.ascontiguousarray(np.concatenate(dp), dtype=np.float64))


def load_kernel() -> ctypes.CDLL:
    """The compiled plant kernel, built and cached on first use.

    Built and cached by :mod:`gforce._cbuild` (component ``"sim"``): a cached
    build loads without a compiler.  Raises
    :class:`~gforce.errors.CompilerUnavailable` when a build is needed and
    there is no working C compiler, and another
    :class:`~gforce.errors.BackendError` if the build fails.
    """
    from .. import _cbuild

    lib, _ = _cbuild.build_library(C_SOURCE, component="sim", lib_name=_LIB, abi=KERNEL_ABI,
                                   check=_check)
    return lib


def _check(lib: ctypes.CDLL) -> None:
    """Raise :class:`OSError` unless ``lib`` is this kernel; declare its functions."""
    lib.gfp_abi.restype = ctypes.c_int
    if lib.gfp_abi() != KERNEL_ABI:
        raise OSError(f"plant kernel ABI {lib.gfp_abi()}, expected {KERNEL_ABI}")
    for name, nargs in (("gfp_eval", 6), ("gfp_step", 7)):
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_void_p] * nargs


class PlantKernel:
    """One plant's structure and buffers, bound to the compiled kernel.

    Buffers (NumPy views, written in place): the state :attr:`y` with views
    :attr:`q`, :attr:`dq` (m,), :attr:`g` (4, 4), :attr:`V` (d,); the torques
    :attr:`tau` (m,); the palm-frame external wrench per Runge-Kutta stage
    :attr:`wrench` (:data:`MAX_STAGES`, d); the outputs :attr:`ddq` (m,),
    :attr:`dV` (d,), :attr:`lam` (k pd,) palm frame, :attr:`x` (n,) contact
    frames, :attr:`contact_wrench` (d,) body frame and :attr:`aux` (4,) =
    (position residual m, velocity residual m/s, kinetic J, potential J).

    :meth:`evaluate` fills the outputs at :attr:`y`; :meth:`step` fills them at
    :attr:`y` and then advances :attr:`y` by one RKMK step.  Both return the
    kernel's status (0 ok, see :data:`STATUS`); neither checks its input (the
    per-step path).
    """

    def __init__(self, plant: Any, lib: ctypes.CDLL | None = None) -> None:
        self.lib = load_kernel() if lib is None else lib
        self.ip, self.dp = pack_structure(plant)
        m, d, nc = plant.m, plant.d, plant.k * plant.pdim
        self.m, self.d = m, d
        self.y = np.zeros(2 * m + 16 + d)
        self.q, self.dq = self.y[:m], self.y[m:2 * m]
        self.g = self.y[2 * m:2 * m + 16].reshape(4, 4)
        self.V = self.y[2 * m + 16:]
        self.tau = np.zeros(m)
        self.wrench = np.zeros((MAX_STAGES, d))
        self.out = np.zeros(m + d + 2 * nc + d + 4)
        o = self.out
        self.ddq, self.dV = o[:m], o[m:m + d]
        self.lam = o[m + d:m + d + nc]
        self.x = o[m + d + nc:m + d + 2 * nc]
        self.contact_wrench = o[m + d + 2 * nc:m + 2 * d + 2 * nc]
        self.aux = o[m + 2 * d + 2 * nc:]
        self._tab: dict[tuple[str, float], np.ndarray] = {}
        ptr = [ctypes.c_void_p(a.ctypes.data) for a in (self.ip, self.dp, self.y, self.tau,
                                                          self.wrench, self.out)]
        self._eval_args = (tuple(ptr), tuple(ptr[:4] + [None] + ptr[5:]))
        self._ptr = ptr
        self._eval = self.lib.gfp_eval
        self._step = self.lib.gfp_step
        self._step_args: dict[tuple[str, float, bool], tuple] = {}

    def tableau(self, method: str, h: float) -> np.ndarray:
        """The packed tableau ``(h, s, A (s, s), b (s,))`` of ``method`` for a step ``h``
        (s), as the kernel reads it; cached."""
        key = (method, float(h))
        tab = self._tab.get(key)
        if tab is None:
            A, b, _ = METHODS[method]
            s = len(b)
            Am = np.zeros((s, s))
            for i, row in enumerate(A):
                Am[i, :len(row)] = row
            tab = np.concatenate([[h, s], Am.ravel(), b])
            self._tab[key] = tab
        return tab

    def evaluate(self, wrench: bool = False) -> int:
        """Outputs at :attr:`y` under :attr:`tau` (and ``wrench[0]`` if ``wrench``)."""
        return self._eval(*self._eval_args[0 if wrench else 1])

    def step(self, method: str, h: float, wrench: bool = False) -> int:
        """Outputs at :attr:`y`, then :attr:`y` advanced by one step ``h`` (s) of
        ``method`` (stage ``i`` under ``wrench[i]`` if ``wrench``)."""
        key = (method, float(h), wrench)
        args = self._step_args.get(key)
        if args is None:
            tab = self.tableau(method, h)
            p = self._ptr
            args = (p[0], p[1], p[2], p[3], p[4] if wrench else None,
                    ctypes.c_void_p(tab.ctypes.data), p[5])
            self._step_args[key] = args
        return self._step(*args)
