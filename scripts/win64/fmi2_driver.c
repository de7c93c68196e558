/* A minimal FMI 2.0 Co-Simulation master in C, the same source built for
 * Linux (gcc, dlopen) and for Windows (mingw-w64, LoadLibrary): it loads one
 * unit's binary, initializes it with its start values, takes N steps of H
 * seconds and prints `time,<vr>,<vr>...` rows of the Real value references
 * given, with 17 significant digits. scripts/win64/wine_check.py runs it on
 * binaries/linux64 natively and on binaries/win64 under wine and compares.
 *
 * usage: fmi2_driver LIBRARY GUID RESOURCE_URI H N VR...
 * The FMI 2.0 types are spelled out here (fmi2TypesPlatform.h: fmi2Real is
 * double, fmi2Boolean int, fmi2ValueReference unsigned int). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#ifdef _WIN32
#include <windows.h>
#define OPEN(path) ((void *)LoadLibraryA(path))
#define SYM(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#define OPEN(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYM(lib, name) dlsym(lib, name)
#endif

typedef void *fmi2Component;
typedef int fmi2Status;
typedef void (*Logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} Callbacks;

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", name, status, category);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

#define LOAD(type, name)                                              \
    type name = (type)SYM(lib, #name);                                \
    if (!name) {                                                      \
        fprintf(stderr, "fmi2_driver: %s not exported\n", #name);    \
        return 3;                                                     \
    }

typedef fmi2Component (*Instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int);
typedef fmi2Status (*Setup)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*Init)(fmi2Component);
typedef fmi2Status (*GetReal)(fmi2Component, const unsigned *, size_t, double *);
typedef fmi2Status (*DoStep)(fmi2Component, double, double, int);
typedef void (*Free)(fmi2Component);

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: fmi2_driver LIBRARY GUID RESOURCE_URI H N VR...\n");
        return 2;
    }
    void *lib = OPEN(argv[1]);
    if (!lib) {
        fprintf(stderr, "fmi2_driver: cannot load %s\n", argv[1]);
        return 3;
    }
    LOAD(Instantiate, fmi2Instantiate);
    LOAD(Setup, fmi2SetupExperiment);
    LOAD(Init, fmi2EnterInitializationMode);
    LOAD(Init, fmi2ExitInitializationMode);
    LOAD(GetReal, fmi2GetReal);
    LOAD(DoStep, fmi2DoStep);
    LOAD(Init, fmi2Terminate);
    LOAD(Free, fmi2FreeInstance);
    double h = atof(argv[4]);
    long n = atol(argv[5]);
    size_t nv = (size_t)(argc - 6);
    unsigned *vr = calloc(nv ? nv : 1, sizeof *vr);
    double *v = calloc(nv ? nv : 1, sizeof *v);
    for (size_t i = 0; i < nv; i++) vr[i] = (unsigned)strtoul(argv[6 + i], NULL, 10);
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("driver", 1 /* fmi2CoSimulation */, argv[2], argv[3], &cb, 0, 0);
    if (!c) {
        fprintf(stderr, "fmi2_driver: fmi2Instantiate returned NULL\n");
        return 4;
    }
    if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) > 1 || fmi2EnterInitializationMode(c) > 1 ||
        fmi2ExitInitializationMode(c) > 1) {
        fprintf(stderr, "fmi2_driver: initialization failed\n");
        return 4;
    }
    for (long k = 0; k <= n; k++) {
        double t = k * h;
        if (k > 0 && fmi2DoStep(c, (k - 1) * h, h, 1) > 1) {
            fprintf(stderr, "fmi2_driver: fmi2DoStep failed at t = %g\n", (k - 1) * h);
            return 5;
        }
        if (nv && fmi2GetReal(c, vr, nv, v) > 1) {
            fprintf(stderr, "fmi2_driver: fmi2GetReal failed\n");
            return 5;
        }
        printf("%.17g", t);
        for (size_t i = 0; i < nv; i++) printf(",%.17g", v[i]);
        printf("\n");
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
