/* The closed forms mu_t (eq. 4.12) and mu_w (eq. 4.13) of a stack of grasps, per grasp in C.
 *
 * Compiled at run time by gforce.quality._closed_kernel (ctypes; C99, libm only); the NumPy
 * path of gforce.quality.batched is the reference and serves every grasp flagged here.
 *
 * Per grasp i (G_i (d, n), J_i (n, m) row-major, J_h block-diagonal by finger with k equal
 * square p x p blocks at rows R[b, :], columns C[b, :]):
 *   mu_w = sqrt(lambda_min(A^{-1} G G^T A^{-T})) / max_b sigma_max(J_b)
 *   mu_t = lambda_max(B^T N N^T B)^{-1/2},  N = [G_b J_b^{-T}]_b  (G (J_h J_h^T)^{-1} G^T = N N^T)
 * Extreme eigenvalues: Householder tridiagonalisation (backward stable, like LAPACK's
 * dsytrd) and Laguerre's iteration on the LDL^T (Sturm) recurrence from above the largest
 * root, on each unreduced block (an off-diagonal below eps |S|_F splits the matrix);
 * lambda_min(S) = -lambda_max(-T).  flag[i] = 1 when a finger block is singular to working
 * precision (|det| <= 1e-13 max|J_b|^p), an iteration does not converge, or a value is not
 * positive and finite: the caller recomputes those grasps.
 *
 * Speed: grasps go GF_L (4) at a time, one per lane of a vector (GCC/clang vector
 * extensions; on x86-64 with GCC >= 12 one build carries AVX2 and SSE2 variants,
 * picked when the library is loaded), with both D x D problems and the finger blocks'
 * problems of a group iterated side by side (Laguerre on the three-term recurrence of
 * the scaled tridiagonal matrix: one division a step); a lane outside the generic case
 * (a split matrix, a singular block, no convergence) is redone by the scalar code above.
 * With check set the input checks ride along (the stacks are read once).
 * -DGF_NO_VEC builds the scalar code alone, -DGF_NO_CLONES the vectors for the compiler's
 * target only (the tests compare both with the default build).
 */
#include <math.h>
#include <float.h>
#include <stdlib.h>
#include <string.h>

#define GF_CK_ABI 2
#define GF_DMAX 8
#define GF_PMAX 8
#define GF_NMAX 128

int gf_ck_abi(void) { return GF_CK_ABI; }

/* S (p, p) row-major, overwritten; d (p), e2 (p - 1): diagonal, squared off-diagonal */
static void tridiag(int p, double *S, double *d, double *e2)
{
    double v[GF_DMAX], q[GF_DMAX], w[GF_DMAX];
    for (int k = 0; k < p - 2; ++k) {
        int m = p - k - 1;
        d[k] = S[k * p + k];
        double s2 = 0.0;
        for (int i = 0; i < m; ++i) {
            v[i] = S[(k + 1 + i) * p + k];
            s2 += v[i] * v[i];
        }
        e2[k] = s2;
        double x0 = v[0], nrm = sqrt(s2);
        v[0] += copysign(nrm, x0);
        double vv = 2.0 * nrm * (nrm + fabs(x0));
        double beta = vv > 0.0 ? 2.0 / vv : 0.0;
        double vq = 0.0;
        for (int i = 0; i < m; ++i) {
            const double *row = S + (k + 1 + i) * p + k + 1;
            double acc = 0.0;
            for (int j = 0; j < m; ++j) acc += row[j] * v[j];
            q[i] = beta * acc;
            vq += v[i] * q[i];
        }
        double h = 0.5 * beta * vq;
        for (int i = 0; i < m; ++i) w[i] = q[i] - h * v[i];
        for (int i = 0; i < m; ++i) {
            double *row = S + (k + 1 + i) * p + k + 1;
            for (int j = 0; j < m; ++j) row[j] -= v[i] * w[j] + w[i] * v[j];
        }
    }
    if (p >= 2) {
        d[p - 2] = S[(p - 2) * p + p - 2];
        e2[p - 2] = S[(p - 1) * p + p - 2] * S[(p - 1) * p + p - 2];
    }
    d[p - 1] = S[(p - 1) * p + p - 1];
}

