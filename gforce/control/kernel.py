"""The compiled per-tick kernel of :class:`gforce.control.dynamics.HandObjectDynamics`.

One C function evaluates, for every finger, the product of exponentials and
the spatial joint twists, the velocities and bias accelerations, a recursive
Newton-Euler pass for ``N`` and composite rigid bodies for ``M`` (those four
are the chain kernel's own functions, :mod:`gforce._chain_kernel`: the
library is compiled from its source followed by the hand's), the hand
Jacobian rows and ``c_h`` at each contact, and the object's ``C_o + N_o`` --
the same algorithm, term for term, as the NumPy path of
:meth:`~gforce.control.dynamics.HandObjectDynamics.update` (a test holds them
equal to round-off).  The structure (joint types, twists, link centres of
mass and inertias, contact frames, row selections) is packed once into two
arrays; every tick only ``(q, q', g_po, V)`` are copied into an input buffer
and one function is called through :mod:`ctypes`.  Fingers of any number of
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
from pathlib import Path
from typing import Any

import numpy as np

from .. import _chain_kernel
from ..errors import BackendError

__all__ = ["C_SOURCE", "KERNEL_ABI", "load_kernel", "pack_structure", "HandKernel"]

#: Version of the kernel's C interface; part of the cache key.
KERNEL_ABI = 3
_LIB = "libgforce_hand.so"

_HAND_SOURCE = r"""
/* gforce hand-object dynamics kernel (see gforce/control/kernel.py).  The chain
   functions gfc_forward, gfc_inertias, gfc_rnea and gfc_crba are gforce's chain
   kernel (gforce/_chain_kernel.c), compiled into the same library. */
int gfk_abi(void) { return 3; }

/* ip: k, m, n, planar, L, then per finger (10): nf, qoff, rowoff, nsel, sel[6],
       then per finger L joint types (1 revolute, 0 prismatic).
   dp: gravity[3], object mass, object inertia[9], per finger R_oc[9] p_oc[3],
       per finger per joint (L padded) a chain-kernel joint record (GFC_REC doubles:
       S[6], LcR[9], Lcp[3], mass, Ic[9]) in the palm frame.
   in: q[m], dq[m], pose[16] (row major), twist[d].
   out: M[m*m], N[m], J[n*m], ch[n], bo[d], mu[k] (normalised determinant of each
        finger's block of J: sqrt(det(B B^T)) / (|B|_F^2 / r)^(r/2)).
   ws: (L + 1) * 16 + 54 * L doubles. */
