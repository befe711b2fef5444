"""The fluid solver's options and the names a scene may use for each choice. No numba here:
scenes are parsed (and the body and rotor services run) without loading the engine.

Each table maps a scene name to the compile-time id the interaction loop closes over
(interaction.Scheme), so a choice that is off is absent from the machine code.
"""
import math
from dataclasses import dataclass
from typing import Optional

GAUSSIAN, QUADRATIC, CUBIC, WENDLAND = 0, 1, 2, 3
KERNELS = {"gaussian": GAUSSIAN, "quadratic": QUADRATIC, "cubic": CUBIC, "wendland": WENDLAND}
CONTINUITY = {"mass": 0, "volume": 1}  # paper eq. 17, eq. 19
DIFFUSION = {"none": 0, "molteni": 1, "fourtakas": 2}
VISCOSITY = {"artificial": 0, "laminar": 1, "laminar-sps": 2}  # eq. 30; 31-32; + SPS 33-35
NEIGHBOURS = {"cell-list": 0, "all-pairs": 1, "verlet-list": 2}
BODY_BC = {"none": -1, "dbc": 0, "repulsive": 1}  # no bodies; Crespo 2007; Monaghan-Kos 1999
FILTERS = {"none": 0, "shepard": 1, "mls": 2}  # density filters every N steps, eqs. 43-46
KERNEL_CORRECTIONS = {"none": 0, "shepard": 1, "gradient": 2}  # eq. 39; eqs. 40-42
# particle shifting (shifting.py): Lind et al. 2012 (along the surface at and near a free surface),
# the same with surface particles left in place (as DualSPHysics), or no surface treatment
SHIFTING = {"none": 0, "lind": 1, "fickian": 2, "fixed-surface": 3}
# the pair loop: "gather" (each pair from both sides, interaction.py), "pair-once" (each pair
# once, both particles' shares: pair_once.py), "auto" (pair-once where every term has its form)
PAIR_LOOPS = ("auto", "gather", "pair-once")
INTEGRATORS = {"symplectic": 0, "verlet": 1, "leapfrog": 2, "semi-implicit-euler": 3}
# Each integrator's own default Courant number. Symplectic, Verlet and leap-frog are stable at
# DualSPHysics's 0.2. Semi-implicit Euler advances the density from the velocities at n, so the
# acoustic (rho, v) pair is explicit Euler (amplification sqrt(1 + (omega dt)^2) a step) held
# back only by diffusion and viscosity: unstable at 0.2 on the dam break, stable at 0.1.
INTEGRATOR_CFL = {"symplectic": 0.2, "verlet": 0.2, "leapfrog": 0.2, "semi-implicit-euler": 0.1}
BOUNDARY_METHODS = ("dbc", "mdbc")  # boundary densities by continuity, or from ghost nodes


def support_factor(kernel: int) -> float:
    """Support radius over h. The Gaussian is truncated at 3h (its tail beyond carries < 5e-4)."""
    return 3.0 if kernel == GAUSSIAN else 2.0


