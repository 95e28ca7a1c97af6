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
 * The second-order-cone kernels (soc_nt, soc_apply_w, soc_jordan_div, soc_max_step) are
 * in soc_kernels.c, which c_source() places before this file.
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
#ifndef GF_ABI
#error "this is the body of gforce's codegen solver: gforce.forces.codegen.c_source() prepends the GF_* definitions of one structure"
#endif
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
            soc_apply_w(wb, w->eta[j], v + r0, y + r0, q, inv);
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
        } else if (!soc_nt(s + r0, z + r0, q, w->wv + r0, w->eta + j, w->lam + r0,
                           w->lamdet + j)) {
            return 0;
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
            soc_jordan_div(lam + r0, w->lamdet[j], v + r0, u + r0, q);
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
            a = soc_max_step(u + r0, d + r0, a, q);
            if (a < 0.0) return 0.0;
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
