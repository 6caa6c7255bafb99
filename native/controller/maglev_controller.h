/* The native controller: the C twin of maglev.controller.MaglevController (with the gap sensor
 * monitor of maglev.sensors as the pythonfmu MaglevController FMU configures it), made as the
 * Python is of the law (law.h, maglev/law.py), the supervisor (supervisor.h, maglev/supervisor.py)
 * and the estimators (sensors.h, timing.h, coil.h); this header is the facade (controller.c).
 *
 * Observers (Luenberger, or the disturbance observer with the extra voltage state), gap-length
 * control with or without integral, zero-power and semi-zero-power control, gain scheduling over
 * (gap, current) cells with hysteresis and a velocity-form carry-over, bumpless mode switching,
 * the current limiter with back-calculation, the wait for a first measurement, one sample per
 * communication step h designed for h (h from Ts / 10 to tau / 10; shorter than 1e-6 Ts a hold),
 * the delay the coils saw found from the measurements (timing.h; delay_steps -1, auto) and, with
 * adapt_coil, the coils' L and R identified from them and designed for (coil.h; stage 2c of the
 * Python's). The design is computed in C (design.h) at initialisation and when the schedule
 * enters a new cell, the step or the delay assumed changes or a coil is adopted, for the present
 * cell, step, delay and coil only, and held inline: at the nodes of the design grid (timing.h,
 * mgl_design_nodes) it is made, or taken from the cache of node designs (MGL_NODE_CACHE), and
 * between them interpolated from four node designs (mgl_interpolate_dof).
 *
 * MglController is a plain struct of fixed size with no pointers: an FMU state is a copy of it
 * (memcpy), its serialisation its bytes (same build, same platform). No allocation anywhere.
 * Build with -std=c99 (GCC then does not contract a*b+c into fused multiply-adds, which keeps the
 * sums as the Python's).
 */
#ifndef MAGLEV_CONTROLLER_H
#define MAGLEV_CONTROLLER_H

#include <stddef.h>

#include "coil.h"
#include "delay.h"
#include "design.h"
#include "law.h"
#include "maglev_params.h"
#include "sensors.h"
#include "timing.h"

/** The controller FMU's parameters (the pythonfmu MaglevController's, same names and units). */
typedef struct {
    double Ts;              /**< sample period [s] */
    double tau;             /**< Kessler equivalent time constant [s] */
    double fc;              /**< cut-off of the semi-zero-power low-pass filter [Hz] */
    double e_max;           /**< amplifier voltage limit per coil [V] */
    int delay_steps;        /**< computational delay the design assumes: 0, 1 or -1 (auto) */
    int observer;           /**< 1 disturbance observer (eq. 22), 0 Luenberger (eq. 12) */
    int integral;           /**< 1 gap-length control with integral (eq. 18), 0 eq. (17) only */
    int adapt_coil;         /**< 1 identify the coils' L and R and design for them (coil.h), 0 not */
    double z_min, z_max;    /**< range of the gap command [m] */
    double i_min, i_max;    /**< coil current limits [A] */
    double gap_sensor_min, gap_sensor_max;  /**< range of the gap sensors [m] */
    MglPlantParams nominal; /**< nominal plant the design uses */
    /* the design's tunables (ControllerConfig's fields of the same names; the FMU's parameters
     * among them are maglev.config.TUNING_PARAMETERS) */
    double observer_speeds[MGL_N_OBSERVER_SPEEDS]; /**< observer poles as multiples of the
                                                        Kessler poles' magnitude [-] */
    double cell_gap, cell_current;  /**< the gain schedule's cell: gap [m], current [A] */
    double hysteresis;      /**< a cell is left this many cell widths from its centre [-] */
    double schedule_gaps[2];  /**< gaps the schedule has cells for [m] */
    double schedule_tau;    /**< time constant of the scheduling variables' low-pass [s] */
    double current_limit_tau;  /**< time constant of the current limiter's approach [s] */
    /* the estimators' settings (ControllerConfig.timing, .sensors, .coil) */
    MglTimingSettings timing;
    MglSensorSettings sensors;
    MglCoilSettings coil;
} MglControllerParams;

/** The defaults of maglev.config.ControllerConfig (Table 1, Ts 1 ms, tau 0.05 s, fc 0.5 Hz, e_max
 *  24 V, i_min 0.8 of -E_PM/N, the tuned tunables and settings; generated from the Python,
 *  parameter_checks.h). */
void mgl_controller_default_params(MglControllerParams *p);

/** Layout version of MglController: a serialised state (its bytes) carries it so that a state from
 *  another build of the law is refused rather than misread. */
#define MGL_CONTROLLER_STATE_VERSION 11

/** Designs kept at the nodes of the design grid (timing.h, mgl_design_nodes), least recently used
 *  replaced: a host whose step varies within 0.5-2 ms uses 9 nodes per key. */
#define MGL_NODE_CACHE 24

