/* A small FMI 2.0 co-simulation FMU for the test suite: a rotor whose thrust follows
 * fraction x weight through a first-order lag of time constant tau,
 *     dT/dt = (T_target - T) / tau,  T_target = fraction * weight,
 * integrated exactly over each doStep; torque = 0.02 m x thrust. doStep fails (fmi2Error)
 * once the step would pass fail_at [s]. Its state can be saved and serialised. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { VR_WEIGHT, VR_HUB, VR_THRUST, VR_TAU, VR_FRACTION, VR_FAIL_AT, VR_TORQUE, NVR };

typedef struct { double v[NVR]; double time; } State;
typedef struct { State s; fmi2CallbackFunctions cb; } Instance;

static double target(const State *s) { return s->v[VR_FRACTION] * s->v[VR_WEIGHT]; }
static void outputs(State *s) { s->v[VR_TORQUE] = 0.02 * s->v[VR_THRUST]; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean log) {
    if (type != fmi2CoSimulation) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    m->s.v[VR_TAU] = 0.05; m->s.v[VR_FRACTION] = 2.0 / 3.0; m->s.v[VR_FAIL_AT] = 1e30;
    if (cb) m->cb = *cb;
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real stop) {
    ((Instance *)c)->s.time = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    State *s = &((Instance *)c)->s;
    if (!(s->v[VR_TAU] > 0)) return fmi2Error;
    s->v[VR_THRUST] = target(s); outputs(s); return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    State *s = &((Instance *)c)->s;
    for (size_t i = 0; i < n; i++) { if (vr[i] >= NVR) return fmi2Error; value[i] = s->v[vr[i]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    State *s = &((Instance *)c)->s;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NVR || vr[i] == VR_THRUST || vr[i] == VR_TORQUE) return fmi2Error;
        s->v[vr[i]] = value[i];
    }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    State *s = &((Instance *)c)->s;
    if (t + h > s->v[VR_FAIL_AT]) return fmi2Error;
    double T = target(s);
    s->v[VR_THRUST] = T + (s->v[VR_THRUST] - T) * exp(-h / s->v[VR_TAU]);
    outputs(s);
    s->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    State *copy = *st ? (State *)*st : malloc(sizeof(State));
    *copy = ((Instance *)c)->s; *st = copy; return fmi2OK;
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
    State *copy = malloc(sizeof(State)); memcpy(copy, in, sizeof(State)); *st = copy; return fmi2OK;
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
