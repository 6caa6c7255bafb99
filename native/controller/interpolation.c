/* Designs between the nodes of the design grid: a port of maglev/interpolation.py. */
#include "interpolation.h"

#include <string.h>

/* maglev.interpolation.interpolate_dofs: v = w0 c0, then v = v + w_j c_j (elementwise, in the order of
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
