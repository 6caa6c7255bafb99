/* Loading an extracted FMU in a C host (see fmu_loader.h). */
#define _DEFAULT_SOURCE
#define _POSIX_C_SOURCE 200809L
#include "fmu_loader.h"

#if defined(_WIN32)
#include <windows.h>
#elif !defined(FMU_LOADER_STATIC)
#include <dlfcn.h>
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int fmu_quiet_errors = 0;

static const char *STATUS[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};

const char *fmu_status_name(int status)
{
    return status >= 0 && status <= 5 ? STATUS[status] : "?";
}

char *fmu_read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    long n;
    char *text;
    if (!f) return NULL;
    if (fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return NULL;
    }
    text = malloc((size_t)n + 1);
    if (text && fread(text, 1, (size_t)n, f) != (size_t)n) {
        free(text);
        text = NULL;
    }
    if (text) text[n] = '\0';
    fclose(f);
    return text;
}

int fmu_attribute(const char *from, const char *attr, char *out, size_t size)
{
    char key[128];
    const char *p, *q;
    snprintf(key, sizeof key, " %s=\"", attr);
    p = strstr(from, key);
    if (!p) return 0;
    p += strlen(key);
    q = strchr(p, '"');
    if (!q || (size_t)(q - p) >= size) return 0;
    memcpy(out, p, (size_t)(q - p));
    out[q - p] = '\0';
    return 1;
}

const char *fmu_platform(int version)
{
#if defined(_WIN32)
    if (version == 2 && strcmp(FMU_ARCH, "x86_64") == 0) return "win64";
    if (version == 2 && strcmp(FMU_ARCH, "x86") == 0) return "win32";
    return FMU_ARCH "-windows";
#elif defined(__APPLE__)
    if (version == 2 && strcmp(FMU_ARCH, "x86_64") == 0) return "darwin64";
    return FMU_ARCH "-darwin";
#elif defined(__linux__)
    if (version == 2 && strcmp(FMU_ARCH, "x86_64") == 0) return "linux64";
    return FMU_ARCH "-linux";
#else
    (void)version;
    return FMU_ARCH "-unknown";
#endif
}

const char *fmu_library_suffix(void)
{
#if defined(_WIN32)
    return ".dll";
#elif defined(__APPLE__)
    return ".dylib";
#else
    return ".so";
#endif
}

int fmu_resource_uri(const FmuFiles *f, char *out, size_t size)
{
    static const char hexdigits[] = "0123456789ABCDEF";
    const char *p;
    size_t k = 0;
    char path[PATH_MAX + 32];
    snprintf(path, sizeof path, "%s/resources", f->dir);
    k = (size_t)snprintf(out, size, "file://%s", path[0] == '/' ? "" : "/");
    for (p = path; *p && k + 4 < size; p++) {
        unsigned char ch = (unsigned char)*p;
        if (ch == '\\') ch = '/';
        if ((ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
            strchr("/-._~:", ch)) {
            out[k++] = (char)ch;
        } else {
            out[k++] = '%';
            out[k++] = hexdigits[ch >> 4];
            out[k++] = hexdigits[ch & 15];
        }
    }
    out[k] = '\0';
    return *p == '\0';
}

int fmu_resource_path(const FmuFiles *f, char *out, size_t size)
{
#if defined(_WIN32)
    int n = snprintf(out, size, "%s\\resources\\", f->dir);
#else
    int n = snprintf(out, size, "%s/resources/", f->dir);
#endif
    return n > 0 && (size_t)n < size;
}

int fmu_open(FmuFiles *f, const char *dir)
{
    char path[PATH_MAX + 64], version[16];
    const char *root, *cs;
    memset(f, 0, sizeof *f);
#if defined(_WIN32)
    if (!_fullpath(f->dir, dir, sizeof f->dir)) { perror(dir); return 0; }
#else
    if (!realpath(dir, f->dir)) { perror(dir); return 0; }
#endif
    snprintf(path, sizeof path, "%s/modelDescription.xml", f->dir);
    f->xml = fmu_read_text(path);
    if (!f->xml) { perror(path); return 0; }
    root = strstr(f->xml, "<fmiModelDescription");
    if (!root || !fmu_attribute(root, "fmiVersion", version, sizeof version)) {
        fprintf(stderr, "%s: no fmiModelDescription with an fmiVersion\n", path);
        return 0;
    }
    f->version = version[0] == '2' ? 2 : version[0] == '3' ? 3 : 0;
    if (!f->version) {
        fprintf(stderr, "%s: fmiVersion %s (this host loads FMI 2.0 and 3.0)\n", path, version);
        return 0;
    }
    cs = strstr(f->xml, "<CoSimulation");
    if (!fmu_attribute(root, f->version == 2 ? "guid" : "instantiationToken", f->token, sizeof f->token) ||
        !cs || !fmu_attribute(cs, "modelIdentifier", f->id, sizeof f->id)) {
        fprintf(stderr, "%s: no %s or co-simulation model identifier\n", path,
                f->version == 2 ? "guid" : "instantiationToken");
        return 0;
    }
    snprintf(f->binary, sizeof f->binary, "%s/binaries/%s/%s%s", f->dir, fmu_platform(f->version), f->id,
             fmu_library_suffix());
#if defined(FMU_LOADER_STATIC)
    /* the FMU is linked into the program: no binary to load */
#elif defined(_WIN32)
    f->lib = (void *)LoadLibraryA(f->binary);
    if (!f->lib) {
        fprintf(stderr, "LoadLibrary: %s: error %lu (the FMU carries no binary for %s?)\n", f->binary,
                (unsigned long)GetLastError(), fmu_platform(f->version));
        return 0;
    }
#else
    f->lib = dlopen(f->binary, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "dlopen: %s (the FMU carries no binary for %s?)\n", dlerror(), fmu_platform(f->version));
        return 0;
    }
#endif
    return 1;
}

