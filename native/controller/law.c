/* The law: one sample of the paper's controller for a given design (law.h), as maglev/law.py. */
#include "law.h"

#include <math.h>

#include "geometry.h"

double mgl_law_feedback(const MglDofDesign *D, const double *xh, double de_prev)
{
    return D->Fx[0] * xh[0] + D->Fx[1] * xh[1] + D->Fx[2] * xh[2] + D->Fu * de_prev;
}

/* Whether the observer's states after the first three hold over a sample: their rows of Phi
 * are the identity's, with no input and no offset (maglev.design.held_rows). */
static int held(const MglDofDesign *D, int no)
{
    int k, l;
    for (k = 3; k < no; k++) {
        if (D->Gam[k] != 0.0 || D->off[k] != 0.0) return 0;
        for (l = 0; l < no; l++)
            if (D->Phi[k][l] != (l == k ? 1.0 : 0.0)) return 0;
    }
    return 1;
}

void mgl_law_predict(const MglLawDesign *d, double xhat[3][MGL_NO_MAX],
                     const double acting[3], double xbar[3][MGL_NO_MAX])
{
    int j, k, l, no = d->no;
    for (j = 0; j < 3; j++) {
        const MglDofDesign *D = &d->dofs[j];
        double de = acting[j] - d->e_op[j];
        int hold = held(D, no);
        for (k = 0; k < no; k++) {
            double s = 0.0;
            if (hold && k >= 3) {     /* a held state is copied, as maglev.law.predict does */
                xbar[j][k] = xhat[j][k];
                continue;
            }
            for (l = 0; l < no; l++) s += D->Phi[k][l] * xhat[j][l];
            xbar[j][k] = s + D->Gam[k] * de + D->off[k];
        }
    }
}

void mgl_law_correct(const MglLawDesign *d, double xbar[3][MGL_NO_MAX], const double gv[3],
                     const double iv[3], double xhat[3][MGL_NO_MAX])
{
    int j, k, no = d->no;
    for (j = 0; j < 3; j++) {
        const MglDofDesign *D = &d->dofs[j];
        const double *xb = xbar[j];
        double r0 = d->g_op[j] - gv[j] - xb[0];   /* measured lift minus predicted */
        double r1 = iv[j] - d->i_op[j] - xb[2];   /* measured current deviation minus predicted */
        for (k = 0; k < no; k++) xhat[j][k] = xb[k] + D->M[k][0] * r0 + D->M[k][1] * r1;
        for (; k < MGL_NO_MAX; k++) xhat[j][k] = 0.0;
    }
}

void mgl_law_lift_references(const MglLawDesign *d, MglLawState *s,
                             double xhat[3][MGL_NO_MAX], double z_ref, int mode,
                             int bumpless, double lift_ref[3])
{
    int j;
    double zs;
    if (mode == MGL_SEMI_ZERO_POWER && d->observer) {
        for (j = 0; j < 3; j++) {
            const MglDofDesign *D = &d->dofs[j];
            if (bumpless) {
                /* the command starts where the last one was */
                double last = j == 0 ? s->zstar : -(s->xhat[j][0]);
                s->Flpf[j] = D->f_off - D->K_B * d->i_op[j] + D->K_A * (d->g_op[j] - last);
            }
            s->Flpf[j] += d->lpf * (xhat[j][3] - s->Flpf[j]);
            /* eq. (25): the lift at which the current would be i* = 0 */
            zs = d->g_op[j] - (s->Flpf[j] - D->f_off + D->K_B * d->i_op[j]) / D->K_A;
            if (j == 0) zs = zs < d->z_min ? d->z_min : (zs > d->z_max ? d->z_max : zs);
            lift_ref[j] = d->g_op[j] - zs;
        }
        return;
    }
    zs = isfinite(z_ref) ? (z_ref < d->z_min ? d->z_min : (z_ref > d->z_max ? d->z_max : z_ref))
                         : s->zstar;
    lift_ref[0] = d->g_op[0] - zs;
    lift_ref[1] = 0.0;
    lift_ref[2] = 0.0;
}

