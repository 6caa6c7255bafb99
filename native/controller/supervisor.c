/* The supervisor (supervisor.h), as maglev/supervisor.py: the key of the design from the
 * estimators' reports, the law carried over every change of it (mgl_law_switch), and the stages of
 * one sample. */
#include "supervisor.h"

#include <math.h>
#include <string.h>

#include "geometry.h"
#include "interpolation.h"

/* ---- the key of the design ---------------------------------------------------------------- */

/* The present key's model, operating point and period coefficients; the designs are made on
 * first use (Supervisor._set_model and _set_key: the L and R of ControllerConfig.with_coil's
 * dataclasses.replace(params, L=p.L * coil[0], R=p.R * coil[1])). */
static void set_key(MglSupervisor *c)
{
    const MglPlantParams *n = &c->p.nominal;
    c->model = *n;
    if (!(c->coil[0] == 1.0 && c->coil[1] == 1.0)) {
        c->model.L = n->L * c->coil[0];
        c->model.R = n->R * c->coil[1];
    }
    mgl_schedule_centre(&c->schedule, c->cell, &c->g_op, &c->i_op);
    c->e_op[0] = c->model.R * c->i_op;
    c->e_op[1] = 0.0;
    c->e_op[2] = 0.0;
    c->design_valid[0] = c->design_valid[1] = 0;
    c->sched_a = mgl_schedule_coefficient(&c->schedule, c->period);
    mgl_sensors_set_period(&c->sensors, c->period);
}

/* The three degrees of freedom's designs at the present key but the period (a node's), from the
 * cache of node designs or made (Python: cell_designs, memoised); NULL with msg when the design
 * fails. */
static const MglNodeDesign *node_design(MglSupervisor *c, int kind, double period, char *msg,
                                        size_t len)
{
    const MglControllerParams *p = &c->p;
    MglNodeDesign *slot = &c->nodes[0], *e;
    MglDofModel md[3];
    int integral = p->integral || kind, j;
    for (j = 0; j < MGL_NODE_CACHE; j++) {
        e = &c->nodes[j];
        if (e->valid && e->period == period && e->kind == kind && e->delay == c->delay &&
            e->cell[0] == c->cell[0] && e->cell[1] == c->cell[1] && e->coil[0] == c->coil[0] &&
            e->coil[1] == c->coil[1]) {
            e->used = ++c->node_clock;
            return e;
        }
        if (!e->valid || e->used < slot->used) slot = e;   /* an empty slot, or the oldest */
        if (!e->valid) break;
    }
    slot->valid = 0;
    for (j = 0; j < 3; j++) {
        mgl_dof_model(&c->model, j, c->g_op, c->i_op, &md[j]);
        /* the tilts share their design when their models are equal (as the Python's cache) */
        if (j == 2 && memcmp(&md[2], &md[1], sizeof md[1]) == 0) {
            slot->dofs[2] = slot->dofs[1];
            slot->shared = 1;
            continue;
        }
        slot->shared = 0;
        if (mgl_design_dof(&md[j], period, p->tau, kind ? MGL_ZERO_POWER : MGL_GAP_LENGTH,
                           c->delay, p->observer, integral, p->observer_speeds, &slot->dofs[j],
                           msg, len))
            return NULL;
        c->n_designs++;
    }
    slot->cell[0] = c->cell[0];
    slot->cell[1] = c->cell[1];
    slot->coil[0] = c->coil[0];
    slot->coil[1] = c->coil[1];
    slot->delay = c->delay;
    slot->kind = kind;
    slot->period = period;
    slot->used = ++c->node_clock;
    slot->valid = 1;
    return slot;
}

