"""The scene model: typed, frozen configs of a run (tank, fluid, boundary, SPH options, bodies,
rotor, time), in SI units. `parse.py` builds them from TOML and checks every key; `write.py`
turns them back into TOML. Built-in scenes live in `services/scene/scenes/*.toml`.

    [tank]      size = [L, H] (2D) or [Lx, Ly, H] (3D); the vertical axis is the last one
    [[fluid]]   min = [...], max = [...]        (one table per block)
    [boundary]  lattice = "single" | "double" | "support", fill = "exact" | "paper",
                method = "dbc" | "mdbc", body = "dbc" | "repulsive", body_lattice
    [sph]       dp, kernel, h_factor, c0 or speed_max, ... (see SPHOptions)
    [[body]]    shape = "box" | "circle" | "sphere" | "stl" (sph_engine/shapes.py), its keys,
                center, density or mass, velocity, fixed, added_mass, inertia, pitch,
                accelerometers, motion = "free" | "fixed" | "prescribed", prescribed = {...}
    [rotor]     model, hub, the model's parameters
    [probes]    every; [[probes.pressure]] name, position, body, offset; [[probes.gauge]] name,
                position; [[probes.section]] name, body, axis, min, max
    [time]      end, output_every
    [checkpoint] every_steps, every_minutes (co-simulation runs; `ditch resume` continues one)
    [waves]     maker = "piston" | "flap"; height and period (or wavelength), or sea_state and
                scale, or file; position, ramp, order, phase or crest, start; absorber =
                "damping" | "beach" | "none", damping = {...}, beach = {...} (WavesConfig)
"""
import math
from dataclasses import dataclass, field
from typing import Optional

from sph_engine.options import SPHOptions, support_factor
from sph_engine.particles import count_estimate
from sph_engine.shapes import Shape

LATTICES = ("single", "double", "support")  # paper section 3.1.3 type 1, type 2; or fill 2h
DOFS = {2: ("x", "z", "rotation"), 3: ("x", "y", "z", "roll", "pitch", "yaw")}


class SceneError(ValueError):
    """A scene that cannot run; the message names the file, key path and reason."""


@dataclass(frozen=True)
class FluidBlock:
    min: tuple
    max: tuple


@dataclass(frozen=True)
class Boundary:
    lattice: str = "support"
    fill: str = "exact"
    body: str = "dbc"             # fluid-body boundary: "dbc" or "repulsive" (Monaghan-Kos)
    body_lattice: str = "support"  # layers of body particles, as `lattice`
    method: str = "dbc"           # boundary densities: "dbc" (continuity) or "mdbc" (ghost nodes)


@dataclass(frozen=True)
class BodyConfig:
    """A body: its shape (sph_engine/shapes.py) and how it starts. 2D mass and inertia are per
    metre of depth."""
    shape: Shape
    center: tuple                 # initial CG [m]
    density: float = 0.0          # [kg/m^3] (or mass)
    mass: float = 0.0             # [kg]
    velocity: tuple = ()          # initial CG velocity [m/s]
    fixed: tuple = ()             # held degrees of freedom (2D: x, z, rotation)
    added_mass: float = 0.0       # [kg], added-mass stabilisation of explicit coupling
    inertia: tuple = ()           # (Ixx, Iyy, Izz) or 9 entries about the CG [kg m^2]
                                  # (default: the uniform solid's; drop-test models are ballasted)
    pitch: float = 0.0            # initial nose-up pitch [deg]
    accelerometers: tuple = ()    # ((name, position in the shape's coordinates (3,)), ...)
    motion: str = "free"          # "free" (6-DOF), "fixed" (held), "prescribed"
    prescribed: tuple = ()        # ((signal, form, data), ...): signal "velocity",
                                  # "displacement" or "pitch"; form "constant" (numbers),
                                  # "table" (rows (t, values...)) or "callable" ("module:function")

    @property
    def moves_freely(self) -> bool:
        return self.motion == "free"

    @property
    def size(self) -> tuple:
        """The shape's bounding-box extents [m]."""
        return self.shape.extents

    @property
    def body_mass(self) -> float:
        return self.mass if self.mass > 0 else self.density * self.volume

    @property
    def volume(self) -> float:
        return self.shape.volume


