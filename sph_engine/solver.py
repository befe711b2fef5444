"""The SPH time loop: sort by cell, EOS, interaction, the integrator (symplectic
predictor/corrector, or a one-evaluation scheme), variable dt, stability guard. Plain functions over the `Particles` arrays and a few work buffers.

    opts = SPHOptions(dim=2, dp=0.02, c0=44.0, ...)
    run = prepare(particles, opts, domain_lo, domain_hi)
    advance(run, t_end, on_output=..., output_dt=...)
"""
import math
import time
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Optional

import numpy as np

from . import kernels
from .eos import tait_b
from .integrator import (EULER, LEAPFROG, VERLET, VERLET_EULER, State, corrector, count_bad,
                         predictor, pressure_pass, single_update, step_limits, time_step)
from .bodies import body_wrench, fluid_in_box, place_body
from .diagnostics import surface_near
from . import shifting, sps
from .interaction import (P_ALPHA_K, P_INV_H, P_SPS_BLIN, P_SPS_SMAG2, P_SUPPORT2, CellList, PairFields, PairRates, Scheme,
                          make_prm)
from .errors import StabilityError  # noqa: F401 (raised here; its home is numba-free)
from .kinds import FLUID, WALL, kind_name
from .pairs import make_pairs
from .neighbours import (Grid, NeighbourList, cell_index, counting_sort, gather, gather_particles,
                         gather_rows, make_grid, mark_fluid_cells, max_displacement)
from .mdbc import make_boundary_density
from .filters import make_density_filter
from .corrections import make_kernel_correction
from .wavemaker import damp_zone
from .options import (BODY_BC, CONTINUITY, DIFFUSION, FILTERS, KERNEL_CORRECTIONS, NEIGHBOURS, SHIFTING, VISCOSITY,
                      SPHOptions)
from .particles import Particles


def scheme_of(opts: SPHOptions) -> Scheme:
    """The compile-time choices of the interaction loop for these options."""
    return Scheme(dim=opts.dim, kernel=opts.kernel_id, continuity=CONTINUITY[opts.continuity],
                  diffusion=DIFFUSION[opts.density_diffusion],
                  viscosity=VISCOSITY[opts.viscosity], xsph=opts.xsph > 0.0,
                  neighbours=NEIGHBOURS[opts.neighbours], body_bc=BODY_BC[opts.body_boundary],
                  reach=opts.reach, mdbc=opts.ghost_boundary,
                  correction=KERNEL_CORRECTIONS[opts.kernel_correction],
                  shifting=opts.shifting != "none", pair_once=opts.pair_once)


class Work(NamedTuple):
    """Scratch arrays of one run (allocated once)."""
    pos_h: np.ndarray
    vel_h: np.ndarray
    rho_h: np.ndarray
    acc: np.ndarray
    drho: np.ndarray
    xsph: np.ndarray     # (dim, N) if XSPH is on, else (dim, 0)
    mu_max: np.ndarray
    p_rho2: np.ndarray
    cell: np.ndarray
    cell_tmp: np.ndarray
    perm: np.ndarray
    cell_start: np.ndarray
    cell_fluid: np.ndarray  # (ncells,) int8: 1 where a cell holds fluid (walls far from it idle)
    mass_tmp: np.ndarray
    kind_tmp: np.ndarray
    pid_tmp: np.ndarray
    normals: np.ndarray  # (dim, N) world normals of body particles if there are bodies, else (dim, 0)
    gradv: np.ndarray    # SPS: velocity-gradient sums (3 or 6, N), else (3 or 6, 0) (sps.py)
    tau: np.ndarray      # SPS: stress tau / rho^2 (3 or 6, N) of the last evaluation, else 0 wide
    tau_tmp: np.ndarray  # its sort scratch
    corr: np.ndarray     # kernel correction L_i (dim*dim, N) at the evaluated state, else 0 wide
    shift: np.ndarray    # shifting: grad C, div r, M sums (shifting.rows(dim), N), else 0 wide
    shift_dr: np.ndarray  # shifting: the last step's shift (dim, N), else (dim, 0)
    surface: np.ndarray  # shifting: 1 at a free surface, 2 near one (N,) int8, else (0,)
    surface_normal: np.ndarray  # shifting: the surface normal there (dim, N), else (dim, 0)


