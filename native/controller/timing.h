/* The steps the controller serves and the design-node grid: the C twin of maglev/timing.py.
 * The delay estimator is delay.h, the shared solver numerics.h. */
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