@dataclass(frozen=True)
class PressureProbe:
    """A pressure probe: at a fixed world point, or (body >= 0) at a point of that body's
    surface given in the shape's coordinates, sampling the fluid `offset` outside it along the
    surface normal (0: the default, one dp) and moving with the body."""
    name: str
    position: tuple
    body: int = -1
    offset: float = 0.0


@dataclass(frozen=True)
class Gauge:
    """A free-surface gauge at a horizontal position: (x,) in 2D, (x, y) in 3D [m]."""
    name: str
    position: tuple


@dataclass(frozen=True)
class Section:
    """The fluid force on the part of a body between two planes normal to a body axis, at
    `min` and `max` along it in the shape's coordinates (a force-measuring section)."""
    name: str
    body: int
    axis: str
    min: float
    max: float


@dataclass(frozen=True)
class Probes:
    every: int = 1                 # sample every N steps
    pressure: tuple = ()
    gauges: tuple = ()
    sections: tuple = ()

    def __bool__(self) -> bool:
        return bool(self.pressure or self.gauges or self.sections)


@dataclass(frozen=True)
class TimeConfig:
    end: float = 1.0
    output_every: float = 0.01


@dataclass(frozen=True)
class CheckpointConfig:
    """When the stack saves every service's state (services/assemble/checkpoint.py): every N
    steps, and/or every M minutes of wall time; 0 turns either off. Checkpoints are taken only
    by co-simulation runs (`ditch run`), which `ditch resume RUN_DIR` continues."""
    every_steps: int = 0
    every_minutes: float = 10.0

    def __bool__(self) -> bool:
        return self.every_steps > 0 or self.every_minutes > 0


@dataclass(frozen=True)
class WavesConfig:
    """A wave maker at the low-x end of the tank and an absorber at the other
    (sph_engine/waves.py, wavemaker.py). The wave is given by height and period (or wavelength),
    by a WMO sea state at a Froude model scale, or by the paddle's stroke as a time series."""
    maker: str = "piston"         # "piston" or "flap" (hinged on the floor)
    height: float = 0.0           # H [m]
    period: float = 0.0           # T [s] (or length)
    length: float = 0.0           # L [m]
    sea_state: int = 0            # WMO sea state code (1-8), with scale and steepness
    scale: float = 1.0            # Froude model scale 1:scale
    steepness: float = 0.0        # H/L of a sea state's wave (0: the paper's 0.1)
    file: str = field(default="", compare=False)  # CSV rows (t [s], X [m]): the stroke at the
                                  # still water level (read into series; written back inline)
    series: tuple = ()            # ... its rows, read at parse time
    position: float = 0.0         # x of the paddle's face at rest [m] (the water's left end)
    ramp: float = 2.0             # periods of the smooth start (regular waves)
    order: int = 1                # 2: Madsen's second-order piston motion
    phase: float = 0.0            # phi [rad]: eta = H/2 cos(k (x - position) - w t + phi)
    crest: tuple = ()             # (x, t): the phase that puts a crest at x at time t
    start: str = "still"          # "still" water, or "waves": the linear wave field everywhere
    absorber: str = "damping"     # "damping", "beach" or "none"
    damping: tuple = ()           # (start, end, strength [1/s]) of the damping zone
    beach: tuple = ()             # (start, slope) of the beach
    depth: float = 0.0            # still water depth [m] (the water's top; resolved)
    g: float = 9.81               # [m/s^2] (resolved from gravity)

    @property
    def regular(self) -> bool:
        return not self.series

    @property
    def wave(self):
        """The regular wave (sph_engine.waves.RegularWave), None for a time series."""
        from sph_engine import waves
        if self.series:
            return None
        if self.sea_state:
            return waves.sea_state_wave(self.sea_state, self.scale, self.depth, self.g,
                                        self.steepness or waves.DEFAULT_STEEPNESS)
        return waves.regular_wave(self.height, self.depth, self.g, period=self.period or None,
                                  length=self.length or None)

    @property
    def paddle_phase(self) -> float:
        from sph_engine import waves
        if self.crest:
            return waves.crest_phase(self.wave, self.position, *self.crest)
        return self.phase

    def stroke(self):
        """The paddle's stroke X(t) (sph_engine.waves.Stroke)."""
        from sph_engine import waves
        if self.series:
            rows = [list(r) for r in self.series]
            return waves.series_stroke([r[0] for r in rows], [r[1] for r in rows])
        # a tank started with the wave in it needs no ramp: the paddle joins the wave's motion
        return waves.regular_stroke(self.wave, self.maker, self.paddle_phase,
                                    0.0 if self.start == "waves" else self.ramp, self.order)