void mgl_law_control_law(const MglLawDesign *d, MglLawState *s, double xhat[3][MGL_NO_MAX],
                         const double lift_ref[3], int bumpless, double e_cmd[3])
{
    int j;
    for (j = 0; j < 3; j++) {
        const MglDofDesign *D = &d->dofs[j];
        double de_prev = s->e_prev[j] - d->e_op[j];
        double fb = mgl_law_feedback(D, xhat[j], de_prev);
        if (D->Fw == 0.0) {   /* eq. (17): preliminary gain, no integral */
            e_cmd[j] = D->Kr * lift_ref[j] - fb;
        } else {
            /* bumpless: the integral part that gives the voltage just applied */
            if (bumpless) s->uI[j] = de_prev + fb;
            e_cmd[j] = s->uI[j] - fb;
        }
    }
}

void mgl_law_limit(const MglLawDesign *d, const double e_cmd[3], const double currents[4],
                   double lim[4])
{
    double coil[4], emax = d->e_max, slope = d->limit[0], lo0 = d->limit[1], hi0 = d->limit[2];
    int k;
    mgl_to_poles(e_cmd[0] + d->e_op[0], e_cmd[1] + d->e_op[1], e_cmd[2] + d->e_op[2], coil);
    for (k = 0; k < 4; k++) {
        /* the voltage that would take the current to its limit in current_limit_tau */
        double ek = coil[k], i = currents[k];
        double lo_raw = slope * i + lo0, hi_raw = slope * i + hi0;
        double lo = lo_raw > -emax ? lo_raw : -emax;
        double hi = hi_raw < emax ? hi_raw : emax;
        /* a current so far beyond a limit that even the full voltage cannot bring it back in
         * current_limit_tau: the full voltage against it */
        if (lo > hi) lo = hi = hi_raw < -emax ? -emax : emax;
        lim[k] = ek < lo ? lo : (ek > hi ? hi : ek);
    }
}

void mgl_law_integrate(const MglLawDesign *d, MglLawState *s, const double ev[3],
                       const double e_cmd[3], const double gv[3], const double iv[3],
                       const double lift_ref[3], int mode)
{
    int j, zero_power = mode == MGL_ZERO_POWER;
    for (j = 0; j < 3; j++) {
        const MglDofDesign *D = &d->dofs[j];
        if (D->Fw != 0.0) {
            double err = zero_power ? iv[j] : (d->g_op[j] - gv[j]) - lift_ref[j];
            s->uI[j] += (ev[j] - d->e_op[j]) - e_cmd[j] - D->Fw * d->period * err;
        }
    }
}

void mgl_law_sample(const MglLawDesign *d, MglLawState *s, const double gv[3], const double iv[3],
                    const double currents[4], double z_ref, int mode, int bumpless,
                    double coil[4])
{
    double xhat[3][MGL_NO_MAX], lift_ref[3], e_cmd[3], ev[3];
    int j;
    mgl_law_correct(d, s->xbar, gv, iv, xhat);                               /* 1 */
    mgl_law_lift_references(d, s, xhat, z_ref, mode, bumpless, lift_ref);    /* 2 */
    mgl_law_control_law(d, s, xhat, lift_ref, bumpless, e_cmd);              /* 3 */
    mgl_law_limit(d, e_cmd, currents, coil);                                 /* 4 */
    mgl_to_virtual(coil, ev);
    mgl_law_integrate(d, s, ev, e_cmd, gv, iv, lift_ref, mode);              /* 5 */
    mgl_law_predict(d, xhat, d->delay ? s->e_prev : ev, s->xbar);            /* 6 */
    /* 7: what the sample leaves */
    for (j = 0; j < 3; j++) {
        int k;
        for (k = 0; k < MGL_NO_MAX; k++) s->xhat[j][k] = xhat[j][k];
        s->e_prev[j] = ev[j];
    }
    s->zstar = mode == MGL_ZERO_POWER ? gv[0] : d->g_op[0] - lift_ref[0];
    s->Fd = d->observer ? xhat[0][3] : 0.0;
    s->mode = mode;
    for (j = 0; j < 4; j++) s->out[j] = coil[j];
}
