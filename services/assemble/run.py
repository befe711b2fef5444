"""Build a run from a scene: the tank and fluid on their lattice, each body's particles (the
fluid inside it removed), its rigid-body model and link, the rotor, mDBC ghost geometry; then
`sph_engine.solver.prepare`. The links are in-process by default; the SPH service passes a
factory for links over Zenoh."""
import numpy as np

from sph_engine.bodies import BodyParticles
from sph_engine.eos import hydrostatic_density, tait_b
from sph_engine.kinds import BODY, FLUID
from sph_engine.particles import Particles, concat, make_particles
from sph_engine.solver import Run, prepare

from ..scene import Scene, wall_layers
from .bodies import kinematics_of, rigid_body_of
from .link import InProcessBody, pose_in_dim
from .rotor import rotor_of, rotor_probe
from . import waves


def body_particles(cfg, scene: Scene, layers: int, state0):
    """(offsets, normals) of a body's particles in body axes about the CG, generated at its
    initial pose."""
    x, rot, _, _ = pose_in_dim(state0, scene.dim)
    return cfg.shape.particles(scene.sph.dp, layers, scene.boundary.fill, center=x, rot=rot)


def add_bodies(scene: Scene, p: Particles, link_factory=None):
    """Remove the fluid inside each body, append its particles; returns (particles, links).
    link_factory(geometry, body, state) makes the BodyLink (default: InProcessBody)."""
    o = scene.sph
    g = float(np.linalg.norm(o.gravity))
    b_eos = tait_b(o.rho0, o.c0, o.gamma)
    layers = wall_layers(scene.boundary.body_lattice, o)
    links = []
    parts = [p]
    keep = np.ones(p.n, bool)
    next_pid = int(p.pid.max()) + 1
    fluid = p.kind == FLUID
    for cfg in scene.bodies:
        body, state = rigid_body_of(cfg, scene.dim)
        x, rot, _, _ = pose_in_dim(state, scene.dim)
        offsets, normals = body_particles(cfg, scene, layers, state)
        local = rot.T @ (p.pos[:, fluid] - np.asarray(x)[:, None])
        inside = np.zeros(p.n, bool)
        # the fluid the body displaces: the lattice points inside it; with the paper's fill its
        # particles also sit up to dp/2 outside the surface, where fluid points would coincide
        claim = 0.0 if scene.boundary.fill == "exact" else -(0.5 + 1e-9) * o.dp
        inside[np.flatnonzero(fluid)] = cfg.shape.inside(local, claim)
        keep &= ~inside
        geom = BodyParticles(offsets, normals, next_pid)
        pos = np.asarray(rot) @ offsets + np.asarray(x)[:, None]
        k = offsets.shape[1]
        depth = np.maximum(o.still_water_level - pos[-1], 0.0)
        parts.append(Particles(pos=pos, vel=np.zeros_like(pos),
                               rho=hydrostatic_density(depth, o.rho0, b_eos, o.gamma, g),
                               mass=np.full(k, o.rho0 * o.dp ** scene.dim),
                               kind=np.full(k, BODY, np.int8),
                               pid=np.arange(next_pid, next_pid + k, dtype=np.int32)))
        next_pid += k
        if link_factory is not None:
            links.append(link_factory(geom, body, state))
        else:
            rotor = rotor_of(scene, body) if not links else None
            probe = rotor_probe(scene) if rotor is not None else None
            links.append(InProcessBody(geom, body, state, o.gravity, scene.dim, rotor, probe,
                                       kinematics_of(cfg, scene.dim, state),
                                       airframe=scene.airframe if not links else None))
        test = cfg.shape.deep_inside_test(o.dp)
        if test is not None:  # the guard catches fluid tunnelling into the body every step
            links[-1].deep_inside = test
            # deep inside means at least dp/2 within the bounds: a margin for the box test
            links[-1].deep_box = tuple(np.array(v, np.float64) for v in cfg.shape.bounds)
    parts[0] = Particles(*(a[..., keep] for a in p))
    merged = concat(parts)
    return merged, links


def build_run(scene: Scene, link_factory=None) -> Run:
    """Particles of the scene on its lattice (and its bodies, coupled in-process unless
    link_factory makes other links), ready to step."""
    o = scene.sph
    g = float(np.linalg.norm(o.gravity))
    p = make_particles(scene.tank_size, [(b.min, b.max) for b in scene.fluid], o.dp,
                       scene.wall_layers, o.rho0, o.c0, o.gamma, g, scene.boundary.fill)
    w = scene.waves
    beach = None
    if w is not None and w.start == "waves":
        p = waves.lay_wave_field(scene, p)
    if w is not None and w.beach:
        p, beach = waves.add_beach(scene, p)
    links = []
    if scene.bodies:
        p, links = add_bodies(scene, p, link_factory)
    if w is not None:  # the paddle's link after the bodies': body k is still links[k]
        plate, maker = waves.paddle(scene, int(p.pid.max()) + 1)
        p = concat([p, plate])
        links.append(maker)
    lo, hi = scene.domain()
    # fluid may not go more than dp/2 into a wall or the floor (the wall surface is the tank's)
    f_lo = [-0.5 * o.dp] * scene.dim
    f_hi = [s + 0.5 * o.dp for s in scene.tank_size[:-1]] + [hi[-1]]
    ghosts = boundary_geometry(scene, p, links, beach) if o.ghost_boundary else None
    return prepare(p, o, lo, hi, bodies=links, fluid_box=(f_lo, f_hi), boundary_geometry=ghosts,
                   damping=w.damping if w is not None else ())


def boundary_geometry(scene: Scene, p, links, beach=None):
    """mDBC ghost geometry by pid: wall normals (body normals rotate with the bodies) and every
    boundary particle's depth below its surface along the normal; a beach's from its slope."""
    from sph_engine.mdbc import wall_geometry
    npid = int(p.pid.max()) + 1
    normals, depth = np.zeros((scene.dim, npid)), np.zeros(npid)
    wn, wd = wall_geometry(p.pos, p.kind, scene.tank_size)
    normals[:, p.pid], depth[p.pid] = wn, wd
    for cfg, link in zip(scene.bodies, links):
        g = link.geometry
        depth[g.first_pid + np.arange(g.n)] = cfg.shape.depth(g.offsets, g.normals)
    if scene.waves is not None:
        g = links[-1].geometry
        depth[g.first_pid + np.arange(g.n)] = waves.depth_of_paddle(scene, links[-1])
    if beach is not None:
        first, bn, bd = beach
        ids = first + np.arange(bd.size)
        normals[:, ids], depth[ids] = bn, bd
    return normals, depth
