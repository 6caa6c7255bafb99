/* The replay harness: the controller fed a recorded trace sample by sample, as a board's timer
 * interrupt would feed it (native/embedded/traces.py records the traces, qemu.py runs this under
 * qemu-system-arm, the host build runs it natively; docs/embedded.md).
 *
 *   harness TRACE OUT
 *
 * TRACE (little-endian doubles): "MGLT" magic, version, n_params, n_samples; n_params pairs
 * (code, value) set over mgl_controller_default_params (PARAM_* below); then per sample
 * TRACE_IN inputs (h, gaps[4], currents[4], z_ref, mode) and TRACE_EXPECTED outputs the host's C
 * build gave when the trace was recorded (read past, compared in Python).
 *
 * OUT (doubles): OUT_HEADER values (magic, version, n_samples, the counter's calibration: ticks
 * of an empty window and of 1000 nops; ticks of mgl_controller_init and of one mgl_design_dof,
 * init's status, ticks of the three degrees of freedom's mgl_design_dof one after the other),
 * then per sample OUT_RECORD values: the outputs of mgl_controller_outputs
 * (e[4], Fd_hat, z_star, z_hat, dz_hat, T_alpha_hat, T_beta_hat, gap_residual, sensor_fault),
 * the step's status, the counter's ticks over the sample (step and outputs), the events drained,
 * the designs of one degree of freedom the sample computed (MglSupervisor.n_designs), the stack
 * the sample used below the harness's frame (painted before each sample; 0 on the host).
 *
 * The sample's window is mgl_controller_step + mgl_controller_outputs: what a board's interrupt
 * runs. The events (mgl_controller_next_event: text) are drained after it, outside the window, as
 * the FMU layer does after every step. */
#include <stdint.h>
#include <string.h>

#include "board.h"
#include "maglev_controller.h"

#define MAGIC 1296518228.0         /* "MGLT" as a little-endian uint32 */
#define VERSION 1.0
#define TRACE_IN 11
#define TRACE_EXPECTED 12
#define OUT_HEADER 9
#define OUT_RECORD 17
#define CHUNK 64                   /* samples per write */

enum { PARAM_TS = 1, PARAM_TAU, PARAM_FC, PARAM_E_MAX, PARAM_DELAY_STEPS, PARAM_OBSERVER,
       PARAM_INTEGRAL, PARAM_ADAPT_COIL };

static MglController controller;   /* the state: static, no heap */
static MglControllerParams params;
static double out[CHUNK][OUT_RECORD];
static char msg[512];

static int set_param(MglControllerParams *p, int code, double v)
{
    switch (code) {
    case PARAM_TS: p->Ts = v; return 0;
    case PARAM_TAU: p->tau = v; return 0;
    case PARAM_FC: p->fc = v; return 0;
    case PARAM_E_MAX: p->e_max = v; return 0;
    case PARAM_DELAY_STEPS: p->delay_steps = (int)v; return 0;
    case PARAM_OBSERVER: p->observer = (int)v; return 0;
    case PARAM_INTEGRAL: p->integral = (int)v; return 0;
    case PARAM_ADAPT_COIL: p->adapt_coil = (int)v; return 0;
    default: return 1;
    }
}

static int fail(const char *what)
{
    mgl_board_puts(what);
    return 1;
}

/* ticks of one design of the gap-length kind's vertical degree of freedom at the present
 * operating point (what a new cell costs per degree of freedom) */
static uint32_t time_designs(int n_dofs)
{
    static MglDofModel model[3];
    static MglDofDesign design;
    const MglSupervisor *s = &controller.supervisor;
    uint32_t t0, t1;
    int j;
    for (j = 0; j < 3; j++) mgl_dof_model(&s->model, j, s->g_op, s->i_op, &model[j]);
    t0 = mgl_board_ticks();
    for (j = 0; j < n_dofs; j++)
        (void)mgl_design_dof(&model[j], s->period, params.tau, MGL_GAP_LENGTH, s->delay,
                             params.observer, params.integral, params.observer_speeds, &design,
                             msg, sizeof msg);
    t1 = mgl_board_ticks();
    return t0 - t1;
}

