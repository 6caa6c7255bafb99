/* The coils' L and R from the flux balance: a port of maglev/coil.py (CoilEstimator), the same
 * floating-point operations in the same order (Python's elementwise tuple operations in index
 * order, its sums left to right). */
#include "coil.h"

#include <math.h>
#include <string.h>

#include "settings_defaults.h"
#include "numerics.h"

/* coil.SCALES, coil.MEANS and coil.LOOKBACK as tables. */
static const int WINDOW[MGL_COIL_N_SCALES] = {MGL_COIL_SCALE0_WINDOW, MGL_COIL_SCALE1_WINDOW};
static const int MEAN_OF[MGL_COIL_N_SCALES] = {MGL_COIL_SCALE0_MEAN, MGL_COIL_SCALE1_MEAN};
static const int MEANS[MGL_COIL_N_MEANS] = {MGL_COIL_MEAN0, MGL_COIL_MEAN1};
static const int LOOKBACK[MGL_COIL_N_MEANS] = {MGL_COIL_LOOKBACK0, MGL_COIL_LOOKBACK1};

/* MEANS.index(m) */
static int mean_index(int m)
{
    int j;
    for (j = 0; j < MGL_COIL_N_MEANS; j++)
        if (MEANS[j] == m) return j;
    return 0;   /* not reached: every scale's mean is one of MEANS */
}

double mgl_coil_quantise(double factor)
{
    /* FACTOR_STEP ** round(log(factor) / log(FACTOR_STEP)): round() half to even */
    return pow(MGL_COIL_FACTOR_STEP, nearbyint(log(factor) / log(MGL_COIL_FACTOR_STEP)));
}

int mgl_coil_differs(double a, double b, double tolerance)
{
    return fabs(log(a / b)) > log(1.0 + tolerance);
}

/* coil.DEFAULT_SETTINGS (generated from the Python into settings_defaults.h) */
static const MglCoilSettings DEFAULT_SETTINGS = MGL_COIL_SETTINGS_DEFAULT;

void mgl_coil_settings_default(MglCoilSettings *s) { *s = DEFAULT_SETTINGS; }

void mgl_coil_estimator_init(MglCoilEstimator *e, double flux_constant, double l_PM, double pm,
                             double R, const MglCoilSettings *settings)
{
    memset(e, 0, sizeof *e);
    e->settings = *settings;
    e->f0 = flux_constant;
    e->lPM = l_PM;
    e->pm = pm;
    e->R0 = R;
    mgl_coil_estimator_reset(e);
}

void mgl_coil_estimator_reset(MglCoilEstimator *e)
{
    e->adoptions = 0;
    e->seen = 0;
    e->restarted = 0;
    mgl_coil_estimator_interrupt(e);
    mgl_coil_estimator_restart(e);
}

void mgl_coil_estimator_restart(MglCoilEstimator *e)
{
    e->restarted = e->seen;
    memset(e->S, 0, sizeof e->S);
    memset(e->q, 0, sizeof e->q);
    memset(e->yy, 0, sizeof e->yy);
    memset(e->n, 0, sizeof e->n);
    e->streak = 0.0;
    e->has_first = 0;
}

void mgl_coil_estimator_interrupt(MglCoilEstimator *e)
{
    e->has_prev = 0;
    memset(e->prev, 0, sizeof e->prev);
    e->n_ring = 0;
    memset(e->ring, 0, sizeof e->ring);
    memset(e->sums, 0, sizeof e->sums);
    memset(e->n_means, 0, sizeof e->n_means);
    memset(e->means, 0, sizeof e->means);
    e->count = 0;
    e->streak = 0.0;
    e->has_first = 0;
}

/* Each regression of SCALES updated with the coils whose voltage moved: the differences of its
 * present mean and the one WINDOW samples before, over their difference of time. */
static void regress(MglCoilEstimator *e, int field, const double *e1, const double *e2)
{
    double lm = e->settings.forgetting, pm = e->pm;
    int j, k;
    for (j = 0; j < MGL_COIL_N_SCALES; j++) {
        int w = WINDOW[j], im = mean_index(MEAN_OF[j]), len = e->n_means[im];
        const double *now, *then;
        double T;
        if (len <= w) continue;
        now = e->means[im][len - 1];
        then = e->means[im][len - w - 1];
        T = now[20] - then[20];
        for (k = 0; k < 4; k++) {
            double *S = e->S[j][k], *q = e->q[j][k], y, x0, x1, x2;
            if (fabs(e1[k] - e2[k]) <= e->settings.excitation) continue;
            y = (now[k] - then[k]) / T;
            x0 = (now[field + k] - then[field + k]) / T;
            x1 = -(now[16 + k] - then[16 + k]) / T;
            x2 = (now[4 + k] - then[4 + k]) * pm / T;
            S[0] = lm * S[0] + x0 * x0;
            S[1] = lm * S[1] + x0 * x1;
            S[2] = lm * S[2] + x0 * x2;
            S[3] = lm * S[3] + x1 * x1;
            S[4] = lm * S[4] + x1 * x2;
            S[5] = lm * S[5] + x2 * x2;
            q[0] = lm * q[0] + x0 * y;
            q[1] = lm * q[1] + x1 * y;
            q[2] = lm * q[2] + x2 * y;
            e->yy[j][k] = lm * e->yy[j][k] + y * y;
            e->n[j][k] = lm * e->n[j][k] + 1.0;
        }
    }
}

