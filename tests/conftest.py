import numpy as np
import pytest

from sph_engine.particles import make_particles
from sph_engine.solver import SPHOptions, prepare


def small_tank(dim=2, dp=0.05, jitter=0.0, seed=0, **opts):
    """A partly filled tank with optionally jittered, moving fluid: a generic test state."""
    size = [1.0] * (dim - 1) + [0.8]
    block = ([0.0] * dim, [0.5] * (dim - 1) + [0.5])
    g = 9.81
    c0 = 10 * np.sqrt(2 * g * 0.5)
    o = SPHOptions(dim=dim, dp=dp, c0=c0, gravity=tuple([0.0] * (dim - 1) + [-g]), **opts)
    p = make_particles(size, [block], dp, 3, o.rho0, c0, o.gamma, g)
    rng = np.random.default_rng(seed)
    fluid = p.kind == 0
    p.pos[:, fluid] += jitter * dp * rng.uniform(-1, 1, (dim, int(fluid.sum())))
    p.vel[:, fluid] = 0.3 * rng.standard_normal((dim, int(fluid.sum())))
    p.rho[fluid] *= 1 + 0.01 * rng.standard_normal(int(fluid.sum()))
    pad = 4 * dp
    return prepare(p, o, [-pad] * dim, [s + pad for s in size[:-1]] + [2.0])


@pytest.fixture
def tank():
    return small_tank


@pytest.fixture
def saved_figures(monkeypatch):
    """Every matplotlib figure saved while the test runs, as drawn: {path: [axes, ...]} with
    each axes a dict of its title, axis labels and lines [(label, x, y, colour)]."""
    from matplotlib.colors import to_rgb
    from matplotlib.figure import Figure
    saved = {}
    original = Figure.savefig

    def record(fig, fname, *args, **kwargs):
        saved[str(fname)] = [
            {"title": ax.get_title(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
             "lines": [(ln.get_label(), np.asarray(ln.get_xdata(), float),
                        np.asarray(ln.get_ydata(), float), to_rgb(ln.get_color()))
                       for ln in ax.get_lines()]}
            for ax in fig.axes]
        return original(fig, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", record)
    return saved


def check_png(path, width, height, colours=()):
    """The PNG at `path` read back: `width` x `height` pixels (figsize x dpi), not blank (more
    than 1 % of its pixels are not background white), and every colour in `colours` (RGB in
    [0, 1], e.g. a plotted line's) present: some pixel within 0.1 of it on every channel (the
    core of an anti-aliased line keeps its colour)."""
    from matplotlib.image import imread
    img = imread(str(path))
    assert img.shape[:2] == (height, width), img.shape
    rgb = img[..., :3].reshape(-1, 3)
    assert (np.abs(rgb - 1.0).max(1) > 0.05).mean() > 0.01, f"{path} is blank"
    for c in colours:
        assert (np.abs(rgb - np.asarray(c)).max(1) < 0.1).any(), f"{path}: no pixel of {c}"
