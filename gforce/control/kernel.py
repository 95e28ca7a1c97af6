"""The compiled per-tick kernel of :class:`gforce.control.dynamics.HandObjectDynamics`.

One C function evaluates, for every finger, the product of exponentials and
the spatial joint twists, the velocities and bias accelerations, a recursive
Newton-Euler pass for ``N`` and composite rigid bodies for ``M``, the hand
Jacobian rows and ``c_h`` at each contact, and the object's ``C_o + N_o`` --
the same algorithm, term for term, as the NumPy path of
:meth:`~gforce.control.dynamics.HandObjectDynamics.update` (a test holds them
equal to round-off).  The structure (joint types, twists, link centres of
mass and inertias, contact frames, row selections) is packed once into two
arrays; every tick only ``(q, q', g_po, V)`` are copied into an input buffer
and one function is called through :mod:`ctypes`.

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

from ..errors import BackendError

__all__ = ["C_SOURCE", "KERNEL_ABI", "MAX_JOINTS", "load_kernel", "pack_structure",
           "HandKernel"]

#: Version of the kernel's C interface; part of the cache key.
KERNEL_ABI = 2
#: Most joints per finger the kernel accepts.
MAX_JOINTS = 16
_LIB = "libgforce_hand.so"
_FLAGS = ("-O2", "-shared", "-fPIC", "-std=c99")

C_SOURCE = r"""
/* gforce hand-object dynamics kernel (see gforce/control/kernel.py) */
#include <math.h>
#include <string.h>
#define LMAX 16
int gfk_abi(void) { return 2; }

static void cross3(const double *a, const double *b, double *o) {
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}
static void mv3(const double *R, const double *x, double *o) {   /* o = R x */
    for (int i = 0; i < 3; i++) o[i] = R[3*i] * x[0] + R[3*i+1] * x[1] + R[3*i+2] * x[2];
}
static void mtv3(const double *R, const double *x, double *o) {  /* o = R^T x */
    for (int i = 0; i < 3; i++) o[i] = R[i] * x[0] + R[3+i] * x[1] + R[6+i] * x[2];
}
static void mm3(const double *A, const double *B, double *C) {   /* C = A B */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            C[3*i+j] = A[3*i] * B[j] + A[3*i+1] * B[3+j] + A[3*i+2] * B[6+j];
}
static void ad6(const double *V, const double *x, double *o) {   /* ad_V x */
    double a[3], b[3];
    cross3(V + 3, x, a); cross3(V, x + 3, b);
    o[0] = a[0] + b[0]; o[1] = a[1] + b[1]; o[2] = a[2] + b[2];
    cross3(V + 3, x + 3, o + 3);
}
static void adT6(const double *V, const double *F, double *o) {  /* ad_V^T F */
    double a[3], b[3];
    cross3(F, V + 3, o);                              /* -w x f = f x w */
    cross3(F, V, a); cross3(F + 3, V + 3, b);         /* -v x f - w x m */
    o[3] = a[0] + b[0]; o[4] = a[1] + b[1]; o[5] = a[2] + b[2];
}
static void mv6(const double *G, const double *x, double *o) {
    for (int i = 0; i < 6; i++) {
        double s = 0.0;
        for (int j = 0; j < 6; j++) s += G[6*i+j] * x[j];
        o[i] = s;
    }
}

