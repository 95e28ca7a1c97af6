"""The ``codegen`` backend: an interior-point solver compiled for one problem structure.

At construction the backend writes a small C program -- a primal-dual
interior-point method for the conic QP of the problem's
:class:`~gforce.forces.layout.ConicLayout`, with every dimension and the cone
layout fixed as compile-time constants -- compiles it with the system C
compiler into a shared library, caches the library on disk and loads it with
:mod:`ctypes` (standard library only: no code generator or binding package).
Every tick only numbers are written into a preallocated buffer and one C
function is called.

The method (after Boyd & Wegbreit, "Fast computation of optimal contact
forces", IEEE T-RO 23(6), 2007, and Vandenberghe's CVXOPT ``coneqp``):
Nesterov-Todd scaling, Mehrotra predictor-corrector, the scaled KKT system
reduced to ``[P + G^T W^-2 G, A^T; A, 0]`` (``n_var + d + n_r`` square) and
factored by an *envelope* LDL^T that finds the block-diagonal structure of
the cones (and a diagonal ``P``) from exact zeros at run time, so its cost
grows with the contacts, not their cube; static and dynamic regularisation,
iterative refinement of the corrector on the unregularised system.
Infeasibility is detected by a Farkas certificate ``A^T z = 0, b^T z < 0,
z in C*`` (checked in C); its wrench part goes to the allocator, which
verifies it independently (:mod:`gforce.forces.certificate`).

Supported: all four objectives (``min_norm``, ``track``, ``max_margin``,
``min_max_normal``), exact cones and pyramids (``edges``), ``G x = w``,
``x in R(J_h)``, normal-force limits, torque limits, the budget, the cone
margin and the friction safety factor -- everything the layout encodes.
Interior-point methods gain nothing from a warm start; ``warm_start`` is
accepted and ignored.  One backend instance must not be used by two threads
at once (each instance owns its workspace; separate instances are independent).

Failure handling: if the compiled solver stops without a verdict (iteration
limit, numerical trouble) the tick is re-solved by the ``clarabel`` backend
(option ``fallback=True``, default; ``solver_status`` then says
``"codegen ... -> clarabel ..."``), so a hard tick costs time, never a wrong
answer.  With ``fallback=False`` such a tick is reported as failed.

Cache: ``$GFORCE_CACHE_DIR/codegen/<key>/`` (default
``~/.cache/gforce/codegen/<key>/``, or the option ``cache_dir``) holds the
generated source, the library and ``build.json``.  ``<key>`` is a SHA-256 of
exactly what is compiled in -- the generated C source (dimensions, cone
sizes), the compiler command and its ``--version``, the flags, the platform,
the ABI and gforce versions -- so problems that share a structure share a
library (``mu``, ``gamma``, limits and weights are run-time numbers).  Builds
go to a temporary directory renamed into place, so concurrent builders never
see a half-written library; a corrupt entry is set aside and rebuilt.

Compiler: ``$CC`` if set (it may carry arguments), else ``cc``, ``gcc`` or
``clang`` on ``PATH``; a real compile of a probe program is checked once per
process; without one :class:`~gforce.errors.CompilerUnavailable` says what
to install.  The first build of a structure takes ~1 s.

Options: ``cache_dir`` (path), ``tol`` (gap and feasibility tolerance,
relative and absolute, in [1e-15, 1e-3], default 1e-12), ``max_iter`` (50),
``fallback`` (True).

>>> import tempfile
>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces import ForceProblem, ForceAllocator
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
...                         [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
>>> p = ForceProblem.from_grasp(g, "track", squeeze=3.0)
>>> alloc = ForceAllocator(p, backend="codegen", cache_dir=tempfile.mkdtemp())
>>> sol = alloc.solve(g.G, [0, 0, -1.0, 0, 0, 0])
>>> sol.status, bool(sol.wrench_residual < 1e-9), alloc.backend.build.compiled
('optimal', True, True)
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import logging
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BackendError, CompilerUnavailable, ValidationError
from .backend import FAILED, INFEASIBLE, OPTIMAL, Backend, RawResult
from .problem import TickData

__all__ = [
    "ABI_VERSION",
    "BACKEND",
    "BuildInfo",
    "CodegenBackend",
    "CompiledSolver",
    "c_source",
    "cache_root",
    "find_compiler",
    "structure_key",
]

log = logging.getLogger(__name__)

#: Version of the C interface (``gf_dims`` returns it); part of the cache key.
ABI_VERSION = 1

_FLAGS = ("-std=c99", "-O3", "-fPIC", "-shared", "-fno-math-errno")
_STATUS = {1: "solved", 2: "primal_infeasible", 3: "max_iterations", 4: "numerical_error"}
_INFO = 8
#: Reduced tolerance at which a solve stopped early still counts (``"almost_solved"``).
_REDUCED_TOL = 1e-8

# The solver.  ``c_source`` prepends the structure's header (GF_N, GF_NP, GF_M, GF_NB,
# GF_DEG, GF_ABI and the cone block tables).
_C_BODY = r"""
/* gforce codegen: a primal-dual interior-point method compiled for one conic-QP structure.
 *
 *   minimise  1/2 x'Px + q'x   subject to   A x = b,   s = h - G x  in  K,
 *   K = C_1 x ... x C_nb, each C_j the orthant R+^{q_j} or the second-order cone
 *   {s_0 >= ||(s_1, ..., s_{q_j - 1})||}.
 *
 * Nesterov-Todd scaling W (W z = W^-1 s = lam), Mehrotra predictor-corrector.  Each
 * Newton system is the scaled KKT system
 *   P dx + A'dy + Gs'dzt = r1,   A dx = r2,   Gs dx - dzt = r3,     Gs = W^-1 G,
 * reduced to [P + Gs'Gs, A'; A, 0] and factored by an envelope LDL' with static and
 * dynamic regularisation; the corrector is refined on the unregularised scaled system.
 * Every dimension is a compile-time constant (the header generated before this text);
 * sparsity (block-diagonal cones, diagonal P) is found at run time from exact zeros.
 * The workspace is owned by the caller, so the code is reentrant.
 *
 * Data layout (one buffer, row-major): P (N x N), q (N), A (NP x N), b (NP), G (M x N), h (M).
 * Output buffer: x (N), y (NP), z (M), s (M), info (8).
 * settings: [0] max_iter, [1] eps_abs, [2] eps_rel, [3] eps_feas, [4] eps_inf, [5] static reg.
 * info: [0] status, [1] iterations, [2] primal objective, [3] dual objective,
 *       [4] primal residual, [5] dual residual, [6] s'z, [7] certificate residual.
 * status: 1 solved; 2 primal infeasible (y, z: A'y + G'z = 0, b'y + h'z = -1, z in K);
 *         3 iteration limit; 4 numerical trouble (step or scaling failed) -- then x, y, z, s
 *         and info hold the best iterate seen (by the relative measure of residuals and
 *         gap), not the last, which may have degraded when the scaling grew ill-conditioned.
 */
#include <math.h>
#include <string.h>

#define NK (GF_N + GF_NP)
#define NKA (NK > 0 ? NK : 1)
#define MA (GF_M > 0 ? GF_M : 1)
#define PA (GF_NP > 0 ? GF_NP : 1)
#define BA (GF_NB > 0 ? GF_NB : 1)

typedef struct {
    double L[NKA * NKA];        /* reduced KKT, then its LDL' factor (unit lower) */
    double D[NKA], iD[NKA], ld[NKA];
    int first[NKA];             /* envelope: first nonzero column of each row */
    int p_lo[GF_N], p_hi[GF_N]; /* nonzero column range of each row of P */
    int c_lo[BA], c_hi[BA];     /* nonzero column range of each cone block of G */
    double Ws[MA * GF_N];       /* W^-1 G */
    double wv[MA];              /* orthant: sqrt(s/z); SOC: the NT point wbar */
    double eta[BA], lamdet[BA];
    double lam[MA];
    double rx[GF_N], ry[PA], rz[MA];
    double dx[GF_N], dy[PA], dz[MA], ds[MA];
    double dxa[GF_N], dya[PA], dza[MA], dsa[MA];
    double rc[MA], t1[MA], t2[MA], gz[GF_N];
    double rhs[NKA], sol[NKA];
    double r1[GF_N], r2[PA];
    double e1[GF_N], e2[PA], e3[MA], cx[GF_N], cy[PA], cz[MA];
    double bx[GF_N], by[PA], bz[MA], bs[MA], binfo[5]; /* the best iterate */
} gf_work;

