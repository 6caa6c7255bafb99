/* The native controller law, a port of maglev/controller.py (see maglev_controller.h and the
 * Python module's docstring for the law and the reasons behind it). Coordinates are the paper's:
 * lift = g_op - gap, di = i - i_op, F_d positive downward. */
#include "maglev_controller.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "geometry.h"

/* "input NAMEk = VALUE is not a finite number" */
static int refuse_input(char *msg, size_t len, const char *name, int k, double v)
{
    char vs[40];
    mgl_repr_double(v, vs, sizeof vs);
    if (msg && len) snprintf(msg, len, "input %s%d = %s is not a finite number", name, k, vs);
    return 1;
}

void mgl_controller_default_params(MglControllerParams *p)
{
    memset(p, 0, sizeof *p);
    mgl_plant_params_default(&p->nominal);
    p->Ts = 1e-3;
    p->tau = 0.05;
    p->fc = 0.5;
    p->e_max = 24.0;
    p->delay_steps = MGL_DELAY_AUTO;
    p->observer = 1;
    p->integral = 1;
    p->adapt_coil = 1;
    p->z_min = 4e-3;
    p->z_max = 10e-3;
    p->i_min = -0.8 * p->nominal.E_PM / p->nominal.N;
    p->i_max = 15.0;
    p->gap_sensor_min = MGL_SENSOR_MIN;
    p->gap_sensor_max = MGL_SENSOR_MAX;
}

/* ---- gain schedule ------------------------------------------------------------------------- */

static void cell_of(const MglController *c, double gap, double current, int cell[2])
{
    /* min(max(x, lo), hi) as the Python's, then round() (half to even) */
    double g = gap, i = current;
    g = 3e-3 > g ? 3e-3 : g;
    g = 11e-3 < g ? 11e-3 : g;
    i = c->p.i_min > i ? c->p.i_min : i;
    i = c->p.i_max < i ? c->p.i_max : i;
    cell[0] = (int)nearbyint(g / MGL_CELL_GAP);
    cell[1] = (int)nearbyint(i / MGL_CELL_CURRENT);
}

static void sync_designs(MglController *c)
{
    c->g_op = c->cell[0] * MGL_CELL_GAP;
    c->i_op = c->cell[1] * MGL_CELL_CURRENT;
    c->e_op[0] = c->model.R * c->i_op;
    c->e_op[1] = 0.0;
    c->e_op[2] = 0.0;
    c->design_valid[0] = c->design_valid[1] = 0;
}

/* The model of the coil adopted (c->coil): the designs, the current limiter, the operating point
 * (MaglevController._set_model; the L and R of ControllerConfig.with_coil's
 * dataclasses.replace(params, L=p.L * coil[0], R=p.R * coil[1])). */
static void set_model(MglController *c)
{
    const MglPlantParams *n = &c->p.nominal;
    double a;
    c->model = *n;
    if (!(c->coil[0] == 1.0 && c->coil[1] == 1.0)) {
        c->model.L = n->L * c->coil[0];
        c->model.R = n->R * c->coil[1];
    }
    a = c->model.L / MGL_CURRENT_LIMIT_TAU;
    c->limit[0] = c->model.R - a;
    c->limit[1] = a * c->p.i_min;
    c->limit[2] = a * c->p.i_max;
    sync_designs(c);
}

/* The three degrees of freedom's designs for mode in the present cell (computed on first use). */
static const MglDofDesign *designs(MglController *c, int mode, char *msg, size_t len)
{
    int kind = mode == MGL_ZERO_POWER;
    if (!c->design_valid[kind]) {
        const MglControllerParams *p = &c->p;
        int integral = p->integral || mode == MGL_ZERO_POWER, j;
        MglDofModel md[3];
        for (j = 0; j < 3; j++) {
            mgl_dof_model(&c->model, j, c->g_op, c->i_op, &md[j]);
            /* the tilts share their design when their models are equal (as the Python's cache) */
            if (j == 2 && memcmp(&md[2], &md[1], sizeof md[1]) == 0) {
                c->design[kind][2] = c->design[kind][1];
                continue;
            }
            if (mgl_design_dof(&md[j], c->period, p->tau, kind ? MGL_ZERO_POWER : MGL_GAP_LENGTH,
                               c->delay, p->observer, integral, &c->design[kind][j], msg, len))
                return NULL;
            c->n_designs++;
        }
        c->design_valid[kind] = 1;
    }
    return c->design[kind];
}

