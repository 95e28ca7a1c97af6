/* gforce.sim plant kernel (see gforce/sim/kernel.py) */
#include <math.h>
#include <string.h>
#define LMAX 16
#define KMAX 8
#define MMAX (LMAX * KMAX)
#define NCMAX (3 * KMAX)
#define SMAX 4
#define JSTRIDE 28

int gfp_abi(void) { return 1; }

typedef struct {
    int k, m, planar, d, pd, nc;
    const int *nj, *jo, *osel, *rev;
    const double *grav, *Mo, *Moinv, *Io, *poc, *Roc, *tip, *J;
    double omega, mass;
} Plant;

/* ip: k, m, planar, d, nj[k], jo[k], osel[d], rev[m]
   dp: grav[3], omega, mass, Io[9], Mo[d*d], Moinv[d*d], poc[3k], Roc[9k], tip[3k],
       per joint (28): twist[6] (palm, at home), Rc[9], pc[3] (CoM frame, palm, at home),
       mass, Ic[9] (about the CoM, CoM-frame axes) */
static int parse(const int *ip, const double *dp, Plant *P) {
    P->k = ip[0]; P->m = ip[1]; P->planar = ip[2]; P->d = ip[3];
    if (P->k < 1 || P->k > KMAX || P->m > MMAX) return 4;
    P->pd = P->planar ? 2 : 3; P->nc = P->pd * P->k;
    P->nj = ip + 4; P->jo = ip + 4 + P->k; P->osel = ip + 4 + 2 * P->k; P->rev = P->osel + P->d;
    for (int i = 0; i < P->k; i++) if (P->nj[i] < 1 || P->nj[i] > LMAX) return 4;
    int d = P->d, k = P->k;
    P->grav = dp; P->omega = dp[3]; P->mass = dp[4]; P->Io = dp + 5;
    P->Mo = dp + 14; P->Moinv = P->Mo + d * d; P->poc = P->Moinv + d * d;
    P->Roc = P->poc + 3 * k; P->tip = P->Roc + 9 * k; P->J = P->tip + 3 * k;
    return 0;
}

static void cross3(const double *a, const double *b, double *o) {
    double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0]; o[0] = x; o[1] = y;
}
static void mv3(const double *R, const double *x, double *o) {     /* o = R x */
    double a = R[0] * x[0] + R[1] * x[1] + R[2] * x[2];
    double b = R[3] * x[0] + R[4] * x[1] + R[5] * x[2];
    o[2] = R[6] * x[0] + R[7] * x[1] + R[8] * x[2]; o[0] = a; o[1] = b;
}
static void mtv3(const double *R, const double *x, double *o) {    /* o = R^T x */
    double a = R[0] * x[0] + R[3] * x[1] + R[6] * x[2];
    double b = R[1] * x[0] + R[4] * x[1] + R[7] * x[2];
    o[2] = R[2] * x[0] + R[5] * x[1] + R[8] * x[2]; o[0] = a; o[1] = b;
}
static void mm3(const double *A, const double *B, double *C) {     /* C = A B */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            C[3*i+j] = A[3*i] * B[j] + A[3*i+1] * B[3+j] + A[3*i+2] * B[6+j];
}
static void hat3(const double *w, double *W) {
    W[0] = 0.0; W[1] = -w[2]; W[2] = w[1];
    W[3] = w[2]; W[4] = 0.0; W[5] = -w[0];
    W[6] = -w[1]; W[7] = w[0]; W[8] = 0.0;
}
static void ad6(const double *X, const double *Y, double *o) {     /* [X, Y] = ad_X Y */
    double a[3], b[3], c[3];
    cross3(X + 3, Y, a); cross3(X, Y + 3, b); cross3(X + 3, Y + 3, c);
    o[0] = a[0] + b[0]; o[1] = a[1] + b[1]; o[2] = a[2] + b[2];
    o[3] = c[0]; o[4] = c[1]; o[5] = c[2];
}
static double dot6(const double *a, const double *b) {
    return a[0]*b[0] + a[1]*b[1] + a[2]*b[2] + a[3]*b[3] + a[4]*b[4] + a[5]*b[5];
}
/* spatial inertia in palm coordinates applied to a twist: G V with
   G = [[m I, -m C], [m C, Ic' - m C C]], C = hat(c), Ic' = R Ic R^T */
