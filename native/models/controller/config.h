/* MaglevControllerC: the discrete 3-degree-of-freedom controller (maglev/controller.py), as a
 * thin adapter to the native law (native/controller/maglev_controller.h).
 *
 * Identity and variables of the native twin of the pythonfmu MaglevController; see
 * native/models/plant/config.h for the table's columns. The controller's own parameters' rows,
 * MGL_CONTROLLER_PARAMETERS, are generated from maglev.parameters (parameters.h, written by
 * build_fmu/controller_table.py); the nominal plant's follow, then the tunables',
 * MGL_CONTROLLER_TUNING (generated from maglev.config.TUNING_PARAMETERS). Ranges that depend
 * on other parameters (tau > 10 Ts, fc <= 0.5 / Ts, i_min > -E_PM / N, z_max > z_min,
 * gap_sensor_min < gap_sensor_max) are checked at the end of initialisation, in the law's words.
 */
#ifndef MAGLEV_CONTROLLER_CONFIG_H
#define MAGLEV_CONTROLLER_CONFIG_H

#include <math.h>

#include "maglev_controller.h"
#include "parameters.h"

#define MODEL_NAME "MaglevControllerC"
#define MODEL_DESCRIPTION "Discrete 3-degree-of-freedom controller of the 4-pole hybrid electromagnet: Luenberger or disturbance observer, gap-length, zero-power and semi-zero-power control, Kessler poles, gain-scheduled over the operating point. Native C twin of MaglevController: the design is computed in C at initialisation and when the schedule enters a new cell, so every parameter stays settable."
#define MODEL_GUID "{5c1f6a52-4a8e-4e0b-9a43-0d6b6f1c2a02}"
#define MODEL_TOKEN "{5c1f6a52-4a8e-4e0b-9a43-0d6b6f1c3a02}"

