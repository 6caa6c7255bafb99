/* The law: one sample of the paper's controller for a given design (law.h), as maglev/law.py. */
#include "law.h"

#include <math.h>
#include <string.h>

#include "geometry.h"

double mgl_law_feedback(const MglDofDesign *D, const double *xh, double de_prev)
{
    return D->Fx[0] * xh[MGL_OBS_LIFT] + D->Fx[1] * xh[MGL_OBS_RATE] + D->Fx[2] * xh[MGL_OBS_DI] +
           D->Fu * de_prev;
}

/* Whether the observer's states after the first three hold over a sample: their rows of Phi
 * are the identity's, with no input and no offset (maglev.design.held_rows). */
static int held(const MglDofDesign *D, int no)
{
    int k, l;
    for (k = MGL_OBS_PLANT; k < no; k++) {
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
            if (hold && k >= MGL_OBS_PLANT) {     /* a held state is copied, as maglev.law.predict does */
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
        double r0 = d->g_op[j] - gv[j] - xb[MGL_OBS_LIFT];   /* measured lift minus predicted */
        double r1 = iv[j] - d->i_op[j] - xb[MGL_OBS_DI];     /* measured current deviation minus
                                                                predicted */
        for (k = 0; k < no; k++) xhat[j][k] = xb[k] + D->M[k][0] * r0 + D->M[k][1] * r1;
        for (; k < MGL_NO_MAX; k++) xhat[j][k] = 0.0;
    }
}

/* The semi-zero-power low-pass at the force that carries the present command with zero current
 * (eq. 25 solved for Flpf): the command then starts where it was (maglev.law._low_pass_start). */
static void low_pass_start(const MglLawDesign *d, MglLawState *s)
{
    int j;
    for (j = 0; j < 3; j++) {
        const MglDofDesign *D = &d->dofs[j];
        double last = j == 0 ? s->zstar : -(s->xhat[j][MGL_OBS_LIFT]);
        s->Flpf[j] = D->f_off - D->K_B * d->i_op[j] + D->K_A * (d->g_op[j] - last);
    }
}

void mgl_law_lift_references(const MglLawDesign *d, MglLawState *s,
                             double xhat[3][MGL_NO_MAX], double z_ref, int mode,
                             double lift_ref[3])
{
    int j;
    double zs;
    if (mode == MGL_SEMI_ZERO_POWER && d->observer) {
        for (j = 0; j < 3; j++) {
            const MglDofDesign *D = &d->dofs[j];
            s->Flpf[j] += d->lpf * (xhat[j][MGL_OBS_FORCE] - s->Flpf[j]);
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
                         const double lift_ref[3], int starting, double e_cmd[3])
{
    int j;
    for (j = 0; j < 3; j++) {
        const MglDofDesign *D = &d->dofs[j];
        double de_prev = s->e_prev[j] - d->e_op[j];
        double fb = mgl_law_feedback(D, xhat[j], de_prev);
        if (D->Fw == 0.0) {   /* eq. (17): preliminary gain, no integral */
            e_cmd[j] = D->Kr * lift_ref[j] - fb;
        } else {
            /* the starting sample: the integral part that gives the voltage just applied */
            if (starting) s->uI[j] = de_prev + fb;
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

int mgl_law_sample(const MglLawDesign *d, MglLawState *s, const double gv[3], const double iv[3],
                   const double currents[4], double z_ref, int mode, double coil[4])
{
    double xhat[3][MGL_NO_MAX], lift_ref[3], e_cmd[3], ev[3];
    int j, starting = s->mode < 0;
    if (!starting && mode != s->mode) return MGL_LAW_MODE_CHANGED;
    mgl_law_correct(d, s->xbar, gv, iv, xhat);                               /* 1 */
    if (starting && mode == MGL_SEMI_ZERO_POWER && d->observer) low_pass_start(d, s);
    mgl_law_lift_references(d, s, xhat, z_ref, mode, lift_ref);              /* 2 */
    mgl_law_control_law(d, s, xhat, lift_ref, starting, e_cmd);              /* 3 */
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
    s->Fd = d->observer ? xhat[0][MGL_OBS_FORCE] : 0.0;
    s->mode = mode;
    for (j = 0; j < 4; j++) s->out[j] = coil[j];
    return MGL_LAW_OK;
}

/* ---- the state's life beside the sample ---------------------------------------------------- */

void mgl_law_rest(MglLawState *s, double g_op, double i_op, double gap, double current,
                  double voltage)
{
    int k;
    memset(s, 0, sizeof *s);
    s->mode = -1;
    s->xbar[0][MGL_OBS_LIFT] = g_op - gap;
    s->xbar[0][MGL_OBS_DI] = current - i_op;
    memcpy(s->xhat, s->xbar, sizeof s->xhat);
    s->e_prev[0] = voltage;
    s->zstar = gap;
    for (k = 0; k < 4; k++) s->out[k] = voltage;
}

void mgl_law_start(MglLawState *s, const double gv[3], const double iv[3])
{
    int j;
    for (j = 1; j < 3; j++) {
        s->xbar[j][MGL_OBS_LIFT] = -gv[j];
        s->xbar[j][MGL_OBS_DI] = iv[j];
    }
    s->zstar = gv[0];
}

void mgl_law_repredict(const MglLawDesign *d, MglLawState *s, const double acting[4])
{
    double ev[3];
    mgl_to_virtual(acting, ev);
    mgl_law_predict(d, s->xhat, ev, s->xbar);
}

int mgl_law_switch(const MglLawDesign *old, const MglLawDesign *new_design, MglLawState *s,
                   int mode)
{
    double old_fb[3], dg = new_design->g_op[0] - old->g_op[0];
    double di = old->i_op[0] - new_design->i_op[0];
    int j;
    if (mode < MGL_GAP_LENGTH || mode > MGL_SEMI_ZERO_POWER) return MGL_LAW_BAD_MODE;
    if (s->mode < 0) return MGL_LAW_NOT_STARTED;
    for (j = 0; j < 3; j++)
        old_fb[j] = mgl_law_feedback(&old->dofs[j], s->xhat[j], s->e_prev[j] - old->e_op[j]);
    /* the vertical estimates re-expressed about the new operating point */
    s->xbar[0][MGL_OBS_LIFT] += dg;
    s->xbar[0][MGL_OBS_DI] += di;
    s->xhat[0][MGL_OBS_LIFT] += dg;
    s->xhat[0][MGL_OBS_DI] += di;
    for (j = 0; j < 3; j++) {
        double new_fb = mgl_law_feedback(&new_design->dofs[j], s->xhat[j],
                                         s->e_prev[j] - new_design->e_op[j]);
        /* u: the integral part, or for a law without integral the part that gave the voltage */
        double u = old->dofs[j].Fw == 0.0 ? (s->e_prev[j] - old->e_op[j]) + old_fb[j] : s->uI[j];
        s->uI[j] = u + (new_fb - old_fb[j] + old->e_op[j] - new_design->e_op[j]);
    }
    /* entering semi-zero-power control: the low-pass at the force that carries the command */
    if (mode == MGL_SEMI_ZERO_POWER && s->mode != MGL_SEMI_ZERO_POWER && new_design->observer)
        low_pass_start(new_design, s);
    s->mode = mode;
    return MGL_LAW_OK;
}

double mgl_law_estimate(const MglLawState *s, int dof, int state)
{
    if (dof < 0 || dof > 2 || state < 0 || state >= MGL_NO_MAX) return 0.0;
    return s->xhat[dof][state];
}
