/* The native controller's facade, as maglev/controller.py's MaglevController: the parameters and
 * their checks, the host's step, the outputs and the events. The law is law.c, the supervisor
 * supervisor.c (see maglev_controller.h). */
#include "maglev_controller.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "parameter_checks.h"
#include "supervisor.h"

/* "input NAMEk = VALUE is not a finite number" */
static int refuse_input(char *msg, size_t len, const char *name, int k, double v)
{
    char vs[40];
    mgl_repr_double(v, vs, sizeof vs);
    if (msg && len) snprintf(msg, len, "input %s%d = %s is not a finite number", name, k, vs);
    return 1;
}

/* Two observer speeds equal: refused (maglev.config._check_distinct, its message). */
static int check_distinct(const double *speeds, char *msg, size_t len)
{
    int i, j;
    for (j = 1; j < MGL_N_OBSERVER_SPEEDS; j++)
        for (i = 0; i < j; i++)
            if (speeds[i] == speeds[j]) {
                char v[40];
                mgl_repr_double(speeds[j], v, sizeof v);
                if (msg && len)
                    snprintf(msg, len, "parameters observer_speed%d = observer_speed%d = %s: the "
                             "observer's poles must be distinct", i + 1, j + 1, v);
                return 1;
            }
    return 0;
}

void mgl_controller_default_params(MglControllerParams *p)
{
    memset(p, 0, sizeof *p);
    mgl_plant_params_default(&p->nominal);
    mgl_controller_generated_defaults(p);
}

int mgl_controller_init(MglController *c, const MglControllerParams *p, char *msg, size_t len)
{
    if (msg && len) msg[0] = '\0';
    /* in the order the pythonfmu controller checks them; the checks are generated from
     * maglev.parameters (parameter_checks.h, build_fmu/controller_table.py) */
    if (mgl_check_controller_flags(p, msg, len)) return 1;
    if (mgl_plant_params_validate(&p->nominal, msg, len)) return 1;
    if (mgl_check_controller_settings(p, msg, len)) return 1;
    if (mgl_check_controller_tuning(p, msg, len)) return 1;
    if (check_distinct(p->observer_speeds, msg, len)) return 1;
    return mgl_supervisor_init(&c->supervisor, p, msg, len);
}

/* ---- one sample ------------------------------------------------------------------------------ */

int mgl_controller_sample(MglController *c, const double gaps[4], const double currents[4],
                          double z_ref, int mode, char *msg, size_t len)
{
    if (mode < 0 || mode > 2) {
        if (msg && len) snprintf(msg, len, "input mode = %d is out of range: allowed 0, 1, 2", mode);
        return 1;
    }
    return mgl_supervisor_sample(&c->supervisor, gaps, currents, z_ref, mode, c->supervisor.period,
                                 c->supervisor.period, msg, len);
}

int mgl_controller_step(MglController *ctl, double h, const double gaps[4],
                        const double currents[4], double z_ref, int mode, char *msg, size_t len)
{
    MglSupervisor *c = &ctl->supervisor;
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
    return mgl_supervisor_sample(c, gaps, currents, z_ref, mode,
                                 mgl_design_period(h, Ts, c->h_min, c->h_max), h, msg, len);
}

/* ---- outputs --------------------------------------------------------------------------------- */

void mgl_controller_outputs(const MglController *ctl, MglControllerOutputs *o)
{
    const MglSupervisor *c = &ctl->supervisor;
    const MglLawState *s = &c->law;
    memcpy(o->e, s->out, sizeof o->e);
    o->Fd_hat = s->Fd;
    o->z_star = s->zstar;
    o->z_hat = c->g_op - mgl_law_estimate(s, 0, MGL_OBS_LIFT);
    o->dz_hat = -mgl_law_estimate(s, 0, MGL_OBS_RATE);
    if (c->p.observer) {
        o->T_alpha_hat = -c->p.nominal.d * mgl_law_estimate(s, 1, MGL_OBS_FORCE);
        o->T_beta_hat = -c->p.nominal.d * mgl_law_estimate(s, 2, MGL_OBS_FORCE);
    } else {
        o->T_alpha_hat = 0.0;
        o->T_beta_hat = 0.0;
    }
    o->gap_residual = c->sensors.residual;
    o->sensor_fault = c->sensors.fault;
}

int mgl_controller_next_event(MglController *ctl, char *msg, size_t len)
{
    MglSupervisor *c = &ctl->supervisor;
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
                 c->timing.settings.persistence, delay, 1 - delay);
    return 1;
}