/* lambda_max of the unreduced tridiagonal block d[0..n), e2[0..n-1), from x (above it) */
static double laguerre(int n, const double *d, const double *e2, double x, double floor_,
                       int *ok)
{
    const double tiny = DBL_MIN, tol = 4.0 * DBL_EPSILON;
    for (int it = 0; it < 60; ++it) {
        double q = d[0] - x;
        if (q == 0.0) q = -tiny;
        double iq = 1.0 / q;                    /* one division per step */
        double r = -iq, G = r, H = r * r, dq = -1.0, ddq = 0.0;
        for (int k = 1; k < n; ++k) {
            double eiq = e2[k - 1] * iq, r1 = dq * iq;
            ddq = eiq * (ddq - 2.0 * dq * r1) * iq;
            dq = eiq * r1 - 1.0;
            q = d[k] - x - eiq;
            if (q == 0.0) q = -tiny;
            iq = 1.0 / q;
            r = dq * iq;
            G += r;
            H += r * r - ddq * iq;
        }
        double disc = (n - 1.0) * (n * H - G * G);
        double s = n / (G + sqrt(disc > 0.0 ? disc : 0.0));
        if (!(G > 0.0) || !isfinite(s)) s = 0.0;
        x -= s;
        if (s <= tol * fabs(x) + floor_) return x;
    }
    *ok = 0;
    return x;
}

/* largest eigenvalue of tridiag(d, e2) (p), at most cap (PSD: |S|_F; -S: 0); splits e2 */
static double top_eig(int p, double *d, double *e2, double cap, int *ok)
{
    double scale = 0.0;
    for (int i = 0; i < p; ++i) scale += d[i] * d[i];
    for (int i = 0; i < p - 1; ++i) scale += 2.0 * e2[i];
    scale = sqrt(scale);
    double thr = DBL_EPSILON * scale;
    thr *= thr;
    double best = -INFINITY;
    int s = 0;
    for (int t = 1; t <= p; ++t) {
        if (t < p && e2[t - 1] > thr) continue;
        int n = t - s;                         /* the unreduced block [s, t) */
        double val;
        if (n == 1) {
            val = d[s];
        } else {
            double x0 = -INFINITY;
            for (int i = s; i < t; ++i) {
                double rad = 0.0;
                if (i > s) rad += sqrt(e2[i - 1]);
                if (i < t - 1) rad += sqrt(e2[i]);
                if (d[i] + rad > x0) x0 = d[i] + rad;
            }
            if (x0 > cap) x0 = cap;
            val = laguerre(n, d + s, e2 + s, x0, 4.0 * DBL_EPSILON * scale, ok);
        }
        if (val > best) best = val;
        s = t;
    }
    return best;
}

/* largest eigenvalue of a symmetric 3 x 3 matrix: the trigonometric solution of its
   characteristic cubic (absolute error ~ eps |A|, as gforce.quality.batched._sym3_max) */
static double sym3_max(const double *A)
{
    double a11 = A[0], a22 = A[4], a33 = A[8], a12 = A[1], a13 = A[2], a23 = A[5];
    double q = (a11 + a22 + a33) / 3.0;
    double b11 = a11 - q, b22 = a22 - q, b33 = a33 - q;
    double p1 = a12 * a12 + a13 * a13 + a23 * a23;
    double p = sqrt((b11 * b11 + b22 * b22 + b33 * b33 + 2.0 * p1) / 6.0);
    if (!(p > 0.0)) return q;
    double det = b11 * (b22 * b33 - a23 * a23) - a12 * (a12 * b33 - a23 * a13)
        + a13 * (a12 * a23 - b22 * a13);
    double r = det / (2.0 * p * p * p);
    r = r > 1.0 ? 1.0 : (r < -1.0 ? -1.0 : r);
    return q + 2.0 * p * cos(acos(r) / 3.0);
}

/* extreme eigenvalue of M M^T, M (p, q) row-major (largest if sign > 0, else smallest) */
static double gram_extreme(int p, int q, const double *M, int sign, int *ok)
{
    double S[GF_DMAX * GF_DMAX], d[GF_DMAX], e2[GF_DMAX];
    for (int i = 0; i < p; ++i)
        for (int j = i; j < p; ++j) {
            double acc = 0.0;
            for (int c = 0; c < q; ++c) acc += M[i * q + c] * M[j * q + c];
            S[i * p + j] = S[j * p + i] = acc;
        }
    if (p == 1) return S[0];
    if (sign > 0 && p == 2) {
        double h = 0.5 * (S[0] + S[3]), g = 0.5 * (S[0] - S[3]);
        return h + sqrt(g * g + S[1] * S[1]);
    }
    if (sign > 0 && p == 3) return sym3_max(S);
    tridiag(p, S, d, e2);
    if (sign > 0) {
        double cap = 0.0;
        for (int i = 0; i < p; ++i) cap += d[i] * d[i];
        for (int i = 0; i < p - 1; ++i) cap += 2.0 * e2[i];
        return top_eig(p, d, e2, sqrt(cap), ok);
    }
    for (int i = 0; i < p; ++i) d[i] = -d[i];
    return -top_eig(p, d, e2, 0.0, ok);
}

