"""Stiff and extreme cases (services/validation/stress.py): each has one expected outcome,
decided from the physics of the case and confirmed by running it, and a stable run is held
to physical figures that the stability guard and run_case do not check (they check only
density within [0.5, 2] rho0, energy growth below 1 %, no leaks, the body above the floor).

Every case is cube-drop-2d varied: a 0.5 m square of 500 kg/m^3 (m = 125 kg per m of depth)
with its CG at 2.25 m over 1.5 m of still water, c0 = 10 sph.speed_max, dp = 0.04 m.
Cost on the 2 shared cores, measured in three runs: dt-above-cfl 0.5-1.7 s,
coarse-body-3-across 2-3 s, empty-scene 0.6-4 s and lift-above-weight 13-31 s run by default;
the two impacts (12-29 s each) and stiff-eos-40x (18-56 s: 2300 steps at c0 = 240 m/s) are
`slow` although stress.py files them as fast (together 45-115 s of the 5 minutes `make test`
may take; the slowest figures were with other work on the cores). The slow cases take 8-48 s.
"""
import math
import re
from typing import NamedTuple

import pytest

from services.assemble.bodies import inside_bodies
from services.assemble.run import build_run
from services.scene import load_scene
from services.validation.stress import CASES, run_case, total_energy
from sph_engine.diagnostics import monitors

G = 9.81
RHO0 = 1000.0
WATER = 1.5                  # still-water level = depth H [m] of cube-drop-2d
ROUND = 1e-4                 # run_case rounds z, vz and rho / rho0 to 4 decimals


def scene_of(name):
    over, end, _ = CASES[name]
    return load_scene("cube-drop-2d", dict(over, **{"time.end": end}))


class Body(NamedTuple):
    m: float      # mass [kg/m]
    half: float   # half height [m]
    b: float      # half width [m]
    z0: float     # CG height at release [m]
    v0: float     # vertical velocity at release [m/s]
    water: float  # still-water level [m]

    @property
    def added_mass(self):
        """A flat plate of half-width b entering a free surface: rho pi b^2 / 2 (von Karman
        1929), 98 kg/m for the 0.5 m cube."""
        return RHO0 * math.pi * self.b ** 2 / 2

    def energy(self, z, vz):
        """Kinetic + potential energy of the heave [J/m] (horizontal and rotational motion only
        add to the body's energy, so this is a lower bound of it)."""
        return 0.5 * self.m * vz * vz + self.m * G * z


def body_of(name) -> Body:
    s = scene_of(name)
    cfg = s.bodies[0]
    return Body(cfg.body_mass, cfg.size[-1] / 2, cfg.size[0] / 2, cfg.center[-1],
                cfg.velocity[-1] if cfg.velocity else 0.0, s.fluid[0].max[-1] if s.fluid else 0.0)


def elastic_energy(c0, width=4.0):
    """Elastic energy of the hydrostatically compressed column [J/m], which run_case leaves out
    of its energies: int p^2 / (2 rho0 c0^2) dV with p = rho0 g (H - z). Settling of the still
    water can move at most this much into or out of the fluid's kinetic + potential energy."""
    return RHO0 * G * G * WATER ** 3 * width / (6.0 * c0 * c0)


DECIDED = {
    # dt_fixed = 2 ms is 2.3 h / c0: sound crosses 2.3 smoothing lengths per step, beyond the
    # explicit scheme's acoustic stability limit (of order h / c0; the solver's own step is
    # cfl = 0.2 of it), so the acoustic modes grow every step and the run must stop before
    # its 100 steps
    "dt-above-cfl": "stopped",
    # nothing but a falling body: ballistic, stable and exact
    "empty-scene": "stable",
    # impacts at Mach 0.08 and 0.09 (c0 = 10 speed_max): weakly compressible, stable
    "impact-10m/s": "stable",
    "impact-30m/s": "stable",
    # 4x the sound speed only shortens dt; the water stays still, the body falls in air
    "stiff-eos-40x": "stable",
    # three particles across the body still keep the fluid out of it (measured)
    "coarse-body-3-across": "stable",
    # thrust 1.5 m g lifts the body away before it reaches the water
    "lift-above-weight": "stable",
    # the slow cases (measured; each passes the guard, see their tests for what that hides)
    "light-body-100": "stable",
    "heavy-body-5000": "stable",
    "body-onto-floor": "stable",
    "thin-plate": "stable",
    "body-inside-fluid": "stable",
}


