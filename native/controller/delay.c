/* The delay estimator: a port of maglev/delay.py. */
#include "delay.h"

#include <math.h>
#include <string.h>

#include "numerics.h"
#include "settings_defaults.h"

int mgl_favoured(double a, double b, double info, const MglTimingSettings *s, double *lead)
{
    double m = a > b ? a : b, d = m > 0.0 ? (b - a) / m : NAN, t;
    *lead = d;
    if (s->identified > 0.0 && !(info > s->identified)) return -1;
    t = s->margin + s->dead_band;
    if (d > t) return 1;
    if (d < -t) return 0;
    return -1;
}

void mgl_timing_settings_default(MglTimingSettings *s)
{
    static const MglTimingSettings defaults = MGL_TIMING_SETTINGS_DEFAULT;
    *s = defaults;
}

void mgl_delay_estimator_configure(MglDelayEstimator *e, const MglTimingSettings *s)
{
    e->settings = *s;
}

void mgl_delay_estimator_reset_interval(MglDelayEstimator *e)
{
    int k;
    for (k = 0; k < 15; k++) e->S5[k] = 0.0;
    for (k = 0; k < 5; k++) e->q5[k] = 0.0;
    e->late_count = 0;
    e->late_favour = -1;
    e->late_updates = 0;
    e->late_found = 0;
    e->late_lead = e->late_info = NAN;
}

void mgl_delay_estimator_init(MglDelayEstimator *e, double flux_constant, double l_PM, double pm,
                              const MglTimingSettings *s)
{
    e->f0 = flux_constant;
    e->lPM = l_PM;
    e->pm = pm;
    e->settings = *s;
    mgl_delay_estimator_reset(e);
}

void mgl_delay_estimator_reset(MglDelayEstimator *e)
{
    int k;
    e->has_prev = 0;
    e->n_out = 0;
    for (k = 0; k < 4; k++) {
        e->prev_g[k] = e->prev_i[k] = 0.0;
        e->e1[k] = e->e2[k] = 0.0;
        e->q[k] = 0.0;
    }
    for (k = 0; k < 10; k++) e->S[k] = 0.0;
    e->count = 0;
    e->favour = -1;
    e->updates = 0;
    e->lead = e->info = NAN;
    mgl_delay_estimator_reset_interval(e);
}

void mgl_delay_estimator_resampled(MglDelayEstimator *e)
{
    int k;
    for (k = 0; k < 10; k++) e->S[k] = 0.0;
    for (k = 0; k < 4; k++) e->q[k] = 0.0;
    e->count = 0;
    e->favour = -1;
    e->late_count = 0;
}

/* DelayEstimator._interval_test: which step the coils saw, the last (early) or this one (late). */
static void interval_test(MglDelayEstimator *e, const double g0[4], const double i0[4],
                          const double gaps[4], const double currents[4], double h_early,
                          double h_late, const double acting[4], int late)
{
    const MglTimingSettings *st = &e->settings;
    double *S = e->S5, *q = e->q5, f0 = e->f0, lPM = e->lPM, pm = e->pm, lam = st->forgetting;
    double hm = (h_early + h_late) / 2.0, re, rl, th[5], S_new[15], q_new[5];
    int k, i, j, r, informed = 0, favour;
    re = h_early / hm;
    rl = h_late / hm;
    memcpy(S_new, S, sizeof S_new);
    memcpy(q_new, q, sizeof q_new);
    for (k = 0; k < 4; k++) {
        double fa, fb, y, im, z[5];
        if (fabs(e->e1[k] - e->e2[k]) <= st->excitation) continue;
        informed = 1;
        fa = f0 / (gaps[k] + lPM);
        fb = f0 / (g0[k] + lPM);
        y = (fa * (currents[k] + pm) - fb * (i0[k] + pm)) / hm;
        im = -(currents[k] + i0[k]) / 2.0;
        z[0] = re * acting[k];
        z[1] = rl * acting[k];
        z[2] = re * im;
        z[3] = rl * im;
        z[4] = (fa - fb) * pm / hm;
        r = 0;
        for (i = 0; i < 5; i++) {
            for (j = i; j < 5; j++) {
                S_new[r] = lam * S_new[r] + z[i] * z[j];
                r++;
            }
            q_new[i] = lam * q_new[i] + z[i] * y;
        }
    }
    if (!informed) return;
    memcpy(S, S_new, sizeof S_new);
    memcpy(q, q_new, sizeof q_new);
    e->late_updates++;
    mgl_solve_ridged(5, S, q, st->ridge, th);
    if (st->identified > 0.0) e->late_info = mgl_identification(5, S, st->identified);
    favour = mgl_favoured(th[0], th[1], e->late_info, st, &e->late_lead);
    e->late_favour = favour;
    if (favour >= 0) {
        e->late_count = favour == late ? 0 : e->late_count + 1;
        e->late_found = e->late_count >= st->persistence;
    }
}

