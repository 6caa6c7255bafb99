/* The supervisor: which design the law runs with, chosen from what the estimators report. The C
 * twin of maglev/supervisor.py, stage for stage (see its docstring): a design (law.h) is made for
 * a key - the gain schedule's cell, the sample period, the delay assumed, the coil (L, R) and the
 * mode's kind - and every change of it goes through mgl_switch_design. The estimators (sensors.h,
 * timing.h, coil.h) report to the supervisor and read nothing of each other. */
#ifndef MGL_SUPERVISOR_H
#define MGL_SUPERVISOR_H

#include <stddef.h>

#include "law.h"
#include "maglev_controller.h"

/** Carry the law over from design old to new (bumpless, the velocity form; switch_design): the
 *  vertical estimates re-expressed about the new operating point, and
 *  uI += F_new x_hat - F_old x_hat + e_op_old - e_op_new. */
void mgl_switch_design(const MglLawDesign *old, const MglLawDesign *new_design, MglLawState *s);

/** Start afresh at rest at gap [m] with current [A], waiting for a measurement (Supervisor.reset;
 *  the sensor monitor is kept). */
void mgl_supervisor_reset(MglController *c, double gap, double current);

/** The law's design for mode at the present key, made on first use; NULL with msg when the design
 *  fails (Supervisor.design). */
const MglLawDesign *mgl_supervisor_design(MglController *c, int mode, char *msg, size_t len);

/** One sample designed for period [s], h [s] to the next (Supervisor.sample). 0 ok, else msg. */
int mgl_supervisor_sample(MglController *c, const double gaps[4], const double currents[4],
                          double z_ref, int mode, double period, double h, char *msg, size_t len);

#endif
