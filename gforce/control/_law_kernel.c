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
