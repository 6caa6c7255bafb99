/* MaglevPlantC: the nonlinear 3-degree-of-freedom 4-pole hybrid electromagnet (maglev/plant.py).
 *
 * Identity and variables of the native twin of the pythonfmu MaglevPlant. The table is the one
 * source of the variables: the generic layer (native/fmi) takes the value references, types,
 * start values and ranges from it, and build_fmu/native.py writes modelDescription.xml from it.
 *
 * X(name, type, causality, variability, unit, start, min, max, flags, description)
 * min/max are checked whenever a value is set (FMU_MIN_EXCLUSIVE: the value must be > min),
 * in the words of the Python model's check_range. +-INFINITY: no bound (finite values only).
 */
#ifndef MAGLEV_PLANT_CONFIG_H
#define MAGLEV_PLANT_CONFIG_H

#include <math.h>

#define MODEL_NAME "MaglevPlantC"
#define MODEL_DESCRIPTION "Nonlinear plant of the 4-pole hybrid electromagnet (Liu, Yakushi, Koseki): per-pole attractive force, coil flux dynamics, rigid body in z, theta, phi, track and landing-stop contacts. Native C twin of MaglevPlant."
/* FMI 2.0 guid and FMI 3.0 instantiationToken */
#define MODEL_GUID "{5c1f6a52-4a8e-4e0b-9a43-0d6b6f1c2a01}"
#define MODEL_TOKEN "{5c1f6a52-4a8e-4e0b-9a43-0d6b6f1c3a01}"

