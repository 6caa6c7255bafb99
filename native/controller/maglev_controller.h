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
 * adapt_coil, the coils' L and R identified from them and designed for (coil.h; stage 6 of the
 * supervisor's). The design is computed in C (design.h) at initialisation and when the schedule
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

#include "controller_params.h"
#include "supervisor.h"

/** The defaults of maglev.config.ControllerConfig (Table 1, Ts 1 ms, tau 0.05 s, fc 0.5 Hz, e_max
 *  24 V, i_min 0.8 of -E_PM/N, the tuned tunables and settings; generated from the Python,
 *  parameter_checks.h). */
void mgl_controller_default_params(MglControllerParams *p);

/** Layout version of MglController: a serialised state (its bytes) carries it so that a state from
 *  another build of the law is refused rather than misread. */
#define MGL_CONTROLLER_STATE_VERSION 12

/** The whole state of one controller: the supervisor's, which holds the law's and the estimators'
 *  (supervisor.h). Plain data, no pointers: copy it with memcpy. */
typedef struct MglController {
    MglSupervisor supervisor;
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