def test_every_case_has_a_decided_outcome():
    assert set(DECIDED) == set(CASES)


def outcome(name):
    """The case's row, after checking it has its decided outcome."""
    row = run_case(name)
    assert row["outcome"] == DECIDED[name], row
    if DECIDED[name] == "stable":
        assert row["detail"] == "", row
    return row


def free_fall_checks(row, name, t_end, accel):
    """A body out of the water's reach under constant acceleration `accel` (< 0 downwards)
    from rest: vz = accel t with t = t_end up to one step (advance stops at the first step
    past t_end; dt <= cfl h / c0), and z - z0 = vz^2 / (2 accel) whatever t is."""
    s = scene_of(name)
    dt_max = s.sph.courant * s.sph.h_factor * s.sph.dp / s.sph.c0
    z0 = body_of(name).z0
    lo, hi = sorted((accel * t_end, accel * (t_end + dt_max)))
    assert lo - ROUND <= row["body_vz"] <= hi + ROUND, row
    assert row["body_z"] - z0 == pytest.approx(row["body_vz"] ** 2 / (2 * accel), abs=2 * ROUND)


def impact_checks(row, name):
    """A body thrown onto still water: (1) the density never exceeds the 1D water-hammer
    value, drho / rho0 = v / c0 (p = rho0 c0 v, the upper bound of a flat impact), on top of
    the hydrostatic compression g H / c0^2; (2) the water, at rest with a flat surface before,
    gains energy, and no more than the body loses (dissipation >= 0, no source); (3) momentum
    with the flat plate's added mass: |vz| <= (m v_in + m g t) / (m + m_a)."""
    s, bd = scene_of(name), body_of(name)
    c0, t_end = s.sph.c0, CASES[name][1]
    v_in = math.sqrt(bd.v0 ** 2 + 2 * G * (bd.z0 - bd.half - bd.water))  # at first contact
    assert row["max_rho_over_rho0"] <= 1 + v_in / c0 + G * bd.water / c0 ** 2 + ROUND, row
    energy_goes_from_body_to_water(row, name)
    v_bound = (bd.m * v_in + bd.m * G * t_end) / (bd.m + bd.added_mass)
    assert abs(row["body_vz"]) <= v_bound, (row, v_bound)
    return row


def energy_goes_from_body_to_water(row, name):
    """The water starts at rest with a flat surface (its least energy): it can only gain, and
    no more than the body loses (dissipation >= 0, no source)."""
    bd = body_of(name)
    body_loss = bd.energy(bd.z0, bd.v0) - bd.energy(row["body_z"], row["body_vz"])
    assert 0 < row["fluid_energy_change_J"] <= body_loss, (row, body_loss)


def test_dt_above_cfl_is_stopped_naming_the_forced_step():
    """dt_fixed = 2 ms against an acoustic limit cfl h / c0 = 0.17 ms: unstable, so stopped
    before the end (100 steps), and the diagnostic blames sph.dt_fixed with the right ratio."""
    row = outcome("dt-above-cfl")
    s = scene_of("dt-above-cfl")
    acoustic = s.sph.courant * s.sph.h_factor * s.sph.dp / s.sph.c0
    assert row["steps"] < round(CASES["dt-above-cfl"][1] / 2e-3)
    m = re.search(r"Likely cause: .* First suspect: the forced time step sph\.dt_fixed = "
                  r"2\.000e-03 s is ([\d.]+)x the CFL limit ([\d.e+-]+) s", row["detail"])
    assert m, row["detail"]
    ratio, cfl_dt = float(m.group(1)), float(m.group(2))
    assert cfl_dt <= acoustic  # c_max >= c0 and other limits only lower it
    # printed to 0.1 and to 4 figures: the ratio agrees within 0.05 + 5e-4 of itself
    assert ratio == pytest.approx(2e-3 / cfl_dt, abs=0.05 + 5e-4 * ratio)
    assert ratio > 2e-3 / acoustic