const MglLawDesign *mgl_supervisor_design(MglSupervisor *c, int mode, char *msg, size_t len)
{
    int kind = mode == MGL_ZERO_POWER;
    MglLawDesign *d = &c->design[kind];
    if (!c->design_valid[kind]) {
        const MglControllerParams *p = &c->p;
        double nodes[MGL_INTERPOLATION_NODES], w[MGL_INTERPOLATION_NODES], a = c->model.L / p->current_limit_tau;
        int n = mgl_design_nodes(c->period, p->Ts, c->h_min, c->h_max, nodes, w), j;
        if (n == 0) {
            const MglNodeDesign *e = node_design(c, kind, c->period, msg, len);
            if (!e) return NULL;
            memcpy(d->dofs, e->dofs, sizeof d->dofs);
        } else {
            /* between nodes of the design grid: interpolated (maglev.timing, "Varying steps");
             * the slots just used are the most recent, so none is replaced while the others
             * are looked up */
            const MglNodeDesign *at[MGL_INTERPOLATION_NODES];
            const MglDofDesign *dof[MGL_INTERPOLATION_NODES];
            int k;
            for (k = 0; k < n; k++)
                if (!(at[k] = node_design(c, kind, nodes[k], msg, len))) return NULL;
            for (j = 0; j < 3; j++) {
                if (j == 2 && at[0]->shared) {
                    d->dofs[2] = d->dofs[1];
                    break;
                }
                for (k = 0; k < n; k++) dof[k] = &at[k]->dofs[j];
                mgl_interpolate_dof(n, dof, w, &d->dofs[j]);
            }
        }
        d->g_op[0] = c->g_op;
        d->i_op[0] = c->i_op;
        d->g_op[1] = d->g_op[2] = d->i_op[1] = d->i_op[2] = 0.0;
        memcpy(d->e_op, c->e_op, sizeof d->e_op);
        d->period = c->period;
        d->delay = c->delay;
        d->lpf = 1.0 - exp(-2.0 * 3.141592653589793 * p->fc * c->period);
        d->limit[0] = c->model.R - a;
        d->limit[1] = a * p->i_min;
        d->limit[2] = a * p->i_max;
        d->e_max = p->e_max;
        d->z_min = p->z_min;
        d->z_max = p->z_max;
        d->observer = p->observer;
        d->no = c->no;
        c->design_valid[kind] = 1;
    }
    return d;
}

/* The key (cell, period, delay, coil) taken, and what it gives (set_key). */
static void take_key(MglSupervisor *c, const int cell[2], double period, int delay,
                     const double coil[2])
{
    c->cell[0] = cell[0];
    c->cell[1] = cell[1];
    c->period = period;
    c->delay = delay;
    c->coil[0] = coil[0];
    c->coil[1] = coil[1];
    set_key(c);
}

/* Change the key to (cell, period, delay, coil) and carry the law over (Supervisor._switch). On a
 * design that fails the old key is kept (its designs are made again on the next sample). */
static int switch_key(MglSupervisor *c, const int cell[2], double period, int delay,
                      const double coil[2], char *msg, size_t len)
{
    MglLawDesign old;
    const MglLawDesign *D;
    int old_cell[2] = {c->cell[0], c->cell[1]}, old_delay = c->delay, mode = c->law.mode;
    double old_period = c->period, old_coil[2] = {c->coil[0], c->coil[1]};
    if (mode >= 0) {
        D = mgl_supervisor_design(c, mode, msg, len);
        if (!D) return 1;
        old = *D;
    }
    take_key(c, cell, period, delay, coil);
    if (mode < 0) return 0;
    D = mgl_supervisor_design(c, mode, msg, len);
    if (!D) {
        take_key(c, old_cell, old_period, old_delay, old_coil);
        return 1;
    }
    return mgl_law_switch(&old, D, &c->law, mode) != MGL_LAW_OK;
}

/* ---- the state ------------------------------------------------------------------------------ */

void mgl_supervisor_reset(MglSupervisor *c, double gap, double current)
{
    double g_op, i_op;
    mgl_schedule_cell(&c->schedule, gap, current, c->cell);
    mgl_schedule_centre(&c->schedule, c->cell, &g_op, &i_op);
    c->period = c->p.Ts;
    c->delay = c->p.delay_steps == MGL_DELAY_AUTO ? 0 : c->p.delay_steps;
    c->coil[0] = c->coil[1] = 1.0;
    c->initialised = 0;
    c->count = 0;
    c->sched[0] = gap;
    c->sched[1] = current;
    c->h_last = c->p.Ts;
    c->late = 0;
    c->n_outputs = 0;
    mgl_law_rest(&c->law, g_op, i_op, gap, current, c->p.nominal.R * current);
    mgl_delay_estimator_reset(&c->timing);
    mgl_coil_estimator_reset(&c->coil_est);
    set_key(c);
}