@dataclass
class Run:
    """A run in progress: particles, options, grid, and counters."""
    p: Particles
    opts: SPHOptions
    grid: Grid
    lo: np.ndarray
    hi: np.ndarray
    work: Work
    prm: np.ndarray
    gravity: np.ndarray
    interact: Callable
    b: float
    t: float = 0.0
    t_last: float = 0.0      # start time of the last step taken (what its loads are stamped with)
    step: int = 0
    dt: float = 0.0
    dt_limit: str = ""
    dt_cfl: float = 0.0      # the CFL step of the last step (also when dt is forced)
    dt_min: float = 0.0
    wall_s: float = 0.0      # seconds spent stepping ...
    wall_steps: int = 0      # ... over this many steps
    step_windows: list = field(default_factory=list)  # wall seconds of each STEP_WINDOW steps
    window_wall: float = 0.0  # wall seconds of the window under way ...
    window_steps: int = 0     # ... and its steps
    mass0: float = 0.0
    stats: dict = field(default_factory=dict)
    bodies: tuple = ()       # BodyLink objects (see prepare), one per floating body
    fluid_lo: np.ndarray = None  # the box fluid may occupy (tank interior): leaving it = a leak
    fluid_hi: np.ndarray = None
    wrench_scratch: tuple = ()
    boundary_density: Callable = None  # mDBC pass (mdbc.py), None with plain DBC
    boundary_geometry: tuple = ()      # mDBC: (normals (dim, npid), depth (npid,)) by pid
    next_output: float = 0.0           # time of the next output (advance keeps it)
    damping: tuple = ()                # damping zone (x0, x1, sigma_max) (wavemaker.py), or ()
    density_filter: Callable = None    # Shepard / MLS pass every opts.filter_every steps, or None
    kernel_correction: Callable = None # the L_i pass before each evaluation (corrections.py), or None
    history: tuple = ()       # Verlet: (v, rho) of step n-1; leap-frog: (v, rho) at n-1/2;
                              # (dim, 0), (0,) for semi-implicit Euler; () for symplectic
                              # (sorted through the work arrays vel_h, rho_h: keeps_history)
    nlist: NeighbourList = None  # the Verlet list (neighbours.py), None with the cell list


