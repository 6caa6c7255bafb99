/* Small dense linear algebra for the designs: row-major blocks of double[MGL_LD * MGL_LD]
 * (element (i, j) at i * MGL_LD + j), no allocation. LU with partial pivoting as LAPACK's dgetrf,
 * Householder QR as dgeqr2/dorg2r (scipy.linalg.qr's), the matrix exponential by scaling and
 * squaring of a 13-term Taylor series. */
#ifndef MGL_LINALG_H
#define MGL_LINALG_H

/** Leading dimension of every matrix. */
#define MGL_LD 8
/** Element (i, j) of the matrix a. */
#define MGL_AT(a, i, j) ((a)[(i) * MGL_LD + (j)])

typedef double MglMat[MGL_LD * MGL_LD];

void mgl_mat_zero(MglMat a);
void mgl_mat_eye(int n, MglMat a);
/** c = a (n x k) b (k x m); c may not alias a or b. */
void mgl_mat_mul(int n, int k, int m, const double *a, const double *b, double *c);
void mgl_mat_copy(const double *a, double *b);
/** t = a^T for a n x m (t may alias a). */
void mgl_mat_transpose(int n, int m, const double *a, double *t);
/** LU with partial pivoting of the n x n a in place; perm[i] the row swapped with row i at step
 *  i, *nswaps their number. 0, or 1 if a pivot is exactly zero. */
int mgl_lu_factor(int n, double *a, int *perm, int *nswaps);
/** Solve a x = b for m right-hand sides (b n x m, overwritten by x). 0, or 1 if singular. */
int mgl_lu_solve(int n, const double *a_in, int m, double *b);
/** Determinant of the n x n a (0 if a pivot is zero). */
double mgl_det(int n, const double *a_in);
/** Euclidean norm of n entries of x, stride st, scaled as LAPACK's dnrm2. */
double mgl_nrm2(int n, const double *x, int st);
/** Full Householder QR of the m x n a (m <= MGL_LD): q (m x m), r (m x n). */
void mgl_qr_full(int m, int n, const double *a_in, double *q, double *r);
/** Matrix exponential of the n x n matrix A (n <= MGL_LD) into E. */
void mgl_expm(int n, const double *A, double *E);
/** Zero-order hold of x' = A x + B u (n states, m inputs) over Ts [s]: Phi, Gam. */
void mgl_c2d(int n, int m, const double *A, const double *B, double Ts, double *Phi, double *Gam);

#endif