void mgl_coil_estimator_observe(MglCoilEstimator *e, const double gaps[4], const double currents[4],
                                double h, int delay, const double *e1, const double *e2)
{
    double newest[MGL_COIL_SAMPLE], prev[4], f0 = e->f0, lPM = e->lPM, pm = e->pm;
    int k, j, had = e->has_prev, field = delay ? 12 : 8;
    long long count;
    memcpy(prev, e->prev, sizeof prev);
    memcpy(e->prev, currents, sizeof e->prev);
    e->has_prev = 1;
    for (k = 0; k < 4; k++) {
        double fa = f0 / (gaps[k] + lPM);
        newest[4 + k] = fa;
        newest[k] = fa * (currents[k] + pm);
    }
    if (!had || !e1 || !e2 || e->n_ring == 0) {
        for (k = 8; k < MGL_COIL_SAMPLE; k++) newest[k] = 0.0;
        mgl_coil_estimator_interrupt(e);
        memcpy(e->prev, currents, sizeof e->prev);
        e->has_prev = 1;
    } else {
        const double *last = e->ring[e->n_ring - 1];
        for (k = 0; k < 4; k++) {
            newest[8 + k] = last[8 + k] + e1[k] * h;
            newest[12 + k] = last[12 + k] + e2[k] * h;
            newest[16 + k] = last[16 + k] + (currents[k] + prev[k]) / 2.0 * h;
        }
        newest[20] = last[20] + h;
    }
    /* ring = ring[-MEANS[-1]:] + (new,) */
    if (e->n_ring > MGL_COIL_MEAN_MAX) {
        memmove(e->ring[0], e->ring[1], sizeof e->ring[0] * MGL_COIL_MEAN_MAX);
        e->n_ring = MGL_COIL_MEAN_MAX;
    }
    memcpy(e->ring[e->n_ring++], newest, sizeof newest);
    count = ++e->count;
    for (j = 0; j < MGL_COIL_N_MEANS; j++) {
        int m = MEANS[j], n;
        double *sums = e->sums[j];
        if (m == 1) {
            /* the mean of one sample is the sample: no running sum */
            memcpy(sums, newest, sizeof newest);
        } else if (count % MGL_COIL_RESUM == 0 && count >= m) {
            double acc[MGL_COIL_SAMPLE];
            int r;
            for (n = 0; n < MGL_COIL_SAMPLE; n++) acc[n] = 0.0;
            for (r = e->n_ring - m; r < e->n_ring; r++)
                for (n = 0; n < MGL_COIL_SAMPLE; n++) acc[n] = acc[n] + e->ring[r][n];
            memcpy(sums, acc, sizeof acc);
        } else if (count > m) {
            const double *old = e->ring[e->n_ring - m - 1];
            for (n = 0; n < MGL_COIL_SAMPLE; n++) sums[n] = sums[n] + newest[n] - old[n];
        } else {
            for (n = 0; n < MGL_COIL_SAMPLE; n++) sums[n] = sums[n] + newest[n];
        }
        if (count >= m) {
            /* means[j] = means[j][-LOOKBACK[j]:] + (sums / m,) */
            double *mean;
            if (e->n_means[j] > LOOKBACK[j]) {
                memmove(e->means[j][0], e->means[j][e->n_means[j] - LOOKBACK[j]],
                        sizeof e->means[j][0] * (size_t)LOOKBACK[j]);
                e->n_means[j] = LOOKBACK[j];
            }
            mean = e->means[j][e->n_means[j]++];
            for (n = 0; n < MGL_COIL_SAMPLE; n++) mean[n] = sums[n] / (double)m;
        }
    }
    if (!e1 || !e2) return;   /* not reached with means held: the running values restarted */
    regress(e, field, e1, e2);
}

int mgl_coil_estimator_informed(const MglCoilEstimator *e, int scale)
{
    double information = e->settings.information, least = e->settings.least[scale];
    int k;
    for (k = 0; k < 4; k++)
        if (!(e->S[scale][k][0] > information && e->S[scale][k][3] > information
              && e->S[scale][k][0] > least * e->n[scale][k]))
            return 0;
    return 1;
}