static void inertia_apply(double m, const double *c, const double *Icp, const double *V,
                          double *o) {
    double cw[3], f[3], cf[3], Iw[3];
    cross3(c, V + 3, cw);
    for (int a = 0; a < 3; a++) f[a] = m * (V[a] - cw[a]);      /* m (v - c x w) */
    cross3(c, f, cf);
    mv3(Icp, V + 3, Iw);
    for (int a = 0; a < 3; a++) { o[a] = f[a]; o[3+a] = Iw[a] + cf[a]; }
}

/* lower Cholesky factor in place (row major n x n); 1 if not positive definite */
static int cholesky(double *A, int n) {
    for (int j = 0; j < n; j++) {
        double s = A[j*n+j];
        for (int l = 0; l < j; l++) s -= A[j*n+l] * A[j*n+l];
        if (!(s > 0.0)) return 1;
        double r = sqrt(s);
        A[j*n+j] = r;
        for (int i = j + 1; i < n; i++) {
            double t = A[i*n+j];
            for (int l = 0; l < j; l++) t -= A[i*n+l] * A[j*n+l];
            A[i*n+j] = t / r;
        }
        for (int i = 0; i < j; i++) A[i*n+j] = 0.0;
    }
    return 0;
}
static void chol_solve(const double *L, int n, double *b) {    /* b <- (L L^T)^-1 b */
    for (int i = 0; i < n; i++) {
        double s = b[i];
        for (int l = 0; l < i; l++) s -= L[i*n+l] * b[l];
        b[i] = s / L[i*n+i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int l = i + 1; l < n; l++) s -= L[l*n+i] * b[l];
        b[i] = s / L[i*n+i];
    }
}

typedef struct {
    double L[LMAX*LMAX];     /* Cholesky factor of M_i */
    double Yh[LMAX];         /* M_i^-1 (tau_i - N_i) */
    double YJ[LMAX][3];      /* M_i^-1 J_p^T */
    double Jp[3][LMAX];      /* fingertip point Jacobian, palm frame */
    double cf[3], pf[3], vf[3];
    double ke, pe;
} Finger;

