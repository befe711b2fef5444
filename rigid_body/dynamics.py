"""6-DOF rigid-body dynamics: Newton-Euler in the body frame (paper eqs. 63-67).

    m dV/dt = F                          (world frame)
    I dw/dt + w x (I w) = M              (body frame, about the CG; full inertia tensor)

Integrator: kick-drift-kick. Translation is velocity Verlet (exact for a constant force, so a
free fall is exact to round-off). Rotation kicks the body angular momentum L = I w with the
torque, and drifts with the splitting of Dullweber, Leimkuhler & McLachlan (1997): in principal
axes the torque-free body is the sum of three exactly solvable rotations, composed
symmetrically. Each sub-step is a rotation of L, so |L| is conserved to round-off; the scheme
is symplectic, so the kinetic energy error stays bounded over long runs, and the quaternion is
renormalised after each product.
"""
from typing import NamedTuple

import numpy as np
from numba import njit

from . import quaternion as quat
from .mass import MassProperties

DOF_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


class BodyState(NamedTuple):
    """x (3,) CG position [m] and v (3,) [m/s], world frame; q (4,) attitude (w, x, y, z),
    body-to-world; omega (3,) angular velocity [rad/s], body frame; acc (3,) and alpha (3,) the
    last linear (world) and angular (body) accelerations, for accelerometers and added mass."""
    x: np.ndarray
    q: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    acc: np.ndarray = np.zeros(3)
    alpha: np.ndarray = np.zeros(3)


def initial_state(x, v=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)) -> BodyState:
    q = np.asarray(q, float)
    return BodyState(np.asarray(x, float), q / np.linalg.norm(q), np.asarray(v, float),
                     np.asarray(omega, float), np.zeros(3), np.zeros(3))


class Body(NamedTuple):
    """What the integrator needs besides the state: mass properties in principal axes,
    the fixed degrees of freedom and an optional added mass [kg] for explicit coupling."""
    props: MassProperties
    principal: np.ndarray      # (3,) principal moments
    axes: np.ndarray           # (3, 3) columns: principal axes in body coordinates
    fixed: tuple = (False,) * 6
    added_mass: float = 0.0
    q_axes: np.ndarray = np.array([1.0, 0.0, 0.0, 0.0])  # principal -> body rotation
    free: np.ndarray = np.ones(6)                          # 1.0 where the DOF is free


def make_body(props: MassProperties, fixed=(), added_mass: float = 0.0) -> Body:
    """`fixed`: names from DOF_NAMES to hold (world axes), e.g. ("x", "y", "roll", "pitch", "yaw")
    for a guided vertical drop."""
    unknown = set(fixed) - set(DOF_NAMES)
    if unknown:
        raise ValueError(f"unknown degree(s) of freedom {sorted(unknown)}; use {DOF_NAMES}")
    if added_mass < 0:
        raise ValueError(f"added_mass must be >= 0, got {added_mass}")
    moments, axes = np.linalg.eigh(props.inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    held = tuple(d in fixed for d in DOF_NAMES)
    return Body(props, moments, axes, held, float(added_mass), quat.from_matrix(axes),
                np.array([0.0 if h else 1.0 for h in held]))


@njit(cache=True)
def _free_rotation(q, l_p, moments, q_axes, dt):
    """Torque-free drift of (attitude q, principal-frame angular momentum l_p) over dt:
    symmetric composition R1(dt/2) R2(dt/2) R3(dt) R2(dt/2) R1(dt/2)."""
    qp = quat.multiply(q, q_axes)  # principal -> world
    l_p = l_p.copy()
    for k, h in ((0, 0.5), (1, 0.5), (2, 1.0), (1, 0.5), (0, 0.5)):
        angle = h * dt * l_p[k] / moments[k]
        i, j = (k + 1) % 3, (k + 2) % 3
        c, s = np.cos(angle), np.sin(angle)
        # L_p is constant in the world; in the rotating frame it turns by -angle about axis k
        li, lj = l_p[i], l_p[j]
        l_p[i], l_p[j] = c * li + s * lj, -s * li + c * lj
        qp = quat.multiply(qp, quat.about_axis(k, angle))
    qp /= np.linalg.norm(qp)
    conj = np.array([q_axes[0], -q_axes[1], -q_axes[2], -q_axes[3]])
    q_new = quat.multiply(qp, conj)
    return q_new / np.linalg.norm(q_new), l_p


@njit(cache=True)
def _step_core(x0, q0, v0, omega0, acc0, force, moment, f_end, m_end, dt, m, ma, inertia,
               moments, axes, q_axes, free):
    free_t, free_r = free[:3], free[3:]
    # translation: velocity Verlet; (m + Ma) a(n+1) = F + Ma a(n)
    a0 = free_t * (force + ma * acc0) / (m + ma)
    a1 = free_t * (f_end + ma * acc0) / (m + ma)
    v_half = v0 * free_t + 0.5 * dt * a0
    x = x0 + dt * v_half
    v = v_half + 0.5 * dt * a1
    # rotation: kick L (principal frame), drift exactly, kick
    r = quat.to_matrix(q0)
    to_p = axes.T.copy()  # body -> principal
    omega_w = (r @ omega0) * free_r
    l_p = to_p @ (inertia @ (r.T @ omega_w))
    l_p = l_p + 0.5 * dt * (to_p @ (r.T @ (moment * free_r)))
    q, l_p = _free_rotation(q0, l_p, moments, q_axes, dt)
    r1 = quat.to_matrix(q)
    l_p = l_p + 0.5 * dt * (to_p @ (r1.T @ (m_end * free_r)))
    omega_b = axes @ (l_p / moments)
    if free_r.min() < 1.0:  # project onto the free world axes
        omega_b = r1.T @ ((r1 @ omega_b) * free_r)
    alpha = (omega_b - omega0) / dt
    return x, q, v, omega_b, a1, alpha


def step(state: BodyState, body: Body, force, moment, dt: float,
         force_next=None, moment_next=None) -> BodyState:
    """Advance one step of dt with the force [N] (world) and moment about the CG [N m] (world).

    Explicit coupling passes the loads of step k only (force_next = None): they act over the
    whole step. With added mass Ma: (m + Ma) a(n+1) = F(n) + Ma a(n), which damps the
    instability of light bodies in explicit coupling.
    """
    force = np.asarray(force, float)
    moment = np.asarray(moment, float)
    f_end = force if force_next is None else np.asarray(force_next, float)
    m_end = moment if moment_next is None else np.asarray(moment_next, float)
    out = _step_core(state.x, state.q, state.v, state.omega, state.acc, force, moment, f_end,
                     m_end, float(dt), body.props.mass, body.added_mass, body.props.inertia,
                     body.principal, body.axes, body.q_axes, body.free)
    return BodyState(*out)


def kinetic_energy(state: BodyState, body: Body) -> float:
    w = state.omega
    return 0.5 * body.props.mass * state.v @ state.v + 0.5 * w @ body.props.inertia @ w


def angular_momentum_world(state: BodyState, body: Body) -> np.ndarray:
    return quat.to_matrix(state.q) @ (body.props.inertia @ state.omega)


def point_acceleration(state: BodyState, r_body) -> np.ndarray:
    """Kinematic acceleration [m/s^2, world] of body points r_body (N, 3) about the CG:
    a = a_cg + alpha x r + omega x (omega x r) (virtual accelerometers; gravity not included)."""
    rot = quat.to_matrix(state.q)
    r = np.atleast_2d(r_body) @ rot.T
    w = rot @ state.omega
    al = rot @ state.alpha
    return state.acc + np.cross(al, r) + np.cross(w, np.cross(w, r))
