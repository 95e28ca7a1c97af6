/* gforce fast: a structure-exploiting interior-point method for contact-force problems.
 *
 * After Boyd & Wegbreit, "Fast computation of optimal contact forces" (IEEE T-RO 23(6),
 * 2007): the equality G x = w is eliminated through a small Schur complement whose
 * every other block is one contact's, so an iteration costs O(k) small dense kernels.
 *
 * Problem (Clarabel's standard form, variables v = (x, a), a the 0 or 1 auxiliary):
 *   minimise 1/2 v'Pv + q'v   (P diagonal)
 *   subject to  E v = bE                       (p rows: G x = w, N^T x = 0; dense in x)
 *               h_j - A_j v in K_j             (local blocks: rows of one contact and a,
 *                                               or of a alone; K_j an orthant row or a SOC)
 *               hg - Ug x >= 0                 (ng global rows: torques, the budget)
 *
 * Method: the homogeneous self-dual embedding of Clarabel's QP form (x, z, s, tau,
 * kappa), Nesterov-Todd scaling W (W z = W^-1 s = lam), Mehrotra predictor-corrector.
 * The Newton system [P, A'; A, -W^2] is solved by eliminating every local block's
 * dz (W^-1 A_j is kept), then every contact's dx through the Cholesky factor of its
 * own (dim x dim) block B_c = P_c + sum_j A_j' W_j^-2 A_j, which leaves the
 * quasi-definite Schur complement S (ng + p + n_aux square):
 *   S = M' B^-1 M + diag(D_g^-1, delta, -h_aa),  M = [Ug', E', F],
 * factored by a dense LDL' without pivoting (ordering: positive block first).
 * Iterative refinement on the unregularised system recovers the regularisation.
 *
 * Stopping (all relative to the data): primal and dual residuals of (x/tau, z/tau)
 * below eps_feas, duality gap below eps_abs or eps_rel; primal infeasibility when
 * b'z < 0 and ||A'z|| <= eps_inf |b'z| (a Farkas certificate, scaled to b'z = -1).
 *
 * Structure (int array st), constant coefficients (double array cst), per-tick data
 * (double array data) and the workspace are owned by the caller: the code is
 * reentrant, and one compiled library serves every problem structure.
 *
 * The second-order-cone kernels (soc_nt, soc_apply_w, soc_jordan_div, soc_max_step) are
 * in soc_kernels.c, prepended to this file before it is compiled.
 */
#include <math.h>
#include <string.h>
#ifdef GF_DEBUG
#include <stdio.h>
#endif

#define GF_FAST_ABI 3
/* inlined into its callers (stage 1's kernel, specialised to constant sizes) */
#if defined(__GNUC__)
#define GF_INLINE static inline __attribute__((always_inline))
#else
#define GF_INLINE static inline
#endif
#define MAXD 8            /* largest contact dimension */
#ifndef GF_REDUCED
#define GF_REDUCED 1e3
#endif
#ifndef GF_EPS_INF_STALL
#define GF_EPS_INF_STALL 1e-4
#endif
#ifndef GF_REFINE_EPS
#define GF_REFINE_EPS 1e-15
#endif
#ifndef GF_REFINE_T
#define GF_REFINE_T 1
#endif
#ifndef GF_REFINE_C
#define GF_REFINE_C 8
#endif
#ifndef GF_STAGE0
#define GF_STAGE0 1
#endif
#ifndef GF_REFINE_A
#define GF_REFINE_A 0
#endif

/* st layout */
enum {
    S_N = 0, S_NAUX, S_P, S_NB, S_NG, S_K, S_D, S_ML, S_RMAX, S_DENSE, S_HDR
};
/* contacts: S_HDR + 4 c : offset, dim, model, normal (absolute index) */
/* blocks: after contacts, 6 j: kind (0 orthant row, 1 soc), size, contact (-1: aux only),
 *         row start (local rows), coefficient offset (cst), check class */
/* global rows: after blocks, 1 g: check class (3 torque, 4 budget, 0 none) */

typedef struct {
    int n, naux, nv, p, nb, ng, k, d, ml, mc, nc, deg, rmax, dense, nk;
    int u3;     /* the uniform structure (see "the uniform structure" below) */
    const int *con, *blk, *gcls;
} gf_dims;

static void dims_of(const int *st, gf_dims *D) {
    D->n = st[S_N]; D->naux = st[S_NAUX]; D->p = st[S_P]; D->nb = st[S_NB];
    D->ng = st[S_NG]; D->k = st[S_K]; D->d = st[S_D]; D->ml = st[S_ML];
    D->rmax = st[S_RMAX];
    D->dense = st[S_DENSE];
    D->nv = D->n + D->naux;
    D->mc = D->ml + D->ng;
    D->nc = D->ng + D->p + D->naux;
    D->nk = D->nv + D->p + D->mc;
    D->con = st + S_HDR;
    D->blk = D->con + 4 * D->k;
    D->gcls = D->blk + 6 * D->nb;
    {
        int j, deg = D->ng;
        for (j = 0; j < D->nb; ++j) deg += (D->blk[6 * j] == 0) ? D->blk[6 * j + 1] : 1;
        D->deg = deg;
    }
    /* the uniform structure: every contact a point contact (dim 3, at 3c) with one 3-row
     * second-order cone block of its own (rows 3c, coefficients at 12c), no auxiliary
     * variable, no global rows, the reduced path */
    {
        int c, u = D->naux == 0 && D->ng == 0 && !D->dense && D->nb == D->k && D->n == 3 * D->k
                   && D->ml == 3 * D->k && D->nc == D->p && D->p <= 8;
        for (c = 0; u && c < D->k; ++c) {
            const int *ci = D->con + 4 * c, *b = D->blk + 6 * c;
            u = ci[0] == 3 * c && ci[1] == 3 && b[0] == 1 && b[1] == 3 && b[2] == c
                && b[3] == 3 * c && b[4] == 12 * c;
        }
        D->u3 = u;
    }
}

/* data layout: E (p x n) | bE (p) | q (nv) | Pd (nv) | Ug (ng x n) | hg (ng) | hl (ml) */
typedef struct {
    const double *E, *bE, *q, *Pd, *Ug, *hg, *hl;
} gf_data;

static void data_of(const gf_dims *D, const double *data, gf_data *X) {
    X->E = data;
    X->bE = X->E + D->p * D->n;
    X->q = X->bE + D->p;
    X->Pd = X->q + D->nv;
    X->Ug = X->Pd + D->nv;
    X->hg = X->Ug + D->ng * D->n;
    X->hl = X->hg + D->ng;
}

int gf_fast_data_size(const int *st) {
    gf_dims D;
    dims_of(st, &D);
    return D.p * D.n + D.p + 2 * D.nv + D.ng * D.n + D.ng + D.ml;
}

/* workspace (doubles), carved in this order */
typedef struct {
    double *v, *y, *z, *s;          /* iterate: v (nv), y (p), z, s (mc: local then global) */
    double tau, kap;
    double *wv, *eta, *lam, *lamdet; /* scaling: wv (mc), eta, lamdet (nb), lam (mc) */
    double *Ws;                     /* W^-1 [A_j] per block, same layout as cst */
    double *Bl;                     /* per contact Cholesky factor (MAXD x MAXD) */
    double *Rb, *cnt, *iL;          /* per contact QR rows (rmax x MAXD), row counts, 1/L_ii */
    double *Kd, *piv;               /* dense path: the scaled KKT's LU factors, pivots */
    double *Y;                      /* B^-1 M (n x nc) */
    double *S, *Sd;                 /* Schur (nc x nc), LDL factor, its D */
    double *Fa;                     /* F (n) for the aux column */
    double haa;
    double *rx, *rz, *rt1;          /* residuals (nv, p + mc) */
    double *x1, *z1, *x2, *z2;      /* KKT solutions (nv, p + mc) */
    double *z1t, *z2t, *zt;         /* their scaled dz: W dz on the cone rows */
    double *dv, *dzz, *ds, *dva, *dza, *dsa;
    double *rc, *t1, *t2, *t3, *t4;
    double *rhox, *rhoz, *ex, *ez, *cx, *cz, *u, *ur;
    double *q1, *q2, *q3;           /* scratch of reduced_solve */
    double *bv, *by, *bzz, *bss;    /* best iterate */
    double *prev;                   /* warm start: v, y, z, s of the last solve */
    double *Kc;                     /* stage 1: per contact 4 x 4 blocks and solves */
    double *p2;                     /* stage 1's predictor: the solution before prev */
} gf_work;

static int work_of(const gf_dims *D, double *w, gf_work *W) {
    int nv = D->nv, p = D->p, mc = D->mc, nb = D->nb > 0 ? D->nb : 1, n = D->n;
    int nc = D->nc > 0 ? D->nc : 1, mz = p + mc;
    double *o = w;
#define TAKE(f, sz) do { W->f = o; o += (sz); } while (0)
    TAKE(v, nv); W->y = o; o += p; TAKE(z, mc); TAKE(s, mc);
    TAKE(wv, mc); TAKE(eta, nb); TAKE(lam, mc); TAKE(lamdet, nb);
    TAKE(Ws, 0);    /* sized below */
    {
        int j, tot = 0;
        for (j = 0; j < D->nb; ++j) {
            int c = D->blk[6 * j + 2], dim = c >= 0 ? D->con[4 * c + 1] : 0;
            tot += D->blk[6 * j + 1] * (dim + 1);
        }
        o += tot;
    }
    TAKE(Bl, D->k * MAXD * MAXD); TAKE(Rb, D->k * D->rmax * MAXD); TAKE(cnt, D->k); TAKE(iL, D->k * MAXD);
    TAKE(Kd, D->dense ? D->nk * D->nk : 0); TAKE(piv, D->dense ? D->nk : 0); TAKE(Y, n * nc); TAKE(S, nc * nc); TAKE(Sd, nc);
    TAKE(Fa, n);
    TAKE(rx, nv); TAKE(rz, mz); TAKE(rt1, nv);
    TAKE(x1, nv); TAKE(z1, mz); TAKE(x2, nv); TAKE(z2, mz);
    TAKE(z1t, mz); TAKE(z2t, mz); TAKE(zt, mz);
    TAKE(dv, nv); TAKE(dzz, mz); TAKE(ds, mc); TAKE(dva, nv); TAKE(dza, mz); TAKE(dsa, mc);
    TAKE(rc, mc); TAKE(t1, mz); TAKE(t2, mz); TAKE(t3, mz); TAKE(t4, mz);
    TAKE(rhox, nv); TAKE(rhoz, mz); TAKE(ex, nv); TAKE(ez, mz); TAKE(cx, nv); TAKE(cz, mz);
    TAKE(u, nc); TAKE(ur, nc);
    TAKE(q1, nv + mz); TAKE(q2, mz); TAKE(q3, mz);
    TAKE(bv, nv); TAKE(by, p); TAKE(bzz, mc); TAKE(bss, mc);
    TAKE(prev, nv + p + 2 * mc + 2);
    TAKE(Kc, D->u3 ? 16 * D->k + 4 * (p + 1) * D->k + 3 * D->k * p : 0);   /* + E' */
    TAKE(p2, D->u3 ? 2 * n + p + D->k + 1 : 0);
#undef TAKE
    return (int)(o - w);
}

int gf_fast_work_size(const int *st) {
    gf_dims D;
    gf_work W;
    static double base[1];
    dims_of(st, &D);
    return work_of(&D, base, &W) + 8;
}

int gf_fast_abi(void) { return GF_FAST_ABI; }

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
        double t = fabs(a[i]);
        if (t > m) m = t;
    }
    return m;
}

/* ---- small dense kernels ---------------------------------------------------------- */

/* Small fixed sizes.  The kernels below are written once for a runtime size and
 * instantiated (always inlined) with the sizes that occur -- 3 (point contacts, planar
 * wrenches), 2 (planar contacts), 4 (soft contacts), 6 (spatial wrenches) -- so that the
 * compiler unrolls them; the operations and their order are those of the generic
 * instance, so every instance gives bit-identical results. */
#define GF_INLINE static inline __attribute__((always_inline))
/* call body(args) with the runtime size n replaced by the constant it equals */
#define GF_SIZES(n, body)                                                              \
    do {                                                                               \
        switch (n) {                                                                   \
        case 2: { const int n_ = 2; body; } break;                                    \
        case 3: { const int n_ = 3; body; } break;                                    \
        case 4: { const int n_ = 4; body; } break;                                    \
        case 6: { const int n_ = 6; body; } break;                                    \
        default: { const int n_ = (n); body; }                                        \
        }                                                                              \
    } while (0)

/* x := L^-1 x and x := L^-T x (L lower, MAXD stride, iL its inverted diagonal) */
GF_INLINE void lower_solve_n(const double *L, const double *iL, const int dim, double *x) {
    int i, k;
    for (i = 0; i < dim; ++i) {
        double s = x[i];
        for (k = 0; k < i; ++k) s -= L[i * MAXD + k] * x[k];
        x[i] = s * iL[i];
    }
}

GF_INLINE void upper_solve_n(const double *L, const double *iL, const int dim, double *x) {
    int i, k;
    for (i = dim - 1; i >= 0; --i) {
        double s = x[i];
        for (k = i + 1; k < dim; ++k) s -= L[k * MAXD + i] * x[k];
        x[i] = s * iL[i];
    }
}

static void lower_solve(const double *L, const double *iL, int dim, double *x) {
    GF_SIZES(dim, lower_solve_n(L, iL, n_, x));
}

static void upper_solve(const double *L, const double *iL, int dim, double *x) {
    GF_SIZES(dim, upper_solve_n(L, iL, n_, x));
}

/* L^-1 applied to the nc columns of a dim x nc row-major block Y (row stride nc), row by
 * row: the same operations, per column, as lower_solve */
GF_INLINE void lower_solve_rows_n(const double *L, const double *iL, const int dim,
                                  const int nc, double *Y) {
    int i, k, j;
    for (i = 0; i < dim; ++i) {
        double *yi = Y + i * nc;
        for (j = 0; j < nc; ++j) {
            double s = yi[j];
            for (k = 0; k < i; ++k) s -= L[i * MAXD + k] * Y[k * nc + j];
            yi[j] = s * iL[i];
        }
    }
}

static void lower_solve_rows(const double *L, const double *iL, int dim, int nc, double *Y) {
    if (dim == 3) GF_SIZES(nc, lower_solve_rows_n(L, iL, 3, n_, Y));
    else GF_SIZES(nc, lower_solve_rows_n(L, iL, dim, n_, Y));
}

