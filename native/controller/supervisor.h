/* The supervisor: which design the law runs with, chosen from what the estimators report. The C
 * twin of maglev/supervisor.py, stage for stage (see its docstring): a design (law.h) is made for
 * a key - the gain schedule's cell, the sample period, the delay assumed, the coil (L, R) and the
 * mode's kind - and every change of it, the mode's included, is carried over by mgl_law_switch. The
 * supervisor hands the law designs and measurements and writes none of the law's state; the
 * estimators (sensors.h, timing.h, coil.h) report to it. */
#ifndef MGL_SUPERVISOR_H
#define MGL_SUPERVISOR_H

#include <stddef.h>

#include "coil.h"
#include "controller_params.h"
#include "delay.h"
#include "law.h"
#include "schedule.h"
#include "sensors.h"
#include "timing.h"

/** Designs kept at the nodes of the design grid (timing.h, mgl_design_nodes), least recently used
 *  replaced: a host whose step varies within 0.5-2 ms uses 9 nodes per key. */
#ifndef MGL_NODE_CACHE
#define MGL_NODE_CACHE 24
#endif

/** The three degrees of freedom's designs at one node of the design grid, for one key. */
typedef struct {
    int valid;
    int cell[2], delay, kind;    /**< the key: cell, delay, mode's kind (1 zero-power) ... */
    double coil[2], period;      /**< ... coil factors and the node's period [s] */
    int shared;                  /**< the tilts share one design (equal models) */
    unsigned long used;          /**< when last used (MglSupervisor.node_clock) */
    MglDofDesign dofs[3];
} MglNodeDesign;

/** Coil adoptions kept for mgl_controller_next_event between drains (more are dropped). */
#define MGL_COIL_EVENTS 4

/** The supervisor's state (maglev.supervisor.Supervisor): its settings, the key of the present
 *  design and what it gives, the scheduling, the outputs' history, the law's state (written only by
 *  law.h's functions) and the estimators (each written only by its own functions). Plain data. */
typedef struct {
    MglControllerParams p;
    /* constants derived at initialisation */
    double h_min, h_max;         /**< the steps served [s] (mgl_served_steps) */
    MglSchedule schedule;        /**< the gain schedule's settings (schedule.h) */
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
} MglSupervisor;

/** Set up s from the checked settings p: the estimators, the rest at z0, the starting cell's design.
 *  0 ok; nonzero when the design fails, with msg. */
int mgl_supervisor_init(MglSupervisor *s, const MglControllerParams *p, char *msg, size_t len);

/** Start afresh at rest at gap [m] with current [A], waiting for a measurement (Supervisor.reset;
 *  the sensor monitor is kept). */
void mgl_supervisor_reset(MglSupervisor *s, double gap, double current);

/** The law's design for mode at the present key, made on first use; NULL with msg when the design
 *  fails (Supervisor.design). */
const MglLawDesign *mgl_supervisor_design(MglSupervisor *s, int mode, char *msg, size_t len);

/** One sample designed for period [s], h [s] to the next (Supervisor.sample). 0 ok, else msg. */
int mgl_supervisor_sample(MglSupervisor *s, const double gaps[4], const double currents[4],
                          double z_ref, int mode, double period, double h, char *msg, size_t len);

#endif