static double feedback(const MglController *c, const MglDofDesign *D, int j, const double *xh)
{
    double de_prev = c->e_prev[j] - c->e_op[j];
    return D->Fx[0] * xh[0] + D->Fx[1] * xh[1] + D->Fx[2] * xh[2] + D->Fu * de_prev;
}

/* Follow the operating point; on a change of cell carry the control law over (velocity form). */
static int reschedule(MglController *c, double gz, double iz, int mode, char *msg, size_t len)
{
    double a = c->sched_a, g_c, i_c, old_fb[3], old_eop[3];
    int nw[2], old_cell[2], j;
    const MglDofDesign *D;
    c->sched[0] += a * (gz - c->sched[0]);
    c->sched[1] += a * (iz - c->sched[1]);
    if (!c->p.integral && mode != MGL_ZERO_POWER)
        return 0;   /* the law without integral keeps the design of the cell it started in */
    g_c = c->cell[0] * MGL_CELL_GAP;
    i_c = c->cell[1] * MGL_CELL_CURRENT;
    if (fabs(c->sched[0] - g_c) <= MGL_HYSTERESIS * MGL_CELL_GAP &&
        fabs(c->sched[1] - i_c) <= MGL_HYSTERESIS * MGL_CELL_CURRENT)
        return 0;
    cell_of(c, c->sched[0], c->sched[1], nw);
    if (nw[0] == c->cell[0] && nw[1] == c->cell[1]) return 0;
    D = designs(c, mode, msg, len);
    if (!D) return -1;
    for (j = 0; j < 3; j++) old_fb[j] = feedback(c, &D[j], j, c->xhat[j]);
    memcpy(old_eop, c->e_op, sizeof old_eop);
    old_cell[0] = c->cell[0];
    old_cell[1] = c->cell[1];
    c->cell[0] = nw[0];
    c->cell[1] = nw[1];
    sync_designs(c);
    D = designs(c, mode, msg, len);
    if (!D) {   /* keep the old cell: its designs are recomputed on the next sample */
        c->cell[0] = old_cell[0];
        c->cell[1] = old_cell[1];
        sync_designs(c);
        return -1;
    }
    /* re-express the vertical estimates about the new point */
    c->xbar[0][0] += c->g_op - g_c;
    c->xbar[0][2] += i_c - c->i_op;
    c->xhat[0][0] += c->g_op - g_c;
    c->xhat[0][2] += i_c - c->i_op;
    for (j = 0; j < 3; j++) {
        double new_fb = feedback(c, &D[j], j, c->xhat[j]);
        c->uI[j] += new_fb - old_fb[j] + old_eop[j] - c->e_op[j];
    }
    return 1;
}

/* ---- the host's step and delay ---------------------------------------------------------------- */

/* The per-sample coefficients of the sample period: the low-passes and the sensor counts. */
static void set_rates(MglController *c, double period)
{
    c->lpf = 1.0 - exp(-2.0 * 3.141592653589793 * c->p.fc * period);
    c->sched_a = 1.0 - exp(-period / MGL_SCHEDULE_TAU);
    mgl_sensors_set_period(&c->sensors, period);
}