int mgl_supervisor_init(MglSupervisor *c, const MglControllerParams *p, char *msg, size_t len)
{
    const MglPlantParams *n = &p->nominal;
    memset(c, 0, sizeof *c);
    c->p = *p;
    c->schedule.cell_gap = p->cell_gap;
    c->schedule.cell_current = p->cell_current;
    c->schedule.hysteresis = p->hysteresis;
    c->schedule.gaps[0] = p->schedule_gaps[0];
    c->schedule.gaps[1] = p->schedule_gaps[1];
    c->schedule.i_min = p->i_min;
    c->schedule.i_max = p->i_max;
    c->schedule.tau = p->schedule_tau;
    mgl_served_steps(p->Ts, p->tau, p->fc, &c->h_min, &c->h_max);
    mgl_delay_estimator_init(&c->timing, n->L * (n->z0 + n->l_PM), n->l_PM, n->E_PM / n->N,
                             &p->timing);
    /* the estimator's factors are of the nominal plant (its flux_constant), whatever is adopted */
    mgl_coil_estimator_init(&c->coil_est, n->L * (n->z0 + n->l_PM), n->l_PM, n->E_PM / n->N, n->R,
                            &p->coil);
    c->no = MGL_OBSERVER_ORDER(p->observer);
    if (mgl_sensors_init(&c->sensors, p->Ts, p->gap_sensor_min, p->gap_sensor_max, p->i_min,
                         p->i_max, &p->sensors, msg, len))
        return 1;
    mgl_supervisor_reset(c, n->z0, 0.0);
    /* the design of the starting cell, so that a parameter set it fails for is refused here */
    return mgl_supervisor_design(c, MGL_GAP_LENGTH, msg, len) == NULL;
}

/* Stage 3: the first measurement: start the observers, the schedule and the command at it. */
static void start(MglSupervisor *c, const double gv[3], const double iv[3])
{
    mgl_supervisor_reset(c, gv[0], iv[0]);
    mgl_law_start(&c->law, gv, iv);
    c->initialised = 1;
}

/* ---- the stages ------------------------------------------------------------------------------ */

/* The observers' last prediction made again with the voltage that acted under delay
 * (Supervisor._repredict). */
static int repredict(MglSupervisor *c, int delay, char *msg, size_t len)
{
    const MglLawDesign *D;
    if (c->law.mode < 0 || c->n_outputs < 2) return 0;
    D = mgl_supervisor_design(c, c->law.mode, msg, len);
    if (!D) return 1;
    mgl_law_repredict(D, &c->law, delay ? c->outputs[1] : c->outputs[0]);
    return 0;
}

/* Stage 4: what the timing estimator says of the delay and of the sampling (c->late follows the
 * sampling found); the delay to design for in *delay (Supervisor._check_timing). */
static int check_timing(MglSupervisor *c, const double gaps[4], const double currents[4],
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
    } else if (c->timing.count == c->timing.settings.persistence) {
        c->timing_event = 1 + c->delay;
    }
    return 0;
}

/* Stage 5: the design for another sample period [s] or delay (Supervisor._retime). */
static int retime(MglSupervisor *c, double period, int delay, char *msg, size_t len)
{
    if (period == c->period && delay == c->delay) return 0;
    return switch_key(c, c->cell, period, delay, c->coil, msg, len);
}

/* Designs for the coil (cL, cR) factors [-], found (fL, fR) (Supervisor._adopt_coil). */
static int adopt_coil(MglSupervisor *c, double cL, double cR, double fL, double fR, char *msg,
                      size_t len)
{
    const double coil[2] = {cL, cR};
    if (cL == c->coil[0] && cR == c->coil[1]) return 0;
    if (switch_key(c, c->cell, c->period, c->delay, coil, msg, len)) return 1;
    if (c->n_coil_events < MGL_COIL_EVENTS) {
        double *ev = c->coil_event[c->n_coil_events++];
        ev[0] = fL;
        ev[1] = fR;
        ev[2] = cL;
        ev[3] = cR;
    }
    return 0;
}

/* Stage 6: the coils' L and R from the data; the designs follow a coil 10 % away
 * (Supervisor._identify_coil): the estimator's decision (mgl_coil_estimator_decision: beyond
 * its dead band, on evidence that grows with each adoption). interval: the time since the last sample [s]; paired: the
 * timing estimator's data favour the delay the voltages are paired with. */
