/* Table 1 parameters and their checks, as maglev/parameters.py. */
#include "maglev_params.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *const mgl_plant_param_names[MGL_N_PLANT_PARAMS] = {
    "m", "J_alpha", "J_beta", "N", "R", "L", "S", "E_PM", "l_PM", "z0", "d", "k_force"};

/* Allowed ranges (low exclusive, high inclusive), MagnetParameters._RANGES. */
static const double RANGES[MGL_N_PLANT_PARAMS][2] = {
    {0.0, 1e3}, {0.0, 1e2}, {0.0, 1e2}, {0.0, 1e5}, {0.0, 1e3}, {0.0, 10.0},
    {0.0, 1.0}, {0.0, 1e6}, {0.0, 0.1}, {MGL_GAP_TRACK, MGL_GAP_STOPS}, {0.0, 10.0}, {0.0, 10.0}};

double mgl_ideal_force(double gap, double current, double E)
{
    /* 2 mu0 S (E + N i)^2 / (gap + l_PM)^2, in the Python's order of operations */
    double mmf = E + MGL_N_TURNS * current, g = gap + MGL_L_PM;
    return 2.0 * MGL_MU0 * MGL_S_POLE * (mmf * mmf) / (g * g);
}

double mgl_k_force_default(void)
{
    return MGL_M * MGL_G / mgl_ideal_force(MGL_Z0, MGL_I_Z0, MGL_E_PM);
}

void mgl_plant_params_default(MglPlantParams *p)
{
    p->m = MGL_M;
    p->J_alpha = MGL_J;
    p->J_beta = MGL_J;
    p->N = MGL_N_TURNS;
    p->R = MGL_R_COIL;
    p->L = MGL_L_COIL;
    p->S = MGL_S_POLE;
    p->E_PM = MGL_E_PM;
    p->l_PM = MGL_L_PM;
    p->z0 = MGL_Z0;
    p->d = MGL_D_POLE;
    p->k_force = mgl_k_force_default();
}

double *mgl_plant_param_ref(MglPlantParams *p, int i)
{
    switch (i) {
    case 0: return &p->m;
    case 1: return &p->J_alpha;
    case 2: return &p->J_beta;
    case 3: return &p->N;
    case 4: return &p->R;
    case 5: return &p->L;
    case 6: return &p->S;
    case 7: return &p->E_PM;
    case 8: return &p->l_PM;
    case 9: return &p->z0;
    case 10: return &p->d;
    case 11: return &p->k_force;
    default: return NULL;
    }
}

double mgl_force_constant(const MglPlantParams *p)
{
    return p->k_force * MGL_MU0 * p->S / 2.0;
}

double mgl_flux_constant(const MglPlantParams *p)
{
    return p->L * (p->z0 + p->l_PM);
}

void mgl_repr_double(double x, char *buf, size_t len)
{
    char digits[40];
    int prec, exp10, nd, i;
    char *e;
    char mant[24];
    size_t k = 0;
    if (len == 0) return;
    if (isnan(x)) { snprintf(buf, len, "nan"); return; }
    if (isinf(x)) { snprintf(buf, len, x > 0 ? "inf" : "-inf"); return; }
    if (x == 0.0) { snprintf(buf, len, signbit(x) ? "-0.0" : "0.0"); return; }
    /* shortest %.*e that reads back as x */
    for (prec = 0; prec < 17; prec++) {
        snprintf(digits, sizeof digits, "%.*e", prec, x);
        if (strtod(digits, NULL) == x) break;
    }
    snprintf(digits, sizeof digits, "%.*e", prec, x);
    e = strchr(digits, 'e');
    exp10 = atoi(e + 1);
    /* mantissa digits without sign and point */
    nd = 0;
    for (i = 0; digits + i < e; i++)
        if (digits[i] >= '0' && digits[i] <= '9') mant[nd++] = digits[i];
    mant[nd] = '\0';
    {
        char out[64];
        if (x < 0) out[k++] = '-';
        if (exp10 < -4 || exp10 >= 16) {   /* Python's repr: scientific outside 1e-4 .. 1e16 */
            out[k++] = mant[0];
            if (nd > 1) {
                out[k++] = '.';
                for (i = 1; i < nd; i++) out[k++] = mant[i];
            }
            k += (size_t)snprintf(out + k, sizeof out - k, "e%c%02d", exp10 < 0 ? '-' : '+',
                                  exp10 < 0 ? -exp10 : exp10);
        } else if (exp10 < 0) {
            out[k++] = '0';
            out[k++] = '.';
            for (i = 0; i < -exp10 - 1; i++) out[k++] = '0';
            for (i = 0; i < nd; i++) out[k++] = mant[i];
            out[k] = '\0';
        } else {
            for (i = 0; i <= exp10; i++) out[k++] = i < nd ? mant[i] : '0';
            out[k++] = '.';
            if (nd > exp10 + 1)
                for (i = exp10 + 1; i < nd; i++) out[k++] = mant[i];
            else
                out[k++] = '0';
            out[k] = '\0';
        }
        snprintf(buf, len, "%s", out);
    }
}

int mgl_check_range(const char *name, double value, double lo, double hi, int lo_inclusive,
                    char *msg, size_t len)
{
    int ok = isfinite(value) && (lo_inclusive ? value >= lo : value > lo) && value <= hi;
    if (!ok) {
        char v[40];
        mgl_repr_double(value, v, sizeof v);
        if (msg && len)
            snprintf(msg, len, "parameter %s = %s is out of range: allowed %c%g, %g]", name, v,
                     lo_inclusive ? '[' : '(', lo, hi);
        return 1;
    }
    return 0;
}

int mgl_plant_params_validate(const MglPlantParams *p, char *msg, size_t len)
{
    int i;
    MglPlantParams q = *p;
    for (i = 0; i < MGL_N_PLANT_PARAMS; i++)
        if (mgl_check_range(mgl_plant_param_names[i], *mgl_plant_param_ref(&q, i), RANGES[i][0],
                            RANGES[i][1], 0, msg, len))
            return 1;
    return 0;
}