/* Designs for another period or delay, the law carried over (MaglevController._retime). */
static int retime(MglController *c, double period, int delay, char *msg, size_t len)
{
    double old_fb[3];
    const MglDofDesign *D;
    int j, had = c->mode >= 0;
    if (period == c->period && delay == c->delay) return 0;
    if (had) {
        D = designs(c, c->mode, msg, len);
        if (!D) return 1;
        for (j = 0; j < 3; j++) old_fb[j] = feedback(c, &D[j], j, c->xhat[j]);
    }
    c->period = period;
    c->delay = delay;
    c->design_valid[0] = c->design_valid[1] = 0;
    set_rates(c, period);
    if (had) {
        D = designs(c, c->mode, msg, len);
        if (!D) return 1;
        for (j = 0; j < 3; j++) c->uI[j] = c->uI[j] + feedback(c, &D[j], j, c->xhat[j]) - old_fb[j];
    }
    return 0;
}

/* The observers' last prediction made again with the voltage that acted under delay
 * (MaglevController._repredict). */
static int repredict(MglController *c, int delay, char *msg, size_t len)
{
    const MglDofDesign *D;
    double acting[3];
    int j, k, l, no = c->no;
    if (c->mode < 0 || c->timing.n_out < 2) return 0;
    D = designs(c, c->mode, msg, len);
    if (!D) return 1;
    mgl_to_virtual(delay ? c->timing.e2 : c->timing.e1, acting);
    for (j = 0; j < 3; j++) {
        double de = acting[j] - c->e_op[j];
        for (k = 0; k < no; k++) {
            double s = 0.0;
            for (l = 0; l < no; l++) s += D[j].Phi[k][l] * c->xhat[j][l];
            c->xbar[j][k] = s + D[j].Gam[k] * de + D[j].off[k];
        }
    }
    return 0;
}

/* Stage 2b: what the measurements say of the delay and of the sampling (c->late follows the
 * sampling found); the delay to design for in *delay (MaglevController._check_timing). */
static int check_timing(MglController *c, const double gaps[4], const double currents[4],
                        double h, int *delay, char *msg, size_t len)
{
    int contradicted;
    *delay = c->delay;
    contradicted = mgl_delay_estimator_observe(&c->timing, gaps, currents, c->h_last, c->delay, h,
                                               c->late);
    if (c->timing.late_found) {
        c->late = !c->late;
        mgl_delay_estimator_resampled(&c->timing);
        /* its data were regressed over the other interval */
        mgl_coil_estimator_reset(&c->coil_est);
        return 0;
    }
    if (!contradicted) return 0;
    if (c->p.delay_steps == MGL_DELAY_AUTO) {
        c->timing.count = 0;   /* DelayEstimator.switched */
        mgl_delay_estimator_reset_interval(&c->timing);
        if (repredict(c, 1 - c->delay, msg, len)) return 1;
        /* its regression paired the currents with the other voltage */
        mgl_coil_estimator_restart(&c->coil_est);
        *delay = 1 - c->delay;
    } else if (c->timing.count == MGL_PERSISTENCE) {
        c->timing_event = 1 + c->delay;
    }
    return 0;
}

/* ---- the coils' L and R ----------------------------------------------------------------------- */

/* Designs for the coil (cL, cR) factors [-], found (fL, fR), the law carried over in velocity
 * form as on a change of cell (MaglevController._adopt_coil). */
static int adopt_coil(MglController *c, double cL, double cR, double fL, double fR, char *msg,
                      size_t len)
{
    double old_fb[3], old_eop[3], old_coil[2];
    const MglDofDesign *D;
    int j;
    if (cL == c->coil[0] && cR == c->coil[1]) return 0;
    D = designs(c, c->mode, msg, len);
    if (!D) return 1;
    for (j = 0; j < 3; j++) old_fb[j] = feedback(c, &D[j], j, c->xhat[j]);
    memcpy(old_eop, c->e_op, sizeof old_eop);
    old_coil[0] = c->coil[0];
    old_coil[1] = c->coil[1];
    c->coil[0] = cL;
    c->coil[1] = cR;
    set_model(c);
    D = designs(c, c->mode, msg, len);
    if (!D) {   /* keep the old coil: its designs are recomputed on the next sample */
        c->coil[0] = old_coil[0];
        c->coil[1] = old_coil[1];
        set_model(c);
        return 1;
    }
    for (j = 0; j < 3; j++)
        c->uI[j] = c->uI[j] + feedback(c, &D[j], j, c->xhat[j]) - old_fb[j] + old_eop[j] - c->e_op[j];
    if (c->n_coil_events < MGL_COIL_EVENTS) {
        double *ev = c->coil_event[c->n_coil_events++];
        ev[0] = fL;
        ev[1] = fR;
        ev[2] = cL;
        ev[3] = cR;
    }
    return 0;
}

