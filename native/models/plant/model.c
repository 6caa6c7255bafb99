/* MaglevPlantC's equations: maglev/plant.py in C, with the same order of operations.
 *
 * State: the pose (z, theta, phi), its rates and the four coils' flux linkages. Per pole: the
 * gap from the pose, the attractive force c (N lambda_k / (L (z0 + l_PM)))^2 (calibrated by
 * k_force, see native/common/magnet.h), the contact force of the track or a landing stop, the
 * coil's dlambda/dt = e - R i; with a leakage part of the inductance (parameter leakage, 0 the
 * paper's model) the current and force come from the flux linkage as in maglev/magnet.py. Rigid body M q'' = Q with the payload's mass in M (Sherman-Morrison);
 * a payload that makes M not positive definite (a negative total mass) refuses the step.
 * A communication step h is cut into ceil(h / h_max) equal classical Runge-Kutta steps.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_core.h"
#include "geometry.h"
#include "maglev_params.h"
#include "magnet.h"

/* contact stiffness of one pole against the track or a stop [N/m] and its damping [N s/m]
 * (maglev.plant.CONTACT_STIFFNESS, CONTACT_DAMPING = sqrt(2e6 * 6.7)) */
#define CONTACT_STIFFNESS 2e6

static double contact_damping(void) { return sqrt(CONTACT_STIFFNESS * 6.7); }

/* the inputs held over a step, and the inverse mass matrix they give */
typedef struct {
    double e[4], F_z, T_alpha, T_beta, m_load, x_load, y_load;
    double minv[3][3];
} Inputs;

static void params_of(const FmuInstance *inst, MglPlantParams *p)
{
    p->m = R(m);
    p->J_alpha = R(J_alpha);
    p->J_beta = R(J_beta);
    p->N = R(N);
    p->R = R(R);
    p->L = R(L);
    p->S = R(S);
    p->E_PM = R(E_PM);
    p->l_PM = R(l_PM);
    p->z0 = R(z0);
    p->d = R(d);
    p->k_force = R(k_force);
}

/* force of the track (+, pushing down) or a landing stop (-, pushing up) on a pole [N] */
static double contact(double gap, double rate)
{
    double c;
    if (gap < MGL_GAP_TRACK) {
        c = CONTACT_STIFFNESS * (MGL_GAP_TRACK - gap) - contact_damping() * rate;
        return c > 0.0 ? c : 0.0;
    }
    if (gap > MGL_GAP_STOPS) {
        c = CONTACT_STIFFNESS * (gap - MGL_GAP_STOPS) + contact_damping() * rate;
        return -(c > 0.0 ? c : 0.0);
    }
    return 0.0;
}

/* M = diag(m, Ja, Jb) + m_load v v^T, v = (1, -x_load, -y_load): its inverse (Sherman-Morrison).
 * 0, or 1 with msg saying why: M is not positive definite (den <= 0; with the payload at the
 * centre, iff the total mass m + m_load is not positive), as MaglevPlant._inverse_mass refuses. */
static int inverse_mass(const FmuInstance *inst, Inputs *u, char *msg, size_t len)
{
    const ModelData *md = &inst->core.model;
    double dg[3], v[3], w[3], den;
    int i, j;
    dg[0] = md->inv_m;
    dg[1] = md->inv_Ja;
    dg[2] = md->inv_Jb;
    v[0] = 1.0;
    v[1] = -u->x_load;
    v[2] = -u->y_load;
    for (i = 0; i < 3; i++) w[i] = dg[i] * v[i];
    den = 1.0 + u->m_load * (v[0] * w[0] + v[1] * w[1] + v[2] * w[2]);
    if (!(den > 0.0)) {
        char ml[40], xl[40], yl[40];
        mgl_repr_double(u->m_load, ml, sizeof ml);
        mgl_repr_double(u->x_load, xl, sizeof xl);
        mgl_repr_double(u->y_load, yl, sizeof yl);
        snprintf(msg, len, "input m_load = %s kg at (x_load, y_load) = (%s, %s) m is physically "
                 "impossible: the total mass m + m_load = %g kg (and the inertia with it) is not "
                 "positive", ml, xl, yl, R(m) + u->m_load);
        return 1;
    }
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            u->minv[i][j] = (i == j ? dg[i] : 0.0) - u->m_load * w[i] * w[j] / den;
    return 0;
}

