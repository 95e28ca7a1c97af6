/* gforce: second-order-cone kernels shared by the force solvers (package data).
 *
 * Prepended to fast_solver.c and codegen_solver.c before they are compiled (see
 * gforce/forces/fast.py and codegen.py).  One second-order cone of size q, u = (u0, u1):
 * Nesterov-Todd scaling, its application, Jordan division and the longest step inside
 * the cone, written once for both interior points.  Pure functions of arrays: no
 * solver's workspace appears here. */
#include <math.h>

#ifndef GF_INLINE
#define GF_INLINE static inline __attribute__((always_inline))
#endif

GF_INLINE double soc_dot(const double *a, const double *b, const int n) {
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
}

/* NT scaling at interior (s, z): the scaling point wv (q), eta, lam = W z (q) and
 * lamdet = J-norm^2 of lam (= sn zn exactly); 0 if (s, z) is not interior */
GF_INLINE int soc_nt(const double *s, const double *z, const int q, double *wv, double *eta,
                     double *lam, double *lamdet) {
    int i;
    double s1 = sqrt(soc_dot(s + 1, s + 1, q - 1));
    double z1 = sqrt(soc_dot(z + 1, z + 1, q - 1));
    double sr = (s[0] - s1) * (s[0] + s1), zr = (z[0] - z1) * (z[0] + z1);
    double sn, zn, sz, g, c, s0, z0, f;
    if (!(sr > 0.0) || !(zr > 0.0) || !(s[0] > 0.0) || !(z[0] > 0.0)) return 0;
    sn = sqrt(sr);
    zn = sqrt(zr);
    sz = soc_dot(s, z, q) / (sn * zn);
    g = sqrt(0.5 * (1.0 + sz));
    wv[0] = (s[0] / sn + z[0] / zn) / (2.0 * g);
    for (i = 1; i < q; ++i) wv[i] = (s[i] / sn - z[i] / zn) / (2.0 * g);
    *eta = sqrt(sn / zn);
    c = sqrt(sn * zn);
    s0 = s[0] / sn;
    z0 = z[0] / zn;
    f = c / (s0 + z0 + 2.0 * g);
    lam[0] = g * c;
    for (i = 1; i < q; ++i) lam[i] = f * ((g + z0) * s[i] / sn + (g + s0) * z[i] / zn);
    *lamdet = sn * zn;
    return 1;
}

/* y = W v (inv = 0) or W^-1 v (inv = 1) at the scaling point wb, eta e */
GF_INLINE void soc_apply_w(const double *wb, double e, const double *v, double *y,
                           const int q, int inv) {
    double a = wb[0], qv = 0.0, v0 = v[0], c;
    int i;
    for (i = 1; i < q; ++i) qv += wb[i] * v[i];
    if (inv) {
        y[0] = (a * v0 - qv) / e;
        c = -v0 + qv / (1.0 + a);
        for (i = 1; i < q; ++i) y[i] = (v[i] + c * wb[i]) / e;
    } else {
        y[0] = e * (a * v0 + qv);
        c = v0 + qv / (1.0 + a);
        for (i = 1; i < q; ++i) y[i] = e * (v[i] + c * wb[i]);
    }
}

/* u = lam \ v (Jordan division), det the J-norm^2 of lam */
GF_INLINE void soc_jordan_div(const double *lam, double det, const double *v, double *u,
                              const int q) {
    int i;
    double l0 = lam[0], u0 = (l0 * v[0] - soc_dot(lam + 1, v + 1, q - 1)) / det;
    u[0] = u0;
    for (i = 1; i < q; ++i) u[i] = (v[i] - u0 * lam[i]) / l0;
}

/* the largest step t <= a with u + t d in the cone (u interior): the first positive root
 * of f(t) = qa t^2 + 2 qb t + qc (qc > 0) and u0 + t d0 >= 0; -1 if u is not interior */
GF_INLINE double soc_max_step(const double *u, const double *d, double a, const int q) {
    int i;
    double u1 = sqrt(soc_dot(u + 1, u + 1, q - 1));
    double qa = d[0] * d[0], qb = u[0] * d[0], qc = (u[0] - u1) * (u[0] + u1);
    double disc, rt, qq, t;
    for (i = 1; i < q; ++i) {
        qa -= d[i] * d[i];
        qb -= u[i] * d[i];
    }
    if (d[0] < 0.0) {
        t = -u[0] / d[0];
        if (t < a) a = t;
    }
    if (!(qc > 0.0)) return -1.0;
    if (qa == 0.0) {
        if (qb < 0.0) {
            t = -qc / (2.0 * qb);
            if (t < a) a = t;
        }
        return a;
    }
    disc = qb * qb - qa * qc;
    if (disc < 0.0) return a;
    rt = sqrt(disc);
    qq = (qb >= 0.0) ? -(qb + rt) : (-qb + rt);
    t = qq / qa;
    if (t > 0.0 && t < a) a = t;
    if (qq != 0.0) {
        t = qc / qq;
        if (t > 0.0 && t < a) a = t;
    }
    return a;
}