/* finger i at (q, dq) under tau: Cholesky of M_i, M_i^-1 (tau - N), point kinematics */
static int finger_pass(const Plant *P, int i, const double *q, const double *dq,
                       const double *tau, Finger *F) {
    const int n = P->nj[i], o = P->jo[i];
    const double *g = P->grav;
    double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, p[3] = {0, 0, 0};
    double Xi[LMAX][6], Vj[LMAX][6], Ab[LMAX][6], cl[LMAX][3], Icp[LMAX][9];
    double M[LMAX*LMAX], N[LMAX];
    double Vp[6] = {0, 0, 0, 0, 0, 0}, Ap[6] = {0, 0, 0, 0, 0, 0};
    F->pe = 0.0;
    for (int j = 0; j < n; j++) {
        const double *Jd = P->J + JSTRIDE * (o + j);
        const double *v = Jd, *w = Jd + 3, *Rc = Jd + 6, *pc = Jd + 15, *Ic = Jd + 19;
        const double mj = Jd[18];
        double Rv[3], Rw[3], pRw[3], Re[9], pe[3], Rn[9], tmp[3];
        mv3(R, v, Rv); mv3(R, w, Rw); cross3(p, Rw, pRw);
        for (int a = 0; a < 3; a++) { Xi[j][a] = Rv[a] + pRw[a]; Xi[j][3+a] = Rw[a]; }
        const double qj = q[o + j];
        if (P->rev[o + j]) {                     /* exp: R = I + s W + (1 - c) W^2 */
            double W[9], W2[9], x0[3], Wx[3], W2x[3];
            const double s = sin(qj), c1 = 1.0 - cos(qj);
            hat3(w, W); mm3(W, W, W2);
            for (int a = 0; a < 9; a++) Re[a] = s * W[a] + c1 * W2[a];
            Re[0] += 1.0; Re[4] += 1.0; Re[8] += 1.0;
            cross3(w, v, x0);                    /* foot of the axis' perpendicular */
            mv3(W, x0, Wx); mv3(W2, x0, W2x);
            for (int a = 0; a < 3; a++) pe[a] = -(s * Wx[a] + c1 * W2x[a]);
        } else {
            for (int a = 0; a < 9; a++) Re[a] = 0.0;
            Re[0] = Re[4] = Re[8] = 1.0;
            for (int a = 0; a < 3; a++) pe[a] = v[a] * qj;
        }
        mv3(R, pe, tmp);
        mm3(R, Re, Rn);
        memcpy(R, Rn, sizeof Rn);
        for (int a = 0; a < 3; a++) p[a] += tmp[a];
        /* the link's CoM frame at q, its inertia in palm axes */
        double Rl[9], RlI[9];
        mm3(R, Rc, Rl);
        mv3(R, pc, cl[j]);
        for (int a = 0; a < 3; a++) cl[j][a] += p[a];
        mm3(Rl, Ic, RlI);
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                Icp[j][3*a+b] = RlI[3*a] * Rl[3*b] + RlI[3*a+1] * Rl[3*b+1]
                              + RlI[3*a+2] * Rl[3*b+2];
        F->pe -= mj * (g[0] * cl[j][0] + g[1] * cl[j][1] + g[2] * cl[j][2]);
        /* velocities and velocity-product accelerations */
        double adx[6];
        for (int a = 0; a < 6; a++) Vj[j][a] = Vp[a] + Xi[j][a] * dq[o + j];
        ad6(Vj[j], Xi[j], adx);
        for (int a = 0; a < 6; a++) Ab[j][a] = Ap[a] + adx[a] * dq[o + j];
        memcpy(Vp, Vj[j], sizeof Vp); memcpy(Ap, Ab[j], sizeof Ap);
    }
    /* Newton-Euler inward pass (ddq = 0): N_j = <xi_j', sum_{l >= j} F_l> */
    double Wsum[6] = {0, 0, 0, 0, 0, 0};
    for (int j = n - 1; j >= 0; j--) {
        const double mj = P->J[JSTRIDE * (o + j) + 18];
        double A[6], GA[6], GV[6], t1[3], t2[3], t3[3];
        memcpy(A, Ab[j], sizeof A);
        A[0] -= g[0]; A[1] -= g[1]; A[2] -= g[2];
        inertia_apply(mj, cl[j], Icp[j], A, GA);
        inertia_apply(mj, cl[j], Icp[j], Vj[j], GV);
        /* F = G A - ad_V^T G V, -ad_V^T (f, m) = (w x f, v x f + w x m) */
        cross3(Vj[j] + 3, GV, t1); cross3(Vj[j], GV, t2); cross3(Vj[j] + 3, GV + 3, t3);
        for (int a = 0; a < 3; a++) {
            Wsum[a] += GA[a] + t1[a];
            Wsum[3+a] += GA[3+a] + t2[a] + t3[a];
        }
        N[j] = dot6(Xi[j], Wsum);
    }
    /* mass matrix by composite rigid bodies: M_jk = xi_j'^T (sum_{l >= k} G_l) xi_k', j <= k */
    for (int kk = 0; kk < n; kk++) {
        double Y[6] = {0, 0, 0, 0, 0, 0}, GX[6];
        for (int l = kk; l < n; l++) {
            const double ml = P->J[JSTRIDE * (o + l) + 18];
            inertia_apply(ml, cl[l], Icp[l], Xi[kk], GX);
            for (int a = 0; a < 6; a++) Y[a] += GX[a];
        }
        for (int j = 0; j <= kk; j++) M[j*n+kk] = M[kk*n+j] = dot6(Xi[j], Y);
    }
    double ke = 0.0;
    for (int a = 0; a < n; a++)
        for (int b = 0; b < n; b++) ke += dq[o+a] * M[a*n+b] * dq[o+b];
    F->ke = 0.5 * ke;
    /* the fingertip material point */
    const double *tip = P->tip + 3 * i;
    double pt[3], vs[3], ws[3], wxp[3];
    mv3(R, tip, pt);
    for (int a = 0; a < 3; a++) pt[a] += p[a];
    for (int j = 0; j < n; j++) {
        double c[3];
        cross3(Xi[j] + 3, pt, c);
        for (int a = 0; a < 3; a++) F->Jp[a][j] = Xi[j][a] + c[a];
    }
    for (int a = 0; a < 3; a++) { vs[a] = Vp[a]; ws[a] = Vp[3+a]; F->pf[a] = pt[a]; }
    cross3(ws, pt, wxp);
    for (int a = 0; a < 3; a++) F->vf[a] = vs[a] + wxp[a];
    double dwp[3], wv[3];
    cross3(Ap + 3, pt, dwp); cross3(ws, F->vf, wv);
    for (int a = 0; a < 3; a++) F->cf[a] = Ap[a] + dwp[a] + wv[a];
    /* Cholesky of M_i, M_i^-1 (tau - N) and M_i^-1 J_p^T */
    memcpy(F->L, M, sizeof(double) * (size_t)(n * n));
    if (cholesky(F->L, n)) return 3;
    for (int j = 0; j < n; j++) F->Yh[j] = tau[o + j] - N[j];
    chol_solve(F->L, n, F->Yh);
    for (int a = 0; a < P->pd; a++) {
        double col[LMAX];
        for (int j = 0; j < n; j++) col[j] = F->Jp[a][j];
        chol_solve(F->L, n, col);
        for (int j = 0; j < n; j++) F->YJ[j][a] = col[j];
    }
    return 0;
}