/* E_k + N i_k [A] and the force [N] of pole k with leakage, from its flux linkage lam [Wb] and gap
 * g [m] (maglev.plant.MaglevPlant._leaky_poles: (E + N i) / (gap + l_PM) = (N lam + l L E_k) /
 * ((1 - l) F + l L (gap + l_PM)), maglev/magnet.py's leaky_mmf) */
static void leaky_pole(const ModelData *md, double lam, double g, int k, double *mmf, double *f)
{
    double gl = (g > 0.0 ? g : 0.0) + md->lp;
    double per_length = (md->N * lam + md->aE[k]) / (md->F1 + md->a * gl);
    *mmf = per_length * gl;
    *f = md->cf * per_length * per_length;
}

static void derivative(const ModelData *md, const double *x, const Inputs *u, double *dx)
{
    const double z = x[0], th = x[1], ph = x[2], dz = x[3], dth = x[4], dph = x[5];
    const double lp = md->lp, Rc = md->R, nf = md->nf, cf = md->cf, d = md->d, invN = md->invN;
    double a = d * th, b = d * ph;
    double g[4], mmf[4], f[4], Qz, Qa, Qb, ml;
    int k;
    g[0] = z + a + b;
    g[1] = z - a + b;
    g[2] = z - a - b;
    g[3] = z + a - b;
    for (k = 0; k < 4; k++) {
        if (md->leak == 0.0) {
            double nl = nf * x[6 + k];
            mmf[k] = nl * ((g[k] > 0.0 ? g[k] : 0.0) + lp); /* E_k + N i_k */
            f[k] = cf * (nl * nl);
        } else {
            leaky_pole(md, x[6 + k], g[k], k, &mmf[k], &f[k]);
        }
        dx[6 + k] = u->e[k] - Rc * (mmf[k] - md->E[k]) * invN;
    }
    if (!(MGL_GAP_TRACK <= g[0] && g[0] <= MGL_GAP_STOPS && MGL_GAP_TRACK <= g[1] && g[1] <= MGL_GAP_STOPS &&
          MGL_GAP_TRACK <= g[2] && g[2] <= MGL_GAP_STOPS && MGL_GAP_TRACK <= g[3] && g[3] <= MGL_GAP_STOPS))
        for (k = 0; k < 4; k++) f[k] = f[k] - contact(g[k], dz - md->xk[k] * dth - md->yk[k] * dph);
    ml = u->m_load;
    Qz = md->weight + ml * MGL_G + u->F_z - (f[0] + f[1] + f[2] + f[3]);
    Qa = u->T_alpha - ml * MGL_G * u->x_load + d * (-f[0] + f[1] + f[2] - f[3]);
    Qb = u->T_beta - ml * MGL_G * u->y_load + d * (-f[0] - f[1] + f[2] + f[3]);
    dx[0] = dz;
    dx[1] = dth;
    dx[2] = dph;
    if (ml == 0.0) {
        dx[3] = Qz * md->inv_m;
        dx[4] = Qa * md->inv_Ja;
        dx[5] = Qb * md->inv_Jb;
    } else {
        dx[3] = u->minv[0][0] * Qz + u->minv[0][1] * Qa + u->minv[0][2] * Qb;
        dx[4] = u->minv[1][0] * Qz + u->minv[1][1] * Qa + u->minv[1][2] * Qb;
        dx[5] = u->minv[2][0] * Qz + u->minv[2][1] * Qa + u->minv[2][2] * Qb;
    }
}

