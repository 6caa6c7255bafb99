/* The host's timing as the controller sees it: the steps it serves and the delay the coils saw.
 * The C twin of maglev/timing.py (see its docstring for the rules and the reasons behind them). */
#ifndef MGL_TIMING_H
#define MGL_TIMING_H

#include <stddef.h>

/** delay_steps value that lets the controller find the delay itself (its default). */
#define MGL_DELAY_AUTO (-1)
/** A step shorter than this fraction of Ts is a hold. */
#define MGL_HOLD_FRACTION 1e-6
/** The shortest step served, as a fraction of Ts. */
#define MGL_MIN_STEP_FRACTION 0.1
/** Designs are made for steps rounded to a multiple of Ts / MGL_PERIOD_GRID. */
#define MGL_PERIOD_GRID 1000
/** Relative slack on the ends of the served range. */
#define MGL_STEP_SLACK 1e-9
/** Designs are computed at the nodes Ts 2^(k / MGL_NODES_PER_OCTAVE) (timing.NODES_PER_OCTAVE). */
#define MGL_NODES_PER_OCTAVE 3
/** Nodes a design between them is interpolated from (timing.INTERPOLATION_NODES). */
#define MGL_INTERPOLATION_NODES 4
/** A coil's sample informs the estimate only when its voltage changed by more than this [V]. */
#define MGL_EXCITATION 1e-3
/** timing.TimingSettings: the delay estimator's thresholds (mgl_timing_settings_default: its
 *  defaults, generated from the Python into settings_defaults.h). */
typedef struct {
    double excitation, forgetting, ridge, margin, dead_band, identified;
    int persistence;
} MglTimingSettings;

/** The defaults of timing.TimingSettings. */
void mgl_timing_settings_default(MglTimingSettings *s);

/** The largest system mgl_solve_ridged solves. */
#define MGL_SOLVE_MAX 5

/** x of (S + ridge I) x = q, S the upper triangle by rows of a symmetric positive definite n x n
 *  (n <= MGL_SOLVE_MAX), q n entries: Gaussian elimination without pivoting on the upper
 *  triangle. The Python's timing._solve, the same operations in the same order, and so equal to
 *  the bit to its written-out timing._solve4 and coil._solve3 (the same operations, unrolled
 *  there because a Python loop costs about three times as much; tests/test_timing.py checks it). One
 *  routine for the delay (n = 4), interval (n = 5) and coil (n = 3) regressions. */
void mgl_solve_ridged(int n, const double *S, const double *q, double ridge, double *x);

/** timing._identification: the smallest ratio of a pivot of the unridged elimination of S (upper
 *  triangle by rows, n x n) to its diagonal entry, stopping at the first not above least. */
double mgl_identification(int n, const double *S, double least);

/** timing.favoured: 1 (b), 0 (a) or -1 (neither) by the lead (b - a) / max(a, b) beyond margin +
 *  dead band, on data whose identification info exceeds the setting; the lead (NaN when
 *  max(a, b) <= 0) in *lead. */
int mgl_favoured(double a, double b, double info, const MglTimingSettings *s, double *lead);

/** The shortest and longest step served [s] (timing.served_steps). */
void mgl_served_steps(double Ts, double tau, double fc, double *h_min, double *h_max);
/** The period designed for when stepped by h [s] (timing.design_period). */
double mgl_design_period(double h, double Ts, double h_min, double h_max);
/** The k-th node of the design grid [s] (timing.node_period). */
double mgl_node_period(int k, double Ts);
/** The nodes [s] and Lagrange weights [-] period's design is interpolated from
 *  (timing.design_nodes): their number, or 0 when period is a node (its design is computed). */
int mgl_design_nodes(double period, double Ts, double h_min, double h_max,
                     double nodes[MGL_INTERPOLATION_NODES], double weights[MGL_INTERPOLATION_NODES]);
/** The message of a refused step (timing.step_refusal); returns 1. */
int mgl_step_refusal(double h, double Ts, double h_min, double h_max, char *msg, size_t len);

/** timing.DelayEstimator: plain data. */
typedef struct {
    double f0, lPM, pm;          /**< flux_constant, l_PM, E_PM / N of the nominal plant */
    MglTimingSettings settings;  /**< the thresholds */
    int has_prev;
    double prev_g[4], prev_i[4]; /**< gaps [m] and currents [A] of the last sample */
    int n_out;                   /**< voltages recorded: 0, 1, 2 (e1, then e2 too) */
    double e1[4], e2[4];         /**< voltages output by the last sample and the one before [V] */
    double S[10], q[4];          /**< normal equations, upper triangle by rows */
    int count;                   /**< informative samples in a row against the delay assumed */
    int favour;                  /**< the delay the last informative sample favoured, -1 none */
    long updates;                /**< informative samples so far */
    double lead, info;           /**< the last informative sample's lead and identification */
    /* the interval test (DelayEstimator._interval_test): early or late sampling */
    double S5[15], q5[5];        /**< its normal equations, upper triangle by rows */
    int late_count;              /**< informative samples in a row against the sampling assumed */
    int late_favour;             /**< what the last informative one favoured: 1 late, 0 early, -1 none */
    long late_updates;           /**< its informative samples so far */
    int late_found;              /**< the last observe found the other sampling */
    double late_lead, late_info; /**< the interval test's last lead and identification */
} MglDelayEstimator;

/** Set up with the settings s and reset (DelayEstimator(params, settings)). */
void mgl_delay_estimator_init(MglDelayEstimator *e, double flux_constant, double l_PM, double pm,
                              const MglTimingSettings *s);
/** Other settings (DelayEstimator(params, settings)); the history is kept. */
void mgl_delay_estimator_configure(MglDelayEstimator *e, const MglTimingSettings *s);
void mgl_delay_estimator_reset(MglDelayEstimator *e);
/** DelayEstimator.observe: 1 when this sample informed the estimate and count >= PERSISTENCE.
 *  h the last step, h_step this one [s], late the sampling assumed (the flux balance is regressed
 *  over h_step if late, else over h); h_step != h runs the interval test too (late_found). */
int mgl_delay_estimator_observe(MglDelayEstimator *e, const double gaps[4],
                                const double currents[4], double h, int assumed, double h_step,
                                int late);
/** DelayEstimator.reset_interval: forget the interval test's information. */
void mgl_delay_estimator_reset_interval(MglDelayEstimator *e);
/** DelayEstimator.resampled: the sampling assumed changed; the flux balance starts again. */
void mgl_delay_estimator_resampled(MglDelayEstimator *e);
/** DelayEstimator.output: the voltages the sample output [V]. */
void mgl_delay_estimator_output(MglDelayEstimator *e, const double v[4]);
/** The coefficients (a, b, c, d) of the regression so far. */
void mgl_delay_estimator_coefficients(const MglDelayEstimator *e, double th[4]);

#endif
