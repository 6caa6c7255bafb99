/* The coils' inductance and resistance identified from the controller's own data: the C twin of
 * maglev/coil.py (see its docstring for the flux balance, the two regressions on differences of
 * means, the rules and the measurements behind them). The same floating-point operations in the
 * same order as the Python's. */
#ifndef MGL_COIL_H
#define MGL_COIL_H

#include "constants.h"   /* the fixed constants (coil.SCALES, RESUM, RIDGE, ...), generated */

/** coil.CoilSettings: the thresholds of the estimator (see its docstring). */
typedef struct {
    double tolerance[MGL_COIL_N_SCALES], least[MGL_COIL_N_SCALES];
    double forgetting, information, confidence, agreement, factor_min, factor_max;
    double evidence[MGL_COIL_N_SCALES], evidence_max, step_evidence, stability, consistency, fit;
    double exact, samples, noisy_agreement, excitation;
} MglCoilSettings;

/** The tuned settings (coil.DEFAULT_SETTINGS). */
void mgl_coil_settings_default(MglCoilSettings *s);

/** coil.CoilEstimator: plain data (copied with memcpy). */
typedef struct {
    double f0, lPM, pm, R0;      /**< flux_constant [H m], l_PM [m], E_PM / N [A], R [ohm] nominal */
    MglCoilSettings settings;    /**< the thresholds */
    int has_prev;                /**< prev is not None */
    double prev[4];              /**< currents of the last sample [A] */
    int n_ring;                  /**< samples in ring (at most MGL_COIL_MEAN_MAX + 1) */
    double ring[MGL_COIL_MEAN_MAX + 1][MGL_COIL_SAMPLE];   /**< the last samples, oldest first */
    double sums[MGL_COIL_N_MEANS][MGL_COIL_SAMPLE];        /**< running sums of the last m samples */
    int n_means[MGL_COIL_N_MEANS];                         /**< means held per length */
    /** per length m: the means of the last LOOKBACK + 1 samples, oldest first */
    double means[MGL_COIL_N_MEANS][MGL_COIL_LOOKBACK_MAX + 1][MGL_COIL_SAMPLE];
    long long count;             /**< samples in the running values */
    /* per regression of SCALES and coil: normal equations (upper triangle by rows), sum of y^2,
     * sum of the weights */
    double S[MGL_COIL_N_SCALES][4][6];
    double q[MGL_COIL_N_SCALES][4][3];
    double yy[MGL_COIL_N_SCALES][4];
    double n[MGL_COIL_N_SCALES][4];
    /* the decision (CoilEstimator.decision) */
    int seen;                    /**< the slow regression has given an estimate since the reset */
    int restarted;               /**< restarted since (CoilSettings.samples) */
    double streak;               /**< evidence of the present run of proposals [-] */
    int has_first;               /**< first is not None */
    double first[2];             /**< the run's first proposal, quantised [-] */
    int adoptions;               /**< coils adopted since the reset */
} MglCoilEstimator;

/** Set up with the settings (CoilEstimator(params, settings)) and reset. */
void mgl_coil_estimator_init(MglCoilEstimator *e, double flux_constant, double l_PM, double pm,
                             double R, const MglCoilSettings *settings);
/** Forget everything (CoilEstimator.reset): the late-sampling switch, a reset of the law. */
void mgl_coil_estimator_reset(MglCoilEstimator *e);
/** Forget the regressions, keep the samples (CoilEstimator.restart): the delay switched. */
void mgl_coil_estimator_restart(MglCoilEstimator *e);
/** The running values start again (CoilEstimator.interrupt): a sensor flagged. */
void mgl_coil_estimator_interrupt(MglCoilEstimator *e);
/** CoilEstimator.observe: the sample's gaps [m] and currents [A], h [s] after the last one; e1 and
 *  e2 the voltages [V] output by the last sample and the one before (NULL: none yet, the running
 *  values start here), delay (0 or 1) which of them acted over the step. */
void mgl_coil_estimator_observe(MglCoilEstimator *e, const double gaps[4], const double currents[4],
                                double h, int delay, const double *e1, const double *e2);
/** CoilEstimator.informed(scale). */
int mgl_coil_estimator_informed(const MglCoilEstimator *e, int scale);
/** CoilEstimator.estimate(scale): 1 and the (L, R) factors [-] of the nominal, or 0 (None). */
int mgl_coil_estimator_estimate(const MglCoilEstimator *e, int scale, double *L, double *R);
/** CoilEstimator.unexplained(scale): residual over sum of y^2 of the worst coil [-]. */
double mgl_coil_estimator_unexplained(const MglCoilEstimator *e, int scale);
/** CoilEstimator.standard_errors(scale): the standard errors [-] of the estimate's L and R. */
void mgl_coil_estimator_standard_errors(const MglCoilEstimator *e, int scale, double *se_L,
                                        double *se_R);
/** CoilEstimator.proposal(scale, present): 1 and the (L, R) factors [-] the designs should take,
 *  or 0 (None); present: the coil (L, R) factors the designs are made for. */
int mgl_coil_estimator_proposal(const MglCoilEstimator *e, int scale, const double present[2],
                                double *L, double *R);
/** CoilEstimator.decision(present): 1 and the (L, R) factors [-] to adopt now, or 0 (None). */
int mgl_coil_estimator_decision(MglCoilEstimator *e, const double present[2], double *L,
                                double *R);
/** CoilEstimator.required(scale): the evidence the next adoption on regression scale needs [-]. */
double mgl_coil_estimator_required(const MglCoilEstimator *e, int scale);
/** CoilEstimator.adopted: the caller has adopted the decision's coil. */
void mgl_coil_estimator_adopted(MglCoilEstimator *e);
/** coil.quantise: factor [-] rounded to a whole power of MGL_COIL_FACTOR_STEP. */
double mgl_coil_quantise(double factor);
/** coil.differs: whether two factors [-] differ by more than tolerance (as ratios). */
int mgl_coil_differs(double a, double b, double tolerance);

#endif
