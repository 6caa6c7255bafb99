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

#include "magnet.h"

#define LD MGL_LD
#define AT(a, i, j) ((a)[(i) * LD + (j)])

typedef double Mat[LD * LD];

/* ---- small dense linear algebra --------------------------------------------------------------- */

static void mat_zero(Mat a)
{
    memset(a, 0, sizeof(Mat));
}

static void mat_eye(int n, Mat a)
{
    int i;
    mat_zero(a);
    for (i = 0; i < n; i++) AT(a, i, i) = 1.0;
}

/* c = a (n x k) * b (k x m); c may not alias a or b */
static void mat_mul(int n, int k, int m, const double *a, const double *b, double *c)
{
    int i, j, l;
    for (i = 0; i < n; i++)
        for (j = 0; j < m; j++) {
            double s = 0.0;
            for (l = 0; l < k; l++) s += AT(a, i, l) * AT(b, l, j);
            AT(c, i, j) = s;
        }
}

static void mat_copy(const double *a, double *b)
{
    memcpy(b, a, sizeof(Mat));
}

static void mat_transpose(int n, int m, const double *a, double *t)
{
    int i, j;
    Mat r;
    for (i = 0; i < n; i++)
        for (j = 0; j < m; j++) r[j * LD + i] = AT(a, i, j);
    mat_copy(r, t);
}

/* LU with partial pivoting (as LAPACK dgetrf: the largest magnitude in the column). Returns 0, or
 * 1 if a pivot is exactly zero. perm[i] is the row swapped with row i at step i. */
static int lu_factor(int n, double *a, int *perm, int *nswaps)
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
static int lu_solve(int n, const double *a_in, int m, double *b)
{
    Mat a;
    int perm[LD], nsw, i, j, k;
    mat_copy(a_in, a);
    if (lu_factor(n, a, perm, &nsw)) return 1;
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

static double det(int n, const double *a_in)
{
    Mat a;
    int perm[LD], nsw, i;
    double d = 1.0;
    mat_copy(a_in, a);
    if (lu_factor(n, a, perm, &nsw)) return 0.0;
    for (i = 0; i < n; i++) d *= AT(a, i, i);
    return (nsw % 2) ? -d : d;
}

/* Euclidean norm of a vector (stride st), scaled as LAPACK's dnrm2 to avoid overflow. */
static double nrm2(int n, const double *x, int st)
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
static void qr_full(int m, int n, const double *a_in, double *q, double *r)
{
    Mat a;
    double tau[LD];
    int k = m < n ? m : n, i, j, l;
    mat_copy(a_in, a);
    for (i = 0; i < k; i++) {
        /* dlarfg on a[i:, i] */
        double alpha = AT(a, i, i);
        double xnorm = nrm2(m - i - 1, &AT(a, i + 1 < m ? i + 1 : i, i), LD);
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
    mat_zero(r);
    for (i = 0; i < m; i++)
        for (j = i; j < n; j++) AT(r, i, j) = AT(a, i, j);
    /* dorg2r on the m x m matrix whose first n columns are a */
    {
        Mat g;
        mat_zero(g);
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
        mat_copy(g, q);
    }
}

/* ---- matrix exponential and zero-order hold ------------------------------------------------- */

void mgl_expm(int n, const double *A, double *E)
{
    Mat X, term, t2, e;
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
    mat_zero(X);
    {
        double sc = ldexp(1.0, s);
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) AT(X, i, j) = AT(A, i, j) / sc;
    }
    mat_eye(n, e);
    mat_eye(n, term);
    for (k = 1; k < 14; k++) {   /* ||X|| <= 1/4: the remainder is below 1e-17 */
        mat_mul(n, n, n, term, X, t2);
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) {
                AT(term, i, j) = AT(t2, i, j) / k;
                AT(e, i, j) += AT(term, i, j);
            }
    }
    for (k = 0; k < s; k++) {
        mat_mul(n, n, n, e, e, t2);
        mat_copy(t2, e);
    }
    mat_copy(e, E);
}

