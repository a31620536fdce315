/* The FMI 2.0 front of every drillsim FMU on Linux: the binary a host loads. It forwards each
   call to pythonfmu's binary (packed beside it as <modelIdentifier>_pythonfmu.so) and fixes two
   things that binary cannot do:

   1. Status. pythonfmu turns any Python exception into fmi2Fatal, so the slaves never raise; a
      refused call is logged with fmi2Error status instead. The front watches the log of each
      call: a call that logged at fmi2Error and returned fmi2OK / fmi2Warning returns fmi2Error.
      fmi2Discard (a refused doStep) and fmi2Fatal pass unchanged.
   2. Exit. pythonfmu 0.7 releases its static std::shared_ptr<PyState> twice at process exit
      (the static destructor, then its finalizePythonInterpreter in .fini_array resets the
      already destroyed pointer): a write to freed memory that aborts a C host at exit
      ("free(): corrupted unsorted chunks" in scipy's libgfortran destructor). The front empties
      that pointer just before the static destructor runs, and starts the interpreter itself
      when the host has none, so that nothing of pythonfmu's needs to finalise it; the process's
      exit reclaims both.

   Everything else is passed through untouched; the component the host holds is a small record
   around pythonfmu's. */

#define _GNU_SOURCE
#include <dlfcn.h>
#include <elf.h>
#include <link.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* ------------------------------------------------------------------ the inner binary */

#define INNER_FUNCTIONS(X) \
    X(fmi2GetTypesPlatform) X(fmi2GetVersion) X(fmi2SetDebugLogging) X(fmi2Instantiate) \
    X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2GetReal) X(fmi2GetInteger) \
    X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) \
    X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) \
    X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives) \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus) \
    X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

static struct {
#define MEMBER(f) f##TYPE *f;
    INNER_FUNCTIONS(MEMBER)
#undef MEMBER
} inner;

static pthread_once_t inner_once = PTHREAD_ONCE_INIT;
static char inner_error[8192];

static void python_start(void) {
    /* only where the host provides libpython and runs no interpreter (a C host with libpython
       preloaded); a Python host already has one */
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void (*initialize_ex)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!is_initialized || !initialize_ex || !save_thread || is_initialized()) return;
    initialize_ex(0);  /* 0: leave the host's signal handlers alone */
    save_thread();     /* release the GIL: pythonfmu takes it per call */
}

/* pythonfmu's `(anonymous namespace)::pyState`, a local symbol: found in the file's .symtab */
static void **inner_py_state;

static void *local_symbol(const char *path, uintptr_t base, const char *name) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    void *found = NULL;
    char *image = NULL;
    if (fseek(f, 0, SEEK_END) == 0) {
        long size = ftell(f);
        if (size > (long)sizeof(Elf64_Ehdr) && (image = (char *)malloc((size_t)size)) &&
            fseek(f, 0, SEEK_SET) == 0 && fread(image, 1, (size_t)size, f) == (size_t)size) {
            const Elf64_Ehdr *eh = (const Elf64_Ehdr *)image;
            const Elf64_Shdr *sh = (const Elf64_Shdr *)(image + eh->e_shoff);
            if (memcmp(eh->e_ident, ELFMAG, SELFMAG) == 0 && eh->e_ident[EI_CLASS] == ELFCLASS64 &&
                eh->e_shoff + (size_t)eh->e_shnum * sizeof(Elf64_Shdr) <= (size_t)size) {
                for (int i = 0; i < eh->e_shnum && !found; i++) {
                    if (sh[i].sh_type != SHT_SYMTAB || sh[i].sh_link >= eh->e_shnum) continue;
                    const Elf64_Sym *sym = (const Elf64_Sym *)(image + sh[i].sh_offset);
                    const char *names = image + sh[sh[i].sh_link].sh_offset;
                    size_t count = sh[i].sh_size / sizeof(Elf64_Sym);
                    if (sh[i].sh_offset + sh[i].sh_size > (size_t)size) break;
                    for (size_t k = 0; k < count; k++)
                        if (sym[k].st_name < sh[sh[i].sh_link].sh_size && strcmp(names + sym[k].st_name, name) == 0 &&
                            sym[k].st_size == 2 * sizeof(void *)) {
                            found = (void *)(base + sym[k].st_value);
                            break;
                        }
                }
            }
        }
    }
    free(image);
    fclose(f);
    return found;
}

static void py_state_forget(void) {
    /* runs before pythonfmu's static destructor (registered later) and at the front's unload */
    if (inner_py_state) inner_py_state[0] = inner_py_state[1] = NULL;
}

static void inner_load(void) {
    Dl_info self;
    if (!dladdr((void *)&inner_load, &self) || !self.dli_fname) {
        snprintf(inner_error, sizeof inner_error, "cannot locate the FMU's own binary");
        return;
    }
    char path[4096];
    size_t n = strlen(self.dli_fname);
    if (n < 3 || strcmp(self.dli_fname + n - 3, ".so") != 0 || n + 16 > sizeof path) {
        snprintf(inner_error, sizeof inner_error, "unexpected binary name %s", self.dli_fname);
        return;
    }
    snprintf(path, sizeof path, "%.*s_pythonfmu.so", (int)(n - 3), self.dli_fname);
    python_start();
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(inner_error, sizeof inner_error,
                 "cannot load %s: %s (a non-Python host must preload libpython: see `drillsim fmu-env`)",
                 path, dlerror());
        return;
    }
    struct link_map *map = NULL;
    if (dlinfo(lib, RTLD_DI_LINKMAP, &map) == 0 && map) {
        inner_py_state = (void **)local_symbol(path, (uintptr_t)map->l_addr, "_ZN12_GLOBAL__N_17pyStateE");
        if (inner_py_state) atexit(py_state_forget);
    }
