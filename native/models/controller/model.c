/* MaglevControllerC: a thin adapter from the FMU's variables to the native law
 * (native/controller/maglev_controller.h), as fmu_src/maglev_controller_slave.py is to
 * maglev.controller.
 *
 * Timing (docs/timing.md): doStep(t, h) samples the inputs once, at t, with the design for
 * h (mgl_controller_step: a step outside the served range is refused, a tiny one is a hold); the
 * voltages it then outputs hold over [t, t + h]. The outputs do not
 * depend on the inputs within a step. Until the first step the outputs keep their start values.
 * FMI 3.0 with Event Mode: the sample is at each tick of the clock `sample` instead (the same
 * call, for h = Ts), and doStep only advances the time (fmu_core.h, MODEL_CLOCK).
 */
#include <string.h>

#include "fmu_core.h"
#include "maglev_controller.h"

static void params_of(const FmuInstance *inst, MglControllerParams *p)
{
    mgl_controller_default_params(p);
    MGL_CONTROLLER_PARAMETERS_READ(p);  /* generated: parameters.h */
    MGL_CONTROLLER_TUNING_READ(p);      /* generated: parameters.h */
}

int model_initialize(FmuInstance *inst, char *msg, size_t len)
{
    MglControllerParams p;
    int k;
    params_of(inst, &p);
    if (mgl_controller_init(&inst->core.model.law, &p, msg, len)) return 1;
    /* outputs: their start values until the first step (as the pythonfmu twin) */
    for (k = 0; k < N_VARIABLES; k++)
        if (fmu_variables[k].causality == FMU_OUTPUT) {
            if (fmu_variables[k].type == FMU_REAL)
                inst->core.r[k] = fmu_variables[k].start;
            else
                inst->core.i[k] = (int32_t)fmu_variables[k].start;
        }
    return 0;
}

/* one sample at t, its voltages held for h: the inputs read, the law stepped, the outputs set */
static int sample(FmuInstance *inst, double t, double h, char *msg, size_t len)
{
    MglController *c = &inst->core.model.law;
    MglControllerOutputs o;
    const double gaps[4] = {R(gap1), R(gap2), R(gap3), R(gap4)};
    const double currents[4] = {R(i1), R(i2), R(i3), R(i4)};
    char event[512];
    if (mgl_controller_step(c, h, gaps, currents, R(z_ref), I(mode), msg, len)) return 1;
    mgl_controller_outputs(c, &o);
    R(e1) = o.e[0];
    R(e2) = o.e[1];
    R(e3) = o.e[2];
    R(e4) = o.e[3];
    R(Fd_hat) = o.Fd_hat;
    R(z_star) = o.z_star;
    R(z_hat) = o.z_hat;
    R(dz_hat) = o.dz_hat;
    R(T_alpha_hat) = o.T_alpha_hat;
    R(T_beta_hat) = o.T_beta_hat;
    I(sensor_fault) = o.sensor_fault;
    R(gap_residual) = o.gap_residual;
    /* the gap sensor monitor's events: the warnings the pythonfmu twin logs */
    while (mgl_controller_next_event(c, event, sizeof event))
        fmu_log(inst, FMU_WARNING, "logStatusWarning", "t = %g s: %s", t, event);
    return 0;
}

int model_do_step(FmuInstance *inst, double t, double h, char *msg, size_t len)
{
    return sample(inst, t, h, msg, len);
}

/* FMI 3.0 with Event Mode: a tick of the sample clock at t is a sample for the interval Ts */
int model_clock_tick(FmuInstance *inst, double t, double interval, char *msg, size_t len)
{
    return sample(inst, t, interval, msg, len);
}
