/* A minimal FMI 2.0 Co-Simulation master in C, the same source built for
 * Linux x86_64 (gcc, dlopen), aarch64 Linux (aarch64-linux-gnu-gcc, run
 * under qemu-aarch64) and Windows (mingw-w64, LoadLibrary): it loads one
 * unit's binary, initializes it with its start values, then at each of the
 * N+1 communication points t_k = k H (k = 0..N) sets the Real inputs to
 * their row k of INPUTS, reads the Real outputs, and steps to t_{k+1}.
 * scripts/cross/cross_check.py writes INPUTS, runs it on binaries/linux64
 * natively and on binaries/win64 (wine) or binaries/aarch64-linux (qemu),
 * and compares the OUTPUTS files.
 *
 * usage: fmi2_driver LIBRARY GUID RESOURCE_URI H N INPUTS OUTPUTS NI VR...
 *   the first NI value references are the inputs, the others the outputs;
 *   INPUTS holds (N+1) x NI doubles, OUTPUTS gets (N+1) x (1 + NO) doubles
 *   (t_k, then the outputs), both row by row in the machine's byte order
 *   (little-endian on all three), so no value goes through text.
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

#define LOAD(type, name)                                                          \
    type name = (type)SYM(lib, #name);                                            \
    if (!name) {                                                                  \
        fprintf(stderr, "fmi2_driver: %s not exported by %s\n", #name, argv[1]); \
        return 3;                                                                 \
    }

typedef fmi2Component (*Instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int);
typedef fmi2Status (*Setup)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*Init)(fmi2Component);
typedef fmi2Status (*GetReal)(fmi2Component, const unsigned *, size_t, double *);
typedef fmi2Status (*SetReal)(fmi2Component, const unsigned *, size_t, const double *);
typedef fmi2Status (*DoStep)(fmi2Component, double, double, int);
typedef void (*Free)(fmi2Component);

int main(int argc, char **argv) {
    if (argc < 9) {
        fprintf(stderr, "usage: fmi2_driver LIBRARY GUID RESOURCE_URI H N INPUTS OUTPUTS NI VR...\n");
        return 2;
    }
    double h = atof(argv[4]);
    long n = atol(argv[5]);
    size_t ni = (size_t)strtoul(argv[8], NULL, 10);
    if (argc < 9 + (int)ni) {
        fprintf(stderr, "fmi2_driver: NI = %zu input value references, %d given\n", ni, argc - 9);
        return 2;
    }
    size_t nv = (size_t)(argc - 9);
    size_t no = nv - ni;
    unsigned *vr = calloc(nv ? nv : 1, sizeof *vr);
    for (size_t i = 0; i < nv; i++) vr[i] = (unsigned)strtoul(argv[9 + i], NULL, 10);
    double *u = calloc((size_t)(n + 1) * (ni ? ni : 1), sizeof *u);
    double *row = calloc(1 + no, sizeof *row);
    FILE *in = fopen(argv[6], "rb");
    if (!in || fread(u, sizeof *u, (size_t)(n + 1) * ni, in) != (size_t)(n + 1) * ni) {
        fprintf(stderr, "fmi2_driver: cannot read %ld x %zu inputs from %s\n", n + 1, ni, argv[6]);
        return 2;
    }
    fclose(in);
    FILE *out = fopen(argv[7], "wb");
    if (!out) {
        fprintf(stderr, "fmi2_driver: cannot write %s\n", argv[7]);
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
    LOAD(SetReal, fmi2SetReal);
    LOAD(DoStep, fmi2DoStep);
    LOAD(Init, fmi2Terminate);
    LOAD(Free, fmi2FreeInstance);
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("driver", 1 /* fmi2CoSimulation */, argv[2], argv[3], &cb, 0, 0);
    if (!c) {
        fprintf(stderr, "fmi2_driver: fmi2Instantiate returned NULL\n");
        return 4;
    }
    if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) > 1 || fmi2EnterInitializationMode(c) > 1 ||
        (ni && fmi2SetReal(c, vr, ni, u) > 1) || fmi2ExitInitializationMode(c) > 1) {
        fprintf(stderr, "fmi2_driver: initialization failed\n");
        return 4;
    }
    for (long k = 0; k <= n; k++) {
        double t = k * h;
        if (k > 0 && fmi2DoStep(c, (k - 1) * h, h, 1) > 1) {
            fprintf(stderr, "fmi2_driver: fmi2DoStep failed at t = %g\n", (k - 1) * h);
            return 5;
        }
        if (k > 0 && ni && fmi2SetReal(c, vr, ni, u + (size_t)k * ni) > 1) {
            fprintf(stderr, "fmi2_driver: fmi2SetReal of the inputs failed at t = %g\n", t);
            return 5;
        }
        if (no && fmi2GetReal(c, vr + ni, no, row + 1) > 1) {
            fprintf(stderr, "fmi2_driver: fmi2GetReal failed at t = %g\n", t);
            return 5;
        }
        row[0] = t;
        if (fwrite(row, sizeof *row, 1 + no, out) != 1 + no) {
            fprintf(stderr, "fmi2_driver: cannot write %s\n", argv[7]);
            return 5;
        }
    }
    fclose(out);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
