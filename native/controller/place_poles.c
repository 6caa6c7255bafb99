/* scipy.signal.place_poles' KNV0 for real poles (see place_poles.h). */
#include "place_poles.h"

#include <math.h>
#include <string.h>

#define LD MGL_LD
#define AT(a, i, j) MGL_AT(a, i, j)


/* ---- KNV0 (scipy.signal.place_poles, real poles) ---------------------------------------------- */

/* ascending, in place (insertion sort: a handful of poles, no library call, no allocation) */
static void sort_ascending(int n, double *x)
{
    int i, j;
    for (i = 1; i < n; i++) {
        double v = x[i];
        for (j = i - 1; j >= 0 && x[j] > v; j--) x[j + 1] = x[j];
        x[j + 1] = v;
    }
}

/* Step A's bases: per pole j the kernel ker[j] (n x 2) of u1^T (A - p_j I), and the starting
 * vectors X (column j: the normalised sum of ker[j]'s columns). */
static void knv0_start(int n, const double *A, const double *u, const double *poles, MglMat ker[],
                       double *X)
{
    MglMat Q, R;
    int i, j, k, l;
    const int rank = 2;
    mgl_mat_zero(X);
    for (j = 0; j < n; j++) {
        MglMat ps;
        double t[LD], nt;
        /* pole_space_j = (u1^T (A - p_j I))^T : n x (n - 2) */
        mgl_mat_zero(ps);
        for (i = 0; i < n; i++)          /* row i of the transpose = column i of u1^T (A - pI) */
            for (k = 0; k < n - rank; k++) {
                double acc = 0.0;
                for (l = 0; l < n; l++)
                    acc += AT(u, l, rank + k) * (AT(A, l, i) - (l == i ? poles[j] : 0.0));
                AT(ps, i, k) = acc;
            }
        mgl_qr_full(n, n - rank, ps, Q, R);
        mgl_mat_zero(ker[j]);
        for (i = 0; i < n; i++)
            for (k = 0; k < rank; k++) AT(ker[j], i, k) = AT(Q, i, n - rank + k);
        for (i = 0; i < n; i++) {
            double acc = 0.0;
            for (k = 0; k < rank; k++) acc += AT(ker[j], i, k);
            t[i] = acc;
        }
        nt = 0.0;
        for (i = 0; i < n; i++) nt += t[i] * t[i];
        nt = sqrt(nt);
        for (i = 0; i < n; i++) AT(X, i, j) = t[i] / nt;
    }
}

/* One sweep of KNV0 over the columns of X: column j moved to the projection on ker[j] of the
 * normal to the other columns (unless that projection is about zero). */
static void knv0_sweep(int n, const MglMat ker[], double *X)
{
    MglMat Q, R;
    int i, j, k, l;
    const int rank = 2;
    for (j = 0; j < n; j++) {
        MglMat xn, pk;
        double y[LD], ny;
        int small = 1;
        /* X without column j, its full QR; the last column of Q is normal to the others */
        mgl_mat_zero(xn);
        for (i = 0; i < n; i++)
            for (k = 0, l = 0; k < n; k++)
                if (k != j) AT(xn, i, l++) = AT(X, i, k);
        mgl_qr_full(n, n - 1, xn, Q, R);
        /* y = ker_j ker_j^T q */
        mgl_mat_zero(pk);
        for (i = 0; i < n; i++)
            for (k = 0; k < n; k++) {
                double acc = 0.0;
                for (l = 0; l < rank; l++) acc += AT(ker[j], i, l) * AT(ker[j], k, l);
                AT(pk, i, k) = acc;
            }
        for (i = 0; i < n; i++) {
            double acc = 0.0;
            for (k = 0; k < n; k++) acc += AT(pk, i, k) * AT(Q, k, n - 1);
            y[i] = acc;
            if (!(fabs(acc) <= 1e-8)) small = 0;   /* np.allclose(yj, 0) */
        }
        if (!small) {
            ny = 0.0;
            for (i = 0; i < n; i++) ny += y[i] * y[i];
            ny = sqrt(ny);
            for (i = 0; i < n; i++) AT(X, i, j) = y[i] / ny;
        }
    }
}

/* The gain of the eigenvectors X: m = (X^-T diag(p) X^T)^T, K = -z^-1 u0^T (m - A). */
static int knv0_gain(int n, const double *A, const double *u, const double *z, const double *X,
                     const double *poles, double *K)
{
    MglMat tmp, mm, rhs;
    int i, j, l;
    const int rank = 2;
    mgl_mat_transpose(n, n, X, tmp);               /* X^T */
    mgl_mat_zero(rhs);
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) AT(rhs, i, j) = poles[i] * AT(tmp, i, j);
    if (mgl_lu_solve(n, tmp, n, rhs)) return 1;    /* rhs = X^-T diag(p) X^T = m^T */
    mgl_mat_transpose(n, n, rhs, mm);
    mgl_mat_zero(rhs);
    for (i = 0; i < rank; i++)
        for (j = 0; j < n; j++) {
            double acc = 0.0;
            for (l = 0; l < n; l++) acc += AT(u, l, i) * (AT(mm, l, j) - AT(A, l, j));
            AT(rhs, i, j) = acc;
        }
    if (mgl_lu_solve(rank, z, n, rhs)) return 1;
    for (i = 0; i < rank; i++)
        for (j = 0; j < n; j++) AT(K, i, j) = -AT(rhs, i, j);
    return 0;
}

int mgl_place_poles_knv0(int n, const double *A, const double *B, const double *poles_in,
                         int maxiter, double *K)
{
    MglMat u, z, X, ker[LD];
    double poles[LD];
    const double rtol = 1e-3, sq_eps = sqrt(2.220446049250313e-16);
    int i, nb_try = 0, stop = 0;
    const int rank = 2;
    if (n < 3 || n > LD - 1) return 1;
    memcpy(poles, poles_in, sizeof(double) * (size_t)n);
    sort_ascending(n, poles);
    for (i = 1; i < n; i++)
        if (poles[i] == poles[i - 1]) return 1;   /* repeated more often than rank(B) = ... */
    /* step A: QR of B; u0 = u[:, :2], u1 = u[:, 2:], z = R[:2, :] */
    mgl_qr_full(n, rank, B, u, z);
    {
        /* rank(B) = 2 (as np.linalg.matrix_rank: singular values above max * n * eps) */
        double r00 = fabs(AT(z, 0, 0)), r11 = fabs(AT(z, 1, 1));
        double big = r00 > r11 ? r00 : r11;
        if (!(r11 > big * n * 2.220446049250313e-16 && r00 > 0.0)) return 1;
    }
    knv0_start(n, A, u, poles, ker, X);
    while (nb_try < maxiter && !stop) {
        double detb = fabs(mgl_det(n, X)), d, cur;
        knv0_sweep(n, (const MglMat *)ker, X);
        d = fabs(mgl_det(n, X));
        if (d < sq_eps) d = sq_eps;
        cur = fabs((d - detb) / d);
        if (cur < rtol && d > sq_eps) stop = 1;
        nb_try++;
    }
    return knv0_gain(n, A, u, z, X, poles, K);
}
