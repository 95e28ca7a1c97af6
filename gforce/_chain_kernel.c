/* gforce chain kernel: product-of-exponentials kinematics and rigid-body dynamics of
 * serial chains, in base (spatial) coordinates -- the algorithms of gforce/chain.py's
 * NumPy path, term for term (see gforce/_chain_kernel.py for the layouts).
 *
 * Shared building blocks (also compiled into the control package's hand kernel):
 *   gfc_forward   joint exponentials, their products and the spatial joint twists
 *   gfc_inertias  link spatial inertias in base coordinates
 *   gfc_rnea      recursive Newton-Euler (velocities, bias accelerations, torques)
 *   gfc_crba      composite rigid bodies (the mass matrix)
 * Entry points: gfc_chain (one chain), gfc_grasp (the hand Jacobian of a grasp).
 *
 * Conventions: twists (v, w), wrenches (f, m), 3x3 and 4x4 matrices row major.
 * A joint record is GFC_REC doubles: S[6] (the twist at home), the home centre-of-mass
 * frame of its link (rotation LcR[9], position Lcp[3]), the link mass and its
 * rotational inertia about the centre of mass Ic[9] in the LcR axes.
 * No allocation: every buffer comes from the caller. */
#include <math.h>
#include <string.h>

#define GFC_ABI 1
#define GFC_REC 28
#define GFC_R_LCR 6
#define GFC_R_LCP 15
#define GFC_R_MASS 18
#define GFC_R_IC 19

int gfc_abi(void) { return GFC_ABI; }

static void gfc_cross(const double *a, const double *b, double *o) {
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}
static void gfc_mv(const double *R, const double *x, double *o) {   /* o = R x */
    for (int i = 0; i < 3; i++) o[i] = R[3*i] * x[0] + R[3*i+1] * x[1] + R[3*i+2] * x[2];
}
static void gfc_mtv(const double *R, const double *x, double *o) {  /* o = R^T x */
    for (int i = 0; i < 3; i++) o[i] = R[i] * x[0] + R[3+i] * x[1] + R[6+i] * x[2];
}
static void gfc_mm(const double *A, const double *B, double *C) {   /* C = A B */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            C[3*i+j] = A[3*i] * B[j] + A[3*i+1] * B[3+j] + A[3*i+2] * B[6+j];
}
static void gfc_ad(const double *V, const double *x, double *o) {   /* ad_V x */
    double a[3], b[3];
    gfc_cross(V + 3, x, a); gfc_cross(V, x + 3, b);
    o[0] = a[0] + b[0]; o[1] = a[1] + b[1]; o[2] = a[2] + b[2];
    gfc_cross(V + 3, x + 3, o + 3);
}
static void gfc_adT(const double *V, const double *F, double *o) {  /* ad_V^T F */
    double a[3], b[3];
    gfc_cross(F, V + 3, o);                              /* -w x f = f x w */
    gfc_cross(F, V, a); gfc_cross(F + 3, V + 3, b);      /* -v x f - w x m */
    o[3] = a[0] + b[0]; o[4] = a[1] + b[1]; o[5] = a[2] + b[2];
}
static void gfc_mv6(const double *G, const double *x, double *o) {
    for (int i = 0; i < 6; i++) {
        double s = 0.0;
        for (int j = 0; j < 6; j++) s += G[6*i+j] * x[j];
        o[i] = s;
    }
}
static void gfc_pose(const double *R, const double *p, double *T) { /* T = [[R, p], [0, 1]] */
    T[0] = R[0]; T[1] = R[1]; T[2] = R[2]; T[3] = p[0];
    T[4] = R[3]; T[5] = R[4]; T[6] = R[5]; T[7] = p[1];
    T[8] = R[6]; T[9] = R[7]; T[10] = R[8]; T[11] = p[2];
    T[12] = 0.0; T[13] = 0.0; T[14] = 0.0; T[15] = 1.0;
}
static void gfc_split(const double *T, double *R, double *p) {
    R[0] = T[0]; R[1] = T[1]; R[2] = T[2]; p[0] = T[3];
    R[3] = T[4]; R[4] = T[5]; R[5] = T[6]; p[1] = T[7];
    R[6] = T[8]; R[7] = T[9]; R[8] = T[10]; p[2] = T[11];
}
static void gfc_compose(const double *A, const double *B, double *C) {  /* 4x4 rigid C = A B */
    double Ra[9], pa[3], Rb[9], pb[3], R[9], p[3];
    gfc_split(A, Ra, pa); gfc_split(B, Rb, pb);
    gfc_mm(Ra, Rb, R);
    gfc_mv(Ra, pb, p);
    p[0] += pa[0]; p[1] += pa[1]; p[2] += pa[2];
    gfc_pose(R, p, C);
}

