/* The estimators' shared numerics: the C twin of maglev/numerics.py. */
#ifndef MGL_NUMERICS_H
#define MGL_NUMERICS_H

/** The largest system mgl_solve_ridged solves. */
#define MGL_SOLVE_MAX 5

/** x of (S + ridge I) x = q, S the upper triangle by rows of a symmetric positive definite n x n
 *  (n <= MGL_SOLVE_MAX), q n entries: Gaussian elimination without pivoting on the upper
 *  triangle. The operations of numerics.ridged_solver(n) in the same order (equal to the bit;
 *  tests/test_numerics.py). For the delay (n = 4), interval (n = 5) and coil (n = 3) regressions. */
void mgl_solve_ridged(int n, const double *S, const double *q, double ridge, double *x);

/** numerics.identification: the smallest ratio of a pivot of the unridged elimination of S (upper
 *  triangle by rows, n x n) to its diagonal entry, stopping at the first not above least. */
double mgl_identification(int n, const double *S, double least);

#endif