/* CoilEstimator.estimate(scale, agreement). */
static int estimate_within(const MglCoilEstimator *e, int scale, double agreement, double *L,
                           double *R)
{
    double Ls[4], Rs[4], x[3], Lmin, Lmax, Rmin, Rmax, Lm, Rm;
    int k;
    if (!mgl_coil_estimator_informed(e, scale)) return 0;
    for (k = 0; k < 4; k++) {
        double kappa, rho;
        mgl_solve_ridged(3, e->S[scale][k], e->q[scale][k], MGL_COIL_RIDGE, x);
        kappa = x[0];
        rho = x[1];
        if (!(kappa > 0.0 && rho > 0.0 && isfinite(kappa) && isfinite(rho))) return 0;
        Ls[k] = 1.0 / kappa;
        Rs[k] = rho / kappa / e->R0;
    }
    /* max() and min() of the Python's: the first of equal values (all finite and positive here) */
    Lmin = Lmax = Ls[0];
    Rmin = Rmax = Rs[0];
    for (k = 1; k < 4; k++) {
        if (Ls[k] > Lmax) Lmax = Ls[k];
        if (Ls[k] < Lmin) Lmin = Ls[k];
        if (Rs[k] > Rmax) Rmax = Rs[k];
        if (Rs[k] < Rmin) Rmin = Rs[k];
    }
    if (Lmax > (1.0 + agreement) * Lmin || Rmax > (1.0 + agreement) * Rmin) return 0;
    /* left to right, as the Python writes it */
    Lm = (((Ls[0] + Ls[1]) + Ls[2]) + Ls[3]) / 4.0;
    Rm = (((Rs[0] + Rs[1]) + Rs[2]) + Rs[3]) / 4.0;
    if (!(e->settings.factor_min <= Lm && Lm <= e->settings.factor_max &&
          e->settings.factor_min <= Rm && Rm <= e->settings.factor_max))
        return 0;
    *L = Lm;
    *R = Rm;
    return 1;
}

int mgl_coil_estimator_estimate(const MglCoilEstimator *e, int scale, double *L, double *R)
{
    return estimate_within(e, scale, e->settings.agreement, L, R);
}

double mgl_coil_estimator_unexplained(const MglCoilEstimator *e, int scale)
{
    double worst = 0.0;
    int k;
    for (k = 0; k < 4; k++) {
        const double *s = e->S[scale][k], *b = e->q[scale][k];
        double yy = e->yy[scale][k], x[3], rss, u;
        mgl_solve_ridged(3, s, b, MGL_COIL_RIDGE, x);
        rss = yy - (x[0] * b[0] + x[1] * b[1] + x[2] * b[2]);
        u = yy > 0.0 ? rss / yy : 0.0;
        if (u > worst) worst = u;
    }
    return worst;
}

void mgl_coil_estimator_standard_errors(const MglCoilEstimator *e, int scale, double *se_L,
                                        double *se_R)
{
    static const double U0[3] = {1.0, 0.0, 0.0}, U1[3] = {0.0, 1.0, 0.0};
    double vL = 0.0, vR = 0.0, R0 = e->R0;
    int k;
    for (k = 0; k < 4; k++) {
        const double *s = e->S[scale][k], *b = e->q[scale][k];
        double yy = e->yy[scale][k], n = e->n[scale][k];
        double x[3], c0[3], c1[3], kappa, rho, delta, rss, var, i00, i10, i11, gk, gr;
        mgl_solve_ridged(3, s, b, MGL_COIL_RIDGE, x);
        kappa = x[0];
        rho = x[1];
        delta = x[2];
        rss = yy - (kappa * b[0] + rho * b[1] + delta * b[2]);
        var = (rss > 0.0 ? rss : 0.0) / (n > 4.0 ? n - 3.0 : 1.0);
        mgl_solve_ridged(3, s, U0, MGL_COIL_RIDGE, c0);
        i00 = c0[0];
        i10 = c0[1];
        mgl_solve_ridged(3, s, U1, MGL_COIL_RIDGE, c1);
        i11 = c1[1];
        vL += var * i00 / (kappa * kappa * kappa * kappa);
        gk = -rho / (kappa * kappa * R0);
        gr = 1.0 / (kappa * R0);
        vR += var * (gk * gk * i00 + 2.0 * gk * gr * i10 + gr * gr * i11);
    }
    *se_L = sqrt(vL) / 4.0;
    *se_R = sqrt(vR) / 4.0;
}

