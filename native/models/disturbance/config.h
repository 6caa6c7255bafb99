/* LinearMotorDisturbanceC: loads and the forces of a linear motor stator (maglev/disturbance.py).
 *
 * Identity and variables of the native twin of the pythonfmu LinearMotorDisturbance; see
 * native/models/plant/config.h for the table's columns. Every part defaults to off.
 */
#ifndef MAGLEV_DISTURBANCE_CONFIG_H
#define MAGLEV_DISTURBANCE_CONFIG_H

#include <math.h>

#define MODEL_NAME "LinearMotorDisturbanceC"
#define MODEL_DESCRIPTION "Disturbances of the maglev mover: step and sinusoidal forces, a payload put on and taken off, and the slot ripple and armature interference of a linear motor stator. Every part defaults to off. Native C twin of LinearMotorDisturbance."
#define MODEL_GUID "{5c1f6a52-4a8e-4e0b-9a43-0d6b6f1c2a03}"
#define MODEL_TOKEN "{5c1f6a52-4a8e-4e0b-9a43-0d6b6f1c3a03}"

#define MODEL_VARIABLES(X) \
    X(F_z, REAL, OUTPUT, CONTINUOUS, "N", 0.0, -INFINITY, INFINITY, 0, "vertical force on the magnet, positive downward") \
    X(T_alpha, REAL, OUTPUT, CONTINUOUS, "N.m", 0.0, -INFINITY, INFINITY, 0, "torque, positive in the sense of theta") \
    X(T_beta, REAL, OUTPUT, CONTINUOUS, "N.m", 0.0, -INFINITY, INFINITY, 0, "torque, positive in the sense of phi") \
    X(m_load, REAL, OUTPUT, CONTINUOUS, "kg", 0.0, -INFINITY, INFINITY, 0, "payload mass") \
    X(x_load, REAL, OUTPUT, CONTINUOUS, "m", 0.0, -INFINITY, INFINITY, 0, "payload position along the alpha axis") \
    X(y_load, REAL, OUTPUT, CONTINUOUS, "m", 0.0, -INFINITY, INFINITY, 0, "payload position along the beta axis") \
    X(F_step, REAL, PARAMETER, FIXED, "N", 0.0, -1e4, 1e4, 0, "step force on the magnet, positive downward") \
    X(t_step, REAL, PARAMETER, FIXED, "s", 0.0, 0.0, 1e9, 0, "time the step force starts") \
    X(F_amp, REAL, PARAMETER, FIXED, "N", 0.0, -1e4, 1e4, 0, "amplitude of the sinusoidal force") \
    X(f_dist, REAL, PARAMETER, FIXED, "Hz", 0.0, 0.0, 1e3, 0, "frequency of the sinusoidal force") \
    X(t_periodic, REAL, PARAMETER, FIXED, "s", 0.0, 0.0, 1e9, 0, "time the sinusoidal force starts") \
    X(load_mass, REAL, PARAMETER, FIXED, "kg", 0.0, 0.0, 100.0, 0, "payload mass") \
    X(load_x, REAL, PARAMETER, FIXED, "m", 0.0, -1.0, 1.0, 0, "payload position along the alpha axis (-d: midpoint of poles 1 and 4)") \
    X(load_y, REAL, PARAMETER, FIXED, "m", 0.0, -1.0, 1.0, 0, "payload position along the beta axis") \
    X(t_load, REAL, PARAMETER, FIXED, "s", 0.0, 0.0, 1e9, 0, "time the payload is put on") \
    X(t_unload, REAL, PARAMETER, FIXED, "s", -1.0, -1e9, 1e9, 0, "time the payload is taken off (negative: never)") \
    X(speed, REAL, PARAMETER, FIXED, "m/s", 0.0, -100.0, 100.0, 0, "speed of the mover over the linear motor stator") \
    X(slot_pitch, REAL, PARAMETER, FIXED, "m", 0.02, 0.0, 10.0, FMU_MIN_EXCLUSIVE, "slot pitch of the stator; ripple frequency = speed / slot_pitch") \
    X(F_slot, REAL, PARAMETER, FIXED, "N", 0.0, -1e4, 1e4, 0, "amplitude of the slot ripple force on the whole magnet (vertical, positive downward), F_slot sin(2 pi s / slot_pitch)") \
    X(T_slot, REAL, PARAMETER, FIXED, "N.m", 0.0, -1e4, 1e4, 0, "amplitude of the slot ripple's pitching torque (sense of theta), T_slot sin(2 pi s / slot_pitch)") \
    X(pole_pitch, REAL, PARAMETER, FIXED, "m", 0.06, 0.0, 10.0, FMU_MIN_EXCLUSIVE, "pole pitch of the armature winding") \
    X(F_armature, REAL, PARAMETER, FIXED, "N", 0.0, -1e4, 1e4, 0, "amplitude of the armature-flux interference force on the whole magnet (vertical, positive downward), F_armature sin(pi s / pole_pitch)") \
    X(T_armature, REAL, PARAMETER, FIXED, "N.m", 0.0, -1e4, 1e4, 0, "amplitude of the armature interference's pitching torque (sense of theta), T_armature sin(pi s / pole_pitch)") \
    X(t_motor, REAL, PARAMETER, FIXED, "s", 0.0, 0.0, 1e9, 0, "time the mover starts passing the stator")

/** The disturbance is a function of time: it has no state (a struct with one unused member,
 *  since C has no empty structs). */
typedef struct {
    char unused;
} ModelData;

#endif