/* Stage 2c: the coils' L and R from the data; the designs follow a coil 10 % away
 * (MaglevController._identify_coil): the estimator's decision (mgl_coil_estimator_decision).
 * gaps: as the sensor monitor passed them; interval: the time since the last sample [s] (the last
 * step, or this one when the host samples late). */
static int identify_coil(MglController *c, const double gaps[4], const double currents[4],
                         double interval, char *msg, size_t len)
{
    const MglDelayEstimator *t = &c->timing;
    const double *e1 = t->n_out >= 1 ? t->e1 : NULL, *e2 = t->n_out >= 2 ? t->e2 : NULL;
    double L, R, cL, cR;
    MglPlantParams scaled = c->p.nominal;
    char why[8];
    if (c->sensors.fault != MGL_FAULT_NONE) {
        /* a reconstructed gap carries its sensor's fault into the flux balance */
        mgl_coil_estimator_interrupt(&c->coil_est);
        return 0;
    }
    mgl_coil_estimator_observe(&c->coil_est, gaps, currents, interval, c->delay, e1, e2);
    /* only once the data say the voltage paired with the currents is the one that acted */
    if (c->mode < 0 || t->favour != c->delay) return 0;
    if (!mgl_coil_estimator_decision(&c->coil_est, c->coil, &L, &R)) return 0;
    cL = mgl_coil_quantise(L);
    cR = mgl_coil_quantise(R);
    scaled.L = c->p.nominal.L * cL;
    scaled.R = c->p.nominal.R * cR;
    /* a coil beyond the parameters' ranges (a nominal near its end) is not taken */
    if (mgl_plant_params_validate(&scaled, why, sizeof why)) return 0;
    if (cL == c->coil[0] && cR == c->coil[1]) return 0;
    mgl_coil_estimator_adopted(&c->coil_est);
    return adopt_coil(c, cL, cR, L, R, msg, len);
}

/* ---- state ------------------------------------------------------------------------------------ */

/* MaglevController.reset(gap, current): start afresh at rest (the sensor monitor is kept). */
static void reset(MglController *c, double gap, double current)
{
    int j, k;
    cell_of(c, gap, current, c->cell);
    c->coil[0] = c->coil[1] = 1.0;
    set_model(c);
    for (j = 0; j < 3; j++)
        for (k = 0; k < MGL_NO_MAX; k++) c->xbar[j][k] = 0.0;
    c->xbar[0][0] = c->g_op - gap;
    c->xbar[0][2] = current - c->i_op;
    memcpy(c->xhat, c->xbar, sizeof c->xhat);
    for (j = 0; j < 3; j++) {
        c->uI[j] = 0.0;
        c->e_prev[j] = 0.0;
        c->Flpf[j] = 0.0;
    }
    c->e_prev[0] = c->p.nominal.R * current;
    c->sched[0] = gap;
    c->sched[1] = current;
    c->mode = -1;
    c->count = 0;
    for (k = 0; k < 4; k++) c->out[k] = c->p.nominal.R * current;
    c->zstar = gap;
    c->Fd = 0.0;
    c->initialised = 0;
    c->period = c->p.Ts;
    c->delay = c->p.delay_steps == MGL_DELAY_AUTO ? 0 : c->p.delay_steps;
    c->h_last = c->p.Ts;
    c->late = 0;
    mgl_delay_estimator_reset(&c->timing);
    mgl_coil_estimator_reset(&c->coil_est);
    set_rates(c, c->period);
}

