"""A rotor (or flight) model in an FMU: `model = "fmu:PATH"` runs an FMI 2.0 or 3.0
co-simulation FMU with fmpy, one doStep per coupling step.

The scene maps the body state onto the FMU's inputs and its outputs onto the wrench:

    [rotor]
    model = "fmu:rotor_lag.fmu"                      # relative to the scene file
    inputs = { weight = "W", hub_height = "h" }      # ours = the FMU's input variable
    outputs = { thrust = "T" }                        # or torque, or force = [3], moment = [3]
    start = { tau = 0.05 }                            # the FMU's parameters, set before init

Everything is checked against the FMU's modelDescription.xml when the scene is read (a
missing variable, one of the wrong causality or type is named). The master algorithm is the
usual zero-order hold: at coupling time t_k the FMU steps from t_{k-1} to t_k with the inputs
of state k-1, then takes state k's inputs, and its outputs (with any direct feedthrough of
those inputs) give the wrench of step k. Checkpoints save the FMU's own serialised state
(canGetAndSetFMUstate and canSerializeFMUstate); an FMU without it needs checkpoints off ([checkpoint] every_minutes = 0
and every_steps = 0): the run says so at its start.
"""
import math
import shutil
import weakref
from pathlib import Path

import numpy as np

from .interface import state_arrays

# What the body and its environment offer an FMU's inputs (SI units, radians).
QUANTITIES = {
    "time": "simulation time [s]", "hub_height": "hub above the water [m]",
    "weight": "body weight m g [N]", "rho_air": "air density [kg/m^3]",
    "x": "CG x [m]", "y": "CG y [m]", "z": "CG z [m]",
    "vx": "CG velocity x [m/s]", "vy": "CG velocity y [m/s]", "vz": "CG velocity z [m/s]",
    "u": "velocity along body x [m/s]", "v": "velocity along body y [m/s]",
    "w": "velocity along body z [m/s]",
    "p": "body rate about body x [rad/s]", "q": "body rate about body y [rad/s]",
    "r": "body rate about body z [rad/s]",
    "roll": "roll angle (Z-Y-X Euler) [rad]", "pitch": "pitch angle [rad]", "yaw": "yaw angle [rad]",
    "qw": "attitude quaternion w", "qx": "quaternion x", "qy": "quaternion y", "qz": "quaternion z",
    "collective": "flight controller's collective increment [deg] (0 without one)",
    "cyclic_long": "controller's longitudinal cyclic [deg]", "cyclic_lat": "controller's lateral cyclic [deg]",
    "in_contact": "1 once the fuselage has touched the water, else 0",
}
CONTROLS = ("collective", "cyclic_long", "cyclic_lat")
OUTPUTS = {"force": 3, "moment": 3, "thrust": 1, "torque": 1}


class FmuError(ValueError):
    """An FMU that cannot be used as the scene asks, or one that failed; names the FMU."""


def _real(var):
    return str(getattr(var, "type", "")) in ("Real", "Float64")