/* inverse (p, p) of J (p, p) by Gauss-Jordan with partial pivoting; 0 if singular to
   working precision (|det| <= 1e-13 max|J|^p) */
static int invert(int p, const double *J, double *inv)
{
    if (p == 3) {                                /* the adjugate */
        double a = J[0], b = J[1], c = J[2], d = J[3], e = J[4], f = J[5];
        double g = J[6], h = J[7], i = J[8];
        double A = e * i - f * h, B = f * g - d * i, Cc = d * h - e * g;
        double det = a * A + b * B + c * Cc, jmax = 0.0;
        for (int t = 0; t < 9; ++t)
            if (fabs(J[t]) > jmax) jmax = fabs(J[t]);
        if (!(fabs(det) > 1e-13 * jmax * jmax * jmax)) return 0;
        double id = 1.0 / det;
        inv[0] = A * id; inv[1] = (c * h - b * i) * id; inv[2] = (b * f - c * e) * id;
        inv[3] = B * id; inv[4] = (a * i - c * g) * id; inv[5] = (c * d - a * f) * id;
        inv[6] = Cc * id; inv[7] = (b * g - a * h) * id; inv[8] = (a * e - b * d) * id;
        return 1;
    }
    double a[GF_PMAX * 2 * GF_PMAX];
    double jmax = 0.0, det = 1.0;
    int w = 2 * p;
    for (int i = 0; i < p; ++i)
        for (int j = 0; j < p; ++j) {
            double x = J[i * p + j];
            a[i * w + j] = x;
            a[i * w + p + j] = i == j ? 1.0 : 0.0;
            if (fabs(x) > jmax) jmax = fabs(x);
        }
    for (int c = 0; c < p; ++c) {
        int piv = c;
        for (int r = c + 1; r < p; ++r)
            if (fabs(a[r * w + c]) > fabs(a[piv * w + c])) piv = r;
        if (piv != c) {
            for (int j = 0; j < w; ++j) {
                double t = a[c * w + j];
                a[c * w + j] = a[piv * w + j];
                a[piv * w + j] = t;
            }
            det = -det;
        }
        double pv = a[c * w + c];
        det *= pv;
        if (pv == 0.0) return 0;
        double ip = 1.0 / pv;
        for (int j = 0; j < w; ++j) a[c * w + j] *= ip;
        for (int r = 0; r < p; ++r) {
            if (r == c) continue;
            double f = a[r * w + c];
            if (f != 0.0)
                for (int j = 0; j < w; ++j) a[r * w + j] -= f * a[c * w + j];
        }
    }
    double jp = 1.0;
    for (int i = 0; i < p; ++i) jp *= jmax;
    if (!(fabs(det) > 1e-13 * jp)) return 0;
    for (int i = 0; i < p; ++i)
        for (int j = 0; j < p; ++j) inv[i * p + j] = a[i * w + p + j];
    return 1;
}

/* M (d, q) = A X for a task matrix A (d, d) (row scalings if it is diagonal) */
static void task_rows(int d, int q, const double *A, int diag, const double *X, double *M)
{
    if (diag) {
        for (int a = 0; a < d; ++a)
            for (int c = 0; c < q; ++c) M[a * q + c] = A[a * d + a] * X[a * q + c];
        return;
    }
    for (int a = 0; a < d; ++a)
        for (int c = 0; c < q; ++c) {
            double acc = 0.0;
            for (int s = 0; s < d; ++s) acc += A[a * d + s] * X[s * q + c];
            M[a * q + c] = acc;
        }
}


/* mu_t (into *mt if Bt) and mu_w (into *mw if Aw) of one grasp, g (d, n), jh (n, m)
   row-major; 0 if it is flagged (a singular finger block, no convergence, a value not
   positive and finite) */
