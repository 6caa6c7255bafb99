/* The gap sensor monitor, as maglev/sensors.py (see there for the rules and their reasons). */
#include "sensors.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "settings_defaults.h"

static const double PARITY[4] = {1.0, -1.0, 1.0, -1.0};
static const int OTHERS[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};

static int round_half_even(double x)
{
    return (int)nearbyint(x);   /* Python's round() on the default rounding mode */
}

/* f"{x * 1e3:.4g} mm" */
static void mm(double x, char *buf, size_t len)
{
    snprintf(buf, len, "%.4g mm", x * 1e3);
}

static void event(MglGapSensorMonitor *s, const char *fmt, ...)
{
    va_list ap;
    int slot;
    if (s->ev_count == MGL_EVENT_MAX) {   /* full: keep the oldest, count the rest */
        s->ev_lost++;
        return;
    }
    slot = (s->ev_first + s->ev_count) % MGL_EVENT_MAX;
    va_start(ap, fmt);
    vsnprintf(s->events[slot], MGL_EVENT_LEN, fmt, ap);
    va_end(ap);
    s->ev_count++;
}

int mgl_sensors_next_event(MglGapSensorMonitor *s, char *msg, size_t len)
{
    if (s->ev_count == 0) {
        if (s->ev_lost) {
            if (msg && len)
                snprintf(msg, len, "%d further gap sensor messages were not kept (at most %d "
                         "between two drains)", s->ev_lost, MGL_EVENT_MAX);
            s->ev_lost = 0;
            return 1;
        }
        return 0;
    }
    if (msg && len) snprintf(msg, len, "%s", s->events[s->ev_first]);
    s->ev_first = (s->ev_first + 1) % MGL_EVENT_MAX;
    s->ev_count--;
    return 1;
}

static int max3(int a, int b)
{
    return a > b ? a : b;
}

int mgl_sensors_init(MglGapSensorMonitor *s, double Ts, double lo, double hi, double i_min,
                     double i_max, const MglSensorSettings *settings, char *msg, size_t len)
{
    memset(s, 0, sizeof *s);
    if (!(0.0 <= lo && lo < hi)) {
        if (msg && len)
            snprintf(msg, len, "gap sensor range %g .. %g m is not 0 <= lo < hi", lo, hi);
        return 1;
    }
    s->lo = lo;
    s->hi = hi;
    s->i_min = i_min;
    s->i_max = i_max;
    s->settings = *settings;
    s->parity_tol = s->settings.parity_tol;
    s->jump_tol = s->settings.jump_tol;
    mgl_sensors_set_period(s, Ts);
    s->enabled = 1;
    mgl_sensors_reset(s);
    return 0;
}

void mgl_sensor_settings_default(MglSensorSettings *s)
{
    static const MglSensorSettings defaults = MGL_SENSOR_SETTINGS_DEFAULT;
    *s = defaults;
}

void mgl_sensors_configure(MglGapSensorMonitor *s, const MglSensorSettings *settings)
{
    s->settings = *settings;
    s->parity_tol = settings->parity_tol;
    s->jump_tol = settings->jump_tol;
    mgl_sensors_set_period(s, s->Ts);
}

void mgl_sensors_set_period(MglGapSensorMonitor *s, double Ts)
{
    const MglSensorSettings *st = &s->settings;
    s->Ts = Ts;
    s->n_frozen = max3(3, round_half_even(st->frozen_time / Ts));
    s->n_recover = max3(3, round_half_even(st->recover_time / Ts));
    s->n_persist = max3(3, round_half_even(st->persist_time / Ts));
}

void mgl_sensors_reset(MglGapSensorMonitor *s)
{
    int k;
    s->has_prev = 0;
    for (k = 0; k < 4; k++) {
        s->prev[k] = 0.0;
        s->frozen[k] = 0;
        s->out_gap[k] = 0;
        s->out_i[k] = 0;
    }
    s->excluded = 0;
    s->reason[0] = '\0';
    s->moved = 0;
    s->agree = 0;
    s->persist = 0;
    s->fault = MGL_FAULT_NONE;
    s->residual = 0.0;
}

static void set_fault(MglGapSensorMonitor *s, int fault, const char *message)
{
    if (fault != s->fault) {
        s->fault = fault;
        event(s, "sensor_fault = %d: %s", fault, message);
    }
}