def prepare(p: Particles, opts: SPHOptions, lo, hi, bodies=(), fluid_box=None,
            boundary_geometry=None, damping=()) -> Run:
    """Set up a run on the domain box [lo, hi] (particles outside it stop the run).
    bodies: BodyLink objects whose particles are in p (kind BODY, pids from first_pid). The
    engine talks to each body only through this duck-typed interface (services/assemble/link.py
    implements it in-process, services/cosim/sph.py over Zenoh):
        link.geometry                 BodyParticles (body-frame offsets, normals, first pid)
        link.pose() -> (x, R, v, w)   CG position, rotation, CG velocity, angular velocity in
                                      the SPH dimension (2D: w has one entry)
        link.advance(wrench, dt, t)   fluid wrench of step k (about the CG, world); pose()
                                      is pose k+1 after it (or after wait(), if the link has it)
        link.wait()                   optional: block until pose k+1 is in (a remote body
                                      answers while the fluid's stability guard runs)
        link.surface_probe()          optional: (xy, radius, exclude box) of a free-surface probe
        link.observe_surface(k, t, z) optional: receives that level each step
        link.deep_inside(local)       optional: mask of body-axes points (dim, M) deeper than
                                      dp/2 inside the body (the tunnelling guard)
        link.deep_box                 optional, with deep_inside: (lo, hi) body-axes bounds
                                      outside which it is never true; only the fluid in
                                      them is tested (float arrays of the dimension)
    fluid_box: (lo, hi) fluid particles must stay in (the tank interior); default the domain.
    boundary_geometry: with mDBC, (normals (dim, npid), depth (npid,)) indexed by pid: wall
    normals and every boundary particle's depth below the surface (body normals come from the
    bodies).
    damping: (x0, x1, sigma_max) of a damping zone (wavemaker.damp_zone), () for none."""
    n, dim = p.n, p.dim
    if dim != opts.dim or len(opts.gravity) != dim:
        raise ValueError(f"particles are {dim}D but options say dim={opts.dim}, "
                         f"gravity={opts.gravity}")
    mdbc = opts.ghost_boundary
    if mdbc and boundary_geometry is None:
        raise ValueError("boundary_method = 'mdbc' needs boundary_geometry (normals, depth)")
    kid = opts.kernel_id
    support = kernels.support_factor(kid)
    grid = make_grid(lo, hi, opts.cell_side)
    work = Work(
        pos_h=np.empty_like(p.pos), vel_h=np.empty_like(p.vel), rho_h=np.empty(n),
        acc=np.zeros((dim, n)), drho=np.zeros(n),
        xsph=np.zeros((dim, n if opts.xsph > 0 else 0)), mu_max=np.zeros(n),
        p_rho2=np.empty(n), cell=np.empty(n, np.int64), cell_tmp=np.empty(n, np.int64),
        perm=np.empty(n, np.int64), cell_start=np.zeros(grid.ncells + 1, np.int64),
        cell_fluid=np.zeros(grid.ncells, np.int8),
        mass_tmp=np.empty(n), kind_tmp=np.empty(n, np.int8), pid_tmp=np.empty(n, np.int32),
        normals=np.zeros((dim, n if bodies else 0)),
        gradv=np.zeros((sps.components(dim), n if opts.sps else 0)),
        tau=np.zeros((sps.components(dim), n if opts.sps else 0)),
        tau_tmp=np.zeros((sps.components(dim), n if opts.sps else 0)),
        corr=np.zeros((dim * dim, n if opts.kernel_correction != "none" else 0)),
        shift=np.zeros((shifting.rows(dim), n if opts.shifting != "none" else 0)),
        shift_dr=np.zeros((dim, n if opts.shifting != "none" else 0)),
        surface=np.zeros(n if opts.shifting != "none" else 0, np.int8),
        surface_normal=np.zeros((dim, n if opts.shifting != "none" else 0)))
    if bool(bodies) != (opts.body_boundary != "none"):
        raise ValueError(f"{len(bodies)} bodies but body_boundary = {opts.body_boundary!r}")
    for ib, b in enumerate(bodies):
        # each body particle found by its pid (placement, wrench: one column of a per-body
        # array per pid, written in parallel): every pid of the body's range exactly once
        g = b.geometry
        mine = p.pid[(p.pid >= g.first_pid) & (p.pid < g.first_pid + g.n)]
        if mine.size != g.n or np.unique(mine).size != g.n:
            raise ValueError(f"body {ib}: its {g.n} particles need the pids {g.first_pid} to "
                             f"{g.first_pid + g.n - 1} once each; found {mine.size} particles "
                             f"with {np.unique(mine).size} distinct pids in that range")
        box = getattr(b, "deep_box", None)  # the tunnelling guard's bounds (check_tunnelling)
        if box is not None and [np.shape(v) for v in box] != [(dim,), (dim,)]:
            raise ValueError(f"body {ib}: deep_box must be two arrays (lo, hi) of {dim} values, "
                             f"got {[np.shape(v) for v in box]}")
    visc = opts.viscosity_coefficient
    prm = make_prm(opts.h, kernels.normalisation(kid, dim, opts.h), support, opts.c0,
                   opts.rho0, opts.gamma, visc, opts.delta, opts.xsph, opts.gravity, opts.dp,
                   opts.still_water_level, opts.water_depth, opts.sps_smagorinsky,
                   opts.sps_blin)
    dt_ac = opts.courant * opts.h / opts.c0
    run = Run(p=p, opts=opts, grid=grid, lo=np.asarray(lo, float), hi=np.asarray(hi, float),
              work=work, prm=prm, gravity=np.asarray(opts.gravity, float),
              interact=make_pairs(scheme_of(opts)), b=tait_b(opts.rho0, opts.c0, opts.gamma),
              dt_min=opts.dt_min if opts.dt_min is not None else 1e-3 * dt_ac,
              mass0=float(p.mass.sum()), bodies=tuple(bodies),
              fluid_lo=np.asarray(fluid_box[0] if fluid_box else lo, float),
              fluid_hi=np.asarray(fluid_box[1] if fluid_box else hi, float),
              wrench_scratch=tuple(np.zeros((3 if dim == 2 else 6, b.geometry.n)) for b in bodies),
              boundary_density=make_boundary_density(dim, kid, opts.reach) if mdbc else None,
              boundary_geometry=tuple(np.ascontiguousarray(a, float) for a in boundary_geometry)
              if mdbc else (),
              damping=tuple(float(v) for v in damping),
              density_filter=make_density_filter(dim, kid, opts.reach, FILTERS[opts.density_filter])
              if opts.density_filter != "none" else None,
              kernel_correction=make_kernel_correction(dim, kid, opts.reach,
                                                       opts.kernel_correction == "gradient")
              if opts.kernel_correction != "none" else None)
    if opts.verlet_list:
        run.nlist = NeighbourList(n, dim)
    if opts.integrator != "symplectic":
        keep = opts.integrator in ("verlet", "leapfrog")
        run.history = ((p.vel.copy(), p.rho.copy()) if keep else
                       (np.zeros((dim, 0)), np.zeros(0)))
    place_bodies(run)
    check(run)
    return run


