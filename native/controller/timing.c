/* The steps the controller serves and the design-node grid: a port of maglev/timing.py. */
#include "timing.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "maglev_params.h"

void mgl_served_steps(double Ts, double tau, double fc, double *h_min, double *h_max)
{
    double hi = tau / 10.0;
    hi = hi < 0.01 ? hi : 0.01;   /* min(tau / 10, 0.01) as the Python's */
    if (fc > 0.0) {
        double f = 0.5 / fc;
        hi = hi < f ? hi : f;
    }
    *h_min = MGL_MIN_STEP_FRACTION * Ts;
    *h_max = hi;
}

double mgl_design_period(double h, double Ts, double h_min, double h_max)
{
    double q = nearbyint(h / Ts * MGL_PERIOD_GRID), hd;   /* round(): half to even */
    if (q == MGL_PERIOD_GRID) return Ts;
    hd = Ts * q / MGL_PERIOD_GRID;
    return hd < h_min ? h_min : (hd > h_max ? h_max : hd);
}

double mgl_node_period(int k, double Ts)
{
    /* round(PERIOD_GRID * 2.0 ** (k / NODES_PER_OCTAVE)) as the Python's: half to even */
    double q = nearbyint(MGL_PERIOD_GRID * pow(2.0, (double)k / MGL_NODES_PER_OCTAVE));
    return q == MGL_PERIOD_GRID ? Ts : Ts * q / MGL_PERIOD_GRID;
}

/* The largest k with mgl_node_period(k, Ts) <= period (timing._node_below). */
static int node_below(double period, double Ts)
{
    int k = (int)floor(MGL_NODES_PER_OCTAVE * log2(period / Ts));
    while (mgl_node_period(k, Ts) > period) k--;
    while (mgl_node_period(k + 1, Ts) <= period) k++;
    return k;
}

int mgl_design_nodes(double period, double Ts, double h_min, double h_max,
                     double nodes[MGL_INTERPOLATION_NODES], double weights[MGL_INTERPOLATION_NODES])
{
    /* the grid (timing._grid): the nodes k_lo .. k_hi, from the one at or below h_min to the one
     * at or above h_max */
    int k_lo = node_below(h_min, Ts), k_hi = node_below(h_max, Ts), k, n, first, j, m;
    if (mgl_node_period(k_hi, Ts) < h_max) k_hi++;
    k = node_below(period, Ts);
    if (mgl_node_period(k, Ts) == period) return 0;
    n = k_hi - k_lo + 1 < MGL_INTERPOLATION_NODES ? k_hi - k_lo + 1 : MGL_INTERPOLATION_NODES;
    /* max(0, min(k - (N - 2) / 2, len(grid) - n)), in grid indices from k_lo */
    first = k - k_lo - (MGL_INTERPOLATION_NODES - 2) / 2;
    if (first > k_hi - k_lo + 1 - n) first = k_hi - k_lo + 1 - n;
    if (first < 0) first = 0;
    for (j = 0; j < n; j++) nodes[j] = mgl_node_period(k_lo + first + j, Ts);
    for (j = 0; j < n; j++) {
        double w = 1.0;
        for (m = 0; m < n; m++)
            if (m != j) w *= (period - nodes[m]) / (nodes[j] - nodes[m]);
        weights[j] = w;
    }
    return n;
}

int mgl_step_refusal(double h, double Ts, double h_min, double h_max, char *msg, size_t len)
{
    char hs[40], ts[40], lo[40], hi[40], hold[40];
    mgl_repr_double(h, hs, sizeof hs);
    mgl_repr_double(Ts, ts, sizeof ts);
    mgl_repr_double(h_min, lo, sizeof lo);
    mgl_repr_double(h_max, hi, sizeof hi);
    mgl_repr_double(MGL_HOLD_FRACTION * Ts, hold, sizeof hold);
    if (msg && len)
        snprintf(msg, len, "step size %s s is not served: the controller (Ts = %s s) serves steps "
                 "from %s s to %s s, and takes a step shorter than %s s as a hold",
                 hs, ts, lo, hi, hold);
    return 1;
}