#define MODEL_VARIABLES(X) \
    X(gap1, REAL, INPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "measured air gap at pole 1") \
    X(gap2, REAL, INPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "measured air gap at pole 2") \
    X(gap3, REAL, INPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "measured air gap at pole 3") \
    X(gap4, REAL, INPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "measured air gap at pole 4") \
    X(i1, REAL, INPUT, CONTINUOUS, "A", 0.0, -INFINITY, INFINITY, 0, "measured coil current of pole 1") \
    X(i2, REAL, INPUT, CONTINUOUS, "A", 0.0, -INFINITY, INFINITY, 0, "measured coil current of pole 2") \
    X(i3, REAL, INPUT, CONTINUOUS, "A", 0.0, -INFINITY, INFINITY, 0, "measured coil current of pole 3") \
    X(i4, REAL, INPUT, CONTINUOUS, "A", 0.0, -INFINITY, INFINITY, 0, "measured coil current of pole 4") \
    X(z_ref, REAL, INPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "gap command for gap-length mode") \
    X(mode, INTEGER, INPUT, DISCRETE, "", 0, 0, 2, 0, "0 gap-length, 1 zero-power, 2 semi-zero-power") \
    X(e1, REAL, OUTPUT, CONTINUOUS, "V", 0.0, -INFINITY, INFINITY, 0, "coil voltage command of pole 1") \
    X(e2, REAL, OUTPUT, CONTINUOUS, "V", 0.0, -INFINITY, INFINITY, 0, "coil voltage command of pole 2") \
    X(e3, REAL, OUTPUT, CONTINUOUS, "V", 0.0, -INFINITY, INFINITY, 0, "coil voltage command of pole 3") \
    X(e4, REAL, OUTPUT, CONTINUOUS, "V", 0.0, -INFINITY, INFINITY, 0, "coil voltage command of pole 4") \
    X(Fd_hat, REAL, OUTPUT, CONTINUOUS, "N", 0.0, -INFINITY, INFINITY, 0, "estimated vertical disturbance force, positive downward") \
    X(z_star, REAL, OUTPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "gap command the gap-length loop is following (the estimated gap in zero-power mode)") \
    X(z_hat, REAL, OUTPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "estimated centre gap") \
    X(dz_hat, REAL, OUTPUT, CONTINUOUS, "m/s", 0.0, -INFINITY, INFINITY, 0, "estimated rate of the centre gap (positive: gap grows)") \
    X(T_alpha_hat, REAL, OUTPUT, CONTINUOUS, "N.m", 0.0, -INFINITY, INFINITY, 0, "estimated disturbance torque about the alpha axis") \
    X(T_beta_hat, REAL, OUTPUT, CONTINUOUS, "N.m", 0.0, -INFINITY, INFINITY, 0, "estimated disturbance torque about the beta axis") \
    X(sensor_fault, INTEGER, OUTPUT, DISCRETE, "", 0, -INFINITY, INFINITY, 0, "gap sensors: 0 all four used; k = 1..4 gap sensor k excluded (out of range, stuck or jumped) and its gap reconstructed from the other three (gap1 - gap2 + gap3 - gap4 = 0); 5 two or more invalid or not isolable, all used as read") \
    X(gap_residual, REAL, OUTPUT, CONTINUOUS, "m", 0.0, -INFINITY, INFINITY, 0, "parity of the measured gaps, gap1 - gap2 + gap3 - gap4 (0 for a rigid magnet and sound sensors)") \
    MGL_CONTROLLER_PARAMETERS(X) \
    X(m, REAL, PARAMETER, FIXED, "kg", 6.7, 0.0, 1e3, FMU_MIN_EXCLUSIVE, "nominal plant for the design: mass of the magnet without payload (Table 1)") \
    X(J_alpha, REAL, PARAMETER, FIXED, "kg.m2", 0.0195, 0.0, 1e2, FMU_MIN_EXCLUSIVE, "nominal plant for the design: moment of inertia about the alpha axis (Table 1)") \
    X(J_beta, REAL, PARAMETER, FIXED, "kg.m2", 0.0195, 0.0, 1e2, FMU_MIN_EXCLUSIVE, "nominal plant for the design: moment of inertia about the beta axis (Table 1)") \
    X(N, REAL, PARAMETER, FIXED, "1", 100.0, 0.0, 1e5, FMU_MIN_EXCLUSIVE, "nominal plant for the design: turns per coil (Table 1)") \
    X(R, REAL, PARAMETER, FIXED, "Ohm", 0.55, 0.0, 1e3, FMU_MIN_EXCLUSIVE, "nominal plant for the design: coil resistance (Table 1)") \
    X(L, REAL, PARAMETER, FIXED, "H", 0.00605, 0.0, 10.0, FMU_MIN_EXCLUSIVE, "nominal plant for the design: coil inductance at z0, measured (Table 1)") \
    X(S, REAL, PARAMETER, FIXED, "m2", 0.00123, 0.0, 1.0, FMU_MIN_EXCLUSIVE, "nominal plant for the design: area of one pole (Table 1)") \
    X(E_PM, REAL, PARAMETER, FIXED, "A", 1488.0, 0.0, 1e6, FMU_MIN_EXCLUSIVE, "nominal plant for the design: magnetomotive force of one permanent magnet (Table 1)") \
    X(l_PM, REAL, PARAMETER, FIXED, "m", 0.0022, 0.0, 0.1, FMU_MIN_EXCLUSIVE, "nominal plant for the design: thickness of a permanent magnet (Table 1)") \
    X(z0, REAL, PARAMETER, FIXED, "m", 0.00549, 0.0, 0.012, FMU_MIN_EXCLUSIVE, "nominal plant for the design: nominal equilibrium gap (Table 1)") \
    X(d, REAL, PARAMETER, FIXED, "m", 0.075, 0.0, 10.0, FMU_MIN_EXCLUSIVE, "nominal plant for the design: distance of each pole from the tilt axes (not in the paper: corners of a uniform square plate with Table 1's m and J)") \
    X(k_force, REAL, PARAMETER, FIXED, "1", 0.5678657245124976, 0.0, 10.0, FMU_MIN_EXCLUSIVE, "nominal plant for the design: force calibration for leakage and fringing: m g / f_z(z0, 0) of eq. (3), so that the permanent magnets alone hold m at z0") \
    MGL_CONTROLLER_TUNING(X)

/** FMI 3.0: the sample clock, a periodic input clock whose interval is Ts (fmu_core.h). A host that
 *  uses Event Mode ticks it, and the controller samples at the ticks only; every output is clocked
 *  by it. The FMI 2.0 FMU, and an FMI 3.0 instance without Event Mode, sample at every doStep. */
#define MODEL_CLOCK(X) X(sample, Ts, "the controller's sample clock: a periodic input clock, interval Ts (fixed); the controller samples its inputs and updates its commands and estimates at each tick")

/** The controller's whole state: the law's plain struct (no pointers). */
typedef struct {
    MglController law;
} ModelData;

/** The part of ModelData a rollback of a refused step need not restore (fmu_core.c): the cache of
 *  node designs, derived data whose every valid entry is the design of its key whatever step made
 *  it. A step's save then copies about a tenth of the state instead of all of it. */
#define MODEL_ROLLBACK_SKIP(model) ((model).law.supervisor.nodes)

#endif