/* u[j] (+)= sum_c Y[c nc + j] rho[c] over rows c < rows (init: overwrite) */
GF_INLINE void ytv_n(const double *Y, int rows, const int nc, const double *rho, double *u) {
    int c, j;
    for (j = 0; j < nc; ++j) u[j] = 0.0;
    for (c = 0; c < rows; ++c) {
        const double *yr = Y + c * nc;
        double t = rho[c];
        for (j = 0; j < nc; ++j) u[j] += yr[j] * t;
    }
}

/* out[c] = rho[c] - sum_j Y[c nc + j] u[j] */
GF_INLINE void rmyu_n(const double *Y, int rows, const int nc, const double *rho,
                      const double *u, double *out) {
    int c, j;
    for (c = 0; c < rows; ++c) {
        const double *yr = Y + c * nc;
        double t = rho[c];
        for (j = 0; j < nc; ++j) t -= yr[j] * u[j];
        out[c] = t;
    }
}

/* u := (L D L')^-1 u, L unit lower (stride nc) */
GF_INLINE void ldl_solve_n(const double *S, const double *Sd, const int nc, double *u) {
    int j, a;
    for (j = 0; j < nc; ++j) {
        double t = u[j];
        for (a = 0; a < j; ++a) t -= S[j * nc + a] * u[a];
        u[j] = t;
    }
    for (j = 0; j < nc; ++j) u[j] /= Sd[j];
    for (j = nc - 1; j >= 0; --j) {
        double t = u[j];
        for (a = j + 1; a < nc; ++a) t -= S[a * nc + j] * u[a];
        u[j] = t;
    }
}

/* S (lower, stride nc) += Z'Z over the rows of Z (dim x nc, row stride nc) */
GF_INLINE void syrk_rows_n(const double *Z, int dim, const int nc, double *S) {
    int r, j, a;
    for (r = 0; r < dim; ++r) {
        const double *z = Z + r * nc;
        for (j = 0; j < nc; ++j) {
            double t = z[j];
            if (t == 0.0) continue;
            for (a = 0; a <= j; ++a) S[j * nc + a] += t * z[a];
        }
    }
}

/* block products: out[r] = sum_c a[r dim + c] x[c] (q x dim) and xo[c] += sum_r a[r dim + c] t[r] */
GF_INLINE void blk_mv_n(const double *a, const int q, const int dim, const double *x,
                        double *out) {
    int r, c;
    for (r = 0; r < q; ++r) {
        double t = 0.0;
        for (c = 0; c < dim; ++c) t += a[r * dim + c] * x[c];
        out[r] = t;
    }
}

GF_INLINE void blk_tmv_n(const double *a, const int q, const int dim, const double *t,
                         double *xo) {
    int r, c;
    for (r = 0; r < q; ++r) {
        double tr = t[r];
        for (c = 0; c < dim; ++c) xo[c] += a[r * dim + c] * tr;
    }
}

static void blk_mv(const double *a, int q, int dim, const double *x, double *out) {
    if (q == 3 && dim == 3) blk_mv_n(a, 3, 3, x, out);
    else if (q == 4 && dim == 4) blk_mv_n(a, 4, 4, x, out);
    else if (q == 2 && dim == 2) blk_mv_n(a, 2, 2, x, out);
    else blk_mv_n(a, q, dim, x, out);
}

static void blk_tmv(const double *a, int q, int dim, const double *t, double *xo) {
    if (q == 3 && dim == 3) blk_tmv_n(a, 3, 3, t, xo);
    else if (q == 4 && dim == 4) blk_tmv_n(a, 4, 4, t, xo);
    else if (q == 2 && dim == 2) blk_tmv_n(a, 2, 2, t, xo);
    else blk_tmv_n(a, q, dim, t, xo);
}

/* Householder QR of the m x dim rows R (stride MAXD), L = R' into B (lower, positive
 * diagonal, stride MAXD) and 1/L_ii into iL */
GF_INLINE void qr_factor_n(double *R, const int m, const int dim, double *B, double *iL) {
    int i, l, c;
    for (l = 0; l < dim; ++l) {
        /* Householder reflection zeroing column l below the diagonal */
        double nrm = 0.0, alpha, v0, beta;
        for (i = l; i < m; ++i) nrm += R[i * MAXD + l] * R[i * MAXD + l];
        nrm = sqrt(nrm);
        if (nrm == 0.0) continue;
        alpha = R[l * MAXD + l] > 0.0 ? -nrm : nrm;
        v0 = R[l * MAXD + l] - alpha;
        beta = -1.0 / (alpha * v0);        /* 2 / (v'v) with v = (v0, R[l+1:, l]) */
        R[l * MAXD + l] = v0;
        for (c = l + 1; c < dim; ++c) {
            double t = 0.0;
            for (i = l; i < m; ++i) t += R[i * MAXD + l] * R[i * MAXD + c];
            t *= beta;
            for (i = l; i < m; ++i) R[i * MAXD + c] -= t * R[i * MAXD + l];
        }
        R[l * MAXD + l] = alpha;
    }
    /* B holds L = R' (lower), diagonal made positive */
    for (i = 0; i < dim; ++i) {
        double sg = R[i * MAXD + i] < 0.0 ? -1.0 : 1.0;
        for (c = i; c < dim; ++c) B[c * MAXD + i] = sg * R[i * MAXD + c];
        if (!(B[i * MAXD + i] > 1e-150)) B[i * MAXD + i] = 1e-150;
        iL[i] = 1.0 / B[i * MAXD + i];
    }
}

/* LDL' of the lower triangle of S (stride nc) in place, no pivoting (quasi-definite
 * ordering: the last pivot negative when neg_last), pivots at least dreg in magnitude */
GF_INLINE void ldl_factor_n(double *S, double *Sd, const int nc, int neg_last, double dreg) {
    int j, a, r;
    for (j = 0; j < nc; ++j) {
        double dj = S[j * nc + j], sgn = (neg_last && j == nc - 1) ? -1.0 : 1.0;
        for (a = 0; a < j; ++a) dj -= S[j * nc + a] * S[j * nc + a] * Sd[a];
        if (!(dj * sgn > dreg)) dj = sgn * dreg;
        Sd[j] = dj;
        for (r = j + 1; r < nc; ++r) {
            double t = S[r * nc + j];
            for (a = 0; a < j; ++a) t -= S[r * nc + a] * S[j * nc + a] * Sd[a];
            S[r * nc + j] = t / dj;
        }
    }
}

/* ---- the constraint operator ------------------------------------------------------ */

/* the uniform structure's kernels (below, "the uniform structure") */
static void amul_u3(const gf_dims *D, const gf_data *X, const double *coef, const double *v,
                    double *out);
static void atmul_u3(const gf_dims *D, const gf_data *X, const double *coef, const double *z,
                     double *out);

/* out (p + mc) = [E v ; A_l v ; Ug x] with coefficients coef (cst or Ws) for local rows */
static void amul(const gf_dims *D, const gf_data *X, const double *coef, const double *v,
                 double *out) {
    int i, j, r, c;
    const int n = D->n;
    if (D->u3) {
        amul_u3(D, X, coef, v, out);
        return;
    }
    for (i = 0; i < D->p; ++i) out[i] = dot(X->E + i * n, v, n);
    out += D->p;
    for (j = 0; j < D->nb; ++j) {
        const int *b = D->blk + 6 * j;
        int q = b[1], ct = b[2], r0 = b[3], dim = ct >= 0 ? D->con[4 * ct + 1] : 0;
        const double *a = coef + b[4];
        const double *xv = ct >= 0 ? v + D->con[4 * ct] : v;
        double av = D->naux ? v[n] : 0.0;
        if (!D->naux) {
            blk_mv(a, q, dim, xv, out + r0);
            continue;
        }
        for (r = 0; r < q; ++r) {
            double t = a[q * dim + r] * av;
            for (c = 0; c < dim; ++c) t += a[r * dim + c] * xv[c];
            out[r0 + r] = t;
        }
    }
    out += D->ml;
    for (i = 0; i < D->ng; ++i) out[i] = dot(X->Ug + i * n, v, n);
}

/* out (nv) = A' z, z = (y (p), zl (ml), zg (ng)) */
static void atmul(const gf_dims *D, const gf_data *X, const double *coef, const double *z,
                  double *out) {
    int i, j, r, c;
    const int n = D->n;
    if (D->u3) {
        atmul_u3(D, X, coef, z, out);
        return;
    }
    for (c = 0; c < D->nv; ++c) out[c] = 0.0;
    for (i = 0; i < D->p; ++i) {
        const double *e = X->E + i * n;
        double t = z[i];
        if (t != 0.0) for (c = 0; c < n; ++c) out[c] += e[c] * t;
    }
    z += D->p;
    for (j = 0; j < D->nb; ++j) {
        const int *b = D->blk + 6 * j;
        int q = b[1], ct = b[2], r0 = b[3], dim = ct >= 0 ? D->con[4 * ct + 1] : 0;
        const double *a = coef + b[4];
        double *xo = ct >= 0 ? out + D->con[4 * ct] : out;
        if (!D->naux) {
            blk_tmv(a, q, dim, z + r0, xo);
            continue;
        }
        for (r = 0; r < q; ++r) {
            double t = z[r0 + r];
            for (c = 0; c < dim; ++c) xo[c] += a[r * dim + c] * t;
            if (D->naux) out[n] += a[q * dim + r] * t;
        }
    }
    z += D->ml;
    for (i = 0; i < D->ng; ++i) {
        const double *u = X->Ug + i * n;
        double t = z[i];
        if (t != 0.0) for (c = 0; c < n; ++c) out[c] += u[c] * t;
    }
}

/* ---- cones ------------------------------------------------------------------------ */
/* the cone rows (local blocks then global orthant rows) are indexed 0..mc-1 */

#define FOR_BLOCKS(D, j, kind, r0, q)                                                \
    for (j = 0; j < (D)->nb + (D)->ng; ++j)                                          \
        if ((j < (D)->nb ? (kind = (D)->blk[6 * j], q = (D)->blk[6 * j + 1],           \
                            r0 = (D)->blk[6 * j + 3])                                \
                         : (kind = 0, q = 1, r0 = (D)->ml + j - (D)->nb)),            \
            1)

/* y = W v (inv = 0) or W^-1 v (inv = 1) */
static void apply_w(const gf_dims *D, const gf_work *W, const double *v, double *y, int inv) {
    int j, i, kind, r0, q;
    if (D->u3) {
        for (j = 0; j < D->k; ++j)
            soc_apply_w(W->wv + 3 * j, W->eta[j], v + 3 * j, y + 3 * j, 3, inv);
        return;
    }
    FOR_BLOCKS(D, j, kind, r0, q) {
        const double *wb = W->wv + r0;
        if (kind == 0) {
            if (inv) for (i = 0; i < q; ++i) y[r0 + i] = v[r0 + i] / wb[i];
            else for (i = 0; i < q; ++i) y[r0 + i] = v[r0 + i] * wb[i];
        } else {
            GF_SIZES(q, soc_apply_w(wb, W->eta[j], v + r0, y + r0, n_, inv));
        }
    }
}

/* Nesterov-Todd scaling at interior (s, z); lam = W z.  0 if not interior. */
static int nt_scaling(const gf_dims *D, gf_work *W) {
    int j, i, kind, r0, q;
    const double *s = W->s, *z = W->z;
    if (D->u3) {
        for (j = 0; j < D->k; ++j)
            if (!soc_nt(s + 3 * j, z + 3 * j, 3, W->wv + 3 * j, W->eta + j, W->lam + 3 * j,
                        W->lamdet + j))
                return 0;
        return 1;
    }
    FOR_BLOCKS(D, j, kind, r0, q) {
        if (kind == 0) {
            for (i = 0; i < q; ++i) {
                if (!(s[r0 + i] > 0.0) || !(z[r0 + i] > 0.0)) return 0;
                W->wv[r0 + i] = sqrt(s[r0 + i] / z[r0 + i]);
                W->lam[r0 + i] = sqrt(s[r0 + i] * z[r0 + i]);
            }
        } else if (!soc_nt(s + r0, z + r0, q, W->wv + r0, W->eta + j, W->lam + r0,
                           W->lamdet + j)) {
            return 0;
        }
    }
    return 1;
}

/* u = lam \ v (Jordan division) */
static void jordan_div(const gf_dims *D, const gf_work *W, const double *v, double *u) {
    int j, i, kind, r0, q;
    const double *lam = W->lam;
    if (D->u3) {
        for (j = 0; j < D->k; ++j)
            soc_jordan_div(lam + 3 * j, W->lamdet[j], v + 3 * j, u + 3 * j, 3);
        return;
    }
    FOR_BLOCKS(D, j, kind, r0, q) {
        if (kind == 0) {
            for (i = 0; i < q; ++i) u[r0 + i] = v[r0 + i] / lam[r0 + i];
        } else {
            soc_jordan_div(lam + r0, W->lamdet[j], v + r0, u + r0, q);
        }
    }
}

static void jordan_prod(const gf_dims *D, const double *u, const double *v, double *out) {
    int j, i, kind, r0, q;
    if (D->u3) {
        for (j = 0; j < 3 * D->k; j += 3) {
            double d = u[j] * v[j] + u[j + 1] * v[j + 1] + u[j + 2] * v[j + 2];
            out[j + 1] = u[j] * v[j + 1] + v[j] * u[j + 1];
            out[j + 2] = u[j] * v[j + 2] + v[j] * u[j + 2];
            out[j] = d;
        }
        return;
    }
    FOR_BLOCKS(D, j, kind, r0, q) {
        if (kind == 0) {
            for (i = 0; i < q; ++i) out[r0 + i] = u[r0 + i] * v[r0 + i];
        } else {
            double d = dot(u + r0, v + r0, q);
            for (i = 1; i < q; ++i) out[r0 + i] = u[r0] * v[r0 + i] + v[r0] * u[r0 + i];
            out[r0] = d;
        }
    }
}

