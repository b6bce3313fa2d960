/* The C floor of the plant FMU: time fmi2DoStep of a 1 ms step in-process.
 *
 * Usage: bench_plant <path to Unicycle.so> <instantiation token> <steps>
 * Prints two lines, "doStep_us <value>" and "cycle_us <value>": microseconds
 * per 1 ms doStep alone, and per set inputs + doStep + get outputs.
 * Built and run by bench/bench_fmu.py.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    fprintf(stderr, "[%s] status %d %s: %s\n", name, (int)status, category, message);
}

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#define LOAD(type, name)                                                  \
    type *name = (type *)dlsym(library, #name);                           \
    if (name == NULL) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s Unicycle.so TOKEN STEPS\n", argv[0]);
        return 2;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    const long steps = atol(argv[3]);
    const double h = 0.001;

    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2GetRealTYPE, fmi2GetReal)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)

    fmi2CallbackFunctions callbacks = { logger, calloc, free, NULL, NULL };
    const fmi2ValueReference in_vr[2] = { 1, 2 };              /* v_ref, omega_ref */
    const fmi2ValueReference out_vr[7] = { 3, 4, 5, 6, 7, 8, 9 };
    fmi2Real inputs[2] = { 0.5, 0.3 };
    fmi2Real outputs[7];
    double sink = 0.0;
    int pass;

    for (pass = 0; pass < 2; pass++) {
        fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks,
                                          fmi2False, fmi2False);
        if (c == NULL) return 3;
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        fmi2SetReal(c, in_vr, 2, inputs);
        long k;
        const double start = now_s();
        if (pass == 0) {
            for (k = 0; k < steps; k++)
                if (fmi2DoStep(c, (double)k * h, h, fmi2True) != fmi2OK) return 4;
        } else {
            for (k = 0; k < steps; k++) {
                inputs[0] = (k & 1024) ? 0.5 : -0.5;  /* keeps the PIDs busy */
                fmi2SetReal(c, in_vr, 2, inputs);
                if (fmi2DoStep(c, (double)k * h, h, fmi2True) != fmi2OK) return 4;
                fmi2GetReal(c, out_vr, 7, outputs);
                sink += outputs[0];
            }
        }
        const double elapsed = now_s() - start;
        fmi2GetReal(c, out_vr, 7, outputs);
        sink += outputs[0];
        printf("%s %.6f\n", pass == 0 ? "doStep_us" : "cycle_us", 1e6 * elapsed / (double)steps);
        fmi2FreeInstance(c);
    }
    fprintf(stderr, "(checksum %g)\n", sink);
    dlclose(library);
    return 0;
}
