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

_HAND_SOURCE = r"""
/* gforce hand-object dynamics kernel (see gforce/control/kernel.py).  The chain
   functions gfc_forward, gfc_inertias, gfc_rnea and gfc_crba are gforce's chain
   kernel (gforce/_chain_kernel.c), compiled into the same library. */
int gfk_abi(void) { return 5; }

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
_LAW_SOURCE = r"""
/* ---- the coordinated law of Theorems 5.1 / 5.2 (gforce/control/coordinated.py) ----
   gfk_tick runs gfk_update, then the position loop (the parametrisation's reference
   V'_ref, e_p, e_v) and the law per finger block of J_h and M (both block diagonal:
   finger i's joints move only contact i), term for term the NumPy reference of
   CoordinatedController.  p: the addresses of ip, dp, in, out, ws (gfk_update's), then
   lip, ldp, lin, lout:
   lip: law (1 thm5.1, 2 thm5.2), null space (0 posture, 1 eq. 5.39's), parametrisation
        (0 planar, 1 roll-pitch-yaw, 2 SO(3)), with_torque (1: tau = tau0 + J^T x_ref),
        desired motion (0: given in lin; 1: a sinusoid path in (r, phi), RPYTrajectory;
        2: a sinusoid path in (x, y, alpha), PlanarTrajectory).
   ldp: G[d*n], G^+[n*d], M_o[d*d], K_p[d*d], K_v[d*d], K_np, K_nv, rpy tolerance,
        measure tolerance, q_rest[m], then (desired motion 1, 2) omega, phase and the
        path's coefficients K[3 c * 3] ((x, x', x'') = K (1, sin th, cos th), c = 6 or 3).
   lin: g_d[16], V_d[d], A_d[d], x_o^d[n], y correction[n] (K_I int e_f, eq. 5.39 only),
        t (s; desired motion 1, 2: g_d, V_d, A_d are written from the path at t).
   lout: V'_ref[d], e_p[d], e_v[d], w[d], x_ref[n], q''_ref[m], tau0[m], tau[m].
   Returns 0; 1 a state input is not finite; 2 a finger block's measure is below the
   tolerance; 3 the orientation is at the roll-pitch-yaw singularity; 4 a block of J_h
   (thm5.1) or J_h J_h^T (thm5.2) is singular to working precision; -1 bad structure. */
#define GFK_PI 3.141592653589793
#define GFK_MAXB 6
#define GFK_MAXJ 32

