/*
 * Loading an extracted FMU in a C host: the part every host here shares (c_host.c, native_loop.c).
 *
 * fmu_open reads the FMU's modelDescription.xml (FMI version, GUID or instantiation token,
 * co-simulation model identifier: a plain text search, enough for the files this project
 * writes) and loads the binary for the platform the host itself was compiled for:
 *
 *   FMI 2.0  binaries/linux64/<id>.so on x86_64 Linux, binaries/win64/<id>.dll on x86_64 Windows;
 *            elsewhere the FMI 3.0 platform tuple (FMI 2.0.4, 2.3): binaries/aarch64-linux/<id>.so
 *   FMI 3.0  binaries/<arch>-<os>/<id>.so or .dll (x86_64-linux, aarch64-linux, x86_64-windows)
 *
 * so the same host source, compiled for aarch64 (aarch64-linux-gnu-gcc) and run under
 * qemu-aarch64, loads the FMU's aarch64 binary, and compiled for Windows (x86_64-w64-mingw32-gcc)
 * and run under wine, its Windows DLL (dlopen, or LoadLibrary on Windows). Compiled with
 * FMU_LOADER_STATIC it loads no binary: the host is linked with the FMUs' sources
 * (native_loop.c). Every failure is printed to stderr, naming the file and what was missing, and
 * returns 0 (or NULL).
 */
#ifndef FMU_LOADER_H
#define FMU_LOADER_H

#include <limits.h>
#include <stddef.h>
#include <stdlib.h>

#ifndef PATH_MAX
#define PATH_MAX 4096
#endif

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#if defined(__x86_64__) || defined(_M_X64)
#define FMU_ARCH "x86_64"
#elif defined(__aarch64__)
#define FMU_ARCH "aarch64"
#elif defined(__i386__) || defined(_M_IX86)
#define FMU_ARCH "x86"
#else
#define FMU_ARCH "unknown"
#endif

/* The type of a variable, as fmu_value_reference finds it. */
typedef enum { FMU_NO_VARIABLE = -1, FMU_REAL, FMU_INTEGER, FMU_OTHER } FmuType;

typedef struct {
    char dir[PATH_MAX];   /* the extracted FMU, an absolute path */
    char *xml;            /* its modelDescription.xml */
    int version;          /* 2 or 3 */
    char token[128];      /* GUID (2.0) or instantiationToken (3.0) */
    char id[128];         /* co-simulation model identifier */
    char binary[PATH_MAX + 256];
    void *lib;
} FmuFiles;

/* The whole file as a NUL-terminated string (malloc'ed), NULL if it cannot be read. */
char *fmu_read_text(const char *path);

/* The value of attribute attr (` attr="..."`) at or after from, copied to out; 0 if none. */
int fmu_attribute(const char *from, const char *attr, char *out, size_t size);

/* The binaries/ folder of this host's platform for an FMU of FMI version 2 or 3. */
const char *fmu_platform(int version);

/* The shared library suffix of this host's platform: ".so", ".dll", ".dylib". */
const char *fmu_library_suffix(void);

/* The FMU's resources folder as a file URI (FMI 2.0: file:///tmp/x/resources, file:///Z:/x/resources
   on Windows, percent-encoded) and as a path ending in the separator (FMI 3.0); 0 if too long. */
int fmu_resource_uri(const FmuFiles *f, char *out, size_t size);
int fmu_resource_path(const FmuFiles *f, char *out, size_t size);

/* Read dir/modelDescription.xml and load the binary of this platform (with FMU_LOADER_STATIC: none);
   1 on success. */
int fmu_open(FmuFiles *f, const char *dir);

/* A function of the FMU's binary; NULL (and a message naming it) if it lacks it. */
void *fmu_symbol(const FmuFiles *f, const char *name);

/* The value reference of variable name (its type in *type); -1 if the FMU has none. */
long fmu_value_reference(const FmuFiles *f, const char *name, FmuType *type);

/* dlclose the binary and free the text. */
void fmu_close(FmuFiles *f);

/* Loggers for the FMUs' messages, to stderr. While fmu_quiet_errors is set, messages of status
   Error and Fatal are not printed (for calls made to be refused). fmu_log3 prints the
   instance name it is given as instanceEnvironment (a const char *). */
extern int fmu_quiet_errors;
void fmu_log2(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
              fmi2String category, fmi2String message, ...);
void fmu_log3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message);

/* "OK", "Warning", "Discard", "Error", "Fatal", "Pending" (FMI 2.0 and 3.0 share the values). */
const char *fmu_status_name(int status);

/* In a host's function returning int: a call whose status is worse than Warning is said on
   stderr (with what), and the function returns 3. */
#define FMU_CHECK(call, what)                                                             \
    do {                                                                                  \
        int s_ = (int)(call);                                                             \
        if (s_ > (int)fmi2Warning) {                                                      \
            fprintf(stderr, "%s failed with status %s\n", what, fmu_status_name(s_));     \
            return 3;                                                                     \
        }                                                                                 \
    } while (0)

#endif
