"""The hand-object dynamics the coordinated laws need (thesis eqs. 5.14-5.25), per tick.

For a hand holding an object with fixed contacts (palm frame, SI units):

* fingers (eq. 5.23): ``M(q) q'' + N(q, q') = tau - J_h^T x``, ``M`` (m, m) the
  block-diagonal finger inertia (eq. 5.22), ``N`` (m,) Coriolis, centrifugal
  and gravity torques;
* object (eq. 5.17 with gravity): ``M_o V' + C_o(V) + N_o(g) = G x``, ``V`` its
  body twist, ``M_o = diag(m I, I_o)`` (d, d), ``C_o = (w x m v, w x I_o w)``
  and ``N_o = -(m R^T gravity, 0)`` (the frame at the centre of mass);
* the contact constraint (eqs. 5.14-5.15, ``G`` constant): ``J_h q' = G^T V``
  and ``J_h q'' + c_h = G^T V'`` with ``c_h = (d/dt J_h) q'`` (n,).

:class:`HandObjectDynamics` is built once from a
:class:`~gforce.control.system.HandObjectSystem` -- every finger's twists,
joint exponentials' coefficients, link masses, centres of mass and inertias
are stacked into arrays padded to the longest finger, and the contact frames
and ``G`` taken from the system's grasp -- and :meth:`HandObjectDynamics.update`
evaluates all fingers at once into preallocated :class:`DynamicsTerms`: by
default with the compiled kernel of :mod:`gforce.control.kernel` (one C call
for the forward pass, ``J_h``, ``c_h``, a recursive Newton-Euler pass for
``N`` and composite rigid bodies for ``M``), else in NumPy (the same forward
pass vectorised over fingers, ``J_h`` from the grasp's per-tick
:class:`~gforce.grasp.GraspState`).

``c_h`` is the contact-frame acceleration the fingertips have at ``q'' = 0``
minus what the rotating contact frame accounts for: per contact, with
``R_pc`` the contact frame and ``p_c`` the contact point in the palm,
``p_f' = v_s + w_s x p_c`` the fingertip point's velocity (``(v_s, w_s)`` the
finger's spatial tool twist) and ``w_o = R_po w`` the object's angular
velocity,

    ``c_h,i = B_i^T [R_pc^T (a_v + a_w x p_c + w_s x p_f' - w_o x p_f');
                     R_pc^T (a_w - w_o x w_s)]``

where ``(a_v, a_w) = J_s'(q, q') q'`` is the spatial bias acceleration.  On
the constraint this equals ``(d/dt J_h) q'`` (tests check it by finite
differences).

Reduced to the object (Remark 5.2; ``A = J_h M^-1 J_h^T``, any ``J_h`` of full
row rank): ``M~ V' + h~ = G A^-1 J_h M^-1 tau`` with the generalised inertia
``M~ = M_o + G A^-1 G^T`` (for a square ``J_h``: ``M_o + G J_h^-T M J_h^-1 G^T``)
and ``h~ = C~ + N~ = C_o + N_o + G A^-1 (J_h M^-1 N - c_h)``.

>>> import numpy as np
>>> from gforce.control.system import HandObjectSystem
>>> sys = HandObjectSystem.two_finger_planar()
>>> dyn = HandObjectDynamics(sys)
>>> s = sys.initial_state()
>>> terms = dyn.update(s.q, s.dq, s.pose, s.twist)
>>> terms.M.shape, terms.J_h.shape, (terms.b_o.round(3) + 0.0).tolist()
((4, 4), (4, 4), [0.0, 9.81, 0.0])
>>> bool(np.allclose(terms.J_h, sys.grasp(s.q, s.pose).J_h))
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import lie
from .._chain_numpy import AD36 as _AD36
from .._chain_numpy import HAT9 as _HAT9
from ..cones import wrench_basis
from ..grasp import GraspState
from .system import HandObjectSystem

__all__ = [
    "HandObjectDynamics",
    "DynamicsTerms",
    "ReducedDynamics",
    "object_inertia",
    "object_bias",
    "jacobian_measure",
]

_EYE3 = np.eye(3)
# hat(c) = reshape(c @ _HAT9, (3, 3)); ad_xi = reshape(xi @ _AD36, (6, 6)): the chain's tables


def object_inertia(mass: float, inertia: np.ndarray | float, planar: bool) -> np.ndarray:
    """``M_o`` of eq. 5.17: ``diag(m I3, I_o)`` (6, 6), planar ``diag(m, m, I_zz)`` (3, 3).

    ``mass`` kg; ``inertia`` (3, 3) kg m^2 about the centre of mass in the body
    frame (planar: the scalar ``I_zz``).
    """
    if planar:
        return np.diag([mass, mass, float(inertia)])
    Mo = np.zeros((6, 6))
    Mo[:3, :3] = mass * _EYE3
    Mo[3:, 3:] = inertia
    return Mo


def object_bias(mass: float, inertia: np.ndarray | float, V: np.ndarray, R_po: np.ndarray,
                gravity: np.ndarray, planar: bool) -> np.ndarray:
    """``C_o(V) + N_o`` (d,) of eq. 5.17 with gravity: ``(w x m v - m R^T g, w x I_o w)``.

    ``V`` (d,) the body twist (m/s, rad/s; planar ``(v_x, v_y, w_z)``); ``R_po``
    (3, 3) the object's orientation in the palm; ``gravity`` (3,) m/s^2 in the
    palm.  Units N, N m.  Planar: ``(-m w v_y, m w v_x, 0) - m (R^T g)_{xy}``.
    """
    gb = R_po.T @ gravity
    if planar:
        w = V[2]
        return np.array([-mass * (w * V[1] + gb[0]), mass * (w * V[0] - gb[1]), 0.0])
    v, w = V[:3], V[3:]
    Iw = inertia @ w
    return np.array([mass * (w[1] * v[2] - w[2] * v[1] - gb[0]),
                     mass * (w[2] * v[0] - w[0] * v[2] - gb[1]),
                     mass * (w[0] * v[1] - w[1] * v[0] - gb[2]),
                     w[1] * Iw[2] - w[2] * Iw[1], w[2] * Iw[0] - w[0] * Iw[2],
                     w[0] * Iw[1] - w[1] * Iw[0]])


def jacobian_measure(B: np.ndarray) -> np.ndarray:
    """How far a Jacobian block ``B`` (..., r, c), ``r <= c``, is from losing rank: in [0, 1].

    ``sqrt(det(B B^T)) / (|B|_F^2 / r)^(r/2)`` -- the product of the singular
    values over their root-mean-square to the power ``r``: 1 when they are all
    equal, 0 exactly when ``B`` is not of full row rank, invariant to scaling
    ``B``; about ``sqrt(r) sigma_min / sigma_max`` when one singular value is small.
    """
    r = B.shape[-2]
    if r == B.shape[-1]:
        num = np.abs(np.linalg.det(B))
    else:
        num = np.sqrt(np.abs(np.linalg.det(B @ B.swapaxes(-1, -2))))
    f2 = np.einsum("...ij,...ij->...", B, B) / r
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / f2 ** (0.5 * r)
    return np.where(f2 > 0, out, 0.0)


def _hat(a: np.ndarray) -> np.ndarray:
    """``hat(a)`` (..., 3, 3) of (..., 3) vectors."""
    return (a @ _HAT9).reshape(a.shape[:-1] + (3, 3))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products ``a x b`` of (..., 3) arrays: ``b hat(a)^T`` row by row."""
    return (b[..., None, :] @ _hat(a).swapaxes(-1, -2))[..., 0, :]