static double gfk_wrap(double a)   /* to [-pi, pi), as Python's (a + pi) % (2 pi) - pi */
{
    if (-GFK_PI <= a && a < GFK_PI) return a;
    double r = fmod(a + GFK_PI, 2.0 * GFK_PI);
    if (r != 0.0) { if (r < 0.0) r += 2.0 * GFK_PI; }
    else r = 0.0;
    return r - GFK_PI;
}
static void gfk_rates(const double *phi, const double *w, double *o)   /* U(phi)^-1 w */
{
    const double c2 = cos(phi[1]), s2 = sin(phi[1]), c3 = cos(phi[2]), s3 = sin(phi[2]);
    const double d1 = (s3 * w[1] + c3 * w[2]) / c2;
    o[0] = d1; o[1] = c3 * w[1] - s3 * w[2]; o[2] = w[0] + s2 * d1;
}
static void gfk_rate_times(const double *phi, const double *x, double *o)   /* U(phi) x */
{
    const double c2 = cos(phi[1]), s2 = sin(phi[1]), c3 = cos(phi[2]), s3 = sin(phi[2]);
    o[0] = -s2 * x[0] + x[2]; o[1] = c2 * s3 * x[0] + c3 * x[1]; o[2] = c2 * c3 * x[0] - s3 * x[1];
}
static void gfk_rate_dot_times(const double *phi, const double *d, double *o)  /* U' phi' */
{
    const double c2 = cos(phi[1]), s2 = sin(phi[1]), c3 = cos(phi[2]), s3 = sin(phi[2]);
    o[0] = -c2 * d[1] * d[0];
    o[1] = (-s2 * s3 * d[1] + c2 * c3 * d[2]) * d[0] - s3 * d[2] * d[1];
    o[2] = (-s2 * c3 * d[1] - c2 * s3 * d[2]) * d[0] - c3 * d[2] * d[1];
}
/* roll-pitch-yaw angles of g's rotation (R row major in g[0..10]); 1 if singular */
static int gfk_rpy(const double *g, double tol, double *phi)
{
    const double c2 = hypot(g[0], g[4]), p2 = atan2(-g[8], c2);
    if (c2 < 1e-12) { phi[0] = atan2(-g[1], g[5]); phi[1] = p2; phi[2] = 0.0; }
    else { phi[0] = atan2(g[4], g[0]); phi[1] = p2; phi[2] = atan2(g[9], g[10]); }
    return fabs(cos(p2)) < tol;
}
static void gfk_rot(const double *g, double *R)
{
    R[0] = g[0]; R[1] = g[1]; R[2] = g[2]; R[3] = g[4]; R[4] = g[5]; R[5] = g[6];
    R[6] = g[8]; R[7] = g[9]; R[8] = g[10];
}
static void gfk_mvd(const double *K, const double *x, int d, double *o)   /* o = K x */
{
    for (int i = 0; i < d; i++) {
        double s = 0.0;
        for (int j = 0; j < d; j++) s += K[i * d + j] * x[j];
        o[i] = s;
    }
}
/* log of a rotation (lie.log_so3): the rotation vector, |w| <= pi */
static void gfk_log_so3(const double *R, double *w)
{
    double sv[3] = {0.5 * (R[7] - R[5]), 0.5 * (R[2] - R[6]), 0.5 * (R[3] - R[1])};
    const double s = sqrt(sv[0] * sv[0] + sv[1] * sv[1] + sv[2] * sv[2]);
    const double c = 0.5 * (R[0] + R[4] + R[8] - 1.0), t = atan2(s, c);
    if (t < 1e-4) { const double f = 1.0 + t * t / 6.0;
                    w[0] = sv[0] * f; w[1] = sv[1] * f; w[2] = sv[2] * f; return; }
    if (c > -0.7) { const double f = t / s;
                    w[0] = sv[0] * f; w[1] = sv[1] * f; w[2] = sv[2] * f; return; }
    double B[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            B[3 * i + j] = 0.5 * (R[3 * i + j] + R[3 * j + i]) - (i == j ? c : 0.0);
    int k = 0;
    if (B[4] > B[0]) k = 1;
    if (B[8] > B[4 * k]) k = 2;
    const double den = sqrt((B[4 * k] > 1e-300 ? B[4 * k] : 1e-300) * (1.0 - c));
    double nv[3] = {B[k] / den, B[3 + k] / den, B[6 + k] / den};
    const double nn = sqrt(nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]);
    nv[0] /= nn; nv[1] /= nn; nv[2] /= nn;
    const double sg = (nv[0] * sv[0] + nv[1] * sv[1] + nv[2] * sv[2]) < 0.0 ? -t : t;
    w[0] = sg * nv[0]; w[1] = sg * nv[1]; w[2] = sg * nv[2];
}
/* V'_ref, e_p, e_v of the parametrisation (gforce/control/orientation.py); 1 if singular */
static int gfk_reference(int param, const double *g, const double *V, const double *gd,
                         const double *Vd, const double *Ad, const double *Kp,
                         const double *Kv, double tol, double *out, double *e, double *ev)
{
    double a[6], t6[6];
    if (param == 0) {                                       /* planar: (x, y, alpha) */
        e[0] = g[3] - gd[3]; e[1] = g[7] - gd[7];
        e[2] = gfk_wrap(atan2(g[4], g[0]) - atan2(gd[4], gd[0]));
        ev[0] = (g[0] * V[0] + g[1] * V[1]) - (gd[0] * Vd[0] + gd[1] * Vd[1]);
        ev[1] = (g[4] * V[0] + g[5] * V[1]) - (gd[4] * Vd[0] + gd[5] * Vd[1]);
        ev[2] = V[2] - Vd[2];
        gfk_mvd(Kv, ev, 3, a); gfk_mvd(Kp, e, 3, t6);
        for (int i = 0; i < 3; i++) a[i] += t6[i];
        const double wd = Vd[2], x0 = Ad[0] - wd * Vd[1], x1 = Ad[1] + wd * Vd[0];
        const double r0 = (gd[0] * x0 + gd[1] * x1) - a[0], r1 = (gd[4] * x0 + gd[5] * x1) - a[1];
        const double acc0 = g[0] * r0 + g[4] * r1, acc1 = g[1] * r0 + g[5] * r1, w = V[2];
        out[0] = acc0 + w * V[1]; out[1] = acc1 - w * V[0]; out[2] = Ad[2] - a[2];
        return 0;
    }
    double R[9], Rd[9], t3[3], u3[3];
    gfk_rot(g, R); gfk_rot(gd, Rd);
    if (param == 1) {                                       /* roll-pitch-yaw, eq. 5.13 */
        double phi[3], phid[3], dr[3], dphi[3], drd[3], dphid[3], ddrd[3], ud[3], ddphid[3];
        if (gfk_rpy(g, tol, phi) || gfk_rpy(gd, tol, phid)) return 1;
        gfc_mv(R, V, dr); gfk_rates(phi, V + 3, dphi);
        gfc_mv(Rd, Vd, drd); gfk_rates(phid, Vd + 3, dphid);
        gfc_cross(Vd + 3, Vd, t3);
        for (int i = 0; i < 3; i++) u3[i] = Ad[i] + t3[i];
        gfc_mv(Rd, u3, ddrd);
        gfk_rate_dot_times(phid, dphid, ud);
        for (int i = 0; i < 3; i++) u3[i] = Ad[3 + i] - ud[i];
        gfk_rates(phid, u3, ddphid);
        e[0] = g[3] - gd[3]; e[1] = g[7] - gd[7]; e[2] = g[11] - gd[11];
        e[3] = gfk_wrap(phi[0] - phid[0]); e[4] = phi[1] - phid[1];
        e[5] = gfk_wrap(phi[2] - phid[2]);
        for (int i = 0; i < 3; i++) { ev[i] = dr[i] - drd[i]; ev[3 + i] = dphi[i] - dphid[i]; }
        gfk_mvd(Kv, ev, 6, a); gfk_mvd(Kp, e, 6, t6);
        for (int i = 0; i < 6; i++) a[i] += t6[i];
        double lin[3], wv[3], ang[3], ub[3];
        for (int i = 0; i < 3; i++) u3[i] = ddrd[i] - a[i];
        gfc_mtv(R, u3, lin);
        gfc_cross(V + 3, V, wv);
        for (int i = 0; i < 3; i++) u3[i] = ddphid[i] - a[3 + i];
        gfk_rate_times(phi, u3, ang);
        gfk_rate_dot_times(phi, dphi, ub);
        for (int i = 0; i < 3; i++) { out[i] = lin[i] - wv[i]; out[3 + i] = ang[i] + ub[i]; }
        return 0;
    }
    double Re[9], Rwd[3], rv[3], rdv[3], ddrd[3];             /* SO(3): log(R_d^T R) */
    for (int i = 0; i < 3; i++)                               /* Re = Rd^T R */
        for (int j = 0; j < 3; j++)
            Re[3 * i + j] = Rd[i] * R[j] + Rd[3 + i] * R[3 + j] + Rd[6 + i] * R[6 + j];
    gfc_mtv(Re, Vd + 3, Rwd);
    e[0] = g[3] - gd[3]; e[1] = g[7] - gd[7]; e[2] = g[11] - gd[11];
    gfk_log_so3(Re, e + 3);
    gfc_mv(R, V, rv); gfc_mv(Rd, Vd, rdv);
    for (int i = 0; i < 3; i++) { ev[i] = rv[i] - rdv[i]; ev[3 + i] = V[3 + i] - Rwd[i]; }
    gfk_mvd(Kv, ev, 6, a); gfk_mvd(Kp, e, 6, t6);
    for (int i = 0; i < 6; i++) a[i] += t6[i];
    gfc_cross(Vd + 3, Vd, t3);
    for (int i = 0; i < 3; i++) u3[i] = Ad[i] + t3[i];
    gfc_mv(Rd, u3, ddrd);
    for (int i = 0; i < 3; i++) u3[i] = ddrd[i] - a[i];
    gfc_mtv(R, u3, rv);
    gfc_cross(V + 3, V, t3);
    for (int i = 0; i < 3; i++) out[i] = rv[i] - t3[i];
    gfc_mtv(Re, Ad + 3, rv);
    gfc_cross(ev + 3, Rwd, t3);
    for (int i = 0; i < 3; i++) out[3 + i] = rv[i] - t3[i] - a[3 + i];
    return 0;
}
/* The desired pose (16, row major), body twist and acceleration of a sinusoid path
   (x, x', x'') = K (1, sin th, cos th), th = omega t + phase (gforce.control.trajectory's
   SinusoidPath): code 1 in (r, phi), as RPYTrajectory (eqs. 5.12-5.13); code 2 in
   (x, y, alpha), as PlanarTrajectory. */
