/* The law: one sample of the paper's controller for a given design. The C twin of maglev/law.py,
 * function for function (see its docstring for the stages and the reasons behind them):
 * observer correction (mgl_law_correct), the lift the gap-length loop follows
 * (mgl_law_lift_references: gap-length eq. 18, semi-zero-power eq. 25 / Fig. 10), state feedback
 * with the integral of the gap or of the current (mgl_law_control_law: eq. 18, 21, or eq. 17
 * without integral), the limiter (mgl_law_limit), the back-calculation (mgl_law_integrate) and
 * the observer prediction (mgl_law_predict). The law owns its state: only these functions write an
 * MglLawState (mgl_law_rest, mgl_law_start, mgl_law_sample, mgl_law_switch - the one carry-over of
 * every change of design - and mgl_law_repredict). The law knows nothing of why its design is
 * what it is: the supervisor (supervisor.h) chooses it and hands it over with the measurements.
 * The observer's states are indexed by observer_states.h (MGL_OBS_*).
 *
 * Coordinates are the paper's: lift = g_op - gap, di = i - i_op, F_d positive downward. */
#ifndef MGL_LAW_H
#define MGL_LAW_H

#include "design.h"

/** Everything one sample of the law needs (maglev.law.Design). */
typedef struct {
    MglDofDesign dofs[3];        /**< the degrees of freedom's controllers and observers */
    double g_op[3], i_op[3];     /**< operating point per degree of freedom: (g_op, 0, 0) [m], (i_op, 0, 0) [A] */
    double e_op[3];              /**< virtual voltage of the operating point, (R i_op, 0, 0) [V] */
    double period;               /**< sample period the design is made for [s] */
    int delay;                   /**< delay the design assumes: 0 or 1 */
    double lpf;                  /**< semi-zero-power low-pass gain 1 - exp(-2 pi fc period) [-] */
    double limit[3];             /**< the limiter's line (R - a, a i_min, a i_max), a = L / current_limit_tau */
    double e_max, z_min, z_max;  /**< voltage limit [V], range of the gap command [m] */
    int observer;                /**< 1: the observer estimates F_d (eq. 22) */
    int no;                      /**< observer states per degree of freedom (3 or 5) */
} MglLawDesign;

/** What one sample of the law leaves for the next (maglev.law.LawState). */
typedef struct {
    int mode;                    /**< mode the law runs in (of the last sample, or the one
                                      mgl_law_switch carried it into); -1 before the first sample */
    double xbar[3][MGL_NO_MAX];  /**< observer predictions */
    double xhat[3][MGL_NO_MAX];  /**< observer estimates of the last sample */
    double uI[3];                /**< integral part of each virtual voltage [V] */
    double e_prev[3];            /**< virtual voltage applied last [V] */
    double Flpf[3];              /**< low-passed disturbance estimates [N] */
    double zstar;                /**< gap command followed [m] */
    double Fd;                   /**< estimated vertical disturbance force [N] */
    double out[4];               /**< coil voltages of the last sample [V] */
} MglLawState;

/** Proportional part F x of one degree of freedom [V]; de_prev = e_prev - e_op [V]. */
double mgl_law_feedback(const MglDofDesign *D, const double *xh, double de_prev);
/** Observer predictions over the coming sample with acting the virtual voltage over it [V]. */
void mgl_law_predict(const MglLawDesign *d, double xhat[3][MGL_NO_MAX],
                     const double acting[3], double xbar[3][MGL_NO_MAX]);
/** Observer correction (current estimator): xhat = xbar + M (y - C xbar). */
void mgl_law_correct(const MglLawDesign *d, double xbar[3][MGL_NO_MAX], const double gv[3],
                     const double iv[3], double xhat[3][MGL_NO_MAX]);
/** The lift each degree of freedom's gap-length loop follows [m] (s->Flpf advanced). */
void mgl_law_lift_references(const MglLawDesign *d, MglLawState *s,
                             double xhat[3][MGL_NO_MAX], double z_ref, int mode,
                             double lift_ref[3]);
/** Virtual voltage deviations e - e_op before the limits [V] (on the starting sample s->uI is set
 *  to give the voltage at rest). */
void mgl_law_control_law(const MglLawDesign *d, MglLawState *s, double xhat[3][MGL_NO_MAX],
                         const double lift_ref[3], int starting, double e_cmd[3]);
/** Coil voltages of eq. (1) within +/- e_max and the current limits [V]. */
void mgl_law_limit(const MglLawDesign *d, const double e_cmd[3], const double currents[4],
                   double lim[4]);
/** Back-calculation and the integral of the current (zero-power) or of the lift error. */
void mgl_law_integrate(const MglLawDesign *d, MglLawState *s, const double ev[3],
                       const double e_cmd[3], const double gv[3], const double iv[3],
                       const double lift_ref[3], int mode);
/** Error codes of the law's calls (no text in the real-time path). */
enum {
    MGL_LAW_OK = 0,
    MGL_LAW_MODE_CHANGED = 1,   /**< mgl_law_sample in a mode other than the state's: a change of
                                     mode goes through mgl_law_switch first */
    MGL_LAW_NOT_STARTED = 2,    /**< mgl_law_switch before the first sample */
    MGL_LAW_BAD_MODE = 3        /**< a mode not 0, 1, 2 */
};

/** One sample of the law (maglev.law.sample): the four coil voltages [V] into coil; s advanced.
 *  gv, iv: measured virtual gaps and currents (eq. 1); currents: the coils' [A]; mode: s->mode, or
 *  any on the first sample (which starts the integrals and the semi-zero-power command at rest).
 *  MGL_LAW_OK, or MGL_LAW_MODE_CHANGED with s unchanged. */
int mgl_law_sample(const MglLawDesign *d, MglLawState *s, const double gv[3], const double iv[3],
                   const double currents[4], double z_ref, int mode, double coil[4]);

/** The law at rest, waiting for a measurement (maglev.law.rest): operating point (g_op [m], i_op
 *  [A]) of the design it starts with, the centre gap [m] and common current [A] it rests at, the
 *  voltage [V] that holds the current (each coil's output until the first sample). */
void mgl_law_rest(MglLawState *s, double g_op, double i_op, double gap, double current,
                  double voltage);

/** The tilts' observer predictions started at the first measurement gv, iv (maglev.law.start). */
void mgl_law_start(MglLawState *s, const double gv[3], const double iv[3]);

/** The last prediction made again with d from the last estimates, for the coil voltages acting [V]
 *  that acted over the sample under another delay (maglev.law.repredict). */
void mgl_law_repredict(const MglLawDesign *d, MglLawState *s, const double acting[4]);

/** Carry the law over from design old to new_design run in mode (maglev.law.switch: bumpless, the
 *  velocity form; the one carry-over of every change of cell, period, delay, coil and mode).
 *  MGL_LAW_OK, or MGL_LAW_NOT_STARTED / MGL_LAW_BAD_MODE with s unchanged. */
int mgl_law_switch(const MglLawDesign *old, const MglLawDesign *new_design, MglLawState *s,
                   int mode);

/** The last estimate of observer state (MGL_OBS_*) of degree of freedom dof (0 z, 1 alpha, 2 beta);
 *  0 for a state the observer does not have (maglev.law.estimate). */
double mgl_law_estimate(const MglLawState *s, int dof, int state);

#endif