@dataclass
class DynamicsTerms:
    """The terms of eqs. 5.14-5.23 at one state (arrays owned by the
    :class:`HandObjectDynamics`, overwritten by its next ``update``; copy to keep).

    Attributes
    ----------
    M:
        (m, m) block-diagonal finger inertia, kg m^2.
    N:
        (m,) finger Coriolis, centrifugal and gravity torques, N m.
    J_h:
        (n, m) hand Jacobian (eq. 3.48) at ``(q, pose)``.
    c_h:
        (n,) ``(d/dt J_h) q'`` (module docstring), m/s^2 (rad/s^2).
    b_o:
        (d,) ``C_o + N_o`` of the object (eq. 5.17), N, N m.
    G, M_o:
        (d, n) grip Jacobian and (d, d) object inertia (constant).
    measure:
        (k,) each finger's block of ``J_h``: its :func:`jacobian_measure` (0: singular).
    """

    M: np.ndarray
    N: np.ndarray
    J_h: np.ndarray
    c_h: np.ndarray
    b_o: np.ndarray
    G: np.ndarray
    M_o: np.ndarray
    measure: np.ndarray

    def reduced(self) -> ReducedDynamics:
        """The dynamics reduced to the object (Remark 5.2), see :class:`ReducedDynamics`."""
        Minv_Jt = np.linalg.solve(self.M, self.J_h.T)
        A = self.J_h @ Minv_Jt
        AiG = np.linalg.solve(A, self.G.T)              # A^-1 G^T (n, d)
        Mt = self.M_o + self.G @ AiG
        JMN = self.J_h @ np.linalg.solve(self.M, self.N)
        h = self.b_o + AiG.T @ (JMN - self.c_h)
        B = AiG.T @ Minv_Jt.T                           # G A^-1 J_h M^-1 (d, m)
        return ReducedDynamics(Mt, h, B)


