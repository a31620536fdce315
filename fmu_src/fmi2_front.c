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

   3. Python. pythonfmu's binary needs a running interpreter with libpython's symbols global.
      A host without a Python gets it here, before that binary is loaded: the interpreter
      recorded at build time in resources/drillsim_python.txt (or the one the environment
      variable DRILLSIM_FMU_PYTHON names: its record is printed by the packed script
      resources/drillsim_python_record.py) is loaded with RTLD_GLOBAL, given its home and
      site-packages, and started. A host that already has a Python keeps its own. A call that
      arrives after that interpreter was finalised (a host tearing down at exit) is refused
      with fmi2Error instead of entering it.
   4. Input derivatives. pythonfmu implements no fmi2SetRealInputDerivatives. The front keeps
      the first derivatives a master sets on the inputs listed in
      resources/drillsim_input_derivatives.txt (the string's waves at a step's start) and, at the
      next fmi2DoStep, sets each one's twin (the same wave at the string's predicted state,
      which a plain master can only give a step late) to value + h · derivative.

   Everything else is passed through untouched; the component the host holds is a small record
   around pythonfmu's. */

#define _GNU_SOURCE
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <link.h>
#include <pthread.h>
#include <spawn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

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

static pthread_mutex_t inner_lock = PTHREAD_MUTEX_INITIALIZER;
static int inner_loaded;  /* under inner_lock: 1 once pythonfmu's binary is loaded and resolved */
static char inner_error[8192];

#define PYTHON_VARIABLE "DRILLSIM_FMU_PYTHON"
#define RECORD_FILE "drillsim_python.txt"
#define RECORD_SCRIPT "drillsim_python_record.py"

/* the interpreter's own Py_IsInitialized, once there is one: a call after it was finalised is
   refused */
static int (*python_is_initialized)(void);

/* ------------------------------------------------------------------ the Python to embed */

#define MAX_SITES 16

typedef struct {
    char libpython[4096], home[4096], stdlib[4096], numba_cache_dir[4096];
    char sites[MAX_SITES][4096];
    int n_sites;
    char origin[4096]; /* where the record came from, for messages */
} PythonRecord;

static void copy_value(char *dst, size_t size, const char *src, size_t n) {
    if (n >= size) n = size - 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

static int is_key(const char *line, size_t key_length, const char *key) {
    return key_length == strlen(key) && strncmp(line, key, key_length) == 0;
}

static void record_parse(const char *text, PythonRecord *r) {
    const char *line = text;
    while (*line) {
        const char *end = strchr(line, '\n');
        size_t n = end ? (size_t)(end - line) : strlen(line);
        const char *eq = (const char *)memchr(line, '=', n);
        if (eq && line[0] != '#') {
            size_t key = (size_t)(eq - line), vn = n - key - 1;
            const char *value = eq + 1;
            if (is_key(line, key, "libpython")) copy_value(r->libpython, sizeof r->libpython, value, vn);
            else if (is_key(line, key, "home")) copy_value(r->home, sizeof r->home, value, vn);
            else if (is_key(line, key, "stdlib")) copy_value(r->stdlib, sizeof r->stdlib, value, vn);
            else if (is_key(line, key, "numba_cache_dir"))
                copy_value(r->numba_cache_dir, sizeof r->numba_cache_dir, value, vn);
            else if (is_key(line, key, "site") && r->n_sites < MAX_SITES)
                copy_value(r->sites[r->n_sites++], sizeof r->sites[0], value, vn);
        }
        line += n + (end != NULL);
    }
}

/* the local path of a file: URI (file:///p, file:/p, file://localhost/p), %-escapes decoded */
static int uri_to_path(const char *uri, char *out, size_t size) {
    const char *p = uri;
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file:///", 8) == 0) p += 7;
    else if (strncmp(p, "file:/", 6) == 0) p += 5;
    else if (uri[0] != '/') return 0;
    size_t j = 0;
    for (; *p && j + 1 < size; p++) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            out[j++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            out[j++] = *p;
        }
    }
    while (j > 1 && out[j - 1] == '/') j--;
    out[j] = '\0';
    return 1;
}

