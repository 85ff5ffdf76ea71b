/*
 * A minimal FMI 2.0 Co-Simulation importer in C, for running the PHHS FMU
 * under valgrind memcheck or the sanitizers: it loads the shared library
 * with dlopen, resolves all 34 functions, drives whole cycles through the
 * C ABI (UDDS in the fixed mode; UDDS and JP 10-15 in dpSchedule and in
 * dpPolicy), instantiates and frees the FMU many times in the fixed mode
 * and in the DP modes (each DP instance decodes the tables it needs and
 * frees them with itself), and finally unloads and reloads the library
 * several times, using every mode in each load. A master that keeps its
 * time as a double and adds its step to it (3000 x 0.1 s and 10^5 x
 * 0.01 s, each closing on the stop time with the residual step, 2.8e-13 s
 * after the first) runs in every mode, every step fmi2OK; an FMU state
 * taken inside a 1 s stage continues bit for bit in a second instance; and
 * fmi2Reset after an fmi2Error starts over. The types below are written
 * from the FMI 2.0 standard's function signatures.
 *
 * usage: host LIBRARY GUID CYCLE_DIR CYCLES [--no-rss] [--dp-cycles N]
 *             [--reloads N] [--long-steps N] [MODEL_DESCRIPTION]
 *   CYCLE_DIR    holds udds.csv and jp1015.csv (data/cycles)
 *   CYCLES       instantiate/free cycles in the fixed mode
 *   --dp-cycles  instantiate/step/free cycles in the DP modes (default 30)
 *   --reloads    dlclose/dlopen rounds (default 5)
 *   --long-steps steps of 0.01 s the accumulating master sums (default 100000)
 *
 * Exit status 0 when every call returned what it should, the energy
 * balance of every cycle closed, a DP state restored in another instance
 * continued bit for bit, the accumulating master reached its stop times
 * with fmi2OK in every mode, every dlclose really unloaded the library and
 * (unless --no-rss) the resident set did not grow over the instantiate/free
 * cycles; 1 otherwise.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef void *Component;
typedef void *FmuState;
typedef int Status;
typedef unsigned int ValueReference;

enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3, FATAL = 4 };
enum { CO_SIMULATION = 1 };

typedef struct {
    void (*logger)(void *env, const char *instance, Status status, const char *category,
                   const char *message, ...);
    void *(*allocate_memory)(size_t count, size_t size);
    void (*free_memory)(void *object);
    void (*step_finished)(void *env, Status status);
    void *environment;
} Callbacks;

/* The 34 functions, in the standard's order. */
#define FUNCTIONS(X)                                                                   \
    X(const char *, GetTypesPlatform, (void))                                          \
    X(const char *, GetVersion, (void))                                                \
    X(Status, SetDebugLogging, (Component, int, size_t, const char *const *))          \
    X(Component, Instantiate,                                                          \
      (const char *, int, const char *, const char *, const Callbacks *, int, int))    \
    X(void, FreeInstance, (Component))                                                 \
    X(Status, SetupExperiment, (Component, int, double, double, int, double))          \
    X(Status, EnterInitializationMode, (Component))                                    \
    X(Status, ExitInitializationMode, (Component))                                     \
    X(Status, Terminate, (Component))                                                  \
    X(Status, Reset, (Component))                                                      \
    X(Status, GetReal, (Component, const ValueReference *, size_t, double *))          \
    X(Status, GetInteger, (Component, const ValueReference *, size_t, int *))          \
    X(Status, GetBoolean, (Component, const ValueReference *, size_t, int *))          \
    X(Status, GetString, (Component, const ValueReference *, size_t, const char **))   \
    X(Status, SetReal, (Component, const ValueReference *, size_t, const double *))    \
    X(Status, SetInteger, (Component, const ValueReference *, size_t, const int *))    \
    X(Status, SetBoolean, (Component, const ValueReference *, size_t, const int *))    \
    X(Status, SetString, (Component, const ValueReference *, size_t, const char *const *)) \
    X(Status, GetFMUstate, (Component, FmuState *))                                    \
    X(Status, SetFMUstate, (Component, FmuState))                                      \
    X(Status, FreeFMUstate, (Component, FmuState *))                                   \
    X(Status, SerializedFMUstateSize, (Component, FmuState, size_t *))                 \
    X(Status, SerializeFMUstate, (Component, FmuState, char *, size_t))                \
    X(Status, DeSerializeFMUstate, (Component, const char *, size_t, FmuState *))      \
    X(Status, GetDirectionalDerivative,                                                \
      (Component, const ValueReference *, size_t, const ValueReference *, size_t,      \
       const double *, double *))                                                      \
    X(Status, SetRealInputDerivatives,                                                 \
      (Component, const ValueReference *, size_t, const int *, const double *))        \
    X(Status, GetRealOutputDerivatives,                                                \
      (Component, const ValueReference *, size_t, const int *, double *))              \
    X(Status, DoStep, (Component, double, double, int))                                \
    X(Status, CancelStep, (Component))                                                 \
    X(Status, GetStatus, (Component, int, Status *))                                   \
    X(Status, GetRealStatus, (Component, int, double *))                               \
    X(Status, GetIntegerStatus, (Component, int, int *))                               \
    X(Status, GetBooleanStatus, (Component, int, int *))                               \
    X(Status, GetStringStatus, (Component, int, const char **))

