/* The steps the controller serves and the design-node grid: the C twin of maglev/timing.py.
 * The delay estimator is delay.h, the shared solver numerics.h. */
#ifndef MGL_TIMING_H
#define MGL_TIMING_H

#include <stddef.h>

#include "constants.h"   /* the fixed constants, generated from maglev.constants */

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

#endif
