"""A main rotor that acts along its shaft: blade-element thrust with Glauert's inflow from the
hub's airspeed, the tip-path plane tilted by cyclic and blowback, the thrust applied at the
hub (so it makes a moment about the CG), the torque reaction about the shaft with its
anti-torque, the Cheeseman-Bennett ground effect with forward speed, and spool-down on top.

The contract (rotor/interface.py) is unchanged: step() returns the world force and the moment
about the CG. This model reads the hub offset (body axes) from the Environment.
"""
import math

import numpy as np

from . import momentum
from .interface import check_params, number, positive, state_arrays
from .models import spool_factor

DEG = math.pi / 180.0


def _unit(model, params, name, default):
    v = params.get(name, default)
    try:
        a = np.asarray(v, float).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"rotor {model}: parameter {name} must be a 3-vector, got {v!r}") from None
    n = float(np.linalg.norm(a))
    if not (np.all(np.isfinite(a)) and n > 0):
        raise ValueError(f"rotor {model}: parameter {name} must be a finite non-zero 3-vector, got {v!r}")
    return a / n


def _vector(model, params, name):
    v = params.get(name)
    try:
        a = np.asarray(v, float).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"rotor {model}: parameter {name} must be a 3-vector [m], got {v!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"rotor {model}: parameter {name} must be finite, got {v!r}")
    return a