/* accelerations and multipliers at one state; lam, x, cw, aux may be NULL.
   aux: (max |p_f - p_o|, max |v_f - v_o|, kinetic energy, potential energy) */
static int eval_core(const Plant *P, const double *q, const double *dq, const double *gpose,
                     const double *Vd, const double *tau, const double *wpalm,
                     double *ddq, double *dV, double *lam_out, double *x_out, double *cw_out,
                     double *aux) {
    const int k = P->k, d = P->d, pd = P->pd, nc = P->nc;
    const double om = P->omega, mo = P->mass;
    double R[9], p[3], V6[6] = {0, 0, 0, 0, 0, 0};
    for (int a = 0; a < 3; a++) {
        R[3*a] = gpose[4*a]; R[3*a+1] = gpose[4*a+1]; R[3*a+2] = gpose[4*a+2];
        p[a] = gpose[4*a+3];
    }
    for (int a = 0; a < d; a++) V6[P->osel[a]] = Vd[a];
    const double *v = V6, *w = V6 + 3;
    /* object: F = (m R^T g, 0) - (w x m v, w x I w) + body wrench (eq. 5.17) */
    double F6[6], gb[3], wv[3], Iw[3], wIw[3], Fd[6];
    mtv3(R, P->grav, gb); cross3(w, v, wv); mv3(P->Io, w, Iw); cross3(w, Iw, wIw);
    for (int a = 0; a < 3; a++) { F6[a] = mo * (gb[a] - wv[a]); F6[3+a] = -wIw[a]; }
    if (wpalm) {
        double W6[6] = {0, 0, 0, 0, 0, 0}, fb[3], mb[3];
        for (int a = 0; a < d; a++) W6[P->osel[a]] = wpalm[a];
        mtv3(R, W6, fb); mtv3(R, W6 + 3, mb);
        for (int a = 0; a < 3; a++) { F6[a] += fb[a]; F6[3+a] += mb[a]; }
    }
    for (int a = 0; a < d; a++) Fd[a] = F6[P->osel[a]];
    /* fingers */
    Finger Fi[KMAX];
    double ke = 0.0, pe = -mo * (P->grav[0] * p[0] + P->grav[1] * p[1] + P->grav[2] * p[2]);
    for (int i = 0; i < k; i++) {
        int st = finger_pass(P, i, q, dq, tau, &Fi[i]);
        if (st) return st;
        ke += Fi[i].ke; pe += Fi[i].pe;
    }
    {
        double MV[6];
        for (int a = 0; a < d; a++) {
            double s = 0.0;
            for (int b = 0; b < d; b++) s += P->Mo[a*d+b] * Vd[b];
            MV[a] = s;
        }
        for (int a = 0; a < d; a++) ke += 0.5 * Vd[a] * MV[a];
    }
    /* constraint rows: A_V (nc x d) = [-R, R hat(p_oc)] (columns osel, rows < pd), rhs b */
    double AV[NCMAX][6], b[NCMAX], rp = 0.0, rv = 0.0;
    for (int i = 0; i < k; i++) {
        const double *po = P->poc + 3 * i;
        double H[9], RH[9], wxp[3], s[3], vo[3], co[3], wxs[3], Rpo[3];
        hat3(po, H); mm3(R, H, RH);
        cross3(w, po, wxp);
        for (int a = 0; a < 3; a++) s[a] = v[a] + wxp[a];
        mv3(R, s, vo);
        cross3(w, s, wxs); mv3(R, wxs, co);
        mv3(R, po, Rpo);
        double ep = 0.0, ev = 0.0;
        for (int a = 0; a < pd; a++) {
            const int r = pd * i + a;
            double A6[6];
            for (int c = 0; c < 3; c++) { A6[c] = -R[3*a+c]; A6[3+c] = RH[3*a+c]; }
            for (int c = 0; c < d; c++) AV[r][c] = A6[P->osel[c]];
            const double dp_ = Fi[i].pf[a] - (Rpo[a] + p[a]);
            const double dv_ = Fi[i].vf[a] - vo[a];
            b[r] = -(Fi[i].cf[a] - co[a]) - 2.0 * om * dv_ - om * om * dp_;
            ep += dp_ * dp_; ev += dv_ * dv_;
        }
        if (ep > rp) rp = ep;
        if (ev > rv) rv = ev;
    }
    /* Schur complement S = A M^-1 A^T, r = A M^-1 h - b */
    double YoA[6][NCMAX], Yoh[6], S[NCMAX*NCMAX], rhs[NCMAX];
    for (int a = 0; a < d; a++) {
        double s = 0.0;
        for (int c = 0; c < d; c++) s += P->Moinv[a*d+c] * Fd[c];
        Yoh[a] = s;
        for (int r = 0; r < nc; r++) {
            double t = 0.0;
            for (int c = 0; c < d; c++) t += P->Moinv[a*d+c] * AV[r][c];
            YoA[a][r] = t;
        }
    }
    for (int r = 0; r < nc; r++) {
        double t = -b[r];
        for (int a = 0; a < d; a++) t += AV[r][a] * Yoh[a];
        rhs[r] = t;
        for (int c = 0; c < nc; c++) {
            double s = 0.0;
            for (int a = 0; a < d; a++) s += AV[r][a] * YoA[a][c];
            S[r*nc+c] = s;
        }
    }
    for (int i = 0; i < k; i++) {
        const int n = P->nj[i], r0 = pd * i;
        for (int a = 0; a < pd; a++) {
            double t = 0.0;
            for (int j = 0; j < n; j++) t += Fi[i].Jp[a][j] * Fi[i].Yh[j];
            rhs[r0 + a] += t;
            for (int c = 0; c < pd; c++) {
                double s = 0.0;
                for (int j = 0; j < n; j++) s += Fi[i].Jp[a][j] * Fi[i].YJ[j][c];
                S[(r0 + a) * nc + r0 + c] += s;
            }
        }
    }
    if (cholesky(S, nc)) return 1;
    double dmin = S[0], dmax = S[0];
    for (int r = 1; r < nc; r++) {
        const double t = S[r*nc+r];
        if (t < dmin) dmin = t;
        if (t > dmax) dmax = t;
    }
    if (!(dmin > 1e-7 * dmax)) return 1;
    chol_solve(S, nc, rhs);                       /* rhs <- lambda */
    const double *lam = rhs;
    for (int i = 0; i < k; i++) {
        const int n = P->nj[i], o = P->jo[i], r0 = pd * i;
        for (int j = 0; j < n; j++) {
            double s = Fi[i].Yh[j];
            for (int a = 0; a < pd; a++) s -= Fi[i].YJ[j][a] * lam[r0 + a];
            ddq[o + j] = s;
        }
    }
    for (int a = 0; a < d; a++) {
        double s = Yoh[a];
        for (int r = 0; r < nc; r++) s -= YoA[a][r] * lam[r];
        dV[a] = s;
    }
    int finite = 1;
    for (int j = 0; j < P->m; j++) finite &= isfinite(ddq[j]) ? 1 : 0;
    for (int a = 0; a < d; a++) finite &= isfinite(dV[a]) ? 1 : 0;
    if (!finite) return 2;
    if (lam_out) memcpy(lam_out, lam, sizeof(double) * (size_t)nc);
    if (x_out || cw_out) {
        double cw6[6] = {0, 0, 0, 0, 0, 0};
        for (int i = 0; i < k; i++) {
            double l3[3] = {0, 0, 0}, fb[3], xc[3], mfb[3];
            for (int a = 0; a < pd; a++) l3[a] = lam[pd * i + a];
            mtv3(R, l3, fb);
            mtv3(P->Roc + 9 * i, fb, xc);              /* contact frame: R_oc^T R^T lam */
            if (x_out) for (int a = 0; a < pd; a++) x_out[pd * i + a] = xc[a];
            cross3(P->poc + 3 * i, fb, mfb);
            for (int a = 0; a < 3; a++) { cw6[a] += fb[a]; cw6[3+a] += mfb[a]; }
        }
        if (cw_out) for (int a = 0; a < d; a++) cw_out[a] = cw6[P->osel[a]];
    }
    if (aux) { aux[0] = sqrt(rp); aux[1] = sqrt(rv); aux[2] = ke; aux[3] = pe; }
    return 0;
}

