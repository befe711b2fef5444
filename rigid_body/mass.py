"""Mass properties: mass, centre of gravity and the full inertia tensor about it (paper eq. 62)."""
from typing import NamedTuple, Optional

import numpy as np


class MassProperties(NamedTuple):
    """mass [kg]; cg (3,) [m] in the body (mesh) frame; inertia (3, 3) [kg m^2] about the CG,
    body axes, with the products of inertia off the diagonal (I_xy = -sum m x y)."""
    mass: float
    cg: np.ndarray
    inertia: np.ndarray


def box(size, mass: float, cg=None) -> MassProperties:
    """A solid box of the given size [m] centred on its CG (or on `cg`)."""
    a, b, c = (float(s) for s in size)
    if mass <= 0 or min(a, b, c) <= 0:
        raise ValueError(f"box needs positive mass and size, got mass={mass}, size={size}")
    inertia = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    return MassProperties(float(mass), np.zeros(3) if cg is None else np.asarray(cg, float), inertia)


def from_mesh(mesh, density: Optional[float] = None, mass: Optional[float] = None,
              cg=None, inertia=None, name: str = "mesh") -> MassProperties:
    """Mass properties of a closed trimesh.Trimesh, for a uniform `density` or a total `mass`.
    `cg` and `inertia` override the computed ones (drop-test models are ballasted)."""
    if not mesh.is_watertight:
        raise ValueError(f"{name}: the mesh is not closed (watertight); its volume is undefined")
    if mesh.volume <= 0:
        raise ValueError(f"{name}: the mesh encloses a non-positive volume ({mesh.volume:g} m^3); "
                         f"are its faces oriented inwards?")
    if (density is None) == (mass is None):
        raise ValueError(f"{name}: give exactly one of density or mass")
    rho = density if density is not None else mass / mesh.volume
    m = rho * mesh.volume
    # trimesh's moment_inertia is about the centre of mass, for unit density
    i_cg = np.asarray(mesh.moment_inertia, float) * rho
    c = np.asarray(mesh.center_mass, float)
    if cg is not None:  # parallel-axis shift of the uniform body's tensor to the new CG
        new = np.asarray(cg, float)
        d = new - c
        i_cg = i_cg + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
        c = new
    if inertia is not None:
        i_cg = np.asarray(inertia, float)
        if i_cg.shape != (3, 3) or not np.allclose(i_cg, i_cg.T):
            raise ValueError(f"{name}: inertia must be a symmetric 3 x 3 tensor")
        if np.any(np.linalg.eigvalsh(i_cg) <= 0):
            raise ValueError(f"{name}: inertia must be positive definite")
    return MassProperties(float(m), c, i_cg)