typedef struct {
    void *library;
#define FIELD(ret, name, args) ret(*name) args;
    FUNCTIONS(FIELD)
#undef FIELD
} Api;

static int failures = 0;

#define CHECK(cond, ...)                                        \
    do {                                                        \
        if (!(cond)) {                                          \
            fprintf(stderr, "host: FAILED %s:%d: ", __FILE__, __LINE__); \
            fprintf(stderr, __VA_ARGS__);                       \
            fputc('\n', stderr);                                \
            failures++;                                         \
        }                                                       \
    } while (0)

#define CALL_OK(call) CHECK((call) == OK, "%s", #call)

/* ---- callbacks ---- */

static unsigned long log_lines = 0;
static unsigned long error_lines = 0;
static long live_allocations = 0;

/* A printf-style logger, as many importers have: the FMU's message is the
 * format string, so it must carry no live directive. */
static void logger(void *env, const char *instance, Status status, const char *category,
                   const char *message, ...) {
    char text[4096];
    va_list args;
    (void)env;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    log_lines++;
    if (status >= ERROR) {
        error_lines++;
        if (getenv("HOST_VERBOSE")) {
            fprintf(stderr, "[%s] %s: %s\n", instance ? instance : "?", category ? category : "?",
                    text);
        }
    }
}

static void *allocate(size_t count, size_t size) {
    void *p = calloc(count, size);
    if (p) live_allocations++;
    return p;
}

static void release(void *p) {
    if (p) live_allocations--;
    free(p);
}

static const Callbacks callbacks = {logger, allocate, release, NULL, NULL};

/* ---- loading ---- */

static int load(Api *api, const char *path) {
    memset(api, 0, sizeof *api);
    api->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!api->library) {
        fprintf(stderr, "host: cannot load %s: %s\n", path, dlerror());
        return 0;
    }
    int missing = 0;