/* largest a in (0, amax] with u + a d in K (u interior) */
static double max_step(const gf_dims *D, const double *u, const double *d, double amax) {
    int j, i, kind, r0, q;
    double a = amax;
    if (D->u3) {
        for (j = 0; j < 3 * D->k; j += 3) {
            a = soc_max_step(u + j, d + j, a, 3);
            if (a < 0.0) return 0.0;
        }
        return a;
    }
    FOR_BLOCKS(D, j, kind, r0, q) {
        if (kind == 0) {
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

/* u += (1 + alpha) e if u is not interior (alpha: its distance outside) */
static void shift_into_cone(const gf_dims *D, double *u) {
    int j, i, kind, r0, q;
    double alpha = -1e300, sh;
    FOR_BLOCKS(D, j, kind, r0, q) {
        if (kind == 0) {
            for (i = 0; i < q; ++i)
                if (-u[r0 + i] > alpha) alpha = -u[r0 + i];
        } else {
            double t = sqrt(dot(u + r0 + 1, u + r0 + 1, q - 1)) - u[r0];
            if (t > alpha) alpha = t;
        }
    }
    if (alpha < -1e-8) return;
    sh = 1.0 + (alpha > 0.0 ? alpha : 0.0);
    FOR_BLOCKS(D, j, kind, r0, q) {
        if (kind == 0) for (i = 0; i < q; ++i) u[r0 + i] += sh;
        else u[r0] += sh;
    }
}


/* ---- the uniform structure -------------------------------------------------------- */

/* Every contact a point contact with friction (x_c in R^3 at 3c) whose only cone is its
 * friction cone (3 rows at 3c, coefficients A_c at 12c), no auxiliary variable and no
 * global rows: the structure of track and min_norm ticks without limits, the common
 * case.  The kernels are those of the general path with every size fixed (3, and the
 * Schur complement's p as a compile-time constant), one loop over the contacts each. */

static void amul_u3(const gf_dims *D, const gf_data *X, const double *coef, const double *v,
                    double *out) {
    const int n = D->n, p = D->p;
    int i, c;
    for (i = 0; i < p; ++i) out[i] = dot(X->E + i * n, v, n);
    out += p;
    for (c = 0; c < D->k; ++c) {
        const double *a = coef + 12 * c, *x = v + 3 * c;
        double *o = out + 3 * c;
        o[0] = a[0] * x[0] + a[1] * x[1] + a[2] * x[2];
        o[1] = a[3] * x[0] + a[4] * x[1] + a[5] * x[2];
        o[2] = a[6] * x[0] + a[7] * x[1] + a[8] * x[2];
    }
}

static void atmul_u3(const gf_dims *D, const gf_data *X, const double *coef, const double *z,
                     double *out) {
    const int n = D->n, p = D->p;
    int i, c;
    const double *zl = z + p;
    for (c = 0; c < D->k; ++c) {
        const double *a = coef + 12 * c, *t = zl + 3 * c;
        double *o = out + 3 * c;
        o[0] = a[0] * t[0] + a[3] * t[1] + a[6] * t[2];
        o[1] = a[1] * t[0] + a[4] * t[1] + a[7] * t[2];
        o[2] = a[2] * t[0] + a[5] * t[1] + a[8] * t[2];
    }
    for (i = 0; i < p; ++i) {
        const double *e = X->E + i * n;
        double t = z[i];
        if (t != 0.0) for (c = 0; c < n; ++c) out[c] += e[c] * t;
    }
}

/* factor (uniform structure; nc = p) */
GF_INLINE void factor_u3_n(const gf_dims *D, const gf_data *X, gf_work *W, const double *cst,
                           int ident, double preg, double dreg, const int nc) {
    const int n = D->n, rmax = D->rmax;
    int c, r, j;
    double *S = W->S;
    for (r = 0; r < nc * nc; ++r) S[r] = 0.0;
    for (c = 0; c < D->k; ++c) {
        const double *a = cst + 12 * c;
        double *o = W->Ws + 12 * c, *R = W->Rb + c * rmax * MAXD;
        double *B = W->Bl + c * MAXD * MAXD, *iL = W->iL + c * MAXD, *Yc = W->Y + 3 * c * nc;
        if (ident) {
            for (r = 0; r < 9; ++r) o[r] = a[r];
        } else {
            /* Ws_c = W_c^-1 A_c, column by column */
            const double *wb = W->wv + 3 * c;
            double al = wb[0], ie = 1.0 / W->eta[c], ia = 1.0 / (1.0 + al);
            for (j = 0; j < 3; ++j) {
                double v0 = a[j], qv = wb[1] * a[3 + j] + wb[2] * a[6 + j], cc;
                o[j] = (al * v0 - qv) * ie;
                cc = -v0 + qv * ia;
                o[3 + j] = (a[3 + j] + cc * wb[1]) * ie;
                o[6 + j] = (a[6 + j] + cc * wb[2]) * ie;
            }
        }
        /* B_c = R'R from the QR of [sqrt(P_c + preg); Ws_c] */
        for (r = 0; r < 3; ++r) {
            R[r * MAXD] = R[r * MAXD + 1] = R[r * MAXD + 2] = 0.0;
            R[r * MAXD + r] = sqrt(X->Pd[3 * c + r] + preg);
            R[(3 + r) * MAXD] = o[3 * r];
            R[(3 + r) * MAXD + 1] = o[3 * r + 1];
            R[(3 + r) * MAXD + 2] = o[3 * r + 2];
        }
        qr_factor_n(R, 6, 3, B, iL);
        /* Z_c = L_c^-1 E_c' (3 x nc, in Y) and S += Z_c'Z_c */
        for (r = 0; r < 3; ++r)
            for (j = 0; j < nc; ++j) Yc[r * nc + j] = X->E[j * n + 3 * c + r];
        lower_solve_rows_n(B, iL, 3, nc, Yc);
        syrk_rows_n(Yc, 3, nc, S);
    }
    for (j = 0; j < nc; ++j) S[j * nc + j] += dreg;
    ldl_factor_n(S, W->Sd, nc, 0, dreg);
}

static void factor_u3(const gf_dims *D, const gf_data *X, gf_work *W, const double *cst,
                      int ident, double preg, double dreg) {
    GF_SIZES(D->p, factor_u3_n(D, X, W, cst, ident, preg, dreg, n_));
}

/* reduced_solve (uniform structure; nc = p) */
GF_INLINE void reduced_solve_u3_n(const gf_dims *D, gf_work *W, const double *rx,
                                  const double *rzt, double *dx, double *dzt, const int nc) {
    const int n = D->n;
    int c, j;
    double *rho = W->q1, *u = W->u;
    const double *tz = rzt + nc;
    for (c = 0; c < D->k; ++c) {
        const double *o = W->Ws + 12 * c, *t = tz + 3 * c, *x = rx + 3 * c;
        double *rr = rho + 3 * c;
        rr[0] = x[0] + o[0] * t[0] + o[3] * t[1] + o[6] * t[2];
        rr[1] = x[1] + o[1] * t[0] + o[4] * t[1] + o[7] * t[2];
        rr[2] = x[2] + o[2] * t[0] + o[5] * t[1] + o[8] * t[2];
        lower_solve_n(W->Bl + c * MAXD * MAXD, W->iL + c * MAXD, 3, rr);
    }
    ytv_n(W->Y, n, nc, rho, u);
    for (j = 0; j < nc; ++j) u[j] -= rzt[j];
    ldl_solve_n(W->S, W->Sd, nc, u);
    for (c = 0; c < D->k; ++c) {
        const double *o = W->Ws + 12 * c, *t = tz + 3 * c;
        double *xc = dx + 3 * c, *dz = dzt + nc + 3 * c;
        rmyu_n(W->Y + 3 * c * nc, 3, nc, rho + 3 * c, u, xc);
        upper_solve_n(W->Bl + c * MAXD * MAXD, W->iL + c * MAXD, 3, xc);
        dz[0] = o[0] * xc[0] + o[1] * xc[1] + o[2] * xc[2] - t[0];
        dz[1] = o[3] * xc[0] + o[4] * xc[1] + o[5] * xc[2] - t[1];
        dz[2] = o[6] * xc[0] + o[7] * xc[1] + o[8] * xc[2] - t[2];
    }
    for (j = 0; j < nc; ++j) dzt[j] = u[j];
}

static void reduced_solve_u3(const gf_dims *D, gf_work *W, const double *rx, const double *rzt,
                             double *dx, double *dzt) {
    GF_SIZES(D->p, reduced_solve_u3_n(D, W, rx, rzt, dx, dzt, n_));
}

/* ---- factorisation ---------------------------------------------------------------- */

/* the scaled local coefficients Ws = W^-1 A_j (ident: Ws = A_j) */
static void scale_blocks(const gf_dims *D, gf_work *W, const double *cst, int ident) {
    int j, i, c;
    for (j = 0; j < D->nb; ++j) {
        const int *b = D->blk + 6 * j;
        int kind = b[0], q = b[1], ct = b[2], r0 = b[3], dim = ct >= 0 ? D->con[4 * ct + 1] : 0;
        int cols = dim + 1;      /* the x columns, then the aux column (stored column-last) */
        const double *a = cst + b[4];
        double *o = W->Ws + b[4];
        /* coefficients: rows r, x columns a[r*dim + c], aux a[q*dim + r] */
        if (ident) {
            memcpy(o, a, sizeof(double) * q * cols);
            continue;
        }
        if (kind == 0) {
            for (i = 0; i < q; ++i) {
                double sc = 1.0 / W->wv[r0 + i];
                for (c = 0; c < dim; ++c) o[i * dim + c] = a[i * dim + c] * sc;
                o[q * dim + i] = a[q * dim + i] * sc;
            }
        } else {
            const double *wb = W->wv + r0;
            double al = wb[0], ie = 1.0 / W->eta[j], ia = 1.0 / (1.0 + al);
            for (c = 0; c <= dim; ++c) {
                /* column c of the block: entries col(r) */
#define COL(r) (c < dim ? a[(r) * dim + c] : a[q * dim + (r)])
#define OUT(r) (*(c < dim ? &o[(r) * dim + c] : &o[q * dim + (r)]))
                double qv = 0.0, v0 = COL(0), cc;
                for (i = 1; i < q; ++i) qv += wb[i] * COL(i);
                OUT(0) = (al * v0 - qv) * ie;
                cc = -v0 + qv * ia;
                for (i = 1; i < q; ++i) OUT(i) = (COL(i) + cc * wb[i]) * ie;
#undef COL
#undef OUT
            }
        }
    }
}

/* column jj of M for contact ct: rows off..off+dim-1 */
static void m_column(const gf_dims *D, const gf_data *X, const gf_work *W, int ct, int jj,
                     double *col) {
    int off = D->con[4 * ct], dim = D->con[4 * ct + 1], r;
    const int n = D->n;
    if (jj < D->ng) {
        for (r = 0; r < dim; ++r) col[r] = X->Ug[jj * n + off + r];
    } else if (jj < D->ng + D->p) {
        int i = jj - D->ng;
        for (r = 0; r < dim; ++r) col[r] = X->E[i * n + off + r];
    } else {
        for (r = 0; r < dim; ++r) col[r] = W->Fa[off + r];
    }
}

/* factor the reduced system at the current scaling (ident: W = I) */
static void factor(const gf_dims *D, const gf_data *X, gf_work *W, const double *cst,
                   int ident, double preg, double dreg) {
    int ct, j, r, c, a;
    const int nc = D->nc;
    double *S = W->S;
    if (D->u3) {
        factor_u3(D, X, W, cst, ident, preg, dreg);
        return;
    }
    scale_blocks(D, W, cst, ident);
    /* contact blocks B_c = R_c'R_c by a Householder QR of the stacked rows
     * [sqrt(P_c + preg); W_j^-1 A_j (every local block j of c)] -- never the squared
     * matrix, whose smallest eigenvalues rounding would lose -- and the aux coupling
     * F = sum_j Ws_j' wa_j, h_aa */
    {
        const int rmax = D->rmax;
        double *cnt = W->cnt;
        for (ct = 0; ct < D->k; ++ct) {
            int dim = D->con[4 * ct + 1], off = D->con[4 * ct];
            double *R = W->Rb + ct * rmax * MAXD;
            for (r = 0; r < dim; ++r) {
                for (c = 0; c < dim; ++c) R[r * MAXD + c] = 0.0;
                R[r * MAXD + r] = sqrt(X->Pd[off + r] + preg);
            }
            cnt[ct] = dim;
        }
        for (c = 0; c < D->n; ++c) W->Fa[c] = 0.0;
        W->haa = D->naux ? X->Pd[D->n] + preg : 0.0;
        for (j = 0; j < D->nb; ++j) {
            const int *b = D->blk + 6 * j;
            int q = b[1], ctt = b[2], dim = ctt >= 0 ? D->con[4 * ctt + 1] : 0;
            const double *o = W->Ws + b[4], *oa = o + q * dim;
            if (D->naux) W->haa += dot(oa, oa, q);
            if (ctt < 0) continue;
            {
                double *R = W->Rb + ctt * rmax * MAXD, *F = W->Fa + D->con[4 * ctt];
                int m0 = (int)cnt[ctt];
                for (r = 0; r < q; ++r) {
                    const double *row = o + r * dim;
                    for (a = 0; a < dim; ++a) {
                        R[(m0 + r) * MAXD + a] = row[a];
                        if (D->naux) F[a] += row[a] * oa[r];
                    }
                }
                cnt[ctt] = m0 + q;
            }
        }
        for (ct = 0; ct < D->k; ++ct) {
            int dim = D->con[4 * ct + 1], m = (int)cnt[ct];
            double *R = W->Rb + ct * rmax * MAXD, *B = W->Bl + ct * MAXD * MAXD;
            if (m == 2 * dim) GF_SIZES(dim, qr_factor_n(R, 2 * n_, n_, B, W->iL + ct * MAXD));
            else GF_SIZES(dim, qr_factor_n(R, m, n_, B, W->iL + ct * MAXD));
        }
    }
    /* Schur complement: S = M' B^-1 M + diag = Z'Z + diag, Z = L^-1 M (kept in Y) */
    for (r = 0; r < nc * nc; ++r) S[r] = 0.0;
    for (ct = 0; ct < D->k; ++ct) {
        int dim = D->con[4 * ct + 1], off = D->con[4 * ct];
        const double *B = W->Bl + ct * MAXD * MAXD, *iL = W->iL + ct * MAXD;
        double *Yc = W->Y + off * nc;  /* Y row-major n x nc: Y[(off + r) * nc + j] */
        for (j = 0; j < nc; ++j) {
            double colbuf[MAXD];
            m_column(D, X, W, ct, j, colbuf);
            for (r = 0; r < dim; ++r) Yc[r * nc + j] = colbuf[r];
        }
        lower_solve_rows(B, iL, dim, nc, Yc);
        GF_SIZES(nc, syrk_rows_n(Yc, dim, n_, S));
    }
    for (j = 0; j < D->ng; ++j) {
        int r0 = D->ml + j;
        S[j * nc + j] += ident ? 1.0 : W->wv[r0] * W->wv[r0];    /* D^-1 = W^2 */
    }
    for (j = D->ng; j < D->ng + D->p; ++j) S[j * nc + j] += dreg;
    if (D->naux) S[(nc - 1) * nc + nc - 1] -= W->haa;
    /* LDL' in place (lower), no pivoting: quasi-definite ordering */
    GF_SIZES(nc, ldl_factor_n(S, W->Sd, n_, D->naux, dreg));
}

/* The dense path (objectives without curvature in x: max_margin, min_max_normal).  Their
 * contacts' blocks B_c have eigenvalues of the order of the barrier parameter, which make
 * the Schur complement too ill-conditioned for 1e-9 accuracy; instead the whole scaled
 * system (unknowns dx, dy, dzt)
 *   [P + preg, E',     Ws' ] [dx ]   [rx ]
 *   [E,        -delta, 0   ] [dy ] = [ry ]
 *   [Ws,       0,      -I  ] [dzt]   [rzt]
 * is factored by Gaussian elimination with partial pivoting (nk = nv + p + mc square). */
static void factor_dense(const gf_dims *D, const gf_data *X, gf_work *W, const double *cst,
                         int ident, double preg, double dreg) {
    const int nk = D->nk, nv = D->nv, p = D->p, n = D->n, ml = D->ml;
    int i, j, r, c, l;
    double *K = W->Kd;
    scale_blocks(D, W, cst, ident);
    for (i = 0; i < nk * nk; ++i) K[i] = 0.0;
    for (c = 0; c < nv; ++c) K[c * nk + c] = X->Pd[c] + preg;
    for (i = 0; i < p; ++i) {
        int row = nv + i;
        for (c = 0; c < n; ++c) {
            K[row * nk + c] = X->E[i * n + c];
            K[c * nk + row] = X->E[i * n + c];
        }
        K[row * nk + row] = -dreg;
    }
    for (j = 0; j < D->nb; ++j) {
        const int *b = D->blk + 6 * j;
        int q = b[1], ct = b[2], r0 = b[3], dim = ct >= 0 ? D->con[4 * ct + 1] : 0;
        int off = ct >= 0 ? D->con[4 * ct] : 0;
        const double *o = W->Ws + b[4];
        for (r = 0; r < q; ++r) {
            int row = nv + p + r0 + r;
            for (c = 0; c < dim; ++c) {
                K[row * nk + off + c] = o[r * dim + c];
                K[(off + c) * nk + row] = o[r * dim + c];
            }
            if (D->naux) {
                K[row * nk + n] = o[q * dim + r];
                K[n * nk + row] = o[q * dim + r];
            }
            K[row * nk + row] = -1.0;
        }
    }
    for (j = 0; j < D->ng; ++j) {
        int row = nv + p + ml + j;
        double sc = ident ? 1.0 : 1.0 / W->wv[ml + j];
        for (c = 0; c < n; ++c) {
            K[row * nk + c] = X->Ug[j * n + c] * sc;
            K[c * nk + row] = X->Ug[j * n + c] * sc;
        }
        K[row * nk + row] = -1.0;
    }
    for (l = 0; l < nk; ++l) {
        int pr = l;
        double big = fabs(K[l * nk + l]), pv;
        for (r = l + 1; r < nk; ++r)
            if (fabs(K[r * nk + l]) > big) {
                big = fabs(K[r * nk + l]);
                pr = r;
            }
        W->piv[l] = pr;
        if (pr != l)
            for (c = 0; c < nk; ++c) {
                double t = K[l * nk + c];
                K[l * nk + c] = K[pr * nk + c];
                K[pr * nk + c] = t;
            }
        pv = K[l * nk + l];
        if (fabs(pv) < 1e-300) pv = K[l * nk + l] = 1e-300;
        for (r = l + 1; r < nk; ++r) {
            double f = K[r * nk + l] / pv;
            if (f == 0.0) continue;
            K[r * nk + l] = f;
            for (c = l + 1; c < nk; ++c) K[r * nk + c] -= f * K[l * nk + c];
        }
    }
}

static void dense_solve(const gf_dims *D, gf_work *W, const double *rx, const double *rzt,
                        double *dx, double *dzt) {
    const int nk = D->nk, nv = D->nv, mz = D->p + D->mc;
    int i, l;
    double *u = W->q1;
    const double *K = W->Kd;
    memcpy(u, rx, sizeof(double) * nv);
    memcpy(u + nv, rzt, sizeof(double) * mz);
    for (l = 0; l < nk; ++l) {       /* the row interchanges first (LAPACK order) */
        int pr = (int)W->piv[l];
        if (pr != l) {
            double t = u[l];
            u[l] = u[pr];
            u[pr] = t;
        }
    }
    for (l = 0; l < nk; ++l)
        for (i = l + 1; i < nk; ++i) u[i] -= K[i * nk + l] * u[l];
    for (l = nk - 1; l >= 0; --l) {
        double t = u[l];
        for (i = l + 1; i < nk; ++i) t -= K[l * nk + i] * u[i];
        u[l] = t / K[l * nk + l];
    }
    memcpy(dx, u, sizeof(double) * nv);
    memcpy(dzt, u + nv, sizeof(double) * mz);
}

/* Solve the regularised reduced system in scaled form: rows of the cones in the
 * variables dzt = W dz with right-hand side rzt = W^-1 rz (equality rows unscaled):
 *   P dx + E'dy + Ws'dzt = rx,   E dx - delta dy = ry,   Ws dx - dzt = rzt. */
static void reduced_solve(const gf_dims *D, gf_work *W, int ident,
                          const double *rx, const double *rzt, double *dx, double *dzt) {
    const int n = D->n, nc = D->nc, p = D->p, ml = D->ml;
    int j, r, c, ct;
    double *rho = W->q1, *u = W->u;
    const double *tz = rzt + p;
    if (D->u3) {
        reduced_solve_u3(D, W, rx, rzt, dx, dzt);
        return;
    }
    /* rho = rx + sum_j Ws_j' tz_j  (local rows only) */
    for (c = 0; c < D->nv; ++c) rho[c] = rx[c];
    for (j = 0; j < D->nb; ++j) {
        const int *b = D->blk + 6 * j;
        int q = b[1], ctt = b[2], r0 = b[3], dim = ctt >= 0 ? D->con[4 * ctt + 1] : 0;
        const double *o = W->Ws + b[4];
        double *xo = ctt >= 0 ? rho + D->con[4 * ctt] : rho;
        if (!D->naux) {
            blk_tmv(o, q, dim, tz + r0, xo);
            continue;
        }
        for (r = 0; r < q; ++r) {
            double t = tz[r0 + r];
            for (c = 0; c < dim; ++c) xo[c] += o[r * dim + c] * t;
            if (D->naux) rho[n] += o[q * dim + r] * t;
        }
    }
    /* rho_c := L_c^-1 rho_c; rhs_u = Z' rho_x - (rho_g, rho_y, rho_a), rho_g = W_g rzt_g */
    for (ct = 0; ct < D->k; ++ct) {
        int dim = D->con[4 * ct + 1], off = D->con[4 * ct];
        lower_solve(W->Bl + ct * MAXD * MAXD, W->iL + ct * MAXD, dim, rho + off);
    }
    GF_SIZES(nc, ytv_n(W->Y, n, n_, rho, u));
    for (j = 0; j < D->ng; ++j) u[j] -= ident ? tz[ml + j] : W->wv[ml + j] * tz[ml + j];
    for (j = 0; j < p; ++j) u[D->ng + j] -= rzt[j];
    if (D->naux) u[nc - 1] -= rho[n];
    /* LDL' solve */
    GF_SIZES(nc, ldl_solve_n(W->S, W->Sd, n_, u));
    /* dx = L^-T (L^-1 rho - Z u) */
    for (ct = 0; ct < D->k; ++ct) {
        int dim = D->con[4 * ct + 1], off = D->con[4 * ct];
        GF_SIZES(nc, rmyu_n(W->Y + off * nc, dim, n_, rho + off, u, dx + off));
        upper_solve(W->Bl + ct * MAXD * MAXD, W->iL + ct * MAXD, dim, dx + off);
    }
    if (D->naux) dx[n] = u[nc - 1];
    /* dzt: equality rows u_y, global rows W_g u_g, local rows Ws dx - rzt */
    for (j = 0; j < p; ++j) dzt[j] = u[D->ng + j];
    for (j = 0; j < D->ng; ++j) dzt[p + ml + j] = ident ? u[j] : W->wv[ml + j] * u[j];
    for (j = 0; j < D->nb; ++j) {
        const int *b = D->blk + 6 * j;
        int q = b[1], ctt = b[2], r0 = b[3], dim = ctt >= 0 ? D->con[4 * ctt + 1] : 0;
        const double *o = W->Ws + b[4];
        const double *xv = ctt >= 0 ? dx + D->con[4 * ctt] : dx;
        if (!D->naux) {
            double *dz = dzt + p + r0;
            blk_mv(o, q, dim, xv, dz);
            for (r = 0; r < q; ++r) dz[r] -= tz[r0 + r];
            continue;
        }
        for (r = 0; r < q; ++r) {
            double t = D->naux ? o[q * dim + r] * dx[n] : 0.0;
            for (c = 0; c < dim; ++c) t += o[r * dim + c] * xv[c];
            dzt[p + r0 + r] = t - tz[r0 + r];
        }
    }
}

/* the scaled, unregularised system applied to (dx, dzt) */
static void kkt_mul(const gf_dims *D, const gf_data *X, gf_work *W, int ident,
                    const double *dx, const double *dzt, double *ox, double *ozt) {
    int c, r;
    const int p = D->p, ml = D->ml;
    double *tmp = W->q2;
    memcpy(tmp, dzt, sizeof(double) * (p + D->mc));
    if (!ident) for (r = 0; r < D->ng; ++r) tmp[p + ml + r] /= W->wv[ml + r];
    atmul(D, X, W->Ws, tmp, ox);
    for (c = 0; c < D->nv; ++c) ox[c] += X->Pd[c] * dx[c];
    amul(D, X, W->Ws, dx, ozt);
    if (!ident) for (r = 0; r < D->ng; ++r) ozt[p + ml + r] /= W->wv[ml + r];
    for (r = 0; r < D->mc; ++r) ozt[p + r] -= dzt[p + r];
}

/* K [dx; dz] = [rx; rz] (unscaled right-hand side), solved in scaled form with refinement;
 * returns dx, dz and dzt = W dz (cone rows; equality rows equal dz) */
static void kkt_solve(const gf_dims *D, const gf_data *X, gf_work *W, int ident,
                      const double *rx, const double *rz, double *dx, double *dz, double *dzt,
                      int refine) {
    int it, c;
    const int nv = D->nv, p = D->p, mz = D->p + D->mc;
    double prev = HUGE_VAL, bn, t, *rzt = W->q3;
    memcpy(rzt, rz, sizeof(double) * p);
    if (ident) memcpy(rzt + p, rz + p, sizeof(double) * D->mc);
    else apply_w(D, W, rz + p, rzt + p, 1);
    bn = nrminf(rx, nv);
    t = nrminf(rzt, mz);
    if (t > bn) bn = t;
    if (D->dense) dense_solve(D, W, rx, rzt, dx, dzt);
    else reduced_solve(D, W, ident, rx, rzt, dx, dzt);
    for (it = 0; it < refine; ++it) {
        double en;
        kkt_mul(D, X, W, ident, dx, dzt, W->ex, W->ez);
        for (c = 0; c < nv; ++c) W->ex[c] = rx[c] - W->ex[c];
        for (c = 0; c < mz; ++c) W->ez[c] = rzt[c] - W->ez[c];
        en = nrminf(W->ex, nv);
        t = nrminf(W->ez, mz);
        if (t > en) en = t;
#ifdef GF_DEBUG
        fprintf(stderr, "      refine %d: residual %.2e (rhs %.2e)\n", it, en, bn);
#endif
        if (en <= GF_REFINE_EPS * (1.0 + bn) || !(en < prev)) break;
        prev = en;
        if (D->dense) dense_solve(D, W, W->ex, W->ez, W->cx, W->cz);
        else reduced_solve(D, W, ident, W->ex, W->ez, W->cx, W->cz);
        for (c = 0; c < nv; ++c) dx[c] += W->cx[c];
        for (c = 0; c < mz; ++c) dzt[c] += W->cz[c];
    }
    memcpy(dz, dzt, sizeof(double) * p);
    if (ident) memcpy(dz + p, dzt + p, sizeof(double) * D->mc);
    else apply_w(D, W, dzt + p, dz + p, 1);
}


/* ---- small Cholesky factorisations (stage 0, stage 1, track's reference) ---------- */

/* M (p x p, lower triangle read) := its Cholesky factor L in place; 0 unless every pivot
 * exceeds rel (1 + |M_ii|) (numerically positive definite) */
GF_INLINE int chol_factor(double *M, int p, double rel) {
    int i, j, l;
    for (i = 0; i < p; ++i)
        for (j = 0; j <= i; ++j) {
            double t = M[i * p + j];
            for (l = 0; l < j; ++l) t -= M[i * p + l] * M[j * p + l];
            if (i == j) {
                if (!(t > rel * (1.0 + fabs(M[i * p + i])))) return 0;
                M[i * p + i] = sqrt(t);
            } else {
                M[i * p + j] = t / M[j * p + j];
            }
        }
    return 1;
}

/* y := (L L')^-1 y */
GF_INLINE void chol_solve(const double *L, int p, double *y) {
    int i, l;
    for (i = 0; i < p; ++i) {
        double t = y[i];
        for (l = 0; l < i; ++l) t -= L[i * p + l] * y[l];
        y[i] = t / L[i * p + i];
    }
    for (i = p - 1; i >= 0; --i) {
        double t = y[i];
        for (l = i + 1; l < p; ++l) t -= L[l * p + i] * y[l];
        y[i] = t / L[i * p + i];
    }
}

/* ---- stage 0: the equality-constrained optimum ------------------------------------ */

/* With P positive definite (no auxiliary variable), the minimiser of 1/2 x'Px + q'x
 * subject to E x = bE alone,
 *   x = -P^-1 (q + E'y),   (E P^-1 E') y = -(bE + E P^-1 q),
 * is the problem's optimum whenever every cone row and global row holds it strictly
 * inside its cone: the KKT conditions then hold with every cone multiplier z = 0 (the
 * multipliers y of the equalities, the slacks s = h - A x interior).  A tick whose
 * reference force is well inside the friction cones -- track's usual case -- is answered
 * so, exactly, by one p x p Cholesky factorisation and one refinement step.  Returns 1
 * (out written as by a solve: x, y, z = 0, s, info) if the optimum is interior, else 0
 * (nothing written but scratch). */
static int interior_optimum(const gf_dims *D, const gf_data *X, gf_work *W, const double *cst,
                            const double *b, double *out) {
    const int n = D->n, p = D->p, nv = D->nv, mc = D->mc;
    double *M = W->S, *y = W->u, *x = W->rt1, *ax = W->t1, *sl = W->t2, *iP = W->t3;
    double xn, sn, margin, vpv = 0.0, qv = 0.0, by = 0.0, pres = 0.0, dres = 0.0;
    int i, j, c, pass;
    if (D->naux || D->dense || p < 1 || p > D->nc) return 0;
    for (c = 0; c < n; ++c) {
        if (!(X->Pd[c] > 0.0)) return 0;
        iP[c] = 1.0 / X->Pd[c];
    }
    /* M = E P^-1 E' and its Cholesky factor (lower, in place) */
    for (i = 0; i < p; ++i) {
        const double *ei = X->E + i * n;
        for (j = 0; j <= i; ++j) {
            const double *ej = X->E + j * n;
            double t = 0.0;
            for (c = 0; c < n; ++c) t += ei[c] * iP[c] * ej[c];
            M[i * p + j] = t;
        }
    }
    if (!chol_factor(M, p, 1e-13)) return 0;        /* E rank-deficient */
    /* y from M y = -(bE + E P^-1 q), then x; one refinement step on E x = bE */
    for (i = 0; i < p; ++i) {
        const double *ei = X->E + i * n;
        double t = b[i];
        for (c = 0; c < n; ++c) t += ei[c] * iP[c] * X->q[c];
        y[i] = -t;
    }
    for (c = 0; c < nv; ++c) x[c] = 0.0;
    for (pass = 0; pass < 2; ++pass) {
        chol_solve(M, p, y);
        if (pass == 0) {
            for (c = 0; c < n; ++c) x[c] = X->q[c];
            for (i = 0; i < p; ++i) {
                const double *ei = X->E + i * n;
                for (c = 0; c < n; ++c) x[c] += ei[c] * y[i];
            }
            for (c = 0; c < n; ++c) x[c] = -x[c] * iP[c];
            /* the equality residual E x - bE, for the correction dy = M^-1 (E x - bE) */
            for (i = 0; i < p; ++i) out[nv + i] = y[i];
            for (i = 0; i < p; ++i) y[i] = dot(X->E + i * n, x, n) - b[i];
        } else {
            for (i = 0; i < p; ++i) {
                const double *ei = X->E + i * n;
                for (c = 0; c < n; ++c) x[c] -= ei[c] * y[i] * iP[c];
                out[nv + i] += y[i];
            }
        }
    }
    /* strictly inside every cone and global row (a margin far above rounding) */
    amul(D, X, cst, x, ax);
    for (i = 0; i < mc; ++i) sl[i] = b[p + i] - ax[p + i];
    xn = nrminf(x, n);
    sn = nrminf(sl, mc);
    margin = 1e-9 * (1.0 + xn + sn);
    {
        int kind, r0, q;
        FOR_BLOCKS(D, j, kind, r0, q) {
            if (kind == 0) {
                for (i = 0; i < q; ++i)
                    if (!(sl[r0 + i] > margin)) return 0;
            } else {
                double t = sqrt(dot(sl + r0 + 1, sl + r0 + 1, q - 1));
                if (!(sl[r0] - t > margin)) return 0;
            }
        }
    }
    /* the solution, as a solve reports it */
    for (c = 0; c < nv; ++c) out[c] = x[c];
    for (i = 0; i < mc; ++i) {
        out[nv + p + i] = 0.0;
        out[nv + p + mc + i] = sl[i];
    }
    for (c = 0; c < n; ++c) {
        double t = X->Pd[c] * x[c] + X->q[c];
        vpv += x[c] * X->Pd[c] * x[c];
        qv += X->q[c] * x[c];
        W->rx[c] = t;
    }
    for (i = 0; i < p; ++i) {
        const double *ei = X->E + i * n;
        double yi = out[nv + i], t = fabs(ax[i] - b[i]);
        by += b[i] * yi;
        if (t > pres) pres = t;
        for (c = 0; c < n; ++c) W->rx[c] += ei[c] * yi;
    }
    dres = nrminf(W->rx, n);
    {
        double *info = out + nv + p + 2 * mc;
        info[0] = 1;
        info[1] = 1;        /* one Newton step: the equality-constrained minimiser */
        info[2] = 0.5 * vpv + qv;
        info[3] = -0.5 * vpv - by;
        info[4] = pres;
        info[5] = dres;
        info[6] = fabs(info[2] - info[3]);
        info[7] = HUGE_VAL;
    }
    /* remember for a warm start (z = 0 is pushed into the interior there) */
    memcpy(W->prev, out, sizeof(double) * (nv + p + 2 * mc));
    W->prev[nv + p + 2 * mc] = 1.0;
    return 1;
}

/* ---- stage 1: Newton on the last tick's active set (uniform structure) ------------- */

/* A tick close to the last solved one usually has the same active set: the contacts
 * whose friction cone held the last optimum on its boundary (multiplier z_c != 0) and
 * those it held strictly inside (z_c = 0).  With that set fixed, an active cone's
 * conditions are phi_c(s_c) = 1/2 (|s_c1|^2 - s_c0^2) = 0 and z_c = g_c J s_c
 * (J = diag(1, -1, -1), g_c >= 0: z_c on the opposite ray of the cone's boundary), and
 * the KKT conditions
 *   P x + q + E'y + sum_c g_c A_c' J s_c = 0,   E x = bE,   phi_c = 0 (c active)
 * are a smooth square system in (x, y, g), solved by Newton's method from the last
 * tick's solution -- or, when the last tick kept its active set throughout, from the linear
 * extrapolation of the last two solutions (a smooth path: one step closer; if Newton does
 * not converge from there it starts again from the last solution).  A contact the last optimum left at its cone's apex (no force,
 * s_c = 0, z_c inside the cone) keeps x_c = A_c^-1 h_c, its z_c following from the
 * stationarity rows (accepted if in the cone).  Each contact's (dx_c, dg_c) block is eliminated (through its 4 x 4
 * inverse by cofactors, or a diagonal), leaving a p x p system in dy.  The answer is accepted only if it
 * is an optimum: the residuals within the solver's tolerance, every active cone's g_c > 0
 * and s_c0 > 0, every inactive cone holding s_c strictly inside -- the KKT conditions of
 * the problem (z in K*, s in K, s'z = 0).  Otherwise the interior point runs.  Returns 1
 * and writes out (as a solve) if accepted. */

/* Ki := K^-1 for a 4 x 4 matrix K (row-major) by its cofactors (2 x 2 minors of the
 * first two and the last two rows); 0 if K is singular or the inverse not finite */
static int inverse4(const double *k, double *Ki) {
    double s0 = k[0] * k[5] - k[4] * k[1], s1 = k[0] * k[6] - k[4] * k[2];
    double s2 = k[0] * k[7] - k[4] * k[3], s3 = k[1] * k[6] - k[5] * k[2];
    double s4 = k[1] * k[7] - k[5] * k[3], s5 = k[2] * k[7] - k[6] * k[3];
    double c5 = k[10] * k[15] - k[14] * k[11], c4 = k[9] * k[15] - k[13] * k[11];
    double c3 = k[9] * k[14] - k[13] * k[10], c2 = k[8] * k[15] - k[12] * k[11];
    double c1 = k[8] * k[14] - k[12] * k[10], c0 = k[8] * k[13] - k[12] * k[9];
    double det = s0 * c5 - s1 * c4 + s2 * c3 + s3 * c2 - s4 * c1 + s5 * c0, id, chk = 0.0;
    int r;
    if (!(fabs(det) > 1e-300)) return 0;
    id = 1.0 / det;
    Ki[0] = (k[5] * c5 - k[6] * c4 + k[7] * c3) * id;
    Ki[1] = (-k[1] * c5 + k[2] * c4 - k[3] * c3) * id;
    Ki[2] = (k[13] * s5 - k[14] * s4 + k[15] * s3) * id;
    Ki[3] = (-k[9] * s5 + k[10] * s4 - k[11] * s3) * id;
    Ki[4] = (-k[4] * c5 + k[6] * c2 - k[7] * c1) * id;
    Ki[5] = (k[0] * c5 - k[2] * c2 + k[3] * c1) * id;
    Ki[6] = (-k[12] * s5 + k[14] * s2 - k[15] * s1) * id;
    Ki[7] = (k[8] * s5 - k[10] * s2 + k[11] * s1) * id;
    Ki[8] = (k[4] * c4 - k[5] * c2 + k[7] * c0) * id;
    Ki[9] = (-k[0] * c4 + k[1] * c2 - k[3] * c0) * id;
    Ki[10] = (k[12] * s4 - k[13] * s2 + k[15] * s0) * id;
    Ki[11] = (-k[8] * s4 + k[9] * s2 - k[11] * s0) * id;
    Ki[12] = (-k[4] * c3 + k[5] * c1 - k[6] * c0) * id;
    Ki[13] = (k[0] * c3 - k[1] * c1 + k[2] * c0) * id;
    Ki[14] = (-k[12] * s3 + k[13] * s1 - k[14] * s0) * id;
    Ki[15] = (k[8] * s3 - k[9] * s1 + k[10] * s0) * id;
    for (r = 0; r < 16; ++r) chk += Ki[r] * 0.0;
    return chk == 0.0;
}

/* max(a, b) of numbers that are not NaN (fmax is a library call without -ffast-math) */
GF_INLINE double gmax(double a, double b) { return a > b ? a : b; }

/* Ki := K^-1 for K = [H g; g' 0] (row-major 4 x 4, H symmetric 3 x 3) by blocks:
 * u = H^-1 g, s = g'u, K^-1 = [H^-1 - u u'/s, u/s; u'/s, -1/s]; where H or s is nearly
 * singular, by inverse4 (0 if K is singular) */
static int kkt_inverse4(const double *k, double *Ki) {
    double h00 = k[0], h01 = k[1], h02 = k[2], h11 = k[5], h12 = k[6], h22 = k[10];
    double g0 = k[3], g1 = k[7], g2 = k[11];
    double c00 = h11 * h22 - h12 * h12, c01 = h02 * h12 - h01 * h22, c02 = h01 * h12 - h02 * h11;
    double c11 = h00 * h22 - h02 * h02, c12 = h01 * h02 - h00 * h12, c22 = h00 * h11 - h01 * h01;
    double det = h00 * c00 + h01 * c01 + h02 * c02, hm, id, u0, u1, u2, sg, is;
    hm = gmax(gmax(gmax(fabs(h00), fabs(h11)), gmax(fabs(h22), fabs(h01))),
              gmax(fabs(h02), fabs(h12)));
    if (!(fabs(det) > 1e-10 * hm * hm * hm)) return inverse4(k, Ki);
    id = 1.0 / det;
    c00 *= id; c01 *= id; c02 *= id; c11 *= id; c12 *= id; c22 *= id;
    u0 = c00 * g0 + c01 * g1 + c02 * g2;
    u1 = c01 * g0 + c11 * g1 + c12 * g2;
    u2 = c02 * g0 + c12 * g1 + c22 * g2;
    sg = g0 * u0 + g1 * u1 + g2 * u2;
    if (!(fabs(sg) > 1e-10 * (fabs(g0 * u0) + fabs(g1 * u1) + fabs(g2 * u2))))
        return inverse4(k, Ki);
    is = 1.0 / sg;
    Ki[0] = c00 - u0 * u0 * is; Ki[1] = Ki[4] = c01 - u0 * u1 * is;
    Ki[2] = Ki[8] = c02 - u0 * u2 * is; Ki[5] = c11 - u1 * u1 * is;
    Ki[6] = Ki[9] = c12 - u1 * u2 * is; Ki[10] = c22 - u2 * u2 * is;
    Ki[3] = Ki[12] = u0 * is; Ki[7] = Ki[13] = u1 * is; Ki[11] = Ki[14] = u2 * is;
    Ki[15] = -is;
    return isfinite(Ki[0] + Ki[5] + Ki[10] + Ki[15] + Ki[1] + Ki[2] + Ki[6] + Ki[3] + Ki[7]
                    + Ki[11]);
}

#define GF_STAGE1_ITERS 6
/* -DGF_STAGE_STATS counts why stage 1 declined (gf_stage_stats[reason]; [0] accepted) */
#ifdef GF_STAGE_STATS
long gf_stage_stats[8];
#define DECLINE(r) do { ++gf_stage_stats[r]; return 0; } while (0)
#else
#define DECLINE(r) return 0
#endif

/* x = M^-1 r for a 3 x 3 matrix M (row-major; trans: M') by Cramer's rule; 0 if singular */
static int solve3(const double *M, int trans, const double *r, double *x) {
    double a[9], det;
    int i, j;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) a[i * 3 + j] = trans ? M[j * 3 + i] : M[i * 3 + j];
    det = a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6])
          + a[2] * (a[3] * a[7] - a[4] * a[6]);
    if (!(fabs(det) > 1e-300)) return 0;
    x[0] = (r[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (r[1] * a[8] - a[5] * r[2])
            + a[2] * (r[1] * a[7] - a[4] * r[2])) / det;
    x[1] = (a[0] * (r[1] * a[8] - a[5] * r[2]) - r[0] * (a[3] * a[8] - a[5] * a[6])
            + a[2] * (a[3] * r[2] - r[1] * a[6])) / det;
    x[2] = (a[0] * (a[4] * r[2] - r[1] * a[7]) - a[1] * (a[3] * r[2] - r[1] * a[6])
            + r[0] * (a[3] * a[7] - a[4] * a[6])) / det;
    return 1;
}

GF_INLINE int newton_body(const gf_dims *D, const gf_data *X, gf_work *W, const double *cst,
                          const double *b, double eps, double *out, const int p, const int K) {
    const int n = 3 * K, nv = D->nv, mc = D->mc;
    double *x = W->x1, *y = W->x2, *g = W->t4, *sl = W->t1, *rx = W->rx, *ry = W->t2;
    double *Sm = W->S, *dy = W->u, *act = W->t3, *KX = W->Kc;
    double *Et = KX + 16 * K + 4 * (p + 1) * K;     /* E' (n x p): contact c's rows 3c.. */
    const double *pv = W->prev;
    double nb = nrminf(b, p + mc), nq = nrminf(X->q, nv);
    /* p2 = x_{t-2} (n) | y_{t-2} (p) | g_{t-2} (K) | x_{t-1} (n) | valid: the two solutions
     * before this tick, saved when the last tick kept its active set throughout */
    double *x2 = W->p2, *y2 = x2 + n, *g2 = y2 + p, *xs = g2 + K;
    int it, c, i, j, r, ok = 0, nact, attempt, steps = 0, moved = 0, built = 0;
    int predict = xs[n] == 1.0;
    double last = HUGE_VAL, rr4[4];
    if (!D->u3 || !(pv[nv + p + 2 * mc] > 0.0)) return 0;
    if (predict && memcmp(xs, pv, sizeof(double) * n) != 0) predict = 0;   /* prev rewritten */
    xs[n] = 0.0;
  start:
    nact = 0;
    /* the last solution and its active set */
    memcpy(x, pv, sizeof(double) * n);
    memcpy(y, pv + nv, sizeof(double) * p);
    for (c = 0; c < K; ++c) {
        const double *zc = pv + nv + p + 3 * c, *sc = pv + nv + p + mc + 3 * c;
        double sig = sc[0] - sqrt(sc[1] * sc[1] + sc[2] * sc[2]);
        act[c] = 0.0;
        g[c] = 0.0;
        if (zc[0] > sig) {                  /* on the boundary: z the larger of the pair */
            ++nact;
            if (!(sc[0] > 1e-9 * (1.0 + zc[0]))) {
                /* at the apex: x_c = A_c^-1 h_c, held there */
                act[c] = 2.0;
                if (!solve3(cst + 12 * c, 0, b + p + 3 * c, x + 3 * c)) DECLINE(1);
                continue;
            }
            act[c] = 1.0;
            g[c] = zc[0] / sc[0];
        }
    }
    if (nact == 0) return 0;                /* no active cone: stage 0's case, tried next */
    if (!built) {
        for (i = 0; i < p; ++i)
            for (c = 0; c < n; ++c) Et[c * p + i] = X->E[i * n + c];
        built = 1;
    }
    for (c = 0; predict && c < K; ++c)
        if ((act[c] == 1.0) != (g2[c] > 0.0)) predict = 0;     /* another active set */
    if (predict) {
        /* a smooth sequence of ticks: start from the linear extrapolation of the last two
         * solutions (x, y, g), one Newton step closer than the last solution alone */
        for (c = 0; c < K; ++c) {
            if (act[c] == 2.0) continue;
            for (r = 3 * c; r < 3 * c + 3; ++r) x[r] += x[r] - x2[r];
            if (act[c] == 1.0 && g[c] + (g[c] - g2[c]) > 0.0) g[c] += g[c] - g2[c];
        }
        for (i = 0; i < p; ++i) y[i] += y[i] - y2[i];
    }
  for (attempt = 0;; ++attempt) {
    int changed = 0;
    ok = 0;
    last = HUGE_VAL;
    for (it = 0; it <= GF_STAGE1_ITERS; ++it) {
        double dres, pres, crs = 0.0, sd, sp, pxn = 0.0, merit;
        /* residuals */
        for (i = 0; i < p; ++i) W->rz[i] = 0.0;     /* rz = A x: E x, then the cone rows */
        for (c = 0; c < n; ++c) {
            const double *ec = Et + c * p, xc = x[c];
            for (i = 0; i < p; ++i) W->rz[i] += ec[i] * xc;
        }
        for (c = 0; c < K; ++c) {
            const double *a = cst + 12 * c, *xc = x + 3 * c;
            double *o = W->rz + p + 3 * c;
            o[0] = a[0] * xc[0] + a[1] * xc[1] + a[2] * xc[2];
            o[1] = a[3] * xc[0] + a[4] * xc[1] + a[5] * xc[2];
            o[2] = a[6] * xc[0] + a[7] * xc[1] + a[8] * xc[2];
        }
        for (i = 0; i < mc; ++i) sl[i] = b[p + i] - W->rz[p + i];
        for (i = 0; i < p; ++i) ry[i] = W->rz[i] - b[i];
        for (c = 0; c < n; ++c) {
            const double *ec = Et + c * p;
            double t = X->Pd[c] * x[c];
            if (fabs(t) > pxn) pxn = fabs(t);
            t += X->q[c];
            for (i = 0; i < p; ++i) t += ec[i] * y[i];
            rx[c] = t;
        }
        for (c = 0; c < K; ++c) {
            const double *a = cst + 12 * c, *s3 = sl + 3 * c;
            double js0 = s3[0], js1 = -s3[1], js2 = -s3[2], t0, t1, t2, ph;
            if (act[c] != 1.0) continue;
            t0 = g[c] * js0; t1 = g[c] * js1; t2 = g[c] * js2;
            rx[3 * c] += a[0] * t0 + a[3] * t1 + a[6] * t2;
            rx[3 * c + 1] += a[1] * t0 + a[4] * t1 + a[7] * t2;
            rx[3 * c + 2] += a[2] * t0 + a[5] * t1 + a[8] * t2;
            ph = s3[0] - sqrt(s3[1] * s3[1] + s3[2] * s3[2]);
            if (fabs(ph) > crs) crs = fabs(ph);
        }
        dres = 0.0;
        for (c = 0; c < K; ++c)
            if (act[c] != 2.0) {
                for (r = 3 * c; r < 3 * c + 3; ++r)
                    if (fabs(rx[r]) > dres) dres = fabs(rx[r]);
            }
        pres = nrminf(ry, p);
        sp = 1.0 > nb ? 1.0 : nb;
        sd = gmax(1.0, gmax(nq, pxn));
        {
            double sn = 1.0 + nrminf(sl, mc);
            if (dres <= eps * sd && pres <= eps * sp && crs <= eps * sn) {
                ok = 1;
                break;
            }
            /* Newton converges quadratically near a nondegenerate optimum: a step that
             * does not cut the largest relative residual by 4 means another active set */
            merit = fmax(dres / sd, fmax(pres / sp, crs / sn));
            if (it == GF_STAGE1_ITERS || (it > 1 && !(merit < 0.5 * last))) break;
            last = merit;
        }
        /* Newton step: per contact K_c = [H_c g_c; g_c' 0] (active) or P_c (inactive);
         * S = sum_c E_c [K_c^-1]_xx E_c', rhs = r_y - sum_c E_c [K_c^-1 (r_xc; phi_c)]_x
         * (signs: [H E' G; E 0 0; G' 0 0] d = -r) */
        for (r = 0; r < p * p; ++r) Sm[r] = 0.0;
        for (i = 0; i < p; ++i) dy[i] = ry[i];
        for (c = 0; c < K; ++c) {
            const double *a = cst + 12 * c, *s3 = sl + 3 * c;
            double *Ki = KX + 16 * c, *v = KX + 16 * K + 4 * (p + 1) * c, *T = v + 4;
            if (act[c] == 2.0) continue;    /* at the apex: dx_c = 0 */
            if (act[c] == 1.0) {
                /* H_c = P_c - g_c A_c'J A_c, gvec = A_c' J s_c, phi_c = 1/2 (|s1|^2 - s0^2) */
                double Kc[16], gc = g[c];
                for (i = 0; i < 3; ++i) {
                    for (j = 0; j < 3; ++j)
                        Kc[i * 4 + j] = (i == j ? X->Pd[3 * c + i] : 0.0)
                            - gc * (a[i] * a[j] - a[3 + i] * a[3 + j] - a[6 + i] * a[6 + j]);
                    Kc[i * 4 + 3] = Kc[3 * 4 + i] = a[i] * s3[0] - a[3 + i] * s3[1] - a[6 + i] * s3[2];
                }
                Kc[15] = 0.0;
                if (!kkt_inverse4(Kc, Ki)) DECLINE(2);
                rr4[3] = 0.5 * (s3[1] * s3[1] + s3[2] * s3[2] - s3[0] * s3[0]);
            } else {
                /* inactive: K_c = diag(P_c, 1) (dg_c = 0) */
                for (r = 0; r < 16; ++r) Ki[r] = 0.0;
                for (r = 0; r < 3; ++r) {
                    double pr = X->Pd[3 * c + r];
                    if (!(pr > 0.0)) DECLINE(2);
                    Ki[r * 5] = 1.0 / pr;
                }
                rr4[3] = 0.0;
            }
            rr4[0] = rx[3 * c]; rr4[1] = rx[3 * c + 1]; rr4[2] = rx[3 * c + 2];
            /* v = K_c^-1 (r_c; phi_c), T = [K_c^-1]_xx E_c' (3 x p) */
            for (r = 0; r < 4; ++r)
                v[r] = Ki[r * 4] * rr4[0] + Ki[r * 4 + 1] * rr4[1] + Ki[r * 4 + 2] * rr4[2]
                       + Ki[r * 4 + 3] * rr4[3];
            {
                const double *e0 = Et + 3 * c * p, *e1 = e0 + p, *e2 = e1 + p;
                for (r = 0; r < 3; ++r) {
                    double k0 = Ki[r * 4], k1 = Ki[r * 4 + 1], k2 = Ki[r * 4 + 2];
                    for (j = 0; j < p; ++j) T[r * p + j] = k0 * e0[j] + k1 * e1[j] + k2 * e2[j];
                }
                /* S += E_c [K^-1]_xx E_c' ; rhs -= E_c [K^-1 r_c]_x */
                for (i = 0; i < p; ++i) {
                    double a0 = e0[i], a1 = e1[i], a2 = e2[i];
                    for (j = 0; j <= i; ++j)
                        Sm[i * p + j] += a0 * T[j] + a1 * T[p + j] + a2 * T[2 * p + j];
                    dy[i] -= a0 * v[0] + a1 * v[1] + a2 * v[2];
                }
            }
        }
        /* Cholesky of S (positive definite at a nondegenerate optimum) and dy */
        if (!chol_factor(Sm, p, 1e-14)) DECLINE(3);
        chol_solve(Sm, p, dy);
        /* [dx_c; dg_c] = -K_c^-1 (r_c + [E_c'dy; 0]) = -(v + K_c^-1 [u; 0]), u = E_c'dy */
        for (c = 0; c < K; ++c) {
            const double *Ki = KX + 16 * c, *v = KX + 16 * K + 4 * (p + 1) * c;
            double u0 = 0.0, u1 = 0.0, u2 = 0.0;
            if (act[c] == 2.0) continue;
            {
                const double *e0 = Et + 3 * c * p, *e1 = e0 + p, *e2 = e1 + p;
                for (j = 0; j < p; ++j) {
                    u0 += e0[j] * dy[j]; u1 += e1[j] * dy[j]; u2 += e2[j] * dy[j];
                }
            }
            for (r = 0; r < 3; ++r)
                x[3 * c + r] -= v[r] + Ki[r * 4] * u0 + Ki[r * 4 + 1] * u1 + Ki[r * 4 + 2] * u2;
            if (act[c] == 1.0) g[c] -= v[3] + Ki[12] * u0 + Ki[13] * u1 + Ki[14] * u2;
        }
        for (i = 0; i < p; ++i) y[i] += dy[i];
        ++steps;
    }
    if (!ok) {
        if (predict) {          /* the extrapolation misled Newton: from the last solution */
            predict = 0;
            goto start;
        }
        DECLINE(4);
    }
    /* an optimum: active cones z = g J s in K (g > 0, s0 > 0), inactive ones strictly
     * inside.  Once, a cone that left the set (g <= 0) or entered it (s outside) changes
     * sides and Newton goes on from here. */
    {
        double margin = 1e-9 * (1.0 + nrminf(x, n) + nrminf(sl, mc));
        for (c = 0; c < K; ++c) {
            const double *s3 = sl + 3 * c;
            if (act[c] == 2.0) {
                /* A_c' z_c = -r_xc: the multiplier, in the (self-dual) cone */
                double *zc = W->z1 + p + 3 * c, rr[3], zn;
                rr[0] = -rx[3 * c]; rr[1] = -rx[3 * c + 1]; rr[2] = -rx[3 * c + 2];
                if (!solve3(cst + 12 * c, 1, rr, zc)) DECLINE(1);
                zn = fabs(zc[0]) + fabs(zc[1]) + fabs(zc[2]);
                if (!(zc[0] - sqrt(zc[1] * zc[1] + zc[2] * zc[2]) >= -eps * (1.0 + zn))) DECLINE(7);
            } else if (act[c] == 1.0) {
                if (!(s3[0] > margin)) DECLINE(5);
                if (!(g[c] > 0.0)) {
                    if (attempt > 0) DECLINE(5);
                    act[c] = 0.0;
                    g[c] = 0.0;
                    changed = 1;
                }
            } else if (!(s3[0] - sqrt(s3[1] * s3[1] + s3[2] * s3[2]) > margin)) {
                if (attempt > 0 || !(s3[0] > margin)) DECLINE(6);
                act[c] = 1.0;
                g[c] = 0.0;
                changed = 1;
            }
        }
    }
    if (!changed) break;
    moved = 1;
  }
    if (!moved) {
        /* the active set held: remember the last solution for the next tick's predictor */
        for (c = 0; c < K; ++c) {
            const double *zc = pv + nv + p + 3 * c, *sc = pv + nv + p + mc + 3 * c;
            g2[c] = act[c] == 1.0 ? zc[0] / sc[0] : 0.0;
        }
        memcpy(x2, pv, sizeof(double) * n);
        memcpy(y2, pv + nv, sizeof(double) * p);
        memcpy(xs, x, sizeof(double) * n);
        xs[n] = 1.0;
    }
    {
        double vpv = 0.0, qv = 0.0, bz = 0.0, *info = out + nv + p + 2 * mc;
        for (c = 0; c < n; ++c) {
            out[c] = x[c];
            vpv += x[c] * X->Pd[c] * x[c];
            qv += X->q[c] * x[c];
        }
        for (i = 0; i < p; ++i) {
            out[nv + i] = y[i];
            bz += b[i] * y[i];
        }
        for (c = 0; c < K; ++c) {
            double *zc = out + nv + p + 3 * c, *sc = out + nv + p + mc + 3 * c;
            const double *s3 = sl + 3 * c;
            double gc = act[c] == 1.0 ? g[c] : 0.0;
            if (act[c] == 2.0) {
                const double *za = W->z1 + p + 3 * c;
                zc[0] = za[0]; zc[1] = za[1]; zc[2] = za[2];
            } else {
                zc[0] = gc * s3[0]; zc[1] = -gc * s3[1]; zc[2] = -gc * s3[2];
            }
            sc[0] = s3[0]; sc[1] = s3[1]; sc[2] = s3[2];
            bz += b[p + 3 * c] * zc[0] + b[p + 3 * c + 1] * zc[1] + b[p + 3 * c + 2] * zc[2];
        }
        info[0] = 1;
        info[1] = steps;    /* Newton steps from the last tick's solution */
        info[2] = 0.5 * vpv + qv;
        info[3] = -0.5 * vpv - bz;
        info[4] = nrminf(ry, p);
        info[5] = nrminf(rx, n);
        info[6] = fabs(info[2] - info[3]);
        info[7] = HUGE_VAL;
        memcpy(W->prev, out, sizeof(double) * (nv + p + 2 * mc));
        W->prev[nv + p + 2 * mc] = 1.0;
    }
#ifdef GF_STAGE_STATS
    ++gf_stage_stats[0];
#endif
    return 1;
}

/* stage 1 at the sizes of the usual spatial grasps compiled with constant bounds (the
 * loops unrolled), any other size generically */
static int active_set_newton(const gf_dims *D, const gf_data *X, gf_work *W, const double *cst,
                             const double *b, double eps, double *out) {
    if (D->p == 6) {
        if (D->k == 4) return newton_body(D, X, W, cst, b, eps, out, 6, 4);
        if (D->k == 3) return newton_body(D, X, W, cst, b, eps, out, 6, 3);
        return newton_body(D, X, W, cst, b, eps, out, 6, D->k);
    }
    return newton_body(D, X, W, cst, b, eps, out, D->p, D->k);
}

/* ---- the solve -------------------------------------------------------------------- */

/* settings: [0] max_iter, [1] eps_abs, [2] eps_rel, [3] eps_feas, [4] eps_inf,
 *           [5] static regularisation, [6] refinement steps, [7] warm start (0/1),
 *           [8] warm start's shift into the interior, relative to 1 + ||b||,
 *           [9], [10], [11] (gf_fast_tick_packed) the tick's flags, the check's
 *           tolerance and m (J_h's columns)
 * info (out): [0] status, [1] iterations, [2] pobj, [3] dobj, [4] pres, [5] dres,
 *             [6] gap, [7] tau/kappa
 * out: x, aux (nv) | y (p) | z (mc) | s (mc) | info (8)
 * status: 1 solved, 2 primal infeasible (y, z: A'z = 0, b'z = -1), 3 iteration limit,
 *         4 numerical trouble (the best iterate is returned), 6 stalled (iteration limit or
 *         numerical trouble) with the best iterate within GF_REDUCED times the tolerance */
int gf_fast_solve(const int *st, const double *cst, const double *data, double *work,
                  const double *settings, double *out) {
    gf_dims D;
    gf_data X;
    gf_work W;
    int max_iter = (int)settings[0], refine = (int)settings[6], warm = (int)settings[7];
    int refine_t = GF_REFINE_T < refine ? GF_REFINE_T : refine, refine_a = GF_REFINE_A < refine ? GF_REFINE_A : refine;
    int refine_c;   /* set once the dimensions are read */
    double eps_abs = settings[1], eps_rel = settings[2], eps_feas = settings[3];
    double eps_inf = settings[4], reg = settings[5];
    int nv, p, mc, mz, it, c, r, status = 3;
    double nb, nq, best = HUGE_VAL, pobj = 0, dobj = 0, pres = 0, dres = 0, gap = 0;
    double *b;
    dims_of(st, &D);
    data_of(&D, data, &X);
    work_of(&D, work, &W);
    refine_c = D.dense ? refine : (GF_REFINE_C < refine ? GF_REFINE_C : refine);
    nv = D.nv; p = D.p; mc = D.mc; mz = p + mc;
    b = W.rhoz;       /* b = (bE, hl, hg) */
    memcpy(b, X.bE, sizeof(double) * p);
    memcpy(b + p, X.hl, sizeof(double) * D.ml);
    memcpy(b + p + D.ml, X.hg, sizeof(double) * D.ng);
    nb = nrminf(b, mz);
    nq = nrminf(X.q, nv);
    {
        double pm = 0.0;
        for (c = 0; c < nv; ++c) if (X.Pd[c] > pm) pm = X.Pd[c];
        reg = reg * (1.0 + pm);
    }
    /* the short cuts: the last tick's active set first when it held a cone (it returns
     * at once when the last optimum had none, or there is no last optimum), then the
     * equality-constrained optimum; a tick neither answers goes to the interior point */
    if (GF_STAGE0 && warm && active_set_newton(&D, &X, &W, cst, b, eps_feas, out)) return 1;
    if (GF_STAGE0 && interior_optimum(&D, &X, &W, cst, b, out)) return 1;

    if (warm && W.prev[nv + p + 2 * mc] > 0.0) {
        /* the previous tick's solution, pushed back into the interior */
        double *pv = W.prev, mu0;
        memcpy(W.v, pv, sizeof(double) * nv);
        memcpy(W.y, pv + nv, sizeof(double) * p);
        memcpy(W.z, pv + nv + p, sizeof(double) * mc);
        memcpy(W.s, pv + nv + p + mc, sizeof(double) * mc);
        mu0 = settings[8] * (1.0 + nb);
        {
            int j, i, kind, r0, q;
            FOR_BLOCKS(&D, j, kind, r0, q) {
                if (kind == 0) {
                    for (i = 0; i < q; ++i) {
                        W.s[r0 + i] += mu0;
                        W.z[r0 + i] += mu0;
                    }
                } else {
                    W.s[r0] += mu0;
                    W.z[r0] += mu0;
                }
            }
        }
        W.tau = 1.0;
        W.kap = mu0;
    } else {
        /* cold start: min 1/2 v'Pv + q'v + 1/2 ||s||^2 s.t. Ev = bE, A v + s = h */
        if (D.dense) factor_dense(&D, &X, &W, cst, 1, reg, reg);
        else factor(&D, &X, &W, cst, 1, reg, reg);
        for (c = 0; c < nv; ++c) W.rt1[c] = -X.q[c];
        kkt_solve(&D, &X, &W, 1, W.rt1, b, W.v, W.dzz, W.zt, refine);
        memcpy(W.y, W.dzz, sizeof(double) * p);
        for (r = 0; r < mc; ++r) {
            W.s[r] = -W.dzz[p + r];
            W.z[r] = W.dzz[p + r];
        }
        shift_into_cone(&D, W.s);
        shift_into_cone(&D, W.z);
        W.tau = 1.0;
        W.kap = 1.0;
    }

    for (it = 0;; ++it) {
        double tau = W.tau, kap = W.kap, vpv = 0.0, qv, bz, sz, mu, nAz, nAv, nPv;
        /* residuals: rx = P v + A'z + q tau, rz = A v + s - b tau, rt = q'v + b'z + kap + v'Pv/tau */
        atmul(&D, &X, cst, W.y, W.rx);  /* z vector (y, zl, zg) is contiguous */
        nAz = nrminf(W.rx, nv);
        for (c = 0; c < nv; ++c) {
            vpv += W.v[c] * X.Pd[c] * W.v[c];
            W.rx[c] += X.Pd[c] * W.v[c] + X.q[c] * tau;
        }
        amul(&D, &X, cst, W.v, W.rz);
        nAv = nrminf(W.rz, mz);
        nPv = 0.0;
        for (c = 0; c < nv; ++c) {
            double t = fabs(X.Pd[c] * W.v[c]);
            if (t > nPv) nPv = t;
        }
        for (r = 0; r < p; ++r) W.rz[r] -= b[r] * tau;
        for (r = 0; r < mc; ++r) W.rz[p + r] += W.s[r] - b[p + r] * tau;
        qv = dot(X.q, W.v, nv);
        bz = dot(b, W.y, mz);
        sz = dot(W.s, W.z, mc);
        mu = (sz + tau * kap) / (D.deg + 1);
        if (!isfinite(vpv + qv + bz + sz + tau + kap + dot(W.rx, W.rx, nv) +
                      dot(W.rz, W.rz, mz))) {
            status = 4;
            break;
        }
        pobj = (0.5 * vpv / tau + qv) / tau;
        dobj = (-0.5 * vpv / tau - bz) / tau;
        gap = fabs(pobj - dobj);
        pres = nrminf(W.rz, mz) / tau;
        dres = nrminf(W.rx, nv) / tau;
        {
            double m = fabs(pobj) < fabs(dobj) ? fabs(pobj) : fabs(dobj);
            /* residuals relative to the largest term of their equation (as Clarabel) */
            double scale_p = fmax(1.0, fmax(nb, fmax(nAv, nrminf(W.s, mc)) / tau));
            double scale_d = fmax(1.0, fmax(nq, fmax(nAz, nPv) / tau));
            double meas, sc = m > 1.0 ? m : 1.0;
            if (pres <= eps_feas * scale_p && dres <= eps_feas * scale_d &&
                (gap <= eps_abs || gap <= eps_rel * m) && sz / (tau * tau) <= eps_abs + eps_rel * sc) {
                status = 1;
                break;
            }
            meas = pres / scale_p;
            if (dres / scale_d > meas) meas = dres / scale_d;
            if (gap / sc > meas) meas = gap / sc;
            if (meas < best) {
                best = meas;
                for (c = 0; c < nv; ++c) W.bv[c] = W.v[c] / tau;
                for (c = 0; c < p; ++c) W.by[c] = W.y[c] / tau;
                for (c = 0; c < mc; ++c) {
                    W.bzz[c] = W.z[c] / tau;
                    W.bss[c] = W.s[c] / tau;
                }
            }
        }
#ifdef GF_DEBUG
        fprintf(stderr, "it %2d pobj %.10e dobj %.10e pres %.2e dres %.2e gap %.2e tau %.2e kap %.2e sz %.2e cert %.2e bz %.2e\n",
                it, pobj, dobj, pres, dres, gap, tau, kap, sz, nAz / fabs(bz), bz);
#endif
        /* primal infeasibility: b'z < 0 and A'z ~ 0 (z in K* throughout) */
        if (bz < 0.0 && nAz <= eps_inf * (-bz) && tau < kap) {
            status = 2;
            break;
        }
        if (it >= max_iter) {
            status = 3;
            break;
        }
        if (!nt_scaling(&D, &W)) {
            status = 4;
            break;
        }
        if (D.dense) factor_dense(&D, &X, &W, cst, 0, reg, reg);
        else factor(&D, &X, &W, cst, 0, reg, reg);
        /* the tau column: K [x2; z2] = [-q; b] */
        for (c = 0; c < nv; ++c) W.rt1[c] = -X.q[c];
        kkt_solve(&D, &X, &W, 0, W.rt1, b, W.x2, W.z2, W.z2t, refine_t);
        {
            double denom, c1, dtau, dkap, rt, rctau, sigma, alpha, aa;
            double xpx = vpv / (tau * tau), pass;
            int pass_i;
            /* (q + 2 P xi)' x2 + b' z2 - kap/tau - xi'P xi */
            double c2 = dot(b, W.z2, mz);
            for (c = 0; c < nv; ++c) c2 += (X.q[c] + 2.0 * X.Pd[c] * W.v[c] / tau) * W.x2[c];
            denom = c2 - kap / tau - xpx;
            rt = qv + bz + kap + vpv / tau;
            sigma = 0.0;
            aa = 0.0;
            dtau = dkap = 0.0;
            for (pass_i = 0; pass_i < 2; ++pass_i) {
                double one_m = pass_i == 0 ? 1.0 : 1.0 - sigma;
                /* complementarity target rc (cones) and rctau */
                jordan_prod(&D, W.lam, W.lam, W.rc);
                for (r = 0; r < mc; ++r) W.rc[r] = -W.rc[r];
                rctau = -tau * kap;
                if (pass_i == 1) {
                    int j, kind, r0, q;
                    apply_w(&D, &W, W.dsa, W.t1, 1);
                    apply_w(&D, &W, W.dza + p, W.t2, 0);
                    jordan_prod(&D, W.t1, W.t2, W.t3);
                    for (r = 0; r < mc; ++r) W.rc[r] -= W.t3[r];
                    FOR_BLOCKS(&D, j, kind, r0, q) {
                        int i;
                        if (kind == 0) for (i = 0; i < q; ++i) W.rc[r0 + i] += sigma * mu;
                        else W.rc[r0] += sigma * mu;
                    }
                    rctau += -dtau * dkap + sigma * mu;
                }
                /* rhs: [-(1-s) rx ; -(1-s) rz - W u (cone rows)], u = lam \ rc (kept in ds) */
                jordan_div(&D, &W, W.rc, W.ds);
                apply_w(&D, &W, W.ds, W.t2, 0);
                for (c = 0; c < nv; ++c) W.rhox[c] = -one_m * W.rx[c];
                for (r = 0; r < p; ++r) W.t4[r] = -one_m * W.rz[r];
                for (r = 0; r < mc; ++r) W.t4[p + r] = -one_m * W.rz[p + r] - W.t2[r];
                kkt_solve(&D, &X, &W, 0, W.rhox, W.t4, W.x1, W.z1, W.z1t, pass_i == 0 ? refine_a : refine_c);
                c1 = dot(b, W.z1, mz);
                for (c = 0; c < nv; ++c) c1 += (X.q[c] + 2.0 * X.Pd[c] * W.v[c] / tau) * W.x1[c];
                dtau = (-one_m * rt - rctau / tau - c1) / denom;
                {
                    double *dvv = pass_i == 0 ? W.dva : W.dv, *dz = pass_i == 0 ? W.dza : W.dzz;
                    double *dss = pass_i == 0 ? W.dsa : W.ds;
                    for (c = 0; c < nv; ++c) dvv[c] = W.x1[c] + dtau * W.x2[c];
                    for (r = 0; r < mz; ++r) dz[r] = W.z1[r] + dtau * W.z2[r];
                    /* ds from the primal rows, A dv + ds = -(1-s) rz + b dtau: exact
                     * primal feasibility of the step whatever the scaling's condition */
                    amul(&D, &X, cst, dvv, W.t2);
                    for (r = 0; r < mc; ++r)
                        dss[r] = -one_m * W.rz[p + r] + b[p + r] * dtau - W.t2[p + r];
                }
                dkap = (rctau - kap * dtau) / tau;
                if (pass_i == 0) {
                    aa = max_step(&D, W.s, W.dsa, 1.0);
                    pass = max_step(&D, W.z, W.dza + p, aa);
                    if (pass < aa) aa = pass;
                    if (dtau < 0.0 && -tau / dtau < aa) aa = -tau / dtau;
                    if (dkap < 0.0 && -kap / dkap < aa) aa = -kap / dkap;
                    sigma = 1.0 - aa;
                    sigma = sigma * sigma * sigma;
                }
            }
            alpha = max_step(&D, W.s, W.ds, 1.0 / 0.99);
            pass = max_step(&D, W.z, W.dzz + p, alpha);
            if (pass < alpha) alpha = pass;
            if (dtau < 0.0 && -tau / dtau < alpha) alpha = -tau / dtau;
            if (dkap < 0.0 && -kap / dkap < alpha) alpha = -kap / dkap;
            alpha *= 0.99;
            if (alpha > 1.0) alpha = 1.0;
            if (!(alpha > 1e-12) || !isfinite(dot(W.dv, W.dv, nv) + dot(W.dzz, W.dzz, mz) +
                                             dtau * dtau + dkap * dkap)) {
                status = 4;
                break;
            }
            for (c = 0; c < nv; ++c) W.v[c] += alpha * W.dv[c];
            for (r = 0; r < mz; ++r) W.y[r] += alpha * W.dzz[r];   /* y then z contiguous */
            for (r = 0; r < mc; ++r) W.s[r] += alpha * W.ds[r];
            W.tau += alpha * dtau;
            W.kap += alpha * dkap;
        }
    }
    if (status == 3 || status == 4) {
        /* stalled with tau -> 0: a looser Farkas test on the last iterate (the
         * allocator verifies every certificate independently before it raises) */
        double bz = dot(b, W.y, mz);
        atmul(&D, &X, cst, W.y, W.rt1);
        if (bz < 0.0 && W.tau < 1e-3 * W.kap && nrminf(W.rt1, nv) <= GF_EPS_INF_STALL * (-bz))
            status = 2;
        else if (best <= GF_REDUCED * (eps_feas > eps_rel ? eps_feas : eps_rel))
            status = 6;     /* stalled within GF_REDUCED times the tolerance: the best iterate */
    }
    {
        double *x = out, *y = x + nv, *z = y + p, *s = z + mc, *info = s + mc;
        double tau = W.tau;
        if (status == 1) {
            for (c = 0; c < nv; ++c) x[c] = W.v[c] / tau;
            for (c = 0; c < p; ++c) y[c] = W.y[c] / tau;
            for (c = 0; c < mc; ++c) {
                z[c] = W.z[c] / tau;
                s[c] = W.s[c] / tau;
            }
            /* remember for a warm start */
            memcpy(W.prev, x, sizeof(double) * nv);
            memcpy(W.prev + nv, y, sizeof(double) * p);
            memcpy(W.prev + nv + p, z, sizeof(double) * mc);
            memcpy(W.prev + nv + p + mc, s, sizeof(double) * mc);
            W.prev[nv + p + 2 * mc] = 1.0;
        } else if (status == 2) {
            double sc = -1.0 / dot(b, W.y, mz);
            for (c = 0; c < nv; ++c) x[c] = 0.0;
            for (c = 0; c < p; ++c) y[c] = W.y[c] * sc;
            for (c = 0; c < mc; ++c) {
                z[c] = W.z[c] * sc;
                s[c] = 0.0;
            }
            W.prev[nv + p + 2 * mc] = 0.0;
        } else {
            if (best < HUGE_VAL) {
                memcpy(x, W.bv, sizeof(double) * nv);
                memcpy(y, W.by, sizeof(double) * p);
                memcpy(z, W.bzz, sizeof(double) * mc);
                memcpy(s, W.bss, sizeof(double) * mc);
            } else {
                for (c = 0; c < nv + p + 2 * mc; ++c) x[c] = 0.0;
            }
            W.prev[nv + p + 2 * mc] = 0.0;
        }
        info[0] = status;
        info[1] = it;
        info[2] = pobj;
        info[3] = dobj;
        info[4] = pres;
        info[5] = dres;
        info[6] = gap;
        info[7] = W.tau / (W.kap > 0 ? W.kap : 1e-300);
    }
    return status;
}

/* forget the warm start */
void gf_fast_reset(const int *st, double *work) {
    gf_dims D;
    gf_work W;
    dims_of(st, &D);
    work_of(&D, work, &W);
    W.prev[D.nv + D.p + 2 * D.mc] = 0.0;
}


/* ---- the allocator's check, per tick ---------------------------------------------- */

/* cc layout: [0] delta (cone margin), [1] check classes present (unused), then
 * squeeze (n), then (mu, gamma) per contact (2k).
 * contact models (st): 0 frictionless, 1 planar point, 2 point, 3 soft elliptic,
 * 4 soft product.  Local block check class (st): 1 a normal-force limit row. */

static double tangent_term(double v, double coef) {
    /* |v| / coef, with the limit coef = 0: 0 if v == 0 else inf */
    if (coef > 0.0) return fabs(v) / coef;
    return v == 0.0 ? 0.0 : HUGE_VAL;
}

/* cone margins f_n - h(x_i) (k) of x, in the (safety-scaled) exact cones */
void gf_fast_margins(const int *st, const double *cc, const double *x, double *out) {
    gf_dims D;
    int c;
    dims_of(st, &D);
    for (c = 0; c < D.k; ++c) {
        const int *ci = D.con + 4 * c;
        const double *xi = x + ci[0];
        double mu = cc[2 + D.n + 2 * c], ga = cc[3 + D.n + 2 * c], h = 0.0, fn = x[ci[3]];
        switch (ci[2]) {
        case 0: h = 0.0; break;
        case 1: h = tangent_term(xi[0], mu); break;
        case 2: {
            double t = sqrt(xi[0] * xi[0] + xi[1] * xi[1]);
            h = tangent_term(t, mu);
            break;
        }
        case 3: {
            double t = sqrt(xi[0] * xi[0] + xi[1] * xi[1]);
            double a = tangent_term(t, mu), b = tangent_term(xi[3], ga);
            h = (isinf(a) || isinf(b)) ? HUGE_VAL : sqrt(a * a + b * b);
            break;
        }
        default: {
            double t = sqrt(xi[0] * xi[0] + xi[1] * xi[1]);
            double a = tangent_term(t, mu), b = tangent_term(xi[3], ga);
            h = a > b ? a : b;
        }
        }
        out[c] = fn - h;
    }
}

/* the allocator's residuals at x (n): res = [wrench, range, cone, normal, torque, budget],
 * margins (k); returns the largest (inf if x is not finite) */
double gf_fast_check(const int *st, const double *cst, const double *cc, const double *data,
                     const double *x, double *res, double *margins) {
    gf_dims D;
    gf_data X;
    int i, j, r, c;
    double wr = 0.0, rg = 0.0, cone, nrm = 0.0, trq = 0.0, bud = 0.0, mm = HUGE_VAL, worst;
    dims_of(st, &D);
    data_of(&D, data, &X);
    for (c = 0; c < D.n; ++c)
        if (!isfinite(x[c])) {
            for (i = 0; i < 6; ++i) res[i] = HUGE_VAL;
            for (i = 0; i < D.k; ++i) margins[i] = -HUGE_VAL;
            return HUGE_VAL;
        }
    for (i = 0; i < D.p; ++i) {
        double t = fabs(dot(X.E + i * D.n, x, D.n) - (i < D.d ? X.bE[i] : 0.0));
        if (i < D.d) { if (t > wr) wr = t; }
        else if (t > rg) rg = t;
    }
    gf_fast_margins(st, cc, x, margins);
    for (i = 0; i < D.k; ++i) if (margins[i] < mm) mm = margins[i];
    cone = cc[0] - mm;
    if (cone != cone) cone = HUGE_VAL;
    else if (cone < 0.0) cone = 0.0;
    for (j = 0; j < D.nb; ++j) {
        const int *b = D.blk + 6 * j;
        int q = b[1], ct = b[2], r0 = b[3], dim = ct >= 0 ? D.con[4 * ct + 1] : 0;
        const double *a = cst + b[4];
        if (b[5] != 1 || ct < 0) continue;
        for (r = 0; r < q; ++r) {
            double t = -X.hl[r0 + r];
            for (c = 0; c < dim; ++c) t += a[r * dim + c] * x[D.con[4 * ct] + c];
            if (t > nrm) nrm = t;
        }
    }
    for (i = 0; i < D.ng; ++i) {
        double t = dot(X.Ug + i * D.n, x, D.n) - X.hg[i];
        if (D.gcls[i] == 3 && t > trq) trq = t;
        if (D.gcls[i] == 4 && t > bud) bud = t;
    }
    res[0] = wr; res[1] = rg; res[2] = cone; res[3] = nrm; res[4] = trq; res[5] = bud;
    worst = wr;
    for (i = 1; i < 6; ++i) if (res[i] > worst) worst = res[i];
    if (!isfinite(worst)) worst = HUGE_VAL;
    return worst;
}

/* track's default reference: q = -W (G^+ w + squeeze) with G = E[:d], w = bE[:d];
 * G^+ w = G'(G G')^-1 w by a Cholesky factorisation (work: d*d + d).  0 if G G' is not
 * numerically positive definite (the caller then computes G^+ itself). */
int gf_fast_track_ref(const int *st, const double *cc, double *data, double *work,
                      double *xref) {
    gf_dims D;
    gf_data X;
    int d, n, i, j;
    double *A = work, *u;
    dims_of(st, &D);
    data_of(&D, data, &X);
    d = D.d; n = D.n;
    u = A + d * d;
    for (i = 0; i < d; ++i)
        for (j = 0; j <= i; ++j) A[i * d + j] = dot(X.E + i * n, X.E + j * n, n);
    if (!chol_factor(A, d, 1e-13)) return 0;
    for (i = 0; i < d; ++i) u[i] = X.bE[i];
    chol_solve(A, d, u);
    for (j = 0; j < n; ++j) {
        double s = cc[2 + j];
        for (i = 0; i < d; ++i) s += X.E[i * n + j] * u[i];
        xref[j] = s;
        ((double *)X.q)[j] = -X.Pd[j] * s;
    }
    return 1;
}

/* ---- one tick and many ------------------------------------------------------------ */

/* flags: 1 compute track's default reference (q and xref from G, w, squeeze).
 * chk (out): res (6), worst, the tolerance (gf_fast_tick_packed), margins (k), xref (n).
 * Returns the solve status, or 5 if the default reference could not be formed. */
int gf_fast_tick(const int *st, const double *cst, const double *cc, double *data,
                 double *work, const double *settings, double *out, double *chk, int flags) {
    gf_dims D;
    int status;
    dims_of(st, &D);
    if (flags & 1) {
        if (!gf_fast_track_ref(st, cc, data, out + D.nv + D.p + 2 * D.mc + 8,
                               chk + 8 + D.k))
            return 5;
    }
    status = gf_fast_solve(st, cst, data, work, settings, out);
    if (status == 1 || status == 6)
        chk[6] = gf_fast_check(st, cst, cc, data, out, chk, chk + 8);
    return status;
}

/* gf_fast_tick with its arguments packed (one pointer: the cheapest call from Python),
 * settings[9] the flags, plus the allocator's input and output checks: the finiteness
 * of G and w (7 if not), and worst residual <= settings[10] (1 + ||w||_inf), the
 * tolerance written to chk[7] (8 if the check fails); on success chk continues with
 * x (n) and w (d) after the reference: chk = res (6), worst, tol, margins (k), xref (n),
 * x (n), w (d), tau0 (m), J_h (n m), tau = J_h^T x + tau0 (m; with J_h given).
 * a[8]: the tick's other inputs, inp = negw (n) | x_ref (n) | tau0 (m) | J_h (n m, row-major)
 * with m = settings[11]; flags: 1 track's default reference (formed in C), 2 x_ref given
 * in inp (q = negw x_ref, copied to chk's reference), 4 tau0 given, 8 J_h given (each
 * copied to its place in chk, for the solution's own record); every given input is
 * checked finite first (7 if not; nothing is written then). */
int gf_fast_tick_packed(void **a) {
    const int *st = (const int *)a[0];
    double *data = (double *)a[3], *chk = (double *)a[7];
    const double *settings = (const double *)a[5], *inp = (const double *)a[8];
    gf_dims D;
    int i, status, flags = (int)settings[9], m = (int)settings[11];
    double wn = 0.0, fin = 0.0;
    const double *xin, *tin, *Jin;
    dims_of(st, &D);
    xin = inp + D.n; tin = xin + D.n; Jin = tin + m;
    for (i = 0; i < D.d * D.n; ++i) fin += data[i] * 0.0;
    for (i = 0; i < D.d; ++i) {
        double t = data[D.p * D.n + i];
        fin += t * 0.0;
        if (fabs(t) > wn) wn = fabs(t);
    }
    if (flags & 2) for (i = 0; i < D.n; ++i) fin += xin[i] * 0.0;
    if (flags & 4) for (i = 0; i < m; ++i) fin += tin[i] * 0.0;
    if (flags & 8) for (i = 0; i < D.n * m; ++i) fin += Jin[i] * 0.0;
    if (fin != 0.0) return 7;           /* NaN: some entry was inf or nan */
    if (flags & 2) {
        double *q = data + D.p * D.n + D.p;
        for (i = 0; i < D.n; ++i) q[i] = inp[i] * xin[i];
    }
    status = gf_fast_tick(st, (const double *)a[1], (const double *)a[2], data,
                          (double *)a[4], settings, (double *)a[6], chk, flags & 1);
    if (status == 1 || status == 6) {
        double *tail = chk + 8 + D.k + 2 * D.n + D.d;
        chk[7] = settings[10] * (1.0 + wn);
        if (!(chk[6] <= chk[7])) return 8;
        /* the tick's x and w after the reference (one copy from Python takes all) */
        memcpy(chk + 8 + D.k + D.n, a[6], sizeof(double) * D.n);
        memcpy(chk + 8 + D.k + 2 * D.n, data + D.p * D.n, sizeof(double) * D.d);
        if (flags & 2) memcpy(chk + 8 + D.k, xin, sizeof(double) * D.n);
        if (flags & 4) memcpy(tail, tin, sizeof(double) * m);
        if (flags & 8) {
            /* and the joint torques that hold the forces, tau = J_h^T x + tau0 */
            const double *x = (const double *)a[6];
            double *tq = tail + m + D.n * m;
            int j;
            memcpy(tail + m, Jin, sizeof(double) * D.n * m);
            for (j = 0; j < m; ++j) tq[j] = (flags & 4) ? tin[j] : 0.0;
            for (i = 0; i < D.n; ++i) {
                const double *Ji = Jin + (long)i * m, xi = x[i];
                for (j = 0; j < m; ++j) tq[j] += Ji[j] * xi;
            }
        }
    }
    return status;
}

void gf_fast_many(const int *st, const double *cst, const double *cc, double *data,
                  double *work, const double *settings, double *out, double *chk,
                  int flags, int nt, const double *Gs, int gstride, const double *ws,
                  double *xs, double *stat) {
    gf_dims D;
    int i, c;
    double *E = data, *bE;
    dims_of(st, &D);
    bE = data + D.p * D.n;
    for (i = 0; i < nt; ++i) {
        int status;
        if (i == 0 || gstride) memcpy(E, Gs + (long)i * gstride, sizeof(double) * D.d * D.n);
        memcpy(bE, ws + (long)i * D.d, sizeof(double) * D.d);
        status = gf_fast_tick(st, cst, cc, data, work, settings, out, chk, flags);
        for (c = 0; c < D.n; ++c)
            xs[(long)i * D.n + c] = (status == 1 || status == 6) ? out[c] : NAN;
        stat[3 * i] = status;
        stat[3 * i + 1] = out[D.nv + D.p + 2 * D.mc + 1];
        stat[3 * i + 2] = (status == 1 || status == 6) ? chk[6] : HUGE_VAL;
    }
}