/* x' = A x + B u (n states, m inputs) -> Phi, Gam over Ts */
static void c2d(int n, int m, const double *A, const double *B, double Ts, double *Phi, double *Gam)
{
    Mat blk, e;
    int i, j;
    mat_zero(blk);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) AT(blk, i, j) = AT(A, i, j) * Ts;
        for (j = 0; j < m; j++) AT(blk, i, n + j) = AT(B, i, j) * Ts;
    }
    mgl_expm(n + m, blk, e);
    mat_zero(Phi);
    mat_zero(Gam);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) AT(Phi, i, j) = AT(e, i, j);
        for (j = 0; j < m; j++) AT(Gam, i, j) = AT(e, i, n + j);
    }
}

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
    Mat Wc, As, Wcs, P, phi, Ak, T;
    double s[LD], Bs[LD], col[LD], nxt[LD];
    double cre[LD + 1], cim[LD + 1];
    int i, j, k;
    /* controllability matrix of (A, B) and the scale of each state */
    for (i = 0; i < n; i++) col[i] = B[i * LD];
    mat_zero(Wc);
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
    mat_zero(As);
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) AT(As, i, j) = ((1.0 / s[i]) * AT(A, i, j)) * s[j];
        Bs[i] = (1.0 / s[i]) * B[i * LD];
    }
    memcpy(col, Bs, sizeof(double) * (size_t)n);
    mat_zero(Wcs);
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
    mat_zero(phi);
    mat_eye(n, Ak);                  /* As^0 */
    for (k = n; k >= 0; k--) {       /* c_k multiplies As^(n-k) */
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) AT(phi, i, j) += cre[k] * AT(Ak, i, j);
        mat_mul(n, n, n, Ak, As, T);
        mat_copy(T, Ak);
    }
    /* Fs = e_n^T Wcs^-1 phi */
    mat_copy(phi, P);
    if (lu_solve(n, Wcs, n, P)) return 1;
    for (j = 0; j < n; j++) F[j] = AT(P, n - 1, j) * (1.0 / s[j]);
    return 0;
}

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