def list_is_stale(run: Run) -> bool:
    """Must the Verlet list be rebuilt before this step? Yes once a particle may, by the end of
    the step, have moved half the skin since the build: then two particles approaching each
    other may have closed the whole skin. The step's own motion is bounded by max |v| times
    the largest step the CFL condition allows (the forced step, if one is)."""
    nl, o = run.nlist, run.opts
    if nl.builds == 0:
        return True
    moved, speed = max_displacement(run.p.pos, nl.ref, run.p.vel)
    dt = o.dt_fixed if o.dt_fixed is not None else 1.5 * o.courant * o.h / o.c0
    return 2.0 * (moved + speed * dt) >= o.neighbour_skin * o.h


def build_list(run: Run, pos=None) -> None:
    """The Verlet lists at pos (default: the particles' positions) from the cells they are
    sorted by."""
    w, g, o = run.work, run.grid, run.opts
    run.nlist.build(run.p.pos if pos is None else pos, run.p.kind, w.cell, w.cell_start, g.ncell,
                    o.reach, o.list_radius, FLUID, WALL, o.ghost_boundary)


def restore_list(run: Run, ref) -> None:
    """After a checkpoint restore: the cells and lists exactly as the build at positions `ref`
    made them (the particles are still in that build's order), so the run goes on as if never
    stopped."""
    w, g = run.work, run.grid
    cell_index(ref, g.origin, 1.0 / g.cell, g.ncell, w.cell)
    counting_sort(w.cell, g.ncells, w.perm, w.cell_start)
    if not np.array_equal(w.perm, np.arange(run.p.n)):
        raise ValueError("the saved Verlet-list positions are not in the particles' cell order")
    mark_fluid_cells(w.cell, run.p.kind, FLUID, w.cell_fluid)
    build_list(run, ref)


def sort_by_cell(run: Run) -> None:
    """Re-sort every particle array by cell (counting sort); rebuild cell_start, the cells that
    hold fluid, and the Verlet list if the run keeps one."""
    p, w, g = run.p, run.work, run.grid
    cell_index(p.pos, g.origin, 1.0 / g.cell, g.ncell, w.cell_tmp)
    counting_sort(w.cell_tmp, g.ncells, w.perm, w.cell_start)
    gather_particles(w.perm, w.cell_tmp, p.pos, p.vel, p.rho, p.mass, p.kind, p.pid,
                     w.cell, w.pos_h, w.vel_h, w.rho_h, w.mass_tmp, w.kind_tmp, w.pid_tmp)
    # swap the sorted copies in: the old arrays become the scratch buffers
    run.p = Particles(pos=w.pos_h, vel=w.vel_h, rho=w.rho_h, mass=w.mass_tmp, kind=w.kind_tmp,
                      pid=w.pid_tmp)
    run.work = w._replace(pos_h=p.pos, vel_h=p.vel, rho_h=p.rho, mass_tmp=p.mass,
                          kind_tmp=p.kind, pid_tmp=p.pid)
    if w.tau.size:  # the SPS stress of the last evaluation travels with its particle
        gather_rows(w.tau, w.perm, w.tau_tmp)
        run.work = run.work._replace(tau=w.tau_tmp, tau_tmp=w.tau)
    mark_fluid_cells(w.cell, run.p.kind, FLUID, w.cell_fluid)
    if keeps_history(run):
        # into the half-step buffers, free here: the one-evaluation schemes never use them
        # within a step (the density filter after the sort takes rho_h as scratch), so the
        # history needs no sort buffers of its own (32 B per particle in 3D)
        (vh, rh), w = run.history, run.work
        gather_rows(vh, w.perm, w.vel_h)
        gather(rh, w.perm, w.rho_h)
        run.history = (w.vel_h, w.rho_h)
        run.work = w._replace(vel_h=vh, rho_h=rh)
    if run.nlist is not None:
        build_list(run)