int gf_work_size(void) { return (int)sizeof(gf_work); }

int gf_dims(int *out) {
    out[0] = GF_N; out[1] = GF_NP; out[2] = GF_M; out[3] = GF_NB; out[4] = GF_DEG;
    return GF_ABI;
}

static double dot(const double *a, const double *b, int n) {
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
}

static double nrminf(const double *a, int n) {
    double m = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        double v = fabs(a[i]);
        if (v > m) m = v;
    }
    return m;
}

/* out = G x (M), using the cone blocks' column ranges */
static void g_mul(const gf_work *w, const double *G, const double *x, double *out) {
    int j, r, c;
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j], lo = w->c_lo[j], hi = w->c_hi[j];
        for (r = r0; r < r0 + q; ++r) {
            const double *gr = G + r * GF_N;
            double v = 0.0;
            for (c = lo; c < hi; ++c) v += gr[c] * x[c];
            out[r] = v;
        }
    }
}

/* out = G' z (N) */
static void gt_mul(const gf_work *w, const double *G, const double *z, double *out) {
    int j, r, c;
    for (c = 0; c < GF_N; ++c) out[c] = 0.0;
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j], lo = w->c_lo[j], hi = w->c_hi[j];
        for (r = r0; r < r0 + q; ++r) {
            const double *gr = G + r * GF_N;
            double v = z[r];
            for (c = lo; c < hi; ++c) out[c] += gr[c] * v;
        }
    }
}

/* y = W v (inv = 0) or W^-1 v (inv = 1), block by block */
static void apply_w(const gf_work *w, const double *v, double *y, int inv) {
    int j, i;
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
        const double *wb = w->wv + r0;
        if (GF_BLK_KIND[j] == 0) {
            if (inv) for (i = 0; i < q; ++i) y[r0 + i] = v[r0 + i] / wb[i];
            else for (i = 0; i < q; ++i) y[r0 + i] = v[r0 + i] * wb[i];
        } else {
            double a = wb[0], e = w->eta[j], qv = 0.0, v0 = v[r0], c;
            for (i = 1; i < q; ++i) qv += wb[i] * v[r0 + i];
            if (inv) {
                y[r0] = (a * v0 - qv) / e;
                c = -v0 + qv / (1.0 + a);
                for (i = 1; i < q; ++i) y[r0 + i] = (v[r0 + i] + c * wb[i]) / e;
            } else {
                y[r0] = e * (a * v0 + qv);
                c = v0 + qv / (1.0 + a);
                for (i = 1; i < q; ++i) y[r0 + i] = e * (v[r0 + i] + c * wb[i]);
            }
        }
    }
}

/* Nesterov-Todd scaling at interior (s, z); lam = W z.  Returns 0 if not interior. */
static int nt_scaling(gf_work *w, const double *s, const double *z) {
    int j, i;
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
        if (GF_BLK_KIND[j] == 0) {
            for (i = 0; i < q; ++i) {
                if (!(s[r0 + i] > 0.0) || !(z[r0 + i] > 0.0)) return 0;
                w->wv[r0 + i] = sqrt(s[r0 + i] / z[r0 + i]);
            }
        } else {
            double s1 = sqrt(dot(s + r0 + 1, s + r0 + 1, q - 1));
            double z1 = sqrt(dot(z + r0 + 1, z + r0 + 1, q - 1));
            double sr = (s[r0] - s1) * (s[r0] + s1), zr = (z[r0] - z1) * (z[r0] + z1);
            double sn, zn, sz = 0.0, g;
            if (!(sr > 0.0) || !(zr > 0.0) || !(s[r0] > 0.0) || !(z[r0] > 0.0)) return 0;
            sn = sqrt(sr);
            zn = sqrt(zr);
            for (i = 0; i < q; ++i) sz += s[r0 + i] * z[r0 + i];
            sz /= sn * zn;
            g = sqrt(0.5 * (1.0 + sz));
            w->wv[r0] = (s[r0] / sn + z[r0] / zn) / (2.0 * g);
            for (i = 1; i < q; ++i) w->wv[r0 + i] = (s[r0 + i] / sn - z[r0 + i] / zn) / (2.0 * g);
            w->eta[j] = sqrt(sn / zn);
            /* lam = W z in closed form; its J-norm^2 is sn zn exactly */
            {
                double c = sqrt(sn * zn), s0 = s[r0] / sn, z0 = z[r0] / zn;
                double f = c / (s0 + z0 + 2.0 * g);
                w->lam[r0] = g * c;
                for (i = 1; i < q; ++i)
                    w->lam[r0 + i] = f * ((g + z0) * s[r0 + i] / sn + (g + s0) * z[r0 + i] / zn);
                w->lamdet[j] = sn * zn;
            }
        }
    }
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
        if (GF_BLK_KIND[j] == 0)
            for (i = 0; i < q; ++i) w->lam[r0 + i] = sqrt(s[r0 + i] * z[r0 + i]);
    }
    return 1;
}

/* u = lam \ v: the solution of lam o u = v (Jordan product) */
static void jordan_div(const gf_work *w, const double *v, double *u) {
    const double *lam = w->lam;
    int j, i;
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
        if (GF_BLK_KIND[j] == 0) {
            for (i = 0; i < q; ++i) u[r0 + i] = v[r0 + i] / lam[r0 + i];
        } else {
            double l0 = lam[r0], det = w->lamdet[j], u0;
            double lv = dot(lam + r0 + 1, v + r0 + 1, q - 1);
            u0 = (l0 * v[r0] - lv) / det;
            u[r0] = u0;
            for (i = 1; i < q; ++i) u[r0 + i] = (v[r0 + i] - u0 * lam[r0 + i]) / l0;
        }
    }
}

/* out = u o v */
static void jordan_prod(const double *u, const double *v, double *out) {
    int j, i;
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
        if (GF_BLK_KIND[j] == 0) {
            for (i = 0; i < q; ++i) out[r0 + i] = u[r0 + i] * v[r0 + i];
        } else {
            double d = 0.0;
            for (i = 0; i < q; ++i) d += u[r0 + i] * v[r0 + i];
            for (i = 1; i < q; ++i) out[r0 + i] = u[r0] * v[r0 + i] + v[r0] * u[r0 + i];
            out[r0] = d;
        }
    }
}

/* the largest a in (0, amax] with u + a d in K, for u interior */
static double max_step(const double *u, const double *d, double amax) {
    int j, i;
    double a = amax;
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
        if (GF_BLK_KIND[j] == 0) {
            for (i = 0; i < q; ++i)
                if (d[r0 + i] < 0.0) {
                    double t = -u[r0 + i] / d[r0 + i];
                    if (t < a) a = t;
                }
        } else {
            /* f(t) = qa t^2 + 2 qb t + qc with qc > 0: its first positive root */
            double u1 = sqrt(dot(u + r0 + 1, u + r0 + 1, q - 1));
            double qa = d[r0] * d[r0], qb = u[r0] * d[r0], qc = (u[r0] - u1) * (u[r0] + u1);
            double disc, rt, qq, t;
            for (i = 1; i < q; ++i) {
                qa -= d[r0 + i] * d[r0 + i];
                qb -= u[r0 + i] * d[r0 + i];
            }
            if (d[r0] < 0.0) {
                t = -u[r0] / d[r0];
                if (t < a) a = t;
            }
            if (!(qc > 0.0)) return 0.0;
            if (qa == 0.0) {
                if (qb < 0.0) {
                    t = -qc / (2.0 * qb);
                    if (t < a) a = t;
                }
                continue;
            }
            disc = qb * qb - qa * qc;
            if (disc < 0.0) continue;
            rt = sqrt(disc);
            qq = (qb >= 0.0) ? -(qb + rt) : (-qb + rt);
            t = qq / qa;
            if (t > 0.0 && t < a) a = t;
            if (qq != 0.0) {
                t = qc / qq;
                if (t > 0.0 && t < a) a = t;
            }
        }
    }
    return a;
}