/* ip: k, m, n, planar, L, then per finger (10): nf, qoff, rowoff, nsel, sel[6],
       then per finger L joint types (1 revolute, 0 prismatic).
   dp: gravity[3], object mass, object inertia[9], per finger R_oc[9] p_oc[3],
       per finger per joint (L padded, 28): S[6], LcR[9], Lcp[3], mass, Ic[9].
   in: q[m], dq[m], pose[16] (row major), twist[d].
   out: M[m*m], N[m], J[n*m], ch[n], bo[d], mu[k] (normalised determinant of each
        finger's block of J: sqrt(det(B B^T)) / (|B|_F^2 / r)^(r/2)). */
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
int gfk_update(const int *ip, const double *dp, const double *in, double *out)
{
    const int k = ip[0], m = ip[1], n = ip[2], planar = ip[3], L = ip[4];
    const int *fi = ip + 5, *types = ip + 5 + 10 * k;
    const double *g = dp, *Io = dp + 4, *cp = dp + 13, *jp = dp + 13 + 12 * k;
    const double mo = dp[3];
    const double *q = in, *dq = in + m, *pose = in + 2 * m, *tw = in + 2 * m + 16;
    const int d = planar ? 3 : 6;
    double *M = out, *N = out + m * m, *J = N + m, *ch = J + n * m, *bo = ch + n, *mu = bo + d;
    memset(out, 0, sizeof(double) * (size_t)(m * m + m + n * m + n + d + k));
    double Rpo[9] = {pose[0], pose[1], pose[2], pose[4], pose[5], pose[6],
                     pose[8], pose[9], pose[10]};
    double ppo[3] = {pose[3], pose[7], pose[11]};
    double wb[3], wo[3];
    if (planar) { wb[0] = 0.0; wb[1] = 0.0; wb[2] = tw[2]; }
    else { wb[0] = tw[3]; wb[1] = tw[4]; wb[2] = tw[5]; }
    mv3(Rpo, wb, wo);
    for (int f = 0; f < k; f++) {
        const int nf = fi[10*f], qo = fi[10*f+1], ro = fi[10*f+2], ns = fi[10*f+3];
        const int *sel = fi + 10 * f + 4;
        if (nf > LMAX) return -1;
        double TR[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, Tp[3] = {0, 0, 0};
        double xi[LMAX][6], V[LMAX][6], A[LMAX][6], Gs[LMAX][36];
        double Vc[6] = {0, 0, 0, 0, 0, 0}, Ac[6] = {0, 0, 0, 0, 0, 0};
        for (int j = 0; j < nf; j++) {
            const double *jj = jp + (size_t)(f * L + j) * 28;
            const double *S = jj, *LcR = jj + 6, *Lcp = jj + 15, *Ic = jj + 19;
            const double mass = jj[18];
            double Rv[3], Rw[3], t3[3];
            mv3(TR, S, Rv); mv3(TR, S + 3, Rw);
            cross3(Tp, Rw, t3);
            for (int i = 0; i < 3; i++) { xi[j][i] = Rv[i] + t3[i]; xi[j][3+i] = Rw[i]; }
            /* E = exp(S q_j) */
            const double qq = q[qo + j];
            double Re[9], pe[3];
            if (types[f * L + j]) {
                const double *v = S, *w = S + 3;
                const double s = sin(qq), c1 = 1.0 - cos(qq);
                double W[9] = {0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0}, W2[9];
                mm3(W, W, W2);
                for (int i = 0; i < 9; i++) Re[i] = s * W[i] + c1 * W2[i];
                double x0[3], t[3];
                cross3(w, v, x0);
                mv3(Re, x0, t);                        /* (R - I) x0 */
                pe[0] = -t[0]; pe[1] = -t[1]; pe[2] = -t[2];
                Re[0] += 1.0; Re[4] += 1.0; Re[8] += 1.0;
            } else {
                for (int i = 0; i < 9; i++) Re[i] = (i % 4 == 0) ? 1.0 : 0.0;
                pe[0] = S[0] * qq; pe[1] = S[1] * qq; pe[2] = S[2] * qq;
            }
            double Rn[9], tp[3];
            mv3(TR, pe, tp);
            Tp[0] += tp[0]; Tp[1] += tp[1]; Tp[2] += tp[2];
            mm3(TR, Re, Rn);
            memcpy(TR, Rn, sizeof Rn);
            /* link inertia in palm coordinates: CoM frame T Lc */
            double Rl[9], c[3], RI[9], Ir[9];
            mm3(TR, LcR, Rl);
            mv3(TR, Lcp, c);
            c[0] += Tp[0]; c[1] += Tp[1]; c[2] += Tp[2];
            mm3(Rl, Ic, RI);
            for (int i = 0; i < 3; i++)                /* Ir = Rl Ic Rl^T */
                for (int l = 0; l < 3; l++)
                    Ir[3*i+l] = RI[3*i] * Rl[3*l] + RI[3*i+1] * Rl[3*l+1] + RI[3*i+2] * Rl[3*l+2];
            double H[9] = {0, -c[2], c[1], c[2], 0, -c[0], -c[1], c[0], 0}, HH[9];
            mm3(H, H, HH);
            double *Gj = Gs[j];
            for (int i = 0; i < 3; i++)
                for (int l = 0; l < 3; l++) {
                    Gj[6*i+l] = (i == l) ? mass : 0.0;
                    Gj[6*i+3+l] = -mass * H[3*i+l];
                    Gj[6*(3+i)+l] = mass * H[3*i+l];
                    Gj[6*(3+i)+3+l] = Ir[3*i+l] - mass * HH[3*i+l];
                }
            /* velocity and bias acceleration */
            double a6[6];
            for (int i = 0; i < 6; i++) Vc[i] += xi[j][i] * dq[qo + j];
            memcpy(V[j], Vc, sizeof Vc);
            ad6(V[j], xi[j], a6);
            for (int i = 0; i < 6; i++) Ac[i] += a6[i] * dq[qo + j];
            memcpy(A[j], Ac, sizeof Ac);
        }
        /* backward: N (RNEA with gravity) and M (composite rigid bodies) */
        double Wsum[6] = {0, 0, 0, 0, 0, 0}, Cc[36];
        memset(Cc, 0, sizeof Cc);
        for (int j = nf - 1; j >= 0; j--) {
            double Ag[6], GA[6], GV[6], T6[6], Y[6];
            for (int i = 0; i < 6; i++) Ag[i] = A[j][i] - (i < 3 ? g[i] : 0.0);
            mv6(Gs[j], Ag, GA);
            mv6(Gs[j], V[j], GV);
            adT6(V[j], GV, T6);
            double s = 0.0;
            for (int i = 0; i < 6; i++) { Wsum[i] += GA[i] - T6[i]; s += xi[j][i] * Wsum[i]; }
            N[qo + j] = s;
            for (int i = 0; i < 36; i++) Cc[i] += Gs[j][i];
            mv6(Cc, xi[j], Y);
            for (int l = 0; l <= j; l++) {
                double v = 0.0;
                for (int i = 0; i < 6; i++) v += xi[l][i] * Y[i];
                M[(qo + l) * m + qo + j] = v;
                M[(qo + j) * m + qo + l] = v;
            }
        }
        /* contact: J_h rows and c_h */
        const double *Roc = cp + 12 * f, *poc = cp + 12 * f + 9;
        double Rpc[9], pc[3];
        mm3(Rpo, Roc, Rpc);
        mv3(Rpo, poc, pc);
        pc[0] += ppo[0]; pc[1] += ppo[1]; pc[2] += ppo[2];
        for (int j = 0; j < nf; j++) {
            double t3[3], vl[3], six[6];
            cross3(xi[j] + 3, pc, t3);
            vl[0] = xi[j][0] + t3[0]; vl[1] = xi[j][1] + t3[1]; vl[2] = xi[j][2] + t3[2];
            mtv3(Rpc, vl, six); mtv3(Rpc, xi[j] + 3, six + 3);
            for (int a = 0; a < ns; a++) J[(ro + a) * m + qo + j] = six[sel[a]];
        }
        double pdot[3], t3[3], lin[3], ang[3], rel[3], six[6];
        cross3(Vc + 3, pc, t3);
        for (int i = 0; i < 3; i++) pdot[i] = Vc[i] + t3[i];
        cross3(Ac + 3, pc, lin);
        for (int i = 0; i < 3; i++) { lin[i] += Ac[i]; rel[i] = Vc[3+i] - wo[i]; }
        cross3(rel, pdot, t3);
        for (int i = 0; i < 3; i++) lin[i] += t3[i];
        cross3(wo, Vc + 3, t3);
        for (int i = 0; i < 3; i++) ang[i] = Ac[3+i] - t3[i];
        mtv3(Rpc, lin, six); mtv3(Rpc, ang, six + 3);
        for (int a = 0; a < ns; a++) ch[ro + a] = six[sel[a]];
        mu[f] = block_measure(J, m, ro, qo, ns, nf);
    }
    double gb[3];
    mtv3(Rpo, g, gb);
    if (planar) {
        bo[0] = -mo * (tw[2] * tw[1] + gb[0]);
        bo[1] = mo * (tw[2] * tw[0] - gb[1]);
        bo[2] = 0.0;
    } else {
        double wv[3], Iw[3], wIw[3];
        cross3(tw + 3, tw, wv);
        mv3(Io, tw + 3, Iw);
        cross3(tw + 3, Iw, wIw);
        for (int i = 0; i < 3; i++) { bo[i] = mo * (wv[i] - gb[i]); bo[3+i] = wIw[i]; }
    }
    return 0;
}
"""


def pack_structure(k: int, m: int, n: int, planar: bool, finger_joints: list[int],
                   joint_offsets: list[int], row_offsets: list[int],
                   selections: list[list[int]], types: np.ndarray, gravity: np.ndarray,
                   object_mass: float, object_inertia: np.ndarray, R_oc: np.ndarray,
                   p_oc: np.ndarray, S: np.ndarray, LcR: np.ndarray, Lcp: np.ndarray,
                   masses: np.ndarray, Ic: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's integer and float structure arrays (layout in :data:`C_SOURCE`).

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
    per_joint = np.concatenate([S, LcR.reshape(k, L, 9), Lcp, masses[..., None],
                                Ic.reshape(k, L, 9)], axis=2)
    dp.append(per_joint.ravel())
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
                                      abi=KERNEL_ABI, flags=_FLAGS, check=_check)
    return lib, Path(info.library)


def _check(lib: ctypes.CDLL) -> None:
    lib.gfk_abi.restype = ctypes.c_int
    if lib.gfk_abi() != KERNEL_ABI:
        raise OSError(f"kernel ABI {lib.gfk_abi()}, expected {KERNEL_ABI}")
    lib.gfk_update.restype = ctypes.c_int
    lib.gfk_update.argtypes = [ctypes.c_void_p] * 4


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
        self._args = [ctypes.c_void_p(a.ctypes.data) for a in (ip, dp, self.inp, self.out)]
        self._fn = self.lib.gfk_update

    def run(self, q: Any, dq: Any, pose: Any, twist: Any) -> None:
        """Evaluate the dynamics terms at one state (no checks: the per-tick path)."""
        self._q[:] = q
        self._dq[:] = dq
        self._pose[:] = pose
        self._tw[:] = twist
        if self._fn(*self._args) != 0:
            raise BackendError("control kernel: a finger has more joints than the kernel's "
                               f"limit ({MAX_JOINTS})")