static int closed_one(int d, int n, int m, const double *g, const double *jh, int k, int p,
                      const int *R, const int *C, const double *Aw, int aw_diag,
                      const double *Bt, int bt_diag, double *mt, double *mw)
{
    int ok = 1, kp = k * p;
    double M[GF_DMAX * GF_NMAX], Nb[GF_DMAX * GF_NMAX];
    double Jb[GF_PMAX * GF_PMAX], inv[GF_PMAX * GF_PMAX];
    if (Aw) {
        task_rows(d, n, Aw, aw_diag, g, M);
        double lam = gram_extreme(d, n, M, -1, &ok);
        double s2 = 0.0;
        for (int b = 0; b < k; ++b) {
            /* sigma_max^2(J_b) = lambda_max(J_b^T J_b): the Gram of J_b^T's rows */
            for (int r = 0; r < p; ++r)
                for (int c = 0; c < p; ++c)
                    Jb[c * p + r] = jh[R[b * p + r] * m + C[b * p + c]];
            double sb = gram_extreme(p, p, Jb, 1, &ok);
            if (sb > s2) s2 = sb;
        }
        if (!(s2 > 0.0) || !isfinite(s2) || !isfinite(lam)) ok = 0;
        else *mw = sqrt(lam > 0.0 ? lam : 0.0) / sqrt(s2);
    }
    if (Bt && ok) {
        for (int b = 0; b < k && ok; ++b) {
            for (int r = 0; r < p; ++r)
                for (int c = 0; c < p; ++c)
                    Jb[r * p + c] = jh[R[b * p + r] * m + C[b * p + c]];
            if (!invert(p, Jb, inv)) { ok = 0; break; }
            for (int j = 0; j < d; ++j)           /* N_b = G_b J_b^{-T} */
                for (int r = 0; r < p; ++r) {
                    double acc = 0.0;
                    for (int s = 0; s < p; ++s) acc += g[j * n + R[b * p + s]] * inv[r * p + s];
                    Nb[j * kp + b * p + r] = acc;
                }
        }
        if (ok) {
            task_rows(d, kp, Bt, bt_diag, Nb, M);
            double lam = gram_extreme(d, kp, M, 1, &ok);
            if (!(lam > 0.0) || !isfinite(lam)) ok = 0;
            else *mt = 1.0 / sqrt(lam);
        }
    }
    return ok;
}

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__aarch64__)) && !defined(GF_NO_VEC)
/* ---- the same on GF_L grasps at a time, one per lane of a vector (GCC/clang vector
   extensions; lowered to whatever SIMD the target has).  Only the generic case: a lane
   with a split tridiagonal matrix (an off-diagonal below eps |S|_F), a singular finger
   block, no convergence or a value not positive and finite is recomputed by closed_one. */
#define GF_VEC 1
#pragma GCC diagnostic ignored "-Wpsabi"   /* vectors in static functions only */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 12 \
    && defined(__GLIBC__) && !defined(GF_NO_CLONES)      /* (ifunc) */
/* one build for any x86-64: the loader picks the AVX2 or the SSE2 variant (AVX-512 gains
   3-7 % on four lanes, not worth a third of the compile time) */
#define GF_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#endif
#define GF_L 4
#define GF_VNMAX 48   /* joints and contact forces of the vector path, at most */
#define GF_NPROB (GF_VNMAX / 2)   /* eigenvalue problems solved side by side, at most */
typedef double vd __attribute__((vector_size(8 * GF_L)));
typedef long long vi __attribute__((vector_size(8 * GF_L)));
#define GF_INL static inline __attribute__((always_inline))

GF_INL vd vsel(vi msk, vd a, vd b) { return (vd)(((vi)a & msk) | ((vi)b & ~msk)); }
GF_INL vd vabs(vd x) { return (vd)((vi)x & (0x7fffffffffffffffLL + (vi){0})); }
GF_INL vd vsign(vd mag, vd s)              /* copysign */
{
    vi sb = (vi)s & ((vi){0} + (-0x7fffffffffffffffLL - 1));
    return (vd)(((vi)vabs(mag)) | sb);
}
GF_INL vd vsqrt(vd x)
{
    vd r;
    for (int l = 0; l < GF_L; ++l) r[l] = sqrt(x[l]);
    return r;
}
GF_INL int vany(vi msk)
{
    long long a = 0;
    for (int l = 0; l < GF_L; ++l) a |= msk[l];
    return a != 0;
}
/* index of the lower triangle of a symmetric D x D matrix stored row-major in full */
#define LT(i, j, D) ((i) >= (j) ? (i) * (D) + (j) : (j) * (D) + (i))

/* Householder tridiagonalisation (as tridiag) of D x D lanes, lower triangle used;
   d (D), e2 (D - 1), e = |off-diagonal| */