int mgl_controller_init(MglController *c, const MglControllerParams *p_in, char *msg, size_t len)
{
    MglControllerParams p = *p_in;
    const MglPlantParams *n = &p.nominal;
    double flux_reversal;
    if (msg && len) msg[0] = '\0';
    /* in the order the pythonfmu controller checks them */
    if (p.observer != 0 && p.observer != 1) {
        if (msg && len)
            snprintf(msg, len, "parameter observer = %d is out of range: allowed 0 or 1", p.observer);
        return 1;
    }
    if (p.integral != 0 && p.integral != 1) {
        if (msg && len)
            snprintf(msg, len, "parameter integral = %d is out of range: allowed 0 or 1", p.integral);
        return 1;
    }
    if (p.adapt_coil != 0 && p.adapt_coil != 1) {
        if (msg && len)
            snprintf(msg, len, "parameter adapt_coil = %d is out of range: allowed 0 or 1",
                     p.adapt_coil);
        return 1;
    }
    if (mgl_plant_params_validate(n, msg, len)) return 1;
    if (mgl_check_range("Ts", p.Ts, 0.0, 0.01, 0, msg, len)) return 1;
    if (mgl_check_range("tau", p.tau, 10 * p.Ts, 10.0, 0, msg, len)) return 1;
    if (mgl_check_range("fc", p.fc, 0.0, 0.5 / p.Ts, 1, msg, len)) return 1;
    if (mgl_check_range("e_max", p.e_max, 0.0, 1e4, 0, msg, len)) return 1;
    if (p.delay_steps != MGL_DELAY_AUTO && p.delay_steps != 0 && p.delay_steps != 1) {
        if (msg && len)
            snprintf(msg, len, "parameter delay_steps = %d is out of range: allowed -1, 0 or 1",
                     p.delay_steps);
        return 1;
    }
    flux_reversal = -n->E_PM / n->N;
    if (mgl_check_range("i_min", p.i_min, flux_reversal, 0.0, 0, msg, len)) return 1;
    if (mgl_check_range("i_max", p.i_max, 0.0, 1e3, 0, msg, len)) return 1;
    if (mgl_check_range("z_min", p.z_min, MGL_GAP_TRACK, MGL_GAP_STOPS, 0, msg, len)) return 1;
    if (mgl_check_range("z_max", p.z_max, p.z_min, MGL_GAP_STOPS, 0, msg, len)) return 1;
    if (!(0.0 <= p.gap_sensor_min && p.gap_sensor_min < p.gap_sensor_max)) {
        char lo[40], hi[40];
        mgl_repr_double(p.gap_sensor_min, lo, sizeof lo);
        mgl_repr_double(p.gap_sensor_max, hi, sizeof hi);
        if (msg && len)
            snprintf(msg, len, "parameters gap_sensor_min = %s, gap_sensor_max = %s are out of "
                     "range: allowed 0 <= gap_sensor_min < gap_sensor_max", lo, hi);
        return 1;
    }
    memset(c, 0, sizeof *c);
    c->p = p;
    mgl_served_steps(p.Ts, p.tau, p.fc, &c->h_min, &c->h_max);
    mgl_delay_estimator_init(&c->timing, n->L * (n->z0 + n->l_PM), n->l_PM, n->E_PM / n->N);
    /* the estimator's factors are of the nominal plant (its flux_constant), whatever is adopted */
    mgl_coil_estimator_init(&c->coil_est, n->L * (n->z0 + n->l_PM), n->l_PM, n->E_PM / n->N, n->R,
                            NULL);
    c->no = p.observer ? (MGL_VOLTAGE_DISTURBANCE ? 5 : 4) : 3;
    if (mgl_sensors_init(&c->sensors, p.Ts, p.gap_sensor_min, p.gap_sensor_max, p.i_min, p.i_max,
                         msg, len))
        return 1;
    reset(c, n->z0, 0.0);
    /* the design of the starting cell, so that a parameter set it fails for is refused here */
    if (!designs(c, MGL_GAP_LENGTH, msg, len)) return 1;
    return 0;
}