def keeps_history(run: Run) -> bool:
    """Does the integrator carry per-particle state from the step before (Verlet, leap-frog)?"""
    return bool(run.history) and run.history[1].size > 0


def place_bodies(run: Run) -> None:
    """Body particles to the exact rigid transform of each body's current pose."""
    p = run.p
    for b in run.bodies:
        x, rot, v, omega = b.pose()
        place_body(p.pos, p.vel, p.pid, b.geometry.first_pid, b.geometry.offsets, x, rot, v,
                   omega, run.work.normals, b.geometry.normals)


def observe_surface(run: Run) -> None:
    """Links that ask for it (a rotor needs the water under its hub) get the free-surface level
    around a horizontal position at the start of each step."""
    for b in run.bodies:
        where = getattr(b, "surface_probe", None)
        if where is None:
            continue
        xy, radius, exclude = where()
        level = surface_near(run.p.pos, run.p.kind, run.opts.dp, xy, radius, exclude)
        b.observe_surface(run.step, run.t, run.opts.still_water_level if level is None else level)


def couple_bodies(run: Run, dt: float) -> None:
    """Fluid wrench of the last interaction on each body -> its dynamics advance dt."""
    p = run.p
    for b, scratch in zip(run.bodies, run.wrench_scratch):
        x = b.pose()[0]
        wrench = body_wrench(p.pos, run.work.acc, p.mass, p.pid, b.geometry.first_pid,
                             b.geometry.n, x, scratch)
        b.advance(wrench, dt, run.t)


def filter_density(run: Run) -> None:
    """The density filter (filters.py) on the cell-sorted particles; rho_h is its scratch."""
    p, w, g, prm = run.p, run.work, run.grid, run.prm
    run.density_filter(p.pos, p.rho, p.mass, p.kind, w.cell_start, g.origin, 1.0 / g.cell,
                       g.ncell, prm[P_INV_H], prm[P_ALPHA_K], prm[P_SUPPORT2], w.rho_h)


def rates(w: Work) -> PairRates:
    return PairRates(w.acc, w.drho, w.xsph, w.mu_max, w.gradv, w.shift)


_NO_LIST = (np.zeros(1, np.int64), np.zeros(0, np.int32))


def cell_list(run: Run) -> CellList:
    w, nl = run.work, run.nlist
    lists = (nl.start, nl.index) if nl is not None else _NO_LIST
    return CellList(w.cell, w.cell_start, w.cell_fluid, run.grid.ncell, *lists)


def forces(run: Run, pos, vel, rho) -> float:
    """EOS then the interaction loop at (pos, vel, rho); returns the max sound speed."""
    o, w, p, g = run.opts, run.work, run.p, run.grid
    if run.boundary_density is not None:
        normal_pid, depth_pid = run.boundary_geometry
        run.boundary_density(pos, rho, p.mass, p.kind, p.pid, w.normals, normal_pid, depth_pid,
                             w.cell_start, g.origin, 1.0 / g.cell, g.ncell, run.prm)
    if run.kernel_correction is not None:
        run.kernel_correction(pos, rho, p.mass, p.kind, w.cell, w.cell_start, g.ncell,
                              run.prm[P_INV_H], run.prm[P_ALPHA_K], run.prm[P_SUPPORT2], w.corr)
    rmax = pressure_pass(rho, o.rho0, run.b, o.gamma, w.p_rho2)
    run.interact(PairFields(pos, vel, rho, p.mass, p.kind, w.p_rho2, w.normals, w.tau, w.corr),
                 cell_list(run), run.prm, rates(w))
    if o.sps:  # the stress the next evaluation takes (eqs. 33-34, lagged one evaluation)
        sps.sps_stress_pass(w.gradv, rho, p.kind, run.prm[P_SPS_SMAG2], run.prm[P_SPS_BLIN],
                            w.tau)
    return o.c0 * (rmax / o.rho0) ** (0.5 * (o.gamma - 1.0))