GF_INL void vtridiag(const int D, vd *S, vd *d, vd *e2, vd *e)
{
    vd v[GF_DMAX], q[GF_DMAX], w[GF_DMAX];
    for (int k = 0; k < D - 2; ++k) {
        const int m = D - k - 1;
        d[k] = S[k * D + k];
        vd s2 = (vd){0};
        for (int i = 0; i < m; ++i) {
            v[i] = S[(k + 1 + i) * D + k];
            s2 += v[i] * v[i];
        }
        e2[k] = s2;
        vd x0 = v[0], nrm = vsqrt(s2);
        e[k] = nrm;
        v[0] += vsign(nrm, x0);
        vd vv = 2.0 * nrm * (nrm + vabs(x0));
        vd beta = vsel(vv > 0.0, 2.0 / vv, (vd){0});
        vd vq = (vd){0};
        for (int i = 0; i < m; ++i) {
            vd acc = (vd){0};
            for (int j = 0; j < m; ++j) acc += S[LT(k + 1 + i, k + 1 + j, D)] * v[j];
            q[i] = beta * acc;
            vq += v[i] * q[i];
        }
        vd h = 0.5 * beta * vq;
        for (int i = 0; i < m; ++i) w[i] = q[i] - h * v[i];
        for (int i = 0; i < m; ++i)
            for (int j = 0; j <= i; ++j)
                S[(k + 1 + i) * D + k + 1 + j] -= v[i] * w[j] + w[i] * v[j];
    }
    d[D - 2] = S[(D - 2) * D + D - 2];
    vd t = S[(D - 1) * D + D - 2];
    e2[D - 2] = t * t;
    e[D - 2] = vabs(t);
    d[D - 1] = S[(D - 1) * D + D - 1];
}

/* Laguerre's iteration (as laguerre) on np problems of order n at once, lane by lane (a
   lane stops where it converges; the problems' steps interleave), each from x[j] above
   its largest root; bad |= no convergence.  f(x) = det(T - x I) by the three-term
   recurrence f_j = (d_{j-1} - x) f_{j-1} - e2_{j-2} f_{j-2} and its derivatives (no
   division on the way: one per step); G = f'/f = sum 1/(x - lambda_i), H = G^2 - f''/f.
   T is scaled (vprep) to |T|_F in [1, 2), where f can neither overflow nor underflow
   short of a root. */
GF_INL void vlaguerre(int np, const int n, const vd *d, const vd *e2, vd *x,
                      const vd *floor_, vi *bad)
{
    const double tol = 4.0 * DBL_EPSILON;
    vi act[GF_NPROB];
    for (int j = 0; j < np; ++j) act[j] = (vi){0} - 1;
    for (int it = 0; it < 60; ++it) {
        vi any = (vi){0};
        for (int j = 0; j < np; ++j) {
            const vd *dj = d + j * n, *ej = e2 + j * (n - 1);
            vd xj = x[j];
            vd f0 = (vd){0} + 1.0, f1 = dj[0] - xj, g0 = (vd){0}, g1 = (vd){0} - 1.0;
            vd h0 = (vd){0}, h1 = (vd){0};
            for (int k = 1; k < n; ++k) {
                vd a = dj[k] - xj, b = ej[k - 1];
                vd f2 = a * f1 - b * f0;
                vd g2 = a * g1 - f1 - b * g0;
                vd h2 = a * h1 - 2.0 * g1 - b * h0;
                f0 = f1; f1 = f2; g0 = g1; g1 = g2; h0 = h1; h1 = h2;
            }
            vd iv = 1.0 / f1;
            vd G = g1 * iv;
            vd H = G * G - h1 * iv;
            vd disc = (n - 1.0) * ((double)n * H - G * G);
            disc = vsel(disc > 0.0, disc, (vd){0});
            vd st = (double)n / (G + vsqrt(disc));
            st = vsel((G > 0.0) & (vabs(st) <= DBL_MAX) & act[j], st, (vd){0});
            xj -= st;
            x[j] = xj;
            act[j] &= ~(st <= tol * vabs(xj) + floor_[j]);
            any |= act[j];
        }
        if (!vany(any)) return;
    }
    for (int j = 0; j < np; ++j) *bad |= act[j];
}

/* The extreme eigenvalue problem of the D x D Gram lanes S (overwritten) for vlaguerre:
   the largest eigenvalue if sign > 0 (at most |S|_F), else minus the smallest (of -S, at
   most 0), as gram_extreme.  Writes the scaled tridiagonal d (D), e2 (D - 1), start x,
   floor, and returns the power of two c that scaled it (the root is x / c); bad |= a
   split (an off-diagonal below eps |S|_F: closed_one treats those) or |S|_F out of
   [2^-1000, 2^1000]. */