int mgl_harness_main(int argc, char **argv)
{
    double head[4], pair[2], rec[TRACE_IN + TRACE_EXPECTED], header[OUT_HEADER];
    long n, k, j;
    int fin, fout, rc, i;
    uint32_t t0, t1;

    if (argc < 3) return fail("usage: harness TRACE OUT");
    fin = mgl_board_open(argv[1], 0);
    if (fin < 0) return fail("cannot open the trace");
    if (mgl_board_read(fin, head, sizeof head) || head[0] != MAGIC || head[1] != VERSION)
        return fail("not a trace of this version");
    mgl_controller_default_params(&params);
    for (i = 0; i < (int)head[2]; i++)
        if (mgl_board_read(fin, pair, sizeof pair) || set_param(&params, (int)pair[0], pair[1]))
            return fail("unknown parameter in the trace");
    n = (long)head[3];
    fout = mgl_board_open(argv[2], 1);
    if (fout < 0) return fail("cannot open the output");

    header[0] = MAGIC;
    header[1] = VERSION;
    header[2] = (double)n;
    t0 = mgl_board_ticks();
    t1 = mgl_board_ticks();
    header[3] = (double)(uint32_t)(t0 - t1);
    t0 = mgl_board_ticks();
    mgl_board_nop1000();
    t1 = mgl_board_ticks();
    header[4] = (double)(uint32_t)(t0 - t1);
    t0 = mgl_board_ticks();
    rc = mgl_controller_init(&controller, &params, msg, sizeof msg);
    t1 = mgl_board_ticks();
    header[5] = (double)(uint32_t)(t0 - t1);
    header[7] = (double)rc;
    if (rc) mgl_board_puts(msg);
    {
        /* one design timed on a copy of the state, so that the replay starts from init's */
        static MglController saved;
        memcpy(&saved, &controller, sizeof saved);
        header[6] = (double)time_designs(1);
        header[8] = (double)time_designs(3);
        memcpy(&controller, &saved, sizeof saved);
    }
    if (mgl_board_write(fout, header, sizeof header)) return fail("write failed");
    if (rc) return 1;

    for (k = 0; k < n; k += CHUNK) {
        long m = n - k < CHUNK ? n - k : CHUNK;
        for (j = 0; j < m; j++) {
            double *o = out[j];
            MglControllerOutputs y;
            int events = 0;
            long designs = controller.supervisor.n_designs;
            if (mgl_board_read(fin, rec, sizeof rec)) return fail("trace too short");
            mgl_board_stack_paint();
            t0 = mgl_board_ticks();
            rc = mgl_controller_step(&controller, rec[0], &rec[1], &rec[5], rec[9], (int)rec[10],
                                     msg, sizeof msg);
            mgl_controller_outputs(&controller, &y);
            t1 = mgl_board_ticks();
            o[16] = (double)mgl_board_stack_used();
            while (mgl_controller_next_event(&controller, msg, sizeof msg)) events++;
            for (i = 0; i < 4; i++) o[i] = y.e[i];
            o[4] = y.Fd_hat;
            o[5] = y.z_star;
            o[6] = y.z_hat;
            o[7] = y.dz_hat;
            o[8] = y.T_alpha_hat;
            o[9] = y.T_beta_hat;
            o[10] = y.gap_residual;
            o[11] = (double)y.sensor_fault;
            o[12] = (double)rc;
            o[13] = (double)(uint32_t)(t0 - t1);
            o[14] = (double)events;
            o[15] = (double)(controller.supervisor.n_designs - designs);
        }
        if (mgl_board_write(fout, out, (size_t)m * sizeof out[0])) return fail("write failed");
    }
    mgl_board_close(fout);
    mgl_board_close(fin);
    return 0;
}
