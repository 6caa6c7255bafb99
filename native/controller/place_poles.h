/* scipy.signal.place_poles(A, B, poles, method="KNV0", maxiter, rtol = 1e-3) for real poles,
 * with Householder QR as LAPACK's (the starting vectors decide the result, since five iterations
 * do not forget their start). */
#ifndef MGL_PLACE_POLES_H
#define MGL_PLACE_POLES_H

#include "linalg.h"

/** The gain K (2 x n, leading dimension MGL_LD) with eig(A - B K) = poles, for 3 <= n <= 7 states,
 *  two inputs and distinct real poles. 0, or 1 when the poles cannot be placed. */
int mgl_place_poles_knv0(int n, const double *A, const double *B, const double *poles, int maxiter,
                         double *K);

#endif