static void gfk_desired(int code, const double *K, double omega, double phase, double t,
                        double *out)
{
    const int c = code == 1 ? 6 : 3;
    const double th = omega * t + phase, sn = sin(th), cs = cos(th);
    double X[18];
    for (int i = 0; i < 3 * c; i++) X[i] = K[3 * i] + K[3 * i + 1] * sn + K[3 * i + 2] * cs;
    const double *x = X, *dx = X + c, *ddx = X + 2 * c;
    if (code == 2) {
        const double ca = cos(x[2]), sa = sin(x[2]);
        const double v0 = ca * dx[0] + sa * dx[1], v1 = -sa * dx[0] + ca * dx[1];
        const double a0 = ca * ddx[0] + sa * ddx[1], a1 = -sa * ddx[0] + ca * ddx[1];
        const double w = dx[2];
        const double o[22] = {ca, -sa, 0.0, x[0], sa, ca, 0.0, x[1], 0.0, 0.0, 1.0, 0.0,
                              0.0, 0.0, 0.0, 1.0, v0, v1, w, a0 + w * v1, a1 - w * v0, ddx[2]};
        memcpy(out, o, sizeof o);
        return;
    }
    const double *phi = x + 3, *dphi = dx + 3;
    const double c1 = cos(phi[0]), s1 = sin(phi[0]), c2 = cos(phi[1]), s2 = sin(phi[1]);
    const double c3 = cos(phi[2]), s3 = sin(phi[2]);
    const double R[9] = {c1 * c2, c1 * s2 * s3 - s1 * c3, c1 * s2 * c3 + s1 * s3,
                         s1 * c2, s1 * s2 * s3 + c1 * c3, s1 * s2 * c3 - c1 * s3,
                         -s2, c2 * s3, c2 * c3};
    double v[3], w[3], lin[3], wv[3], ang[3], ud[3];
    gfc_mtv(R, dx, v);
    gfk_rate_times(phi, dphi, w);
    gfc_mtv(R, ddx, lin);
    gfc_cross(w, v, wv);
    gfk_rate_times(phi, ddx + 3, ang);
    gfk_rate_dot_times(phi, dphi, ud);
    for (int i = 0; i < 3; i++) {
        out[4 * i] = R[3 * i]; out[4 * i + 1] = R[3 * i + 1]; out[4 * i + 2] = R[3 * i + 2];
        out[4 * i + 3] = x[i];
        out[16 + i] = v[i]; out[19 + i] = w[i];
        out[22 + i] = lin[i] - wv[i]; out[25 + i] = ang[i] + ud[i];
    }
    out[12] = 0.0; out[13] = 0.0; out[14] = 0.0; out[15] = 1.0;
}
/* Solve A X = B in place for an r x r A (row major, destroyed) and c right-hand columns
   of B (r x c row major): Gaussian elimination with partial pivoting; 1 if singular. */