GF_INL vd vprep(const int D, vd *S, int sign, vd *d, vd *e2, vd *x, vd *floor_, vi *bad)
{
    vd e[GF_DMAX];
    vtridiag(D, S, d, e2, e);
    vd scale = (vd){0};
    for (int i = 0; i < D; ++i) scale += d[i] * d[i];
    for (int i = 0; i < D - 1; ++i) scale += 2.0 * e2[i];
    scale = vsqrt(scale);
    vd thr = DBL_EPSILON * scale;
    thr *= thr;
    for (int i = 0; i < D - 1; ++i) *bad |= e2[i] <= thr;
    *bad |= ~(scale >= 0x1p-1000) | ~(scale <= 0x1p1000);
    if (sign < 0)
        for (int i = 0; i < D; ++i) d[i] = -d[i];
    vd x0 = d[0] + e[0];
    for (int i = 1; i < D; ++i) {
        vd g = d[i] + e[i - 1] + (i < D - 1 ? e[i] : (vd){0});
        x0 = vsel(g > x0, g, x0);
    }
    vd cap = sign > 0 ? scale : (vd){0};
    x0 = vsel(x0 > cap, cap, x0);
    /* c = 2^-E for scale = m 2^E, m in [1, 2): exact, from the exponent bits */
    vi eb = (vi)scale & ((vi){0} + 0x7ff0000000000000LL);
    vd c = (vd)(((vi){0} + 0x7fe0000000000000LL) - eb);
    c = vsel(*bad, (vd){0} + 1.0, c);
    for (int i = 0; i < D; ++i) d[i] *= c;
    for (int i = 0; i < D - 1; ++i) e2[i] *= c * c;
    *x = x0 * c;
    *floor_ = 4.0 * DBL_EPSILON * scale * c;
    return c;
}

/* M (D, q) = A X for lanes, A (D, D) a fixed task matrix (row scalings if diagonal) */
GF_INL void vtask_rows(const int D, int q, const double *A, int diag, const vd *X, vd *M)
{
    for (int a = 0; a < D; ++a)
        for (int c = 0; c < q; ++c) {
            if (diag) {
                M[a * q + c] = A[a * D + a] * X[a * q + c];
                continue;
            }
            vd acc = (vd){0};
            for (int s = 0; s < D; ++s) acc += A[a * D + s] * X[s * q + c];
            M[a * q + c] = acc;
        }
}

/* S (D, D) (lower triangle) = M M^T for lanes, M (D, q) */
GF_INL void vgram(const int D, int q, const vd *M, vd *S)
{
    for (int i = 0; i < D; ++i)
        for (int j = 0; j <= i; ++j) {
            vd acc = (vd){0};
            for (int c = 0; c < q; ++c) acc += M[i * q + c] * M[j * q + c];
            S[i * D + j] = acc;
        }
}

/* GF_L grasps from g0 (stride gs) and jh0 (stride js): mu_t, mu_w into mt, mw (GF_L each,
   NULL if not asked); returns the lanes to recompute as a bit mask */
