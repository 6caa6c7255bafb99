/* The coils' L and R from the flux balance: a port of maglev/coil.py. */
#include "coil.h"

#include <math.h>

#include "timing.h"

/* x of (S + RIDGE I) x = q: the Python's _solve3, the same operations in the same order. */
static void solve3(const double S[6], const double q[3], double x[3])
{
    double a00 = S[0], a01 = S[1], a02 = S[2], a11 = S[3], a12 = S[4], a22 = S[5];
    double b0 = q[0], b1 = q[1], b2 = q[2], l1, l2;
    a00 += MGL_COIL_RIDGE;
    a11 += MGL_COIL_RIDGE;
    a22 += MGL_COIL_RIDGE;
    l1 = a01 / a00;
    l2 = a02 / a00;
    a11 -= l1 * a01;
    a12 -= l1 * a02;
    b1 -= l1 * b0;
    a22 -= l2 * a02;
    b2 -= l2 * b0;
    l2 = a12 / a11;
    a22 -= l2 * a12;
    b2 -= l2 * b1;
    x[2] = b2 / a22;
    x[1] = (b1 - a12 * x[2]) / a11;
    x[0] = (b0 - a01 * x[1] - a02 * x[2]) / a00;
}

double mgl_coil_quantise(double factor)
{
    /* FACTOR_STEP ** round(log(factor) / log(FACTOR_STEP)): round() half to even */
    return pow(MGL_COIL_FACTOR_STEP, nearbyint(log(factor) / log(MGL_COIL_FACTOR_STEP)));
}

int mgl_coil_differs(double a, double b)
{
    return fabs(log(a / b)) > log(1.0 + MGL_COIL_ADAPT_TOLERANCE);
}

void mgl_coil_estimator_init(MglCoilEstimator *e, double flux_constant, double l_PM, double pm,
                             double R)
{
    e->f0 = flux_constant;
    e->lPM = l_PM;
    e->pm = pm;
    e->R0 = R;
    mgl_coil_estimator_reset(e);
}

void mgl_coil_estimator_reset(MglCoilEstimator *e)
{
    int k, n;
    e->has_prev = 0;
    for (k = 0; k < 4; k++) {
        e->prev_g[k] = e->prev_i[k] = 0.0;
        for (n = 0; n < 6; n++) e->S[k][n] = 0.0;
        for (n = 0; n < 3; n++) e->q[k][n] = 0.0;
    }
}

void mgl_coil_estimator_observe(MglCoilEstimator *e, const double gaps[4], const double currents[4],
                                double h, const double *acting, const double *e1, const double *e2)
{
    double g0[4], i0[4], f0 = e->f0, lPM = e->lPM, pm = e->pm, lam = MGL_COIL_FORGETTING;
    int k, had = e->has_prev;
    for (k = 0; k < 4; k++) {
        g0[k] = e->prev_g[k];
        i0[k] = e->prev_i[k];
        e->prev_g[k] = gaps[k];
        e->prev_i[k] = currents[k];
    }
    e->has_prev = 1;
    if (!had || !acting || !e2) return;
    for (k = 0; k < 4; k++) {
        double *S = e->S[k], *q = e->q[k], fa, fb, y, x0, x1, x2;
        if (fabs(e1[k] - e2[k]) <= MGL_EXCITATION) continue;
        fa = f0 / (gaps[k] + lPM);
        fb = f0 / (g0[k] + lPM);
        y = (fa * (currents[k] + pm) - fb * (i0[k] + pm)) / h;
        x0 = acting[k];
        x1 = -(currents[k] + i0[k]) / 2.0;
        x2 = (fa - fb) * pm / h;
        S[0] = lam * S[0] + x0 * x0;
        S[1] = lam * S[1] + x0 * x1;
        S[2] = lam * S[2] + x0 * x2;
        S[3] = lam * S[3] + x1 * x1;
        S[4] = lam * S[4] + x1 * x2;
        S[5] = lam * S[5] + x2 * x2;
        q[0] = lam * q[0] + x0 * y;
        q[1] = lam * q[1] + x1 * y;
        q[2] = lam * q[2] + x2 * y;
    }
}

int mgl_coil_estimator_informed(const MglCoilEstimator *e)
{
    int k;
    for (k = 0; k < 4; k++)
        if (!(e->S[k][0] > MGL_COIL_INFORMATION && e->S[k][3] > MGL_COIL_INFORMATION)) return 0;
    return 1;
}

int mgl_coil_estimator_estimate(const MglCoilEstimator *e, double *L, double *R)
{
    double Ls[4], Rs[4], x[3], Lmin, Lmax, Rmin, Rmax, Lm, Rm;
    int k;
    if (!mgl_coil_estimator_informed(e)) return 0;
    for (k = 0; k < 4; k++) {
        double kappa, rho;
        solve3(e->S[k], e->q[k], x);
        kappa = x[0];
        rho = x[1];
        if (!(kappa > 0.0 && rho > 0.0 && isfinite(kappa) && isfinite(rho))) return 0;
        Ls[k] = 1.0 / kappa;
        Rs[k] = rho / kappa / e->R0;
    }
    /* max() and min() of the Python's: the first of equal values (all finite and positive here) */
    Lmin = Lmax = Ls[0];
    Rmin = Rmax = Rs[0];
    for (k = 1; k < 4; k++) {
        if (Ls[k] > Lmax) Lmax = Ls[k];
        if (Ls[k] < Lmin) Lmin = Ls[k];
        if (Rs[k] > Rmax) Rmax = Rs[k];
        if (Rs[k] < Rmin) Rmin = Rs[k];
    }
    if (Lmax > (1.0 + MGL_COIL_AGREEMENT) * Lmin || Rmax > (1.0 + MGL_COIL_AGREEMENT) * Rmin)
        return 0;
    /* sum() / 4.0: left to right from 0 (Python 3.11's float sum) */
    Lm = (((0.0 + Ls[0]) + Ls[1]) + Ls[2]) + Ls[3];
    Rm = (((0.0 + Rs[0]) + Rs[1]) + Rs[2]) + Rs[3];
    Lm /= 4.0;
    Rm /= 4.0;
    if (!(MGL_COIL_FACTOR_MIN <= Lm && Lm <= MGL_COIL_FACTOR_MAX && MGL_COIL_FACTOR_MIN <= Rm &&
          Rm <= MGL_COIL_FACTOR_MAX))
        return 0;
    *L = Lm;
    *R = Rm;
    return 1;
}
