/* Designs between the nodes of the design grid: the C twin of maglev/interpolation.py. */
#ifndef MGL_INTERPOLATION_H
#define MGL_INTERPOLATION_H

#include "design.h"

/** maglev.interpolation.interpolate_dofs for one degree of freedom: out = sum_j w[j] d[j],
 *  coefficient by coefficient (Phi, Gam, off, M, Fx, Fu, Fw, Kr), summed in the order of j, a
 *  coefficient equal at every node kept as it is; the observer order and K_A, K_B, f_off of d[0]. */
void mgl_interpolate_dof(int n, const MglDofDesign *const d[], const double w[], MglDofDesign *out);

#endif
