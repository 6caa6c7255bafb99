/* The delay estimator: which voltage the coils responded to, and whether the host samples late.
 * The C twin of maglev/delay.py. */
#ifndef MGL_DELAY_H
#define MGL_DELAY_H

/** delay.TimingSettings: the delay estimator's thresholds (mgl_timing_settings_default: its
 *  defaults, generated from the Python into settings_defaults.h). */
typedef struct {
    double excitation, forgetting, ridge, margin, dead_band, identified;
    int persistence;
} MglTimingSettings;

/** The defaults of delay.TimingSettings. */
void mgl_timing_settings_default(MglTimingSettings *s);

/** delay.favoured: 1 (b), 0 (a) or -1 (neither) by the lead (b - a) / max(a, b) beyond margin +
 *  dead band, on data whose identification info exceeds the setting; the lead (NaN when
 *  max(a, b) <= 0) in *lead. */
int mgl_favoured(double a, double b, double info, const MglTimingSettings *s, double *lead);

/** delay.DelayEstimator: plain data. */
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
    /* the interval test (delay.DelayEstimator._interval_test): early or late sampling */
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
