"""Fuselage aerodynamics: drag and lift quadratic in the airspeed, from coefficients in body axes.

    F_drag,i = 1/2 rho |V| (C_D S)_i V_i          (body axes i = x, y, z; V = air velocity
                                                    relative to the aerodynamic centre)
    L = 1/2 rho V_fu^2 (C_L,alpha S) sin(alpha) cos(alpha)
                                                   (in the plane of the nose and up axes,
                                                    normal to the flight path in that plane)

alpha is the angle of the flight path below the nose (positive nose-up relative to the path);
sin(alpha) cos(alpha) is C_L,alpha alpha at small incidence and a body's cross-flow lift beyond
it: none edge-on (alpha = 90 deg, a vertical descent) and the right sign flying tail first.
The loads act at the aerodynamic centre, so they make a moment about the CG. Plain functions of
arrays: the body service calls them each step with the body's own state (no exchange).
"""
import math

import numpy as np

from . import quaternion as quat


def fuselage_loads(x, q, v, omega_world, drag_area, lift_slope_area=0.0, center=(0.0, 0.0, 0.0),
                   forward=(1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0), wind=(0.0, 0.0, 0.0), rho=1.225):
    """(force, moment about the CG), world axes [N, N m]. drag_area: (C_D S) along body x, y, z
    [m^2]; lift_slope_area: C_L,alpha S [m^2 / rad]; center: the aerodynamic centre from the CG,
    body axes [m]; forward, up: the nose and up axes (unit, body axes); wind: world [m/s]."""
    rot = quat.to_matrix(np.asarray(q, float))
    r = rot @ np.asarray(center, float)
    v_centre = np.asarray(v, float) + np.cross(np.asarray(omega_world, float), r)
    air = rot.T @ (np.asarray(wind, float) - v_centre)   # the air on the fuselage, body axes
    speed = float(np.linalg.norm(air))
    force_b = 0.5 * rho * speed * np.asarray(drag_area, float) * air
    if lift_slope_area:
        f, u = np.asarray(forward, float), np.asarray(up, float)
        vf, vu = -float(air @ f), -float(air @ u)        # the body's motion through the air
        plane = math.hypot(vf, vu)
        if plane > 1e-12:
            alpha = math.atan2(-vu, vf)
            lift_dir = (vf * u - vu * f) / plane
            force_b = force_b + (0.5 * rho * plane ** 2 * lift_slope_area * math.sin(alpha)
                                 * math.cos(alpha) * lift_dir)
    force = rot @ force_b
    return force, np.cross(r, force)