/* Backtrack (x 0.8) until every cone block of the new point keeps
 * sqrt(J(s_j) J(z_j)) >= GF_BETA mu (orthant: s_i z_i >= GF_BETA mu), J the J-norm^2:
 * a wide neighbourhood of the central path, so no block reaches the boundary early. */
#define GF_BETA 1e-4
static double centred_step(gf_work *w, const double *s, const double *z, double alpha) {
    int tries, j, i;
    double *sn = w->t1, *zn = w->t2;
    for (tries = 0; tries < 30; ++tries, alpha *= 0.8) {
        double mu, lim;
        int ok = 1;
        for (i = 0; i < GF_M; ++i) {
            sn[i] = s[i] + alpha * w->ds[i];
            zn[i] = z[i] + alpha * w->dz[i];
        }
        mu = dot(sn, zn, GF_M) / (GF_DEG > 0 ? GF_DEG : 1);
        lim = GF_BETA * mu;
        for (j = 0; j < GF_NB && ok; ++j) {
            int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
            if (GF_BLK_KIND[j] == 0) {
                for (i = 0; i < q; ++i)
                    if (!(sn[r0 + i] * zn[r0 + i] >= lim)) ok = 0;
            } else {
                double s1 = sqrt(dot(sn + r0 + 1, sn + r0 + 1, q - 1));
                double z1 = sqrt(dot(zn + r0 + 1, zn + r0 + 1, q - 1));
                double sr = (sn[r0] - s1) * (sn[r0] + s1), zr = (zn[r0] - z1) * (zn[r0] + z1);
                if (!(sr > 0.0 && zr > 0.0 && sqrt(sr) * sqrt(zr) >= lim)) ok = 0;
            }
        }
        if (ok) return alpha;
    }
    return 0.0;
}

/* u += (1 + alpha) e when u is not in the interior of K (alpha: distance to the boundary) */
static void shift_into_cone(double *u) {
    int j, i;
    double alpha = -1e300, sh;
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
        if (GF_BLK_KIND[j] == 0) {
            for (i = 0; i < q; ++i)
                if (-u[r0 + i] > alpha) alpha = -u[r0 + i];
        } else {
            double t = sqrt(dot(u + r0 + 1, u + r0 + 1, q - 1)) - u[r0];
            if (t > alpha) alpha = t;
        }
    }
    if (alpha < -1e-8) return;
    sh = 1.0 + (alpha > 0.0 ? alpha : 0.0);
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], q = GF_BLK_SIZE[j];
        if (GF_BLK_KIND[j] == 0) {
            for (i = 0; i < q; ++i) u[r0 + i] += sh;
        } else {
            u[r0] += sh;
        }
    }
}

/* L = [P + Gs'Gs, A'; A, 0] (lower triangle used), Gs = W^-1 G (= G if ident) */
static void build_kkt(gf_work *w, const double *P, const double *A, const double *G, int ident) {
    int i, j, c, r, blk;
    double *H = w->L;
    for (i = 0; i < GF_N; ++i) {
        for (j = 0; j <= i; ++j) H[i * NK + j] = 0.0;
        for (j = w->p_lo[i]; j < w->p_hi[i] && j <= i; ++j) H[i * NK + j] = P[i * GF_N + j];
    }
    for (blk = 0; blk < GF_NB; ++blk) {
        int r0 = GF_BLK_START[blk], q = GF_BLK_SIZE[blk], lo = w->c_lo[blk], hi = w->c_hi[blk];
        if (ident) {
            for (r = r0; r < r0 + q; ++r)
                for (c = lo; c < hi; ++c) w->Ws[r * GF_N + c] = G[r * GF_N + c];
        } else if (GF_BLK_KIND[blk] == 0) {
            for (r = r0; r < r0 + q; ++r) {
                double sc = 1.0 / w->wv[r];
                for (c = lo; c < hi; ++c) w->Ws[r * GF_N + c] = G[r * GF_N + c] * sc;
            }
        } else {
            const double *wb = w->wv + r0;
            double a = wb[0], ie = 1.0 / w->eta[blk], ia = 1.0 / (1.0 + a);
            for (c = lo; c < hi; ++c) {
                double qv = 0.0, v0 = G[r0 * GF_N + c], cc;
                for (i = 1; i < q; ++i) qv += wb[i] * G[(r0 + i) * GF_N + c];
                w->Ws[r0 * GF_N + c] = (a * v0 - qv) * ie;
                cc = -v0 + qv * ia;
                for (i = 1; i < q; ++i)
                    w->Ws[(r0 + i) * GF_N + c] = (G[(r0 + i) * GF_N + c] + cc * wb[i]) * ie;
            }
        }
        for (r = r0; r < r0 + q; ++r) {
            const double *wr = w->Ws + r * GF_N;
            for (i = lo; i < hi; ++i) {
                double wi = wr[i];
                if (wi == 0.0) continue;
                for (j = lo; j <= i; ++j) H[i * NK + j] += wi * wr[j];
            }
        }
    }
    for (i = 0; i < GF_NP; ++i) {
        for (j = 0; j < GF_N; ++j) H[(GF_N + i) * NK + j] = A[i * GF_N + j];
        for (j = 0; j <= i; ++j) H[(GF_N + i) * NK + GF_N + j] = 0.0;
    }
}

/* in-place envelope LDL' of L + diag(+dreg I, -dreg I); a pivot of the wrong sign or below
 * dreg is replaced by sign * dreg (dynamic regularisation, corrected by the refinement) */
static void factor(gf_work *w, double dreg) {
    int i, j, k;
    double *L = w->L;
    for (i = 0; i < NK; ++i) {
        const double *row = L + i * NK;
        int f = 0;
        while (f < i && row[f] == 0.0) ++f;
        w->first[i] = f;
    }
    for (i = 0; i < NK; ++i) {
        double *li = L + i * NK, di, sgn = (i < GF_N) ? 1.0 : -1.0;
        int fi = w->first[i];
        for (j = fi; j < i; ++j) {
            const double *lj = L + j * NK;
            int f = fi > w->first[j] ? fi : w->first[j];
            double v = li[j];
            for (k = f; k < j; ++k) v -= w->ld[k] * lj[k];
            w->ld[j] = v;                 /* L[i][j] D[j] */
            li[j] = v * w->iD[j];
        }
        di = li[i] + sgn * dreg;
        for (k = fi; k < i; ++k) di -= w->ld[k] * li[k];
        if (!(di * sgn >= dreg)) di = sgn * dreg;
        w->D[i] = di;
        w->iD[i] = 1.0 / di;
    }
}

static void ldl_solve(const gf_work *w, const double *b, double *x) {
    int i, k;
    const double *L = w->L;
    for (i = 0; i < NK; ++i) {
        const double *li = L + i * NK;
        double s = b[i];
        for (k = w->first[i]; k < i; ++k) s -= li[k] * x[k];
        x[i] = s;
    }
    for (i = 0; i < NK; ++i) x[i] *= w->iD[i];
    for (i = NK - 1; i > 0; --i) {
        const double *li = L + i * NK;
        double xi = x[i];
        for (k = w->first[i]; k < i; ++k) x[k] -= li[k] * xi;
    }
}

/* eliminate dzt = Gs dx - r3, solve the reduced system with the factor */
static void reduced_solve(gf_work *w, const double *r1, const double *r2, const double *r3,
                          double *dx, double *dy, double *dzt) {
    int c;
    gt_mul(w, w->Ws, r3, w->rhs);
    for (c = 0; c < GF_N; ++c) w->rhs[c] += r1[c];
    for (c = 0; c < GF_NP; ++c) w->rhs[GF_N + c] = r2[c];
    ldl_solve(w, w->rhs, w->sol);
    for (c = 0; c < GF_N; ++c) dx[c] = w->sol[c];
    for (c = 0; c < GF_NP; ++c) dy[c] = w->sol[GF_N + c];
    g_mul(w, w->Ws, dx, dzt);
    for (c = 0; c < GF_M; ++c) dzt[c] -= r3[c];
}