def begin_step(run: Run) -> None:
    """What every scheme does first: sort by cell (with the Verlet list only when it is stale),
    bodies to their pose, the density filter."""
    if run.nlist is None or list_is_stale(run):
        sort_by_cell(run)
    if run.bodies:
        place_bodies(run)  # also rotates the normals into the new particle order
        observe_surface(run)
    o = run.opts
    if run.density_filter is not None and run.step > 0 and run.step % o.filter_every == 0:
        before = run.p.rho.copy() if keeps_history(run) else None  # Verlet, leap-frog
        filter_density(run)
        if before is not None:
            # the stored density (n-1 or n-1/2) moves with the filtered one: the scheme's rate
            # D = (rho - rho_hist) / dt stays what it was
            run.history[1][:] += run.p.rho - before


def choose_dt(run: Run, c_max: float) -> float:
    """The variable time step from the rates of the evaluation just done (Monaghan & Kos), or
    the forced one; stops the run when it collapses."""
    o, p, w = run.opts, run.p, run.work
    a2, v2, mu = step_limits(w.acc, p.vel, p.kind, w.mu_max, run.gravity)
    dt, run.dt_limit = time_step(o.h, o.courant, c_max, a2, v2, mu, o.laminar_nu)
    run.dt_cfl = dt
    if o.dt_fixed is not None:
        run.dt_limit = "fixed"
        return o.dt_fixed
    if not dt >= run.dt_min:
        raise StabilityError(
            f"step {run.step}, t = {run.t:.6g} s: time step {dt:.3e} s fell below the "
            f"floor {run.dt_min:.3e} s (set by the {run.dt_limit} limit; max |a| = "
            f"{math.sqrt(a2):.3g} m/s^2, max |v| = {math.sqrt(v2):.3g} m/s). Likely cause: "
            f"particles colliding or a wall being penetrated; try a smaller cfl, more wall "
            f"layers or a larger c0.")
    return dt


def shift_particles(run: Run, dt: float) -> None:
    """Particle shifting (shifting.py) from the sums of the step's last evaluation."""
    o, w, g, p = run.opts, run.work, run.grid, run.p
    surface = o.shifting_surface if o.shifting_surface is not None else shifting.SURFACE_DIV[o.dim]
    shifting.mark_surface(w.shift, p.pos, p.kind, w.cell, w.cell_start, g.ncell, o.reach,
                          run.prm[P_SUPPORT2], surface, w.surface, w.surface_normal)
    shifting.shift_vectors(w.shift, p.vel, p.kind, o.shifting_coefficient * o.h * dt,
                           SHIFTING[o.shifting], w.surface, w.surface_normal, w.shift_dr)
    pos = run.p.pos
    pos += w.shift_dr


def end_step(run: Run, dt: float) -> None:
    """What every scheme does last: particle shifting, the damping zone, the loads of the last
    evaluation out to the bodies, the clocks, the stability guard (against each body's pose
    before the loads), the new poses in (link.wait) and the body particles to them."""
    p = run.p
    if run.opts.shifting != "none":
        shift_particles(run, dt)
    if run.damping:
        damp_zone(p.pos, p.vel, p.kind, *run.damping, dt)
        if run.history and run.history[0].size:
            damp_zone(p.pos, run.history[0], p.kind, *run.damping, dt)
    poses = [b.pose() for b in run.bodies]  # pose n: what the guard checks against
    if run.bodies:
        couple_bodies(run, dt)
    run.t_last = run.t
    run.t += dt
    run.step += 1
    run.dt = dt
    # the guard (~10 % of a step with a body) runs while a remote body integrates: it needs
    # only the fluid and pose n, so the exchange hides behind it (and both paths agree)
    check(run, poses)
    if run.bodies:
        for b in run.bodies:
            wait = getattr(b, "wait", None)
            if wait is not None:
                wait()
        place_bodies(run)


