/*
 * A minimal FMI 2.0 co-simulation host in C: no fmpy, no Python of its own.
 *
 *   c_host FMU_DIR STOP_TIME STEP VAR [VAR ...]
 *
 * FMU_DIR is an extracted FMI 2.0 FMU (e.g. MaglevClosedLoop.fmu unzipped). The host reads the
 * GUID, the model identifier and the value references of the Real variables VAR from its
 * modelDescription.xml and dlopens binaries/linux64/<modelIdentifier>.so (compiled for Windows:
 * LoadLibrary of binaries/win64/<modelIdentifier>.dll; fmu_loader.c, shared with native_loop.c),
 * instantiates it, initialises it with its
 * default parameters, calls fmi2DoStep(t, STEP) until STOP_TIME and prints "time,VAR,..." as CSV
 * after every step (values printed with 17 significant digits).
 *
 * The FMUs of this project are pythonfmu FMUs: their library calls into libpython without
 * linking it, so the Python library must be loaded first and its interpreter must find its
 * standard library and numpy/scipy:
 *
 *   LD_PRELOAD=/path/to/libpython3.11.so.1.0 PYTHONHOME=/path/to/python-prefix \
 *   PYTHONPATH=/path/to/site-packages-with-numpy-and-scipy ./c_host FMU_DIR 1.5 0.001 plant.z
 *
 * Build: cc -std=c99 -O2 -Inative/fmi/vendor -o c_host examples/c_host/c_host.c examples/c_host/fmu_loader.c -ldl
 */
#define _DEFAULT_SOURCE
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmu_loader.h"

int main(int argc, char **argv) {
    char uri[3 * PATH_MAX + 32];
    FmuFiles fmu;
    fmi2ValueReference *vrs;
    fmi2Real *values, stop, h, t;
    fmi2CallbackFunctions callbacks = {fmu_log2, calloc, free, NULL, NULL};
    fmi2Component c;
    int nvars, i;
    long k, n;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;

    if (argc < 5) {
        fprintf(stderr, "usage: %s FMU_DIR STOP_TIME STEP VAR [VAR ...]\n", argv[0]);
        return 1;
    }
    if (!fmu_open(&fmu, argv[1])) return 2;
    if (fmu.version != 2) {
        fprintf(stderr, "%s: an FMI %d.0 FMU; this host runs FMI 2.0 (native_loop.c runs 3.0)\n", argv[1], fmu.version);
        return 2;
    }
    stop = atof(argv[2]);
    h = atof(argv[3]);
    nvars = argc - 4;
    vrs = calloc(nvars, sizeof *vrs);
    values = calloc(nvars, sizeof *values);
    for (i = 0; i < nvars; i++) {
        FmuType type;
        long vr = fmu_value_reference(&fmu, argv[4 + i], &type);
        if (vr < 0 || type != FMU_REAL) { fprintf(stderr, "no Real variable %s\n", argv[4 + i]); return 1; }
        vrs[i] = (fmi2ValueReference)vr;
    }
    *(void **)&instantiate = fmu_symbol(&fmu, "fmi2Instantiate");
    *(void **)&setup = fmu_symbol(&fmu, "fmi2SetupExperiment");
    *(void **)&enter = fmu_symbol(&fmu, "fmi2EnterInitializationMode");
    *(void **)&exit_ = fmu_symbol(&fmu, "fmi2ExitInitializationMode");
    *(void **)&terminate = fmu_symbol(&fmu, "fmi2Terminate");
    *(void **)&free_instance = fmu_symbol(&fmu, "fmi2FreeInstance");
    *(void **)&get_real = fmu_symbol(&fmu, "fmi2GetReal");
    *(void **)&do_step = fmu_symbol(&fmu, "fmi2DoStep");
    if (!instantiate || !setup || !enter || !exit_ || !terminate || !free_instance || !get_real || !do_step)
        return 2;

    fmu_resource_uri(&fmu, uri, sizeof uri);
    /* loggingOn: C_HOST_LOGGING=1 (a container FMU then logs every call of its components) */
    c = instantiate(fmu.id, fmi2CoSimulation, fmu.token, uri, &callbacks, 0,
                    getenv("C_HOST_LOGGING") && strcmp(getenv("C_HOST_LOGGING"), "1") == 0);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 3; }
    FMU_CHECK(setup(c, 0, 0.0, 0.0, 1, stop), "fmi2SetupExperiment");
    FMU_CHECK(enter(c), "fmi2EnterInitializationMode");
    FMU_CHECK(exit_(c), "fmi2ExitInitializationMode");

    printf("time");
    for (i = 0; i < nvars; i++) printf(",%s", argv[4 + i]);
    printf("\n");
    n = (long)(stop / h + 0.5);
    for (k = 0; k <= n; k++) {
        t = k * h;
        FMU_CHECK(get_real(c, vrs, nvars, values), "fmi2GetReal");
        printf("%.17g", t);
        for (i = 0; i < nvars; i++) printf(",%.17g", values[i]);
        printf("\n");
        if (k < n) FMU_CHECK(do_step(c, t, h, 1), "fmi2DoStep");
    }
    terminate(c);
    free_instance(c);
    free(vrs);
    free(values);
    /* Leave without running the exit handlers. pythonfmu 0.7.0's library cannot be unloaded
       (it has STB_GNU_UNIQUE symbols, so dlclose keeps it), and its ELF destructor
       finalizePythonInterpreter, run at exit, reads memory the C++ runtime has already freed
       (valgrind: "Invalid read of size 4 ... finalizePythonInterpreter"); now and then glibc
       then aborts the process ("corrupted double-linked list") after all the work is done. */
    fflush(stdout);
    fflush(stderr);
    _exit(0);
}