/* the scaled KKT system, refined (up to `refine` steps) on its unregularised residual */
static void kkt_solve(gf_work *w, const double *P, const double *A, const double *r1,
                      const double *r2, const double *r3, double *dx, double *dy, double *dzt,
                      int refine) {
    int it, i, j, c;
    double bn = nrminf(r1, GF_N), t, prev = HUGE_VAL;
    t = nrminf(r2, GF_NP);
    if (t > bn) bn = t;
    t = nrminf(r3, GF_M);
    if (t > bn) bn = t;
    reduced_solve(w, r1, r2, r3, dx, dy, dzt);
    for (it = 0; it < refine; ++it) {
        double en;
        gt_mul(w, w->Ws, dzt, w->e1);
        for (c = 0; c < GF_N; ++c) {
            double v = r1[c] - w->e1[c];
            for (j = w->p_lo[c]; j < w->p_hi[c]; ++j) v -= P[c * GF_N + j] * dx[j];
            for (i = 0; i < GF_NP; ++i) v -= A[i * GF_N + c] * dy[i];
            w->e1[c] = v;
        }
        g_mul(w, w->Ws, dx, w->e3);
        for (c = 0; c < GF_M; ++c) w->e3[c] = r3[c] + dzt[c] - w->e3[c];
        for (i = 0; i < GF_NP; ++i) w->e2[i] = r2[i] - dot(A + i * GF_N, dx, GF_N);
        en = nrminf(w->e1, GF_N);
        t = nrminf(w->e2, GF_NP);
        if (t > en) en = t;
        t = nrminf(w->e3, GF_M);
        if (t > en) en = t;
        if (!(en < prev)) {
            /* refinement stopped converging: undo the last correction */
            if (it > 0) {
                for (c = 0; c < GF_N; ++c) dx[c] -= w->cx[c];
                for (i = 0; i < GF_NP; ++i) dy[i] -= w->cy[i];
                for (c = 0; c < GF_M; ++c) dzt[c] -= w->cz[c];
            }
            break;
        }
        if (en <= 1e-13 * (1.0 + bn)) break;
        prev = en;
        reduced_solve(w, w->e1, w->e2, w->e3, w->cx, w->cy, w->cz);
        for (c = 0; c < GF_N; ++c) dx[c] += w->cx[c];
        for (i = 0; i < GF_NP; ++i) dy[i] += w->cy[i];
        for (c = 0; c < GF_M; ++c) dzt[c] += w->cz[c];
    }
}

/* Newton direction for lam o (dzt + dst) = rc:
 *   P dx + A'dy + G'dz = -rx,  A dx = -ry,  G dx + ds = -rz;
 * scaled: Gs dx - dzt = -W^-1 rz - lam \ rc */
static void direction(gf_work *w, const double *P, const double *A, const double *G,
                      double *dx, double *dy, double *dz, double *ds, int refine) {
    int r, c;
    jordan_div(w, w->rc, w->t1);
    apply_w(w, w->rz, w->t2, 1);
    for (r = 0; r < GF_M; ++r) w->t2[r] = -w->t2[r] - w->t1[r];
    for (c = 0; c < GF_N; ++c) w->r1[c] = -w->rx[c];
    for (c = 0; c < GF_NP; ++c) w->r2[c] = -w->ry[c];
    kkt_solve(w, P, A, w->r1, w->r2, w->t2, dx, dy, w->t1, refine);
    apply_w(w, w->t1, dz, 1);
    g_mul(w, G, dx, ds);
    for (r = 0; r < GF_M; ++r) ds[r] = -w->rz[r] - ds[r];
}

