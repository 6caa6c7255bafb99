/* LinearMotorDisturbanceC's equations: maglev/disturbance.py in C, same order of operations.
 *
 * Summed in, each from its start time on: a step force F_step, a sinusoid F_amp
 * sin(2 pi f_dist (t - t_periodic)), a payload (load_mass at load_x, load_y from t_load until
 * t_unload), and the stator passed by a mover at speed from t_motor on, s = speed (t - t_motor):
 * F_z += F_slot sin(2 pi s / slot_pitch) + F_armature sin(pi s / pole_pitch) and
 * T_alpha += T_slot sin(2 pi s / slot_pitch) + T_armature sin(pi s / pole_pitch), the whole
 * magnet's force and torque amplitudes (given, not derived from the pole positions: how a real
 * stator's ripple splits into force and torque depends on where the poles sit against the slots).
 * A payload taken off (t_unload >= 0) no later than it is put on is refused at initialisation.
 * The outputs after doStep(t, h) are the values at t + h.
 */
#include <math.h>
#include <stdio.h>

#include "fmu_core.h"
#include "maglev_params.h"

#define PI 3.141592653589793

static void values_at(FmuInstance *inst, double t)
{
    double fz = 0.0, ta = 0.0;
    int on;
    if (!(t < R(t_motor) || R(speed) == 0.0 ||
          !(R(F_slot) != 0.0 || R(F_armature) != 0.0 || R(T_slot) != 0.0 || R(T_armature) != 0.0))) {
        double s = R(speed) * (t - R(t_motor));
        double slot = sin(2.0 * PI * s / R(slot_pitch));
        double armature = sin(PI * s / R(pole_pitch));
        fz = R(F_slot) * slot + R(F_armature) * armature;
        ta = R(T_slot) * slot + R(T_armature) * armature;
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
    /* DisturbanceParameters.validate's contradiction (each range is checked when it is set) */
    if (R(t_unload) >= 0.0 && R(t_unload) <= R(t_load)) {
        char unload[40], load[40];
        mgl_repr_double(R(t_unload), unload, sizeof unload);
        mgl_repr_double(R(t_load), load, sizeof load);
        snprintf(msg, len, "parameters t_unload = %s s and t_load = %s s contradict each other: the "
                 "payload would be taken off before (or as) it is put on; allowed t_unload > t_load, "
                 "or t_unload < 0 (never)", unload, load);
        return 1;
    }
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