/* exp(S q) of a unit twist S = (v, w): revolute (Rodrigues, eq. 2.23) or prismatic. */
static void gfc_exp(const double *S, int revolute, double q, double *R, double *p) {
    if (revolute) {
        const double *v = S, *w = S + 3;
        const double s = sin(q), c1 = 1.0 - cos(q);
        const double W[9] = {0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0};
        double W2[9], x0[3], t[3];
        gfc_mm(W, W, W2);
        for (int i = 0; i < 9; i++) R[i] = s * W[i] + c1 * W2[i];
        gfc_cross(w, v, x0);                    /* the axis' foot from the origin */
        gfc_mv(R, x0, t);                       /* (R - I) x0 */
        p[0] = -t[0]; p[1] = -t[1]; p[2] = -t[2];
        R[0] += 1.0; R[4] += 1.0; R[8] += 1.0;
    } else {
        for (int i = 0; i < 9; i++) R[i] = (i % 4 == 0) ? 1.0 : 0.0;
        p[0] = S[0] * q; p[1] = S[1] * q; p[2] = S[2] * q;
    }
}

/* Forward pass of n joints from the start pose (R0, p0): the twists S (joint j at
 * S + j * stride) expressed in the start frame, types[j] (1 revolute, 0 prismatic).
 * Writes the spatial joint twists xi (n x 6), xi_j = Ad_{T_{j-1}} S_j with
 * T_j = (R0, p0) exp(S_1 q_1) ... exp(S_j q_j), the poses T (n + 1 x 16, T_0 the start;
 * may be NULL) and the last one in (Rn, pn). */
void gfc_forward(int n, const int *types, const double *S, int stride, const double *R0,
                 const double *p0, const double *q, double *xi, double *T, double *Rn,
                 double *pn) {
    double R[9], p[3];
    memcpy(R, R0, sizeof R);
    memcpy(p, p0, sizeof p);
    if (T) gfc_pose(R, p, T);
    for (int j = 0; j < n; j++) {
        const double *Sj = S + (size_t)j * stride;
        double Rv[3], Rw[3], t3[3], Re[9], pe[3], Rm[9], tp[3];
        double *x = xi + 6 * j;
        gfc_mv(R, Sj, Rv); gfc_mv(R, Sj + 3, Rw);
        gfc_cross(p, Rw, t3);
        for (int i = 0; i < 3; i++) { x[i] = Rv[i] + t3[i]; x[3+i] = Rw[i]; }
        gfc_exp(Sj, types[j], q[j], Re, pe);
        gfc_mv(R, pe, tp);
        p[0] += tp[0]; p[1] += tp[1]; p[2] += tp[2];
        gfc_mm(R, Re, Rm);
        memcpy(R, Rm, sizeof R);
        if (T) gfc_pose(R, p, T + 16 * (j + 1));
    }
    memcpy(Rn, R, sizeof R);
    memcpy(pn, p, sizeof p);
}

/* Link spatial inertias in base coordinates (n x 36) at the poses T (T + 16 (j + 1) is
 * link j's): [[m I3, -m hat(c)], [m hat(c), R Ic R^T - m hat(c)^2]] for the centre of
 * mass frame (R, c) = T_j Lc_j. */