class FmuRotor:
    """params: inputs, outputs, start (tables as above); rotation "ccw" | "cw" (the sense of a
    torque output: its reaction acts on the fuselage about the shaft)."""

    params = {"inputs", "outputs", "start", "rotation"}

    def __init__(self, path):
        self.path = Path(path)
        self.name = f"fmu:{path}"
        self.fmu, self.unzipdir, self.t = None, None, None

    # --- loading and checking ------------------------------------------------------------------
    def initialise(self, params: dict) -> None:
        unknown = set(params) - self.params
        if unknown:
            raise FmuError(f"{self._who()}: unknown parameter(s) {', '.join(sorted(unknown))} "
                           f"(known: {', '.join(sorted(self.params))})")
        if not self.path.is_file():
            raise FmuError(f"{self._who()}: no such file")
        try:
            from fmpy import read_model_description
            md = read_model_description(str(self.path), validate=False)
        except Exception as e:
            raise FmuError(f"{self._who()}: not a readable FMU ({type(e).__name__}: {e})") from None
        if md.fmiVersion not in ("2.0", "3.0"):
            raise FmuError(f"{self._who()}: FMI {md.fmiVersion}; FMI 2.0 or 3.0 is supported")
        if md.coSimulation is None:
            raise FmuError(f"{self._who()}: no CoSimulation interface (a model-exchange-only FMU)")
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.inputs = [(ours, self._var(name, ("input",), f"inputs.{ours}"))
                       for ours, name in self._table(params, "inputs").items()]
        for ours, _ in self.inputs:
            if ours not in QUANTITIES:
                raise FmuError(f"{self._who()}: inputs.{ours}: not a quantity this stack offers "
                               f"(known: {', '.join(QUANTITIES)})")
        outs = self._table(params, "outputs", required=True)
        for key, names in outs.items():
            if key not in OUTPUTS:
                raise FmuError(f"{self._who()}: outputs.{key}: unknown (use force and moment "
                               f"[3 names each, world axes, about the CG] or thrust and torque "
                               f"[along the body's z axis at the hub])")
            names = [names] if isinstance(names, str) else names
            if not isinstance(names, list) or len(names) != OUTPUTS[key]:
                raise FmuError(f"{self._who()}: outputs.{key} must name {OUTPUTS[key]} variable(s)")
        if ("force" in outs) == ("thrust" in outs):
            raise FmuError(f"{self._who()}: outputs needs force (with optional moment) or thrust "
                           f"(with optional torque)")
        if ("moment" in outs and "force" not in outs) or ("torque" in outs and "thrust" not in outs):
            raise FmuError(f"{self._who()}: outputs: moment goes with force, torque with thrust")
        self.outputs = {key: [self._var(n, ("output",), f"outputs.{key}")
                              for n in ([names] if isinstance(names, str) else names)]
                        for key, names in outs.items()}
        self.start = []
        for name, value in self._table(params, "start").items():
            var = self._var(name, ("parameter", "input"), f"start.{name}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise FmuError(f"{self._who()}: start.{name} must be a finite number, got {value!r}")
            self.start.append((var, float(value)))
        self.accepts_controls = any(ours in CONTROLS for ours, _ in self.inputs)
        self.needs_contact = any(ours == "in_contact" for ours, _ in self.inputs)
        rotation = params.get("rotation", "ccw")
        if rotation not in ("ccw", "cw"):
            raise FmuError(f"{self._who()}: rotation must be \"ccw\" or \"cw\", got {rotation!r}")
        self.sense = 1.0 if rotation == "ccw" else -1.0
        cs = md.coSimulation
        self.can_save = bool(getattr(cs, "canGetAndSetFMUstate", False)
                             and getattr(cs, "canSerializeFMUstate", False))

    def _who(self):
        return f"FMU {self.path}"

    def _table(self, params, key, required=False):
        t = params.get(key, {} if not required else None)
        if t is None:
            raise FmuError(f"{self._who()}: parameter {key} is required (a table of variable names)")
        if not isinstance(t, dict):
            raise FmuError(f"{self._who()}: parameter {key} must be a table, got {t!r}")
        return t

    def _var(self, name, causalities, where):
        if not isinstance(name, str):
            raise FmuError(f"{self._who()}: {where}: expected a variable name, got {name!r}")
        var = self.vars.get(name)
        if var is None:
            raise FmuError(f"{self._who()}: {where}: the FMU has no variable {name!r} "
                           f"(its {'/'.join(causalities)}s: {', '.join(self._names(causalities)) or 'none'})")
        if str(var.causality) not in causalities:
            raise FmuError(f"{self._who()}: {where}: variable {name!r} has causality "
                           f"{var.causality}, expected {' or '.join(causalities)}")
        if not _real(var):
            raise FmuError(f"{self._who()}: {where}: variable {name!r} is {var.type}, expected a "
                           f"real (Real / Float64)")
        return var

    def _names(self, causalities):
        return [v.name for v in self.md.modelVariables if str(v.causality) in causalities]

    # --- running -------------------------------------------------------------------------------
    def _start(self, t):
        from fmpy import extract
        from fmpy.simulation import instantiate_fmu
        self.unzipdir = extract(str(self.path))
        self._cleanup = weakref.finalize(self, _free, None, self.unzipdir)
        try:
            fmu = instantiate_fmu(self.unzipdir, self.md, "CoSimulation", require_functions=False)
        except Exception as e:
            raise FmuError(f"{self._who()}: could not be instantiated ({type(e).__name__}: {e})") from None
        self.fmu = fmu
        self._cleanup.detach()
        self._cleanup = weakref.finalize(self, _free, fmu, self.unzipdir)
        self.fmi3 = self.md.fmiVersion == "3.0"
        self._call("initialisation", self._init, t)
        self.t = t

    def _init(self, t):
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=t)
        else:
            self.fmu.setupExperiment(startTime=t)
            self.fmu.enterInitializationMode()
        for var, value in self.start:
            self._set([var.valueReference], [value])

    def _set(self, refs, values):
        (self.fmu.setFloat64 if self.fmi3 else self.fmu.setReal)(refs, values)

    def _get(self, refs):
        return (self.fmu.getFloat64 if self.fmi3 else self.fmu.getReal)(refs)

    def _call(self, what, fn, *args):
        try:
            return fn(*args)
        except FmuError:
            raise
        except Exception as e:
            raise FmuError(f"{self._who()}: {what} failed ({type(e).__name__}: {e})") from None

    def step(self, t, dt, state, env):
        quantities = _quantities(t, state, env) if self.inputs else {}
        refs = [var.valueReference for _, var in self.inputs]
        values = [quantities[ours] for ours, _ in self.inputs]
        if self.fmu is None:
            self._start(t)
            if refs:
                self._call(f"setting the inputs at t = {t:.6g} s", self._set, refs, values)
            self._call("initialisation", self.fmu.exitInitializationMode)
        else:
            if t < self.t - 1e-12:
                raise FmuError(f"{self._who()}: time went back from {self.t:.9g} to {t:.9g} s")
            if t > self.t:  # inputs of the previous state held over the step (zero-order hold)
                self._call(f"doStep from t = {self.t:.6g} s to {t:.6g} s", self._do_step, self.t, t - self.t)
                self.t = t
            if refs:
                self._call(f"setting the inputs at t = {t:.6g} s", self._set, refs, values)
        return self._wrench(t, state, env)

    def _do_step(self, t0, h):
        if self.fmi3:
            _, terminate, _, _ = self.fmu.doStep(t0, h)
            if terminate:
                raise FmuError(f"{self._who()}: asked to terminate in doStep at t = {t0 + h:.6g} s")
        else:
            self.fmu.doStep(currentCommunicationPoint=t0, communicationStepSize=h)

    def _wrench(self, t, state, env):
        out = {key: np.asarray(self._call(f"reading outputs.{key} at t = {t:.6g} s", self._get,
                                          [v.valueReference for v in vs]), float)
               for key, vs in self.outputs.items()}
        if "force" in out:
            return out["force"], out.get("moment", np.zeros(3))
        from rigid_body.rotation import matrix  # numpy: no numba in a rotor's process
        _, q, _, _ = state_arrays(state)
        rot = matrix(np.asarray(q, float))
        shaft = rot[:, 2]
        force = float(out["thrust"][0]) * shaft
        moment = np.cross(rot @ np.asarray(env.hub, float), force)
        if "torque" in out:
            moment = moment - self.sense * float(out["torque"][0]) * shaft
        return force, moment

    # --- checkpoints ---------------------------------------------------------------------------
    def save_state(self):
        if not self.can_save:
            raise FmuError(f"{self._who()}: cannot save its state (canGetAndSetFMUstate and "
                           f"canSerializeFMUstate are not both true)")
        if self.fmu is None:
            return {"started": False}
        get = self.fmu.getFMUState if self.fmi3 else self.fmu.getFMUstate
        ser = self.fmu.serializeFMUState if self.fmi3 else self.fmu.serializeFMUstate
        free = self.fmu.freeFMUState if self.fmi3 else self.fmu.freeFMUstate
        s = self._call("getFMUstate", get)
        try:
            blob = bytes(self._call("serializeFMUstate", ser, s))
        finally:
            free(s)
        return {"started": True, "time": self.t, "fmu_state": np.frombuffer(blob, np.uint8).copy()}

    def restore_state(self, saved):
        if not saved.get("started"):
            return
        t = float(saved["time"])
        if self.fmu is None:
            self._start(t)
            self._call("initialisation", self.fmu.exitInitializationMode)
        blob = bytes(np.asarray(saved["fmu_state"], np.uint8).tobytes())
        if self.fmi3:
            s = self._call("deserializeFMUState", self.fmu.deserializeFMUState, blob)
            self._call("setFMUState", self.fmu.setFMUState, s)
            self.fmu.freeFMUState(s)
        else:
            s = self._call("deSerializeFMUstate", self.fmu.deSerializeFMUstate, blob)
            self._call("setFMUstate", self.fmu.setFMUstate, s)
            self.fmu.freeFMUstate(s)
        self.t = t