void *fmu_symbol(const FmuFiles *f, const char *name)
{
    void *p = NULL;
#if defined(FMU_LOADER_STATIC)
    (void)f;
#elif defined(_WIN32)
    FARPROC q = GetProcAddress((HMODULE)f->lib, name);
    memcpy(&p, &q, sizeof p < sizeof q ? sizeof p : sizeof q);
#else
    p = dlsym(f->lib, name);
#endif
    if (!p) fprintf(stderr, "%s lacks %s\n", f->binary, name);
    return p;
}

static FmuType type_of_tag(const char *tag, size_t n)
{
    static const char *real[] = {"Real", "Float64", "Float32", NULL};
    static const char *integer[] = {"Integer", "Int32", "Int64", "Int16", "Int8", "UInt32", "UInt64",
                                    "UInt16", "UInt8", NULL};
    int k;
    for (k = 0; real[k]; k++)
        if (strlen(real[k]) == n && strncmp(tag, real[k], n) == 0) return FMU_REAL;
    for (k = 0; integer[k]; k++)
        if (strlen(integer[k]) == n && strncmp(tag, integer[k], n) == 0) return FMU_INTEGER;
    return FMU_OTHER;
}

long fmu_value_reference(const FmuFiles *f, const char *name, FmuType *type)
{
    char key[512], vr[32];
    const char *vars = strstr(f->xml, "<ModelVariables>"), *p, *tag, *end;
    *type = FMU_NO_VARIABLE;
    if (!vars) return -1;
    snprintf(key, sizeof key, " name=\"%s\"", name);
    for (p = strstr(vars, key); p; p = strstr(p + 1, key)) {
        for (tag = p; tag > vars && *tag != '<'; tag--) {}
        if (*tag == '<' && !memchr(tag, '>', (size_t)(p - tag))) break;   /* an attribute of a start tag */
    }
    if (!p) return -1;
    end = strchr(p, '>');
    if (!end || !fmu_attribute(p, "valueReference", vr, sizeof vr) || strstr(p, " valueReference=\"") > end)
        return -1;
    tag++;
    if (f->version == 2) {      /* <ScalarVariable ...> <Real .../> </ScalarVariable> */
        const char *child = strchr(end, '<');
        if (!child) return -1;
        tag = child + 1;
    }
    *type = type_of_tag(tag, strcspn(tag, " />\t\r\n"));
    return strtol(vr, NULL, 10);
}

void fmu_close(FmuFiles *f)
{
#if defined(_WIN32) && !defined(FMU_LOADER_STATIC)
    if (f->lib) FreeLibrary((HMODULE)f->lib);
#elif !defined(FMU_LOADER_STATIC)
    if (f->lib) dlclose(f->lib);
#endif
    free(f->xml);
    f->lib = NULL;
    f->xml = NULL;
}

void fmu_log2(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
              fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    (void)category;
    if (fmu_quiet_errors && status >= fmi2Error) return;
    fprintf(stderr, "[%s] %s: ", fmu_status_name(status), instance);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

void fmu_log3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)category;
    if (fmu_quiet_errors && status >= fmi3Error) return;
    fprintf(stderr, "[%s] %s: %s\n", fmu_status_name(status), env ? (const char *)env : "?", message);
}