static void exclude(MglGapSensorMonitor *s, int k, const char *reason)
{
    char m[MGL_EVENT_LEN], r[sizeof s->reason];
    const int *o = OTHERS[k];
    snprintf(r, sizeof r, "%s", reason);   /* reason may be s->reason itself */
    s->excluded = k + 1;
    snprintf(s->reason, sizeof s->reason, "%s", r);
    s->moved = 0;
    s->agree = 0;
    s->persist = 0;
    snprintf(m, sizeof m, "gap sensor %d (gap%d) %s: excluded, gap%d reconstructed from gap%d, "
             "gap%d, gap%d (rigid body: gap1 - gap2 + gap3 - gap4 = 0)", k + 1, k + 1, r, k + 1,
             o[0] + 1, o[1] + 1, o[2] + 1);
    set_fault(s, k + 1, m);
}

/* "gap1, gap3" of the flagged sensors */
static void names(const int flag[4], char *buf, size_t len)
{
    size_t n = 0;
    int k;
    buf[0] = '\0';
    for (k = 0; k < 4; k++)
        if (flag[k] && n < len) {
            int w = snprintf(buf + n, len - n, "%sgap%d", n ? ", " : "", k + 1);
            if (w > 0) n += (size_t)w;
        }
}

static void find_fault(MglGapSensorMonitor *s, const double g[4], double r, const int out[4],
                       int n_out, int jump)
{
    char a[24], b[24], c[24], m[MGL_EVENT_LEN], reason[sizeof s->reason];
    int k;
    if (n_out == 1) {
        for (k = 0; k < 4 && !out[k]; k++) {}
        mm(g[k], a, sizeof a);
        mm(s->lo, b, sizeof b);
        mm(s->hi, c, sizeof c);
        snprintf(reason, sizeof reason, "reads %s, outside its range %s .. %s", a, b, c);
        exclude(s, k, reason);
        return;
    }
    if (n_out > 1) {
        char nm[40];
        s->persist = 0;
        names(out, nm, sizeof nm);
        snprintf(m, sizeof m, "%s outside the gap sensor range: no reconstruction possible, "
                 "readings used as they are", nm);
        set_fault(s, MGL_FAULT_SEVERAL, m);
        return;
    }
    if (fabs(r) <= s->parity_tol) {
        s->persist = 0;
        if (s->fault != MGL_FAULT_NONE)
            set_fault(s, MGL_FAULT_NONE, "all four gap sensors consistent again, all used");
        return;
    }
    /* the four readings disagree: which one? */
    if (jump >= 0) {
        mm(g[jump], a, sizeof a);
        mm(r, b, sizeof b);
        snprintf(reason, sizeof reason, "jumped to %s (gap1 - gap2 + gap3 - gap4 = %s)", a, b);
        exclude(s, jump, reason);
        return;
    }
    {
        int nstuck = 0, which = -1;
        for (k = 0; k < 4; k++)
            if (s->frozen[k] >= s->n_frozen) {
                nstuck++;
                which = k;
            }
        if (nstuck == 1) {
            mm(g[which], a, sizeof a);
            mm(r, b, sizeof b);
            snprintf(reason, sizeof reason, "is stuck at %s (gap1 - gap2 + gap3 - gap4 = %s)", a, b);
            exclude(s, which, reason);
            return;
        }
    }
    s->persist += 1;
    if (s->persist >= s->n_persist) {
        mm(r, a, sizeof a);
        snprintf(m, sizeof m, "gap1 - gap2 + gap3 - gap4 = %s: the gap sensors disagree and the "
                 "faulty one cannot be isolated; all four used", a);
        set_fault(s, MGL_FAULT_SEVERAL, m);
    }
}

static void while_excluded(MglGapSensorMonitor *s, double r, const int out[4])
{
    int k = s->excluded - 1, j;
    char m[MGL_EVENT_LEN];
    if (out[OTHERS[k][0]] || out[OTHERS[k][1]] || out[OTHERS[k][2]]) {
        /* a second invalid reading: three sensors cannot be checked, nor two reconstruct */
        int flag[4];
        char nm[40];
        for (j = 0; j < 4; j++) flag[j] = out[j] || j == k;
        names(flag, nm, sizeof nm);
        snprintf(m, sizeof m, "%s invalid: no reconstruction possible, readings used as they are",
                 nm);
        set_fault(s, MGL_FAULT_SEVERAL, m);
        return;
    }
    if (s->fault == MGL_FAULT_SEVERAL) exclude(s, k, s->reason);
    /* re-admission */
    if (!out[k] && s->moved && fabs(r) <= 0.5 * s->parity_tol)
        s->agree += 1;
    else
        s->agree = 0;
    if (s->agree >= s->n_recover) {
        s->excluded = 0;
        s->frozen[k] = 0;
        snprintf(m, sizeof m, "gap sensor %d (gap%d) agrees with the other three again: "
                 "re-admitted, all four used", k + 1, k + 1);
        set_fault(s, MGL_FAULT_NONE, m);
    }
}

