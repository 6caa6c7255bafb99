/* Force and flux of one pole of the hybrid electromagnet, as maglev/magnet.py.
 *
 *   f_k      = k_force mu0 S / 2 (E_k + N i_k)^2 / (gap_k + l_PM)^2,  E_k = pm_scale_k E_PM
 *   lambda_k = L (z0 + l_PM) / (gap_k + l_PM) (i_k + E_k / N)   (without leakage)
 * Gaps below zero (inside the track) are clamped to 0 in force and flux.
 */
#ifndef MAGLEV_MAGNET_H
#define MAGLEV_MAGNET_H

#include "maglev_params.h"

/** Attractive force of one pole [N] at gap [m] and current [A]. */
double mgl_pole_force(const MglPlantParams *p, double gap, double current, double pm_scale);
/** Flux linkage [Wb] of a pole at gap [m] carrying current [A], with a leakage part [-] of the
 *  inductance (magnet.py: lambda = L [(1 - l) (z0 + l_PM) / (gap + l_PM) (i + E / N) + l i]). */
double mgl_flux_from_current(const MglPlantParams *p, double current, double gap, double pm_scale,
                             double leakage);
/** Current of every pole [A] with which four poles at gap hold weight [N]. */
double mgl_equilibrium_current(const MglPlantParams *p, double gap, double weight);
/** Gap [m] at which four permanent magnets alone hold weight [N]. */
double mgl_zero_power_gap(const MglPlantParams *p, double weight);
/** K_A = -d f_z/d gap [N/m] and K_B = d f_z/d i_z [N/A] of the four poles together, eqs. (5), (6). */
void mgl_force_slopes(const MglPlantParams *p, double gap, double current, double *K_A, double *K_B);

#endif
