/* A minimal non-Python FMI 2.0 co-simulation host: load an extracted FMU's binary, run it for
   n steps and print one output. Optional last argument:
     a number    first set that input to NaN and print the statuses of the set and of the
                 refused step;
     finalize    after the steps, shut the embedded Python down (as a host tearing down at exit
                 does) and print the status of the fmi2Terminate that follows.
   Used by tests/test_fmu.py and tests/test_fmu_hosts.py to check the FMI front: the Python it
   finds by itself, its statuses and the host's clean exit. */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    va_start(args, message);
    printf("[%d] %s: ", status, name);
    vprintf(message, args);
    printf("\n");
    va_end(args);
}

#define LOAD(f) f##TYPE *f = (f##TYPE *)dlsym(lib, #f); if (!f) { printf("missing %s\n", #f); return 2; }

int main(int argc, char **argv) {
    /* argv: library, guid, resource URI, step size, steps, value reference [, NaN input | finalize] */
    if (argc != 7 && argc != 8) {
        printf("usage: host LIB GUID RESOURCES STEP N VR [NAN_VR | finalize]\n");
        return 2;
    }
    int finalize = argc == 8 && strcmp(argv[7], "finalize") == 0;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_GLOBAL);
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 2; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal) LOAD(fmi2Terminate)
    LOAD(fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2True);
    if (!c) {
        printf("instantiate failed\n");
        fflush(stdout);
        return 3;
    }
    double h = atof(argv[4]);
    int n = atoi(argv[5]);
    fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[6]);
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning) return 1;
    if (fmi2EnterInitializationMode(c) > fmi2Warning || fmi2ExitInitializationMode(c) > fmi2Warning) return 1;
    if (argc == 8 && !finalize) {
        fmi2ValueReference bad = (fmi2ValueReference)atoi(argv[7]);
        fmi2Real old, nan_value = NAN;
        if (fmi2GetReal(c, &bad, 1, &old) > fmi2Warning) return 1;
        printf("setReal NaN status %d\n", (int)fmi2SetReal(c, &bad, 1, &nan_value));
        printf("doStep status %d\n", (int)fmi2DoStep(c, 0.0, atof(argv[4]), fmi2True));
        if (fmi2SetReal(c, &bad, 1, &old) > fmi2Warning) return 1;
    }
    for (int k = 0; k < n; k++)
        if (fmi2DoStep(c, k * h, h, fmi2True) > fmi2Warning) { printf("step %d failed\n", k); return 1; }
    fmi2Real value;
    if (fmi2GetReal(c, &vr, 1, &value) > fmi2Warning) return 1;
    printf("value %.17g\n", value);
    fflush(stdout);
    if (finalize) {
        /* the interpreter the FMU started, shut down under the FMU's feet */
        int (*gil_ensure)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
        int (*finalize_ex)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_FinalizeEx");
        if (!gil_ensure || !finalize_ex) { printf("no Python in the process\n"); return 2; }
        gil_ensure();
        printf("finalized %d\n", finalize_ex());
        printf("terminate status %d\n", (int)fmi2Terminate(c));
        fmi2FreeInstance(c);
        printf("freed\n");
        fflush(stdout);
        return 0;
    }
    if (fmi2Terminate(c) > fmi2Warning) return 1;
    fmi2FreeInstance(c);
    printf("freed\n");
    fflush(stdout);
    dlclose(lib);
    printf("unloaded\n");
    fflush(stdout);
    return 0;
}