/* out: ddq[m], dV[d], lam[nc], x[nc], cw[d], aux[4] */
static void out_parts(const Plant *P, double *out, double **ddq, double **dV, double **lam,
                      double **x, double **cw, double **aux) {
    *ddq = out; *dV = out + P->m; *lam = *dV + P->d; *x = *lam + P->nc; *cw = *x + P->nc;
    *aux = *cw + P->d;
}

/* y: q[m], dq[m], g[16] (row major), V[d]; w: palm wrench (d) or NULL */
int gfp_eval(const int *ip, const double *dp, const double *y, const double *tau,
             const double *w, double *out) {
    Plant P;
    if (parse(ip, dp, &P)) return 4;
    double *ddq, *dV, *lam, *x, *cw, *aux;
    out_parts(&P, out, &ddq, &dV, &lam, &x, &cw, &aux);
    const int m = P.m;
    return eval_core(&P, y, y + m, y + 2 * m, y + 2 * m + 16, tau, w, ddq, dV, lam, x, cw, aux);
}

static void exp_se3(const double *xi, double *g) {            /* g (4 x 4) = exp(xi^) */
    const double *v = xi, *w = xi + 3;
    const double t = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double a, b, c;
    if (t < 1e-4) {
        const double t2 = t * t;
        a = 1.0 - t2 / 6.0; b = 0.5 - t2 / 24.0; c = 1.0 / 6.0 - t2 / 120.0;
    } else {
        const double s = sin(t), h = sin(0.5 * t) / (0.5 * t);
        a = s / t; b = 0.5 * h * h;
        if (t < 0.1) {
            const double t2 = t * t;
            c = 1.0 / 6.0 + t2 * (-1.0 / 120.0 + t2 * (1.0 / 5040.0 + t2 * (
                -1.0 / 362880.0 + t2 / 39916800.0)));
        } else c = (t - s) / (t * t * t);
    }
    double W[9], W2[9], Wv[3], W2v[3];
    hat3(w, W); mm3(W, W, W2); mv3(W, v, Wv); mv3(W2, v, W2v);
    for (int r = 0; r < 3; r++) {
        for (int cc = 0; cc < 3; cc++)
            g[4*r+cc] = (r == cc ? 1.0 : 0.0) + a * W[3*r+cc] + b * W2[3*r+cc];
        g[4*r+3] = v[r] + b * Wv[r] + c * W2v[r];
    }
    g[12] = g[13] = g[14] = 0.0; g[15] = 1.0;
}
static void mm4(const double *A, const double *B, double *C) {
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            C[4*i+j] = A[4*i] * B[j] + A[4*i+1] * B[4+j] + A[4*i+2] * B[8+j] + A[4*i+3] * B[12+j];
}
static void planarise(double *g) {
    g[8] = g[9] = 0.0; g[2] = g[6] = 0.0; g[10] = 1.0; g[11] = 0.0;
}
static void dexpinv(const double *th, const double *V, double *o) {
    double a1[6], a2[6];
    ad6(th, V, a1); ad6(th, a1, a2);
    for (int a = 0; a < 6; a++) o[a] = V[a] + 0.5 * a1[a] + a2[a] / 12.0;
}

