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
 */
#include <math.h>
#include <float.h>

#define GF_CK_ABI 1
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

/* mu_t (if Bt) and mu_w (if Aw) of N grasps; G (N, d, n), J (N, n, m); R, C (k, p);
   Aw = A^{-1} of the wrench task, Bt = B^T of the twist task (d, d) row-major or NULL.
   Returns the number of flagged grasps, or -1 if a dimension exceeds the kernel's. */
int gf_closed_forms(int N, int d, int n, int m, const double *G, const double *J,
                    int k, int p, const int *R, const int *C, const double *Aw,
                    const double *Bt, double *mt, double *mw, signed char *flag)
{
    if (d < 1 || d > GF_DMAX || p < 1 || p > GF_PMAX || n > GF_NMAX || k * p > GF_NMAX)
        return -1;
    int nf = 0;
    int kp = k * p;
    int aw_diag = 1, bt_diag = 1;                /* diagonal tasks scale rows instead */
    for (int a = 0; a < d; ++a)
        for (int c = 0; c < d; ++c)
            if (a != c) {
                if (Aw && Aw[a * d + c] != 0.0) aw_diag = 0;
                if (Bt && Bt[a * d + c] != 0.0) bt_diag = 0;
            }
    for (int i = 0; i < N; ++i) {
        const double *g = G + (long)i * d * n, *jh = J + (long)i * n * m;
        int ok = 1;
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
            else mw[i] = sqrt(lam > 0.0 ? lam : 0.0) / sqrt(s2);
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
                else mt[i] = 1.0 / sqrt(lam);
            }
        }
        flag[i] = (signed char)(!ok);
        nf += !ok;
    }
    return nf;
}
