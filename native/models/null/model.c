/* A do-nothing model for any config.h: the floor of the benchmark (cosim/bench/native.py).
 *
 * Compiled with a real model's config.h in place of its model.c, it gives an FMU with that
 * model's variables and FMU state whose steps compute nothing: its outputs keep their start
 * values. What it costs per step is what the host and the generic FMI layer cost.
 */
#include "fmu_core.h"

int model_initialize(FmuInstance *inst, char *msg, size_t len)
{
    (void)inst;
    (void)msg;
    (void)len;
    return 0;
}

int model_do_step(FmuInstance *inst, double t, double h, char *msg, size_t len)
{
    (void)inst;
    (void)t;
    (void)h;
    (void)msg;
    (void)len;
    return 0;
}

#ifdef MODEL_CLOCK
int model_clock_tick(FmuInstance *inst, double t, double interval, char *msg, size_t len)
{
    return model_do_step(inst, t, interval, msg, len);
}
#endif
