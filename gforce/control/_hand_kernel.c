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