def test_empty_scene_body_falls_freely_and_conserves_energy():
    row = outcome("empty-scene")
    free_fall_checks(row, "empty-scene", CASES["empty-scene"][1], -G)
    # no fluid: nothing to compress, no fluid energy, and the ballistic body loses nothing
    assert row["max_rho_over_rho0"] == 0.0 and row["fluid_energy_change_J"] == 0.0, row
    assert abs(row["total_energy_change_pct"]) <= 1e-3, row  # rounded to 1e-3 %


@pytest.mark.slow
@pytest.mark.parametrize("name", ["impact-10m/s", "impact-30m/s"])
def test_impact_obeys_water_hammer_energy_and_added_mass_bounds(name):
    impact_checks(outcome(name), name)


@pytest.mark.slow
def test_stiff_eos_keeps_the_water_still_and_the_body_in_free_fall():
    """c0 = 240 m/s: at t = 0.1 s the body's bottom (2.0 - g t^2 / 2 = 1.95 m) is still more
    than a kernel support above the water, so it falls freely; the still water's energy moves
    by less than its elastic energy (4 J)."""
    name = "stiff-eos-40x"
    row = outcome(name)
    free_fall_checks(row, name, CASES[name][1], -G)
    assert abs(row["fluid_energy_change_J"]) <= elastic_energy(scene_of(name).sph.c0), row


def test_coarse_body_floats_without_energy_gain():
    """Dropped from rest 0.5 m above the water, hitting it at sqrt(2 g 0.5) = 3.1 m/s."""
    impact_checks(outcome("coarse-body-3-across"), "coarse-body-3-across")


def test_lift_above_weight_rises_at_half_g_and_the_rotor_does_the_work():
    """Thrust 1.5 m g upwards: net acceleration +g/2 from rest, before any water contact; the
    total energy grows by exactly the rotor's work 1.5 m g dz (the body gains m g dz of
    potential and m g dz / 2 of kinetic energy) plus the still water's own small change."""
    name = "lift-above-weight"
    row = outcome(name)
    free_fall_checks(row, name, CASES[name][1], G / 2)
    assert abs(row["fluid_energy_change_J"]) <= elastic_energy(scene_of(name).sph.c0), row
    scene = scene_of(name)
    run = build_run(scene)
    e0 = total_energy(run, monitors(run, scene.tank_size,
                                    inside_bodies(scene, run.bodies, scene.sph.dp)))
    m, dz = body_of(name).m, row["body_z"] - body_of(name).z0
    gained = row["total_energy_change_pct"] / 100 * e0 - row["fluid_energy_change_J"]
    # rounding: 5e-6 of e0 (~47 kJ) from the percentage, 5e-5 m of dz
    assert gained == pytest.approx(1.5 * m * G * dz, abs=5e-6 * e0 + 1.5 * m * G * 5e-5), row


@pytest.mark.slow
@pytest.mark.parametrize("name", ["light-body-100", "body-onto-floor"])
def test_light_and_heavy_drops_obey_the_impact_bounds(name):
    """100 kg/m^3 onto 1.5 m of water; 3000 kg/m^3 onto 0.2 m of water (it reaches the floor
    region: lowest body particle 0.09 m, measured)."""
    impact_checks(outcome(name), name)