int mgl_place_poles_knv0(int n, const double *A, const double *B, const double *poles_in,
                         int maxiter, double *K)
{
    Mat u, z, X, ker[LD], Q, R, tmp, mm, rhs;
    double poles[LD];
    const double rtol = 1e-3, sq_eps = sqrt(2.220446049250313e-16);
    int i, j, k, l, nb_try = 0, stop = 0;
    const int rank = 2;
    if (n < 3 || n > LD - 1) return 1;
    memcpy(poles, poles_in, sizeof(double) * (size_t)n);
    sort_ascending(n, poles);
    for (i = 1; i < n; i++)
        if (poles[i] == poles[i - 1]) return 1;   /* repeated more often than rank(B) = ... */
    /* step A: QR of B; u0 = u[:, :2], u1 = u[:, 2:], z = R[:2, :] */
    qr_full(n, rank, B, u, z);
    {
        /* rank(B) = 2 (as np.linalg.matrix_rank: singular values above max * n * eps) */
        double r00 = fabs(AT(z, 0, 0)), r11 = fabs(AT(z, 1, 1));
        double big = r00 > r11 ? r00 : r11;
        if (!(r11 > big * n * 2.220446049250313e-16 && r00 > 0.0)) return 1;
    }
    /* a basis of the space each pole's eigenvector may lie in, and the starting vectors */
    mat_zero(X);
    for (j = 0; j < n; j++) {
        Mat ps;
        double t[LD], nt;
        /* pole_space_j = (u1^T (A - p_j I))^T : n x (n - 2) */
        mat_zero(ps);
        for (i = 0; i < n; i++)          /* row i of the transpose = column i of u1^T (A - pI) */
            for (k = 0; k < n - rank; k++) {
                double acc = 0.0;
                for (l = 0; l < n; l++)
                    acc += AT(u, l, rank + k) * (AT(A, l, i) - (l == i ? poles[j] : 0.0));
                AT(ps, i, k) = acc;
            }
        qr_full(n, n - rank, ps, Q, R);
        mat_zero(ker[j]);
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
    /* KNV0 loop */
    while (nb_try < maxiter && !stop) {
        double detb = fabs(det(n, X)), d, cur;
        for (j = 0; j < n; j++) {
            Mat xn, pk;
            double y[LD], ny;
            int small = 1;
            /* X without column j, its full QR; the last column of Q is normal to the others */
            mat_zero(xn);
            for (i = 0; i < n; i++)
                for (k = 0, l = 0; k < n; k++)
                    if (k != j) AT(xn, i, l++) = AT(X, i, k);
            qr_full(n, n - 1, xn, Q, R);
            /* y = ker_j ker_j^T q */
            mat_zero(pk);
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
        d = fabs(det(n, X));
        if (d < sq_eps) d = sq_eps;
        cur = fabs((d - detb) / d);
        if (cur < rtol && d > sq_eps) stop = 1;
        nb_try++;
    }
    /* m = (X^-T diag(p) X^T)^T, gain = -z^-1 u0^T (m - A) */
    mat_transpose(n, n, X, tmp);               /* X^T */
    mat_zero(rhs);
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) AT(rhs, i, j) = poles[i] * AT(tmp, i, j);
    if (lu_solve(n, tmp, n, rhs)) return 1;    /* rhs = X^-T diag(p) X^T = m^T */
    mat_transpose(n, n, rhs, mm);
    mat_zero(rhs);
    for (i = 0; i < rank; i++)
        for (j = 0; j < n; j++) {
            double acc = 0.0;
            for (l = 0; l < n; l++) acc += AT(u, l, i) * (AT(mm, l, j) - AT(A, l, j));
            AT(rhs, i, j) = acc;
        }
    if (lu_solve(rank, z, n, rhs)) return 1;
    for (i = 0; i < rank; i++)
        for (j = 0; j < n; j++) AT(K, i, j) = -AT(rhs, i, j);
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

int mgl_design_dof(const MglDofModel *md, double Ts, double tau, int mode, int delay_steps,
                   int dob, int integral, const double observer_speeds[MGL_N_OBSERVER_SPEEDS],
                   MglDofDesign *out, char *msg, size_t len)
{
    Mat A, B, E, Phi, Gam, Pa, Ga, Ao, Bo, Phio, GEo, At, Bt, K;
    double F[LD], pre[LD], pim[LD], kre[4], kim[4], obs[LD], wc;
    double m = md->m, KA = md->K_A, KB = md->K_B, R = md->R, L = md->L;
    int n = 3, na, no, i, j, order;
    memset(out, 0, sizeof *out);
    /* eq. (12): x = (lift, lift rate, di) */
    mat_zero(A);
    mat_zero(B);
    mat_zero(E);
    AT(A, 0, 1) = 1.0;
    AT(A, 1, 0) = KA / m;
    AT(A, 1, 2) = KB / m;
    AT(A, 2, 1) = -KA / KB;
    AT(A, 2, 2) = -R / L;
    AT(B, 2, 0) = 1.0 / L;
    AT(E, 1, 0) = -1.0 / m;
    c2d(3, 1, A, B, Ts, Phi, Gam);
    /* controller: plant [+ delay state] [+ integral state] */
    mat_zero(Pa);
    mat_zero(Ga);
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
        Mat Icl, g;
        mat_zero(Icl);
        mat_zero(g);
        for (i = 0; i < na; i++) {
            for (j = 0; j < na; j++)
                AT(Icl, i, j) = (i == j ? 1.0 : 0.0) - (AT(Pa, i, j) - AT(Ga, i, 0) * F[j]);
            AT(g, i, 0) = AT(Ga, i, 0);
        }
        if (lu_solve(na, Icl, 1, g))
            return fail(msg, len, "the design without integral failed: singular DC gain");
        out->Kr = 1.0 / AT(g, 0, 0);
    }
    /* observer: plant [+ force and voltage disturbances], current estimator */
    mat_zero(Ao);
    mat_zero(Bo);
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
    c2d(no, 2, Ao, Bo, Ts, Phio, GEo);
    out->no = no;
    for (i = 0; i < no; i++) {
        for (j = 0; j < no; j++) out->Phi[i][j] = AT(Phio, i, j);
        out->Gam[i] = AT(GEo, i, 0);
        out->off[i] = AT(GEo, i, 1) * md->f_off;
    }
    wc = hypot(kre[0], kim[0]);
    for (i = 0; i < no; i++) obs[i] = exp(-wc * observer_speeds[i] * Ts);
    /* place_poles(Phio^T, (Co Phio)^T, obs): Co picks the lift (row 0) and the current (row 2) */
    mat_transpose(no, no, Phio, At);
    mat_zero(Bt);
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
    out->K_A = md->K_A;
    out->K_B = md->K_B;
    out->f_off = md->f_off;
    return 0;
}

/* maglev.design.interpolate_dofs: v = w0 c0, then v = v + w_j c_j (elementwise, in the order of
 * j, as numpy's); a coefficient equal at every node kept exactly (equal_at_nodes). */
#define MGL_INTERP(field)                                               \
    do {                                                                \
        double v_ = w[0] * d[0]->field;                                 \
        int same_ = 1;                                                  \
        for (j = 1; j < n; j++) {                                       \
            v_ = v_ + w[j] * d[j]->field;                               \
            same_ = same_ && d[j]->field == d[0]->field;                \
        }                                                               \
        out->field = same_ ? d[0]->field : v_;                          \
    } while (0)

void mgl_interpolate_dof(int n, const MglDofDesign *const d[], const double w[], MglDofDesign *out)
{
    int no = d[0]->no, r, k, j;
    memset(out, 0, sizeof *out);
    out->no = no;
    for (r = 0; r < no; r++) {
        for (k = 0; k < no; k++) MGL_INTERP(Phi[r][k]);
        MGL_INTERP(Gam[r]);
        MGL_INTERP(off[r]);
        MGL_INTERP(M[r][0]);
        MGL_INTERP(M[r][1]);
    }
    for (k = 0; k < 3; k++) MGL_INTERP(Fx[k]);
    MGL_INTERP(Fu);
    MGL_INTERP(Fw);
    MGL_INTERP(Kr);
    out->K_A = d[0]->K_A;
    out->K_B = d[0]->K_B;
    out->f_off = d[0]->f_off;
}