void gfc_inertias(int n, const double *T, const double *rec, double *Gs) {
    for (int j = 0; j < n; j++) {
        const double *r = rec + (size_t)j * GFC_REC;
        const double mass = r[GFC_R_MASS];
        double TR[9], Tp[3], Rl[9], c[3], RI[9], Ir[9], HH[9];
        gfc_split(T + 16 * (j + 1), TR, Tp);
        gfc_mm(TR, r + GFC_R_LCR, Rl);
        gfc_mv(TR, r + GFC_R_LCP, c);
        c[0] += Tp[0]; c[1] += Tp[1]; c[2] += Tp[2];
        gfc_mm(Rl, r + GFC_R_IC, RI);
        for (int i = 0; i < 3; i++)              /* Ir = Rl Ic Rl^T */
            for (int l = 0; l < 3; l++)
                Ir[3*i+l] = RI[3*i] * Rl[3*l] + RI[3*i+1] * Rl[3*l+1] + RI[3*i+2] * Rl[3*l+2];
        const double H[9] = {0, -c[2], c[1], c[2], 0, -c[0], -c[1], c[0], 0};
        gfc_mm(H, H, HH);
        double *G = Gs + 36 * j;
        for (int i = 0; i < 3; i++)
            for (int l = 0; l < 3; l++) {
                G[6*i+l] = (i == l) ? mass : 0.0;
                G[6*i+3+l] = -mass * H[3*i+l];
                G[6*(3+i)+l] = mass * H[3*i+l];
                G[6*(3+i)+3+l] = Ir[3*i+l] - mass * HH[3*i+l];
            }
    }
}

/* Recursive Newton-Euler in base coordinates (thesis eqs. 2.44-2.56 for n links).
 * Outward: V_j = V_{j-1} + xi_j dq_j, A_j = A_{j-1} + xi_j ddq_j + [V_j, xi_j] dq_j
 * (written to V, A (n x 6): the kinematic ones, without gravity).  Link wrenches
 * F_j = G_j (A_j - (gravity, 0)) - ad_{V_j}^T G_j V_j; inward:
 * tau_j = <xi_j, sum_{l >= j} F_l + Ftip>.  ddq and Ftip (spatial, base) may be NULL. */
void gfc_rnea(int n, const double *xi, const double *Gs, const double *dq, const double *ddq,
              const double *grav, const double *Ftip, double *V, double *A, double *tau) {
    double Vc[6] = {0, 0, 0, 0, 0, 0}, Ac[6] = {0, 0, 0, 0, 0, 0};
    for (int j = 0; j < n; j++) {
        const double *x = xi + 6 * j;
        double a6[6];
        for (int i = 0; i < 6; i++) Vc[i] += x[i] * dq[j];
        memcpy(V + 6 * j, Vc, sizeof Vc);
        gfc_ad(Vc, x, a6);
        for (int i = 0; i < 6; i++) {
            double a = a6[i] * dq[j];
            if (ddq) a += x[i] * ddq[j];
            Ac[i] += a;
        }
        memcpy(A + 6 * j, Ac, sizeof Ac);
    }
    double W[6] = {0, 0, 0, 0, 0, 0};
    for (int j = n - 1; j >= 0; j--) {
        const double *Vj = V + 6 * j, *Aj = A + 6 * j, *G = Gs + 36 * j, *x = xi + 6 * j;
        double Ag[6], GA[6], GV[6], T6[6];
        for (int i = 0; i < 6; i++) Ag[i] = Aj[i] - (i < 3 ? grav[i] : 0.0);
        gfc_mv6(G, Ag, GA);
        gfc_mv6(G, Vj, GV);
        gfc_adT(Vj, GV, T6);
        double s = 0.0;
        for (int i = 0; i < 6; i++) {
            W[i] += GA[i] - T6[i];
            s += x[i] * (Ftip ? W[i] + Ftip[i] : W[i]);
        }
        tau[j] = s;
    }
}

/* Composite rigid bodies: M_jl = xi_j^T (sum_{i >= max(j, l)} G_i) xi_l, written to
 * M[j * ld + l] (n x n, leading dimension ld). */
