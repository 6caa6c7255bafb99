/* Small dense linear algebra for the designs (see linalg.h). */
#include "linalg.h"

#include <math.h>
#include <string.h>

#define LD MGL_LD
#define AT(a, i, j) MGL_AT(a, i, j)


/* ---- small dense linear algebra --------------------------------------------------------------- */

void mgl_mat_zero(MglMat a)
{
    memset(a, 0, sizeof(MglMat));
}

void mgl_mat_eye(int n, MglMat a)
{
    int i;
    mgl_mat_zero(a);
    for (i = 0; i < n; i++) AT(a, i, i) = 1.0;
}

/* c = a (n x k) * b (k x m); c may not alias a or b */
void mgl_mat_mul(int n, int k, int m, const double *a, const double *b, double *c)
{
    int i, j, l;
    for (i = 0; i < n; i++)
        for (j = 0; j < m; j++) {
            double s = 0.0;
            for (l = 0; l < k; l++) s += AT(a, i, l) * AT(b, l, j);
            AT(c, i, j) = s;
        }
}

void mgl_mat_copy(const double *a, double *b)
{
    memcpy(b, a, sizeof(MglMat));
}

void mgl_mat_transpose(int n, int m, const double *a, double *t)
{
    int i, j;
    MglMat r;
    for (i = 0; i < n; i++)
        for (j = 0; j < m; j++) r[j * LD + i] = AT(a, i, j);
    mgl_mat_copy(r, t);
}

/* LU with partial pivoting (as LAPACK dgetrf: the largest magnitude in the column). Returns 0, or
 * 1 if a pivot is exactly zero. perm[i] is the row swapped with row i at step i. */
int mgl_lu_factor(int n, double *a, int *perm, int *nswaps)
{
    int i, j, k;
    *nswaps = 0;
    for (k = 0; k < n; k++) {
        int p = k;
        double best = fabs(AT(a, k, k));
        for (i = k + 1; i < n; i++)
            if (fabs(AT(a, i, k)) > best) {
                best = fabs(AT(a, i, k));
                p = i;
            }
        perm[k] = p;
        if (best == 0.0) return 1;
        if (p != k) {
            for (j = 0; j < n; j++) {
                double t = AT(a, k, j);
                AT(a, k, j) = AT(a, p, j);
                AT(a, p, j) = t;
            }
            (*nswaps)++;
        }
        for (i = k + 1; i < n; i++) {
            double l = AT(a, i, k) / AT(a, k, k);
            AT(a, i, k) = l;
            for (j = k + 1; j < n; j++) AT(a, i, j) -= l * AT(a, k, j);
        }
    }
    return 0;
}

/* Solve a x = b for m right-hand sides (b n x m, overwritten by x). 0 ok, 1 singular. */
int mgl_lu_solve(int n, const double *a_in, int m, double *b)
{
    MglMat a;
    int perm[LD], nsw, i, j, k;
    mgl_mat_copy(a_in, a);
    if (mgl_lu_factor(n, a, perm, &nsw)) return 1;
    for (k = 0; k < n; k++)
        if (perm[k] != k)
            for (j = 0; j < m; j++) {
                double t = AT(b, k, j);
                AT(b, k, j) = AT(b, perm[k], j);
                AT(b, perm[k], j) = t;
            }
    for (j = 0; j < m; j++) {
        for (i = 1; i < n; i++) {
            double s = AT(b, i, j);
            for (k = 0; k < i; k++) s -= AT(a, i, k) * AT(b, k, j);
            AT(b, i, j) = s;
        }
        for (i = n - 1; i >= 0; i--) {
            double s = AT(b, i, j);
            for (k = i + 1; k < n; k++) s -= AT(a, i, k) * AT(b, k, j);
            AT(b, i, j) = s / AT(a, i, i);
        }
    }
    return 0;
}

double mgl_det(int n, const double *a_in)
{
    MglMat a;
    int perm[LD], nsw, i;
    double d = 1.0;
    mgl_mat_copy(a_in, a);
    if (mgl_lu_factor(n, a, perm, &nsw)) return 0.0;
    for (i = 0; i < n; i++) d *= AT(a, i, i);
    return (nsw % 2) ? -d : d;
}

/* Euclidean norm of a vector (stride st), scaled as LAPACK's dnrm2 to avoid overflow. */
double mgl_nrm2(int n, const double *x, int st)
{
    double scale = 0.0, ssq = 1.0;
    int i;
    for (i = 0; i < n; i++) {
        double v = x[i * st];
        if (v != 0.0) {
            double a = fabs(v);
            if (scale < a) {
                ssq = 1.0 + ssq * (scale / a) * (scale / a);
                scale = a;
            } else {
                ssq += (a / scale) * (a / scale);
            }
        }
    }
    return scale * sqrt(ssq);
}

/* Full Householder QR of the m x n matrix a (m <= LD): q (m x m) and r (m x n), as LAPACK's
 * dgeqr2 (reflectors H_i = I - tau v v^T, v_0 = 1, beta = -sign(alpha) |(alpha, x)|) followed by
 * dorg2r on the m x m matrix (Q = H_0 H_1 ... H_{k-1}, k = min(m, n)), which is what
 * scipy.linalg.qr(a, mode="full") calls. */
