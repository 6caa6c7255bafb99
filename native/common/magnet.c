/* Force and flux of one pole, as maglev/magnet.py (same order of operations, so the same bits). */
#include "magnet.h"

#include <math.h>

double mgl_pole_force(const MglPlantParams *p, double gap, double current, double pm_scale)
{
    double g = gap > 0.0 ? gap : 0.0;
    double mmf = pm_scale * p->E_PM + p->N * current;
    return mgl_force_constant(p) * mmf * mmf / ((g + p->l_PM) * (g + p->l_PM));
}

double mgl_flux_from_current(const MglPlantParams *p, double current, double gap, double pm_scale,
                             double leakage)
{
    double g = gap > 0.0 ? gap : 0.0;
    if (leakage == 0.0)
        return mgl_flux_constant(p) * (current + pm_scale * p->E_PM / p->N) / (g + p->l_PM);
    return (1.0 - leakage) * mgl_flux_constant(p) * (current + pm_scale * p->E_PM / p->N) /
               (g + p->l_PM) + leakage * p->L * current;
}

double mgl_equilibrium_current(const MglPlantParams *p, double gap, double weight)
{
    /* pow(x, 0.5) as Python's ** 0.5 (the same libm call) */
    double mmf = pow(weight / (4.0 * mgl_force_constant(p)), 0.5) * (gap + p->l_PM);
    return (mmf - p->E_PM) / p->N;
}

double mgl_zero_power_gap(const MglPlantParams *p, double weight)
{
    return p->E_PM * pow(4.0 * mgl_force_constant(p) / weight, 0.5) - p->l_PM;
}

void mgl_force_slopes(const MglPlantParams *p, double gap, double current, double *K_A, double *K_B)
{
    double f = 4.0 * mgl_pole_force(p, gap, current, 1.0);
    double mmf = p->E_PM + p->N * current;
    *K_A = 2.0 * f / (gap + p->l_PM);
    *K_B = 2.0 * f * p->N / mmf;
}