GF_INL int vclosed(const int D, const int P, int n, int m, const double *g0, long gs,
                   const double *jh0, long js, int k, const int *R, const int *C,
                   const double *Aw, int aw_diag, const double *Bt, int bt_diag,
                   double *mt, double *mw)
{
    vd Gv[GF_DMAX * GF_VNMAX], M[GF_DMAX * GF_VNMAX], Nb[GF_DMAX * GF_VNMAX];
    vd S[GF_DMAX * GF_DMAX], Jv[3 * GF_VNMAX];
    const int kp = k * P;
    vi bad = (vi){0};
    for (int e = 0; e < D * n; ++e) {           /* batch-last copies of G and the blocks */
        vd v;                                     /* (built in a register: one store) */
        for (int l = 0; l < GF_L; ++l) v[l] = g0[l * gs + e];
        Gv[e] = v;
    }
    for (int b = 0; b < k; ++b)
        for (int r = 0; r < P; ++r)
            for (int c = 0; c < P; ++c) {
                long off = (long)R[b * P + r] * m + C[b * P + c];
                vd v;
                for (int l = 0; l < GF_L; ++l) v[l] = jh0[l * js + off];
                Jv[(b * P + r) * P + c] = v;
            }
    vd lw = (vd){0}, s2 = (vd){0}, lt = (vd){0};
    vd d6[2 * GF_DMAX], e6[2 * GF_DMAX], x6[2], f6[2], c6[2];
    int np = 0;
    if (Aw) {                                     /* lambda_min(A^{-1} G G^T A^{-T}) */
        vtask_rows(D, n, Aw, aw_diag, Gv, M);
        vgram(D, n, M, S);
        c6[np] = vprep(D, S, -1, d6, e6, x6, f6, &bad);
        ++np;
        if (P == 2) {
            for (int b = 0; b < k; ++b) {         /* sigma_max^2(J_b) = lambda_max(J_b^T J_b) */
                const vd *J = Jv + b * 4;
                vd a11 = J[0] * J[0] + J[2] * J[2], a22 = J[1] * J[1] + J[3] * J[3];
                vd a12 = J[0] * J[1] + J[2] * J[3];
                vd h = 0.5 * (a11 + a22), gg = 0.5 * (a11 - a22);
                vd sb = h + vsqrt(gg * gg + a12 * a12);
                s2 = vsel(sb > s2, sb, s2);
            }
        } else {
            vd d3[GF_NPROB * 3], e3[GF_NPROB * 2], x3[GF_NPROB], f3[GF_NPROB], c3[GF_NPROB];
            for (int b = 0; b < k; ++b) {
                const vd *J = Jv + b * 9;
                vd A[9];
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j <= i; ++j)
                        A[i * 3 + j] = J[i] * J[j] + J[3 + i] * J[3 + j] + J[6 + i] * J[6 + j];
                c3[b] = vprep(3, A, 1, d3 + 3 * b, e3 + 2 * b, x3 + b, f3 + b, &bad);
            }
            vlaguerre(k, 3, d3, e3, x3, f3, &bad);
            for (int b = 0; b < k; ++b) {
                vd sb = x3[b] / c3[b];
                s2 = vsel(sb > s2, sb, s2);
            }
        }
    }
    if (Bt) {                                     /* lambda_max(B^T N N^T B) */
        for (int b = 0; b < k; ++b) {
            const vd *J = Jv + b * P * P;
            vd inv[9], det, jmax = vabs(J[0]);
            for (int t = 1; t < P * P; ++t) jmax = vsel(vabs(J[t]) > jmax, vabs(J[t]), jmax);
            if (P == 2) {
                det = J[0] * J[3] - J[1] * J[2];
                inv[0] = J[3]; inv[1] = -J[1]; inv[2] = -J[2]; inv[3] = J[0];
                jmax = jmax * jmax;
            } else {
                vd a = J[0], bb = J[1], c = J[2], dd = J[3], e = J[4], f = J[5];
                vd g = J[6], h = J[7], i = J[8];
                inv[0] = e * i - f * h; inv[3] = f * g - dd * i; inv[6] = dd * h - e * g;
                det = a * inv[0] + bb * inv[3] + c * inv[6];
                inv[1] = c * h - bb * i; inv[4] = a * i - c * g; inv[7] = bb * g - a * h;
                inv[2] = bb * f - c * e; inv[5] = c * dd - a * f; inv[8] = a * e - bb * dd;
                jmax = jmax * jmax * jmax;
            }
            bad |= ~(vabs(det) > 1e-13 * jmax);   /* singular to working precision */
            vd id = 1.0 / det;
            for (int t = 0; t < P * P; ++t) inv[t] *= id;
            for (int j = 0; j < D; ++j)           /* N_b = G_b J_b^{-T} */
                for (int r = 0; r < P; ++r) {
                    vd acc = (vd){0};
                    for (int s = 0; s < P; ++s) acc += Gv[j * n + R[b * P + s]] * inv[r * P + s];
                    Nb[j * kp + b * P + r] = acc;
                }
        }
        vtask_rows(D, kp, Bt, bt_diag, Nb, M);
        vgram(D, kp, M, S);
        c6[np] = vprep(D, S, 1, d6 + np * D, e6 + np * (D - 1), x6 + np, f6 + np, &bad);
        ++np;
    }
    vlaguerre(np, D, d6, e6, x6, f6, &bad);       /* both D x D problems side by side */
    if (Aw) {
        lw = -x6[0] / c6[0];
        bad |= ~(s2 > 0.0) | ~(s2 <= DBL_MAX) | ~(vabs(lw) <= DBL_MAX);
    }
    if (Bt) {
        lt = x6[np - 1] / c6[np - 1];
        bad |= ~(lt > 0.0) | ~(lt <= DBL_MAX);
    }
    int mask = 0;
    for (int l = 0; l < GF_L; ++l) {
        if (bad[l]) { mask |= 1 << l; continue; }
        if (mw) mw[l] = sqrt(lw[l] > 0.0 ? lw[l] : 0.0) / sqrt(s2[l]);
        if (mt) mt[l] = 1.0 / sqrt(lt[l]);
    }
    return mask;
}
#endif

/* sum |x_e| w_e over x (len): 0 iff every x_e with w_e = 1 is zero and every x_e is
   finite (inf * 0 is NaN); the input check of the kernel's callers (w = 0: any finite) */
static double scan(int len, const double *x, const double *w)
{
    double a = 0.0;
    int e = 0;
#ifdef GF_VEC
    vd acc = (vd){0};
    for (; e + GF_L <= len; e += GF_L) {
        vd xv, wv;
        memcpy(&xv, x + e, sizeof xv);
        memcpy(&wv, w + e, sizeof wv);
        acc += vabs(xv) * wv;
    }
    for (int l = 0; l < GF_L; ++l) a += acc[l];
#endif
    for (; e < len; ++e) a += fabs(x[e]) * w[e];
    return a;
}