@pytest.mark.slow
def test_heavy_body_sinks_giving_the_water_no_more_than_it_loses():
    """5000 kg/m^3 dropped onto 1.5 m of water sinks to the floor (CG 0.33 m at 1 s, measured).
    Only the energy law is asserted: when it strikes the floor at ~2.7 m/s the water trapped
    under it is squeezed to 1.30 rho0 (measured; one particle layer between body and floor,
    below what dp = 0.04 resolves), beyond the water-hammer value of a water impact, so that
    bound does not apply here."""
    name = "heavy-body-5000"
    row = outcome(name)
    energy_goes_from_body_to_water(row, name)
    assert row["body_z"] < WATER - body_of(name).half, row  # under water: it sank


@pytest.mark.slow
def test_thin_plate_gives_the_water_no_more_than_it_loses():
    energy_goes_from_body_to_water(outcome("thin-plate"), "thin-plate")


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "known: the 10 kg/m plate (one particle layer, DBC) is stopped about h above the water by "
    "the boundary particles' density cushion and thrown back up at 2.7 m/s of its 3.8 m/s "
    "(measured: lowest body particle 1.56 m, the surface 1.5 m; the water gains 0.5 J of the "
    "31 J the plate lost); strict, so a fix shows up as XPASS"))
def test_thin_plate_is_not_thrown_back_up_by_the_water():
    """A plate of mass m = 10 kg/m slamming on water at v = 3.8 m/s hands its momentum to its
    added mass m_a = 98 kg/m (von Karman 1929): afterwards plate and added mass move together
    at m v / (m + m_a), with energy (m v)^2 / (2 (m + m_a)), 9 % of the plate's; the rest goes
    to the spray and does not come back. So the plate's energy relative to floating at rest
    (CG at the still-water level minus the draft, plus half the draft for the buoyancy work
    returned when it leaves the water) is at most that, 7.6 J; measured at 0.6 s it is rising
    from 0.41 m above the water with 42 J."""
    name = "thin-plate"
    row, bd = outcome(name), body_of(name)
    draft = bd.m / (RHO0 * 2 * bd.b)
    z_float = bd.water - draft + bd.half
    v_in = math.sqrt(bd.v0 ** 2 + 2 * G * (bd.z0 - bd.half - bd.water))
    slam_left = (bd.m * v_in) ** 2 / (2 * (bd.m + bd.added_mass))
    assert bd.energy(row["body_z"], row["body_vz"]) - bd.energy(z_float, 0.0) \
        <= slam_left + bd.m * G * draft / 2, row


@pytest.mark.slow
def test_archimedes_submerged_light_body_rises_on_the_water_s_energy():
    """A 500 kg/m^3 body released at rest under water rises: the net upward force
    (rho0 - rho_b) g V gives at most vz = (rho0 / rho_b - 1) g t (no added mass, no drag), and
    the energy it gains is what the water loses in filling the space below it, no more."""
    name = "body-inside-fluid"
    row, bd = outcome(name), body_of(name)
    t_end = CASES[name][1]
    rho_b = bd.m / (4 * bd.b * bd.half)
    assert 0 < row["body_vz"] <= (RHO0 / rho_b - 1) * G * t_end, row
    gained = bd.energy(row["body_z"], row["body_vz"]) - bd.energy(bd.z0, bd.v0)
    assert 0 < gained <= -row["fluid_energy_change_J"], (row, gained)


def test_fluid_tunnelling_into_a_box_body_is_stopped():
    """Push a fluid particle past the outer layer of the cube: the guard names it."""
    from sph_engine.solver import StabilityError, check
    run = build_run(load_scene("cube-drop-2d", {"sph.dp": 0.1}))
    fluid = [i for i in range(run.p.n) if run.p.kind[i] == 0]
    run.p.pos[:, fluid[0]] = [2.0, 2.25]  # the cube's centre
    with pytest.raises(StabilityError, match="tunnelled into a body.*Likely cause"):
        check(run)