/** The three degrees of freedom's designs at one node of the design grid, for one key. */
typedef struct {
    int valid;
    int cell[2], delay, kind;    /**< the key: cell, delay, mode's kind (1 zero-power) ... */
    double coil[2], period;      /**< ... coil factors and the node's period [s] */
    int shared;                  /**< the tilts share one design (equal models) */
    unsigned long used;          /**< when last used (MglController.node_clock) */
    MglDofDesign dofs[3];
} MglNodeDesign;

/** Coil adoptions kept for mgl_controller_next_event between drains (more are dropped). */
#define MGL_COIL_EVENTS 4

/** The whole state of one controller: the supervisor's (supervisor.h), the law's (law.h) and the
 *  estimators'. Plain data, no pointers: copy it with memcpy. */
typedef struct MglController {
    MglControllerParams p;
    /* constants derived at initialisation */
    double h_min, h_max;         /**< the steps served [s] (mgl_served_steps) */
    int no;                      /**< observer states per degree of freedom (3 or 5) */
    /* the supervisor: the key of the present design */
    int cell[2];                 /**< the gain schedule's cell */
    double period;               /**< sample period of the present designs [s] */
    int delay;                   /**< delay the present designs assume: 0 or 1 */
    double coil[2];              /**< adopted (L, R) as factors of the nominal [-]; (1, 1) at first */
    /* ... what the key gives: the model, the operating point, the designs ([0] gap-length, [1]
     * zero-power kind), made on first use */
    MglPlantParams model;        /**< nominal with L, R times coil (designs, e_op = R i_op, limiter) */
    double g_op, i_op, e_op[3];
    double sched_a;              /**< 1 - exp(-period / schedule_tau) */
    int design_valid[2];
    MglLawDesign design[2];
    long n_designs;              /**< designs of one degree of freedom computed so far */
    MglNodeDesign nodes[MGL_NODE_CACHE];  /**< designs at the nodes of the design grid */
    unsigned long node_clock;    /**< node designs looked up so far */
    /* the supervisor's state */
    int initialised;             /**< a measurement has come and the observers started at it */
    long count;                  /**< samples run */
    double sched[2];             /**< low-passed scheduling variables (gap [m], current [A]) */
    double h_last;               /**< the step of the last sample [s]: the time to this one */
    int late;                    /**< the host samples late: the time since the last sample is
                                      the present step (reverse Gauss-Seidel), not h_last */
    int n_outputs;               /**< voltages output so far, at most 2 */
    double outputs[2][4];        /**< the coil voltages output by the last sample and the one
                                      before [V], newest first */
    /* the law's state */
    MglLawState law;
    /* the estimators */
    MglDelayEstimator timing;
    MglGapSensorMonitor sensors;
    MglCoilEstimator coil_est;   /**< the coils' L and R from the data (adapt_coil) */
    /* events */
    int timing_event;            /**< a contradiction to report: 1 + the delay assumed, 0 none */
    int n_coil_events;           /**< coil adoptions to report */
    double coil_event[MGL_COIL_EVENTS][4];  /**< each: found (L, R), adopted (L, R) factors [-] */
} MglController;

/** Set up c from p. 0 ok; nonzero: refused, msg names the parameter and its allowed range in the
 *  words of the Python model's ValueError. */
int mgl_controller_init(MglController *c, const MglControllerParams *p, char *msg, size_t len);

/** One communication step of h seconds (MaglevController.step): one sample designed for h, or a
 *  hold for h < 1e-6 Ts. 0 ok; nonzero: refused with msg. A refusal of the arguments (h outside
 *  the steps served: the message names Ts and them; mode not 0/1/2; a gap or current not finite)
 *  leaves the state unchanged; a design that fails inside the step (not seen for physical
 *  parameters) leaves the state of the last sample run. */
int mgl_controller_step(MglController *c, double h, const double gaps[4], const double currents[4],
                        double z_ref, int mode, char *msg, size_t len);

/** One controller sample at the present period (MaglevController.sample); 0 ok, else msg. */
int mgl_controller_sample(MglController *c, const double gaps[4], const double currents[4],
                          double z_ref, int mode, char *msg, size_t len);

/** The outputs, exactly as the pythonfmu MaglevController's compute() sets them. */
typedef struct {
    double e[4], Fd_hat, z_star, z_hat, dz_hat, T_alpha_hat, T_beta_hat, gap_residual;
    int sensor_fault;
} MglControllerOutputs;
void mgl_controller_outputs(const MglController *c, MglControllerOutputs *o);

/** The sensor monitor's, the timing check's and the coil adoptions' events since the last call (the
 *  warnings the pythonfmu FMU logs), in that order: returns 1 and writes one message per call while
 *  there are any, else 0. The timing check keeps one message between drains, the coil adoptions
 *  MGL_COIL_EVENTS (the FMU drains after every step). */
int mgl_controller_next_event(MglController *c, char *msg, size_t len);

#endif