/* proposal of an estimate (fL, fR) already made (CoilEstimator.proposal with found) */
static int propose(const MglCoilEstimator *e, int scale, const double present[2], double fL,
                   double fR, double *L, double *R)
{
    double se_L, se_R, tolerance = e->settings.tolerance[scale], c = e->settings.confidence;
    int dL = mgl_coil_differs(fL, present[0], tolerance);
    int dR = mgl_coil_differs(fR, present[1], tolerance);
    if (!(dL || dR)) return 0;
    mgl_coil_estimator_standard_errors(e, scale, &se_L, &se_R);
    if ((dL && fabs(fL - present[0]) > c * se_L) || (dR && fabs(fR - present[1]) > c * se_R)) {
        *L = fL;
        *R = fR;
        return 1;
    }
    return 0;
}

int mgl_coil_estimator_proposal(const MglCoilEstimator *e, int scale, const double present[2],
                                double *L, double *R)
{
    double fL, fR;
    if (!mgl_coil_estimator_estimate(e, scale, &fL, &fR)) return 0;
    return propose(e, scale, present, fL, fR, L, R);
}

/* The least of the four coils' updates of the slow regression's data (min(n[last])). */
static double slow_samples(const MglCoilEstimator *e)
{
    const double *n = e->n[MGL_COIL_N_SCALES - 1];
    double least = n[0];
    int k;
    for (k = 1; k < 4; k++)
        if (n[k] < least) least = n[k];
    return least;
}

int mgl_coil_estimator_decision(MglCoilEstimator *e, const double present[2], double *L,
                                double *R)
{
    const MglCoilSettings *st = &e->settings;
    int last = MGL_COIL_N_SCALES - 1, scale = 0, need = last, found = 0, k, has_slow, has_fast;
    double sL = 0.0, sR = 0.0, fL = 0.0, fR = 0.0, gL = 0.0, gR = 0.0, coil[2], band, step, s2;
    double cap, fits;
    int started = !e->restarted, longer;
    has_slow = mgl_coil_estimator_estimate(e, last, &sL, &sR);
    has_fast = mgl_coil_estimator_estimate(e, 0, &fL, &fR);
    longer = slow_samples(e) >= st->samples;
    fits = has_fast ? mgl_coil_estimator_unexplained(e, 0) : INFINITY;
    if (has_slow) {
        double c = st->consistency;
        int agree;
        e->seen = 1;
        agree = has_fast && !(mgl_coil_differs(fL, sL, c) || mgl_coil_differs(fR, sR, c));
        if (agree && fits < st->exact) {
            found = propose(e, 0, present, fL, fR, &gL, &gR);
            scale = 0;
            need = started ? 0 : last;
        } else if ((agree || !has_fast || fits >= st->fit) && (longer || started)) {
            found = propose(e, last, present, sL, sR, &gL, &gR);
            scale = last;
        }
    } else if (has_fast && !e->seen) {
        found = propose(e, 0, present, fL, fR, &gL, &gR);
        scale = 0;
        need = 0;
    } else if ((!has_fast || fits >= st->fit) && (longer || started)) {
        /* gap noise: the coils' slow estimates heard within the wider noisy_agreement */
        if (estimate_within(e, last, st->noisy_agreement, &sL, &sR)) {
            found = propose(e, last, present, sL, sR, &gL, &gR);
            scale = last;
        }
    }
    if (!found) {
        e->streak = 0.0;
        e->has_first = 0;
        return 0;
    }
    coil[0] = mgl_coil_quantise(gL);
    coil[1] = mgl_coil_quantise(gR);
    band = log(1.0 + st->tolerance[scale]);
    step = fabs(log(gL / present[0]));
    s2 = fabs(log(gR / present[1]));
    if (s2 > step) step = s2;   /* max() of the Python's: the first of equal values */
    step = (step - band) / band;
    step = step * step;
    cap = st->step_evidence;
    for (k = 0; k < e->adoptions; k++) cap = cap / 2.0;
    if (step > cap) step = cap;
    if (e->has_first && !mgl_coil_differs(coil[0], e->first[0], st->stability) &&
        !mgl_coil_differs(coil[1], e->first[1], st->stability)) {
        e->streak += step;
    } else {
        e->streak = step;
        e->has_first = 1;
        e->first[0] = coil[0];
        e->first[1] = coil[1];
    }
    if (e->streak >= mgl_coil_estimator_required(e, need)) {
        *L = gL;
        *R = gR;
        return 1;
    }
    return 0;
}

double mgl_coil_estimator_required(const MglCoilEstimator *e, int scale)
{
    double need;
    int k;
    if (!e->adoptions) return e->settings.evidence[scale];
    need = e->settings.evidence[MGL_COIL_N_SCALES - 1];
    for (k = 0; k < e->adoptions; k++) {
        need *= 2.0;
        if (need >= e->settings.evidence_max) return e->settings.evidence_max;
    }
    return need;
}

void mgl_coil_estimator_adopted(MglCoilEstimator *e)
{
    e->adoptions++;
    e->streak = 0.0;
    e->has_first = 0;
}