#ifndef GF_CLONES
#define GF_CLONES
#endif

/* mu_t (if Bt) and mu_w (if Aw) of N grasps; G (N, d, n), J (N, n, m); R, C (k, p);
   Aw = A^{-1} of the wrench task, Bt = B^T of the twist task (d, d) row-major or NULL.
   check != 0: every entry of G and J must be finite and J zero outside the blocks,
   else nothing is computed and -2 returned (the caller validates the input its way).
   Returns the number of flagged grasps, -1 if a dimension exceeds the kernel's, -3 if
   out of memory. */
GF_CLONES
int gf_closed_forms(int N, int d, int n, int m, const double *G, const double *J,
                    int k, int p, const int *R, const int *C, const double *Aw,
                    const double *Bt, double *mt, double *mw, signed char *flag, int check)
{
    if (d < 1 || d > GF_DMAX || p < 1 || p > GF_PMAX || n > GF_NMAX || k * p > GF_NMAX)
        return -1;
    int aw_diag = 1, bt_diag = 1;                /* diagonal tasks scale rows instead */
    for (int a = 0; a < d; ++a)
        for (int c = 0; c < d; ++c)
            if (a != c) {
                if (Aw && Aw[a * d + c] != 0.0) aw_diag = 0;
                if (Bt && Bt[a * d + c] != 0.0) bt_diag = 0;
            }
    long gs = (long)d * n, js = (long)n * m;
    double *w = NULL;
    if (check) {                                 /* 1 outside the blocks, 0 inside */
        w = malloc(sizeof(double) * (size_t)(js > gs ? js : gs));
        if (!w) return -3;
        for (long e = 0; e < js; ++e) w[e] = 1.0;
        for (int b = 0; b < k; ++b)
            for (int r = 0; r < p; ++r)
                for (int c = 0; c < p; ++c) w[(long)R[b * p + r] * m + C[b * p + c]] = 0.0;
    }
    double *wz = NULL;                           /* zeros: finiteness of G */
    if (check) {
        wz = calloc((size_t)gs, sizeof(double));
        if (!wz) { free(w); return -3; }
    }
    int nf = 0, i = 0;
#ifdef GF_VEC
    /* the vector path for spatial grasps with 3-dimensional contacts (point contacts with
       friction) and planar ones with 2-dimensional contacts (one instance each: the
       compile time); any other shape goes grasp by grasp */
    int vec = ((d == 6 && p == 3) || (d == 3 && p == 2)) && k * p <= GF_VNMAX
        && n <= GF_VNMAX;
    for (; vec && i + GF_L <= N; i += GF_L) {
        const double *g = G + i * gs, *jh = J + i * js;
        if (check) {
            double acc = 0.0;
            for (int l = 0; l < GF_L; ++l)
                acc += scan((int)gs, g + l * gs, wz) + scan((int)js, jh + l * js, w);
            if (acc != 0.0) { nf = -2; break; }
        }
        int mask;
        double *pt = mt ? mt + i : NULL, *pw = mw ? mw + i : NULL;
        if (d == 6)
            mask = vclosed(6, 3, n, m, g, gs, jh, js, k, R, C, Aw, aw_diag, Bt, bt_diag, pt, pw);
        else
            mask = vclosed(3, 2, n, m, g, gs, jh, js, k, R, C, Aw, aw_diag, Bt, bt_diag, pt, pw);
        for (int l = 0; l < GF_L; ++l) {
            int ok = 1;
            if (mask >> l & 1)
                ok = closed_one(d, n, m, g + l * gs, jh + l * js, k, p, R, C, Aw, aw_diag,
                                Bt, bt_diag, pt ? pt + l : NULL, pw ? pw + l : NULL);
            flag[i + l] = (signed char)(!ok);
            nf += !ok;
        }
    }
#endif
    for (; nf >= 0 && i < N; ++i) {
        const double *g = G + i * gs, *jh = J + i * js;
        if (check && scan((int)gs, g, wz) + scan((int)js, jh, w) != 0.0) { nf = -2; break; }
        double t = 0.0, u = 0.0;
        int ok = closed_one(d, n, m, g, jh, k, p, R, C, Aw, aw_diag, Bt, bt_diag, &t, &u);
        if (ok && mt) mt[i] = t;
        if (ok && mw) mw[i] = u;
        flag[i] = (signed char)(!ok);
        nf += !ok;
    }
    free(w);
    free(wz);
    return nf;
}
