"""The scene's rotor as a wrench function of (t, body state, water level), the same in-process,
in the rotor service and in replay; and where the rotor looks for the water under its hub."""
import numpy as np

from rigid_body.rotation import matrix  # numpy: the rotor's process compiles nothing


def rotor_of(scene, body):
    """The scene's rotor as a callable (t, state, water_level=None, fluid_force=None) -> (force,
    moment) [world], or None. Without a measured level the hub height is taken above the
    still-water level; fluid_force is the water's force on the body of the step before (what
    tells the contact; None: the geometry tells it).
    With a [controller], the controller flies the model; `wrench.model` is then the Flight that
    holds both (what checkpoints save), `wrench.last` the RotorState of the latest call."""
    if scene.rotor is None:
        return None
    from rotor import make_model
    g = float(np.linalg.norm(scene.sph.gravity))
    model = make_model(scene.rotor.model, scene.rotor.param_dict)
    flight = Flight(scene, body, model, g)
    water = scene.sph.still_water_level

    def wrench(t, state, water_level=None, fluid_force=None):
        return flight(t, state, water if water_level is None else water_level, fluid_force)
    wrench.model = flight if flight.controller is not None or flight.watches_contact else model
    wrench.flight = flight
    return wrench


CONTACT_FORCE = 0.01  # the water touches the fuselage when its force passes 1 % of the weight


class Flight:
    """The rotor model and what flies it: the flight controller (optional) and the watch for the
    fuselage's first contact with the water, which freezes the controller and starts a
    `t_start = "contact"` spool-down. Contact: the water's force on the body (of the step
    before; zero in the air) passes CONTACT_FORCE x its weight; without fluid forces (a flight
    in the air), the lowest point of the body (mesh vertices or box corners) at the level under
    the hub. One object the rotor service steps, saves and restores."""

    def __init__(self, scene, body, model, g):
        from rotor import Environment
        self.model, self.name = model, scene.rotor.model
        self.weight = body.props.mass * g
        self.hub = np.asarray(scene.rotor.hub, float)
        air = scene.airframe  # the air the fuselage flies in is the rotor's too
        self.wind = np.asarray(air.wind if air else (0.0, 0.0, 0.0), float)
        self.env0 = Environment(hub_height=0.0, weight=self.weight, hub=tuple(self.hub),
                                **({"wind": tuple(air.wind), "rho_air": air.rho_air} if air else {}))
        self.points = contact_points(scene.bodies[0].shape)
        self.airframe = scene.airframe
        self.contact_time = None
        self.controller = None
        if scene.controller is not None:
            from rotor.controller import Controller
            self.controller = Controller()  # its axes are the rotor's and airframe's (parse_flight)
            self.controller.initialise(scene.controller.param_dict)
        self.watches_contact = (self.controller is not None or getattr(model, "needs_contact", False)
                                or scene.rotor.param_dict.get("t_start") == "contact")
        self.last = None

    def environment(self, hub_height, controls=None):
        import dataclasses
        return dataclasses.replace(self.env0, hub_height=hub_height, controls=controls,
                                   contact_time=self.contact_time)

    def __call__(self, t, state, level, fluid_force=None):
        from rotor import state_arrays
        x, q, v, w = state_arrays(state)
        rot = matrix(q)
        hub_z = x[2] + (rot @ self.hub)[2]
        if self.contact_time is None and self.watches_contact:
            if fluid_force is not None:
                touched = float(np.linalg.norm(fluid_force)) > CONTACT_FORCE * self.weight
            else:
                touched = float((x[2] + (rot @ self.points)[2]).min()) <= level
            if touched:
                self.contact_time = float(t)
        controls = None
        if self.controller is not None:
            if self.controller.integral is None:
                self.controller.start(state, self.trim(t, state, hub_z - level) if self.controller.trim
                                      else (0.0, 0.0, 0.0))
            controls = self.controller.controls(t, state, contact=self.contact_time is not None)
        env = self.environment(hub_z - level, controls)
        force, moment = checked_step(self.model, self.name, t, state, env)
        self.last = self._report(t, state, env, force, v, w, rot)
        return force, moment

    def _report(self, t, state, env, force, v, w, rot):
        c = env.controls or {}
        out = {"thrust": float(np.linalg.norm(force)), "torque": 0.0, "omega": 0.0, "power": 0.0}
        e = getattr(self.model, "last_evaluation", None)  # what the step just computed
        if e is not None:
            out.update(thrust=e["thrust"], torque=e["torque"], omega=e["omega"], power=e["power"])
        hub_v = v + np.cross(w, rot @ self.hub) - self.wind  # through the air
        return dict(out, collective=c.get("collective", 0.0), cyclic_long=c.get("cyclic_long", 0.0),
                    cyclic_lat=c.get("cyclic_lat", 0.0), hub_height=float(env.hub_height),
                    airspeed=float(np.linalg.norm(hub_v)), in_contact=self.contact_time is not None)

    def trim(self, t, state, hub_height):
        """Controls (collective, cyclic_long, cyclic_lat increments [deg]) that zero the vertical
        force (rotor + airframe + weight: a steady descent) and the pitching and rolling moments
        about the CG at this state; horizontal balance is not asked (speed may drift)."""
        from scipy.optimize import fsolve
        from rotor import state_arrays
        _, q, _, _ = state_arrays(state)
        ctl = self.controller
        if hasattr(self.model, "save_state"):  # trimming steps the model: it must not remember
            from rotor import RotorModelError
            raise RotorModelError(f"controller: the trim at the start steps the rotor model, and "
                                  f"{self.name!r} keeps state between steps; set controller.trim = "
                                  f"false (the integrators then start at zero)")
        rot = matrix(q)
        fwd, up = rot @ np.asarray(ctl.forward, float), rot @ np.asarray(ctl.up, float)
        right = np.cross(fwd, up) / np.linalg.norm(np.cross(fwd, up))
        fwd = fwd / np.linalg.norm(fwd)
        af, am = airframe_loads(self.airframe, state)

        def residual(u):
            env = self.environment(hub_height, dict(zip(("collective", "cyclic_long", "cyclic_lat"), u)))
            f, m = checked_step(self.model, self.name, t, state, env)
            f, m = f + af, m + am
            return [(f[2] - self.weight) / self.weight, float(m @ right) / self.weight,
                    float(m @ fwd) / self.weight]
        u, info, ok, msg = fsolve(residual, [0.0, 0.0, 0.0], full_output=True, xtol=1e-12)
        lim = ctl.limits
        if ok != 1 or abs(u[0]) > lim["collective_range"] or max(abs(u[1]), abs(u[2])) > lim["cyclic_range"]:
            from rotor import RotorModelError
            raise RotorModelError(f"controller: no trim at the start ({msg.strip()}; controls "
                                  f"{np.round(u, 3).tolist()} deg, limits {lim}); check the rotor's "
                                  f"hub, its collective or fraction, or set controller.trim = false")
        return tuple(float(x) for x in u)

    def save_state(self):
        return {"flight": 1, "model": save_rotor(self.model), "contact_time": self.contact_time,
                "controller": self.controller.save_state() if self.controller else None}

    def restore_state(self, s):
        if not isinstance(s, dict) or "flight" not in s:
            raise ValueError("a checkpoint of another rotor set-up (no flight state in it)")
        self.contact_time = s["contact_time"]
        restore_rotor(self.model, s["model"], self.name)
        if self.controller is not None and s["controller"] is not None:
            self.controller.restore_state(s["controller"])


