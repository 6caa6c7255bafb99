/* The parameters of the paper's experimental machine (Table 1), as maglev/parameters.py.
 *
 * Same names, defaults and derived values as the Python module (all SI). The plant uses them as
 * the truth, the controller as its nominal model. C99, no allocation.
 */
#ifndef MAGLEV_PARAMS_H
#define MAGLEV_PARAMS_H

#include <stddef.h>

#include "table1.h"   /* Table 1 and the constants beside it, generated from maglev.constants */

/** The physical parameters of the 4-pole hybrid electromagnet (maglev.parameters.MagnetParameters). */
typedef struct {
    double m;        /**< mass of the magnet without payload [kg] */
    double J_alpha;  /**< moment of inertia about the alpha axis [kg m^2] */
    double J_beta;   /**< moment of inertia about the beta axis [kg m^2] */
    double N;        /**< turns per coil [-] */
    double R;        /**< coil resistance [ohm] */
    double L;        /**< coil inductance at z0 [H] */
    double S;        /**< area of one pole [m^2] */
    double E_PM;     /**< magnetomotive force of one permanent magnet [A] */
    double l_PM;     /**< thickness of a permanent magnet [m] */
    double z0;       /**< nominal equilibrium gap [m] */
    double d;        /**< distance of each pole from the tilt axes [m] */
    double k_force;  /**< force calibration (leakage and fringing) [-] */
} MglPlantParams;

/** Number of fields of MglPlantParams (all double, in the order above). */
#define MGL_N_PLANT_PARAMS 12
/** Names of the fields, in order (as maglev.parameters.parameter_names()). */
extern const char *const mgl_plant_param_names[MGL_N_PLANT_PARAMS];

/** Total attractive force of four ideal poles, eq. (3) of the paper [N]. */
double mgl_ideal_force(double gap, double current, double E);
/** The force calibration m g / f_z(z0, 0) = 0.568 (maglev.parameters.K_FORCE) [-]. */
double mgl_k_force_default(void);

/** Table 1 defaults (MagnetParameters()). */
void mgl_plant_params_default(MglPlantParams *p);
/** Field i (0..11) of p, in the order of mgl_plant_param_names. */
double *mgl_plant_param_ref(MglPlantParams *p, int i);

/** c in f_k = c (E_k + N i_k)^2 / (gap_k + l_PM)^2, one pole [N m^2/A^2]. */
double mgl_force_constant(const MglPlantParams *p);
/** L (z0 + l_PM) [H m]. */
double mgl_flux_constant(const MglPlantParams *p);

/** Check value in (lo, hi] (or [lo, hi] with lo_inclusive); 0 if it is, else nonzero with msg
 *  "parameter NAME = VALUE is out of range: allowed (LO, HI]" as maglev.parameters.check_range
 *  (VALUE printed as Python's repr of a float). */
int mgl_check_range(const char *name, double value, double lo, double hi, int lo_inclusive,
                    char *msg, size_t len);
/** MagnetParameters.validate: 0 ok, else nonzero with the message naming the first parameter
 *  out of its range. */
int mgl_plant_params_validate(const MglPlantParams *p, char *msg, size_t len);

/** Python's repr() of a float (shortest round-trip digits, '1e-05', '100.0', 'nan', 'inf'). */
void mgl_repr_double(double x, char *buf, size_t len);

#endif