static double block_measure(const double *J, int m, int ro, int qo, int r, int c)
{
    double Gm[36], f2 = 0.0, det = 1.0;
    if (r <= 0 || r > 6) return 0.0;
    for (int a = 0; a < r; a++)
        for (int b = 0; b < r; b++) {
            double s = 0.0;
            for (int j = 0; j < c; j++) s += J[(ro + a) * m + qo + j] * J[(ro + b) * m + qo + j];
            Gm[a * r + b] = s;
        }
    for (int a = 0; a < r; a++) f2 += Gm[a * r + a];
    f2 /= r;
    if (!(f2 > 0.0)) return 0.0;
    for (int a = 0; a < r; a++) {              /* Gaussian elimination, partial pivoting */
        int p = a;
        for (int b = a + 1; b < r; b++) if (fabs(Gm[b * r + a]) > fabs(Gm[p * r + a])) p = b;
        if (Gm[p * r + a] == 0.0) return 0.0;
        if (p != a) {
            for (int j = 0; j < r; j++) {
                double t = Gm[a*r+j]; Gm[a*r+j] = Gm[p*r+j]; Gm[p*r+j] = t;
            }
            det = -det;
        }
        det *= Gm[a * r + a];
        for (int b = a + 1; b < r; b++) {
            double l = Gm[b * r + a] / Gm[a * r + a];
            for (int j = a; j < r; j++) Gm[b * r + j] -= l * Gm[a * r + j];
        }
    }
    return sqrt(fabs(det)) / pow(f2, 0.5 * r);
}
/* p: the addresses of ip, dp, in, out and ws. */
int gfk_update(void *const *p)
{
    const int *ip = (const int *)p[0];
    const double *dp = (const double *)p[1], *in = (const double *)p[2];
    double *out = (double *)p[3], *ws = (double *)p[4];
    const int k = ip[0], m = ip[1], n = ip[2], planar = ip[3], L = ip[4];
    const int *fi = ip + 5, *types = ip + 5 + 10 * k;
    const double *g = dp, *Io = dp + 4, *cp = dp + 13, *jp = dp + 13 + 12 * k;
    const double mo = dp[3];
    const double *q = in, *dq = in + m, *pose = in + 2 * m, *tw = in + 2 * m + 16;
    const int d = planar ? 3 : 6;
    double *M = out, *N = out + m * m, *J = N + m, *ch = J + n * m, *bo = ch + n, *mu = bo + d;
    double *T = ws, *xi = T + 16 * (L + 1), *Gs = xi + 6 * L, *V = Gs + 36 * L, *A = V + 6 * L;
    static const double I3[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, z3[3] = {0, 0, 0};
    memset(out, 0, sizeof(double) * (size_t)(m * m + m + n * m + n + d + k));
    double Rpo[9] = {pose[0], pose[1], pose[2], pose[4], pose[5], pose[6],
                     pose[8], pose[9], pose[10]};
    double ppo[3] = {pose[3], pose[7], pose[11]};
    double wb[3], wo[3];
    if (planar) { wb[0] = 0.0; wb[1] = 0.0; wb[2] = tw[2]; }
    else { wb[0] = tw[3]; wb[1] = tw[4]; wb[2] = tw[5]; }
    gfc_mv(Rpo, wb, wo);
    for (int f = 0; f < k; f++) {
        const int nf = fi[10*f], qo = fi[10*f+1], ro = fi[10*f+2], ns = fi[10*f+3];
        const int *sel = fi + 10 * f + 4;
        const double *rec = jp + (size_t)f * L * GFC_REC;
        double Rn[9], pn[3];
        if (nf < 1 || nf > L) return -1;
        /* the finger as a chain in the palm frame: forward pass, N (RNEA with gravity)
           and its block of M (composite rigid bodies) */
        gfc_forward(nf, types + f * L, rec, GFC_REC, I3, z3, q + qo, xi, T, Rn, pn);
        gfc_inertias(nf, T, rec, Gs);
        gfc_rnea(nf, xi, Gs, dq + qo, NULL, g, NULL, V, A, N + qo);
        gfc_crba(nf, xi, Gs, M + (size_t)qo * m + qo, m);
        const double *Vc = V + 6 * (nf - 1), *Ac = A + 6 * (nf - 1);   /* the fingertip's */
        /* contact: J_h rows and c_h */
        const double *Roc = cp + 12 * f, *poc = cp + 12 * f + 9;
        double Rpc[9], pc[3];
        gfc_mm(Rpo, Roc, Rpc);
        gfc_mv(Rpo, poc, pc);
        pc[0] += ppo[0]; pc[1] += ppo[1]; pc[2] += ppo[2];
        for (int j = 0; j < nf; j++) {
            double t3[3], vl[3], six[6];
            const double *x = xi + 6 * j;
            gfc_cross(x + 3, pc, t3);
            vl[0] = x[0] + t3[0]; vl[1] = x[1] + t3[1]; vl[2] = x[2] + t3[2];
            gfc_mtv(Rpc, vl, six); gfc_mtv(Rpc, x + 3, six + 3);
            for (int a = 0; a < ns; a++) J[(ro + a) * m + qo + j] = six[sel[a]];
        }
        double pdot[3], t3[3], lin[3], ang[3], rel[3], six[6];
        gfc_cross(Vc + 3, pc, t3);
        for (int i = 0; i < 3; i++) pdot[i] = Vc[i] + t3[i];
        gfc_cross(Ac + 3, pc, lin);
        for (int i = 0; i < 3; i++) { lin[i] += Ac[i]; rel[i] = Vc[3+i] - wo[i]; }
        gfc_cross(rel, pdot, t3);
        for (int i = 0; i < 3; i++) lin[i] += t3[i];
        gfc_cross(wo, Vc + 3, t3);
        for (int i = 0; i < 3; i++) ang[i] = Ac[3+i] - t3[i];
        gfc_mtv(Rpc, lin, six); gfc_mtv(Rpc, ang, six + 3);
        for (int a = 0; a < ns; a++) ch[ro + a] = six[sel[a]];
        mu[f] = block_measure(J, m, ro, qo, ns, nf);
    }
    double gb[3];
    gfc_mtv(Rpo, g, gb);
    if (planar) {
        bo[0] = -mo * (tw[2] * tw[1] + gb[0]);
        bo[1] = mo * (tw[2] * tw[0] - gb[1]);
        bo[2] = 0.0;
    } else {
        double wv[3], Iw[3], wIw[3];
        gfc_cross(tw + 3, tw, wv);
        gfc_mv(Io, tw + 3, Iw);
        gfc_cross(tw + 3, Iw, wIw);
        for (int i = 0; i < 3; i++) { bo[i] = mo * (wv[i] - gb[i]); bo[3+i] = wIw[i]; }
    }
    return 0;
}
"""
#: The kernel's C source: gforce's chain kernel (:func:`gforce._chain_kernel.c_source`,
#: the one implementation of a chain's forward pass, RNEA and CRBA in C) followed by the
#: hand-object part.
C_SOURCE = _chain_kernel.c_source() + _HAND_SOURCE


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
