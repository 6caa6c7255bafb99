/* Control design for one degree of freedom, as maglev/design.py (see design.h).
 *
 * Matrices are row-major n x m blocks of double[MGL_LD * MGL_LD] (element (i, j) at i * MGL_LD + j).
 * The operations follow the Python's order where it decides the result beyond rounding (the
 * starting vectors of KNV0 come from Householder QR with LAPACK's sign conventions, because five
 * iterations do not forget their start).
 */
#include "design.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linalg.h"
#include "magnet.h"
#include "place_poles.h"

#define LD MGL_LD
#define AT(a, i, j) MGL_AT(a, i, j)


/* ---- Kessler poles ---------------------------------------------------------------------------- */

void mgl_kessler_poles(int order, double tau, double re[4], double im[4])
{
    /* gamma = 2: order 4 is (s^2 + 4 s / tau + 8 / tau^2)^2 tau^4 / 64, a double pair at
     * (-2 +/- 2j) / tau; order 3 is (x + 1)(x^2 + x + 1) with x = tau s / 2: -2 / tau and
     * (-1 +/- sqrt(3) j) / tau. Sorted by imaginary part, then real part (np.lexsort). */
    if (order == 4) {
        double a = -2.0 / tau, b = 2.0 / tau;
        re[0] = re[1] = re[2] = re[3] = a;
        im[0] = im[1] = -b;
        im[2] = im[3] = b;
    } else {
        double w = sqrt(3.0) / tau;
        re[0] = -1.0 / tau; im[0] = -w;
        re[1] = -2.0 / tau; im[1] = 0.0;
        re[2] = -1.0 / tau; im[2] = w;
        re[3] = 0.0; im[3] = 0.0;
    }
}

/* ---- Ackermann -------------------------------------------------------------------------------- */

int mgl_ackermann(int n, const double *A, const double *B, const double *pre, const double *pim,
                  double *F)
{
    MglMat Wc, As, Wcs, P, phi, Ak, T;
    double s[LD], Bs[LD], col[LD], nxt[LD];
    double cre[LD + 1], cim[LD + 1];
    int i, j, k;
    /* controllability matrix of (A, B) and the scale of each state */
    for (i = 0; i < n; i++) col[i] = B[i * LD];
    mgl_mat_zero(Wc);
    for (k = 0; k < n; k++) {
        for (i = 0; i < n; i++) AT(Wc, i, k) = col[i];
        for (i = 0; i < n; i++) {
            double acc = 0.0;
            for (j = 0; j < n; j++) acc += AT(A, i, j) * col[j];
            nxt[i] = acc;
        }
        memcpy(col, nxt, sizeof(double) * (size_t)n);
    }
    for (i = 0; i < n; i++) {
        double mx = 0.0;
        for (k = 0; k < n; k++)
            if (fabs(AT(Wc, i, k)) > mx) mx = fabs(AT(Wc, i, k));
        s[i] = mx > 1e-300 ? mx : 1e-300;
    }
    mgl_mat_zero(As);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) AT(As, i, j) = ((1.0 / s[i]) * AT(A, i, j)) * s[j];
        Bs[i] = (1.0 / s[i]) * B[i * LD];
    }
    memcpy(col, Bs, sizeof(double) * (size_t)n);
    mgl_mat_zero(Wcs);
    for (k = 0; k < n; k++) {
        for (i = 0; i < n; i++) AT(Wcs, i, k) = col[i];
        for (i = 0; i < n; i++) {
            double acc = 0.0;
            for (j = 0; j < n; j++) acc += AT(As, i, j) * col[j];
            nxt[i] = acc;
        }
        memcpy(col, nxt, sizeof(double) * (size_t)n);
    }
    /* characteristic polynomial of the poles, as np.poly: (1) * (1, -p_0) * (1, -p_1) ... */
    cre[0] = 1.0;
    cim[0] = 0.0;
    for (k = 0; k < n; k++) {
        cre[k + 1] = 0.0;
        cim[k + 1] = 0.0;
        for (i = k + 1; i >= 1; i--) {
            /* c_i += c_{i-1} * (-p_k) */
            double ar = cre[i - 1], ai = cim[i - 1];
            cre[i] += ar * (-pre[k]) - ai * (-pim[k]);
            cim[i] += ar * (-pim[k]) + ai * (-pre[k]);
        }
    }
    /* phi(As) = sum_k c_k As^(n-k) */
    mgl_mat_zero(phi);
    mgl_mat_eye(n, Ak);                  /* As^0 */
    for (k = n; k >= 0; k--) {       /* c_k multiplies As^(n-k) */
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) AT(phi, i, j) += cre[k] * AT(Ak, i, j);
        mgl_mat_mul(n, n, n, Ak, As, T);
        mgl_mat_copy(T, Ak);
    }
    /* Fs = e_n^T Wcs^-1 phi */
    mgl_mat_copy(phi, P);
    if (mgl_lu_solve(n, Wcs, n, P)) return 1;
    for (j = 0; j < n; j++) F[j] = AT(P, n - 1, j) * (1.0 / s[j]);
    return 0;
}