#define MODEL_VARIABLES(X) \
    X(e1, REAL, INPUT, CONTINUOUS, "V", 0.0, -INFINITY, INFINITY, 0, "coil voltage of pole 1") \
    X(e2, REAL, INPUT, CONTINUOUS, "V", 0.0, -INFINITY, INFINITY, 0, "coil voltage of pole 2") \
    X(e3, REAL, INPUT, CONTINUOUS, "V", 0.0, -INFINITY, INFINITY, 0, "coil voltage of pole 3") \
    X(e4, REAL, INPUT, CONTINUOUS, "V", 0.0, -INFINITY, INFINITY, 0, "coil voltage of pole 4") \
    X(F_z, REAL, INPUT, CONTINUOUS, "N", 0.0, -INFINITY, INFINITY, 0, "external vertical force on the centre, positive downward") \
    X(T_alpha, REAL, INPUT, CONTINUOUS, "N.m", 0.0, -INFINITY, INFINITY, 0, "external torque, positive in the sense of theta") \
    X(T_beta, REAL, INPUT, CONTINUOUS, "N.m", 0.0, -INFINITY, INFINITY, 0, "external torque, positive in the sense of phi") \
    X(m_load, REAL, INPUT, CONTINUOUS, "kg", 0.0, -INFINITY, INFINITY, 0, "payload mass (0 = none)") \
    X(x_load, REAL, INPUT, CONTINUOUS, "m", 0.0, -INFINITY, INFINITY, 0, "payload position along the alpha axis") \
    X(y_load, REAL, INPUT, CONTINUOUS, "m", 0.0, -INFINITY, INFINITY, 0, "payload position along the beta axis") \
    X(gap1, REAL, OUTPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "air gap at pole 1, pole face to track") \
    X(gap2, REAL, OUTPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "air gap at pole 2, pole face to track") \
    X(gap3, REAL, OUTPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "air gap at pole 3, pole face to track") \
    X(gap4, REAL, OUTPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "air gap at pole 4, pole face to track") \
    X(i1, REAL, OUTPUT, CONTINUOUS, "A", 0.0, -INFINITY, INFINITY, 0, "coil current of pole 1") \
    X(i2, REAL, OUTPUT, CONTINUOUS, "A", 0.0, -INFINITY, INFINITY, 0, "coil current of pole 2") \
    X(i3, REAL, OUTPUT, CONTINUOUS, "A", 0.0, -INFINITY, INFINITY, 0, "coil current of pole 3") \
    X(i4, REAL, OUTPUT, CONTINUOUS, "A", 0.0, -INFINITY, INFINITY, 0, "coil current of pole 4") \
    X(z, REAL, OUTPUT, CONTINUOUS, "m", 0.00549, -INFINITY, INFINITY, 0, "gap at the centre") \
    X(theta, REAL, OUTPUT, CONTINUOUS, "rad", 0.0, -INFINITY, INFINITY, 0, "tilt about the alpha axis; positive lifts poles 2 and 3") \
    X(phi, REAL, OUTPUT, CONTINUOUS, "rad", 0.0, -INFINITY, INFINITY, 0, "tilt about the beta axis; positive lifts poles 3 and 4") \
    X(dz, REAL, OUTPUT, CONTINUOUS, "m/s", 0.0, -INFINITY, INFINITY, 0, "rate of the centre gap (positive: falling away from the track)") \
    X(F_mag, REAL, OUTPUT, CONTINUOUS, "N", 0.0, -INFINITY, INFINITY, 0, "total attractive force of the four poles") \
    X(P_coil, REAL, OUTPUT, CONTINUOUS, "W", 0.0, -INFINITY, INFINITY, 0, "total copper loss, sum of R i_k^2") \
    X(contact, INTEGER, OUTPUT, DISCRETE, "", 0, -INFINITY, INFINITY, 0, "0 levitating, 1 touching the track, 2 resting on the landing stops") \
    X(m, REAL, PARAMETER, FIXED, "kg", 6.7, 0.0, 1e3, FMU_MIN_EXCLUSIVE, "mass of the magnet without payload (Table 1)") \
    X(J_alpha, REAL, PARAMETER, FIXED, "kg.m2", 0.0195, 0.0, 1e2, FMU_MIN_EXCLUSIVE, "moment of inertia about the alpha axis (Table 1)") \
    X(J_beta, REAL, PARAMETER, FIXED, "kg.m2", 0.0195, 0.0, 1e2, FMU_MIN_EXCLUSIVE, "moment of inertia about the beta axis (Table 1)") \
    X(N, REAL, PARAMETER, FIXED, "1", 100.0, 0.0, 1e5, FMU_MIN_EXCLUSIVE, "turns per coil (Table 1)") \
    X(R, REAL, PARAMETER, FIXED, "Ohm", 0.55, 0.0, 1e3, FMU_MIN_EXCLUSIVE, "coil resistance (Table 1)") \
    X(L, REAL, PARAMETER, FIXED, "H", 0.00605, 0.0, 10.0, FMU_MIN_EXCLUSIVE, "coil inductance at z0, measured (Table 1)") \
    X(S, REAL, PARAMETER, FIXED, "m2", 0.00123, 0.0, 1.0, FMU_MIN_EXCLUSIVE, "area of one pole (Table 1)") \
    X(E_PM, REAL, PARAMETER, FIXED, "A", 1488.0, 0.0, 1e6, FMU_MIN_EXCLUSIVE, "magnetomotive force of one permanent magnet (Table 1)") \
    X(l_PM, REAL, PARAMETER, FIXED, "m", 0.0022, 0.0, 0.1, FMU_MIN_EXCLUSIVE, "thickness of a permanent magnet (Table 1)") \
    X(z0, REAL, PARAMETER, FIXED, "m", 0.00549, 0.0, 0.012, FMU_MIN_EXCLUSIVE, "nominal equilibrium gap (Table 1)") \
    X(d, REAL, PARAMETER, FIXED, "m", 0.075, 0.0, 10.0, FMU_MIN_EXCLUSIVE, "distance of each pole from the tilt axes (not in the paper: corners of a uniform square plate with Table 1's m and J)") \
    X(k_force, REAL, PARAMETER, FIXED, "1", 0.5678657245124976, 0.0, 10.0, FMU_MIN_EXCLUSIVE, "force calibration for leakage and fringing: m g / f_z(z0, 0) of eq. (3), so that the permanent magnets alone hold m at z0") \
    X(pm_scale1, REAL, PARAMETER, FIXED, "1", 1.0, 0.0, 2.0, FMU_MIN_EXCLUSIVE, "relative strength of the permanent magnet of pole 1 (1 = nominal)") \
    X(pm_scale2, REAL, PARAMETER, FIXED, "1", 1.0, 0.0, 2.0, FMU_MIN_EXCLUSIVE, "relative strength of the permanent magnet of pole 2 (1 = nominal)") \
    X(pm_scale3, REAL, PARAMETER, FIXED, "1", 1.0, 0.0, 2.0, FMU_MIN_EXCLUSIVE, "relative strength of the permanent magnet of pole 3 (1 = nominal)") \
    X(pm_scale4, REAL, PARAMETER, FIXED, "1", 1.0, 0.0, 2.0, FMU_MIN_EXCLUSIVE, "relative strength of the permanent magnet of pole 4 (1 = nominal)") \
    X(z_start, REAL, PARAMETER, FIXED, "m", 0.00549, 0.0, 0.012, 0, "initial centre gap, at rest and level with zero current (0 = track .. 0.012 = stops)") \
    X(h_max, REAL, PARAMETER, FIXED, "s", 0.001, 0.0, 0.001, FMU_MIN_EXCLUSIVE, "largest internal integration step (Runge-Kutta 4)") \
    X(leakage, REAL, PARAMETER, FIXED, "1", 0.0, 0.0, 0.9, FMU_MAX_EXCLUSIVE, "fraction of each coil's inductance in a leakage path that does not follow the 1/gap law (links the coil only, carries no force; L stays the total at z0)")

/** The plant's internal state and the constants derived from its parameters at initialisation. */
typedef struct {
    double x[10];               /* z, theta, phi, dz, dtheta, dphi, lambda_1..4 */
    double lp, R, nf, E[4], cf, d; /* l_PM, R, N / flux constant, E_k, force constant, d */
    /* leakage l (0: none, the paper's model), N, l L E_k, (1 - l) flux constant, l L */
    double leak, N, aE[4], F1, a;
    double xk[4], yk[4];        /* pole positions [m] */
    double invN, weight, inv_m, inv_Ja, inv_Jb, h_max;
} ModelData;

#endif
