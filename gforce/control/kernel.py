"""The compiled per-tick kernel of :class:`gforce.control.dynamics.HandObjectDynamics`.

One C function evaluates, for every finger, the product of exponentials and
the spatial joint twists, the velocities and bias accelerations, a recursive
Newton-Euler pass for ``N`` and composite rigid bodies for ``M`` (those four
are the chain kernel's own functions, :mod:`gforce._chain_kernel`: the
library is compiled from its source followed by the hand's), the hand
Jacobian rows and ``c_h`` at each contact, and the object's ``C_o + N_o`` --
the same algorithm, term for term, as the NumPy path of
:meth:`~gforce.control.dynamics.HandObjectDynamics.update` (a test holds them
equal to round-off).  A second entry point, ``gfk_tick`` (:class:`LawKernel`),
runs that update and then the coordinated law of
:class:`~gforce.control.coordinated.CoordinatedController` -- the position loop
(roll-pitch-yaw, SO(3) or planar, as :mod:`gforce.control.orientation`) and
Theorem 5.1 / 5.2 solved per finger block of ``J_h`` and ``M`` -- in the same
call.  The structure (joint types, twists, link centres of mass and inertias,
contact frames, row selections; the law's constants) is packed once into arrays;
every tick only ``(q, q', g_po, V)`` (and the desired motion) are copied into
input buffers and one function is called through :mod:`ctypes`.  Fingers of any number of
joints (the workspace is sized per hand).

The C source is fixed (it does not depend on the hand): it is compiled once
per machine with the system C compiler and cached by :mod:`gforce._cbuild`
in ``<cache>/control/<key>/`` (``$GFORCE_CACHE_DIR``, default
``~/.cache/gforce``); a cached build loads without a compiler.  When a
build is needed and no compiler works, :func:`load_kernel` raises
:class:`~gforce.errors.CompilerUnavailable` and the dynamics fall back to NumPy.
"""

from __future__ import annotations

import ctypes
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .. import _chain_kernel
from ..errors import BackendError

__all__ = ["C_SOURCE", "KERNEL_ABI", "PARAMETRISATION_CODES", "TICK_STATUS", "load_kernel",
           "pack_structure", "HandKernel", "LawKernel"]

#: Version of the kernel's C interface; part of the cache key.
KERNEL_ABI = 5
_LIB = "libgforce_hand.so"


def _source(name: str) -> str:
    """A C source file of this package (package data, read once at import)."""
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


#: The kernel's C source: gforce's chain kernel (:func:`gforce._chain_kernel.c_source`,
#: the one implementation of a chain's forward pass, RNEA and CRBA in C) followed by the
#: hand-object part and the coordinated law.
C_SOURCE = (_chain_kernel.c_source() + "\n" + _source("_hand_kernel.c") + "\n"
            + _source("_law_kernel.c"))