int gf_solve(void *work, const double *data, const double *settings, double *out) {
    gf_work *w = (gf_work *)work;
    const double *P = data, *q = P + GF_N * GF_N, *A = q + GF_N, *b = A + GF_NP * GF_N;
    const double *G = b + GF_NP, *h = G + GF_M * GF_N;
    double *x = out, *y = x + GF_N, *z = y + GF_NP, *s = z + GF_M, *info = s + GF_M;
    int max_iter = (int)settings[0], it, i, r, c, j, status = 3, refine = 3;
    double eps_abs = settings[1], eps_rel = settings[2], eps_feas = settings[3];
    double eps_inf = settings[4], dreg = settings[5];
    double nb = nrminf(b, GF_NP), nh = nrminf(h, GF_M), nq = nrminf(q, GF_N);
    double pres = 0, dres = 0, gap = 0, pobj = 0, dobj = 0, cert = 0;
    double best = HUGE_VAL;

    /* run-time sparsity: column ranges of P's rows and of every cone block of G */
    for (i = 0; i < GF_N; ++i) {
        int lo = GF_N, hi = 0;
        for (c = 0; c < GF_N; ++c)
            if (P[i * GF_N + c] != 0.0) {
                if (c < lo) lo = c;
                hi = c + 1;
            }
        if (hi < lo) lo = hi = 0;
        w->p_lo[i] = lo;
        w->p_hi[i] = hi;
    }
    for (j = 0; j < GF_NB; ++j) {
        int r0 = GF_BLK_START[j], qq = GF_BLK_SIZE[j], lo = GF_N, hi = 0;
        for (r = r0; r < r0 + qq; ++r)
            for (c = 0; c < GF_N; ++c)
                if (G[r * GF_N + c] != 0.0) {
                    if (c < lo) lo = c;
                    if (c + 1 > hi) hi = c + 1;
                }
        if (hi < lo) lo = hi = 0;
        w->c_lo[j] = lo;
        w->c_hi[j] = hi;
    }

    /* initial point: min 1/2 x'Px + q'x + 1/2 ||s||^2 s.t. Ax = b, Gx + s = h; then shift */
    build_kkt(w, P, A, G, 1);
    factor(w, dreg);
    for (c = 0; c < GF_N; ++c) w->r1[c] = -q[c];
    for (i = 0; i < GF_NP; ++i) w->r2[i] = b[i];
    kkt_solve(w, P, A, w->r1, w->r2, h, x, y, z, refine);
    for (r = 0; r < GF_M; ++r) s[r] = -z[r];
    shift_into_cone(s);
    shift_into_cone(z);

    for (it = 0;; ++it) {
        double sz = dot(s, z, GF_M), xPx = 0.0, qx = dot(q, x, GF_N);
        double by = dot(b, y, GF_NP), hz = dot(h, z, GF_M), mu, t;
        /* residuals rx = Px + q + A'y + G'z, ry = Ax - b, rz = Gx + s - h */
        gt_mul(w, G, z, w->gz);
        for (c = 0; c < GF_N; ++c) {
            double px = 0.0, v;
            for (j = w->p_lo[c]; j < w->p_hi[c]; ++j) px += P[c * GF_N + j] * x[j];
            xPx += x[c] * px;
            v = q[c] + px;
            for (i = 0; i < GF_NP; ++i) v += A[i * GF_N + c] * y[i];
            w->rx[c] = v + w->gz[c];
        }
        g_mul(w, G, x, w->rz);
        for (r = 0; r < GF_M; ++r) w->rz[r] += s[r] - h[r];
        for (i = 0; i < GF_NP; ++i) w->ry[i] = dot(A + i * GF_N, x, GF_N) - b[i];
        if (!isfinite(sz + xPx + qx + by + hz + dot(x, x, GF_N) + dot(y, y, GF_NP) +
                      dot(w->rx, w->rx, GF_N) + dot(w->rz, w->rz, GF_M) +
                      dot(w->ry, w->ry, GF_NP))) {
            status = 4;
            break;
        }
        pobj = 0.5 * xPx + qx;
        dobj = -0.5 * xPx - by - hz;
        gap = sz;
        mu = sz / (GF_DEG > 0 ? GF_DEG : 1);
        pres = nrminf(w->ry, GF_NP);
        t = nrminf(w->rz, GF_M);
        if (t > pres) pres = t;
        dres = nrminf(w->rx, GF_N);
        {
            double ag = fabs(pobj - dobj);
            double m = fabs(pobj) < fabs(dobj) ? fabs(pobj) : fabs(dobj);
            if (pres <= eps_feas * (1.0 + (nb > nh ? nb : nh)) && dres <= eps_feas * (1.0 + nq) &&
                ((gap <= eps_abs && ag <= eps_abs) || (gap <= eps_rel * m && ag <= eps_rel * m))) {
                status = 1;
                break;
            }
        }
        /* remember the best iterate by the relative measure of the reduced-accuracy
         * test (almost_solved): a stop without a verdict returns it, not the last */
        {
            double sc = fabs(pobj) < fabs(dobj) ? fabs(pobj) : fabs(dobj), m, v;
            if (sc < 1.0) sc = 1.0;
            m = pres / (1.0 + (nb > nh ? nb : nh));
            v = dres / (1.0 + nq);
            if (v > m) m = v;
            v = gap / sc;
            if (v > m) m = v;
            v = fabs(pobj - dobj) / sc;
            if (v > m) m = v;
            if (m < best) {
                best = m;
                memcpy(w->bx, x, sizeof(double) * GF_N);
                if (GF_NP > 0) memcpy(w->by, y, sizeof(double) * GF_NP);
                memcpy(w->bz, z, sizeof(double) * GF_M);
                memcpy(w->bs, s, sizeof(double) * GF_M);
                w->binfo[0] = pobj; w->binfo[1] = dobj; w->binfo[2] = pres;
                w->binfo[3] = dres; w->binfo[4] = gap;
            }
        }
        /* primal infeasibility: A'y + G'z = 0, b'y + h'z < 0 (z in K holds throughout) */
        if (by + hz < 0.0) {
            double nyz = 0.0, ny = nrminf(y, GF_NP), nz = nrminf(z, GF_M);
            for (c = 0; c < GF_N; ++c) {
                double v = w->gz[c];
                for (i = 0; i < GF_NP; ++i) v += A[i * GF_N + c] * y[i];
                if (fabs(v) > nyz) nyz = fabs(v);
            }
            cert = nyz / (-(by + hz));
            if (cert <= eps_inf && -(by + hz) > eps_inf * (ny > nz ? ny : nz)) {
                status = 2;
                break;
            }
        }
        if (it >= max_iter) {
            status = 3;
            break;
        }
        if (!nt_scaling(w, s, z)) {
            status = 4;
            break;
        }
        build_kkt(w, P, A, G, 0);
        factor(w, dreg);

        /* predictor (affine scaling): rc = -lam o lam, unrefined */
        jordan_prod(w->lam, w->lam, w->rc);
        for (r = 0; r < GF_M; ++r) w->rc[r] = -w->rc[r];
        direction(w, P, A, G, w->dxa, w->dya, w->dza, w->dsa, refine);
        {
            double aa = max_step(s, w->dsa, 1.0), az = max_step(z, w->dza, 1.0), sigma, alpha;
            double g1 = 0.0;
            if (az < aa) aa = az;
            for (r = 0; r < GF_M; ++r) g1 += (s[r] + aa * w->dsa[r]) * (z[r] + aa * w->dza[r]);
            sigma = g1 / sz;
            if (sigma < 0.0) sigma = 0.0;
            if (sigma > 1.0) sigma = 1.0;
            sigma = sigma * sigma * sigma;
            /* corrector: rc = -lam o lam - (W^-1 dsa) o (W dza) + sigma mu e */
            apply_w(w, w->dsa, w->t1, 1);
            apply_w(w, w->dza, w->t2, 0);
            jordan_prod(w->t1, w->t2, w->ds);
            jordan_prod(w->lam, w->lam, w->rc);
            for (r = 0; r < GF_M; ++r) w->rc[r] = -w->rc[r] - w->ds[r];
            for (j = 0; j < GF_NB; ++j) {
                int r0 = GF_BLK_START[j], qq = GF_BLK_SIZE[j];
                if (GF_BLK_KIND[j] == 0) {
                    for (i = 0; i < qq; ++i) w->rc[r0 + i] += sigma * mu;
                } else {
                    w->rc[r0] += sigma * mu;
                }
            }
            direction(w, P, A, G, w->dx, w->dy, w->dz, w->ds, refine);
            alpha = max_step(s, w->ds, 1.0 / 0.99);
            az = max_step(z, w->dz, 1.0 / 0.99);
            if (az < alpha) alpha = az;
            alpha *= 0.99;
            if (alpha > 1.0) alpha = 1.0;
            alpha = centred_step(w, s, z, alpha);
            if (!(alpha > 1e-10) ||
                !isfinite(dot(w->dx, w->dx, GF_N) + dot(w->dy, w->dy, GF_NP) +
                          dot(w->dz, w->dz, GF_M) + dot(w->ds, w->ds, GF_M))) {
                status = 4;   /* keep the last finite iterate */
                break;
            }
            for (c = 0; c < GF_N; ++c) x[c] += alpha * w->dx[c];
            for (i = 0; i < GF_NP; ++i) y[i] += alpha * w->dy[i];
            for (r = 0; r < GF_M; ++r) {
                s[r] += alpha * w->ds[r];
                z[r] += alpha * w->dz[r];
            }
        }
    }
    if ((status == 3 || status == 4) && best < HUGE_VAL) {
        /* no verdict: hand back the best iterate seen (the last may have degraded) */
        memcpy(x, w->bx, sizeof(double) * GF_N);
        if (GF_NP > 0) memcpy(y, w->by, sizeof(double) * GF_NP);
        memcpy(z, w->bz, sizeof(double) * GF_M);
        memcpy(s, w->bs, sizeof(double) * GF_M);
        pobj = w->binfo[0]; dobj = w->binfo[1]; pres = w->binfo[2];
        dres = w->binfo[3]; gap = w->binfo[4];
    }
    if (status == 2) {
        double sc = -1.0 / (dot(b, y, GF_NP) + dot(h, z, GF_M));
        for (i = 0; i < GF_NP; ++i) y[i] *= sc;
        for (r = 0; r < GF_M; ++r) z[r] *= sc;
    }
    info[0] = status;
    info[1] = it;
    info[2] = pobj;
    info[3] = dobj;
    info[4] = pres;
    info[5] = dres;
    info[6] = gap;
    info[7] = cert;
    return status;
}
"""


def c_source(n: int, n_eq: int, blocks: tuple[tuple[str, int], ...]) -> str:
    """The C source of the solver for one structure.

    ``n`` variables, ``n_eq`` equality rows, and ``blocks`` the inequality
    cones in row order, each ``("nonneg", size)`` or ``("soc", size)`` (the
    first entry of a second-order block is the bound).
    """
    if n < 1:
        raise ValidationError("n", f"a conic program needs at least one variable, got {n}")
    starts, kinds, sizes = [], [], []
    r = 0
    for i, (kind, size) in enumerate(blocks):
        if kind not in ("nonneg", "soc") or int(size) < 1 or (kind == "soc" and size < 2):
            raise ValidationError("blocks", f"unsupported cone block {(kind, size)!r}",
                                  index=i, value=(kind, size))
        starts.append(r)
        kinds.append(0 if kind == "nonneg" else 1)
        sizes.append(int(size))
        r += int(size)
    deg = sum(s if k == 0 else 1 for k, s in zip(kinds, sizes, strict=True))

    def arr(v: list[int]) -> str:
        return "{" + ", ".join(str(i) for i in (v or [0])) + "}"

    head = (f"/* generated by gforce.forces.codegen: n = {n}, equalities = {n_eq}, "
            f"cones = {list(blocks)} */\n"
            f"#define GF_ABI {ABI_VERSION}\n#define GF_N {n}\n#define GF_NP {n_eq}\n"
            f"#define GF_M {r}\n#define GF_NB {len(blocks)}\n#define GF_DEG {deg}\n"
            f"static const int GF_BLK_KIND[] = {arr(kinds)};\n"
            f"static const int GF_BLK_SIZE[] = {arr(sizes)};\n"
            f"static const int GF_BLK_START[] = {arr(starts)};\n")
    return head + _C_BODY


# -- compiler ---------------------------------------------------------------------------

_PROBES: dict[tuple[str, ...], str | None] = {}


def find_compiler() -> list[str]:
    """The C compiler command: ``$CC`` (split like a shell) or ``cc``/``gcc``/``clang``.

    Raises :class:`~gforce.errors.CompilerUnavailable` if none is found or if it
    cannot compile and link a probe shared library (checked once per process
    and command).
    """
    env = os.environ.get("CC", "").strip()
    if env:
        cmd = shlex.split(env)
        if shutil.which(cmd[0]) is None:
            raise CompilerUnavailable(
                f"the codegen backend needs a C compiler: $CC = {env!r} is not an executable "
                f"on PATH; set CC to a working compiler (e.g. gcc) or unset it")
    else:
        found = next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)
        if found is None:
            raise CompilerUnavailable(
                "the codegen backend needs a C compiler, and none of cc, gcc, clang is on "
                "PATH: install one (Debian/Ubuntu: `apt-get install gcc`) or set CC; "
                "meanwhile use backend='clarabel'")
        cmd = [shutil.which(found) or found]
    key = tuple(cmd)
    if key not in _PROBES:
        _PROBES[key] = _probe(cmd)
    err = _PROBES[key]
    if err is not None:
        raise CompilerUnavailable(
            f"the C compiler {' '.join(cmd)!r} cannot build a shared library here: {err}; "
            f"install a working compiler (Debian/Ubuntu: `apt-get install gcc`) or set CC")
    return list(cmd)


def _probe(cmd: list[str]) -> str | None:
    with tempfile.TemporaryDirectory(prefix="gforce-cc-probe-") as tmp:
        src = Path(tmp, "probe.c")
        src.write_text("#include <math.h>\ndouble gf_probe(double x) { return sqrt(x); }\n")
        try:
            proc = subprocess.run([*cmd, *_FLAGS, "-o", str(Path(tmp, "probe.so")), str(src),
                                   "-lm"], capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.SubprocessError) as exc:
            return str(exc)
        if proc.returncode != 0 or not Path(tmp, "probe.so").exists():
            return (proc.stderr or proc.stdout).strip()[:500] or f"exit {proc.returncode}"
        try:
            lib = ctypes.CDLL(str(Path(tmp, "probe.so")))
            lib.gf_probe.restype = ctypes.c_double
            lib.gf_probe.argtypes = [ctypes.c_double]
            if lib.gf_probe(4.0) != 2.0:
                return "the probe library computed a wrong result"
        except OSError as exc:
            return f"the probe library does not load ({exc})"
    return None


_VERSIONS: dict[tuple[str, ...], str] = {}


def _compiler_version(cmd: list[str]) -> str:
    key = tuple(cmd)
    if key not in _VERSIONS:
        try:
            out = subprocess.run([*cmd, "--version"], capture_output=True, text=True,
                                 timeout=60).stdout
        except (OSError, subprocess.SubprocessError):
            out = ""
        _VERSIONS[key] = out.strip().splitlines()[0] if out.strip() else "unknown"
    return _VERSIONS[key]


# -- cache ------------------------------------------------------------------------------

def cache_root(cache_dir: str | os.PathLike | None = None) -> Path:
    """Directory that holds one sub-directory per compiled structure.

    ``cache_dir`` if given, else ``$GFORCE_CACHE_DIR/codegen``, else
    ``$XDG_CACHE_HOME/gforce/codegen`` (``~/.cache/gforce/codegen``).
    """
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("GFORCE_CACHE_DIR")
    if env:
        return Path(env) / "codegen"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "gforce" / "codegen"


def structure_key(source: str, compiler: list[str]) -> str:
    """The cache key (24 hex digits) of a solver source built with ``compiler``."""
    from .. import __version__

    h = hashlib.sha256()
    for part in (f"abi={ABI_VERSION}", f"gforce={__version__}", " ".join(compiler),
                 _compiler_version(compiler), " ".join(_FLAGS), sys.platform,
                 platform.machine(), source):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


@dataclass(frozen=True)
class BuildInfo:
    """Where a compiled solver came from.

    Attributes
    ----------
    key:
        The cache key (:func:`structure_key`).
    library:
        Path of the shared library.
    compiled:
        True if this process compiled it, False if it was loaded from the cache.
    compile_time:
        Seconds the compilation took (when it was built, possibly by another process).
    compiler:
        The compiler command and version line.
    """

    key: str
    library: Path
    compiled: bool
    compile_time: float
    compiler: str


_LIB = "libgforce_codegen.so"


def _load(path: Path, dims: tuple[int, ...]) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    out = (ctypes.c_int * 5)()
    lib.gf_dims.restype = ctypes.c_int
    lib.gf_dims.argtypes = [ctypes.c_void_p]
    abi = lib.gf_dims(out)
    if abi != ABI_VERSION or tuple(out) != dims:
        raise OSError(f"library {path} has ABI {abi} and dimensions {tuple(out)}, "
                      f"expected ABI {ABI_VERSION} and {dims}")
    return lib


def _build(source: str, dims: tuple[int, ...], cache_dir: str | os.PathLike | None
           ) -> tuple[ctypes.CDLL, BuildInfo]:
    cmd = find_compiler()
    key = structure_key(source, cmd)
    root = cache_root(cache_dir)
    final = root / key
    lib_path = final / _LIB
    compiler = f"{' '.join(cmd)} ({_compiler_version(cmd)})"
    if lib_path.exists():
        try:
            lib = _load(lib_path, dims)
            meta = json.loads((final / "build.json").read_text())
            log.debug("codegen: loaded %s from the cache", lib_path)
            return lib, BuildInfo(key, lib_path, False, float(meta.get("compile_time", 0.0)),
                                  compiler)
        except (OSError, ValueError, KeyError) as exc:
            log.warning("codegen: cache entry %s is unusable (%s); rebuilding", final, exc)
            aside = root / f".{key}.broken-{os.getpid()}-{time.monotonic_ns()}"
            try:
                os.rename(final, aside)
                shutil.rmtree(aside, ignore_errors=True)
            except OSError:
                pass
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}.tmp-", dir=root))
    except OSError as exc:
        raise BackendError(f"codegen: cannot create the cache directory {root} ({exc}); "
                           f"set GFORCE_CACHE_DIR or the cache_dir option to a writable "
                           f"directory") from None
    try:
        src = tmp / "gforce_codegen.c"
        src.write_text(source)
        t0 = time.perf_counter()
        proc = subprocess.run([*cmd, *_FLAGS, "-o", str(tmp / _LIB), str(src), "-lm"],
                              capture_output=True, text=True, timeout=600)
        elapsed = time.perf_counter() - t0
        if proc.returncode != 0:
            raise BackendError(f"codegen: the C compiler failed on the generated solver "
                               f"({' '.join(cmd)}, exit {proc.returncode}): "
                               f"{(proc.stderr or proc.stdout).strip()[:2000]}")
        (tmp / "build.json").write_text(json.dumps(
            {"key": key, "compiler": compiler, "flags": list(_FLAGS), "abi": ABI_VERSION,
             "dims": list(dims), "compile_time": elapsed,
             "built": time.strftime("%Y-%m-%dT%H:%M:%S")}, indent=1))
        try:
            os.rename(tmp, final)
            log.info("codegen: compiled %s in %.2f s", final, elapsed)
            compiled = True
        except OSError:
            # another process won the race: use its (complete) entry
            shutil.rmtree(tmp, ignore_errors=True)
            compiled = False
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    try:
        lib = _load(lib_path, dims)
    except OSError as exc:
        raise BackendError(f"codegen: the compiled solver {lib_path} does not load: {exc}"
                           ) from None
    return lib, BuildInfo(key, lib_path, compiled, elapsed, compiler)


# -- the compiled solver ----------------------------------------------------------------

class CompiledSolver:
    """A compiled interior-point solver for one conic-QP structure (dense data).

    Solves ``min 1/2 x^T P x + q^T x`` s.t. ``A x = b``, ``h - G x in K`` with
    ``K`` the product of ``blocks`` (``("nonneg", r)`` / ``("soc", q)``).  Write
    the numbers into the views :attr:`P` (n, n), :attr:`q` (n,), :attr:`A`
    (n_eq, n), :attr:`b` (n_eq,), :attr:`G` (m, n), :attr:`h` (m,) and call
    :meth:`solve`; the results are in the views :attr:`x`, :attr:`y`, :attr:`z`,
    :attr:`s` (overwritten by the next call) and :attr:`info`.

    >>> import tempfile
    >>> S = CompiledSolver(2, 1, (("nonneg", 2),), cache_dir=tempfile.mkdtemp())
    >>> S.P[:] = np.eye(2); S.A[:] = [[1.0, 1.0]]; S.b[:] = [1.0]; S.G[:] = -np.eye(2)
    >>> S.solve(), np.round(S.x, 6).tolist()       # min |x|^2/2, x1 + x2 = 1, x >= 0
    ('solved', [0.5, 0.5])
    """

    def __init__(self, n: int, n_eq: int, blocks: tuple[tuple[str, int], ...], *,
                 cache_dir: str | os.PathLike | None = None, tol: float = 1e-12,
                 max_iter: int = 50) -> None:
        self.source = c_source(n, n_eq, tuple(blocks))
        self.blocks = tuple((str(k), int(s)) for k, s in blocks)
        m = sum(s for _, s in self.blocks)
        deg = sum(s if k == "nonneg" else 1 for k, s in self.blocks)
        self.n, self.n_eq, self.m = n, n_eq, m
        self.lib, self.build = _build(self.source, (n, n_eq, m, len(self.blocks), deg),
                                      cache_dir)
        nw = (int(self.lib.gf_work_size()) + 7) // 8
        self._work = np.zeros(nw)
        self._data = np.zeros(n * n + n + n_eq * n + n_eq + m * n + m)
        self._out = np.zeros(n + n_eq + 2 * m + _INFO)
        sizes = [(n, n), (n,), (n_eq, n), (n_eq,), (m, n), (m,)]
        views, o = [], 0
        for shp in sizes:
            size = int(np.prod(shp))
            views.append(self._data[o:o + size].reshape(shp))
            o += size
        self.P, self.q, self.A, self.b, self.G, self.h = views
        o = 0
        outs = []
        for size in (n, n_eq, m, m, _INFO):
            outs.append(self._out[o:o + size])
            o += size
        self.x, self.y, self.z, self.s, self.info = outs
        self.settings = np.zeros(6)
        self.set_tolerances(tol, max_iter)
        fn = self.lib.gf_solve
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_void_p] * 4
        self._fn = fn
        self._args = tuple(a.ctypes.data for a in (self._work, self._data, self.settings,
                                                   self._out))

    def set_tolerances(self, tol: float = 1e-12, max_iter: int = 50) -> None:
        """Gap/feasibility tolerance (relative and absolute) and the iteration limit."""
        if not (isinstance(tol, (int, float)) and 1e-15 <= tol <= 1e-3):
            raise ValidationError("tol", f"must be a number in [1e-15, 1e-3], got {tol!r}",
                                  value=tol)
        if not (isinstance(max_iter, (int, np.integer)) and 1 <= max_iter <= 10000):
            raise ValidationError("max_iter", f"must be an integer in [1, 10000], got "
                                  f"{max_iter!r}", value=max_iter)
        # max_iter, eps_abs, eps_rel, eps_feas, eps_inf, static regularisation
        self.settings[:] = (max_iter, tol, tol, tol, 1e-9, 1e-9)

    def solve(self) -> str:
        """Run the solver on the current data; returns its status name.

        ``"solved"``, ``"primal_infeasible"`` (then ``y, z`` hold a Farkas
        certificate: ``A^T y + G^T z = 0``, ``b.y + h.z = -1``, ``z in K``),
        ``"max_iterations"`` or ``"numerical_error"``.
        """
        return _STATUS[self._fn(*self._args)]

    def solve_code(self) -> int:
        """:meth:`solve` returning the raw status code (1..4), for the per-tick path."""
        return self._fn(*self._args)

    def almost_solved(self, tol: float = _REDUCED_TOL) -> bool:
        """Whether the last iterate meets the reduced tolerance ``tol`` (relative).

        For a solve that stopped at the iteration limit or on numerical
        trouble: primal and dual residuals and the duality gap within ``tol``
        (relative to the data and the objective), the last iterate finite.
        """
        i = self.info
        if not np.all(np.isfinite(self._out)):
            return False
        nb = max(float(np.max(np.abs(self.b), initial=0.0)),
                 float(np.max(np.abs(self.h), initial=0.0)))
        nq = float(np.max(np.abs(self.q), initial=0.0))
        pobj, dobj = float(i[2]), float(i[3])
        scale = max(1.0, min(abs(pobj), abs(dobj)))
        return bool(i[4] <= tol * (1.0 + nb) and i[5] <= tol * (1.0 + nq)
                    and i[6] <= tol * scale and abs(pobj - dobj) <= tol * scale)

    @property
    def iterations(self) -> int:
        """Iterations of the last solve."""
        return int(self.info[1])

    def residuals(self) -> dict[str, float]:
        """The last solve's ``primal`` and ``dual`` residuals (inf-norm) and ``gap`` (s.z)."""
        return {"primal": float(self.info[4]), "dual": float(self.info[5]),
                "gap": float(self.info[6])}