int mgl_delay_estimator_observe(MglDelayEstimator *e, const double gaps[4],
                                const double currents[4], double h, int assumed, double h_step,
                                int late)
{
    const MglTimingSettings *st = &e->settings;
    double g0[4], i0[4], th[4], h_early = h;
    double *S = e->S, *q = e->q, f0 = e->f0, lPM = e->lPM, pm = e->pm, lam = st->forgetting;
    int k, informed = 0, had = e->has_prev, favour;
    e->late_found = 0;
    if (late) h = h_step;
    for (k = 0; k < 4; k++) {
        g0[k] = e->prev_g[k];
        i0[k] = e->prev_i[k];
        e->prev_g[k] = gaps[k];
        e->prev_i[k] = currents[k];
    }
    e->has_prev = 1;
    if (!had || e->n_out < 2) return 0;
    for (k = 0; k < 4; k++) {
        double x0 = e->e1[k], x1 = e->e2[k], x2, x3, fa, fb, y;
        if (fabs(x0 - x1) <= st->excitation) continue;
        informed = 1;
        fa = f0 / (gaps[k] + lPM);
        fb = f0 / (g0[k] + lPM);
        y = (fa * (currents[k] + pm) - fb * (i0[k] + pm)) / h;
        x2 = -(currents[k] + i0[k]) / 2.0;
        x3 = (fa - fb) * pm / h;
        S[0] = lam * S[0] + x0 * x0;
        S[1] = lam * S[1] + x0 * x1;
        S[2] = lam * S[2] + x0 * x2;
        S[3] = lam * S[3] + x0 * x3;
        S[4] = lam * S[4] + x1 * x1;
        S[5] = lam * S[5] + x1 * x2;
        S[6] = lam * S[6] + x1 * x3;
        S[7] = lam * S[7] + x2 * x2;
        S[8] = lam * S[8] + x2 * x3;
        S[9] = lam * S[9] + x3 * x3;
        q[0] = lam * q[0] + x0 * y;
        q[1] = lam * q[1] + x1 * y;
        q[2] = lam * q[2] + x2 * y;
        q[3] = lam * q[3] + x3 * y;
    }
    if (!informed) return 0;
    e->updates++;
    mgl_solve_ridged(4, S, q, st->ridge, th);
    if (st->identified > 0.0) e->info = mgl_identification(4, S, st->identified);
    favour = mgl_favoured(th[0], th[1], e->info, st, &e->lead);
    e->favour = favour;
    if (favour >= 0) e->count = favour == assumed ? 0 : e->count + 1;
    if (h_step != h_early && favour == assumed)
        interval_test(e, g0, i0, gaps, currents, h_early, h_step, assumed ? e->e2 : e->e1, late);
    return e->count >= st->persistence;
}

void mgl_delay_estimator_output(MglDelayEstimator *e, const double v[4])
{
    int k;
    for (k = 0; k < 4; k++) {
        e->e2[k] = e->e1[k];
        e->e1[k] = v[k];
    }
    if (e->n_out < 2) e->n_out++;
}

void mgl_delay_estimator_coefficients(const MglDelayEstimator *e, double th[4])
{
    mgl_solve_ridged(4, e->S, e->q, e->settings.ridge, th);
}