/* ---- one sample ------------------------------------------------------------------------------ */

/* One sample designed for period, h to the next (MaglevController.sample). */
static int sample_at(MglController *c, const double gaps_in[4], const double currents[4],
                     double z_ref, int mode, double period, double h, char *msg, size_t len)
{
    const MglControllerParams *p = &c->p;
    const MglDofDesign *Ds;
    double gaps[4], gv[3], iv[3], gop3[3], iop3[3], e_op[3], e_cmd[3] = {0.0, 0.0, 0.0};
    double lift_ref[3] = {0.0, 0.0, 0.0}, xhat_all[3][MGL_NO_MAX], coil[4], lim[4], ev[3];
    double interval, period_before;
    int changed, szp, zero_power, j, k, no = c->no, delay;
    if (mode < 0 || mode > 2) {
        if (msg && len) snprintf(msg, len, "input mode = %d is out of range: allowed 0, 1, 2", mode);
        return 1;
    }
    if (!c->initialised) {
        double gmax = gaps_in[0];
        int any_current = 0;
        for (k = 1; k < 4; k++)
            if (gaps_in[k] > gmax) gmax = gaps_in[k];
        for (k = 0; k < 4; k++)
            if (currents[k] != 0.0) any_current = 1;
        /* no measurement yet (unconnected inputs read 0): wait, with the voltages as they are */
        if (gmax <= MGL_GAP_TRACK && !any_current) return 0;
    }
    if (period != c->sensors.Ts) mgl_sensors_set_period(&c->sensors, period);
    mgl_sensors_check(&c->sensors, gaps_in, currents, gaps);
    mgl_to_virtual(gaps, gv);
    mgl_to_virtual(currents, iv);
    if (!c->initialised) {
        /* first sample: start the observers at the measurement */
        reset(c, gv[0], iv[0]);
        c->xbar[1][0] = -gv[1];
        c->xbar[2][0] = -gv[2];
        c->xbar[1][2] = iv[1];
        c->xbar[2][2] = iv[2];
        c->zstar = gv[0];
        c->initialised = 1;
    }
    if (check_timing(c, gaps, currents, h, &delay, msg, len)) return 1;   /* stage 2b */
    /* the time since the last sample: the last step, or this one when the host samples late */
    interval = c->late ? h : c->h_last;
    period_before = c->period;
    if (retime(c, period, delay, msg, len)) return 1;
    /* sampled late: the prediction for this sample was made over the last step, but the coils
     * saw this one */
    if (c->late && c->period != period_before && repredict(c, c->delay, msg, len)) return 1;
    if (p->adapt_coil && identify_coil(c, gaps, currents, interval, msg, len)) return 1;   /* stage 2c */
    changed = c->mode != mode;   /* includes the first sample: start bumpless */
    Ds = designs(c, mode, msg, len);
    if (!Ds) return 1;
    gop3[0] = c->g_op; gop3[1] = 0.0; gop3[2] = 0.0;
    iop3[0] = c->i_op; iop3[1] = 0.0; iop3[2] = 0.0;
    memcpy(e_op, c->e_op, sizeof e_op);
    szp = mode == MGL_SEMI_ZERO_POWER && p->observer;
    for (j = 0; j < 3; j++) {
        const MglDofDesign *D = &Ds[j];
        double *xb = c->xbar[j], *xh = xhat_all[j];
        double r0 = gop3[j] - gv[j] - xb[0];
        double r1 = iv[j] - iop3[j] - xb[2];
        double de_prev, fb;
        /* observer correction (current estimator) with the lift and current measured */
        for (k = 0; k < no; k++) xh[k] = xb[k] + D->M[k][0] * r0 + D->M[k][1] * r1;
        for (; k < MGL_NO_MAX; k++) xh[k] = 0.0;
        /* the command the gap-length loop follows */
        if (szp) {
            double zs;
            if (changed) {
                /* bumpless: the command starts where the last one was */
                double last = j == 0 ? c->zstar : -(c->xhat[j][0]);
                c->Flpf[j] = D->f_off - D->K_B * iop3[j] + D->K_A * (gop3[j] - last);
            }
            c->Flpf[j] += c->lpf * (xh[3] - c->Flpf[j]);
            /* eq. (25): the lift at which the current would be i* = 0 */
            zs = gop3[j] - (c->Flpf[j] - D->f_off + D->K_B * iop3[j]) / D->K_A;
            if (j == 0) zs = zs < p->z_min ? p->z_min : (zs > p->z_max ? p->z_max : zs);
            lift_ref[j] = gop3[j] - zs;
        } else if (j == 0) {
            double zs;
            if (isfinite(z_ref)) {
                zs = p->z_min > z_ref ? p->z_min : z_ref;
                zs = p->z_max < zs ? p->z_max : zs;
            } else {
                zs = c->zstar;
            }
            lift_ref[0] = gop3[0] - zs;
        }
        de_prev = c->e_prev[j] - e_op[j];
        fb = D->Fx[0] * xh[0] + D->Fx[1] * xh[1] + D->Fx[2] * xh[2] + D->Fu * de_prev;
        if (D->Fw == 0.0) {   /* eq. (17): preliminary gain, no integral */
            e_cmd[j] = D->Kr * lift_ref[j] - fb;
        } else {
            if (changed) c->uI[j] = de_prev + fb;   /* bumpless */
            e_cmd[j] = c->uI[j] - fb;
        }
    }
    /* compose, limit, project back */
    mgl_to_poles(e_cmd[0] + e_op[0], e_cmd[1] + e_op[1], e_cmd[2] + e_op[2], coil);
    {
        double emax = p->e_max, slope = c->limit[0], lo0 = c->limit[1], hi0 = c->limit[2];
        for (k = 0; k < 4; k++) {
            /* the voltage that would take the current to its limit in CURRENT_LIMIT_TAU */
            double ek = coil[k], i = currents[k];
            double lo_raw = slope * i + lo0, hi_raw = slope * i + hi0;
            double lo = lo_raw > -emax ? lo_raw : -emax;
            double hi = hi_raw < emax ? hi_raw : emax;
            if (lo > hi) lo = hi = hi_raw < -emax ? -emax : emax;   /* full voltage against it */
            lim[k] = ek < lo ? lo : (ek > hi ? hi : ek);
        }
    }
    mgl_to_virtual(lim, ev);
    zero_power = mode == MGL_ZERO_POWER;
    for (j = 0; j < 3; j++) {
        const MglDofDesign *D = &Ds[j];
        double de_applied = ev[j] - e_op[j], de_int, *xh = xhat_all[j];
        if (D->Fw != 0.0) {
            /* back-calculation: the integral part that gives the limited voltage, then the
             * integral of the current (command 0) or of the lift error */
            double err = zero_power ? iv[j] : (gop3[j] - gv[j]) - lift_ref[j];
            c->uI[j] += de_applied - e_cmd[j] - D->Fw * c->period * err;
        }
        /* observer prediction over the coming sample */
        de_int = (c->delay ? c->e_prev[j] : ev[j]) - e_op[j];
        for (k = 0; k < no; k++) {
            double s = 0.0;
            int l;
            for (l = 0; l < no; l++) s += D->Phi[k][l] * xh[l];
            c->xbar[j][k] = s + D->Gam[k] * de_int + D->off[k];
        }
        c->e_prev[j] = ev[j];
    }
    memcpy(c->xhat, xhat_all, sizeof c->xhat);
    c->zstar = zero_power ? gv[0] : c->g_op - lift_ref[0];
    c->Fd = p->observer ? xhat_all[0][3] : 0.0;
    c->mode = mode;
    c->count += 1;
    memcpy(c->out, lim, sizeof c->out);
    /* gain scheduling for the next sample */
    if (reschedule(c, gv[0], iv[0], mode, msg, len) < 0) return 1;
    c->h_last = h;
    mgl_delay_estimator_output(&c->timing, lim);
    return 0;
}