def contact_points(shape) -> np.ndarray:
    """(3, M) body-axis points whose lowest decides the fuselage's contact with the water: a
    mesh's vertices, else its bounding box's corners (2D shapes on the y = 0 plane)."""
    vertices = getattr(shape, "vertices", None)  # a mesh's (numpy: no trimesh to import)
    if vertices is not None:
        return np.asarray(vertices, float).T
    c = shape.corners()
    return c if c.shape[0] == 3 else np.stack([c[0], np.zeros(c.shape[1]), c[1]])


def airframe_loads(airframe, state):
    """(force, moment) [world] of the scene's [airframe] on a body state (zeros without one)."""
    if airframe is None:
        return np.zeros(3), np.zeros(3)
    from rigid_body.aero import fuselage_loads
    from rotor import state_arrays
    x, q, v, w = state_arrays(state)
    a = airframe
    return fuselage_loads(x, q, v, w, a.drag_area, a.lift_slope_area, a.center, a.forward, a.up,
                          a.wind, a.rho_air)


def save_rotor(model):
    """The model's memory for a checkpoint (None for a stateless model: no save_state)."""
    save = getattr(model, "save_state", None)
    return None if save is None else save()


def check_rotor_state(model, name: str) -> None:
    """A model's save_state() must give what a checkpoint can hold (JSON, numpy arrays):
    said at the start of a run, not at its first checkpoint minutes later."""
    from rotor import RotorModelError
    from .checkpoint import _encode
    import json
    try:
        json.dumps(save_rotor(model), default=_encode)
    except (TypeError, ValueError) as e:
        raise RotorModelError(f"rotor model {name!r}: save_state() returned what a checkpoint "
                              f"cannot hold ({e}); return numbers, strings, lists, dicts or numpy "
                              f"arrays, or turn checkpoints off ([checkpoint] every_minutes = 0)") from None


def restore_rotor(model, state, name: str) -> None:
    """Give a model back its saved memory; a saved memory the model cannot take is an error."""
    if state is None:
        return
    restore = getattr(model, "restore_state", None)
    if restore is None:
        from rotor import RotorModelError
        raise RotorModelError(f"rotor model {name!r} has saved state in the checkpoint but no "
                              f"restore_state()")
    restore(state)


def checked_step(model, name: str, t: float, state, env):
    """model.step, with a plugin's exception or a result that is not two finite 3-vectors
    reported as a RotorModelError naming the model and the time (never blamed on the fluid)."""
    from rotor import RotorModelError
    try:
        out = model.step(t, 0.0, state, env)
    except Exception as e:
        raise RotorModelError(f"rotor model {name!r} failed at t = {t:.6g} s: "
                              f"{type(e).__name__}: {e}") from None
    try:
        force, moment = (np.asarray(v, float).reshape(3) for v in out)
    except (TypeError, ValueError):
        raise RotorModelError(f"rotor model {name!r} at t = {t:.6g} s returned {out!r}; expected "
                              f"(force, moment), two 3-vectors [N, N m]") from None
    if not (np.all(np.isfinite(force)) and np.all(np.isfinite(moment))):
        raise RotorModelError(f"rotor model {name!r} at t = {t:.6g} s returned a non-finite "
                              f"wrench: force {force.tolist()}, moment {moment.tolist()}")
    return force, moment


def rotor_probe(scene):
    """(hub offset [body axes, 3D], probe radius, body half size [horizontal]) for the water
    level under the rotor: columns within the rotor radius (or the body size), outside the
    body's footprint."""
    cfg = scene.bodies[0]
    half = np.asarray(cfg.size[:-1], float) / 2 + scene.sph.dp
    radius = float(scene.rotor.param_dict.get("radius", 0.0)) or 2.0 * float(max(cfg.size))
    return np.asarray(scene.rotor.hub, float), max(radius, float(half.max()) + 4 * scene.sph.h), half
