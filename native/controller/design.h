/* Control design for one degree of freedom, as maglev/design.py: models, Kessler poles, gains,
 * observers.
 *
 * The same algorithms as the Python: zero-order hold by a matrix exponential (scaling and
 * squaring of a 13-term Taylor series), Kessler's poles (here in closed form for gamma = 2),
 * Ackermann's formula with the states scaled by the rows of the controllability matrix, and the
 * observer gain by scipy.signal.place_poles' KNV0 (real poles) with Householder QR as LAPACK's
 * dgeqr2/dorg2r, maxiter = MGL_KNV0_MAXITER, rtol = 1e-3. No allocation; everything on the stack.
 */
#ifndef MAGLEV_DESIGN_H
#define MAGLEV_DESIGN_H

#include <stddef.h>

#include "constants.h"   /* the fixed constants, generated from maglev.constants */

#include "linalg.h"
#include "maglev_params.h"
#include "observer_states.h"


/** Mode numbers (maglev.modes). */
enum { MGL_GAP_LENGTH = 0, MGL_ZERO_POWER = 1, MGL_SEMI_ZERO_POWER = 2 };

/** Linear model of one degree of freedom about an operating point, eq. (12) (maglev.design.DofModel). */
typedef struct {
    double m;      /**< mass of the degree of freedom [kg] (J / d^2 for a tilt) */
    double K_A;    /**< force per lift [N/m] */
    double K_B;    /**< force per current [N/A] */
    double R;      /**< resistance [ohm] */
    double L;      /**< incremental inductance at the operating point [H] */
    double f_off;  /**< force of the operating point beyond the nominal weight [N] */
} MglDofModel;

/** Discrete controller and observer of one degree of freedom (maglev.design.DofDesign). */
typedef struct {
    int no;                      /**< observer states: 3 (Luenberger), 5 (disturbance observer) */
    double Phi[MGL_NO_MAX][MGL_NO_MAX];  /**< observer model */
    double Gam[MGL_NO_MAX];      /**< observer input column */
    double off[MGL_NO_MAX];      /**< discrete effect of the operating point's force offset */
    double M[MGL_NO_MAX][2];     /**< current-estimator gain */
    double Fx[3];                /**< state feedback on (lift, lift rate, di) [V/m, V s/m, V/A] */
    double Fu;                   /**< gain on the previous voltage (delay design) [-] */
    double Fw;                   /**< gain on the integral state; 0 without integral */
    double Kr;                   /**< preliminary gain of eq. (17) (design without integral) [V/m] */
    double K_A, K_B, f_off;      /**< of the model */
} MglDofDesign;

/** maglev.design.dof_model: model of dof (0 z, 1 alpha, 2 beta) at (g_op [m], i_op [A]). */
void mgl_dof_model(const MglPlantParams *p, int dof, double g_op, double i_op, MglDofModel *model);

/** maglev.design.design_dof. mode: MGL_GAP_LENGTH or MGL_ZERO_POWER; observer_speeds the observer
 *  poles as multiples of the Kessler poles' magnitude (the first of MGL_N_OBSERVER_SPEEDS the
 *  observer's order uses). Returns 0, or nonzero with msg when the design is impossible
 *  (zero-power without integral, a singular matrix). */
int mgl_design_dof(const MglDofModel *model, double Ts, double tau, int mode, int delay_steps,
                   int disturbance_observer, int integral,
                   const double observer_speeds[MGL_N_OBSERVER_SPEEDS], MglDofDesign *out,
                   char *msg, size_t len);

/* Building blocks (row-major, leading dimension MGL_LD: linalg.h). */
/** Kessler poles [rad/s] of order 3 or 4 (gamma = 2), sorted as maglev.design.kessler_poles. */
void mgl_kessler_poles(int order, double tau, double re[4], double im[4]);
/** State-feedback row F (length n <= 6) with eig(A - B F) = poles (complex, re/im), Ackermann. */
int mgl_ackermann(int n, const double *A, const double *B, const double *pre, const double *pim,
                  double *F);

#endif
