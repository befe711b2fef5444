"""The scene's probes on a run: pressure probes (world points, or points of a body's skin that
move with it), free-surface gauges and section loads of a body, sampled every `probes.every`
steps. The interpolations are sph_engine/probes.py's; this module places the points.

    sampler = ProbeSampler(scene, run)
    s = sampler.sample(run)       # ProbeSample: t, step, pressure (P,), level (G,),
                                  # points (dim, P) world, section force (S, dim) and moment
"""
from typing import NamedTuple

import numpy as np

from sph_engine.probes import pressure_at, surface_at
from sph_engine.shapes import AXES

from ..scene import Scene


class ProbeSample(NamedTuple):
    step: int
    t: float
    points: np.ndarray          # (dim, P) where the pressure was sampled, world [m]
    pressure: np.ndarray        # (P,) [Pa], gauge
    level: np.ndarray           # (G,) free-surface elevation [m] (NaN: dry)
    section_force: np.ndarray   # (S, dim) fluid force on each section [N] (2D: per m), world
    section_moment: np.ndarray  # (S, 1 or 3) about the body's CG [N m], world
    loads_step: int = -1        # the step whose loads the sections are (as on the loads
    loads_t: float = 0.0        # channel: the last step taken, its start time); -1 before any


def _axis_index(axis: str, dim: int) -> int:
    return 1 if (dim == 2 and axis == "z") else AXES[axis]


class ProbeSampler:
    """Where each probe samples, fixed once at the start: body probes as body-axes surface
    points and normals (the point's nearest surface point, pushed `offset` out, default dp)."""

    def __init__(self, scene: Scene, run):
        pr, dim, dp = scene.probes, scene.dim, scene.sph.dp
        self.scene, self.every = scene, pr.every
        self.names = tuple(p.name for p in pr.pressure)
        self.gauge_names = tuple(g.name for g in pr.gauges)
        self.section_names = tuple(s.name for s in pr.sections)
        self.world = [k for k, p in enumerate(pr.pressure) if p.body < 0]
        self.world_pts = np.array([pr.pressure[k].position for k in self.world], float).T.reshape(dim, -1)
        self.on_body = []  # (probe index, body index, body-axes sample point (dim,))
        for k, p in enumerate(pr.pressure):
            if p.body >= 0:
                shape = scene.bodies[p.body].shape
                local = np.asarray(p.position, float) - shape.origin
                d, n = shape.surface(local[:, None])
                surface_pt = local - d[0] * n[:, 0]
                self.on_body.append((k, p.body, surface_pt + (p.offset or dp) * n[:, 0]))
        self.gauge_xy = np.array([g.position for g in pr.gauges], float).T.reshape(dim - 1, -1)
        self.sections = []  # (body index, mask over the body's particles)
        for s in pr.sections:
            g = run.bodies[s.body].geometry
            shape = scene.bodies[s.body].shape
            along = g.offsets[_axis_index(s.axis, dim)] + shape.origin[_axis_index(s.axis, dim)]
            mask = (along >= s.min) & (along < s.max)
            if not mask.any():
                from ..scene import SceneError
                raise SceneError(f"{scene.source}: probes.section {s.name!r}: no particle of body "
                                 f"{s.body} lies between {s.axis} = {s.min} and {s.max}")
            self.sections.append((s.body, mask))

    def due(self, run) -> bool:
        return run.step % self.every == 0

    def points(self, run) -> np.ndarray:
        dim = self.scene.dim
        pts = np.zeros((dim, len(self.names)))
        pts[:, self.world] = self.world_pts
        for k, b, local in self.on_body:
            x, rot, _, _ = run.bodies[b].pose()
            pts[:, k] = np.asarray(x) + np.asarray(rot) @ local
        return pts

    def sample(self, run) -> ProbeSample:
        p, o = run.p, run.opts
        pts = self.points(run)
        pressure = pressure_at(pts, p.pos, p.rho, p.mass, p.kind, o, run.b)
        level = surface_at(self.gauge_xy, p.pos, p.rho, p.mass, p.kind, o) \
            if self.gauge_names else np.zeros(0)
        dim = self.scene.dim
        f = np.zeros((len(self.sections), dim))
        m = np.zeros((len(self.sections), 1 if dim == 2 else 3))
        for i, (b, mask) in enumerate(self.sections):
            # per-particle m a and moments about the CG of the last coupling (solver.couple_bodies)
            scratch = run.wrench_scratch[b]
            f[i] = scratch[:dim, mask].sum(axis=1)
            m[i] = scratch[dim:, mask].sum(axis=1)
        return ProbeSample(run.step, run.t, pts, pressure, level, f, m, run.step - 1, run.t_last)


class ProbeLog:
    """Samples kept in memory (the in-process driver and the validation cases)."""

    def __init__(self, sampler: ProbeSampler):
        self.sampler, self.samples = sampler, []

    def __call__(self, run) -> bool:
        """Sample if due; True when it did."""
        if not self.sampler.due(run):
            return False
        self.samples.append(self.sampler.sample(run))
        return True

    def array(self, field: str) -> np.ndarray:
        return np.array([getattr(s, field) for s in self.samples])


def probed_run(scene: Scene, quiet: bool = False, on_sample=None):
    """assemble.inprocess.timed_run with the scene's probes logged in memory from the first
    timed step; on_sample(run) after each sample. Returns (run, first_step_s, ProbeLog)."""
    from .inprocess import timed_run
    logs = []

    def start(run):
        logs.append(ProbeLog(ProbeSampler(scene, run)))

    def on_step(run):
        if logs and logs[0](run) and on_sample is not None:
            on_sample(run)
    run, first_step_s = timed_run(scene, quiet=quiet, before_stepping=start, on_step=on_step)
    return run, first_step_s, logs[0]