void gfc_crba(int n, const double *xi, const double *Gs, double *M, int ld) {
    double Cc[36], Y[6];
    memset(Cc, 0, sizeof Cc);
    for (int j = n - 1; j >= 0; j--) {
        for (int i = 0; i < 36; i++) Cc[i] += Gs[36 * j + i];
        gfc_mv6(Cc, xi + 6 * j, Y);
        for (int l = 0; l <= j; l++) {
            double v = 0.0;
            for (int i = 0; i < 6; i++) v += xi[6 * l + i] * Y[i];
            M[(size_t)l * ld + j] = v;
            M[(size_t)j * ld + l] = v;
        }
    }
}

static int gfc_finite(const double *x, int n) {
    for (int i = 0; i < n; i++) if (!isfinite(x[i])) return 0;
    return 1;
}

/* One chain; p holds the addresses of ip, dp, ws, in and out (one argument is cheaper to
 * pass from Python than five).
 * ip: n, then the joint types[n].
 * dp: home[16] (the tool pose at q = 0), then n joint records.
 * ws: Gs-valid flag, T[(n + 1) 16], xi[6 n], Gs[36 n], V[6 n], A[6 n] (the state of
 *     the last forward pass; keep it between calls).
 * in: q[n], dq[n], ddq[n], gravity[3], Ftip[6] (tool wrench (f, m) in the tool frame).
 * out: g[16], Jb[6 n] (6 x n), Js[6 n] (6 x n), M[n n], tau[n].
 * what: GFC_FORWARD g and Jb (and the state); GFC_SPACE also Js; GFC_MASS M; GFC_RNEA tau
 *       from dq and gravity (GFC_DDQ with ddq, GFC_FTIP with Ftip).
 * Returns 0, or 1 + the index of the first input (q, dq, ddq, gravity, Ftip) that is
 * not finite (nothing is computed then). */