@dataclass(frozen=True)
class ReducedDynamics:
    """``M~ V' + h~ = B~ tau``: the hand-object system seen from the object (Remark 5.2).

    ``M~`` (d, d) the generalised inertia (positive definite), ``h~ = C~ + N~``
    (d,) its velocity and gravity terms, ``B~ = G A^-1 J_h M^-1`` (d, m).
    """

    M: np.ndarray
    h: np.ndarray
    B: np.ndarray


class HandObjectDynamics:
    """The terms of eqs. 5.14-5.23 for a :class:`HandObjectSystem`: built once, updated per tick.

    ``update(q, dq, pose, twist)`` returns the :class:`DynamicsTerms` (its own
    preallocated arrays).  Also exposes the constants ``G`` (d, n), its
    pseudo-inverse ``G_pinv`` (n, d), ``M_o`` (d, d) and the finger-block
    layout (``finger_rows``, ``finger_cols``: slices of ``J_h`` per finger).

    ``compiled``: evaluate with the compiled kernel of :mod:`gforce.control.kernel`
    (``True``: required; ``None``, the default: when a C compiler is available,
    else NumPy; ``False``: NumPy).  :attr:`compiled` says which one runs.
    """

    def __init__(self, system: HandObjectSystem, compiled: bool | None = None) -> None:
        self.system = system
        hand = system.hand
        k, m = hand.k, hand.m
        L = max(f.n for f in hand.fingers)
        self.k, self.m, self.L = k, m, L
        self.planar = system.planar
        self.d = system.d
        S = np.zeros((k, L, 6))
        B = np.zeros((k, L, 4, 3, 4))
        B[:, :, 0, :, :3] = _EYE3                    # padded joints: exp = identity
        mass = np.zeros((k, L))
        Ic = np.zeros((k, L, 3, 3))
        Lc = np.broadcast_to(np.eye(4), (k, L, 4, 4)).copy()
        valid = np.zeros((k, L), dtype=bool)
        offs = hand.joint_offsets
        gidx = np.zeros((k, L), dtype=int)
        for i, f in enumerate(hand.fingers):
            ch = f.chain
            Sf = (lie._adjoint(f.base) @ ch.twists.T).T   # palm-frame twists at home
            Lf = f.base @ ch.link_frames
            G6 = ch.link_inertias
            for j in range(ch.n):
                v, w = Sf[j, :3], Sf[j, 3:]
                S[i, j] = Sf[j]
                valid[i, j] = True
                gidx[i, j] = offs[i] + j
                if ch.joint_types[j] == "R":
                    W = lie._hat(w)
                    W2 = W @ W
                    x0 = np.cross(w, v)
                    B[i, j, 1, :, :3] = W
                    B[i, j, 1, :, 3] = -W @ x0
                    B[i, j, 2, :, :3] = W2
                    B[i, j, 2, :, 3] = -W2 @ x0
                else:
                    B[i, j, 3, :, 3] = v
                mj = float(G6[j, 0, 0])
                c = lie.vee(G6[j, 3:, :3]) / mj
                Hc = lie._hat(c)
                mass[i, j] = mj
                Ic[i, j] = G6[j, 3:, 3:] + mj * Hc @ Hc
                Lc[i, j, :3, 3] = Lf[j, :3, :3] @ c + Lf[j, :3, 3]
                Lc[i, j, :3, :3] = Lf[j, :3, :3]
        self._S = S
        self._B = B.reshape(k, L, 4, 12)
        self._VW = np.ascontiguousarray(np.stack([S[..., :3], S[..., 3:]], axis=-1))
        self._mass = mass
        self._mI = mass[..., None, None] * _EYE3
        self._Ic = Ic
        self._Lc = Lc
        self._lower = np.tril(np.ones((L, L), dtype=bool))
        self._valid = valid
        self._qsrc = np.flatnonzero(valid.ravel())             # positions in (k*L) of the joints
        self._qdst = gidx.ravel()[self._qsrc]                  # their global joint index
        rows, cols = np.nonzero(valid)
        # block-diagonal M: every (j, l) pair of valid joints of one finger
        mi, mj = [], []
        for i in range(k):
            js = np.flatnonzero(valid[i])
            for a in js:
                for b in js:
                    mi.append((i * L + a) * L + b)
                    mj.append(gidx[i, a] * m + gidx[i, b])
        self._msrc, self._mdst = np.array(mi), np.array(mj)
        self.finger_cols = [slice(int(offs[i]), int(offs[i + 1])) for i in range(k)]

        # -- contacts (structure from the grasp, built once) ---------------------
        grasp = system.grasp()
        self.G = grasp.G.copy()
        self.G.setflags(write=False)
        d, n = self.G.shape
        self.n = n
        self.cones = grasp.cones
        self.offsets = grasp.offsets
        R_oc = np.zeros((k, 3, 3))
        p_oc = np.zeros((k, 3))
        for i in range(k):
            if self.planar:
                R_oc[i, :2, :2] = grasp.rotations[i]
                R_oc[i, 2, 2] = 1.0
                p_oc[i, :2] = grasp.positions[i]
            else:
                R_oc[i] = grasp.rotations[i]
                p_oc[i] = grasp.positions[i]
        self._R_oc, self._p_oc = R_oc, p_oc
        planar_rows = np.array([0, 1, 5])
        csrc = []
        frows = []
        sels = []
        r0 = 0
        for i, cone in enumerate(grasp.cones):
            Bw = wrench_basis(cone.model)
            sel = np.argmax(np.abs(Bw), axis=0)                 # B is a selection matrix
            if self.planar:
                sel = planar_rows[sel]
            sels.append([int(r) for r in sel])
            frows.append(slice(r0, r0 + len(sel)))
            csrc.extend(i * 6 + int(r) for r in sel)
            r0 += len(sel)
        self.finger_rows = frows
        self._csrc = np.array(csrc)
        # J_h per tick (NumPy path): the grasp's own per-tick state (GraspState.update),
        # itself in NumPy when compiled=False (the reference path)
        self._grasp_state = GraspState(grasp.structure,
                                       engine="numpy" if compiled is False else "auto")
        self._grasp_state.update(grasp.q, grasp.obj.pose, touch_tol=None)
        self.G_pinv = np.linalg.pinv(self.G)
        self.G_pinv.setflags(write=False)
        obj = system.obj
        self._mo, self._Io = obj.mass, obj.inertia
        self.M_o = object_inertia(obj.mass, obj.inertia, self.planar)
        self.M_o.setflags(write=False)
        self._gravity = np.asarray(system.gravity, dtype=float)

        # -- preallocated per-tick buffers ----------------------------------------
        self._Q = np.zeros((k, L))
        self._DQ = np.zeros((k, L))
        self._coef = np.zeros((k, L, 1, 4))
        self._coef[..., 0, 0] = 1.0
        self._E = np.zeros((k, L, 4, 4))
        self._E[..., 3, 3] = 1.0
        self._T = np.zeros((k, L + 1, 4, 4))
        self._T[:, 0] = np.eye(4)
        self._Jsr = np.zeros((k, L, 6))
        self._VA = np.zeros((k, L, 6, 2))
        self._Gs = np.zeros((k, L, 6, 6))
        self._M = np.zeros((m, m))
        self._N = np.zeros(m)
        self._J = self._grasp_state.J_h                   # written in place by its update
        self._ch = np.zeros(n)
        self.terms = DynamicsTerms(self._M, self._N, self._J, self._ch, np.zeros(d), self.G,
                                   self.M_o, np.zeros(k))
        self._kernel = None
        if compiled is not False:
            self._kernel = self._compile(compiled is True, sels, frows)
        if self._kernel is not None:
            kn = self._kernel
            self.terms = DynamicsTerms(kn.M, kn.N, kn.J, kn.ch, kn.bo, self.G, self.M_o, kn.mu)

    @property
    def compiled(self) -> bool:
        """True if the compiled kernel evaluates the terms (else NumPy)."""
        return self._kernel is not None

    def _compile(self, required: bool, sels: list[list[int]], frows: list[slice]) -> Any:
        from ..errors import BackendError
        from .kernel import HandKernel, pack_structure

        hand = self.system.hand
        types = np.zeros((self.k, self.L), dtype=int)
        for i, f in enumerate(hand.fingers):
            types[i, :f.n] = [1 if t == "R" else 0 for t in f.chain.joint_types]
        ip, dp = pack_structure(
            self.k, self.m, self.n, self.planar, [f.n for f in hand.fingers],
            [int(o) for o in hand.joint_offsets[:-1]], [r.start for r in frows], sels, types,
            self._gravity, self._mo, self._Io, self._R_oc, self._p_oc, self._S,
            self._Lc[..., :3, :3], self._Lc[..., :3, 3], self._mass, self._Ic)
        try:
            return HandKernel(ip, dp, self.m, self.n, self.d, self.k)
        except BackendError:
            if required:
                raise
            return None

    # ------------------------------------------------------------------------------
    def update(self, q: np.ndarray, dq: np.ndarray, pose: np.ndarray, twist: np.ndarray
               ) -> DynamicsTerms:
        """Evaluate every term at ``q``, ``dq`` (m,), ``pose`` (4, 4) and body ``twist`` (d,).

        No input checks (the per-tick path; callers check shapes once).
        """
        if self._kernel is not None:
            self._kernel.run(q, dq, pose, twist)
            return self.terms
        return self._update_numpy(q, dq, pose, twist)

    def _update_numpy(self, q: np.ndarray, dq: np.ndarray, pose: np.ndarray,
                      twist: np.ndarray) -> DynamicsTerms:
        """:meth:`update` in NumPy (the reference the compiled kernel is tested against)."""
        k, L = self.k, self.L
        Q, DQ = self._Q, self._DQ
        Q.flat[self._qsrc] = q
        DQ.flat[self._qsrc] = dq
        coef = self._coef
        coef[..., 0, 1] = np.sin(Q)
        coef[..., 0, 2] = 1.0 - np.cos(Q)
        coef[..., 0, 3] = Q
        E = self._E
        E[..., :3, :] = (coef @ self._B).reshape(k, L, 3, 4)
        T = self._T
        for j in range(L):
            np.matmul(T[:, j], E[:, j], out=T[:, j + 1])
        # spatial joint twists xi_j' = Ad_{T_{j-1}} xi_j: (R v + p x R w, R w)
        RVW = T[:, :L, :3, :3] @ self._VW
        Jsr = self._Jsr
        Rw = RVW[..., 1]
        Jsr[..., 3:] = Rw
        Jsr[..., :3] = RVW[..., 0] + _cross(T[:, :L, :3, 3], Rw)
        # velocities and bias accelerations (RNEA outward pass)
        VA = self._VA
        V = VA[..., 0]
        np.cumsum(Jsr * DQ[..., None], axis=1, out=V)
        adV = (V @ _AD36).reshape(k, L, 6, 6)
        Ac = (adV @ Jsr[..., None])[..., 0]
        Ac *= DQ[..., None]
        A = VA[..., 1]
        np.cumsum(Ac, axis=1, out=A)
        tip = V[:, L - 1]
        abias = A[:, L - 1].copy()                 # J_s' q' of each fingertip (k, 6)
        A[..., :3] -= self._gravity
        # link inertias in palm coordinates at q
        TL = T[:, 1:] @ self._Lc
        Rl = TL[..., :3, :3]
        H = (TL[..., :3, 3] @ _HAT9).reshape(k, L, 3, 3)
        mH = self._mass[..., None, None] * H
        Gs = self._Gs
        Gs[..., :3, :3] = self._mI
        Gs[..., :3, 3:] = -mH
        Gs[..., 3:, :3] = mH
        Gs[..., 3:, 3:] = Rl @ self._Ic @ Rl.transpose(0, 1, 3, 2) - mH @ H
        GVA = Gs @ VA
        F = GVA[..., 1] - (adV.transpose(0, 1, 3, 2) @ GVA[..., :1])[..., 0]
        W = np.cumsum(F[:, ::-1], axis=1)[:, ::-1]
        Np = np.einsum("kjs,kjs->kj", Jsr, W)
        Cc = np.cumsum(Gs[:, ::-1], axis=1)[:, ::-1]
        Y = (Cc @ Jsr[..., None])[..., 0]
        P = Y @ Jsr.transpose(0, 2, 1)
        Mf = np.where(self._lower, P, P.transpose(0, 2, 1))
        self._M.flat[self._mdst] = Mf.ravel()[self._msrc]
        self._N[self._qdst] = Np.ravel()[self._qsrc]

        # -- contacts ---------------------------------------------------------------
        R_po = pose[:3, :3]
        Rpc = R_po @ self._R_oc                                 # (k, 3, 3)
        pc = self._p_oc @ R_po.T + pose[:3, 3]                  # (k, 3)
        self._grasp_state.update(q, pose, touch_tol=None)   # J_h (eq. 3.48), in place
        if self.planar:
            wo = R_po[:, 2] * twist[2]
        else:
            wo = R_po @ twist[3:]
        vt, wt = tip[:, :3], tip[:, 3:]
        av, aw = abias[:, :3], abias[:, 3:]
        pdot = vt + _cross(wt, pc)
        c6 = np.empty((k, 1, 6))
        c6[:, 0, :3] = av + _cross(aw, pc) + _cross(wt - wo, pdot)
        c6[:, 0, 3:] = aw - _cross(wo, wt)
        c6 = _rotate6(c6, Rpc)
        self._ch[:] = c6.ravel()[self._csrc]
        self.terms.b_o = object_bias(self._mo, self._Io, twist, R_po, self._gravity, self.planar)
        J = self._J
        self.terms.measure[:] = [jacobian_measure(J[r, c]) for r, c in
                                 zip(self.finger_rows, self.finger_cols, strict=True)]
        return self.terms

    def reduced(self, q: np.ndarray, dq: np.ndarray, pose: np.ndarray, twist: np.ndarray
                ) -> ReducedDynamics:
        """:meth:`DynamicsTerms.reduced` at a state (not for the per-tick path)."""
        return self.update(q, dq, pose, twist).reduced()


def _rotate6(c6: np.ndarray, Rpc: np.ndarray) -> np.ndarray:
    """Per contact, both 3-vectors of ``c6`` (k, 1, 6) into the contact frame: ``x R``."""
    k = c6.shape[0]
    out = np.empty((k, 2, 3))
    np.matmul(c6.reshape(k, 2, 3), Rpc, out=out)
    return out.reshape(k, 6)