/* ---- the design of one degree of freedom ------------------------------------------------------ */

void mgl_dof_model(const MglPlantParams *p, int dof, double g_op, double i_op, MglDofModel *model)
{
    double KA, KB;
    mgl_force_slopes(p, g_op, i_op, &KA, &KB);
    model->K_A = KA;
    model->K_B = KB;
    model->R = p->R;
    model->L = mgl_flux_constant(p) / (g_op + p->l_PM);
    if (dof == 0) {
        model->m = p->m;
        model->f_off = 4.0 * mgl_pole_force(p, g_op, i_op, 1.0) - p->m * MGL_G;
    } else {
        double J = dof == 1 ? p->J_alpha : p->J_beta;
        model->m = J / pow(p->d, 2.0);   /* J / d ** 2, the same libm call */
        model->f_off = 0.0;
    }
}

static int fail(char *msg, size_t len, const char *what)
{
    if (msg && len) snprintf(msg, len, "%s", what);
    return 1;
}

/* The state feedback of the plant (Phi, Gam) [+ delay state] [+ integral state] with its poles at
 * exp(s Ts) of Kessler's: Fx, Fu, Fw and, without integral, Kr (eq. 17). */
static int design_controller(const double *Phi, const double *Gam, double Ts, double tau, int mode,
                             int delay_steps, int integral, double kre[4], double kim[4],
                             MglDofDesign *out, char *msg, size_t len)
{
    MglMat Pa, Ga;
    double F[LD], pre[LD], pim[LD];
    int n = 3, na, i, j, order;
    mgl_mat_zero(Pa);
    mgl_mat_zero(Ga);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) AT(Pa, i, j) = AT(Phi, i, j);
        if (delay_steps) AT(Pa, i, n) = AT(Gam, i, 0);
        else AT(Ga, i, 0) = AT(Gam, i, 0);
    }
    na = n;
    if (delay_steps) {
        AT(Ga, n, 0) = 1.0;
        na = n + 1;
    }
    if (integral) {
        AT(Pa, na, mode != MGL_ZERO_POWER ? 0 : 2) = Ts;
        AT(Pa, na, na) = 1.0;
        na += 1;
        order = 4;
    } else {
        if (mode == MGL_ZERO_POWER)
            return fail(msg, len, "zero-power control needs the integral of the current");
        order = 3;
    }
    mgl_kessler_poles(order, tau, kre, kim);
    for (i = 0; i < order; i++) {
        /* exp(s Ts) */
        double r = exp(kre[i] * Ts);
        pre[i] = r * cos(kim[i] * Ts);
        pim[i] = r * sin(kim[i] * Ts);
    }
    for (i = order; i < na; i++) pre[i] = pim[i] = 0.0;   /* the delay's pole at 0 */
    if (mgl_ackermann(na, Pa, Ga, pre, pim, F))
        return fail(msg, len, "the controller design failed: the augmented plant is not controllable");
    for (i = 0; i < 3; i++) out->Fx[i] = F[i];
    out->Fu = delay_steps ? F[3] : 0.0;
    out->Fw = integral ? F[na - 1] : 0.0;
    out->Kr = 0.0;
    if (!integral) {
        /* eq. (17) in discrete time: unit DC gain from the command to the lift */
        MglMat Icl, g;
        mgl_mat_zero(Icl);
        mgl_mat_zero(g);
        for (i = 0; i < na; i++) {
            for (j = 0; j < na; j++)
                AT(Icl, i, j) = (i == j ? 1.0 : 0.0) - (AT(Pa, i, j) - AT(Ga, i, 0) * F[j]);
            AT(g, i, 0) = AT(Ga, i, 0);
        }
        if (mgl_lu_solve(na, Icl, 1, g))
            return fail(msg, len, "the design without integral failed: singular DC gain");
        out->Kr = 1.0 / AT(g, 0, 0);
    }
    return 0;
}