/* one RKMK step of tab[0] s; tab: h, s, A[s*s], b[s]; w: s palm wrenches (s x d) or NULL.
   out receives the evaluation at the start state; y is overwritten by the new state. */
int gfp_step(const int *ip, const double *dp, double *y, const double *tau, const double *w,
             const double *tab, double *out) {
    Plant P;
    if (parse(ip, dp, &P)) return 4;
    const int m = P.m, d = P.d;
    const double h = tab[0];
    const int s = (int)tab[1];
    if (s < 1 || s > SMAX) return 4;
    const double *A = tab + 2, *bw = tab + 2 + s * s;
    double *ddq0, *dV0, *lam, *x, *cw, *aux;
    out_parts(&P, out, &ddq0, &dV0, &lam, &x, &cw, &aux);
    const double *q0 = y, *dq0 = y + m, *g0 = y + 2 * m, *V0 = y + 2 * m + 16;
    double Kq[SMAX][MMAX], Kdq[SMAX][MMAX], Kth[SMAX][6], KV[SMAX][6];
    double qs[MMAX], dqs[MMAX], gs[16], Vs[6], th[6], E[16], V6[6];
    for (int st = 0; st < s; st++) {
        int status;
        for (int a = 0; a < 6; a++) th[a] = 0.0;
        if (st == 0) {
            status = eval_core(&P, q0, dq0, g0, V0, tau, w, ddq0, dV0, lam, x, cw, aux);
            memcpy(Kq[0], dq0, sizeof(double) * (size_t)m);
            memcpy(Kdq[0], ddq0, sizeof(double) * (size_t)m);
            memcpy(KV[0], dV0, sizeof(double) * (size_t)d);
            memcpy(Vs, V0, sizeof(double) * (size_t)d);
        } else {
            for (int j = 0; j < m; j++) { qs[j] = q0[j]; dqs[j] = dq0[j]; }
            for (int a = 0; a < d; a++) Vs[a] = V0[a];
            for (int l = 0; l < st; l++) {
                const double c = h * A[st * s + l];
                if (c == 0.0) continue;
                for (int j = 0; j < m; j++) { qs[j] += c * Kq[l][j]; dqs[j] += c * Kdq[l][j]; }
                for (int a = 0; a < 6; a++) th[a] += c * Kth[l][a];
                for (int a = 0; a < d; a++) Vs[a] += c * KV[l][a];
            }
            exp_se3(th, E); mm4(g0, E, gs);
            if (P.planar) planarise(gs);
            status = eval_core(&P, qs, dqs, gs, Vs, tau, w ? w + st * d : NULL, Kdq[st],
                               KV[st], NULL, NULL, NULL, NULL);
            memcpy(Kq[st], dqs, sizeof(double) * (size_t)m);
        }
        if (status) return status;
        for (int a = 0; a < 6; a++) V6[a] = 0.0;
        for (int a = 0; a < d; a++) V6[P.osel[a]] = Vs[a];
        dexpinv(th, V6, Kth[st]);
    }
    double thf[6] = {0, 0, 0, 0, 0, 0}, g1[16];
    for (int st = 0; st < s; st++) {
        const double c = h * bw[st];
        if (c == 0.0) continue;
        for (int j = 0; j < m; j++) { y[j] += c * Kq[st][j]; y[m + j] += c * Kdq[st][j]; }
        for (int a = 0; a < 6; a++) thf[a] += c * Kth[st][a];
        for (int a = 0; a < d; a++) y[2 * m + 16 + a] += c * KV[st][a];
    }
    exp_se3(thf, E); mm4(g0, E, g1);
    if (P.planar) planarise(g1);
    memcpy(y + 2 * m, g1, sizeof g1);
    for (int j = 0; j < 2 * m + 16 + d; j++) if (!isfinite(y[j])) return 2;
    return 0;
}