static int gfk_solve(double *A, int r, double *B, int c)
{
    for (int a = 0; a < r; a++) {
        int p = a;
        for (int b = a + 1; b < r; b++) if (fabs(A[b * r + a]) > fabs(A[p * r + a])) p = b;
        if (!(A[p * r + a] != 0.0)) return 1;
        if (p != a) {
            for (int j = 0; j < r; j++) { double t = A[a*r+j]; A[a*r+j] = A[p*r+j]; A[p*r+j] = t; }
            for (int j = 0; j < c; j++) { double t = B[a*c+j]; B[a*c+j] = B[p*c+j]; B[p*c+j] = t; }
        }
        for (int b = a + 1; b < r; b++) {
            const double l = A[b * r + a] / A[a * r + a];
            if (l == 0.0) continue;
            for (int j = a; j < r; j++) A[b * r + j] -= l * A[a * r + j];
            for (int j = 0; j < c; j++) B[b * c + j] -= l * B[a * c + j];
        }
    }
    for (int a = r - 1; a >= 0; a--)
        for (int j = 0; j < c; j++) {
            double s = B[a * c + j];
            for (int b = a + 1; b < r; b++) s -= A[a * r + b] * B[b * c + j];
            B[a * c + j] = s / A[a * r + a];
        }
    return 0;
}
int gfk_tick(void *const *p)
{
    const int *ip = (const int *)p[0], *lip = (const int *)p[5];
    const double *in = (const double *)p[2], *ldp = (const double *)p[6];
    const double *lin = (const double *)p[7];
    double *out = (double *)p[3], *lout = (double *)p[8];
    const int k = ip[0], m = ip[1], n = ip[2], planar = ip[3];
    const int d = planar ? 3 : 6;
    const int law = lip[0], thesis = lip[1], param = lip[2], with_torque = lip[3];
    for (int i = 0; i < 2 * m + 16 + d; i++) if (!isfinite(in[i])) return 1;
    const int rc = gfk_update(p);
    if (rc != 0) return -1;
    const double *M = out, *N = out + m * m, *J = N + m, *ch = J + n * m, *bo = ch + n;
    const double *mu = bo + d;
    const double *G = ldp, *Gp = G + d * n, *Mo = Gp + n * d, *Kp = Mo + d * d;
    const double *Kv = Kp + d * d, kp = Kv[d * d], kv = Kv[d * d + 1];
    const double rpy_tol = Kv[d * d + 2], mtol = Kv[d * d + 3], *qr = Kv + d * d + 4;
    const double *q = in, *dq = in + m, *pose = in + 2 * m, *tw = in + 2 * m + 16;
    const double *gd = lin, *Vd = gd + 16, *Ad = Vd + d, *xod = Ad + d, *corr = xod + n;
    double *Vdot = lout, *e = Vdot + d, *ev = e + d, *w = ev + d, *xr = w + d;
    double *qdd = xr + n, *tau0 = qdd + m, *tau = tau0 + m;
    for (int f = 0; f < k; f++) if (!(mu[f] >= mtol)) return 2;
    if (lip[4] == 1 || lip[4] == 2)
        gfk_desired(lip[4], qr + m + 2, qr[m], qr[m + 1], corr[n], (double *)lin);
    if (gfk_reference(param, pose, tw, gd, Vd, Ad, Kp, Kv, rpy_tol, Vdot, e, ev)) return 3;
    gfk_mvd(Mo, Vdot, d, w);                                /* w = M_o V'_ref + b_o */
    for (int i = 0; i < d; i++) w[i] += bo[i];
    for (int a = 0; a < n; a++) {                           /* x_ref = G^+ w + x_o^d */
        double s = 0.0;
        for (int i = 0; i < d; i++) s += Gp[a * d + i] * w[i];
        xr[a] = s + xod[a];
    }
    const int *fi = ip + 5;
    for (int f = 0; f < k; f++) {
        const int nf = fi[10*f], qo = fi[10*f+1], ro = fi[10*f+2], ns = fi[10*f+3];
        double B[GFK_MAXB], Jb[GFK_MAXB * GFK_MAXJ], *qf = qdd + qo;
        if (ns > GFK_MAXB || nf > GFK_MAXJ) return -1;
        for (int a = 0; a < ns; a++) {                      /* rhs = G^T V'_ref - c_h */
            double s = 0.0;
            for (int i = 0; i < d; i++) s += G[i * n + ro + a] * Vdot[i];
            B[a] = s - ch[ro + a];
            for (int j = 0; j < nf; j++) Jb[a * nf + j] = J[(size_t)(ro + a) * m + qo + j];
        }
        if (law == 1) {                                      /* q'' = J_i^-1 rhs_i */
            if (ns != nf) return -1;
            double A[GFK_MAXB * GFK_MAXB];
            memcpy(A, Jb, sizeof(double) * (size_t)(ns * ns));
            if (gfk_solve(A, ns, B, 1)) return 4;
            memcpy(qf, B, sizeof(double) * (size_t)ns);
        } else {                                             /* J_i^+ rhs + (I - J_i^+ J_i) z */
            double A[GFK_MAXB * GFK_MAXB], LU[GFK_MAXB * GFK_MAXB], z[GFK_MAXJ], u[GFK_MAXB];
            for (int a = 0; a < ns; a++)
                for (int b = 0; b < ns; b++) {
                    double s = 0.0;
                    for (int j = 0; j < nf; j++) s += Jb[a * nf + j] * Jb[b * nf + j];
                    A[a * ns + b] = s;
                }
            memcpy(LU, A, sizeof LU);
            if (gfk_solve(LU, ns, B, 1)) return 4;
            for (int j = 0; j < nf; j++) {
                double s = 0.0;
                for (int a = 0; a < ns; a++) s += Jb[a * nf + j] * B[a];
                qf[j] = s;
            }
            if (thesis) {                                    /* z = -M_i^-1 J_i^T y_i */
                double Mi[GFK_MAXJ * GFK_MAXJ], y[GFK_MAXB];
                for (int a = 0; a < ns; a++) {               /* y = G^+ M_o V'_ref + x_o */
                    double gb = 0.0;
                    for (int i = 0; i < d; i++) gb += Gp[(ro + a) * d + i] * bo[i];
                    y[a] = (xr[ro + a] - gb) - corr[ro + a];
                }
                for (int j = 0; j < nf; j++) {
                    double s = 0.0;
                    for (int a = 0; a < ns; a++) s += Jb[a * nf + j] * y[a];
                    z[j] = s;
                    for (int l = 0; l < nf; l++) Mi[j * nf + l] = M[(size_t)(qo + j) * m + qo + l];
                }
                if (gfk_solve(Mi, nf, z, 1)) return 4;
                for (int j = 0; j < nf; j++) z[j] = -z[j];
            } else {                           /* posture: -K_nv q' - K_np (q - q_rest) */
                for (int j = 0; j < nf; j++)
                    z[j] = -kv * dq[qo + j] - kp * (q[qo + j] - qr[qo + j]);
            }
            for (int a = 0; a < ns; a++) {                   /* z -= J_i^+ J_i z */
                double s = 0.0;
                for (int j = 0; j < nf; j++) s += Jb[a * nf + j] * z[j];
                u[a] = s;
            }
            memcpy(LU, A, sizeof LU);
            if (gfk_solve(LU, ns, u, 1)) return 4;
            for (int j = 0; j < nf; j++) {
                double s = 0.0;
                for (int a = 0; a < ns; a++) s += Jb[a * nf + j] * u[a];
                qf[j] += z[j] - s;
            }
        }
        for (int j = 0; j < nf; j++) {                       /* tau0 = M q'' + N */
            double s = 0.0;
            for (int l = 0; l < nf; l++) s += M[(size_t)(qo + j) * m + qo + l] * qf[l];
            tau0[qo + j] = s + N[qo + j];
            if (with_torque) {                               /* tau = tau0 + J^T x_ref */
                double t = 0.0;
                for (int a = 0; a < ns; a++) t += Jb[a * nf + j] * xr[ro + a];
                tau[qo + j] = tau0[qo + j] + t;
            }
        }
    }
    return 0;
}
"""
#: The kernel's C source: gforce's chain kernel (:func:`gforce._chain_kernel.c_source`,
#: the one implementation of a chain's forward pass, RNEA and CRBA in C) followed by the
#: hand-object part and the coordinated law.
C_SOURCE = _chain_kernel.c_source() + _HAND_SOURCE + _LAW_SOURCE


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