@dataclass(frozen=True)
class RotorConfig:
    """A rotor acting on the (first) body: a model (built-in name, entry-point name or
    module:Class), its parameters, and the hub offset from the CG in body axes [m]."""
    model: str = "constant-fraction"
    params: tuple = ()          # ((name, value), ...), validated by the model itself
    hub: tuple = (0.0, 0.0, 0.0)

    @property
    def param_dict(self) -> dict:
        return dict(self.params)


@dataclass(frozen=True)
class ControllerConfig:
    """A flight controller on the rotor (rotor/controller.py): its parameters, validated there."""
    params: tuple = ()          # ((name, value), ...)

    @property
    def param_dict(self) -> dict:
        return dict(self.params)


@dataclass(frozen=True)
class AirframeConfig:
    """Fuselage aerodynamics (rigid_body/aero.py), body axes: (C_D S) per axis [m^2], C_L,alpha S
    [m^2/rad], the aerodynamic centre from the CG [m], the nose and up axes, the wind [m/s,
    world] and the air density [kg/m^3]."""
    drag_area: tuple = (0.0, 0.0, 0.0)
    lift_slope_area: float = 0.0
    center: tuple = (0.0, 0.0, 0.0)
    forward: tuple = (1.0, 0.0, 0.0)
    up: tuple = (0.0, 0.0, 1.0)
    wind: tuple = (0.0, 0.0, 0.0)
    rho_air: float = 1.225


@dataclass(frozen=True)
class Scene:
    name: str
    description: str
    tank_size: tuple
    fluid: tuple
    boundary: Boundary
    sph: SPHOptions
    time: TimeConfig
    domain_top: float  # [m] the domain extends from below the floor to this height
    source: str = ""
    bodies: tuple = ()
    rotor: Optional["RotorConfig"] = None
    probes: Probes = Probes()
    checkpoint: CheckpointConfig = CheckpointConfig()
    waves: Optional[WavesConfig] = None
    controller: Optional[ControllerConfig] = None
    airframe: Optional[AirframeConfig] = None

    @property
    def dim(self) -> int:
        return len(self.tank_size)

    @property
    def wall_layers(self) -> int:
        return wall_layers(self.boundary.lattice, self.sph)

    def domain(self):
        """(lo, hi) of the box the particles must stay in: the walls plus one dp, up to domain_top."""
        pad = (self.wall_layers + 1) * self.sph.dp
        lo = [-pad] * self.dim
        hi = [s + pad for s in self.tank_size]
        hi[-1] = self.domain_top
        return lo, hi

    def particle_estimate(self) -> int:
        return count_estimate(self.tank_size, [(b.min, b.max) for b in self.fluid],
                              self.sph.dp, self.wall_layers)

    def cell_estimate(self) -> int:
        """Cells of the neighbour grid over the domain (they cost memory in sparse scenes)."""
        lo, hi = self.domain()
        side = self.sph.cell_side
        return math.prod(math.ceil((b - a) / side) + 1 for a, b in zip(lo, hi))


def wall_layers(lattice: str, sph: SPHOptions) -> int:
    if lattice == "single":
        return 1
    if lattice == "double":
        return 2
    return int(math.ceil(support_factor(sph.kernel_id) * sph.h / sph.dp - 1e-9))


