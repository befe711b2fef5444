/* A small co-simulation FMU for the test suite, FMI 2.0 (default) or FMI 3.0 (-DFMI3): a rotor
 * whose thrust follows fraction x weight through a first-order lag of time constant tau,
 *     dT/dt = (T_target - T) / tau,  T_target = fraction * weight,
 * integrated exactly over each doStep; torque = 0.02 m x thrust. doStep fails once the step
 * would pass fail_at [s]. Its state can be saved and serialised. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#ifdef FMI3
#include "fmi3Functions.h"
#else
#include "fmi2Functions.h"
#endif

enum { VR_WEIGHT, VR_HUB, VR_THRUST, VR_TAU, VR_FRACTION, VR_FAIL_AT, VR_TORQUE, NVR };

typedef struct { double v[NVR]; double time; } State;
typedef struct { State s; } Instance;

static double target(const State *s) { return s->v[VR_FRACTION] * s->v[VR_WEIGHT]; }
static void outputs(State *s) { s->v[VR_TORQUE] = 0.02 * s->v[VR_THRUST]; }

/* the model, apart from either API: 0 = ok */
static Instance *model_new(void) {
    Instance *m = calloc(1, sizeof(Instance));
    m->s.v[VR_TAU] = 0.05; m->s.v[VR_FRACTION] = 2.0 / 3.0; m->s.v[VR_FAIL_AT] = 1e30;
    return m;
}
static int model_init_done(State *s) {
    if (!(s->v[VR_TAU] > 0)) return 1;
    s->v[VR_THRUST] = target(s); outputs(s); return 0;
}
static int model_get(State *s, const unsigned *vr, size_t n, double *value) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= NVR) return 1; value[i] = s->v[vr[i]]; }
    return 0;
}
static int model_set(State *s, const unsigned *vr, size_t n, const double *value) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NVR || vr[i] == VR_THRUST || vr[i] == VR_TORQUE) return 1;
        s->v[vr[i]] = value[i];
    }
    return 0;
}
static int model_step(State *s, double t, double h) {
    if (t + h > s->v[VR_FAIL_AT]) return 1;
    double T = target(s);
    s->v[VR_THRUST] = T + (s->v[VR_THRUST] - T) * exp(-h / s->v[VR_TAU]);
    outputs(s);
    s->time = t + h;
    return 0;
}
static State *state_copy(const State *from, void *into) {
    State *copy = into ? (State *)into : malloc(sizeof(State));
    *copy = *from; return copy;
}

#ifndef FMI3

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean log) {
    return type == fmi2CoSimulation ? model_new() : NULL;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real stop) {
    ((Instance *)c)->s.time = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return model_init_done(&((Instance *)c)->s) ? fmi2Error : fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    return model_get(&((Instance *)c)->s, vr, n, value) ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    return model_set(&((Instance *)c)->s, vr, n, value) ? fmi2Error : fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    return model_step(&((Instance *)c)->s, t, h) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    *st = state_copy(&((Instance *)c)->s, *st); return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { ((Instance *)c)->s = *(State *)st; return fmi2OK; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { free(*st); *st = NULL; return fmi2OK; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *size) { *size = sizeof(State); return fmi2OK; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte out[], size_t size) {
    if (size < sizeof(State)) return fmi2Error;
    memcpy(out, st, sizeof(State)); return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size, fmi2FMUstate *st) {
    if (size != sizeof(State)) return fmi2Error;
    *st = state_copy((const State *)in, NULL); return fmi2OK;
}

/* what a co-simulation FMU must export but this one does not use */
#define UNUSED(name, ...) fmi2Status name(fmi2Component c, __VA_ARGS__) { return fmi2Error; }
UNUSED(fmi2GetInteger, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
UNUSED(fmi2GetBoolean, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
UNUSED(fmi2GetString, const fmi2ValueReference vr[], size_t n, fmi2String v[])
UNUSED(fmi2SetInteger, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
UNUSED(fmi2SetBoolean, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
UNUSED(fmi2SetString, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
UNUSED(fmi2GetDirectionalDerivative, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[],
       size_t nk, const fmi2Real dk[], fmi2Real du[])
UNUSED(fmi2SetRealInputDerivatives, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[])
UNUSED(fmi2GetRealOutputDerivatives, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[])
UNUSED(fmi2GetStatus, const fmi2StatusKind k, fmi2Status *v)
UNUSED(fmi2GetRealStatus, const fmi2StatusKind k, fmi2Real *v)
UNUSED(fmi2GetIntegerStatus, const fmi2StatusKind k, fmi2Integer *v)
UNUSED(fmi2GetBooleanStatus, const fmi2StatusKind k, fmi2Boolean *v)
UNUSED(fmi2GetStringStatus, const fmi2StatusKind k, fmi2String *v)
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }

#else  /* FMI 3.0: what fmpy calls for a co-simulation run with saved states */

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res,
    fmi3Boolean visible, fmi3Boolean log, fmi3Boolean eventMode, fmi3Boolean earlyReturn,
    const fmi3ValueReference req[], size_t nreq, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback update) {
    return model_new();
}
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol,
                                       fmi3Float64 t0, fmi3Boolean stopDef, fmi3Float64 stop) {
    ((Instance *)c)->s.time = t0; return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    return model_init_done(&((Instance *)c)->s) ? fmi3Error : fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    return model_get(&((Instance *)c)->s, vr, n, v) ? fmi3Error : fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    return model_set(&((Instance *)c)->s, vr, n, v) ? fmi3Error : fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet,
                      fmi3Boolean *event, fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    *event = fmi3False; *terminate = fmi3False; *early = fmi3False;
    int bad = model_step(&((Instance *)c)->s, t, h);
    *last = bad ? t : t + h;
    return bad ? fmi3Error : fmi3OK;
}
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *st) { *st = state_copy(&((Instance *)c)->s, *st); return fmi3OK; }
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState st) { ((Instance *)c)->s = *(State *)st; return fmi3OK; }
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *st) { free(*st); *st = NULL; return fmi3OK; }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState st, size_t *size) { *size = sizeof(State); return fmi3OK; }
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState st, fmi3Byte out[], size_t size) {
    if (size < sizeof(State)) return fmi3Error;
    memcpy(out, st, sizeof(State)); return fmi3OK;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte in[], size_t size, fmi3FMUState *st) {
    if (size != sizeof(State)) return fmi3Error;
    *st = state_copy((const State *)in, NULL); return fmi3OK;
}
#endif