class ShaftRotor:
    """params (angles in degrees, lengths in m, body axes):
      radius, omega [rad/s]: rotor radius and speed (required)
      collective: root pitch theta0; or fraction (default 2/3): theta0 trimmed so the thrust in
        hover out of ground effect is that fraction of the weight
      cyclic_long, cyclic_lat: tip-path-plane tilt commanded by cyclic, towards the nose and
        towards the right (starboard) [deg], default 0
      shaft_tilt: shaft tilted forward from body up [deg], default 0; forward, up: the nose and
        the up direction in body axes (default [1, 0, 0], [0, 0, 1])
      solidity, lift_slope [1/rad], cd0, twist [deg] (root to tip): blades (0.08, 5.73, 0.008, -8)
      rotation: "ccw" (seen from above; default) or "cw"
      anti_torque: "ideal" (default: the yaw reaction is cancelled), "tail-rotor" (a force at
        tail_rotor [m] that cancels it about the shaft) or "none" (the reaction acts); during a
        spool-down the engine is off and no torque reaches the fuselage
      z_min_over_R: ground-effect clip (default 0.5); rho_air from the Environment
      tau, torque ("quadratic" | "constant"), t_start: spool-down of Omega as spool-down's;
        t_start = "contact": from when the fuselage first touches the water
    A flight controller's increments (Environment.controls) add to collective and cyclic.
    """

    name = "shaft-rotor"
    accepts_controls = True
    params = {"radius", "omega", "collective", "fraction", "cyclic_long", "cyclic_lat", "shaft_tilt",
              "forward", "up", "solidity", "lift_slope", "cd0", "twist", "rotation", "anti_torque",
              "tail_rotor", "z_min_over_R", "tau", "torque", "t_start"}

    def initialise(self, params: dict) -> None:
        n = self.name
        check_params(n, params, self.params)
        self.radius = positive(n, params, "radius")
        self.omega0 = positive(n, params, "omega")
        if "collective" in params and "fraction" in params:
            raise ValueError(f"rotor {n}: give collective or fraction, not both")
        self.collective = number(n, params, "collective") * DEG if "collective" in params else None
        self.fraction = number(n, params, "fraction", 2.0 / 3.0)
        if not self.fraction >= 0:
            raise ValueError(f"rotor {n}: parameter fraction must be >= 0, got {self.fraction}")
        self.cyclic = (number(n, params, "cyclic_long", 0.0) * DEG, number(n, params, "cyclic_lat", 0.0) * DEG)
        for name, v in zip(("cyclic_long", "cyclic_lat"), self.cyclic):
            if abs(v) >= 30 * DEG:
                raise ValueError(f"rotor {n}: parameter {name} must be within +-30 deg, got {v / DEG:g}")
        tilt = number(n, params, "shaft_tilt", 0.0) * DEG
        if abs(tilt) >= 45 * DEG:
            raise ValueError(f"rotor {n}: parameter shaft_tilt must be within +-45 deg, got {tilt / DEG:g}")
        up = _unit(n, params, "up", (0.0, 0.0, 1.0))
        fwd = _unit(n, params, "forward", (1.0, 0.0, 0.0))
        fwd = fwd - (fwd @ up) * up
        if np.linalg.norm(fwd) < 1e-6:
            raise ValueError(f"rotor {n}: parameters forward and up must not be parallel")
        fwd /= np.linalg.norm(fwd)
        self.shaft = math.cos(tilt) * up + math.sin(tilt) * fwd        # body axes
        self.forward = -math.sin(tilt) * up + math.cos(tilt) * fwd     # in the disk plane
        self.right = np.cross(self.forward, self.shaft)
        self.sigma = positive(n, params, "solidity", 0.08)
        self.lift_slope = positive(n, params, "lift_slope", 5.73)
        self.cd0 = number(n, params, "cd0", 0.008)
        if self.cd0 < 0:
            raise ValueError(f"rotor {n}: parameter cd0 must be >= 0, got {self.cd0}")
        self.twist = number(n, params, "twist", -8.0) * DEG
        rotation = params.get("rotation", "ccw")
        if rotation not in ("ccw", "cw"):
            raise ValueError(f"rotor {n}: rotation must be \"ccw\" or \"cw\", got {rotation!r}")
        self.sense = 1.0 if rotation == "ccw" else -1.0
        self.anti_torque = params.get("anti_torque", "ideal")
        if self.anti_torque not in ("ideal", "tail-rotor", "none"):
            raise ValueError(f"rotor {n}: anti_torque must be \"ideal\", \"tail-rotor\" or \"none\", "
                             f"got {self.anti_torque!r}")
        if (self.anti_torque == "tail-rotor") != ("tail_rotor" in params):
            raise ValueError(f"rotor {n}: anti_torque = \"tail-rotor\" and parameter tail_rotor "
                             f"(its position [m], body axes) go together")
        self.tail = _vector(n, params, "tail_rotor") if "tail_rotor" in params else None
        self.z_min = number(n, params, "z_min_over_R", 0.5)
        if not self.z_min > 0.25:
            raise ValueError(f"rotor {n}: z_min_over_R must be above 0.25 (the singularity), got {self.z_min}")
        self.tau = positive(n, params, "tau") if "tau" in params else None
        self.torque = params.get("torque", "quadratic")
        if self.torque not in ("quadratic", "constant"):
            raise ValueError(f"rotor {n}: torque must be quadratic or constant, got {self.torque!r}")
        self.t_start = "contact" if params.get("t_start") == "contact" else number(n, params, "t_start", 0.0)
        if self.tau is None and ("torque" in params or "t_start" in params):
            raise ValueError(f"rotor {n}: torque and t_start describe a spool-down: give tau as well")

    def spool_start(self, contact_time=None):
        """When the spool-down starts [s] (None: no spool-down, or a contact not yet made)."""
        if self.tau is None:
            return None
        return contact_time if self.t_start == "contact" else self.t_start

    def omega(self, t, contact_time=None) -> float:
        """Rotor speed [rad/s]: Omega0, or Omega0 sqrt(spool factor) after the spool-down's
        start (t_start, or the contact with t_start = "contact")."""
        start = self.spool_start(contact_time)
        if start is None:
            return self.omega0
        return self.omega0 * math.sqrt(spool_factor(t - start, self.tau, self.torque))

    def spooling(self, t, contact_time=None) -> bool:
        """True once the spool-down has started (the engine no longer drives the rotor)."""
        start = self.spool_start(contact_time)
        return start is not None and t >= start

    def theta0(self, env) -> float:
        """The collective [rad]: given, or trimmed to fraction x weight in hover (OGE, Omega0)."""
        if self.collective is not None:
            return self.collective
        ct = self.fraction * env.weight / (env.rho_air * math.pi * self.radius ** 2
                                           * (self.omega0 * self.radius) ** 2)
        return momentum.hover_collective(ct, self.twist, self.sigma, self.lift_slope)

    def evaluate(self, t, state, env) -> dict:
        """Everything the rotor does at this state: the wrench (world, about the CG) and the
        aerodynamic quantities behind it (for logs, plots and tests)."""
        x, q, v, w = state_arrays(state)
        from rigid_body.rotation import matrix  # numpy: no numba in a rotor's process
        rot = matrix(np.asarray(q, float))
        hub = rot @ np.asarray(env.hub, float)
        shaft, fwd, right = rot @ self.shaft, rot @ self.forward, rot @ self.right
        omega = self.omega(t, env.contact_time)
        c = env.controls or {}
        theta0 = self.theta0(env) + c.get("collective", 0.0) * DEG
        cyclic = (self.cyclic[0] + c.get("cyclic_long", 0.0) * DEG,
                  self.cyclic[1] + c.get("cyclic_lat", 0.0) * DEG)
        out = {"omega": omega, "theta0": theta0, "cyclic": cyclic, "hub": hub}
        zero = np.zeros(3)
        if omega * self.radius < 1e-9:  # the rotor has stopped
            out.update(force=zero, moment=zero, thrust=0.0, torque=0.0, power=0.0, mu=0.0, lam=0.0,
                       lam_i=0.0, ct=0.0, k_ground=1.0, disk=shaft, vortex_ring=False)
            return out
        tip = omega * self.radius
        air = np.asarray(env.wind, float) - (np.asarray(v, float) + np.cross(w, hub))  # at the hub
        # the tip-path plane: the shaft tilted by cyclic and by blowback (angles from the shaft,
        # each in its own direction), whose mu and lambda are those of the tilted plane: a
        # fixed point, a few passes for tilts of a few degrees
        disk, lam, lam_i, mu, ct, k = shaft, 0.0, 0.0, 0.0, 0.0, 1.0
        for _ in range(50):
            along = float(air @ disk)
            inplane = air - along * disk
            mu = float(np.linalg.norm(inplane)) / tip
            lam_c = -along / tip  # air coming down through the disk counts positive
            for _ in range(20):   # the ground factor needs lambda_i, lambda_i the factor
                lam, ct = momentum.trimmed_inflow(theta0, self.twist, mu, lam_c, self.sigma,
                                                  self.lift_slope, k)
                lam_i = lam - lam_c
                k_new = momentum.ground_factor(env.hub_height / self.radius,
                                               mu / lam_i if lam_i > 1e-12 else math.inf, self.z_min)
                if abs(k_new - k) < 1e-12:
                    break
                k = k_new
            a1 = momentum.blowback(theta0, self.twist, lam, mu)
            sideways = air - float(air @ shaft) * shaft  # the wind across the shaft
            size = float(np.linalg.norm(sideways))
            downwind = sideways / size if size > 1e-12 * tip else np.zeros(3)
            tilt = shaft + math.tan(cyclic[0]) * fwd + math.tan(cyclic[1]) * right \
                + math.tan(a1) * downwind
            tilt /= np.linalg.norm(tilt)
            moved = float(np.abs(tilt - disk).max())
            disk = tilt
            if moved < 1e-13:
                break
        area = math.pi * self.radius ** 2
        thrust = env.rho_air * area * tip ** 2 * ct
        cq = momentum.torque_coefficient(ct, lam, mu, self.sigma, self.cd0)
        torque = env.rho_air * area * tip ** 2 * self.radius * cq
        force = thrust * disk
        moment = np.cross(hub, force)
        # the shaft's torque reaches the fuselage while the engine drives the rotor; a rotor
        # spooling down is slowed by the air alone (bearing friction neglected): no reaction,
        # and the tail rotor has none to balance
        driven = not self.spooling(t, env.contact_time)
        if self.anti_torque != "ideal" and driven:   # the air's torque on the blades
            moment = moment - self.sense * torque * shaft
        if self.anti_torque == "tail-rotor" and driven:  # cancels it: (r x F) . s = sense Q
            r = rot @ self.tail
            sxr = np.cross(shaft, r)
            if float(sxr @ sxr) < 1e-12:
                raise ValueError(f"rotor {self.name}: the tail rotor lies on the shaft's axis")
            f_tail = self.sense * torque * sxr / float(sxr @ sxr)
            force = force + f_tail
            moment = moment + np.cross(r, f_tail)
        out.update(force=force, moment=moment, thrust=thrust, torque=torque, power=torque * omega,
                   mu=mu, lam=lam, lam_i=lam_i, ct=ct, k_ground=k, disk=disk,
                   vortex_ring=momentum.vortex_ring(lam - lam_i, mu, ct))
        return out

    def step(self, t, dt, state, env):
        out = self.evaluate(t, state, env)
        self.last_evaluation = out  # for the rotor service's log (no second evaluation)
        return out["force"], out["moment"]
