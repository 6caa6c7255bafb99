/* The coils' inductance and resistance identified from the controller's own data: the C twin of
 * maglev/coil.py (see its docstring for the flux balance, the rules and the measurements behind
 * them). The same floating-point operations in the same order as the Python's. */
#ifndef MGL_COIL_H
#define MGL_COIL_H

/** Forgetting factor per coil update [-] (coil.FORGETTING). */
#define MGL_COIL_FORGETTING 0.995
/** Ridge on the normal equations [-] (coil.RIDGE). */
#define MGL_COIL_RIDGE 1e-9
/** Each coil's sums of squared voltage [V^2] and current [A^2] before an estimate is taken. */
#define MGL_COIL_INFORMATION 1e-2
/** The designs follow the identified coil when its L or R differs by more than this part. */
#define MGL_COIL_ADAPT_TOLERANCE 0.1
/** Identified factors are rounded to whole powers of this ratio (2.5 %). */
#define MGL_COIL_FACTOR_STEP 1.025
/** The four coils' factors must agree within this part before they are taken [-]. */
#define MGL_COIL_AGREEMENT 0.1
/** Identified factors outside [MIN, MAX] of the nominal value are taken for bad data [-]. */
#define MGL_COIL_FACTOR_MIN 0.4
#define MGL_COIL_FACTOR_MAX 2.5

/** coil.CoilEstimator: plain data. */
typedef struct {
    double f0, lPM, pm, R0;      /**< flux_constant [H m], l_PM [m], E_PM / N [A], R [ohm] nominal */
    int has_prev;
    double prev_g[4], prev_i[4]; /**< gaps [m] and currents [A] of the last sample */
    double S[4][6];              /**< per coil: normal equations, upper triangle by rows */
    double q[4][3];
} MglCoilEstimator;

void mgl_coil_estimator_init(MglCoilEstimator *e, double flux_constant, double l_PM, double pm,
                             double R);
/** Forget everything (CoilEstimator.reset). */
void mgl_coil_estimator_reset(MglCoilEstimator *e);
/** CoilEstimator.observe: acting, the voltages [V] that acted over the step, e1 and e2 those output
 *  by the last sample and the one before; acting or e2 NULL (none yet): only the sample is kept. */
void mgl_coil_estimator_observe(MglCoilEstimator *e, const double gaps[4], const double currents[4],
                                double h, const double *acting, const double *e1, const double *e2);
/** CoilEstimator.informed. */
int mgl_coil_estimator_informed(const MglCoilEstimator *e);
/** CoilEstimator.estimate: 1 and the (L, R) factors [-] of the nominal, or 0 (None). */
int mgl_coil_estimator_estimate(const MglCoilEstimator *e, double *L, double *R);
/** coil.quantise: factor [-] rounded to a whole power of MGL_COIL_FACTOR_STEP. */
double mgl_coil_quantise(double factor);
/** coil.differs: whether two factors [-] differ by more than MGL_COIL_ADAPT_TOLERANCE. */
int mgl_coil_differs(double a, double b);

#endif