def _free(fmu, unzipdir):
    """Terminate and free the instance, remove its extracted files (at exit or when dropped)."""
    if fmu is not None:
        for fn in (fmu.terminate, fmu.freeInstance):
            try:
                fn()
            except Exception:
                pass
    if unzipdir:
        shutil.rmtree(unzipdir, ignore_errors=True)


def _quantities(t, state, env) -> dict:
    """The values QUANTITIES names, at this state."""
    from rigid_body.rotation import matrix  # numpy: no numba in a rotor's process
    x, q, v, w = (np.asarray(a, float) for a in state_arrays(state))
    rot = matrix(q)
    vb, wb = rot.T @ v, rot.T @ w
    roll = math.atan2(rot[2, 1], rot[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, rot[2, 0])))
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    c = env.controls or {}
    return {**{k: float(c.get(k, 0.0)) for k in CONTROLS},
            "in_contact": 0.0 if env.contact_time is None else 1.0,
            "time": float(t), "hub_height": float(env.hub_height), "weight": float(env.weight),
            "rho_air": float(env.rho_air), "x": x[0], "y": x[1], "z": x[2],
            "vx": v[0], "vy": v[1], "vz": v[2], "u": vb[0], "v": vb[1], "w": vb[2],
            "p": wb[0], "q": wb[1], "r": wb[2], "roll": roll, "pitch": pitch, "yaw": yaw,
            "qw": q[0], "qx": q[1], "qy": q[2], "qz": q[3]}
