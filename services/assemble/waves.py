"""A scene's [waves] in the particle set: the paddle (a plate of boundary particles and its
WaveMaker link), the beach (wall particles on a slope, the water under it removed), and, for
`start = "waves"`, the linear wave field laid into the tank at t = 0."""
import numpy as np

from sph_engine.bodies import BodyParticles, box_surface
from sph_engine.eos import hydrostatic_density, tait_b, tait_density
from sph_engine.kinds import BODY, FLUID, WALL
from sph_engine.particles import Particles, concat
from sph_engine.wavemaker import WaveMaker, beach_particles, beach_surface

from ..scene import Scene
from ..scene.parse_waves import paddle_thickness


def plate_size(scene: Scene) -> list:
    """The paddle plate's size: as thick as the walls, the tank's width, and from the floor's
    lowest wall layer to the tank's top. Reaching into the floor leaves no slit between the
    sliding plate and the floor for fluid to be pressed into (a fluid particle went under the
    plate's foot at 14 particles per wave height when the plate stood on the floor)."""
    layers = scene.wall_layers
    return ([paddle_thickness(scene.sph.dp, layers)] + list(scene.tank_size[1:-1])
            + [scene.tank_size[-1] + layers * scene.sph.dp])


def paddle(scene: Scene, first_pid: int):
    """(Particles of the paddle plate, its WaveMaker link). The plate spans the tank's width and
    height (plate_size), its face at waves.position; a flap's hinge is the face's foot on the
    floor."""
    w, o, dim = scene.waves, scene.sph, scene.dim
    layers = scene.wall_layers
    size = plate_size(scene)
    thick = size[0]
    offsets, normals = box_surface(size, o.dp, layers=max(layers, 1) + int(max(size) / o.dp),
                                   fill=scene.boundary.fill)
    stroke = w.stroke()
    # the face meets the water at t = 0: a piston that starts off its rest position (a tank
    # started with waves in it, no ramp, a stroke series) rests X(0) behind (parse_waves: a flap
    # must start upright)
    x0 = stroke.at(0.0)[0] if w.maker == "piston" else 0.0
    below = layers * o.dp  # the plate's foot, under the floor's surface
    centre = np.array([w.position - 0.5 * thick - x0] + [0.5 * s for s in scene.tank_size[1:-1]]
                      + [0.5 * (scene.tank_size[-1] - below)])
    hinge = np.zeros(dim)
    hinge[0] = w.position
    geom = BodyParticles(offsets, normals, first_pid)
    link = WaveMaker(geom, w.maker, stroke, centre, dim, hinge=hinge, arm=w.depth,
                     half_size=0.5 * np.asarray(size), dp=o.dp)
    x, rot, _, _ = link.pose_at(0.0)
    pos = rot @ offsets + x[:, None]
    k = offsets.shape[1]
    g = float(np.linalg.norm(o.gravity))
    depth = np.maximum(w.depth - pos[-1], 0.0)
    rho = hydrostatic_density(depth, o.rho0, tait_b(o.rho0, o.c0, o.gamma), o.gamma, g)
    parts = Particles(pos=pos, vel=np.zeros_like(pos), rho=rho,
                      mass=np.full(k, o.rho0 * o.dp ** dim), kind=np.full(k, BODY, np.int8),
                      pid=np.arange(first_pid, first_pid + k, dtype=np.int32))
    return parts, link


def depth_of_paddle(scene: Scene, link) -> np.ndarray:
    """mDBC: each paddle particle's depth below the plate's surface along its normal."""
    from sph_engine.mdbc import box_depth
    size = plate_size(scene)
    return box_depth(link.geometry.offsets, link.geometry.normals, size)