int mgl_controller_sample(MglController *c, const double gaps[4], const double currents[4],
                          double z_ref, int mode, char *msg, size_t len)
{
    return sample_at(c, gaps, currents, z_ref, mode, c->period, c->period, msg, len);
}

int mgl_controller_step(MglController *c, double h, const double gaps[4], const double currents[4],
                        double z_ref, int mode, char *msg, size_t len)
{
    double Ts = c->p.Ts;
    int k;
    if (mode < 0 || mode > 2) {
        if (msg && len) snprintf(msg, len, "input mode = %d is out of range: allowed 0, 1, 2", mode);
        return 1;
    }
    for (k = 0; k < 4; k++) {
        if (!isfinite(gaps[k])) return refuse_input(msg, len, "gap", k + 1, gaps[k]);
        if (!isfinite(currents[k])) return refuse_input(msg, len, "i", k + 1, currents[k]);
    }
    if (0.0 <= h && h < MGL_HOLD_FRACTION * Ts) return 0;   /* a hold: no sample */
    if (!(c->h_min * (1.0 - MGL_STEP_SLACK) <= h && h <= c->h_max * (1.0 + MGL_STEP_SLACK)))
        return mgl_step_refusal(h, Ts, c->h_min, c->h_max, msg, len);
    return sample_at(c, gaps, currents, z_ref, mode,
                     mgl_design_period(h, Ts, c->h_min, c->h_max), h, msg, len);
}