void mgl_qr_full(int m, int n, const double *a_in, double *q, double *r)
{
    MglMat a;
    double tau[LD];
    int k = m < n ? m : n, i, j, l;
    mgl_mat_copy(a_in, a);
    for (i = 0; i < k; i++) {
        /* dlarfg on a[i:, i] */
        double alpha = AT(a, i, i);
        double xnorm = mgl_nrm2(m - i - 1, &AT(a, i + 1 < m ? i + 1 : i, i), LD);
        if (m - i <= 1 || xnorm == 0.0) {
            tau[i] = 0.0;
        } else {
            double beta = -copysign(hypot(alpha, xnorm), alpha);
            double sc = 1.0 / (alpha - beta);
            tau[i] = (beta - alpha) / beta;
            for (l = i + 1; l < m; l++) AT(a, l, i) *= sc;
            AT(a, i, i) = beta;
        }
        /* apply H_i to a[i:, i+1:] from the left (dlarf) */
        if (i < n - 1 && tau[i] != 0.0) {
            double aii = AT(a, i, i);
            AT(a, i, i) = 1.0;
            for (j = i + 1; j < n; j++) {
                double w = 0.0;
                for (l = i; l < m; l++) w += AT(a, l, i) * AT(a, l, j);
                for (l = i; l < m; l++) AT(a, l, j) -= tau[i] * w * AT(a, l, i);
            }
            AT(a, i, i) = aii;
        }
    }
    /* r: the upper triangle */
    mgl_mat_zero(r);
    for (i = 0; i < m; i++)
        for (j = i; j < n; j++) AT(r, i, j) = AT(a, i, j);
    /* dorg2r on the m x m matrix whose first n columns are a */
    {
        MglMat g;
        mgl_mat_zero(g);
        for (i = 0; i < m; i++)
            for (j = 0; j < k; j++) AT(g, i, j) = AT(a, i, j);
        for (j = k; j < m; j++) {
            for (l = 0; l < m; l++) AT(g, l, j) = 0.0;
            AT(g, j, j) = 1.0;
        }
        for (i = k - 1; i >= 0; i--) {
            if (i < m - 1) {
                AT(g, i, i) = 1.0;
                if (tau[i] != 0.0)
                    for (j = i + 1; j < m; j++) {
                        double w = 0.0;
                        for (l = i; l < m; l++) w += AT(g, l, i) * AT(g, l, j);
                        for (l = i; l < m; l++) AT(g, l, j) -= tau[i] * w * AT(g, l, i);
                    }
                for (l = i + 1; l < m; l++) AT(g, l, i) *= -tau[i];
            }
            AT(g, i, i) = 1.0 - tau[i];
            for (l = 0; l < i; l++) AT(g, l, i) = 0.0;
        }
        mgl_mat_copy(g, q);
    }
}

/* ---- matrix exponential and zero-order hold ------------------------------------------------- */

void mgl_expm(int n, const double *A, double *E)
{
    MglMat X, term, t2, e;
    double norm = 0.0;
    int s = 0, i, j, k;
    for (j = 0; j < n; j++) {
        double c = 0.0;
        for (i = 0; i < n; i++) c += fabs(AT(A, i, j));
        if (c > norm) norm = c;
    }
    if (norm > 0.25) {
        s = (int)ceil(log2(norm / 0.25));
        if (s < 0) s = 0;
    }
    mgl_mat_zero(X);
    {
        double sc = ldexp(1.0, s);
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) AT(X, i, j) = AT(A, i, j) / sc;
    }
    mgl_mat_eye(n, e);
    mgl_mat_eye(n, term);
    for (k = 1; k < 14; k++) {   /* ||X|| <= 1/4: the remainder is below 1e-17 */
        mgl_mat_mul(n, n, n, term, X, t2);
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) {
                AT(term, i, j) = AT(t2, i, j) / k;
                AT(e, i, j) += AT(term, i, j);
            }
    }
    for (k = 0; k < s; k++) {
        mgl_mat_mul(n, n, n, e, e, t2);
        mgl_mat_copy(t2, e);
    }
    mgl_mat_copy(e, E);
}

/* x' = A x + B u (n states, m inputs) -> Phi, Gam over Ts */
void mgl_c2d(int n, int m, const double *A, const double *B, double Ts, double *Phi, double *Gam)
{
    MglMat blk, e;
    int i, j;
    mgl_mat_zero(blk);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) AT(blk, i, j) = AT(A, i, j) * Ts;
        for (j = 0; j < m; j++) AT(blk, i, n + j) = AT(B, i, j) * Ts;
    }
    mgl_expm(n + m, blk, e);
    mgl_mat_zero(Phi);
    mgl_mat_zero(Gam);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) AT(Phi, i, j) = AT(e, i, j);
        for (j = 0; j < m; j++) AT(Gam, i, j) = AT(e, i, n + j);
    }
}
