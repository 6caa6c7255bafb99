/* The estimators' shared numerics: a port of maglev/numerics.py. */
#include "numerics.h"

void mgl_solve_ridged(int n, const double *S, const double *q, double ridge, double *x)
{
    double A[MGL_SOLVE_MAX][MGL_SOLVE_MAX], b[MGL_SOLVE_MAX];
    int i, j, k, r = 0;
    for (i = 0; i < n; i++) {
        for (j = i; j < n; j++) A[i][j] = S[r++];
        A[i][i] += ridge;
        b[i] = q[i];
    }
    for (k = 0; k < n; k++)
        for (i = k + 1; i < n; i++) {
            double l = A[k][i] / A[k][k];
            for (j = i; j < n; j++) A[i][j] -= l * A[k][j];
            b[i] -= l * b[k];
        }
    for (i = n - 1; i >= 0; i--) {
        double v = b[i];
        for (j = i + 1; j < n; j++) v -= A[i][j] * x[j];
        x[i] = v / A[i][i];
    }
}

double mgl_identification(int n, const double *S, double least)
{
    double A[MGL_SOLVE_MAX][MGL_SOLVE_MAX], diag[MGL_SOLVE_MAX], worst = 1.0, ratio;
    int i, j, k, r = 0;
    for (i = 0; i < n; i++) {
        for (j = i; j < n; j++) A[i][j] = S[r++];
        diag[i] = A[i][i];
    }
    for (k = 0; k < n; k++) {
        if (!(diag[k] > 0.0)) return 0.0;
        ratio = A[k][k] / diag[k];
        if (ratio < worst) worst = ratio;
        if (!(ratio > least)) return worst;
        for (i = k + 1; i < n; i++) {
            double l = A[k][i] / A[k][k];
            for (j = i; j < n; j++) A[i][j] -= l * A[k][j];
        }
    }
    return worst;
}
