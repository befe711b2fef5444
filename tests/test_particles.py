"""Lattices: the paper's Table 1 counts exactly, and the exact-mass default convention."""
import numpy as np
import pytest

from services.validation.common import reference_csv
from sph_engine.particles import count_estimate, fluid_block, make_particles, tank_walls

TANK = [3.0, 3.0, 3.0]
WATER = ([0.0, 0.0, 0.0], [3.0, 3.0, 2.0])


def table1():
    t = reference_csv("paper_lattice_tables.csv")
    sel = t["table"] == 1
    return list(zip(t["dp_m"][sel], t["fluid_particles"][sel].astype(int),
                    t["total_fluid_mass_kg"][sel]))


@pytest.mark.parametrize("dp,count,mass", [r for r in table1() if r[0] >= 0.02])
def test_woodgate_2013_table_1_paper_convention_reproduced(dp, count, mass):
    pts, vol = fluid_block(*WATER, dp, "paper")
    assert pts.shape[1] == count
    assert round(count * 1000.0 * vol) == mass
    assert pts[-1].max() < 2.0 and pts[-1].min() > 0.0  # no fluid on a wall or the surface


@pytest.mark.parametrize("dp", [0.1, 0.05, 0.02])
def test_exact_convention_mass_is_exact(dp):
    pts, vol = fluid_block(*WATER, dp, "exact")
    assert pts.shape[1] * vol * 1000.0 == pytest.approx(18000.0, rel=1e-12)


@pytest.mark.parametrize("fill", ["exact", "paper"])
@pytest.mark.parametrize("layers", [1, 2, 3])
def test_walls_layers_and_estimate(fill, layers):
    dp = 0.1
    w = tank_walls(TANK, dp, layers, fill)
    lo = -(layers - 0.5) * dp if fill == "exact" else -(layers - 1) * dp
    assert w.min() == pytest.approx(lo)
    # no wall particle inside the tank interior
    inside = np.all((w[:2] > 1e-9) & (w[:2] < 3 - 1e-9), axis=0) & (w[2] > 1e-9)
    assert not inside.any()
    if fill == "exact":
        assert w.shape[1] + 18000 == count_estimate(TANK, [WATER], dp, layers)


def test_paper_single_wall_layer_sits_on_the_walls():
    w = tank_walls([1.0, 1.0], 0.1, 1, "paper")
    assert set(np.round(w[0], 9)) >= {0.0, 1.0} and w[1].min() == 0.0
    assert w.shape[1] == 11 + 2 * 10  # floor (11) + two side walls of 10 above it


def test_hydrostatic_initial_density_tait_rho0_g_h_and_dry_floor():
    p = make_particles([3.0, 1.0], [([0.0, 0.0], [1.0, 0.5])], 0.05, 2, 1000.0, 20.0, 7.0, 9.81)
    fluid = p.kind == 0
    deep = fluid & (p.pos[1] < 0.05)
    assert np.all(p.rho[deep] > 1000.0)
    dry = ~fluid & (p.pos[0] > 1.5)
    assert np.all(p.rho[dry] == 1000.0)
    assert np.all(p.rho[~fluid & (p.pos[0] < 0) & (p.pos[1] < 0.2)] > 1000.0)


def test_woodgate_2013_table_1_finest_row_by_axes():
    """dp = 0.01 (17.8M particles) counted axis by axis: the lattice is a product of 1D ones."""
    dp, count, mass = min(table1())
    n = [fluid_block([0.0], [hi], dp, "paper")[0].shape[1] for hi in (3.0, 3.0, 2.0)]
    assert int(np.prod(n)) == count