#define GFC_FORWARD 1
#define GFC_SPACE 2
#define GFC_MASS 4
#define GFC_RNEA 8
#define GFC_DDQ 16
#define GFC_FTIP 32
int gfc_chain(void *const *p, int what) {
    const int *ip = (const int *)p[0];
    const double *dp = (const double *)p[1], *in = (const double *)p[3];
    double *ws = (double *)p[2], *out = (double *)p[4];
    const int n = ip[0];
    const int *types = ip + 1;
    const double *home = dp, *rec = dp + 16;
    double *T = ws + 1, *xi = T + 16 * (n + 1), *Gs = xi + 6 * n, *V = Gs + 36 * n,
           *A = V + 6 * n;
    const double *q = in, *dq = in + n, *ddq = in + 2 * n, *grav = in + 3 * n,
                 *ftip = in + 3 * n + 3;
    double *g = out, *Jb = out + 16, *Js = Jb + 6 * n, *M = Js + 6 * n, *tau = M + n * n;
    if ((what & GFC_FORWARD) && !gfc_finite(q, n)) return 1;
    if (what & GFC_RNEA) {
        if (!gfc_finite(dq, n)) return 2;
        if ((what & GFC_DDQ) && !gfc_finite(ddq, n)) return 3;
        if (!gfc_finite(grav, 3)) return 4;
        if ((what & GFC_FTIP) && !gfc_finite(ftip, 6)) return 5;
    }
    if (what & GFC_FORWARD) {
        static const double I3[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, z3[3] = {0, 0, 0};
        double Rn[9], pn[3];
        gfc_forward(n, types, rec, GFC_REC, I3, z3, q, xi, T, Rn, pn);
        gfc_compose(T + 16 * n, home, g);
        double R[9], p[3];
        gfc_split(g, R, p);
        for (int j = 0; j < n; j++) {         /* Jb_j = Ad_{g^-1} xi_j = (R^T (v - p x w), R^T w) */
            const double *x = xi + 6 * j;
            double t3[3], d3[3], b[6];
            gfc_cross(p, x + 3, t3);
            for (int i = 0; i < 3; i++) d3[i] = x[i] - t3[i];
            gfc_mtv(R, d3, b); gfc_mtv(R, x + 3, b + 3);
            for (int i = 0; i < 6; i++) Jb[i * n + j] = b[i];
        }
        ws[0] = 0.0;
    }
    if (what & GFC_SPACE)
        for (int j = 0; j < n; j++)
            for (int i = 0; i < 6; i++) Js[i * n + j] = xi[6 * j + i];
    if ((what & (GFC_MASS | GFC_RNEA)) && ws[0] == 0.0) {
        gfc_inertias(n, T, rec, Gs);
        ws[0] = 1.0;
    }
    if (what & GFC_MASS) gfc_crba(n, xi, Gs, M, n);
    if (what & GFC_RNEA) {
        double F[6], *Fp = NULL;
        if (what & GFC_FTIP) {                 /* Ad_{g^-1}^T Ftip: (R f, p x R f + R m) */
            double R[9], p[3], t3[3];
            gfc_split(g, R, p);
            gfc_mv(R, ftip, F);
            gfc_cross(p, F, t3);
            gfc_mv(R, ftip + 3, F + 3);
            for (int i = 0; i < 3; i++) F[3+i] += t3[i];
            Fp = F;
        }
        gfc_rnea(n, xi, Gs, dq, (what & GFC_DDQ) ? ddq : NULL, grav, Fp, V, A, tau);
    }
    return 0;
}

/* The hand Jacobian of a grasp (gforce.grasp.GraspState); p holds the addresses of ip,
 * dp, in (q, Ginv, C, tip), ws and out (J, Tlast, tipc), in this order.
 * Per finger i the forward pass
 * from T_0 = C_i Ginv base_i (its contact frame's inverse in the object frame, the
 * object pose's inverse, the finger base in the palm), whose joint twists are the
 * contact-frame Jacobian's columns; B_i^T selects rows.
 * ip: k, m, then per finger (10): n_i, joint offset, row offset, rows kept, rows[6];
 *     then the joint types of every finger in turn.
 * dp: per finger base[16]; then the twists S[6] of every finger's joints in turn (in
 *     the finger's base frame).
 * in: q[m], Ginv[16], C[16 k], tip[4 k] (the contact point on each fingertip, home
 *     applied, homogeneous).
 * ws: 6 (max n_i) doubles.
 * out: J[rows x m] (the block entries only), Tlast[16 k] (each finger's last product
 *      in its contact frame), tipc[3 k] (each fingertip's contact point in its contact
 *      frame). */
void gfc_grasp(void *const *p) {
    const int *ip = (const int *)p[0];
    const double *dp = (const double *)p[1], *q = (const double *)p[2],
                 *Ginv = (const double *)p[3], *C = (const double *)p[4],
                 *tip = (const double *)p[5];
    double *ws = (double *)p[6], *J = (double *)p[7], *Tlast = (double *)p[8],
           *tipc = (double *)p[9];
    const int k = ip[0], m = ip[1];
    const int *fi = ip + 2, *types = ip + 2 + 10 * k;
    const double *S = dp + 16 * k;
    for (int f = 0; f < k; f++) {
        const int nf = fi[10*f], qo = fi[10*f+1], ro = fi[10*f+2], ns = fi[10*f+3];
        const int *sel = fi + 10 * f + 4;
        double X[16], T0[16], R0[9], p0[3], Rn[9], pn[3];
        gfc_compose(Ginv, dp + 16 * f, X);
        gfc_compose(C + 16 * f, X, T0);
        gfc_split(T0, R0, p0);
        gfc_forward(nf, types, S, 6, R0, p0, q + qo, ws, NULL, Rn, pn);
        for (int j = 0; j < nf; j++)
            for (int a = 0; a < ns; a++) J[(size_t)(ro + a) * m + qo + j] = ws[6 * j + sel[a]];
        gfc_pose(Rn, pn, Tlast + 16 * f);
        const double *t = tip + 4 * f;
        for (int i = 0; i < 3; i++)
            tipc[3*f+i] = Rn[3*i] * t[0] + Rn[3*i+1] * t[1] + Rn[3*i+2] * t[2] + pn[i] * t[3];
        types += nf;
        S += 6 * nf;
    }
}
