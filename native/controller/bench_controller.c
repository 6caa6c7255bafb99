/* Cost of the native law: one controller sample at rest, one at a new cell (the design of the
 * present mode's kind for three degrees of freedom), and one design of one degree of freedom.
 *
 *   cc -std=c99 -O2 -I../common -o bench bench_controller.c (every other .c here and in ../common) -lm
 *
 * No plant: the inputs are held at the equilibrium (z0, no current), so the controller stays in
 * its cell; for a change of cell the low-passed scheduling variable is set three cells away
 * before the timed sample. Figures: the median of 15 timed batches. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "magnet.h"
#include "maglev_controller.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

#define REPS 15

/* One sample at rest: the inputs held at the equilibrium, no change of cell. */
static void bench_rest(MglControllerParams *p, const double gaps[4], const double cur[4])
{
    static MglController c, c0;
    char msg[256];
    double t[REPS];
    int r, mode;
    long n = 20000;
    for (mode = 0; mode < 3; mode++) {
        mgl_controller_init(&c, p, msg, sizeof msg);
        mgl_controller_step(&c, p->Ts, gaps, cur, p->nominal.z0, mode, msg, sizeof msg);
        c0 = c;
        for (r = 0; r < REPS; r++) {
            long i;
            double t0;
            c = c0;
            t0 = now();
            for (i = 0; i < n; i++) mgl_controller_sample(&c, gaps, cur, p->nominal.z0, mode, msg, sizeof msg);
            t[r] = (now() - t0) / (double)n;
        }
        qsort(t, REPS, sizeof t[0], cmp);
        printf("sample, mode %d, at rest:         %8.3f us  (median of %d x %ld)\n", mode,
               t[REPS / 2] * 1e6, REPS, n);
    }
}

/* A change of cell: the designs of the new cell's three degrees of freedom. */
static void bench_designs(MglControllerParams *p)
{
    char msg[256];
    double t[REPS];
    int r, mode, obs;
    for (obs = 1; obs >= 0; obs--) {
        MglDofModel md;
        MglDofDesign d;
        p->observer = obs;
        for (mode = 0; mode < 2; mode++) {
            for (r = 0; r < REPS; r++) {
                double t0 = now();
                int i;
                for (i = 0; i < 200; i++) {
                    mgl_dof_model(&p->nominal, i % 2, 5e-3 + 1e-5 * i, 0.5 * (i % 7), &md);
                    mgl_design_dof(&md, p->Ts, p->tau, mode, 0, obs, 1, p->observer_speeds, &d, msg,
                                   sizeof msg);
                }
                t[r] = (now() - t0) / 200.0;
            }
            qsort(t, REPS, sizeof t[0], cmp);
            printf("design of one dof, %s, %s: %8.2f us\n",
                   mode ? "zero-power " : "gap-length ", obs ? "disturbance observer" : "Luenberger          ",
                   t[REPS / 2] * 1e6);
        }
    }
    p->observer = 1;
}

/* The sample that enters a new cell, in the controller: sched pushed past the hysteresis. */
static int bench_cell_change(const MglControllerParams *p, const double gaps[4], const double cur[4])
{
    static MglController c, c0;
    char msg[256];
    double t[REPS], sum[REPS];
    int r;
    mgl_controller_init(&c, p, msg, sizeof msg);
    mgl_controller_step(&c, p->Ts, gaps, cur, p->nominal.z0, 0, msg, sizeof msg);
    c0 = c;
    for (r = 0; r < REPS; r++) {
        int i;
        double t0;
        long before;
        sum[r] = 0.0;
        for (i = 0; i < 50; i++) {
            c = c0;
            c.supervisor.sched[0] = c.supervisor.g_op + (i % 2 ? 3.0 : -3.0) * c.supervisor.p.cell_gap;   /* next sample changes cell */
            before = c.supervisor.n_designs;
            t0 = now();
            mgl_controller_sample(&c, gaps, cur, p->nominal.z0, 0, msg, sizeof msg);
            sum[r] += now() - t0;
            if (c.supervisor.n_designs - before != 2) {
                fprintf(stderr, "expected a change of cell (2 designs), got %ld\n", c.supervisor.n_designs - before);
                return 1;
            }
        }
        t[r] = sum[r] / 50.0;
    }
    qsort(t, REPS, sizeof t[0], cmp);
    printf("sample that changes cell (z and alpha designed, beta shared): %8.2f us\n",
           t[REPS / 2] * 1e6);
    return 0;
}

int main(void)
{
    MglControllerParams p;
    static MglController c;
    char msg[256];
    double gaps[4], cur[4] = {0, 0, 0, 0};
    int k;
    mgl_controller_default_params(&p);
    if (mgl_controller_init(&c, &p, msg, sizeof msg)) {
        fprintf(stderr, "%s\n", msg);
        return 1;
    }
    for (k = 0; k < 4; k++) gaps[k] = p.nominal.z0;
    bench_rest(&p, gaps, cur);
    bench_designs(&p);
    if (bench_cell_change(&p, gaps, cur)) return 1;
    printf("sizeof(MglController) = %zu bytes\n", sizeof(MglController));
    return 0;
}
