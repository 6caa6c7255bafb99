/* The gain schedule's rule (schedule.h), as maglev/schedule.py. */
#include "schedule.h"

#include <math.h>

void mgl_schedule_cell(const MglSchedule *s, double gap, double current, int cell[2])
{
    /* min(max(x, lo), hi) as the Python's, then round() (half to even: nearbyint) */
    double g = s->gaps[0] > gap ? s->gaps[0] : gap;
    double i = s->i_min > current ? s->i_min : current;
    g = s->gaps[1] < g ? s->gaps[1] : g;
    i = s->i_max < i ? s->i_max : i;
    cell[0] = (int)nearbyint(g / s->cell_gap);
    cell[1] = (int)nearbyint(i / s->cell_current);
}

void mgl_schedule_centre(const MglSchedule *s, const int cell[2], double *g_op, double *i_op)
{
    *g_op = cell[0] * s->cell_gap;
    *i_op = cell[1] * s->cell_current;
}

int mgl_schedule_within(const MglSchedule *s, const int cell[2], double gap, double current)
{
    double g_c, i_c;
    mgl_schedule_centre(s, cell, &g_c, &i_c);
    return fabs(gap - g_c) <= s->hysteresis * s->cell_gap &&
           fabs(current - i_c) <= s->hysteresis * s->cell_current;
}

double mgl_schedule_coefficient(const MglSchedule *s, double period)
{
    return 1.0 - exp(-period / s->tau);
}