/* ---- outputs --------------------------------------------------------------------------------- */

void mgl_controller_outputs(const MglController *c, MglControllerOutputs *o)
{
    memcpy(o->e, c->out, sizeof o->e);
    o->Fd_hat = c->Fd;
    o->z_star = c->zstar;
    o->z_hat = c->g_op - c->xhat[0][0];
    o->dz_hat = -c->xhat[0][1];
    if (c->p.observer) {
        o->T_alpha_hat = -c->p.nominal.d * c->xhat[1][3];
        o->T_beta_hat = -c->p.nominal.d * c->xhat[2][3];
    } else {
        o->T_alpha_hat = 0.0;
        o->T_beta_hat = 0.0;
    }
    o->gap_residual = c->sensors.residual;
    o->sensor_fault = c->sensors.fault;
}

int mgl_controller_next_event(MglController *c, char *msg, size_t len)
{
    int delay;
    if (mgl_sensors_next_event(&c->sensors, msg, len)) return 1;
    if (!c->timing_event) {
        const MglPlantParams *n = &c->p.nominal;
        const double *ev;
        int k;
        if (!c->n_coil_events) return 0;
        ev = c->coil_event[0];
        /* %.4g and %.3g: Python's f-string formats of the same names */
        if (msg && len)
            snprintf(msg, len, "coil: the measurements give L = %.4g mH and R = %.4g ohm (%.3g and "
                     "%.3g of the nominal %.4g mH, %.4g ohm): the designs are now made for %.4g "
                     "and %.4g of them", 1e3 * n->L * ev[0], n->R * ev[1], ev[0], ev[1],
                     1e3 * n->L, n->R, ev[2], ev[3]);
        c->n_coil_events--;
        for (k = 0; k < c->n_coil_events; k++)
            memcpy(c->coil_event[k], c->coil_event[k + 1], sizeof c->coil_event[k]);
        return 1;
    }
    delay = c->timing_event - 1;
    c->timing_event = 0;
    if (msg && len)
        snprintf(msg, len, "timing: the coil currents follow the voltage of %s on %d informative "
                 "samples in a row, but delay_steps = %d; the magnet may be lost: set delay_steps "
                 "= %d, or -1 (auto) to follow the host",
                 delay ? "the last sample (no delay: a Gauss-Seidel master)"
                       : "the sample before the last (one sample of delay: a Jacobi master)",
                 MGL_PERSISTENCE, delay, 1 - delay);
    return 1;
}
