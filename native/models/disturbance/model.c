/* LinearMotorDisturbanceC's equations: maglev/disturbance.py in C, same order of operations.
 *
 * Summed in, each from its start time on: a step force F_step, a sinusoid F_amp
 * sin(2 pi f_dist (t - t_periodic)), a payload (load_mass at load_x, load_y from t_load until
 * t_unload), and the stator's per-pole slot ripple and armature interference seen by a mover at
 * speed, which give F_z and, through the poles' phase differences, T_alpha. The outputs after
 * doStep(t, h) are the values at t + h.
 */
#include <math.h>

#include "fmu_core.h"
#include "geometry.h"

#define PI 3.141592653589793

static void values_at(FmuInstance *inst, double t)
{
    const double *xk = inst->core.model.xk;
    double fz = 0.0, ta = 0.0;
    int k, on;
    if (!(t < R(t_motor) || R(speed) == 0.0 || (R(F_slot) == 0.0 && R(F_armature) == 0.0))) {
        double s = R(speed) * (t - R(t_motor));
        for (k = 0; k < 4; k++) {
            double f = 0.25 * R(F_slot) * sin(2.0 * PI * (s + xk[k]) / R(slot_pitch)) +
                       0.25 * R(F_armature) * sin(PI * (s + xk[k]) / R(pole_pitch));
            fz += f;
            ta -= xk[k] * f; /* a downward force at x_k turns the magnet by -x_k f */
        }
    }
    if (t >= R(t_step)) fz += R(F_step);
    if (t >= R(t_periodic) && R(F_amp) != 0.0) fz += R(F_amp) * sin(2.0 * PI * R(f_dist) * (t - R(t_periodic)));
    on = t >= R(t_load) && !(R(t_unload) >= 0.0 && t >= R(t_unload));
    R(F_z) = fz;
    R(T_alpha) = ta;
    R(T_beta) = 0.0;
    if (on && R(load_mass) > 0.0) {
        R(m_load) = R(load_mass);
        R(x_load) = R(load_x);
        R(y_load) = R(load_y);
    } else {
        R(m_load) = 0.0;
        R(x_load) = 0.0;
        R(y_load) = 0.0;
    }
}

int model_initialize(FmuInstance *inst, char *msg, size_t len)
{
    int k;
    (void)msg;
    (void)len;
    for (k = 0; k < 4; k++) inst->core.model.xk[k] = R(d) * MGL_S_A[k];
    values_at(inst, inst->core.start_time);
    return 0;
}

int model_do_step(FmuInstance *inst, double t, double h, char *msg, size_t len)
{
    (void)msg;
    (void)len;
    values_at(inst, t + h);
    return 0;
}