/* the outputs of the present state */
static void outputs(FmuInstance *inst)
{
    const ModelData *md = &inst->core.model;
    const double *x = md->x;
    double a = md->d * x[1], b = md->d * x[2], g[4], cur[4], F = 0.0, P = 0.0, gmin, gmax;
    int k;
    g[0] = x[0] + a + b;
    g[1] = x[0] - a + b;
    g[2] = x[0] - a - b;
    g[3] = x[0] + a - b;
    for (k = 0; k < 4; k++) {
        if (md->leak == 0.0) {
            double nl = md->nf * x[6 + k];
            cur[k] = (nl * ((g[k] > 0.0 ? g[k] : 0.0) + md->lp) - md->E[k]) * md->invN;
            F += md->cf * (nl * nl);
        } else {
            double mmf, f;
            leaky_pole(md, x[6 + k], g[k], k, &mmf, &f);
            cur[k] = (mmf - md->E[k]) * md->invN;
            F += f;
        }
        P += md->R * cur[k] * cur[k];
    }
    R(gap1) = g[0]; R(gap2) = g[1]; R(gap3) = g[2]; R(gap4) = g[3];
    R(i1) = cur[0]; R(i2) = cur[1]; R(i3) = cur[2]; R(i4) = cur[3];
    R(z) = x[0];
    R(theta) = x[1];
    R(phi) = x[2];
    R(dz) = x[3];
    R(F_mag) = F;
    R(P_coil) = P;
    gmin = fmin(fmin(g[0], g[1]), fmin(g[2], g[3]));
    gmax = fmax(fmax(g[0], g[1]), fmax(g[2], g[3]));
    I(contact) = gmin <= MGL_GAP_TRACK ? 1 : gmax >= MGL_GAP_STOPS ? 2 : 0;
}

int model_initialize(FmuInstance *inst, char *msg, size_t len)
{
    ModelData *md = &inst->core.model;
    MglPlantParams p;
    const double pm[4] = {R(pm_scale1), R(pm_scale2), R(pm_scale3), R(pm_scale4)};
    int k;
    params_of(inst, &p);
    /* each parameter's range is checked when it is set; MagnetParameters.validate again here */
    if (mgl_plant_params_validate(&p, msg, len)) return 1;
    memset(md, 0, sizeof *md);
    md->lp = p.l_PM;
    md->R = p.R;
    md->nf = p.N / mgl_flux_constant(&p);
    md->cf = mgl_force_constant(&p);
    md->d = p.d;
    md->leak = R(leakage);
    md->N = p.N;
    md->a = md->leak * p.L;
    md->F1 = (1.0 - md->leak) * mgl_flux_constant(&p);
    for (k = 0; k < 4; k++) {
        md->E[k] = pm[k] * p.E_PM;
        md->aE[k] = md->a * md->E[k];
        md->xk[k] = p.d * MGL_S_A[k];
        md->yk[k] = p.d * MGL_S_B[k];
        md->x[6 + k] = mgl_flux_from_current(&p, 0.0, R(z_start), pm[k], md->leak);
    }
    md->invN = 1.0 / p.N;
    md->weight = p.m * MGL_G;
    md->inv_m = 1.0 / p.m;
    md->inv_Ja = 1.0 / p.J_alpha;
    md->inv_Jb = 1.0 / p.J_beta;
    md->h_max = R(h_max);
    md->x[0] = R(z_start);
    outputs(inst);
    return 0;
}

int model_do_step(FmuInstance *inst, double t, double h, char *msg, size_t len)
{
    ModelData *md = &inst->core.model;
    Inputs u;
    double x[10], k1[10], k2[10], k3[10], k4[10], y[10], dt, h2, h6;
    long n, s;
    int i;
    (void)t;
    u.e[0] = R(e1); u.e[1] = R(e2); u.e[2] = R(e3); u.e[3] = R(e4);
    u.F_z = R(F_z);
    u.T_alpha = R(T_alpha);
    u.T_beta = R(T_beta);
    u.m_load = R(m_load);
    u.x_load = R(x_load);
    u.y_load = R(y_load);
    if (u.m_load != 0.0 && inverse_mass(inst, &u, msg, len)) return 1;
    n = (long)ceil(h / md->h_max - 1e-9);
    if (n < 1) n = 1;
    dt = h / (double)n;
    h2 = 0.5 * dt;
    h6 = dt / 6.0;
    memcpy(x, md->x, sizeof x);
    for (s = 0; s < n; s++) {
        derivative(md, x, &u, k1);
        for (i = 0; i < 10; i++) y[i] = x[i] + h2 * k1[i];
        derivative(md, y, &u, k2);
        for (i = 0; i < 10; i++) y[i] = x[i] + h2 * k2[i];
        derivative(md, y, &u, k3);
        for (i = 0; i < 10; i++) y[i] = x[i] + dt * k3[i];
        derivative(md, y, &u, k4);
        for (i = 0; i < 10; i++) x[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
    memcpy(md->x, x, sizeof x);
    outputs(inst);
    return 0;
}
