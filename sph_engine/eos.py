"""Tait equation of state, paper eqs. 36-37 (Monaghan 1994, Batchelor 1967)."""
from numba import njit


def tait_b(rho0: float, c0: float, gamma: float) -> float:
    """B = c0^2 rho0 / gamma, paper eq. 37."""
    return c0 * c0 * rho0 / gamma


@njit(cache=True)
def tait_pressure(rho, rho0, b, gamma):
    """P = B [(rho/rho0)^gamma - 1], paper eq. 36."""
    r = rho / rho0
    if gamma == 7.0:  # the usual exponent: four multiplies instead of pow
        r2 = r * r
        return b * (r2 * r2 * r2 * r - 1.0)
    return b * (r**gamma - 1.0)


def pressure_field(rho, rho0, b, gamma):
    """P = B [(rho/rho0)^gamma - 1] (paper eq. 36) of a density array, with numpy: what outputs
    and diagnostics report (the time step uses tait_pressure inside the compiled loops)."""
    return b * ((rho / rho0) ** gamma - 1.0)


@njit(cache=True)
def sound_speed(rho, rho0, c0, gamma):
    """c = c0 (rho/rho0)^((gamma-1)/2), from c^2 = dP/drho."""
    return c0 * (rho / rho0) ** (0.5 * (gamma - 1.0))


def hydrostatic_density(depth, rho0, b, gamma, g):
    """rho(depth) = rho0 [1 + rho0 g depth / B]^(1/gamma): the inverse of eq. 36 for P = rho0 g depth."""
    return rho0 * (1.0 + rho0 * g * depth / b) ** (1.0 / gamma)


def tait_density(p, rho0, b, gamma):
    """Inverse of eq. 36."""
    return rho0 * (1.0 + p / b) ** (1.0 / gamma)