def add_beach(scene: Scene, p: Particles):
    """Beach wall particles appended (pids after p's), the fluid under the beach removed.
    Returns (particles, (first pid, normals (dim, M), depth (M,)))."""
    w, o = scene.waves, scene.sph
    x0, slope = w.beach
    pts, normals, depth = beach_particles(scene.tank_size, o.dp, scene.wall_layers, x0, slope)
    fluid = p.kind == FLUID
    # the surface lies half-way between the last fluid and the first wall particle, as for the
    # tank's walls: fluid within dp/2 of it (along its normal) goes with the fluid under it
    cos = 1.0 / np.sqrt(1.0 + slope * slope)
    under = fluid & ((p.pos[-1] - beach_surface(p.pos[0], x0, slope)) * cos < 0.5 * o.dp)
    p = Particles(*(a[..., ~under] for a in p))
    k = pts.shape[1]
    g = float(np.linalg.norm(o.gravity))
    rho = hydrostatic_density(np.maximum(w.depth - pts[-1], 0.0), o.rho0,
                              tait_b(o.rho0, o.c0, o.gamma), o.gamma, g)
    first = int(p.pid.max()) + 1
    beach = Particles(pos=pts, vel=np.zeros_like(pts), rho=rho,
                      mass=np.full(k, o.rho0 * o.dp ** scene.dim), kind=np.full(k, WALL, np.int8),
                      pid=np.arange(first, first + k, dtype=np.int32))
    return concat([p, beach]), (first, normals, depth)


def lay_wave_field(scene: Scene, p: Particles) -> Particles:
    """start = "waves": the fluid takes the linear wave's surface (lattice points above it
    removed, rows added up to the crests), orbital velocities and pressure (hydrostatic under
    the local surface plus the wave's dynamic part), at t = 0."""
    from sph_engine import waves as wv
    w, o = scene.waves, scene.sph
    wave, phase = w.wave, w.paddle_phase
    dim, dp = scene.dim, o.dp
    fluid = np.flatnonzero(p.kind == FLUID)
    # each column continues upwards from its own top particle, with its spacing and mass, up
    # to the crests (either fill convention)
    cols, inv = np.unique(np.round(p.pos[:-1, fluid], 9), axis=1, return_inverse=True)
    inv = inv.ravel()
    top = np.full(cols.shape[1], -np.inf)
    np.maximum.at(top, inv, p.pos[-1, fluid])
    first_of = np.zeros(cols.shape[1], np.int64)
    first_of[inv] = fluid  # a particle of each column: its mass
    crest = w.depth + 0.5 * wave.height
    rows = int(np.ceil(0.5 * wave.height / dp)) + 2
    zs = top[None, :] + dp * np.arange(1, rows + 1)[:, None]       # (rows, columns)
    take = zs < crest
    j = np.nonzero(take)[1]
    extra = np.vstack([cols[:, j], zs[take][None, :]]) if j.size else np.zeros((dim, 0))
    k = extra.shape[1]
    first = int(p.pid.max()) + 1
    added = Particles(pos=extra, vel=np.zeros_like(extra), rho=np.full(k, o.rho0),
                      mass=p.mass[first_of[j]], kind=np.full(k, FLUID, np.int8),
                      pid=np.arange(first, first + k, dtype=np.int32))
    p = concat([p, added])
    fluid = p.kind == FLUID
    eta = wv.surface(wave, p.pos[0], 0.0, w.position, phase)
    keep = ~fluid | (p.pos[-1] < w.depth + eta)
    p = Particles(*(a[..., keep] for a in p))
    fluid = np.flatnonzero(p.kind == FLUID)
    x, z = p.pos[0, fluid], p.pos[-1, fluid]
    u, v, pd = wv.field(wave, x, z, 0.0, w.position, phase)
    eta = wv.surface(wave, x, 0.0, w.position, phase)
    g = float(np.linalg.norm(o.gravity))
    # under the still water level: hydrostatic + the linear dynamic pressure; above it (under a
    # crest): hydrostatic from the local surface
    head = np.where(z < w.depth, g * (w.depth - z) + pd, g * np.maximum(w.depth + eta - z, 0.0))
    b = tait_b(o.rho0, o.c0, o.gamma)
    p.rho[fluid] = tait_density(o.rho0 * head, o.rho0, b, o.gamma)
    p.vel[0, fluid] = u
    p.vel[-1, fluid] = v
    # pids stay dense: the run's pid-indexed tables (mDBC) size by the largest
    order = np.argsort(p.pid, kind="stable")
    new_pid = np.empty_like(p.pid)
    new_pid[order] = np.arange(p.n, dtype=np.int32)
    return p._replace(pid=new_pid)