def pack_structure(k: int, m: int, n: int, planar: bool, finger_joints: list[int],
                   joint_offsets: list[int], row_offsets: list[int],
                   selections: list[list[int]], types: np.ndarray, gravity: np.ndarray,
                   object_mass: float, object_inertia: np.ndarray, R_oc: np.ndarray,
                   p_oc: np.ndarray, S: np.ndarray, LcR: np.ndarray, Lcp: np.ndarray,
                   masses: np.ndarray, Ic: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's integer and float structure arrays (layout in :data:`C_SOURCE`; the
    per-joint part is :func:`gforce._chain_kernel.joint_records`' layout).

    Per-joint arrays are padded to ``L = max(finger_joints)``: ``types`` (k, L)
    (1 revolute), ``S`` (k, L, 6), ``LcR`` (k, L, 3, 3), ``Lcp`` (k, L, 3),
    ``masses`` (k, L), ``Ic`` (k, L, 3, 3); ``R_oc`` (k, 3, 3), ``p_oc`` (k, 3);
    ``selections[i]`` the rows (0-5 of ``(v, w)`` in the contact frame) contact
    ``i`` keeps; planar object inertia as a scalar.
    """
    L = int(types.shape[1])
    ip = [k, m, n, int(planar), L]
    for i in range(k):
        sel = list(selections[i]) + [0] * (6 - len(selections[i]))
        ip += [finger_joints[i], joint_offsets[i], row_offsets[i], len(selections[i])] + sel
    ip += [int(v) for v in types.ravel()]
    Io = np.zeros(9)
    if planar:
        Io[8] = float(object_inertia)
    else:
        Io[:] = np.asarray(object_inertia, dtype=float).ravel()
    dp = [np.asarray(gravity, dtype=float), [float(object_mass)], Io]
    for i in range(k):
        dp += [R_oc[i].ravel(), p_oc[i]]
    Lc = np.zeros((k * L, 4, 4))
    Lc[:, :3, :3] = LcR.reshape(k * L, 3, 3)
    Lc[:, :3, 3] = Lcp.reshape(k * L, 3)
    dp.append(_chain_kernel.joint_records(S.reshape(k * L, 6), Lc, masses.ravel(),
                                          Ic.reshape(k * L, 3, 3)).ravel())
    return (np.ascontiguousarray(ip, dtype=np.intc),
            np.ascontiguousarray(np.concatenate(dp), dtype=np.float64))


def load_kernel() -> tuple[ctypes.CDLL, Path]:
    """The compiled kernel (built and cached on first use): ``(library, path)``.

    Built and cached by :mod:`gforce._cbuild` (component ``"control"``): a
    cached build loads without a compiler.  Raises
    :class:`~gforce.errors.CompilerUnavailable` when a build is needed and there
    is no working C compiler, and a :class:`~gforce.errors.BackendError` if the
    build fails.
    """
    from .. import _cbuild

    lib, info = _cbuild.build_library(C_SOURCE, component="control", lib_name=_LIB,
                                      abi=KERNEL_ABI, check=_check)
    return lib, Path(info.library)


def _check(lib: ctypes.CDLL) -> None:
    lib.gfk_abi.restype = ctypes.c_int
    if lib.gfk_abi() != KERNEL_ABI:
        raise OSError(f"kernel ABI {lib.gfk_abi()}, expected {KERNEL_ABI}")
    lib.gfk_update.restype = ctypes.c_int
    lib.gfk_tick.restype = ctypes.c_int


class HandKernel:
    """The structure arrays and buffers of one hand, bound to the compiled kernel.

    ``run(q, dq, pose, twist)`` fills :attr:`out` (views ``M``, ``N``, ``J``,
    ``ch``, ``bo`` and ``mu``, the finger blocks' normalised determinants) in place.
    """

    def __init__(self, ip: np.ndarray, dp: np.ndarray, m: int, n: int, d: int,
                 k: int) -> None:
        self.lib, self.path = load_kernel()
        self.ip, self.dp = ip, dp
        self.m, self.n, self.d = m, n, d
        L = int(ip[4])
        self.ws = np.zeros(16 * (L + 1) + 54 * L)
        self.inp = np.zeros(2 * m + 16 + d)
        self.out = np.zeros(m * m + m + n * m + n + d + k)
        o = self.out
        self.M = o[:m * m].reshape(m, m)
        self.N = o[m * m:m * m + m]
        self.J = o[m * m + m:m * m + m + n * m].reshape(n, m)
        self.ch = o[m * m + m + n * m:m * m + m + n * m + n]
        self.bo = o[m * m + m + n * m + n:m * m + m + n * m + n + d]
        self.mu = o[m * m + m + n * m + n + d:]
        self._q = self.inp[:m]
        self._dq = self.inp[m:2 * m]
        self._pose = self.inp[2 * m:2 * m + 16].reshape(4, 4)
        self._tw = self.inp[2 * m + 16:]
        self._ptrs = _chain_kernel.pointers(ip, dp, self.inp, self.out, self.ws)
        self._fn = self.lib.gfk_update

    def run(self, q: Any, dq: Any, pose: Any, twist: Any) -> None:
        """Evaluate the dynamics terms at one state (no checks: the per-tick path)."""
        self._q[:] = q
        self._dq[:] = dq
        self._pose[:] = pose
        self._tw[:] = twist
        if self._fn(self._ptrs) != 0:
            raise BackendError("control kernel: the structure arrays are inconsistent "
                               "(a finger's joint count outside 1..L)")


#: The parametrisation codes of ``gfk_tick`` (by class name of
#: :mod:`gforce.control.orientation`'s parametrisations).
PARAMETRISATION_CODES = {"PlanarAngle": 0, "RollPitchYaw": 1, "ExponentialSO3": 2}
#: ``gfk_tick``'s return codes (0: the tick ran).
TICK_STATUS = {1: "a state input is not finite", 2: "a finger block's measure is below the "
               "tolerance", 3: "roll-pitch-yaw singularity", 4: "a block of J_h (J_h J_h^T) "
               "is singular", -1: "inconsistent structure"}


class LawKernel:
    """The coordinated law of Theorems 5.1 / 5.2 on a :class:`HandKernel` (``gfk_tick``).

    One C call evaluates the dynamics (``gfk_update``), the position loop of the
    parametrisation (``param`` a :data:`PARAMETRISATION_CODES` value) and, per
    finger block of ``J_h`` and ``M``, ``q''_ref``, ``tau0 = M q''_ref + N`` and the
    analytic torque ``tau0 + J_h^T x_ref``.  Built once per controller from the
    constants: ``law`` 1 (thm5.1) or 2 (thm5.2), ``thesis`` (eq. 5.39's internal
    motion, else the posture term ``K_np``, ``K_nv`` (1/s^2, 1/s) towards ``q_rest``
    (m,)), ``G`` (d, n), ``G_pinv`` (n, d), ``M_o`` (d, d), ``Kp``, ``Kv`` (d, d),
    ``rpy_tol`` (least ``|cos phi_2|``) and ``measure_tol`` (least finger-block
    measure).

    Per tick: the state goes into the hand kernel's input views, the desired
    pose, twist and acceleration into :attr:`g_d`, :attr:`V_d`, :attr:`A_d` (one
    view of the three: :attr:`desired`, what ``Trajectory.at_into`` fills; or, with
    ``desired`` 1 (an ``RPYTrajectory``) or 2 (a ``PlanarTrajectory``) of a
    ``SinusoidPath`` with coefficients ``path_coefficients`` (3 c, 3), ``omega``
    and ``phase``, only the time into :attr:`t`: the kernel evaluates the path) (and
    :attr:`x_od`, :attr:`corr` -- ``K_I int e_f`` for eq. 5.39's ``y`` -- when they
    change), then :meth:`run` returns 0 (outputs in :attr:`V_ref`, :attr:`e_p`,
    :attr:`e_v`, :attr:`w`, :attr:`x_ref`, :attr:`qdd`, :attr:`tau0`, :attr:`tau`)
    or a :data:`TICK_STATUS` code.
    """

    def __init__(self, hand: HandKernel, *, law: int, thesis: bool, param: int,
                 G: np.ndarray, G_pinv: np.ndarray, M_o: np.ndarray, Kp: np.ndarray,
                 Kv: np.ndarray, kp: float, kv: float, q_rest: np.ndarray, rpy_tol: float,
                 measure_tol: float, desired: int = 0, omega: float = 0.0,
                 phase: float = 0.0, path_coefficients: np.ndarray | None = None) -> None:
        m, n, d = hand.m, hand.n, hand.d
        self.hand = hand
        self.lip = np.array([law, int(thesis), param, 1, desired], dtype=np.intc)
        K = np.zeros(0) if path_coefficients is None else path_coefficients
        self.ldp = np.ascontiguousarray(np.concatenate([
            np.asarray(G, dtype=float).ravel(), np.asarray(G_pinv, dtype=float).ravel(),
            np.asarray(M_o, dtype=float).ravel(), np.asarray(Kp, dtype=float).ravel(),
            np.asarray(Kv, dtype=float).ravel(), [kp, kv, rpy_tol, measure_tol],
            np.asarray(q_rest, dtype=float).ravel(), [omega, phase],
            np.asarray(K, dtype=float).ravel()]))
        self.lin = np.zeros(16 + 2 * d + 2 * n + 1)
        self.lout = np.zeros(4 * d + n + 3 * m)
        li, lo = self.lin, self.lout
        self.desired = li[:16 + 2 * d]
        self.g_d = li[:16].reshape(4, 4)
        self.V_d, self.A_d = li[16:16 + d], li[16 + d:16 + 2 * d]
        self.x_od, self.corr = li[16 + 2 * d:16 + 2 * d + n], li[16 + 2 * d + n:-1]
        self.t = li[-1:]
        self.V_ref, self.e_p, self.e_v, self.w = (lo[i * d:(i + 1) * d] for i in range(4))
        o = 4 * d
        self.x_ref = lo[o:o + n]
        self.qdd, self.tau0, self.tau = (lo[o + n + i * m:o + n + (i + 1) * m]
                                         for i in range(3))
        self._ptrs = _chain_kernel.pointers(hand.ip, hand.dp, hand.inp, hand.out, hand.ws,
                                            self.lip, self.ldp, self.lin, self.lout)
        self._fn = hand.lib.gfk_tick

    def run(self) -> int:
        """``gfk_tick`` on the inputs in place (no checks: the per-tick path)."""
        return self._fn(self._ptrs)