static int read_text(const char *path, char *out, size_t size) {
    FILE *f = fopen(path, "rb");
    if (!f) return 0;
    size_t n = fread(out, 1, size - 1, f);
    out[n] = '\0';
    fclose(f);
    return 1;
}

/* run `python script` and keep what it prints: the record of the interpreter the user named */
static int record_of_interpreter(const char *python, const char *script, char *out, size_t size) {
    int fds[2];
    if (pipe(fds) != 0) {
        snprintf(inner_error, sizeof inner_error, "%s=%s: cannot create a pipe: %s", PYTHON_VARIABLE, python,
                 strerror(errno));
        return 0;
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    posix_spawn_file_actions_addclose(&actions, fds[1]);
    char *argv[] = {(char *)python, (char *)script, NULL};
    extern char **environ;
    pid_t pid;
    int rc = posix_spawnp(&pid, python, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    if (rc != 0) {
        close(fds[0]);
        snprintf(inner_error, sizeof inner_error,
                 "%s=%s: cannot run it: %s (it must name a Python executable with drillsim's requirements "
                 "installed)", PYTHON_VARIABLE, python, strerror(rc));
        return 0;
    }
    size_t n = 0;
    for (;;) {
        ssize_t got = n + 1 < size ? read(fds[0], out + n, size - 1 - n) : 0;
        if (got < 0 && errno == EINTR) continue;
        if (got <= 0) break;
        n += (size_t)got;
    }
    out[n] = '\0';
    close(fds[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        snprintf(inner_error, sizeof inner_error,
                 "%s=%s: `%s %s` failed (exit status %d): it must name a Python built with a shared libpython",
                 PYTHON_VARIABLE, python, python, script, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return 0;
    }
    return 1;
}

/* `text` as a Python string literal */
static void py_literal(char *out, size_t size, const char *text) {
    size_t j = 0;
    out[j++] = '\'';
    for (const unsigned char *p = (const unsigned char *)text; *p && j + 6 < size; p++) {
        if (*p == '\\' || *p == '\'') {
            out[j++] = '\\';
            out[j++] = (char)*p;
        } else if (*p < 0x20) {
            j += (size_t)snprintf(out + j, size - j, "\\x%02x", *p);
        } else {
            out[j++] = (char)*p;
        }
    }
    out[j++] = '\'';
    out[j] = '\0';
}

/* the Python run once the interpreter is up: the record's site-packages first (their .pth files
   too) and its kernel cache, unless the host's environment names another */
static void python_setup_code(const PythonRecord *r, char *code, size_t size) {
    char literal[8300];
    size_t n = (size_t)snprintf(code, size, "import os as _os, site as _site, sys as _sys\n_sites = [");
    for (int i = 0; i < r->n_sites && n + sizeof literal + 8 < size; i++) {
        py_literal(literal, sizeof literal, r->sites[i]);
        n += (size_t)snprintf(code + n, size - n, "%s, ", literal);
    }
    n += (size_t)snprintf(code + n, size - n,
                          "]\n_sys.path[0:0] = [_p for _p in _sites if _p not in _sys.path]\n"
                          "for _p in _sites:\n    _site.addsitedir(_p)\n");
    if (r->numba_cache_dir[0] && n + sizeof literal + 64 < size) {
        py_literal(literal, sizeof literal, r->numba_cache_dir);
        n += (size_t)snprintf(code + n, size - n, "_os.environ.setdefault('NUMBA_CACHE_DIR', %s)\n", literal);
    }
    snprintf(code + n, size - n, "del _os, _site, _sys, _sites\n");
}

/* load and start the recorded interpreter (or the one DRILLSIM_FMU_PYTHON names); 0 with
   inner_error set where it cannot be */
static int python_embed(const char *resources) {
    static char text[65536], code[131072];
    PythonRecord *r = (PythonRecord *)calloc(1, sizeof *r);
    if (!r) {
        snprintf(inner_error, sizeof inner_error, "out of memory");
        return 0;
    }
    int ok = 0;
    const char *chosen = getenv(PYTHON_VARIABLE);
    if (chosen && chosen[0]) {
        char script[4200];
        snprintf(script, sizeof script, "%s/%s", resources, RECORD_SCRIPT);
        snprintf(r->origin, sizeof r->origin, "the Python %s=%s", PYTHON_VARIABLE, chosen);
        if (!record_of_interpreter(chosen, script, text, sizeof text)) goto done;
    } else {
        char path[4200];
        snprintf(path, sizeof path, "%s/%s", resources, RECORD_FILE);
        snprintf(r->origin, sizeof r->origin, "the Python recorded in %s", path);
        if (!read_text(path, text, sizeof text)) {
            snprintf(inner_error, sizeof inner_error,
                     "this host has no Python and the FMU records none (%s: %s): set %s to a Python "
                     "executable with drillsim's requirements installed, or see `drillsim fmu-env`",
                     path, strerror(errno), PYTHON_VARIABLE);
            goto done;
        }
    }
    record_parse(text, r);
    char probe[4200];
    snprintf(probe, sizeof probe, "%s/os.py", r->stdlib);
    int have_lib = r->libpython[0] && access(r->libpython, R_OK) == 0;
    if (!have_lib || !r->stdlib[0] || access(probe, R_OK) != 0) {
        const char *missing = !have_lib ? (r->libpython[0] ? r->libpython : "(no libpython= line)") : probe;
        snprintf(inner_error, sizeof inner_error,
                 "%s is gone: %s does not exist. Set the environment variable %s to a Python executable with "
                 "drillsim's requirements installed (numpy, numba, scipy, pythonfmu), or rebuild the FMU",
                 r->origin, missing, PYTHON_VARIABLE);
        goto done;
    }
    void *lib = dlopen(r->libpython, RTLD_NOW | RTLD_GLOBAL);
    if (!lib) {
        snprintf(inner_error, sizeof inner_error, "%s: cannot load %s: %s (set %s to another Python executable)",
                 r->origin, r->libpython, dlerror(), PYTHON_VARIABLE);
        goto done;
    }
    int (*is_initialized)(void) = (int (*)(void))dlsym(lib, "Py_IsInitialized");
    void (*initialize_ex)(int) = (void (*)(int))dlsym(lib, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(lib, "PyEval_SaveThread");
    int (*run_string)(const char *) = (int (*)(const char *))dlsym(lib, "PyRun_SimpleString");
    if (!is_initialized || !initialize_ex || !save_thread || !run_string) {
        snprintf(inner_error, sizeof inner_error, "%s: %s is not a Python library", r->origin, r->libpython);
        goto done;
    }
    python_is_initialized = is_initialized;
    if (!is_initialized()) {
        /* the home is read at start-up only: the host's environment is put back after it */
        const char *old = getenv("PYTHONHOME");
        char *saved = old ? strdup(old) : NULL;
        setenv("PYTHONHOME", r->home, 1);
        initialize_ex(0);  /* 0: leave the host's signal handlers alone */
        if (saved) {
            setenv("PYTHONHOME", saved, 1);
            free(saved);
        } else {
            unsetenv("PYTHONHOME");
        }
        python_setup_code(r, code, sizeof code);
        int failed = run_string(code) != 0;
        save_thread();  /* release the GIL: pythonfmu takes it per call */
        if (failed) {
            snprintf(inner_error, sizeof inner_error, "%s: adding its site-packages failed", r->origin);
            goto done;
        }
    }
    ok = 1;
done:
    free(r);
    return ok;
}

static void python_start(void) {
    /* where the host provides libpython: start it if nothing has (a C host with libpython
       preloaded, as `drillsim fmu-env` exports); a Python host already runs one */
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void (*initialize_ex)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!is_initialized || !initialize_ex || !save_thread) return;
    python_is_initialized = is_initialized;
    if (is_initialized()) return;
    initialize_ex(0);  /* 0: leave the host's signal handlers alone */
    save_thread();     /* release the GIL: pythonfmu takes it per call */
}

/* 0 once the interpreter pythonfmu runs in has been finalised: nothing may enter it then */
static int python_alive(void) { return !python_is_initialized || python_is_initialized(); }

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

static int inner_load(const char *resources) {
    Dl_info self;
    if (!dladdr((void *)&inner_load, &self) || !self.dli_fname) {
        snprintf(inner_error, sizeof inner_error, "cannot locate the FMU's own binary");
        return 0;
    }
    char path[4096];
    size_t n = strlen(self.dli_fname);
    if (n < 3 || strcmp(self.dli_fname + n - 3, ".so") != 0 || n + 16 > sizeof path) {
        snprintf(inner_error, sizeof inner_error, "unexpected binary name %s", self.dli_fname);
        return 0;
    }
    snprintf(path, sizeof path, "%.*s_pythonfmu.so", (int)(n - 3), self.dli_fname);
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        python_start();  /* the host's own Python */
    } else {
        char folder[4096];
        if (!resources || !uri_to_path(resources, folder, sizeof folder)) {
            snprintf(inner_error, sizeof inner_error, "fmuResourceLocation %s: not a file: URI",
                     resources ? resources : "(none)");
            return 0;
        }
        if (!python_embed(folder)) return 0;
    }
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(inner_error, sizeof inner_error, "cannot load %s: %s (set %s to a Python executable, or see "
                 "`drillsim fmu-env`)", path, dlerror(), PYTHON_VARIABLE);
        return 0;
    }
    struct link_map *map = NULL;
    if (dlinfo(lib, RTLD_DI_LINKMAP, &map) == 0 && map) {
        inner_py_state = (void **)local_symbol(path, (uintptr_t)map->l_addr, "_ZN12_GLOBAL__N_17pyStateE");
        if (inner_py_state) atexit(py_state_forget);
    }
#define RESOLVE(f) \
    inner.f = (f##TYPE *)dlsym(lib, #f); \
    if (!inner.f) { snprintf(inner_error, sizeof inner_error, "%s has no %s", path, #f); return 0; }
    INNER_FUNCTIONS(RESOLVE)
#undef RESOLVE
    return 1;
}

/* pythonfmu's binary, loaded on first use; a failed load is tried again by the next
   instantiation (its message may have told the user to set DRILLSIM_FMU_PYTHON) */
static int inner_ready(const char *resources) {
    pthread_mutex_lock(&inner_lock);
    if (!inner_loaded) {
        inner_error[0] = '\0';
        inner_loaded = inner_load(resources);
    }
    int ok = inner_loaded;
    pthread_mutex_unlock(&inner_lock);
    return ok;
}

/* ------------------------------------------------------------------ the component record */

#define MAX_DERIVATIVES 64
#define DERIVATIVES_FILE "drillsim_input_derivatives.txt"

typedef struct {
    fmi2Component inner;
    /* inputs that take a derivative, the twin each extrapolates, and what the master set */
    size_t n_derivatives;
    fmi2ValueReference derivative_of[MAX_DERIVATIVES], twin_of[MAX_DERIVATIVES];
    fmi2Real derivative[MAX_DERIVATIVES];
    int derivative_set[MAX_DERIVATIVES];
    fmi2CallbackFunctions host;      /* the host's callbacks, copied */
    fmi2CallbackFunctions forwarded; /* given to pythonfmu: our logger, this record as environment */
    int worst_logged;                /* worst status logged during the current call */
    char name[256];                  /* the instance name, for the front's own messages */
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

/* the inputs that take derivatives and their twins: "input twin" value references a line */
static void derivatives_read(Front *fr, const char *resources) {
    char folder[4096], path[4200];
    if (!resources || !uri_to_path(resources, folder, sizeof folder)) return;
    snprintf(path, sizeof path, "%s/%s", folder, DERIVATIVES_FILE);
    FILE *f = fopen(path, "r");
    if (!f) return;
    unsigned a, b;
    while (fr->n_derivatives < MAX_DERIVATIVES && fscanf(f, "%u %u", &a, &b) == 2) {
        fr->derivative_of[fr->n_derivatives] = a;
        fr->twin_of[fr->n_derivatives++] = b;
    }
    fclose(f);
}

/* a call that arrives after the interpreter was finalised: refused, logged to the host */
static fmi2Status refuse_finalised(Front *fr, const char *call) {
    if (fr->host.logger)
        fr->host.logger(fr->host.componentEnvironment, fr->name, fmi2Error, "logStatusError",
                        "%s refused: the embedded Python interpreter has already been finalised (the host "
                        "called it after shutting Python down)", call);
    return fmi2Error;
}

/* forward a call on a component: reset the log watch, call, settle the status */
#define FORWARD(f, ...)                                   \
    Front *fr = (Front *)c;                               \
    if (!fr) return fmi2Error;                            \
    if (!python_alive()) return refuse_finalised(fr, #f); \
    fr->worst_logged = fmi2OK;                            \
    return settle(fr, inner.f(fr->inner, __VA_ARGS__))
#define FORWARD0(f)                                       \
    Front *fr = (Front *)c;                               \
    if (!fr) return fmi2Error;                            \
    if (!python_alive()) return refuse_finalised(fr, #f); \
    fr->worst_logged = fmi2OK;                            \
    return settle(fr, inner.f(fr->inner))

/* ------------------------------------------------------------------ the FMI 2.0 functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (!inner_ready(fmuResourceLocation)) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "%s", inner_error);
        return NULL;
    }
    Front *fr = (Front *)calloc(1, sizeof *fr);
    if (!fr) return NULL;
    if (functions) fr->host = *functions;
    snprintf(fr->name, sizeof fr->name, "%s", instanceName ? instanceName : "");
    fr->forwarded = fr->host;
    fr->forwarded.logger = front_logger;
    fr->forwarded.stepFinished = fr->host.stepFinished ? front_step_finished : NULL;
    fr->forwarded.componentEnvironment = fr;
    derivatives_read(fr, fmuResourceLocation);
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
    if (!python_alive()) {  /* pythonfmu's instance went with the interpreter: only ours is left */
        refuse_finalised(fr, "fmi2FreeInstance");
        free(fr);
        return;
    }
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
    Front *fr = (Front *)c;
    if (!fr) return fmi2Error;
    if (!python_alive()) return refuse_finalised(fr, "fmi2SetRealInputDerivatives");
    for (size_t i = 0; i < nvr; i++) {
        if (order[i] < 1 || !(value[i] - value[i] == 0.0)) {  /* x − x is 0 only for a finite x */
            if (fr->host.logger)
                fr->host.logger(fr->host.componentEnvironment, fr->name, fmi2Error, "logStatusError",
                                "fmi2SetRealInputDerivatives: value reference %u, order %d, value %g: the order "
                                "must be >= 1 and the value finite", (unsigned)vr[i], (int)order[i], value[i]);
            return fmi2Error;
        }
    }
    /* first derivatives of the inputs that have a twin are kept for the next step; others
       (higher orders, inputs without a twin) carry nothing this FMU can use */
    for (size_t i = 0; i < nvr; i++)
        for (size_t k = 0; k < fr->n_derivatives; k++)
            if (order[i] == 1 && fr->derivative_of[k] == vr[i]) {
                fr->derivative[k] = value[i];
                fr->derivative_set[k] = 1;
            }
    return fmi2OK;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    FORWARD(fmi2GetRealOutputDerivatives, vr, nvr, order, value);
}

/* the twins of the inputs a derivative was set on: value + h · derivative, before the step */
static fmi2Status apply_derivatives(Front *fr, fmi2Real h) {
    for (size_t k = 0; k < fr->n_derivatives; k++) {
        if (!fr->derivative_set[k]) continue;
        fr->derivative_set[k] = 0;
        fmi2Real x;
        fmi2Status status = inner.fmi2GetReal(fr->inner, &fr->derivative_of[k], 1, &x);
        if (status > fmi2Warning) return status;
        x += h * fr->derivative[k];
        status = inner.fmi2SetReal(fr->inner, &fr->twin_of[k], 1, &x);
        if (status > fmi2Warning) return status;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Front *fr = (Front *)c;
    if (!fr) return fmi2Error;
    if (!python_alive()) return refuse_finalised(fr, "fmi2DoStep");
    fr->worst_logged = fmi2OK;
    fmi2Status status = settle(fr, apply_derivatives(fr, communicationStepSize));
    if (status > fmi2Warning) return status;
    return settle(fr, inner.fmi2DoStep(fr->inner, currentCommunicationPoint, communicationStepSize,
                                       noSetFMUStatePriorToCurrentPoint));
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