static void check_currents(MglGapSensorMonitor *s, const double currents[4])
{
    double lo = s->i_min, hi = s->i_max;
    int k;
    for (k = 0; k < 4; k++) {
        double i = currents[k];
        int beyond = i > hi || i < lo;
        if (beyond != s->out_i[k]) {
            s->out_i[k] = beyond;
            if (beyond)
                event(s, "i%d = %.4g A is beyond the coil rating %.4g A .. %.4g A", k + 1, i, lo, hi);
            else
                event(s, "i%d = %.4g A is back within the coil rating", k + 1, i);
        }
    }
}

/* The range of each reading, with the tolerance band at the ends (events on a change only): a
 * valid reading becomes invalid beyond the band, an invalid one valid inside the range. */
static void check_ranges(MglGapSensorMonitor *s, const double g[4], int out[4])
{
    double lo = s->lo, hi = s->hi, tol = s->settings.range_tol;
    int k;
    for (k = 0; k < 4; k++)
        out[k] = s->out_gap[k] ? !(lo <= g[k] && g[k] <= hi)
                               : !(lo - tol <= g[k] && g[k] <= hi + tol);
    for (k = 0; k < 4; k++)
        if (out[k] != s->out_gap[k]) {
            char a[24], b[24], c[24];
            mm(g[k], a, sizeof a);
            if (out[k]) {
                mm(lo, b, sizeof b);
                mm(hi, c, sizeof c);
                event(s, "gap%d = %s is outside the gap sensor range %s .. %s: invalid (saturated)",
                      k + 1, a, b, c);
            } else {
                event(s, "gap%d = %s is back inside the gap sensor range", k + 1, a);
            }
            s->out_gap[k] = out[k];
        }
}

void mgl_sensors_check(MglGapSensorMonitor *s, const double gaps[4], const double currents[4],
                       double used[4])
{
    double g[4], r;
    double frozen_eps = s->settings.frozen_eps, move_eps = s->settings.move_eps;
    int out[4], k, jump = -1, n_out = 0;
    memcpy(g, gaps, sizeof g);
    if (!s->enabled) {
        memcpy(used, g, sizeof g);
        return;
    }
    r = g[0] - g[1] + g[2] - g[3];
    s->residual = r;
    check_ranges(s, g, out);
    if (currents) check_currents(s, currents);
    /* stuck rule: count samples a reading stood still while another moved */
    if (s->has_prev) {
        double d[4], dmax;
        for (k = 0; k < 4; k++) d[k] = fabs(g[k] - s->prev[k]);
        dmax = d[0];
        for (k = 1; k < 4; k++)
            if (d[k] > dmax) dmax = d[k];
        if (dmax > move_eps) {
            for (k = 0; k < 4; k++) {
                const int *o = OTHERS[k];
                double om = d[o[0]];
                if (d[o[1]] > om) om = d[o[1]];
                if (d[o[2]] > om) om = d[o[2]];
                if (d[k] > frozen_eps) s->frozen[k] = 0;
                else if (om > move_eps) s->frozen[k] += 1;
            }
        } else {
            for (k = 0; k < 4; k++)
                if (d[k] > frozen_eps) s->frozen[k] = 0;
        }
        if (dmax > s->jump_tol) {
            int nbig = 0, big = -1;
            for (k = 0; k < 4; k++)
                if (d[k] > s->jump_tol) {
                    nbig++;
                    big = k;
                }
            if (nbig == 1) {
                const int *o = OTHERS[big];
                double half = 0.5 * s->jump_tol;
                if (d[o[0]] <= half && d[o[1]] <= half && d[o[2]] <= half) jump = big;
            }
        }
        if (s->excluded && d[s->excluded - 1] > frozen_eps) s->moved = 1;
    }
    memcpy(s->prev, g, sizeof g);
    s->has_prev = 1;
    for (k = 0; k < 4; k++) n_out += out[k];
    if (s->excluded)
        while_excluded(s, r, out);
    else
        find_fault(s, g, r, out, n_out, jump);
    /* the gaps to use */
    memcpy(used, g, sizeof g);
    if (s->fault != MGL_FAULT_NONE && s->fault != MGL_FAULT_SEVERAL) {
        k = s->fault - 1;
        used[k] = g[k] - PARITY[k] * r;
    }
}