# -- the backend ------------------------------------------------------------------------

class CodegenBackend(Backend):
    """Force allocation by a solver compiled for the problem's structure (module docstring).

    Attributes
    ----------
    layout:
        The problem's :class:`~gforce.forces.layout.ConicLayout`.
    solver:
        The :class:`CompiledSolver`.
    build:
        Its :class:`BuildInfo` (``build.compiled`` is False when it came from the cache).
    """

    name = "codegen"
    exact = True
    defaults = {"cache_dir": None, "tol": 1e-12, "max_iter": 50, "fallback": True}

    @classmethod
    def available(cls) -> None:
        """Raise :class:`~gforce.errors.CompilerUnavailable` if no C compiler works here."""
        find_compiler()

    def __init__(self, problem: Any, **options: Any) -> None:
        super().__init__(problem, **options)
        options = self.options
        fallback = options["fallback"]
        if not isinstance(fallback, bool):
            raise ValidationError("fallback", f"must be True or False, got {fallback!r}",
                                  value=fallback)
        self.fallback = fallback
        lay = self.layout = problem.layout()
        cones = lay.cones
        n_eq = lay.n_eq
        blocks = tuple(c for c in cones if c[0] != "zero")
        if sum(s for kind, s in cones if kind == "zero") != n_eq or (
                n_eq and cones[0] != ("zero", n_eq)):
            raise BackendError(f"codegen: unexpected layout cones {cones} (the equality rows "
                               f"must come first)")
        wr, rr, tr = lay.wrench_rows, lay.range_rows, lay.torque_rows
        d = wr.stop - wr.start
        # a G without full row rank (two point contacts: rank 5) gives linearly dependent
        # equality rows, which make the reduced KKT system singular and the LP-like
        # objectives fragile: the solver is compiled for r = rank G independent rows
        # U_r^T G x = U_r^T w instead (U_r: G's left singular vectors, per G)
        self._rank = r = (problem.G_rank if d and problem.G_rank < d and wr.start == 0
                          else d)
        self._drop = d - r
        self.solver = S = CompiledSolver(lay.n_var, n_eq - self._drop, blocks,
                                         cache_dir=options["cache_dir"],
                                         tol=options["tol"],
                                         max_iter=options["max_iter"])
        self.build = S.build
        # constant data, once
        P = lay.P.toarray()
        S.P[:] = P + P.T - np.diag(np.diag(P))
        S.q[:] = lay.q_base
        A = lay.dense_A(lay.A.data)
        S.A[:r] = A[:r]                 # the wrench rows: zeros, written per tick
        S.A[r:] = A[d:n_eq]
        S.G[:] = A[n_eq:]
        S.b[:r] = lay.b_base[:r]
        S.b[r:] = lay.b_base[d:n_eq]
        S.h[:] = lay.b_base[n_eq:]
        # per-tick views into the data buffer
        n, m = lay.n_x, problem.m
        self._n = n
        self._G = S.A[:r, :n] if d else None
        self._w = S.b[:r] if d else None
        self._N = (S.A[rr.start - self._drop:rr.stop - self._drop, :n] if rr.stop > rr.start
                   else None)
        self._red_key: bytes | None = None     # G's bytes of the cached U_r, U_perp
        self._Ur = self._Up = None
        self._red_ok = True
        t0 = tr.start - n_eq
        self._jp = self._jm = None
        if problem.tau_max is not None:
            self._jp = (S.G[t0:t0 + m, :n], S.h[t0:t0 + m], problem.tau_max.copy())
            t0 += m
        if problem.tau_min is not None:
            self._jm = (S.G[t0:t0 + m, :n], S.h[t0:t0 + m], problem.tau_min.copy())
        self._track = lay.objective == "track"
        self._q = S.q[:n]
        self._negw = -problem.weights
        self._aux = lay.n_var > n
        self._b_full = np.zeros(lay.n_rows)
        self._it = S.n + S.n_eq + 2 * S.m + 1      # index of info[1] (iterations) in _out
        self._clarabel: Backend | None = None
        self._check_mapping()

    def _row_basis(self, G: np.ndarray) -> None:
        """``U_r`` (d, r) and ``U_perp`` (d, d - r) of ``G``'s SVD, cached on ``G``'s bytes.

        ``_red_ok`` is False when ``G``'s numerical rank exceeds ``r`` (the reduced rows
        would drop part of ``G x = w``: such a tick goes to the fallback).
        """
        key = G.tobytes()
        if key != self._red_key:
            U, sv, _ = np.linalg.svd(G)
            rank = int(np.sum(sv > sv[0] * 1e-10)) if sv.size and sv[0] > 0 else 0
            self._Ur, self._Up = U[:, :self._rank], U[:, self._rank:]
            self._red_ok = rank <= self._rank
            self._red_key = key

    def _write(self, tick: TickData) -> None:
        """Write one tick's numbers into the solver's data (no allocation of problem data)."""
        if self._G is not None:
            if self._drop:
                self._row_basis(tick.G)
                Urt = self._Ur.T
                self._G[...] = Urt @ tick.G
                self._w[...] = Urt @ tick.w
            else:
                self._G[...] = tick.G
                self._w[...] = tick.w
        if self._N is not None:
            self._N[...] = tick.N.T
        if self._jp is not None:
            J, h, tmax = self._jp
            J[...] = tick.J_h.T
            np.subtract(tmax, tick.tau0, out=h)
        if self._jm is not None:
            J, h, tmin = self._jm
            np.negative(tick.J_h.T, out=J)
            np.subtract(tick.tau0, tmin, out=h)
        if self._track:
            np.multiply(self._negw, tick.x_ref, out=self._q)

    def _check_mapping(self) -> None:
        """Check, once, that :meth:`_write` reproduces the layout's own ``fill_dense``."""
        p, lay, S = self.problem, self.layout, self.solver
        rng = np.random.default_rng(0)
        n, m, d = p.n, p.m, p.d
        N = rng.normal(size=(n, p.n_range)) if p.n_range else None
        tick = TickData(G=rng.normal(size=(d, n)), w=rng.normal(size=d),
                        J_h=rng.normal(size=(n, m)), N=N,
                        x_ref=rng.normal(size=n) if self._track else None,
                        tau0=rng.normal(size=m), Gpw=np.zeros(n))
        saved = S._data.copy()
        key = self._red_key
        self._write(tick)
        q, A, b = lay.fill_dense(tick)
        r, d, ne = self._rank, self._rank + self._drop, lay.n_eq
        if self._drop:            # the reduced wrench rows U_r^T [G, 0] and U_r^T w
            A = np.vstack([self._Ur.T @ A[:d], A[d:]])
            b = np.concatenate([self._Ur.T @ b[:d], b[d:]])
            ne -= self._drop
        ok = (np.array_equal(S.q, q) and np.array_equal(S.A[:r], A[:r])
              and np.array_equal(S.A[r:], A[r:ne]) and np.array_equal(S.G, A[ne:])
              and np.array_equal(S.b, b[:ne]) and np.array_equal(S.h, b[ne:]))
        S._data[:] = saved
        self._red_key = None if key is None else key
        if not ok:
            raise BackendError("codegen: the per-tick data mapping disagrees with the layout's "
                               "fill_dense (the layout's row order changed); please report")

    def solve(self, tick: TickData, warm_start: bool = True) -> RawResult:
        """Solve one tick (never raises for infeasibility; see the backend protocol)."""
        S = self.solver
        self._write(tick)
        if self._drop:
            wp = self._Up.T @ tick.w
            if float(wp @ wp) > (1e-9 * (1.0 + float(np.linalg.norm(tick.w)))) ** 2:
                # w has a part outside R(G): y = U_perp wp / |wp| separates (y . G x = 0)
                return RawResult(INFEASIBLE, solver_status="w has a component outside R(G)",
                                 dual_wrench=-(self._Up @ wp), dual_bound=0.0)
            if not self._red_ok:
                return self._fallback(tick, warm_start, "rank_exceeds_structure", 0, 0.0)
        t0 = time.perf_counter()
        code = S._fn(*S._args)
        elapsed = time.perf_counter() - t0
        if code == 1:
            out = S._out
            n = self._n
            return RawResult(OPTIMAL, out[:n].copy(), float(out[n]) if self._aux else None,
                             "solved", int(out[self._it]), elapsed)
        status = _STATUS[code]
        if code != 2 and S.almost_solved():
            n = self._n
            out = S._out
            return RawResult(OPTIMAL, x=out[:n].copy(),
                             aux=float(out[n]) if self._aux else None,
                             solver_status=f"almost_solved ({status})",
                             iterations=int(S.info[1]), solve_time=elapsed)
        if code == 2:
            from .clarabel_backend import farkas_parts

            # the certificate in the layout's rows: (y, z) with the wrench part mapped
            # back from the reduced rows (u = U_r y_r: A^T u-part is unchanged)
            b = self._b_full
            r, drop = self._rank, self._drop
            d = r + drop
            ne = S.n_eq + drop
            b[:d] = tick.w
            b[d:ne] = S.b[r:]
            b[ne:] = S.h
            yw = self._Ur @ S.y[:r] if drop else S.y[:r]
            zeta = np.concatenate([yw, S.y[r:], S.z])
            return RawResult(INFEASIBLE, solver_status=status, iterations=int(S.info[1]),
                             solve_time=elapsed,
                             **farkas_parts(zeta, b, self.layout.wrench_rows,
                                            self.layout.row_contact, self.problem.k))
        return self._fallback(tick, warm_start, status, int(S.info[1]), elapsed)

    def _fallback(self, tick: TickData, warm_start: bool, status: str, iterations: int,
                  elapsed: float) -> RawResult:
        """The tick re-solved by clarabel (``fallback=True``), else reported failed."""
        if not self.fallback:
            return RawResult(FAILED, solver_status=status, iterations=iterations,
                             solve_time=elapsed)
        if self._clarabel is None:
            from .clarabel_backend import ClarabelBackend

            self._clarabel = ClarabelBackend(self.problem)
        raw = self._clarabel.solve(tick, warm_start)
        log.info("codegen: %s after %d iterations; clarabel says %s", status,
                 iterations, raw.solver_status)
        raw.solver_status = f"codegen {status} -> clarabel {raw.solver_status}"
        raw.iterations += iterations
        raw.solve_time = elapsed + (raw.solve_time or 0.0)
        return raw


BACKEND = CodegenBackend