static int identify_coil(MglSupervisor *c, const double gaps[4], const double currents[4],
                         double interval, int paired, char *msg, size_t len)
{
    const double *e1 = c->n_outputs >= 1 ? c->outputs[0] : NULL;
    const double *e2 = c->n_outputs >= 2 ? c->outputs[1] : NULL;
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
    if (c->law.mode < 0 || !paired) return 0;
    /* evidence beyond the dead band (coil.c) */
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

/* Stage 8: follow the operating point; on a change of cell, switch_design
 * (Supervisor._reschedule). */
static int reschedule(MglSupervisor *c, double gz, double iz, int mode, char *msg, size_t len)
{
    double a = c->sched_a;
    int nw[2];
    c->sched[0] += a * (gz - c->sched[0]);
    c->sched[1] += a * (iz - c->sched[1]);
    if (!c->p.integral && mode != MGL_ZERO_POWER)
        return 0;   /* the law without integral keeps the design of the cell it started in */
    if (mgl_schedule_within(&c->schedule, c->cell, c->sched[0], c->sched[1])) return 0;
    mgl_schedule_cell(&c->schedule, c->sched[0], c->sched[1], nw);
    if (nw[0] == c->cell[0] && nw[1] == c->cell[1]) return 0;
    return switch_key(c, nw, c->period, c->delay, c->coil, msg, len) ? -1 : 1;
}

/* A call of the law refused (not reached: the supervisor switches before a new mode's sample). */
static int law_refused(char *msg, size_t len)
{
    if (msg && len) {
        static const char text[] = "internal error: the law refused a change of mode";
        size_t n = sizeof text < len ? sizeof text : len;
        memcpy(msg, text, n);
        msg[n - 1] = '\0';
    }
    return 1;
}

/* ---- one sample ------------------------------------------------------------------------------- */

int mgl_supervisor_sample(MglSupervisor *c, const double gaps_in[4], const double currents[4],
                          double z_ref, int mode, double period, double h, char *msg, size_t len)
{
    const MglLawDesign *D;
    double gaps[4], gv[3], iv[3], coil[4], interval, last;
    int k, delay, paired;
    if (!c->initialised) {                                                  /* stage 1 */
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
    mgl_sensors_check(&c->sensors, gaps_in, currents, gaps);                /* stage 2 */
    mgl_to_virtual(gaps, gv);
    mgl_to_virtual(currents, iv);
    if (!c->initialised) start(c, gv, iv);                                  /* stage 3 */
    if (check_timing(c, gaps, currents, h, &delay, msg, len)) return 1;     /* stage 4 */
    /* what the timing estimator reports of the pairing: the delay its data favour */
    paired = c->timing.favour;
    /* the time since the last sample: the last step, or this one when the host samples late */
    interval = c->late ? h : c->h_last;
    last = c->period;
    if (retime(c, period, delay, msg, len)) return 1;                       /* stage 5 */
    /* sampled late: the prediction for this sample was made over the last step, but the coils
     * saw this one */
    if (c->late && c->period != last && repredict(c, c->delay, msg, len)) return 1;
    if (c->p.adapt_coil &&                                                  /* stage 6 */
        identify_coil(c, gaps, currents, interval, paired == c->delay, msg, len))
        return 1;
    D = mgl_supervisor_design(c, mode, msg, len);
    if (!D) return 1;
    if (c->law.mode >= 0 && c->law.mode != mode) {
        /* a change of mode is a change of design, at the same key: each kind's design has its own
         * slot (design[kind]), so both stay valid side by side and neither is copied */
        const MglLawDesign *old = mgl_supervisor_design(c, c->law.mode, msg, len);
        if (!old || mgl_law_switch(old, D, &c->law, mode) != MGL_LAW_OK) {
            return old ? law_refused(msg, len) : 1;
        }
    }
    if (mgl_law_sample(D, &c->law, gv, iv, currents, z_ref, mode, coil) != MGL_LAW_OK)   /* stage 7 */
        return law_refused(msg, len);
    c->count += 1;
    if (reschedule(c, gv[0], iv[0], mode, msg, len) < 0) return 1;          /* stage 8 */
    c->h_last = h;
    memcpy(c->outputs[1], c->outputs[0], sizeof c->outputs[1]);
    memcpy(c->outputs[0], coil, sizeof c->outputs[0]);
    if (c->n_outputs < 2) c->n_outputs++;
    mgl_delay_estimator_output(&c->timing, coil);
    return 0;
}