#define RESOLVE(ret, name, args)                                    \
    *(void **)(&api->name) = dlsym(api->library, "fmi2" #name);     \
    if (!api->name) {                                               \
        fprintf(stderr, "host: missing export fmi2%s\n", #name);    \
        missing++;                                                  \
    }
    FUNCTIONS(RESOLVE)
#undef RESOLVE
    return missing == 0;
}

/* ---- the vehicle: backward road-load model (design card section 2) ---- */

typedef struct {
    double speed_mps;
    double torque_nm;
} Stage;

static size_t read_stages(const char *csv, Stage **out) {
    const double mass = 3600.0, g = 9.81, rolling = 0.010, cd = 0.40, area = 3.5;
    const double delta = 1.05, radius = 0.36;
    FILE *f = fopen(csv, "r");
    if (!f) {
        fprintf(stderr, "host: cannot open %s\n", csv);
        return 0;
    }
    size_t n = 0, capacity = 2048;
    double *speed = malloc(capacity * sizeof *speed);
    char line[256];
    if (!fgets(line, sizeof line, f)) { /* header */
        fclose(f);
        free(speed);
        return 0;
    }
    while (fgets(line, sizeof line, f)) {
        double t, v;
        if (sscanf(line, "%lf,%lf", &t, &v) != 2) continue;
        if (n == capacity) {
            capacity *= 2;
            speed = realloc(speed, capacity * sizeof *speed);
        }
        speed[n++] = v;
    }
    fclose(f);
    Stage *stages = calloc(n > 0 ? n - 1 : 1, sizeof *stages);
    for (size_t k = 0; k + 1 < n; k++) {
        double u = 0.5 * (speed[k] + speed[k + 1]);
        double a = speed[k + 1] - speed[k];
        double u_kmh = 3.6 * u;
        double force = (u > 0 ? mass * g * rolling : 0) + cd * area * u_kmh * u_kmh / 21.15 +
                       delta * mass * a;
        stages[k].speed_mps = u;
        stages[k].torque_nm = u > 0 ? force * radius : 0.0;
    }
    free(speed);
    *out = stages;
    return n > 0 ? n - 1 : 0;
}

/* ---- scenarios ---- */

enum {
    VR_SPEED = 0,
    VR_TORQUE = 1,
};

static ValueReference vr_of(const char *description, const char *name) {
    /* The value reference of `name` in modelDescription.xml text. */
    char pattern[128];
    snprintf(pattern, sizeof pattern, "name=\"%s\" valueReference=\"", name);
    const char *at = strstr(description, pattern);
    if (!at) {
        fprintf(stderr, "host: no variable %s in the model description\n", name);
        exit(1);
    }
    return (ValueReference)strtoul(at + strlen(pattern), NULL, 10);
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *text = calloc((size_t)size + 1, 1);
    if (fread(text, 1, (size_t)size, f) != (size_t)size) {
        free(text);
        text = NULL;
    }
    fclose(f);
    return text;
}

typedef struct {
    ValueReference speed, torque, energy, braking, recovered, reused, friction, losses,
        discharged, traction, mode, cycle, displacement_command, ratio_command;
} Refs;

/* Items of the ControlMode and DriveCycle enumerations. */
enum { FIXED = 1, DP_SCHEDULE = 2, DP_POLICY = 3, EXTERNAL = 4 };
enum { UDDS = 1, JP1015 = 2 };

typedef struct {
    const char *name;
    const Stage *stages;
    size_t n;
    int item; /* control.cycle */
} Cycle;

static void set_mode(const Api *api, Component c, const Refs *r, int mode, int cycle) {
    const ValueReference vrs[2] = {r->mode, r->cycle};
    const int values[2] = {mode, cycle};
    CALL_OK(api->SetInteger(c, vrs, 2, values));
}

static Component instantiate(const Api *api, const char *guid, const char *name) {
    Component c = api->Instantiate(name, CO_SIMULATION, guid, "file:///tmp/phhs%20host/resources",
                                   &callbacks, 0, 0);
    CHECK(c != NULL, "fmi2Instantiate returned NULL");
    return c;
}

static void initialize(const Api *api, Component c) {
    CALL_OK(api->SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    CALL_OK(api->EnterInitializationMode(c));
    CALL_OK(api->ExitInitializationMode(c));
}

/* An instance in `mode` on `cycle`, initialized at time 0. */
static Component initialized_in(const Api *api, const char *guid, const char *name,
                                const Refs *r, int mode, int cycle) {
    Component c = instantiate(api, guid, name);
    if (!c) return NULL;
    set_mode(api, c, r, mode, cycle);
    initialize(api, c);
    return c;
}

static Component initialized(const Api *api, const char *guid, const char *name) {
    Component c = instantiate(api, guid, name);
    if (c) initialize(api, c);
    return c;
}

/* Steps stages [from, to) of a cycle, `per_stage` steps per 1 s stage. */
static void run_stages(const Api *api, Component c, const Refs *r, const Cycle *cycle,
                       size_t from, size_t to, int per_stage) {
    const ValueReference inputs[2] = {r->speed, r->torque};
    const double h = 1.0 / per_stage;
    for (size_t s = from; s < to && s < cycle->n; s++) {
        const double values[2] = {cycle->stages[s].speed_mps, cycle->stages[s].torque_nm};
        CALL_OK(api->SetReal(c, inputs, 2, values));
        for (int i = 0; i < per_stage; i++) {
            double t = (double)s + i * h;
            Status st = api->DoStep(c, t, h, 1);
            CHECK(st == OK, "fmi2DoStep at %g s on %s returned %d", t, cycle->name, st);
        }
    }
}

static const char *mode_name(int mode) {
    return mode == FIXED         ? "fixed"
           : mode == DP_SCHEDULE ? "dpSchedule"
           : mode == DP_POLICY   ? "dpPolicy"
                                 : "external";
}

/* A whole cycle in `mode`, `per_stage` steps per 1 s stage; checks the
 * energy balance. */
static void drive_cycle(const Api *api, const char *guid, const Refs *r, const Cycle *cycle,
                        int mode, int per_stage) {
    Component c = initialized_in(api, guid, cycle->name, r, mode, cycle->item);
    if (!c) return;
    double e0;
    CALL_OK(api->GetReal(c, &r->energy, 1, &e0));
    run_stages(api, c, r, cycle, 0, cycle->n, per_stage);
    const ValueReference out[] = {r->energy, r->braking, r->recovered, r->reused, r->friction,
                                  r->losses, r->discharged, r->traction};
    double v[8];
    CALL_OK(api->GetReal(c, out, 8, v));
    double stored = v[0] - e0;
    double implied = v[1] - v[4] - v[5] - v[3];
    double throughput = v[1] + v[7];
    CHECK(fabs(stored - implied) <= 1e-9 * throughput,
          "energy balance off by %g J (stored change %g J)", stored - implied, stored);
    CHECK(v[2] > 0 && v[3] > 0, "nothing recovered or reused on %s in %s", cycle->name,
          mode_name(mode));
    printf("host: %s in %s: %zu steps of %g s; braking %.1f kJ, recovered %.1f kJ, reused %.1f "
           "kJ, stored change %.3f kJ (balance error %.3g J)\n",
           cycle->name, mode_name(mode), cycle->n * (size_t)per_stage, 1.0 / per_stage,
           v[1] / 1e3, v[2] / 1e3, v[3] / 1e3, stored / 1e3, stored - implied);
    CALL_OK(api->Terminate(c));
    api->FreeInstance(c);
}

/* Takes the instance's FMU state into `state` and returns it serialized:
 * `size` bytes, to be freed by the caller. */
static char *serialized_state(const Api *api, Component c, FmuState *state, size_t *size) {
    CALL_OK(api->GetFMUstate(c, state));
    CALL_OK(api->SerializedFMUstateSize(c, *state, size));
    char *bytes = malloc(*size);
    CALL_OK(api->SerializeFMUstate(c, *state, bytes, *size));
    return bytes;
}

/* Restores the `size` serialized bytes in instance `c` (through a state of
 * its own, freed again) and frees the bytes. */
static void restore_serialized(const Api *api, Component c, char *bytes, size_t size) {
    FmuState copy = NULL;
    CALL_OK(api->DeSerializeFMUstate(c, bytes, size, &copy));
    CALL_OK(api->SetFMUstate(c, copy));
    CALL_OK(api->FreeFMUstate(c, &copy));
    free(bytes);
}

/* One instance's whole life, with an FMU state round trip and a refused call. */
static void life(const Api *api, const char *guid, const Refs *r, unsigned long i) {
    char name[64];
    snprintf(name, sizeof name, "cycle %lu %%s", i);
    Component c = initialized(api, guid, name);
    if (!c) return;
    const ValueReference inputs[2] = {r->speed, r->torque};
    const double values[2] = {10.0 + (double)(i % 7), -1500.0};
    CALL_OK(api->SetReal(c, inputs, 2, values));
    for (int k = 0; k < 5; k++) CALL_OK(api->DoStep(c, k * 0.2, 0.2, 0));
    FmuState state = NULL;
    size_t size = 0;
    char *bytes = serialized_state(api, c, &state, &size);
    restore_serialized(api, c, bytes, size);
    /* Every other instance is freed with its state still held by the FMU. */
    if (i % 2 == 0) CALL_OK(api->FreeFMUstate(c, &state));
    CHECK(api->DoStep(c, 1.0, -1.0, 0) == ERROR, "a negative step must be refused");
    api->FreeInstance(c);
}

/* The outputs the DP lives compare. */
static void outputs(const Api *api, Component c, const Refs *r, double v[8]) {
    const ValueReference out[] = {r->energy, r->braking, r->recovered, r->reused, r->friction,
                                  r->losses, r->discharged, r->traction};
    CALL_OK(api->GetReal(c, out, 8, v));
}

/* One DP instance's whole life: mode and cycle set (for odd i, another
 * cycle or mode first, its tables decoded by an output read in
 * initialization mode, then changed, so the instance drops them and decodes
 * the right ones); 30 stages driven; its FMU state serialized and restored
 * in a second instance that was in the fixed mode and so held no tables;
 * both driven 10 more stages, bit for bit alike; the second reset (which
 * drops its tables) and freed, the first freed with a state still held
 * every other time. */
static void dp_life(const Api *api, const char *guid, const Refs *r, const Cycle *cycle,
                    int mode, unsigned long i) {
    char name[64];
    snprintf(name, sizeof name, "%s %s %lu", mode_name(mode), cycle->name, i);
    Component c = instantiate(api, guid, name);
    if (!c) return;
    if (i % 2 == 1) {
        /* The other cycle's schedule: for dpSchedule another cycle, for
         * dpPolicy another mode. */
        set_mode(api, c, r, DP_SCHEDULE, cycle->item == UDDS ? JP1015 : UDDS);
        CALL_OK(api->SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
        CALL_OK(api->EnterInitializationMode(c));
        double energy;
        CALL_OK(api->GetReal(c, &r->energy, 1, &energy));
        set_mode(api, c, r, mode, cycle->item);
        CALL_OK(api->ExitInitializationMode(c));
    } else {
        set_mode(api, c, r, mode, cycle->item);
        initialize(api, c);
    }
    run_stages(api, c, r, cycle, 0, 30, 1);

    FmuState state = NULL;
    size_t size = 0;
    char *bytes = serialized_state(api, c, &state, &size);
    Component twin = initialized_in(api, guid, "twin", r, FIXED, UDDS);
    if (twin) {
        run_stages(api, twin, r, cycle, 0, 5, 1);
        restore_serialized(api, twin, bytes, size);
    } else {
        free(bytes);
    }
    run_stages(api, c, r, cycle, 30, 40, 1);
    if (twin) {
        run_stages(api, twin, r, cycle, 30, 40, 1);
        double a[8], b[8];
        outputs(api, c, r, a);
        outputs(api, twin, r, b);
        CHECK(memcmp(a, b, sizeof a) == 0, "%s: the restored state does not continue bit for bit",
              name);
        CALL_OK(api->Reset(twin));
        api->FreeInstance(twin);
    }
    if (i % 2 == 0) CALL_OK(api->FreeFMUstate(c, &state));
    CALL_OK(api->Terminate(c));
    api->FreeInstance(c);
}

/* ---- a master that adds its step sizes ---- */

/* Sets the inputs of stage `k` of `cycle` (in the external mode with the
 * commands of a vehicle controller of its own: changing displacements, the
 * clutch open one stage in five, both ratios). */
static void set_stage_inputs(const Api *api, Component c, const Refs *r, const Cycle *cycle,
                             size_t k, int mode) {
    if (k >= cycle->n) k = cycle->n - 1;
    const ValueReference vrs[4] = {r->speed, r->torque, r->displacement_command,
                                   r->ratio_command};
    const double values[4] = {cycle->stages[k].speed_mps, cycle->stages[k].torque_nm,
                              mode == EXTERNAL ? 0.01e-3 * (double)(k % 5) : 0.0,
                              mode == EXTERNAL && k % 7 >= 4 ? 5.0 : 2.5};
    CALL_OK(api->SetReal(c, vrs, 4, values));
}

/* One step of at most `h` from the master's time `*t` (added to it), ending
 * no later than `stop`, with the inputs of the stage its midpoint lies in;
 * the status of fmi2DoStep. */
static Status master_step(const Api *api, Component c, const Refs *r, const Cycle *cycle,
                          int mode, double *t, double h, double stop) {
    double step = stop - *t < h ? stop - *t : h;
    set_stage_inputs(api, c, r, cycle, (size_t)floor(*t + 0.5 * step), mode);
    Status st = api->DoStep(c, *t, step, 1);
    *t += step;
    return st;
}

/* `steps` steps of `h` summed by the master, then the residual step to the
 * stop time steps * h; every step must be fmi2OK and the FMU end on the stop
 * time. */
static void accumulate(const Api *api, const char *guid, const Refs *r, const Cycle *cycle,
                       int mode, double h, unsigned long steps) {
    const double stop = (double)steps * h;
    Component c = instantiate(api, guid, "accumulating");
    if (!c) return;
    set_mode(api, c, r, mode, cycle->item);
    CALL_OK(api->SetupExperiment(c, 0, 0.0, 0.0, 1, stop));
    CALL_OK(api->EnterInitializationMode(c));
    CALL_OK(api->ExitInitializationMode(c));
    double t = 0.0;
    unsigned long not_ok = 0, done = 0;
    for (; done < steps; done++) {
        if (master_step(api, c, r, cycle, mode, &t, h, INFINITY) != OK) not_ok++;
    }
    double residual = stop - t;
    if (t < stop) {
        if (master_step(api, c, r, cycle, mode, &t, h, stop) != OK) not_ok++;
        done++;
    }
    double end = NAN;
    CALL_OK(api->GetRealStatus(c, 2 /* fmi2LastSuccessfulTime */, &end));
    CHECK(not_ok == 0, "%s on %s, %lu x %g s summed: %lu steps not fmi2OK", mode_name(mode),
          cycle->name, steps, h, not_ok);
    CHECK(end == stop, "%s on %s: the FMU ends at %.17g s, not at the stop time %g s",
          mode_name(mode), cycle->name, end, stop);
    printf("host: %s on %s: %lu x %g s summed (residual %.3g s) then %lu steps, all fmi2OK; "
           "fmi2LastSuccessfulTime %.17g s\n",
           mode_name(mode), cycle->name, steps, h, residual, done, end);
    CALL_OK(api->Terminate(c));
    api->FreeInstance(c);
}

/* The master with 0.1 s steps in `mode` up to `cut` s (inside a stage),
 * where its FMU state moves to a second instance through its serialized
 * bytes; both continue 100 s and must agree bit for bit. Then the first,
 * driven off-time into fmi2Error, is reset and runs again from the start. */
static void cut_inside_a_stage(const Api *api, const char *guid, const Refs *r,
                               const Cycle *cycle, int mode, double cut) {
    Component c = initialized_in(api, guid, "cut", r, mode, cycle->item);
    Component twin = initialized_in(api, guid, "twin", r, FIXED, UDDS);
    if (!c || !twin) return;
    double t = 0.0;
    while (t < cut - 0.05) CALL_OK(master_step(api, c, r, cycle, mode, &t, 0.1, INFINITY));
    FmuState state = NULL;
    size_t size = 0;
    char *bytes = serialized_state(api, c, &state, &size);
    restore_serialized(api, twin, bytes, size);
    CALL_OK(api->FreeFMUstate(c, &state));
    double t_twin = t;
    for (int k = 0; k < 1000; k++) {
        CALL_OK(master_step(api, c, r, cycle, mode, &t, 0.1, INFINITY));
        CALL_OK(master_step(api, twin, r, cycle, mode, &t_twin, 0.1, INFINITY));
    }
    double a[8], b[8];
    outputs(api, c, r, a);
    outputs(api, twin, r, b);
    CHECK(memcmp(a, b, sizeof a) == 0,
          "%s on %s: the state cut at %g s does not continue bit for bit", mode_name(mode),
          cycle->name, cut);
    api->FreeInstance(twin);

    CHECK(api->DoStep(c, t + 3.0, 0.1, 1) == ERROR, "an off-time step must be refused");
    CHECK(api->DoStep(c, t, 0.1, 1) == ERROR, "the error state allows no step");
    CALL_OK(api->Reset(c));
    set_mode(api, c, r, mode, cycle->item);
    initialize(api, c);
    t = 0.0;
    for (int k = 0; k < 100; k++) CALL_OK(master_step(api, c, r, cycle, mode, &t, 0.1, INFINITY));
    printf("host: %s on %s: the FMU state cut at %g s continues bit for bit in a second "
           "instance; fmi2Reset after fmi2Error starts over\n",
           mode_name(mode), cycle->name, cut);
    api->FreeInstance(c);
}

/* The DP lives, turn about: dpSchedule on UDDS, dpSchedule on JP 10-15,
 * dpPolicy on JP 10-15. */
static void dp_lives(const Api *api, const char *guid, const Refs *r, const Cycle cycles[2],
                     unsigned long from, unsigned long to) {
    for (unsigned long i = from; i < to; i++) {
        switch (i % 3) {
        case 0: dp_life(api, guid, r, &cycles[0], DP_SCHEDULE, i); break;
        case 1: dp_life(api, guid, r, &cycles[1], DP_SCHEDULE, i); break;
        default: dp_life(api, guid, r, &cycles[1], DP_POLICY, i); break;
        }
    }
}

static long resident_kib(void) {
    long pages_total = 0, pages_resident = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    if (fscanf(f, "%ld %ld", &pages_total, &pages_resident) != 2) pages_resident = -1;
    fclose(f);
    return pages_resident * (sysconf(_SC_PAGESIZE) / 1024);
}

/* Prints the resident set after the `warm_up` first and after all `total`
 * cycles of `cycles_of`; with `check`, fails when it grew by more than
 * `limit_kib` in between. */
static void report_growth(const char *cycles_of, unsigned long warm_up, long before_kib,
                          unsigned long total, long after_kib, int check, long limit_kib) {
    long growth_kib = after_kib - before_kib;
    printf("host: %lu %s; resident set %ld KiB after %lu, %ld KiB after %lu (growth %ld KiB)\n",
           total, cycles_of, before_kib, warm_up, after_kib, total, growth_kib);
    if (check) {
        CHECK(growth_kib <= limit_kib, "resident set grew by %ld KiB over the %s", growth_kib,
              cycles_of);
    }
}

/* Whether `path` is still mapped in the process (a dlclose that left it
 * loaded would keep its statics alive and hide what an unload loses). */
static int still_loaded(const char *path) {
    void *handle = dlopen(path, RTLD_NOW | RTLD_NOLOAD);
    if (!handle) return 0;
    dlclose(handle);
    return 1;
}

static size_t read_cycle(const char *dir, const char *name, Stage **stages) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s.csv", dir, name);
    return read_stages(path, stages);
}

int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr,
                "usage: %s LIBRARY GUID CYCLE_DIR CYCLES [--no-rss] [--dp-cycles N] "
                "[--reloads N] [--long-steps N] [MODEL_DESCRIPTION]\n",
                argv[0]);
        return 2;
    }
    const char *library = argv[1], *guid = argv[2], *cycle_dir = argv[3];
    unsigned long cycles = strtoul(argv[4], NULL, 10);
    unsigned long dp_cycles = 30, reloads = 5, long_steps = 100000;
    int check_rss = 1;
    const char *description_path = "modelDescription/modelDescription.xml";
    for (int i = 5; i < argc; i++) {
        if (strcmp(argv[i], "--no-rss") == 0)
            check_rss = 0;
        else if (strcmp(argv[i], "--dp-cycles") == 0 && i + 1 < argc)
            dp_cycles = strtoul(argv[++i], NULL, 10);
        else if (strcmp(argv[i], "--reloads") == 0 && i + 1 < argc)
            reloads = strtoul(argv[++i], NULL, 10);
        else if (strcmp(argv[i], "--long-steps") == 0 && i + 1 < argc)
            long_steps = strtoul(argv[++i], NULL, 10);
        else
            description_path = argv[i];
    }
    char *description = read_file(description_path);
    if (!description) {
        fprintf(stderr, "host: cannot read %s\n", description_path);
        return 2;
    }
    Refs r = {
        vr_of(description, "vehicle.speed"),      vr_of(description, "vehicle.torqueDemand"),
        vr_of(description, "accumulator.energy"), vr_of(description, "energy.braking"),
        vr_of(description, "energy.recovered"),   vr_of(description, "energy.reused"),
        vr_of(description, "energy.friction"),    vr_of(description, "energy.losses"),
        vr_of(description, "energy.discharged"),  vr_of(description, "energy.traction"),
        vr_of(description, "control.mode"),       vr_of(description, "control.cycle"),
        vr_of(description, "control.displacementCommand"),
        vr_of(description, "control.ratioCommand"),
    };
    free(description);

    Stage *udds = NULL, *jp1015 = NULL;
    size_t n_udds = read_cycle(cycle_dir, "udds", &udds);
    size_t n_jp1015 = read_cycle(cycle_dir, "jp1015", &jp1015);
    if (n_udds == 0 || n_jp1015 == 0) return 2;
    const Cycle drive[2] = {{"udds", udds, n_udds, UDDS}, {"jp1015", jp1015, n_jp1015, JP1015}};

    Api api;
    if (!load(&api, library)) return 1;
    CHECK(strcmp(api.GetVersion(), "2.0") == 0, "fmi2GetVersion");
    drive_cycle(&api, guid, &r, &drive[0], FIXED, 10);
    for (int k = 0; k < 2; k++) {
        drive_cycle(&api, guid, &r, &drive[k], DP_SCHEDULE, 1);
        drive_cycle(&api, guid, &r, &drive[k], DP_POLICY, 1);
    }

    /* Every mode, with the cycle it runs on (10^5 x 0.01 s is 1000 s, past
     * the end of JP 10-15: UDDS for all). */
    const struct {
        int mode;
        const Cycle *cycle;
    } modes[5] = {{FIXED, &drive[0]},
                  {DP_SCHEDULE, &drive[0]},
                  {DP_SCHEDULE, &drive[1]},
                  {DP_POLICY, &drive[1]},
                  {EXTERNAL, &drive[0]}};
    for (int m = 0; m < 5; m++) {
        accumulate(&api, guid, &r, modes[m].cycle, modes[m].mode, 0.1, 3000);
        if (modes[m].mode != DP_SCHEDULE || modes[m].cycle == &drive[0])
            accumulate(&api, guid, &r, &drive[0], modes[m].mode, 0.01, long_steps);
        cut_inside_a_stage(&api, guid, &r, modes[m].cycle, modes[m].mode, 200.3);
    }

    /* Warm up (allocator pools), then measure. */
    unsigned long warm_up = cycles / 10;
    for (unsigned long i = 0; i < warm_up; i++) life(&api, guid, &r, i);
    long before_kib = resident_kib();
    for (unsigned long i = warm_up; i < cycles; i++) life(&api, guid, &r, i);
    long after_kib = resident_kib();
    /* 10 000 leaked instances of even 100 bytes would be ~1 MiB. */
    report_growth("instantiate/free cycles", warm_up, before_kib, cycles, after_kib, check_rss,
                  256);

    /* The DP modes: every instance decodes ~1-2 MB of tables and frees them. */
    unsigned long dp_warm_up = dp_cycles < 3 ? dp_cycles : 3;
    dp_lives(&api, guid, &r, drive, 0, dp_warm_up);
    before_kib = resident_kib();
    dp_lives(&api, guid, &r, drive, dp_warm_up, dp_cycles);
    after_kib = resident_kib();
    /* A table kept per instance would be 0.9 MiB or more each time. */
    report_growth("DP instantiate/step/free cycles (dpSchedule udds, dpSchedule jp1015, dpPolicy)",
                  dp_warm_up, before_kib, dp_cycles, after_kib, check_rss, 512);
    CHECK(live_allocations == 0, "%ld blocks from allocateMemory not freed", live_allocations);

    /* Unload and load again, as importers that close an FMU do; each load
     * uses every mode. */
    for (unsigned long round = 0; round < reloads; round++) {
        CHECK(dlclose(api.library) == 0, "dlclose: %s", dlerror());
        CHECK(!still_loaded(library), "the library stayed loaded after dlclose");
        if (!load(&api, library)) return 1;
        life(&api, guid, &r, round);
        dp_lives(&api, guid, &r, drive, round * 3, round * 3 + 3);
    }
    CHECK(dlclose(api.library) == 0, "dlclose: %s", dlerror());
    CHECK(!still_loaded(library), "the library stayed loaded after the last dlclose");
    printf("host: %lu unload/reload rounds, each running fixed, dpSchedule (both cycles) and "
           "dpPolicy instances\n",
           reloads);
    free(udds);
    free(jp1015);
    printf("host: %lu log lines (%lu errors, all expected); %s\n", log_lines, error_lines,
           failures ? "FAILED" : "ok");
    return failures ? 1 : 0;
}