#define RESOLVE(f) \
    inner.f = (f##TYPE *)dlsym(lib, #f); \
    if (!inner.f) { snprintf(inner_error, sizeof inner_error, "%s has no %s", path, #f); return; }
    INNER_FUNCTIONS(RESOLVE)
#undef RESOLVE
}

static int inner_ready(void) {
    pthread_once(&inner_once, inner_load);
    return inner_error[0] == '\0';
}

/* ------------------------------------------------------------------ the component record */

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;      /* the host's callbacks, copied */
    fmi2CallbackFunctions forwarded; /* given to pythonfmu: our logger, this record as environment */
    int worst_logged;                /* worst status logged during the current call */
} Front;

static void front_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                         fmi2String category, fmi2String message, ...) {
    Front *fr = (Front *)env;
    if ((int)status > fr->worst_logged) fr->worst_logged = (int)status;
    if (!fr->host.logger) return;
    /* pythonfmu passes the finished text as the format, with no arguments; the host formats it
       again, so a '%' in a message (a value, a path) is escaped rather than interpreted */
    const char *text = message ? message : "";
    size_t n = strlen(text), extra = 0;
    for (size_t i = 0; i < n; i++) extra += text[i] == '%';
    char *escaped = (char *)malloc(n + extra + 1);
    if (!escaped) return;
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    fr->host.logger(fr->host.componentEnvironment, instance, status, category, escaped);
    free(escaped);
}

static void front_step_finished(fmi2ComponentEnvironment env, fmi2Status status) {
    Front *fr = (Front *)env;
    if (fr->host.stepFinished) fr->host.stepFinished(fr->host.componentEnvironment, status);
}

static fmi2Status settle(Front *fr, fmi2Status status) {
    if ((status == fmi2OK || status == fmi2Warning) && fr->worst_logged >= fmi2Error) return fmi2Error;
    return status;
}

/* forward a call on a component: reset the log watch, call, settle the status */
#define FORWARD(f, ...)                                   \
    Front *fr = (Front *)c;                               \
    if (!fr) return fmi2Error;                            \
    fr->worst_logged = fmi2OK;                            \
    return settle(fr, inner.f(fr->inner, __VA_ARGS__))
#define FORWARD0(f)                                       \
    Front *fr = (Front *)c;                               \
    if (!fr) return fmi2Error;                            \
    fr->worst_logged = fmi2OK;                            \
    return settle(fr, inner.f(fr->inner))

/* ------------------------------------------------------------------ the FMI 2.0 functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (!inner_ready()) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "%s", inner_error);
        return NULL;
    }
    Front *fr = (Front *)calloc(1, sizeof *fr);
    if (!fr) return NULL;
    if (functions) fr->host = *functions;
    fr->forwarded = fr->host;
    fr->forwarded.logger = front_logger;
    fr->forwarded.stepFinished = fr->host.stepFinished ? front_step_finished : NULL;
    fr->forwarded.componentEnvironment = fr;
    fr->inner = inner.fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &fr->forwarded,
                                      visible, loggingOn);
    if (!fr->inner) {
        free(fr);
        return NULL;
    }
    return fr;
}

void fmi2FreeInstance(fmi2Component c) {
    Front *fr = (Front *)c;
    if (!fr) return;
    inner.fmi2FreeInstance(fr->inner);
    free(fr);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    FORWARD(fmi2SetDebugLogging, loggingOn, nCategories, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    FORWARD(fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD0(fmi2EnterInitializationMode); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD0(fmi2ExitInitializationMode); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD0(fmi2Terminate); }
fmi2Status fmi2Reset(fmi2Component c) { FORWARD0(fmi2Reset); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    FORWARD(fmi2GetReal, vr, nvr, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    FORWARD(fmi2GetInteger, vr, nvr, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    FORWARD(fmi2GetBoolean, vr, nvr, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    FORWARD(fmi2GetString, vr, nvr, value);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    FORWARD(fmi2SetReal, vr, nvr, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    FORWARD(fmi2SetInteger, vr, nvr, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    FORWARD(fmi2SetBoolean, vr, nvr, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    FORWARD(fmi2SetString, vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(fmi2GetFMUstate, state); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { FORWARD(fmi2SetFMUstate, state); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(fmi2FreeFMUstate, state); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    FORWARD(fmi2SerializedFMUstateSize, state, size);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    FORWARD(fmi2SerializeFMUstate, state, bytes, size);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    FORWARD(fmi2DeSerializeFMUstate, bytes, size, state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    FORWARD(fmi2GetDirectionalDerivative, vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    FORWARD(fmi2SetRealInputDerivatives, vr, nvr, order, value);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    FORWARD(fmi2GetRealOutputDerivatives, vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    FORWARD(fmi2DoStep, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
}
fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD0(fmi2CancelStep); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    FORWARD(fmi2GetStatus, s, value);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    FORWARD(fmi2GetRealStatus, s, value);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    FORWARD(fmi2GetIntegerStatus, s, value);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    FORWARD(fmi2GetBooleanStatus, s, value);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    FORWARD(fmi2GetStringStatus, s, value);
}