/* The observer: the plant (A, B, E) [+ force and voltage disturbances] discretised over Ts, its
 * current-estimator gain M with poles at exp(-wc speed_k Ts), wc the Kessler poles' magnitude. */
static int design_observer(const double *A, const double *B, const double *E, double f_off,
                           double Ts, double wc, int dob,
                           const double observer_speeds[MGL_N_OBSERVER_SPEEDS], MglDofDesign *out,
                           char *msg, size_t len)
{
    MglMat Ao, Bo, Phio, GEo, At, Bt, K;
    double obs[LD];
    int no, i, j;
    mgl_mat_zero(Ao);
    mgl_mat_zero(Bo);
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) AT(Ao, i, j) = AT(A, i, j);
    if (dob) {
        AT(Ao, 1, 3) = AT(E, 1, 0);
        no = 4;
        if (MGL_VOLTAGE_DISTURBANCE) {
            for (i = 0; i < 3; i++) AT(Ao, i, 4) = AT(B, i, 0);
            no = 5;
        }
    } else {
        no = 3;
    }
    for (i = 0; i < 3; i++) {
        AT(Bo, i, 0) = AT(B, i, 0);
        AT(Bo, i, 1) = -AT(E, i, 0);   /* the operating point's force offset acts like -F_d */
    }
    mgl_c2d(no, 2, Ao, Bo, Ts, Phio, GEo);
    out->no = no;
    for (i = 0; i < no; i++) {
        for (j = 0; j < no; j++) out->Phi[i][j] = AT(Phio, i, j);
        out->Gam[i] = AT(GEo, i, 0);
        out->off[i] = AT(GEo, i, 1) * f_off;
    }
    for (i = 0; i < no; i++) obs[i] = exp(-wc * observer_speeds[i] * Ts);
    /* place_poles(Phio^T, (Co Phio)^T, obs): Co picks the lift (row 0) and the current (row 2) */
    mgl_mat_transpose(no, no, Phio, At);
    mgl_mat_zero(Bt);
    for (i = 0; i < no; i++) {
        AT(Bt, i, 0) = AT(Phio, 0, i);
        AT(Bt, i, 1) = AT(Phio, 2, i);
    }
    if (mgl_place_poles_knv0(no, At, Bt, obs, MGL_KNV0_MAXITER, K))
        return fail(msg, len, "the observer design failed: its poles cannot be placed");
    for (i = 0; i < no; i++) {
        out->M[i][0] = AT(K, 0, i);
        out->M[i][1] = AT(K, 1, i);
    }
    return 0;
}

int mgl_design_dof(const MglDofModel *md, double Ts, double tau, int mode, int delay_steps,
                   int dob, int integral, const double observer_speeds[MGL_N_OBSERVER_SPEEDS],
                   MglDofDesign *out, char *msg, size_t len)
{
    MglMat A, B, E, Phi, Gam;
    double kre[4], kim[4];
    double m = md->m, KA = md->K_A, KB = md->K_B, R = md->R, L = md->L;
    memset(out, 0, sizeof *out);
    /* eq. (12): x = (lift, lift rate, di) */
    mgl_mat_zero(A);
    mgl_mat_zero(B);
    mgl_mat_zero(E);
    AT(A, 0, 1) = 1.0;
    AT(A, 1, 0) = KA / m;
    AT(A, 1, 2) = KB / m;
    AT(A, 2, 1) = -KA / KB;
    AT(A, 2, 2) = -R / L;
    AT(B, 2, 0) = 1.0 / L;
    AT(E, 1, 0) = -1.0 / m;
    mgl_c2d(3, 1, A, B, Ts, Phi, Gam);
    if (design_controller(Phi, Gam, Ts, tau, mode, delay_steps, integral, kre, kim, out, msg, len))
        return 1;
    if (design_observer(A, B, E, md->f_off, Ts, hypot(kre[0], kim[0]), dob, observer_speeds, out,
                        msg, len))
        return 1;
    out->K_A = md->K_A;
    out->K_B = md->K_B;
    out->f_off = md->f_off;
    return 0;
}