def step_symplectic(run: Run) -> float:
    """Predictor to n+1/2 with the rates at n, corrector to n+1 with the rates at n+1/2; the
    bodies take the loads at n+1/2 (body particles stay at pose n through the step)."""
    o = run.opts
    begin_step(run)
    p, w = run.p, run.work
    dt = choose_dt(run, forces(run, p.pos, p.vel, p.rho))
    predictor(p, rates(w), State(w.pos_h, w.vel_h, w.rho_h), run.gravity, o.rho0, dt)
    forces(run, w.pos_h, w.vel_h, w.rho_h)
    corrector(p, rates(w), w.rho_h, run.gravity, o.rho0, dt)
    end_step(run, dt)
    return dt


def step_single(run: Run) -> float:
    """One force evaluation at n, then Verlet, leap-frog or semi-implicit Euler to n+1; the
    bodies take the loads at n (one exchange per evaluation over the stack)."""
    o = run.opts
    begin_step(run)
    p, w = run.p, run.work
    dt = choose_dt(run, forces(run, p.pos, p.vel, p.rho))
    kick = 0.0
    if o.integrator == "verlet":
        mode = VERLET_EULER if run.step % o.verlet_every == 0 else VERLET
    elif o.integrator == "leapfrog":
        mode, kick = LEAPFROG, 0.5 * dt if run.step == 0 else 0.5 * (run.dt + dt)
    else:
        mode = EULER
    single_update(mode, p.pos, p.vel, p.rho, *run.history, w.acc, w.drho, w.xsph, p.kind,
                  run.gravity, o.rho0, dt, kick, o.ghost_boundary)
    end_step(run, dt)
    return dt


def step(run: Run) -> float:
    """Advance one time step with the scene's integrator; returns dt."""
    return step_symplectic(run) if run.opts.integrator == "symplectic" else step_single(run)


def check(run: Run, poses=None) -> None:
    """Stability guard: stop with a diagnostic naming step, particle and likely cause. poses:
    each body's (x, R, ...) to test tunnelling against (default: its current pose)."""
    o, p = run.opts, run.p
    lo_r, hi_r = o.rho_bounds[0] * o.rho0, o.rho_bounds[1] * o.rho0
    if count_bad(p.pos, p.vel, p.rho, p.kind, lo_r, hi_r, run.lo, run.hi, run.fluid_lo,
                 run.fluid_hi) == 0:
        check_tunnelling(run, poses)
        return
    finite = np.isfinite(p.rho) & np.all(np.isfinite(p.pos), 0) & np.all(np.isfinite(p.vel), 0)
    where = f"step {run.step}, t = {run.t:.6g} s (dt = {run.dt:.3e} s, set by {run.dt_limit})"
    forced = ""
    if run.dt_limit == "fixed" and run.dt > run.dt_cfl > 0:
        forced = (f" First suspect: the forced time step sph.dt_fixed = {run.dt:.3e} s is "
                  f"{run.dt / run.dt_cfl:.1f}x the CFL limit {run.dt_cfl:.3e} s; remove it or "
                  f"set it below that.")
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise StabilityError(
            f"{where}: particle {p.pid[i]} ({kind_name(p.kind[i])}) is NaN/inf. Likely cause: the "
            f"time step is too large for the forces (lower cfl, or do not force dt) or c0 is "
            f"too low for the flow speeds.{forced}")
    fluid = p.kind == FLUID
    rel = np.where(fluid, p.rho / o.rho0, 1.0)
    boxes = (
        (np.ones(p.n, bool), run.lo, run.hi, "particle(s) left the domain",
         "leakage through a wall (use more wall layers or a smaller dp) or a splash above the "
         "domain top"),
        (fluid, run.fluid_lo, run.fluid_hi, "fluid particle(s) leaked into a wall",
         "fluid pressed through the dynamic boundary (a heavy or fast body near a wall); use "
         "more wall layers (boundary.lattice = \"support\"), a smaller dp or a larger c0"))
    for which, lo, hi, what, cause in boxes:
        out = which & np.any((p.pos < lo[:, None]) | (p.pos > hi[:, None]), axis=0)
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise StabilityError(
                f"{where}: {int(out.sum())} {what}, first {p.pid[i]} at "
                f"{np.array2string(p.pos[:, i], precision=4)} m, speed "
                f"{np.linalg.norm(p.vel[:, i]):.3g} m/s. Likely cause: {cause}.{forced}")
    i = int(np.argmax(np.abs(np.log(rel))))
    raise StabilityError(
        f"{where}: fluid particle {p.pid[i]} has density {p.rho[i]:.1f} kg/m^3 = "
        f"{rel[i]:.3f} rho0, outside [{o.rho_bounds[0]}, {o.rho_bounds[1]}] rho0. Likely cause: "
        f"{'compression beyond weak compressibility (c0 too low for the impact speed)' if rel[i] > 1 else 'tension/cavitation (a particle pulled away from a wall or free surface; try density diffusion)'}.{forced}")