@dataclass(frozen=True)
class SPHOptions:
    """Numerical options of the fluid solver (SI units). Kernels receive numbers, never this."""
    dim: int
    dp: float                       # particle spacing [m]
    c0: float                       # reference speed of sound [m/s]
    kernel: str = "wendland"
    h_factor: float = 1.3           # h = h_factor * dp
    rho0: float = 1000.0            # [kg/m^3]
    gamma: float = 7.0              # Tait exponent, paper eq. 36
    continuity: str = "mass"        # "mass" (eq. 17) or "volume" (eq. 19)
    density_diffusion: str = "fourtakas"  # "none", "molteni", "fourtakas"
    delta: float = 0.1              # delta-SPH coefficient
    viscosity: str = "artificial"   # "artificial" (eq. 30), "laminar" (eqs. 31-32) or
                                    # "laminar-sps" (laminar + SPS stress, eqs. 33-35)
    alpha: float = 0.01             # Monaghan artificial viscosity coefficient
    nu: float = 1.0e-6              # kinematic viscosity for "laminar" [m^2/s]
    sps_smagorinsky: float = 0.12   # SPS turbulence (eqs. 33-35): Smagorinsky constant C_s ...
    sps_blin: float = 0.0066        # ... and C_I of the isotropic part; filter width dp
    xsph: float = 0.0               # XSPH epsilon, eq. 38; 0 = off
    kernel_correction: str = "none"  # "none", "shepard" (eq. 39) or "gradient" (eqs. 40-42)
    density_filter: str = "none"    # "none", "shepard" (eqs. 43-44) or "mls" (eqs. 45-46)
    filter_every: int = 30          # steps between two filter passes
    shifting: str = "none"          # particle shifting: "lind" (Fickian, along the surface at
                                    # and near a free surface), "fixed-surface" (surface
                                    # particles stay), "fickian" (no surface treatment), "none"
    shifting_coefficient: float = 2.0  # A of D = A h |v| dt
    shifting_surface: Optional[float] = None  # div r below which a particle is at a free
                                    # surface; default 1.5 (2D), 2.75 (3D)
    integrator: str = "symplectic"  # paper section 2.6: symplectic (two force evaluations per
                                    # step), or one per step: verlet (eqs. 53-54), leapfrog
                                    # (eqs. 49-51), semi-implicit-euler (eq. 48)
    verlet_every: int = 40          # Verlet: a corrective Euler step every N steps (eq. 54)
    neighbours: str = "cell-list"   # "cell-list", "verlet-list" (reused while no particle has
                                    # moved half the skin) or "all-pairs" (reference)
    neighbour_skin: float = 0.25    # Verlet list: skin beyond the support, in units of h
    pair_loop: str = "auto"         # PAIR_LOOPS
    reach: int = 2                  # cell-list cells per kernel support: cells of side
                                    # support / 2 cut the pairs tested by ~1/3 (2D) to 2/5 (3D)
    cfl: Optional[float] = None     # Courant number of the variable dt; default per integrator
                                    # (INTEGRATOR_CFL)
    dt_min: Optional[float] = None  # floor [s]; default 1e-3 of the initial acoustic step
    dt_fixed: Optional[float] = None  # force a constant dt [s] (stress tests)
    gravity: tuple = (0.0, -9.81)   # [m/s^2], dim entries
    rho_bounds: tuple = (0.5, 2.0)  # stability guard, in units of rho0
    body_boundary: str = "none"     # "none" (no bodies), "dbc" or "repulsive"
    boundary_method: str = "dbc"    # boundary densities: "dbc" (continuity) or "mdbc" (ghosts)
    still_water_level: float = 0.0  # [m] vertical coordinate, for the repulsive boundary
    water_depth: float = 1.0        # [m]

    @property
    def h(self) -> float:
        return self.h_factor * self.dp

    # What the solver asks of a choice goes through these, so no module outside the term, its
    # option and its test reaches for an option's name.
    @property
    def ghost_boundary(self) -> bool:
        """Boundary densities from ghost nodes (mDBC, English et al. 2022), not continuity."""
        return self.boundary_method == "mdbc"

    @property
    def viscosity_coefficient(self) -> float:
        """The float the viscosity term takes: nu [m^2/s] (laminar) or alpha (artificial)."""
        return self.nu if self.laminar else self.alpha

    @property
    def laminar_nu(self) -> float:
        """nu for the viscous time-step limit; 0 when the viscosity is not laminar."""
        return self.nu if self.laminar else 0.0

    @property
    def laminar(self) -> bool:
        """Laminar viscosity (eqs. 31-32), alone or with the SPS stress."""
        return self.viscosity in ("laminar", "laminar-sps")

    @property
    def sps(self) -> bool:
        """Sub-particle-scale turbulence (eqs. 33-35): a stress from each particle's strain rate."""
        return self.viscosity == "laminar-sps"

    @property
    def body_particles_carry_pressure(self) -> bool:
        """DBC body particles take the fluid pressure at the wall (skin pressures); the repulsive
        boundary's do not."""
        return self.body_boundary == "dbc"

    @property
    def courant(self) -> float:
        """The CFL number in use: the scene's, or the integrator's default."""
        return self.cfl if self.cfl is not None else INTEGRATOR_CFL[self.integrator]

    @property
    def force_evaluations(self) -> int:
        """Interaction passes per time step: two for the symplectic predictor-corrector."""
        return 2 if self.integrator == "symplectic" else 1

    @property
    def kernel_id(self) -> int:
        return KERNELS[self.kernel]

    @property
    def support(self) -> float:
        """Kernel support radius [m]."""
        return support_factor(self.kernel_id) * self.h

    @property
    def gather_only(self) -> list:
        """The scene keys of the chosen options the pair-once loop has no form for (the gather
        loop then runs)."""
        return [k for k, on in (
            ("sph.neighbours", self.neighbours != "cell-list"),
            ("boundary.method", self.ghost_boundary),
            ("boundary.body", self.body_boundary == "repulsive"),
            ("sph.kernel_correction", self.kernel_correction != "none"),
            ("sph.viscosity", self.sps),
            ("sph.xsph", self.xsph > 0.0),
            ("sph.shifting", self.shifting != "none")) if on]

    @property
    def pair_once(self) -> bool:
        """Evaluate each pair once (pair_once.py) rather than from both sides."""
        return self.pair_loop != "gather" and not self.gather_only

    @property
    def verlet_list(self) -> bool:
        return self.neighbours == "verlet-list"

    @property
    def list_radius(self) -> float:
        """Radius of the Verlet lists [m]: support + skin (the support without the list)."""
        return self.support + (self.neighbour_skin * self.h if self.verlet_list else 0.0)

    @property
    def list_neighbours(self) -> int:
        """Particles within the list radius of one inside the fluid (lattice at dp): what a
        Verlet list holds per particle, at most (walls hold fewer)."""
        r = self.list_radius / self.dp
        return int(math.ceil(math.pi * r * r if self.dim == 2 else 4.0 / 3.0 * math.pi * r ** 3))

    @property
    def cell_side(self) -> float:
        """Side of the neighbour cells [m]: the list radius / reach, so a cell walk finds every
        particle within the support (and, with the Verlet list, every one within the skin of it
        at the build: the cell passes stay right on the build's cells between two builds)."""
        return self.list_radius / self.reach