def check_tunnelling(run: Run, poses=None) -> None:
    """Stop when fluid has got deeper than dp/2 into a body: past the centres of its outer
    particle layer, so through the boundary. Only links that offer a cheap exact test
    (`deep_inside`, from analytic shapes) are checked each step; mesh bodies are watched by the
    monitors at each output instead."""
    p = run.p
    mask = None
    for ib, b in enumerate(run.bodies):
        deep_inside = getattr(b, "deep_inside", None)
        if deep_inside is None:
            continue
        x, rot, _, _ = poses[ib] if poses is not None else b.pose()
        x, rot = np.ascontiguousarray(x, np.float64), np.ascontiguousarray(rot, np.float64)
        box = getattr(b, "deep_box", None)
        if box is None:  # no bounds offered: every fluid particle to the link's test
            fluid = np.flatnonzero(p.kind == FLUID)
        else:
            lo, hi = (np.ascontiguousarray(v, np.float64) for v in box)  # (checked in prepare)
            if mask is None:
                mask = np.empty(p.n, np.uint8)
            if fluid_in_box(p.pos, p.kind, FLUID, x, rot, lo, hi, mask) == 0:
                continue
            fluid = np.flatnonzero(mask)
        local = rot.T @ (p.pos[:, fluid] - x[:, None])
        deep = deep_inside(local)
        if deep.any():
            k = int(np.flatnonzero(deep)[0])
            pid = p.pid[fluid[k]]
            raise StabilityError(
                f"step {run.step}, t = {run.t:.6g} s: {int(deep.sum())} fluid particle(s) tunnelled "
                f"into a body, first {pid} at {np.array2string(local[:, k], precision=4)} m in body "
                f"axes. Likely cause: too few body particle layers for the pressure or speed "
                f"(boundary.body_lattice = \"support\"), a body started overlapping the fluid, "
                f"or dp too coarse; the repulsive boundary (boundary.body) also helps.")


STEP_WINDOW = 16  # steps per window of the step-time record (Run.step_windows)


def restart_wall_clock(run: Run, wall_s: float = 0.0, steps: int = 0) -> None:
    """Time the stepping from here (the first step, which compiles or loads numba's cache, is
    timed apart); wall_s, steps: what an earlier segment of the run already counted."""
    run.wall_s, run.wall_steps = wall_s, steps
    run.step_windows, run.window_wall, run.window_steps = [], 0.0, 0


def advance(run: Run, t_end: float, output_dt: Optional[float] = None,
            on_output: Optional[Callable[[Run], None]] = None,
            progress: Optional[Callable[[Run], None]] = None, max_steps: Optional[int] = None,
            on_step: Optional[Callable[[Run], None]] = None,
            next_output: Optional[float] = None):
    """Step until t_end (or max_steps). Calls on_output at t = 0, every output_dt and at the end;
    on_step after every step (probes); progress about once a second. next_output: the time of
    the first output (a resumed run continues its schedule), default now. `run.next_output`
    is kept current, so a checkpoint can save it."""
    next_out = run.t if next_output is None else next_output
    last_progress = time.perf_counter()
    steps0 = run.step
    while run.t < t_end - 1e-12 and (max_steps is None or run.step - steps0 < max_steps):
        if on_output is not None and output_dt and run.t >= next_out - 1e-12:
            on_output(run)
            next_out += output_dt
        run.next_output = next_out
        t0 = time.perf_counter()
        step(run)
        took = time.perf_counter() - t0
        run.wall_s += took
        run.wall_steps += 1
        run.window_wall += took
        run.window_steps += 1
        if run.window_steps == STEP_WINDOW:
            run.step_windows.append(run.window_wall)
            run.window_wall, run.window_steps = 0.0, 0
        if on_step is not None:
            on_step(run)
        if progress is not None and t0 - last_progress > 1.0:
            progress(run)
            last_progress = t0
    if on_output is not None:
        on_output(run)
    return run

